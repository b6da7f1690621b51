#include "cablecue/daemon/supervisor.hpp"

#include <algorithm>
#include <cmath>

namespace cablecue::daemon {

const char* to_string(FaultCause cause) {
  switch (cause) {
    case FaultCause::kNone:
      return "none";
    case FaultCause::kStartUpFailed:
      return "start_up_failed";
    case FaultCause::kDriveHeartbeatLost:
      return "drive_heartbeat_lost";
    case FaultCause::kDriveEmergency:
      return "drive_emergency";
    case FaultCause::kDriveFault:
      return "drive_fault";
    case FaultCause::kPdoMissing:
      return "pdo_missing";
    case FaultCause::kBusOff:
      return "bus_off";
    case FaultCause::kBusDown:
      return "bus_down";
    case FaultCause::kEstimatorResidual:
      return "estimator_residual";
    case FaultCause::kSensorOutOfRange:
      return "sensor_out_of_range";
    case FaultCause::kCableForceOutOfBounds:
      return "cable_force_out_of_bounds";
    case FaultCause::kQpFailure:
      return "qp_failure";
    case FaultCause::kCycleOverrun:
      return "cycle_overrun";
    case FaultCause::kEnableTimeout:
      return "enable_timeout";
    case FaultCause::kStopTimeout:
      return "stop_timeout";
    case FaultCause::kWorkspace:
      return "workspace";
    case FaultCause::kDriveRebooted:
      return "drive_rebooted";
    case FaultCause::kDriveStateUnexpected:
      return "drive_state_unexpected";
    case FaultCause::kSetpointInvalid:
      return "setpoint_invalid";
    case FaultCause::kCableRedundancyLost:
      return "cable_redundancy_lost";
    case FaultCause::kQpIterationCap:
      return "qp_iteration_cap";
    case FaultCause::kCalibrationMismatch:
      return "calibration_mismatch";
    case FaultCause::kOperatorQuickStop:
      return "operator_quick_stop";
  }
  return "unknown";
}

const char* fault_action(FaultCause cause) {
  switch (cause) {
    case FaultCause::kNone:
      return "";
    case FaultCause::kStartUpFailed:
      return "check the drive named in the log, its node id and wiring; fault-reset retries the "
             "start-up";
    case FaultCause::kDriveHeartbeatLost:
      return "drive power, CAN cable; fault-reset once its heartbeat is back";
    case FaultCause::kDriveEmergency:
      return "the drive's manual for the code; fix, then fault-reset (resets the drives)";
    case FaultCause::kDriveFault:
      return "as for EMCY; fault-reset";
    case FaultCause::kPdoMissing:
      return "bus load, loss, the drive's PDO configuration; fault-reset";
    case FaultCause::kBusOff:
      return "cabling, termination, bit rate; the interface restarts (restart-ms); fault-reset";
    case FaultCause::kBusDown:
      return "ip link; fault-reset when the interface is up";
    case FaultCause::kEstimatorResidual:
      return "inspect the cable named as source; the encoders need a new calibration: fault-reset, "
             "bring the platform to calibration_position, cablecuectl home";
    case FaultCause::kSensorOutOfRange:
      return "the load cell and its amplifier; fault-reset";
    case FaultCause::kCableForceOutOfBounds:
      return "check the reference and the weights that drove it there; fault-reset";
    case FaultCause::kQpFailure:
      return "the log and telemetry (qp_status); usually an infeasible reference or settings; "
             "fault-reset";
    case FaultCause::kCycleOverrun:
      return "CPU load, real-time priority (statistics.realtime), daemon.realtime.cpu; fault-reset";
    case FaultCause::kEnableTimeout:
      return "the drives' state in status; fault-reset";
    case FaultCause::kStopTimeout:
      return "why it keeps moving (oscillation, a pulling cable); fault-reset";
    case FaultCause::kWorkspace:
      return "the reference and the weights; fault-reset";
    case FaultCause::kDriveRebooted:
      return "the drive's supply and its log; fault-reset starts every drive up again (state "
             "connecting), then enable";
    case FaultCause::kDriveStateUnexpected:
      return "the drive's STO / stop inputs and local control; fault-reset, then enable";
    case FaultCause::kSetpointInvalid:
      return "telemetry (u_cmd_1 … u_cmd_8, qp_status) and the log; report it: it is a defect; fault-reset";
    case FaultCause::kCableRedundancyLost:
      return "bus load and loss (status: missing_tpdo1), the drives' PDOs; fault-reset";
    case FaultCause::kQpIterationCap:
      return "the reference and the weights; controller.qp.max_iterations; fault-reset";
    case FaultCause::kCalibrationMismatch:
      return "the platform moved, or was homed elsewhere: fault-reset, bring it to "
             "calibration_position, cablecuectl home, enable (Homing)";
    case FaultCause::kOperatorQuickStop:
      return "why it was needed; fault-reset, then enable";
  }
  return "";
}

const char* to_string(DaemonState state) {
  switch (state) {
    case DaemonState::kConnecting:
      return "connecting";
    case DaemonState::kDisabled:
      return "disabled";
    case DaemonState::kEnabling:
      return "enabling";
    case DaemonState::kHolding:
      return "holding";
    case DaemonState::kRunning:
      return "running";
    case DaemonState::kStopping:
      return "stopping";
    case DaemonState::kParking:
      return "parking";
    case DaemonState::kFaultStop:
      return "fault-stop";
    case DaemonState::kFault:
      return "fault";
  }
  return "unknown";
}

const char* to_string(OperatorCommand command) {
  switch (command) {
    case OperatorCommand::kNone:
      return "none";
    case OperatorCommand::kEnable:
      return "enable";
    case OperatorCommand::kStart:
      return "start";
    case OperatorCommand::kStop:
      return "stop";
    case OperatorCommand::kPark:
      return "park";
    case OperatorCommand::kFaultReset:
      return "fault-reset";
    case OperatorCommand::kDisable:
      return "disable";
    case OperatorCommand::kHome:
      return "home";
    case OperatorCommand::kQuickStop:
      return "quick-stop";
  }
  return "unknown";
}

const char* to_string(FaultReaction reaction) {
  switch (reaction) {
    case FaultReaction::kMpcStop:
      return "mpc_stop";
    case FaultReaction::kControlledStop:
      return "controlled_stop";
    case FaultReaction::kQuickStop:
      return "quick_stop";
  }
  return "unknown";
}

FaultReaction reaction_for(FaultCause cause, bool drives_answering) {
  switch (cause) {
    // Sensors, estimate and all eight drives still trusted: stop with the MPC.
    case FaultCause::kCableForceOutOfBounds:
    case FaultCause::kWorkspace:
    case FaultCause::kCycleOverrun:  // occasional overruns: the loop still runs
      return FaultReaction::kMpcStop;
    // The estimate or the controller is not trusted, or a drive warns, but the drives follow.
    case FaultCause::kEstimatorResidual:
    case FaultCause::kSensorOutOfRange:
    case FaultCause::kQpFailure:
    case FaultCause::kQpIterationCap:
    case FaultCause::kSetpointInvalid:  // the controller's output: stop without it
    case FaultCause::kCableRedundancyLost:
    case FaultCause::kDriveHeartbeatLost:
    case FaultCause::kDriveEmergency:
      return drives_answering ? FaultReaction::kControlledStop : FaultReaction::kQuickStop;
    // A drive or the bus cannot be trusted, or a stop failed: quick stop.
    default:
      return FaultReaction::kQuickStop;
  }
}

int silent_drive_brake_delay(double rpdo_timeout_ms, int missing_pdo_fault_count, double period_s) {
  if (!(rpdo_timeout_ms > 0.0) || !(period_s > 0.0)) return 0;
  // Rounded up: the others must not brake before it (measured: 30 ms early leaves a cable slack
  // at rest, 20 … 70 ms late does not; docs/safety.md).
  const double watchdog_cycles = std::ceil(rpdo_timeout_ms * 1e-3 / period_s - 1e-9);
  const long cycles = std::lround(watchdog_cycles) - missing_pdo_fault_count;
  return cycles > 0 ? static_cast<int>(cycles) : 0;
}

int Supervisor::brake_delay_left() const {
  return state_ == DaemonState::kFault ? std::max(0, brake_delay_cycles_ - cycles_in_state_) : 0;
}

void Supervisor::quick_stop(const Fault& fault, const SupervisorInput& in, bool moving,
                            std::uint64_t cycle) {
  reaction_ = FaultReaction::kQuickStop;
  go(DaemonState::kFault, cycle, fault.cause, OperatorCommand::kNone);
  const bool silent_drive = fault.cause == FaultCause::kPdoMissing && in.one_drive_silent;
  if (moving && silent_drive && settings_.controlled_stop) {
    brake_delay_cycles_ = settings_.silent_drive_brake_delay_cycles;
    silent_node_ = fault.source;
  }
}

bool Supervisor::ends_brake_delay(const Fault& fault, const SupervisorInput& in) const {
  if (!in.one_drive_silent) return true;  // a second drive lost, or the silent one back
  if (fault.cause == FaultCause::kNone) return false;
  const bool silent_drives_own =
      (fault.cause == FaultCause::kPdoMissing || fault.cause == FaultCause::kDriveHeartbeatLost) &&
      fault.source == silent_node_;
  return !silent_drives_own;
}

FaultReaction Supervisor::reaction_to(FaultCause cause, bool drives_answering) const {
  const FaultReaction r = reaction_for(cause, drives_answering);
  return r == FaultReaction::kControlledStop && !settings_.controlled_stop
             ? FaultReaction::kQuickStop
             : r;
}

void Supervisor::go(DaemonState to, std::uint64_t cycle, FaultCause cause,
                    OperatorCommand command) {
  history_[transitions_ % kHistory] = Transition{cycle, state_, to, cause, command};
  ++transitions_;
  state_ = to;
  cycles_in_state_ = 0;
  brake_delay_cycles_ = 0;
}

SupervisorOutput Supervisor::output(bool accepted) const {
  SupervisorOutput out;
  out.state = state_;
  out.command_accepted = accepted;
  switch (state_) {
    case DaemonState::kConnecting:
    case DaemonState::kDisabled:
      out.drives = DriveCommand::kDisable;
      out.control = ControlMode::kOff;
      break;
    case DaemonState::kEnabling:  // holding torques preloaded while the drives power up
    case DaemonState::kHolding:
      out.drives = DriveCommand::kEnable;
      out.control = ControlMode::kHold;
      break;
    case DaemonState::kRunning:
      out.drives = DriveCommand::kEnable;
      out.control = ControlMode::kTrack;
      break;
    case DaemonState::kStopping:
      out.drives = DriveCommand::kEnable;
      out.control = ControlMode::kStop;
      break;
    case DaemonState::kFaultStop:
      out.drives = DriveCommand::kEnable;
      out.control = reaction_ == FaultReaction::kControlledStop ? ControlMode::kControlledStop
                                                                : ControlMode::kStop;
      break;
    case DaemonState::kParking:
      out.drives = DriveCommand::kEnable;
      out.control = ControlMode::kPark;
      break;
    case DaemonState::kFault:
      if (brake_delay_left() > 0) {  // the answering drives wait for a silent one's watchdog
        out.drives = DriveCommand::kEnable;
        out.control = ControlMode::kControlledStop;
      } else {
        out.drives = DriveCommand::kQuickStop;
        out.control = ControlMode::kOff;
      }
      break;
  }
  return out;
}

SupervisorOutput Supervisor::update(const SupervisorInput& in, std::uint64_t cycle) {
  ++cycles_in_state_;
  const bool enabling_late =
      state_ == DaemonState::kEnabling && cycles_in_state_ > settings_.enable_timeout_cycles;
  // Parking may cross the whole workspace: twice the time of a stop.
  int stop_limit = settings_.stop_timeout_cycles;
  if (state_ == DaemonState::kParking) stop_limit = 2 * settings_.stop_timeout_cycles;
  if (state_ == DaemonState::kFaultStop && reaction_ == FaultReaction::kControlledStop)
    stop_limit = settings_.controlled_stop_timeout_cycles;
  const bool stop_late = (state_ == DaemonState::kStopping || state_ == DaemonState::kParking ||
                          state_ == DaemonState::kFaultStop) &&
                         cycles_in_state_ > stop_limit;
  if (in.command == OperatorCommand::kQuickStop) {
    // Never refused. With powered drives: brake now (a fault of its own, or the escalation of a
    // fault's stop under way, whose first cause stays named); otherwise nothing to brake.
    const bool powered = state_ == DaemonState::kEnabling || state_ == DaemonState::kHolding ||
                         state_ == DaemonState::kRunning || state_ == DaemonState::kStopping ||
                         state_ == DaemonState::kParking || state_ == DaemonState::kFaultStop ||
                         brake_delay_left() > 0;
    if (powered) {
      const Fault f{FaultCause::kOperatorQuickStop, -1, 0, cycle};
      // The first cause stays named: a fault's stop under way, or one found in this cycle.
      if (state_ != DaemonState::kFaultStop && state_ != DaemonState::kFault)
        fault_ = in.fault.cause != FaultCause::kNone ? in.fault : f;
      reaction_ = FaultReaction::kQuickStop;
      go(DaemonState::kFault, cycle, f.cause, in.command);
    }
    return output(true);
  }
  Fault fault = in.fault;
  if (brake_delay_left() > 0 && ends_brake_delay(fault, in)) brake_delay_cycles_ = 0;
  if (state_ == DaemonState::kFaultStop && fault.cause != FaultCause::kNone) {
    // A stop under way only gets more severe: the MPC's stop gives way to the controlled stop
    // (recorded as fault-stop → fault-stop with the new cause), either to a quick stop. A fault
    // that persists or calls for no more (a lost heartbeat stays lost) lets the stop go on.
    const FaultReaction reaction = reaction_to(fault.cause, in.drives_answering);
    if (reaction == FaultReaction::kQuickStop) {
      quick_stop(fault, in, true, cycle);
      return output(in.command == OperatorCommand::kNone);
    }
    if (reaction > reaction_) {
      reaction_ = reaction;
      go(DaemonState::kFaultStop, cycle, fault.cause, OperatorCommand::kNone);
      return output(in.command == OperatorCommand::kNone);
    }
    fault = Fault{};
  }
  if (fault.cause == FaultCause::kNone) {
    if (enabling_late) fault = Fault{FaultCause::kEnableTimeout, -1, 0, cycle};
    if (stop_late) fault = Fault{FaultCause::kStopTimeout, -1, 0, cycle};
  }

  if (fault.cause != FaultCause::kNone && state_ != DaemonState::kFault) {
    const bool moving = state_ == DaemonState::kHolding || state_ == DaemonState::kRunning ||
                        state_ == DaemonState::kStopping || state_ == DaemonState::kParking;
    if (state_ != DaemonState::kFaultStop) fault_ = fault;  // the first cause stays named
    reaction_ = moving ? reaction_to(fault.cause, in.drives_answering) : FaultReaction::kQuickStop;
    if (reaction_ == FaultReaction::kQuickStop)
      quick_stop(fault, in, moving, cycle);
    else
      go(DaemonState::kFaultStop, cycle, fault.cause, OperatorCommand::kNone);
    return output(in.command == OperatorCommand::kNone);
  }

  const OperatorCommand cmd = in.command;
  bool accepted = cmd == OperatorCommand::kNone;
  auto accept = [&](DaemonState to) {
    accepted = true;
    go(to, cycle, FaultCause::kNone, cmd);
  };
  switch (state_) {
    case DaemonState::kConnecting:
      if (in.drives_configured) go(DaemonState::kDisabled, cycle, FaultCause::kNone, cmd);
      break;
    case DaemonState::kDisabled:
      if (cmd == OperatorCommand::kEnable && in.estimate_trusted) accept(DaemonState::kEnabling);
      if (cmd == OperatorCommand::kDisable) accepted = true;
      break;
    case DaemonState::kEnabling:
      if (cmd == OperatorCommand::kDisable || cmd == OperatorCommand::kStop) {
        accept(DaemonState::kDisabled);
      } else if (in.drives_enabled) {
        go(DaemonState::kHolding, cycle, FaultCause::kNone, OperatorCommand::kNone);
      }
      break;
    case DaemonState::kHolding:
      if (cmd == OperatorCommand::kStart) accept(DaemonState::kRunning);
      if (cmd == OperatorCommand::kPark) accept(DaemonState::kParking);
      if (cmd == OperatorCommand::kStop) accepted = true;
      if (cmd == OperatorCommand::kDisable && (in.platform_at_rest || !in.estimate_trusted))
        accept(DaemonState::kDisabled);
      break;
    case DaemonState::kRunning:
      if (cmd == OperatorCommand::kStop) accept(DaemonState::kStopping);
      if (cmd == OperatorCommand::kPark) accept(DaemonState::kParking);
      if (cmd == OperatorCommand::kStart) accepted = true;
      break;
    case DaemonState::kStopping:
      if (cmd == OperatorCommand::kStart) {
        accept(DaemonState::kRunning);
      } else if (cmd == OperatorCommand::kPark) {
        accept(DaemonState::kParking);
      } else {
        if (cmd == OperatorCommand::kStop) accepted = true;
        // Faded out: the reference is the neutral one, as in holding, where the MPC washes the
        // platform back to the neutral pose below the perception thresholds.
        if (in.reference_faded)
          go(DaemonState::kHolding, cycle, FaultCause::kNone, OperatorCommand::kNone);
      }
      break;
    case DaemonState::kParking:
      if (cmd == OperatorCommand::kStop) {
        accept(DaemonState::kStopping);
      } else {
        if (cmd == OperatorCommand::kPark) accepted = true;
        if (in.at_park_pose && in.platform_at_rest)
          go(DaemonState::kDisabled, cycle, FaultCause::kNone, OperatorCommand::kNone);
      }
      break;
    case DaemonState::kFaultStop: {
      // The controlled stop ends with its ramp: its estimate may be the untrusted one.
      const bool done = reaction_ == FaultReaction::kControlledStop ? in.controlled_stop_done
                                                                    : in.platform_at_rest;
      if (done) go(DaemonState::kFault, cycle, fault_.cause, OperatorCommand::kNone);
      break;
    }
    case DaemonState::kFault:
      if (cmd == OperatorCommand::kFaultReset && brake_delay_left() == 0) {
        fault_ = Fault{};
        accept(in.drives_configured ? DaemonState::kDisabled : DaemonState::kConnecting);
      }
      break;
  }
  return output(accepted);
}

}  // namespace cablecue::daemon
