#pragma once
/// @file
/// The drives plant in a loop, for the estimator's tests and benchmark: a smooth 6-DOF motion
/// around the neutral pose followed by a soft PD law on the plant's TRUE state through the force
/// distribution and the winch feed-forward, with the plant's default (noisy, biased, quantised)
/// sensors, and the recording of its measurements next to the true state.

#include <vector>

#include "cablecue/estimator/state_estimator.hpp"
#include "cablecue/model/machine.hpp"
#include "cablecue/model/robot_model.hpp"
#include "cablecue/model/winch_measurements.hpp"
#include "cablecue/plant/drives_plant.hpp"

namespace cablecue::harness {

inline constexpr double kSampleTime = 0.05;  ///< s, one estimator cycle

/// Winding signs +1, −1, +1, … (both senses of winding on one machine).
Input alternating_signs();

/// A smooth 6-DOF motion around the neutral pose, starting at rest.
struct Motion {
  Vector3 amplitude{0.40, 0.30, 0.30};        ///< m, peak to peak
  Vector3 frequency{0.37, 0.29, 0.43};        ///< Hz
  Vector3 angle_amplitude{0.28, 0.24, 0.10};  ///< rad, peak to peak (16°, 14°, 6°)
  Vector3 angle_frequency{0.31, 0.41, 0.23};  ///< Hz

  /// (1 − cos) profile of amplitude a and frequency f at t: value, first and second derivative.
  static void profile(double a, double f, double t, double& p, double& d, double& dd);
};

/// Motor torques for a PD law towards the motion, through the force distribution (1 … 9 kN,
/// nearest to 5 kN) and the winch feed-forward. The loop is soft (0.5 Hz): a stiffer one pumps
/// the winch–cable modes, next to the torque update rate.
class MotionDriver {
 public:
  explicit MotionDriver(const RobotModel& model) : model_(model) {}
  Input torques(const plant::DrivesPlant& plant, double t);

 private:
  const RobotModel& model_;
  Motion motion_;
  Input forces_ = Input::Constant(5000.0);
};

/// One recorded cycle: what the winches measured, and the truth at that instant.
struct PlantSample {
  WinchMeasurements measured;
  State truth;
  Input tensions;  ///< true cable tensions, N
};

/// The estimator's input from the winches' measurements alone (no IMU).
estimator::EstimatorMeasurements estimator_input(const WinchMeasurements& winches);

/// The default machine's drives plant (calibrated with angle offsets and alternating winding
/// signs, so that the estimator's calibration has something to find) under the MotionDriver.
class PlantRun {
 public:
  MachineParameters machine = default_machine();
  RobotModel model{machine};
  WinchCalibration plant_calibration = calibration_at_pose(
      model, neutral_state(), Input::LinSpaced(-40.0, 60.0), alternating_signs());
  plant::DrivesPlant plant{machine, plant::PlantSettings{}, plant_calibration};
  MotionDriver driver{model};

  /// Calibrates `estimator` at the current pose from the plant's readings.
  estimator::EstimatorStatus calibrate(estimator::StateEstimator& estimator) const;
  /// One cycle of kSampleTime under the driver's torques.
  plant::PlantStatus step();
  PlantSample sample() const;
  /// The sample now and after each of `cycles` steps (fewer if a step fails).
  std::vector<PlantSample> record(int cycles);
  /// Encoder counts per metre of cable (G / r · cpr / 2π).
  double counts_per_metre() const;
};

}  // namespace cablecue::harness
