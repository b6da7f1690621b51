#include "estimator_harness.hpp"

#include <cmath>
#include <limits>
#include <numbers>

#include "cablecue/model/force_distribution.hpp"
#include "cablecue/model/quaternion.hpp"

namespace cablecue::harness {

Input alternating_signs() {
  Input s;
  s << 1, -1, 1, -1, 1, -1, 1, -1;
  return s;
}

void Motion::profile(double a, double f, double t, double& p, double& d, double& dd) {
  const double w = 2.0 * std::numbers::pi * f;
  p = 0.5 * a * (1.0 - std::cos(w * t));
  d = 0.5 * a * w * std::sin(w * t);
  dd = 0.5 * a * w * w * std::cos(w * t);
}

Input MotionDriver::torques(const plant::DrivesPlant& plant, double t) {
  const State x = plant.platform_state();
  State ref = neutral_state();
  Vector3 acc;
  Vector3 euler, euler_rate, euler_acc;
  for (int i = 0; i < 3; ++i) {
    Motion::profile(motion_.amplitude(i), motion_.frequency(i), t, ref(i), ref(7 + i), acc(i));
    Motion::profile(motion_.angle_amplitude(i), motion_.angle_frequency(i), t, euler(i),
                    euler_rate(i), euler_acc(i));
  }
  ref.head<3>() += neutral_state().head<3>();
  ref.segment<4>(idx::kQuaternion) = quaternion_from_euler(euler(0), euler(1), euler(2));
  ref.segment<3>(idx::kAngularVelocity) = euler_rate;  // small-angle approximation
  const double wn = 2.0 * std::numbers::pi * 0.5;
  const double kp = wn * wn;
  const double kd = 2.0 * 0.8 * wn;
  const estimator::StateIncrement err = estimator::state_difference(x, ref);
  const Vector3 a = acc + kp * err.head<3>() + kd * err.segment<3>(6);
  const Vector3 alpha = euler_acc + kp * err.segment<3>(3) + kd * err.segment<3>(9);
  const Vector3 omega = x.segment<3>(idx::kAngularVelocity);
  Vector6 wrench;
  wrench.head<3>() = model_.mass * (a - model_.gravity);
  wrench.tail<3>() = model_.inertia * alpha + omega.cross(model_.inertia * omega);
  const ForceDistribution fd = distribute_forces(structure_matrix(model_, x), wrench,
                                                 Input::Constant(5000.0), 1000.0, 9000.0);
  if (fd.status == ForceDistributionStatus::kFeasible) forces_ = fd.forces;
  const Input speeds = -structure_matrix(model_, x).transpose() * x.tail<6>();
  return plant.winch().torque_setpoints(forces_, speeds);
}

estimator::EstimatorMeasurements estimator_input(const WinchMeasurements& winches) {
  estimator::EstimatorMeasurements m;
  m.winches = winches;
  m.winches.time = std::numeric_limits<double>::quiet_NaN();  // nominal sample times
  return m;
}

estimator::EstimatorStatus PlantRun::calibrate(estimator::StateEstimator& estimator) const {
  return estimator.calibrate(plant.platform_state(), plant.measurements(), alternating_signs());
}

plant::PlantStatus PlantRun::step() {
  return plant.step(driver.torques(plant, plant.time()), kSampleTime);
}

PlantSample PlantRun::sample() const {
  return {plant.measurements(), plant.platform_state(), plant.cable_tensions()};
}

std::vector<PlantSample> PlantRun::record(int cycles) {
  std::vector<PlantSample> samples;
  samples.reserve(static_cast<std::size_t>(cycles) + 1);
  samples.push_back(sample());
  for (int k = 0; k < cycles && step() == plant::PlantStatus::kOk; ++k) samples.push_back(sample());
  return samples;
}

double PlantRun::counts_per_metre() const {
  const WinchParameters& w = machine.winch;
  return w.gear_ratio / w.drum_radius * w.encoder_counts_per_rev / (2.0 * std::numbers::pi);
}

}  // namespace cablecue::harness
