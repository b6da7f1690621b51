// The control cycle's encoder calibration: homing, the stored calibration handed in at start-up
// and out at every disable at rest, and the plausibility check before every enable.
#include <cmath>

#include "cablecue/daemon/control_cycle.hpp"

namespace cablecue::daemon {

const char* to_string(CalibrationSource source) {
  switch (source) {
    case CalibrationSource::kNone:
      return "none";
    case CalibrationSource::kStored:
      return "stored";
    case CalibrationSource::kHomed:
      return "homed";
    case CalibrationSource::kHomedAtStart:
      return "homed_at_start";
  }
  return "unknown";
}

double figure(const CalibrationFigures& f, CalibrationCheck check) {
  switch (check) {
    case CalibrationCheck::kPassed:
      return 0.0;
    case CalibrationCheck::kForce:
      return f.force_error_N;
    case CalibrationCheck::kMoment:
      return f.moment_error_Nm;
    case CalibrationCheck::kResidual:
      return f.residual_m;
  }
  return 0.0;
}

CalibrationFigures calibration_figures(const RobotModel& model, const estimator::StateEstimate& e,
                                       const Input& measured_force) {
  // At rest the cables hold the platform's weight alone: W(x̂) f = w_static(x̂). A calibration
  // from another pose moves x̂ (with a zero length residual when every cable is offset alike),
  // the cable directions with it, and the measured forces no longer balance there.
  State x = e.x;
  x.tail<6>().setZero();
  const Vector6 error = structure_matrix(model, x) * measured_force - static_wrench(model, x);
  CalibrationFigures f;
  f.force_error_N = error.head<3>().norm();
  f.moment_error_Nm = error.tail<3>().norm();
  f.residual_m = e.residual_rms;
  return f;
}

bool ControlCycle::adopt_calibration(const StoredCalibration& stored) {
  if (stored.machine_hash != machine_hash_) return false;
  if (!parts_.estimator.set_calibration(stored.calibration, stored.tensions)) return false;
  State guess = stored.pose;
  guess.tail<6>().setZero();
  parts_.estimator.reset(guess);
  calibration_source_ = CalibrationSource::kStored;
  CycleEvent e;
  e.kind = CycleEvent::Kind::kCalibrated;
  e.cycle = cycle_;
  e.code = static_cast<std::uint32_t>(calibration_source_);
  emit(e);
  return true;
}

void ControlCycle::publish_calibration(const State& pose) noexcept {
  const estimator::StateEstimator& estimator = parts_.estimator;
  StoredCalibration& c = calibration_buffer_.write_buffer();
  c.calibration = estimator.calibration();
  c.tensions = estimator.calibration_tensions();
  c.pose = pose;
  c.pose.tail<6>().setZero();
  c.machine_hash = machine_hash_;
  calibration_buffer_.publish();
  emit(CycleEvent::Kind::kStoreCalibration);
}

void ControlCycle::calibrate(const drivers::DrivesReading& reading) noexcept {
  estimator::StateEstimator& estimator = parts_.estimator;
  const State home = neutral_state(settings_.calibration_position);
  const DaemonState state = supervisor_.state();
  const auto calibrated = [&](CalibrationSource source) {
    calibration_source_ = source;
    CycleEvent e;
    e.kind = CycleEvent::Kind::kCalibrated;
    e.cycle = cycle_;
    e.code = static_cast<std::uint32_t>(source);
    emit(e);
  };
  if (pending_command_ == OperatorCommand::kHome) {
    // Only with the drives disabled and the brakes holding: the operator vouches for the pose.
    const std::uint64_t id = pending_command_id_;
    pending_command_ = OperatorCommand::kNone;
    if (state != DaemonState::kDisabled) {
      acknowledge(id, false, CycleEvent::Detail::kNotAllowedNow);
      return;
    }
    if (!reading.complete ||
        estimator.calibrate(home, measurements_.winches) != estimator::EstimatorStatus::kOk) {
      acknowledge(id, false, CycleEvent::Detail::kHomingFailed);
      return;
    }
    calibrated(CalibrationSource::kHomed);
    publish_calibration(home);
    acknowledge(id, true, CycleEvent::Detail::kNone);
    return;
  }
  if (estimator.calibrated() || !settings_.calibration.home_at_start || !reading.complete) return;
  if (state != DaemonState::kConnecting && state != DaemonState::kDisabled) return;
  if (estimator.calibrate(home, measurements_.winches) == estimator::EstimatorStatus::kOk)
    calibrated(CalibrationSource::kHomedAtStart);
}

void ControlCycle::check_calibration(const estimator::StateEstimate& e,
                                     SupervisorInput& in) noexcept {
  const bool calibrated = parts_.estimator.calibrated();
  in.estimate_trusted = calibrated && e.updates > 0 && estimate_healthy(e);
  const DaemonState state = supervisor_.state();
  if (calibrated && state == DaemonState::kDisabled)
    calibration_figures_ = calibration_figures(parts_.estimator.model(), e, force_measured_);
  enable_refusal_ = CycleEvent::Detail::kNotAllowedNow;
  if (pending_command_ != OperatorCommand::kEnable || state != DaemonState::kDisabled) return;
  if (!calibrated) {
    enable_refusal_ = CycleEvent::Detail::kNotCalibrated;
    return;
  }
  if (!in.estimate_trusted) {
    enable_refusal_ = CycleEvent::Detail::kEstimateUnhealthy;
    return;
  }
  if (in.fault.cause != FaultCause::kNone) return;
  const config::CalibrationSettings& t = settings_.calibration;
  const CalibrationFigures& f = calibration_figures_;
  CalibrationCheck check = CalibrationCheck::kPassed;
  int source = -1;
  if (!(f.residual_m <= t.residual_max)) {
    check = CalibrationCheck::kResidual;
    source = e.suspect_cable;
    if (source < 0) {
      Eigen::Index largest = 0;
      e.length_residual.cwiseAbs().maxCoeff(&largest);
      source = static_cast<int>(largest);
    }
  } else if (!(f.force_error_N <= t.force_tolerance)) {
    check = CalibrationCheck::kForce;
  } else if (!(f.moment_error_Nm <= t.moment_tolerance)) {
    check = CalibrationCheck::kMoment;
  }
  if (check == CalibrationCheck::kPassed) return;
  in.fault = Fault{FaultCause::kCalibrationMismatch, source, static_cast<std::uint32_t>(check),
                   cycle_};
  enable_refusal_ = CycleEvent::Detail::kCalibrationMismatch;
}

void ControlCycle::store_calibration_after(DaemonState before) noexcept {
  // Disabled at rest (an operator's disable, the end of park, a shutdown): the brakes hold the
  // platform where the estimate says.
  if (supervisor_.state() != DaemonState::kDisabled || !parts_.estimator.calibrated()) return;
  if (before != DaemonState::kHolding && before != DaemonState::kParking) return;
  publish_calibration(parts_.estimator.estimate().x);
}

}  // namespace cablecue::daemon
