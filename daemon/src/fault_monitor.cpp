#include "cablecue/daemon/fault_monitor.hpp"

namespace cablecue::daemon {
namespace {

FaultCause cause_of(drivers::DrivesFaultCause c) {
  using drivers::DrivesFaultCause;
  switch (c) {
    case DrivesFaultCause::kNone:
      return FaultCause::kNone;
    case DrivesFaultCause::kBusOff:
      return FaultCause::kBusOff;
    case DrivesFaultCause::kBusDown:
      return FaultCause::kBusDown;
    case DrivesFaultCause::kHeartbeatLost:
      return FaultCause::kDriveHeartbeatLost;
    case DrivesFaultCause::kEmergency:
      return FaultCause::kDriveEmergency;
    case DrivesFaultCause::kDriveFault:
      return FaultCause::kDriveFault;
    case DrivesFaultCause::kPdoMissing:
      return FaultCause::kPdoMissing;
    case DrivesFaultCause::kRebooted:
      return FaultCause::kDriveRebooted;
    case DrivesFaultCause::kUnexpectedState:
      return FaultCause::kDriveStateUnexpected;
    case DrivesFaultCause::kSetpointInvalid:
      return FaultCause::kSetpointInvalid;
  }
  return FaultCause::kNone;
}

}  // namespace

bool estimate_healthy(const estimator::StateEstimate& e) {
  if (e.status == estimator::EstimatorStatus::kOk) return true;
  return e.status == estimator::EstimatorStatus::kFault &&
         (e.faults & ~kEstimatorWarningsOnly) == 0u;
}

FaultMonitor::FaultMonitor(const SafetySettings& safety, const MachineParameters& machine,
                           const control::ControllerSettings& controller)
    : safety_(safety),
      force_low_(machine.cable_force_min - safety.force_margin),
      force_high_(machine.cable_force_max + safety.force_margin),
      controller_(controller) {}

Fault FaultMonitor::check(const FaultMonitorInput& in) noexcept {
  const auto fault = [&in](FaultCause cause, int source = -1, std::uint32_t code = 0) {
    return Fault{cause, source, code, in.cycle};
  };
  torque_cycles_ = in.torque_applied ? torque_cycles_ + 1 : 0;
  if (!in.drives_configured) {
    if (in.start_up.status != drivers::StartUpStatus::kOk) {
      return fault(FaultCause::kStartUpFailed, in.start_up.node_id,
                   static_cast<std::uint32_t>(in.start_up.status));
    }
    return Fault{};
  }
  const drivers::DrivesFault& d = in.drives->fault;
  if (d.cause == drivers::DrivesFaultCause::kBusOff ||
      d.cause == drivers::DrivesFaultCause::kBusDown)
    return fault(cause_of(d.cause));
  if (d.cause != drivers::DrivesFaultCause::kNone)
    return fault(cause_of(d.cause), d.node_id, d.emcy_code);
  if (in.consecutive_overruns >= static_cast<std::uint64_t>(safety_.overrun_cycles))
    return fault(FaultCause::kCycleOverrun, -1,
                 static_cast<std::uint32_t>(in.consecutive_overruns));
  if (in.consecutive_qp_failures >= safety_.qp_failure_cycles)
    return fault(FaultCause::kQpFailure, -1, static_cast<std::uint32_t>(in.qp_status));
  if (in.consecutive_qp_iteration_caps >= safety_.qp_iteration_cap_cycles)
    return fault(FaultCause::kQpIterationCap, -1,
                 static_cast<std::uint32_t>(in.consecutive_qp_iteration_caps));
  // Cable redundancy while the drives hold the platform: the estimate and the force check need
  // recent readings of at least 6 cables, and of 7 but for a short while.
  int valid = 0, first_missing = -1;
  for (int i = 0; i < kCables; ++i) {
    if ((in.drives->recent >> i) & 1u) {
      ++valid;
    } else if (first_missing < 0) {
      first_missing = i;
    }
  }
  reduced_cycles_ = in.torque_applied && valid < kCables - 1 ? reduced_cycles_ + 1 : 0;
  if (in.torque_applied && (valid < kCables - 2 || reduced_cycles_ >= safety_.reduced_cables_cycles))
    return fault(FaultCause::kCableRedundancyLost, first_missing, static_cast<std::uint32_t>(valid));
  if (!in.calibrated) return Fault{};

  const estimator::StateEstimate& estimate = *in.estimate;
  const estimator::EstimatorFaults health = estimate.faults & ~kEstimatorWarningsOnly;
  if ((estimate.faults & kEstimatorWarningsOnly) != 0u) ++estimator_warnings_;
  if (estimate.status == estimator::EstimatorStatus::kFault && health != 0u) {
    if (estimator::has_fault(estimate.faults, estimator::EstimatorFault::kForceOutOfRange)) {
      int cable = -1;
      for (int i = 0; i < kCables; ++i)
        if ((estimate.out_of_range_forces >> i) & 1u) cable = i;
      return fault(FaultCause::kSensorOutOfRange, cable, health);
    }
    return fault(FaultCause::kEstimatorResidual, estimate.suspect_cable, health);
  }
  if (estimate.status == estimator::EstimatorStatus::kInputRejected &&
      estimator::has_fault(estimate.faults, estimator::EstimatorFault::kNonFiniteInput))
    return fault(FaultCause::kSensorOutOfRange, -1, estimate.faults);

  if (torque_cycles_ > safety_.force_check_delay_cycles) {
    for (int i = 0; i < kCables; ++i) {
      if (((in.fresh >> i) & 1u) == 0) continue;
      const double f = (*in.measured_force)(i);
      if (f < force_low_ || f > force_high_)
        return fault(FaultCause::kCableForceOutOfBounds, i, static_cast<std::uint32_t>(f));
    }
  }
  const double margin = safety_.workspace_margin;
  for (int i = 0; i < 3; ++i) {
    const double r = estimate.x(idx::kPosition + i);
    if (r < controller_.position_min(i) - margin || r > controller_.position_max(i) + margin)
      return fault(FaultCause::kWorkspace, i);
  }
  return Fault{};
}

}  // namespace cablecue::daemon
