// Brakes of the verification plant: a braked platform swinging on its cables only loses
// mechanical energy (kinetic, potential, cable elastic, brake spring), whatever the emulator's
// step, in cablecue-sim's drive simulator on a fake bus with a virtual clock.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <cstdio>

#include "cablecue/drivers/can_settings.hpp"
#include "cablecue/emulation/fake_can_bus.hpp"
#include "cablecue/model/force_distribution.hpp"
#include "cablecue/model/machine.hpp"
#include "cablecue/model/robot_model.hpp"
#include "cablecue/plant/drives_plant.hpp"
#include "cablecue/plant/plant_settings.hpp"
#include "drive_simulator.hpp"

namespace cablecue {
namespace {

/// Mechanical energy of the drives plant, J: platform (translation, rotation, height in gravity),
/// drums (motor-side equivalent inertia), cables (EA / 2λ · stretch², taut only) and the
/// engaged brakes' springs ½ k_b (θ − θ_lock)².
double mechanical_energy(const plant::DrivesPlant& p, const MachineParameters& machine) {
  const State x = p.platform_state();
  const Vector3 v = x.segment<3>(idx::kVelocity);
  const Vector3 w = x.segment<3>(idx::kAngularVelocity);
  double e = 0.5 * machine.mass * v.squaredNorm() + 0.5 * w.dot(machine.inertia * w) -
             machine.mass * machine.gravity.dot(x.segment<3>(idx::kPosition));
  e += 0.5 * p.winch().equivalent_inertia() * p.motor_rates().squaredNorm();
  const Input length = cable_lengths(p.model(), x);
  const Input unstretched = p.unstretched_lengths();
  for (int i = 0; i < kCables; ++i) {
    const double stretch = length(i) - unstretched(i);
    if (stretch > 0.0)
      e += 0.5 * machine.cable.axial_stiffness / unstretched(i) * stretch * stretch;
  }
  const double k = p.options().brake_stiffness;
  for (int i = 0; i < kCables; ++i) {
    if (!p.brake(i).engaged) continue;
    const double wind_up = p.motor_angles()(i) - p.brake(i).lock_angle;
    e += 0.5 * k * wind_up * wind_up;
  }
  return e;
}

struct SwingFigures {
  double start_J = 0.0;     ///< kinetic energy at the start (platform and drums)
  double max_rise_J = 0.0;  ///< largest growth from one step to the next
  double end_J = 0.0;       ///< energy above the start's at the end
  double end_speed = 0.0;   ///< m/s
};

/// The platform released at the neutral pose with a swing (0.36 m/s, 0.1 rad/s; the drums turning
/// with their cables) on the static cable forces, every drive powered but never enabled (brakes
/// closed), for 10 s with the simulator ticked every `step_s` (its plant step).
SwingFigures braked_swing(double step_s) {
  const MachineParameters machine = default_machine();
  const RobotModel model{machine};
  const drivers::CanSettings can;
  emulation::FakeCanNetwork net;
  sim::SimulatorOptions options;
  options.step_s = step_s;
  sim::DriveSimulator sim{net.add_endpoint(), can, machine, plant::PlantSettings{}, options};
  State x0 = neutral_state();
  x0.segment<3>(idx::kVelocity) << 0.3, -0.18, 0.08;
  x0.segment<3>(idx::kAngularVelocity) << 0.05, -0.04, 0.08;
  const ForceDistribution fd =
      distribute_forces(structure_matrix(model, x0), static_wrench(model, x0),
                        Input::Constant(5000.0), machine.cable_force_min, machine.cable_force_max);
  EXPECT_EQ(fd.status, ForceDistributionStatus::kFeasible);
  EXPECT_EQ(sim.start(0, x0, fd.forces), plant::PlantStatus::kOk);
  const plant::DrivesPlant& p = sim.plant();
  for (int i = 0; i < kCables; ++i) EXPECT_TRUE(p.brake(i).engaged) << i;
  SwingFigures f;
  const double e0 = mechanical_energy(p, machine);
  f.start_J = 0.5 * machine.mass * x0.segment<3>(idx::kVelocity).squaredNorm() +
              0.5 * x0.segment<3>(idx::kAngularVelocity)
                        .dot(machine.inertia * x0.segment<3>(idx::kAngularVelocity)) +
              0.5 * p.winch().equivalent_inertia() * p.motor_rates().squaredNorm();
  double previous = e0;
  const auto step_ns = static_cast<std::int64_t>(step_s * 1e9);
  for (std::int64_t t = step_ns; t <= 10'000'000'000; t += step_ns) {
    net.advance_to(t);
    sim.tick(t);
    EXPECT_EQ(sim.last_plant_status(), plant::PlantStatus::kOk) << "t " << t;
    const double e = mechanical_energy(p, machine);
    f.max_rise_J = std::max(f.max_rise_J, e - previous);
    previous = e;
  }
  f.end_J = previous - e0;
  f.end_speed = p.platform_state().segment<3>(idx::kVelocity).norm();
  std::printf(
      "[ figures  ] braked swing, %g ms steps: start %.2f J kinetic, largest rise "
      "%.3g J in a step, energy at 10 s %+.3g J from the start, |v| %.3g m/s\n",
      step_s * 1e3, f.start_J, f.max_rise_J, f.end_J, f.end_speed);
  return f;
}

// With the simulator's default step (2 ms) and with 20 ms (an emulator running late, e.g. under
// User-Mode Linux): the energy never grows by more than the integration's error (1 µJ against
// several J of swing), and the swing dies out.
TEST(BrakedPlant, ASwingingPlatformOnItsBrakesOnlyLosesEnergy) {
  for (const double step_s : {sim::SimulatorOptions{}.step_s, 0.02}) {
    SCOPED_TRACE(step_s);
    const SwingFigures f = braked_swing(step_s);
    EXPECT_LT(f.max_rise_J, 1e-6);
    EXPECT_LT(f.end_J, -0.5 * f.start_J);
    EXPECT_LT(f.end_speed, 0.02);
  }
}

}  // namespace
}  // namespace cablecue
