// The control cycle's requests, acknowledgements, internal commands and shutdown.
#include "cablecue/daemon/control_cycle.hpp"

namespace cablecue::daemon {

const char* to_string(CycleEvent::Detail detail) {
  switch (detail) {
    case CycleEvent::Detail::kNone:
      return "none";
    case CycleEvent::Detail::kNotAllowedNow:
      return "not allowed in this state";
    case CycleEvent::Detail::kInvalidWeights:
      return "invalid weights (must be finite, >= 0, input weights > 0)";
    case CycleEvent::Detail::kInvalidNeutral:
      return "neutral position outside the position box or without a static force distribution";
    case CycleEvent::Detail::kBusy:
      return "another operator command is being executed";
    case CycleEvent::Detail::kNotWhileCueing:
      return "weights and live settings change only in holding or running (the stop and the "
             "start-up keep theirs)";
    // Calibration (cycle_calibration.cpp).
    case CycleEvent::Detail::kNotCalibrated:
      return "no trusted calibration: home the platform at daemon.calibration_position "
             "(cablecuectl home)";
    case CycleEvent::Detail::kEstimateUnhealthy:
      return "the state estimate is not healthy (see status: estimator)";
    case CycleEvent::Detail::kCalibrationMismatch:
      return "the load cells or cable lengths disagree with the believed pose: fault "
             "calibration_mismatch; home the platform again";
    case CycleEvent::Detail::kHomingFailed:
      return "homing needs every drive's fresh reading with load cells in range; try again";
    case CycleEvent::Detail::kDrivesNotDisabled:
      return "SDO and NMT access only while the drives are disabled (state disabled or fault, "
             "no drive powered)";
    case CycleEvent::Detail::kUnknownNode:
      return "no such node: not one of can.node_ids";
  }
  return "unknown";
}

void ControlCycle::emit(CycleEvent::Kind kind) noexcept {
  CycleEvent e;
  e.kind = kind;
  e.cycle = cycle_;
  emit(e);
}

void ControlCycle::acknowledge(std::uint64_t id, bool accepted,
                               CycleEvent::Detail detail) noexcept {
  if (id == 0) return;  // internal request
  CycleEvent e;
  e.kind = CycleEvent::Kind::kAcknowledge;
  e.cycle = cycle_;
  e.id = id;
  e.accepted = accepted;
  e.detail = detail;
  emit(e);
}

bool ControlCycle::cueing_settings_may_change() const noexcept {
  // A fault stop, a stop, park or shutdown use their own weights and neutral: a request must not
  // replace them mid-stop (nor leave them to take over when the cueing resumes).
  const DaemonState s = supervisor_.state();
  return (s == DaemonState::kHolding || s == DaemonState::kRunning) && !shutdown_requested_ &&
         !disable_after_stop_;
}

void ControlCycle::apply_drive_request(const CycleRequest& r) noexcept {
  drivers::WinchDrives& drives = parts_.drives;
  if (!drives_request_allowed_ || pending_command_ != OperatorCommand::kNone) {
    acknowledge(r.id, false, CycleEvent::Detail::kDrivesNotDisabled);
    return;
  }
  const std::uint8_t node = r.kind == CycleRequest::Kind::kNmt ? r.nmt_node : r.access.node;
  bool known = node == 0 && r.kind == CycleRequest::Kind::kNmt;
  for (const std::uint8_t id : drives.settings().node_ids) known = known || id == node;
  if (!known) {
    acknowledge(r.id, false, CycleEvent::Detail::kUnknownNode);
    return;
  }
  if (r.kind == CycleRequest::Kind::kNmt) {
    drives.send_nmt(r.nmt, node);
    acknowledge(r.id, true, CycleEvent::Detail::kNone);
    return;
  }
  if (object_access_id_ != 0 || !drives.begin_object_access(r.access)) {
    acknowledge(r.id, false, CycleEvent::Detail::kBusy);
    return;
  }
  object_access_id_ = r.id;
}

void ControlCycle::service_object_access() noexcept {
  drivers::WinchDrives& drives = parts_.drives;
  if (object_access_id_ == 0 || !drives.service_object_access()) return;
  CycleEvent e;
  e.kind = CycleEvent::Kind::kAcknowledge;
  e.cycle = cycle_;
  e.id = object_access_id_;
  e.accepted = true;
  e.access = drives.object_access_result();
  emit(e);
  object_access_id_ = 0;
}

void ControlCycle::apply_request(const CycleRequest& r) noexcept {
  control::RtiController& mpc = parts_.controller;
  switch (r.kind) {
    case CycleRequest::Kind::kObjectAccess:
    case CycleRequest::Kind::kNmt:
      apply_drive_request(r);
      break;
    case CycleRequest::Kind::kOperator:
      if (object_access_id_ != 0 && r.command == OperatorCommand::kEnable) {
        acknowledge(r.id, false, CycleEvent::Detail::kBusy);  // an SDO transfer is in flight
        break;
      }
      if (r.command == OperatorCommand::kQuickStop) {
        // Never busy: it takes the place of a command not yet carried out.
        if (pending_command_ != OperatorCommand::kNone)
          acknowledge(pending_command_id_, false, CycleEvent::Detail::kBusy);
        pending_command_ = r.command;
        pending_command_id_ = r.id;
      } else if (pending_command_ != OperatorCommand::kNone) {
        acknowledge(r.id, false, CycleEvent::Detail::kBusy);
      } else {
        pending_command_ = r.command;
        pending_command_id_ = r.id;
      }
      break;
    case CycleRequest::Kind::kWeights: {
      if (!cueing_settings_may_change()) {
        acknowledge(r.id, false, CycleEvent::Detail::kNotWhileCueing);
        break;
      }
      control::CostWeights w = cueing_weights_;
      r.weights.apply_to(w);
      if (!w.is_valid()) {
        acknowledge(r.id, false, CycleEvent::Detail::kInvalidWeights);
        break;
      }
      cueing_weights_ = w;
      if (mode_ != ControlMode::kPark) (void)mpc.set_weights(w);
      acknowledge(r.id, true, CycleEvent::Detail::kNone);
      break;
    }
    case CycleRequest::Kind::kLiveSettings: {
      if (!cueing_settings_may_change()) {
        acknowledge(r.id, false, CycleEvent::Detail::kNotWhileCueing);
        break;
      }
      control::CostWeights w = cueing_weights_;
      r.weights.apply_to(w);
      if (!w.is_valid()) {
        acknowledge(r.id, false, CycleEvent::Detail::kInvalidWeights);
        break;
      }
      const Vector3 previous = mpc.state_reference().head<3>();
      if (!mpc.set_input_reference(r.input_reference, r.uniform_input_reference_kN) ||
          (mode_ != ControlMode::kPark && !mpc.set_neutral_position(r.neutral_position))) {
        (void)mpc.set_neutral_position(previous);
        acknowledge(r.id, false, CycleEvent::Detail::kInvalidNeutral);
        break;
      }
      cueing_neutral_ = r.neutral_position;
      cueing_weights_ = w;
      if (mode_ != ControlMode::kPark) (void)mpc.set_weights(w);
      acknowledge(r.id, true, CycleEvent::Detail::kNone);
      break;
    }
    case CycleRequest::Kind::kShutdown:
      shutdown_requested_ = true;
      acknowledge(r.id, true, CycleEvent::Detail::kNone);
      break;
    case CycleRequest::Kind::kInjectQpFailures:
      mpc_.inject_failures(r.count);
      acknowledge(r.id, true, CycleEvent::Detail::kNone);
      break;
    case CycleRequest::Kind::kInjectBadSetpoints:
      injected_bad_setpoints_ = r.count;
      acknowledge(r.id, true, CycleEvent::Detail::kNone);
      break;
    case CycleRequest::Kind::kInjectIterationCaps:
      mpc_.inject_iteration_caps(r.count);
      acknowledge(r.id, true, CycleEvent::Detail::kNone);
      break;
    case CycleRequest::Kind::kInjectStall:
      injected_stall_us_ = r.count;
      injected_stall_cycles_ = r.repeat;
      acknowledge(r.id, true, CycleEvent::Detail::kNone);
      break;
  }
}

void ControlCycle::apply_requests() noexcept {
  CycleRequest r;
  for (std::size_t i = 0; i < kRequestCapacity && requests_.pop(r); ++i) apply_request(r);
  if (injected_stall_cycles_ > 0) {  // test hook: overruns
    const std::int64_t until =
        monotonic_ns() + static_cast<std::int64_t>(injected_stall_us_) * 1000;
    while (monotonic_ns() < until) {
    }
    --injected_stall_cycles_;
  }
}

void ControlCycle::end_disable_after_stop(bool restore_weights) noexcept {
  if (positioning_for_disable_ && restore_weights)
    (void)parts_.controller.set_weights(cueing_weights_);
  disable_after_stop_ = false;
  positioning_for_disable_ = false;
  if (!shutdown_requested_) shutdown_wait_cycles_ = 0;
}

Fault ControlCycle::internal_commands() noexcept {
  Fault shutdown_fault{};
  if ((shutdown_requested_ || disable_after_stop_) && pending_command_ == OperatorCommand::kNone) {
    switch (supervisor_.state()) {
      case DaemonState::kRunning:
        pending_command_ = OperatorCommand::kStop;
        break;
      case DaemonState::kParking:
        // The shutdown does not wait for the way to the park pose; a disable lets park end
        // (disabled at the park pose).
        if (shutdown_requested_) pending_command_ = OperatorCommand::kStop;
        break;
      case DaemonState::kStopping:
        break;
      case DaemonState::kHolding:
      case DaemonState::kEnabling:
        // Back to neutral with the positioning weights (the cueing ones wash out over tens of
        // seconds), disabled once at rest; no rest in time is a quick stop.
        pending_command_ = OperatorCommand::kDisable;
        if (shutdown_wait_cycles_ == 0) {
          (void)parts_.controller.set_weights(positioning_weights(cueing_weights_));
          positioning_for_disable_ = !shutdown_requested_;
        }
        if (++shutdown_wait_cycles_ > 2 * settings_.supervisor.stop_timeout_cycles)
          shutdown_fault = Fault{FaultCause::kStopTimeout, -1, 0, cycle_};
        break;
      default:  // disabled (done), or a fault took over
        if (!shutdown_requested_) end_disable_after_stop(false);
        break;
    }
    pending_command_id_ = 0;
  }
  if (parts_.playback != nullptr && mode_ == ControlMode::kTrack && !playback_ended_ &&
      parts_.playback->finished(playback_step_) && pending_command_ == OperatorCommand::kNone) {
    playback_ended_ = true;
    pending_command_ = OperatorCommand::kStop;
    pending_command_id_ = 0;
    emit(CycleEvent::Kind::kPlaybackEnded);
  }
  return shutdown_fault;
}

void ControlCycle::finish_shutdown(bool drives_disabled) noexcept {
  if (!shutdown_requested_ || shutdown_done_) return;
  const DaemonState s = supervisor_.state();
  const bool braked = s == DaemonState::kFault && supervisor_.brake_delay_left() == 0;
  if (s == DaemonState::kDisabled || braked || s == DaemonState::kConnecting) {
    // Leave the drives disabled (from quick stop too) before the process ends; their own
    // watchdogs would quick-stop them anyway once our heartbeat stops.
    if (s == DaemonState::kFault) parts_.drives.disable_now();
    shutdown_done_ =
        !parts_.drives.configured() || drives_disabled || ++shutdown_disable_cycles_ > 40;
    if (shutdown_done_) emit(CycleEvent::Kind::kShutdownDone);
  }
}

}  // namespace cablecue::daemon
