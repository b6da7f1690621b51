// One 50 ms step of each verification plant at the neutral pose with a moving input.
#include <benchmark/benchmark.h>

#include <cmath>

#include "cablecue/model/force_distribution.hpp"
#include "cablecue/plant/drives_plant.hpp"
#include "cablecue/plant/rigid_body_plant.hpp"

namespace {

using namespace cablecue;

constexpr double kStep = 0.05;

/// Static distribution at the neutral pose plus a vertical and a rolling wrench: not an
/// equilibrium, so the platform accelerates during the step.
Input moving_forces(const RobotModel& model) {
  const State x = neutral_state();
  Vector6 wrench = static_wrench(model, x);
  wrench(2) += 0.1 * model.mass * 9.81;
  wrench(3) += 200.0;
  return distribute_forces(structure_matrix(model, x), wrench, Input::Constant(5000.0), 1000.0,
                           9000.0)
      .forces;
}

void BM_RigidBodyPlantStep(benchmark::State& st) {
  plant::RigidBodyPlant plant{default_machine(), plant::PlantSettings{}};
  const Input u = moving_forces(plant.model());
  State x0 = neutral_state();
  x0.segment<3>(idx::kVelocity) << 0.3, -0.2, 0.1;
  x0.segment<3>(idx::kAngularVelocity) << 0.1, -0.2, 0.05;
  for (auto _ : st) {
    plant.reset(x0);
    benchmark::DoNotOptimize(plant.step(u, kStep));
    benchmark::DoNotOptimize(plant.state().data());
  }
  const plant::IntegratorStatistics s = plant.statistics();
  st.counters["cvodes_steps"] =
      benchmark::Counter(static_cast<double>(s.steps), benchmark::Counter::kAvgIterations);
  st.counters["rhs_evals"] = benchmark::Counter(static_cast<double>(s.rhs_evaluations),
                                                benchmark::Counter::kAvgIterations);
}
BENCHMARK(BM_RigidBodyPlantStep)->Unit(benchmark::kMicrosecond);

void BM_DrivesPlantStep(benchmark::State& st) {
  const MachineParameters machine = default_machine();
  const RobotModel model{machine};
  const State x0 = neutral_state();
  Input signs;
  signs << 1, -1, 1, -1, 1, -1, 1, -1;
  plant::DrivesPlant plant{machine, plant::PlantSettings{},
                           calibration_at_pose(model, x0, Input::Zero(), signs)};
  const Input hold = distribute_forces(structure_matrix(model, x0), static_wrench(model, x0),
                                       Input::Constant(5000.0), 1000.0, 9000.0)
                         .forces;
  const Input torque = plant.winch().torque_setpoints(moving_forces(model));
  for (auto _ : st) {
    plant.reset(x0, hold);
    benchmark::DoNotOptimize(plant.step(torque, kStep));
    benchmark::DoNotOptimize(plant.state().data());
  }
  const plant::IntegratorStatistics s = plant.statistics();
  st.counters["cvodes_steps"] =
      benchmark::Counter(static_cast<double>(s.steps), benchmark::Counter::kAvgIterations);
  st.counters["rhs_evals"] = benchmark::Counter(static_cast<double>(s.rhs_evaluations),
                                                benchmark::Counter::kAvgIterations);
  st.counters["jac_evals"] = benchmark::Counter(static_cast<double>(s.jacobian_evaluations),
                                                benchmark::Counter::kAvgIterations);
}
BENCHMARK(BM_DrivesPlantStep)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
