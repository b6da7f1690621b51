#include "cablecue/daemon/control_cycle.hpp"

#include <cmath>
#include <cstdlib>
#include <stdexcept>

namespace cablecue::daemon {
namespace {

constexpr double kUs = 1e-3;  // ns → µs

bool drive_disabled(drivers::cia402::State s) {
  using drivers::cia402::State;
  return s == State::kSwitchOnDisabled || s == State::kReadyToSwitchOn || s == State::kSwitchedOn ||
         s == State::kNotReadyToSwitchOn;
}

bool moving_mode(ControlMode m) {
  return m != ControlMode::kOff;
}

/// Controlled by the MPC (the controlled stop runs without it).
bool mpc_mode(ControlMode m) {
  return m != ControlMode::kOff && m != ControlMode::kControlledStop;
}

// Fewer than 7 cables this cycle (TPDOs missing) leaves no redundancy to judge the estimate
// by; missing TPDOs are the master's fault to raise, after missing_pdo_fault_count cycles.
// An encoder whose position step disagrees with its velocity while the lengths stay
// consistent is the winch–cable mode (~17 Hz) the trapezoidal rule cannot follow during hard
// manoeuvres: it names a cable when the length residual fires, alone it is a warning.
constexpr auto kEstimatorWarningsOnly =
    static_cast<EstimatorFaults>(EstimatorFault::kTooFewCables) |
    static_cast<EstimatorFaults>(EstimatorFault::kPositionRateMismatch);

/// Updated from usable readings, no health check failed but the warnings.
bool estimate_healthy(const StateEstimate& e) {
  if (e.status == EstimatorStatus::kOk) return true;
  return e.status == EstimatorStatus::kFault && (e.faults & ~kEstimatorWarningsOnly) == 0u;
}

// The largest disagreement, m/s, between the mean of two updates' velocities and their position
// difference that an estimate the controlled stop plans from may show (5 m/s² over 0.1 s is
// 0.25 m/s of change; under 20 % frame loss an estimate 2 m/s off was seen).
constexpr double kStopVelocityConsistency = 0.3;
// Updates further apart than this are not compared (s).
constexpr double kStopConsistencyWindow = 0.25;

SupervisorSettings with_silent_drive_brake_delay(SupervisorSettings s,
                                                 const drivers::CanSettings& can, double period_s) {
  s.silent_drive_brake_delay_cycles = silent_drive_brake_delay(
      can.drive_rpdo_timeout_ms, static_cast<int>(can.missing_pdo_fault_count), period_s);
  return s;
}

}  // namespace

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
  }
  return "unknown";
}

LatencySummary summarize(const LatencyHistogram& h) {
  LatencySummary s;
  s.count = h.count();
  if (s.count == 0) return s;
  s.mean = h.mean_us();
  s.p99 = h.percentile_us(0.99);
  s.max = h.max_us();
  return s;
}

CostWeights positioning_weights(const CostWeights& cueing) {
  CostWeights w = cueing;
  // From 1.9 m away (rigid-body plant, N = 40): at rest at neutral in 8.5 s with the specific
  // force at most 0.62 m/s² off gravity, forces 2.1 … 7.5 kN (the cueing weights take 57 s;
  // pose 10 / velocity 1 takes 4.5 s but 5.9 m/s² and forces on their 1 kN bound).
  w.state.head<7>() = w.state.head<7>().cwiseMax(0.1);  // pose
  w.state.tail<6>() = w.state.tail<6>().cwiseMax(0.1);  // velocities
  w.terminal_state = w.terminal_state.cwiseMax(w.state);
  return w;
}

/// A fault's MPC stop: the velocities weighted to come to rest, the position barely (it need
/// not go back to where the fault struck), the attitude levelled as when positioning.
CostWeights stopping_weights(const CostWeights& cueing) {
  CostWeights w = positioning_weights(cueing);
  w.state.head<3>() = w.state.head<3>().cwiseMin(0.01);
  w.state.tail<6>() = w.state.tail<6>().cwiseMax(10.0);
  w.terminal_state = w.terminal_state.cwiseMax(w.state);
  return w;
}

ControlCycle::ControlCycle(CycleParts parts, const MachineParameters& machine,
                           const DaemonSettings& settings, std::uint32_t tpdo_window_us)
    : parts_(parts),
      machine_(machine),
      settings_(settings),
      winch_(machine.winch),
      window_ns_(static_cast<std::int64_t>(tpdo_window_us) * 1000),
      drives_(static_cast<int>(parts.master.drives())),
      supervisor_(with_silent_drive_brake_delay(settings.supervisor, parts.master.settings(),
                                                parts.controller.sample_time())),
      requests_(kRequestCapacity),
      events_(kEventCapacity),
      horizon_(kNy, parts.controller.horizon() + 1) {
  if (drives_ != kCables) {
    throw std::invalid_argument("the controller needs " + std::to_string(kCables) +
                                " drives, the CAN configuration has " + std::to_string(drives_));
  }
  if ((parts.udp == nullptr) == (parts.playback == nullptr)) {
    throw std::invalid_argument("exactly one reference source (UDP or playback) is needed");
  }
  if (parts.shaper.settings().horizon_columns != parts.controller.horizon() + 1) {
    throw std::invalid_argument("reference shaper and controller horizons differ");
  }
  if (std::abs(parts.shaper.settings().sample_time - parts.controller.sample_time()) > 1e-12 ||
      std::abs(parts.estimator.settings().sample_time - parts.controller.sample_time()) > 1e-12) {
    throw std::invalid_argument("controller, estimator and reference sample times differ");
  }
  cueing_weights_ = parts.controller.weights();
  cueing_neutral_ = parts.controller.state_reference().head<3>();
  horizon_.colwise() = parts.shaper.settings().neutral;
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

void ControlCycle::apply_request(const CycleRequest& r) noexcept {
  switch (r.kind) {
    case CycleRequest::Kind::kOperator:
      if (pending_command_ != OperatorCommand::kNone) {
        acknowledge(r.id, false, CycleEvent::Detail::kBusy);
      } else {
        pending_command_ = r.command;
        pending_command_id_ = r.id;
      }
      break;
    case CycleRequest::Kind::kWeights: {
      CostWeights w = cueing_weights_;
      r.weights.apply_to(w);
      if (!w.is_valid()) {
        acknowledge(r.id, false, CycleEvent::Detail::kInvalidWeights);
        break;
      }
      cueing_weights_ = w;
      if (mode_ != ControlMode::kPark) (void)parts_.controller.set_weights(w);
      acknowledge(r.id, true, CycleEvent::Detail::kNone);
      break;
    }
    case CycleRequest::Kind::kLiveSettings: {
      CostWeights w = cueing_weights_;
      r.weights.apply_to(w);
      if (!w.is_valid()) {
        acknowledge(r.id, false, CycleEvent::Detail::kInvalidWeights);
        break;
      }
      const Vector3 previous = parts_.controller.state_reference().head<3>();
      if (!parts_.controller.set_input_reference(r.input_reference, r.uniform_input_reference_kN) ||
          (mode_ != ControlMode::kPark &&
           !parts_.controller.set_neutral_position(r.neutral_position))) {
        (void)parts_.controller.set_neutral_position(previous);
        acknowledge(r.id, false, CycleEvent::Detail::kInvalidNeutral);
        break;
      }
      cueing_neutral_ = r.neutral_position;
      cueing_weights_ = w;
      if (mode_ != ControlMode::kPark) (void)parts_.controller.set_weights(w);
      acknowledge(r.id, true, CycleEvent::Detail::kNone);
      break;
    }
    case CycleRequest::Kind::kShutdown:
      shutdown_requested_ = true;
      acknowledge(r.id, true, CycleEvent::Detail::kNone);
      break;
    case CycleRequest::Kind::kInjectQpFailures:
      injected_qp_failures_ = r.count;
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
}

void ControlCycle::start_up() noexcept {
  was_start_up_ = true;
  start_up_result_ = parts_.master.start_up();
  if (start_up_result_.status == drivers::StartUpStatus::kOk) {
    configured_ = true;
    return;
  }
  CycleEvent e;
  e.kind = CycleEvent::Kind::kStartUpFailed;
  e.cycle = cycle_;
  e.source = start_up_result_.node_id;
  e.code = static_cast<std::uint32_t>(start_up_result_.status);
  emit(e);
}

void ControlCycle::read_measurements(const drivers::CollectResult& collected) noexcept {
  EstimatorMeasurements& m = measured_.measurements;
  m.valid_cables = 0;
  for (int i = 0; i < drives_; ++i) {
    const drivers::DriveFeedback& f = parts_.master.feedback(static_cast<std::size_t>(i));
    m.position_counts(i) = f.position_counts;
    m.velocity_counts_per_s(i) = f.velocity_counts_s;
    m.cable_force(i) = f.cable_force_N;
    if (f.tpdo1_fresh && f.tpdo2_fresh) {
      m.valid_cables = static_cast<CableMask>(m.valid_cables | (1u << i));
      force_measured_(i) = f.cable_force_N;
    }
  }
  const drivers::ImuFeedback& imu = parts_.master.imu();
  m.imu_valid = imu.accel_fresh && imu.gyro_fresh && imu.in_range;
  for (int i = 0; i < 3; ++i) {
    m.imu_specific_force(i) = imu.specific_force[static_cast<std::size_t>(i)];
    m.imu_angular_velocity(i) = imu.angular_velocity[static_cast<std::size_t>(i)];
  }
  m.time = collected.sync_time_ns > 0 ? static_cast<double>(collected.sync_time_ns) * 1e-9
                                      : std::nan("");
  measured_.complete = collected.complete;
}

Fault ControlCycle::detect_fault(const StateEstimate& estimate) noexcept {
  auto fault = [this](FaultCause cause, int source = -1, std::uint32_t code = 0) {
    return Fault{cause, source, code, cycle_};
  };
  // How long the drives have held the platform with torque (the force check's delay).
  const bool enabled =
      output_.drives == DriveCommand::kEnable && supervisor_.state() != DaemonState::kEnabling;
  enabled_cycles_ = enabled ? enabled_cycles_ + 1 : 0;
  if (!configured_) {
    if (start_up_result_.status != drivers::StartUpStatus::kOk) {
      return fault(FaultCause::kStartUpFailed, start_up_result_.node_id,
                   static_cast<std::uint32_t>(start_up_result_.status));
    }
    return Fault{};
  }
  const drivers::BusState bus = parts_.bus.state();
  if (bus == drivers::BusState::kBusOff) return fault(FaultCause::kBusOff);
  if (bus == drivers::BusState::kDown) return fault(FaultCause::kBusDown);
  for (int i = 0; i < drives_; ++i) {
    const drivers::NodeStatus& n = parts_.master.node(static_cast<std::size_t>(i));
    const int node = n.node_id;
    if (n.heartbeat_lost) return fault(FaultCause::kDriveHeartbeatLost, node);
    if (n.emcy_active) return fault(FaultCause::kDriveEmergency, node, n.last_emcy.error_code);
    const drivers::cia402::State s = parts_.master.feedback(static_cast<std::size_t>(i)).state;
    if (s == drivers::cia402::State::kFault || s == drivers::cia402::State::kFaultReactionActive)
      return fault(FaultCause::kDriveFault, node);
    if (n.pdo_timeout) return fault(FaultCause::kPdoMissing, node);
  }
  if (stats_.consecutive_overruns >= static_cast<std::uint64_t>(settings_.safety.overrun_cycles))
    return fault(FaultCause::kCycleOverrun, -1,
                 static_cast<std::uint32_t>(stats_.consecutive_overruns));
  if (consecutive_qp_failures_ >= settings_.safety.qp_failure_cycles)
    return fault(FaultCause::kQpFailure, -1, static_cast<std::uint32_t>(feedback_.qp_status));
  if (!parts_.estimator.calibrated()) return Fault{};

  const EstimatorFaults health = estimate.faults & ~kEstimatorWarningsOnly;
  if ((estimate.faults & kEstimatorWarningsOnly) != 0u) ++estimator_warnings_;
  if (estimate.status == EstimatorStatus::kFault && health != 0u) {
    if (has_fault(estimate.faults, EstimatorFault::kForceOutOfRange)) {
      int cable = -1;
      for (int i = 0; i < kCables; ++i)
        if ((estimate.out_of_range_forces >> i) & 1u) cable = i;
      return fault(FaultCause::kSensorOutOfRange, cable, health);
    }
    return fault(FaultCause::kEstimatorResidual, estimate.suspect_cable, health);
  }
  if (estimate.status == EstimatorStatus::kInputRejected &&
      has_fault(estimate.faults, EstimatorFault::kNonFiniteInput))
    return fault(FaultCause::kSensorOutOfRange, -1, estimate.faults);

  const double f_lo = machine_.cable_force_min - settings_.safety.force_margin;
  const double f_hi = machine_.cable_force_max + settings_.safety.force_margin;
  if (enabled_cycles_ > settings_.safety.force_check_delay_cycles) {
    for (int i = 0; i < kCables; ++i) {
      if (((measured_.measurements.valid_cables >> i) & 1u) == 0) continue;
      const double f = force_measured_(i);
      if (f < f_lo || f > f_hi)
        return fault(FaultCause::kCableForceOutOfBounds, i, static_cast<std::uint32_t>(f));
    }
  }
  const ControllerSettings& cs = parts_.controller.settings();
  const double margin = settings_.safety.workspace_margin;
  for (int i = 0; i < 3; ++i) {
    const double r = estimate.x(idx::kPosition + i);
    if (r < cs.position_min(i) - margin || r > cs.position_max(i) + margin)
      return fault(FaultCause::kWorkspace, i);
  }
  return Fault{};
}

void ControlCycle::command_drives(const SupervisorOutput& out) noexcept {
  if (out.drives == last_drive_command_) return;
  // Shutting down from a fault: the drives were disabled on purpose (see run()).
  if (shutdown_requested_ && out.drives == DriveCommand::kQuickStop &&
      last_drive_command_ == DriveCommand::kDisable && supervisor_.state() == DaemonState::kFault)
    return;
  last_drive_command_ = out.drives;
  switch (out.drives) {
    case DriveCommand::kEnable:
      parts_.master.request_enable();
      break;
    case DriveCommand::kDisable:
      parts_.master.request_disable();
      parts_.master.flush_pending();
      break;
    case DriveCommand::kQuickStop:
      parts_.master.request_quick_stop();
      parts_.master.flush_pending();
      break;
  }
}

void ControlCycle::on_mode_change(ControlMode from, ControlMode to) noexcept {
  RtiController& mpc = parts_.controller;
  if (from == ControlMode::kPark) {
    (void)mpc.set_neutral_position(cueing_neutral_);
    (void)mpc.set_weights(cueing_weights_);
  }
  if (to == ControlMode::kPark) {
    (void)mpc.set_neutral_position(settings_.safety.park_position);
    (void)mpc.set_weights(positioning_weights(cueing_weights_));
  }
  // A fault's MPC stop comes to rest where it is, with the positioning weights (seconds; the
  // cueing weights wash out over tens, and the way back to neutral can take longer than
  // stop_timeout); an operator's stop keeps the cueing feel and returns to neutral.
  if (to == ControlMode::kStop && supervisor_.state() == DaemonState::kFaultStop) {
    const ControllerSettings& cs = mpc.settings();
    const Vector3 here = parts_.estimator.estimate().x.head<3>();
    (void)mpc.set_neutral_position(here.cwiseMax(cs.position_min).cwiseMin(cs.position_max));
    (void)mpc.set_weights(stopping_weights(cueing_weights_));
  }
  if (from == ControlMode::kStop && to != ControlMode::kStop) {
    (void)mpc.set_neutral_position(cueing_neutral_);
    (void)mpc.set_weights(cueing_weights_);
  }
  if (!mpc_mode(from) && mpc_mode(to)) {
    mpc.initialize(parts_.estimator.estimate().x);
    mpc.prepare();  // the first feedback needs a prepared QP
    parts_.shaper.reset();
    consecutive_qp_failures_ = 0;
    feedback_valid_ = false;
  }
  if (to == ControlMode::kControlledStop) start_controlled_stop();
  if (to == ControlMode::kTrack && from != ControlMode::kTrack) {
    playback_step_ = 0;
    playback_ended_ = false;
  }
  // A fault stop wants the zero-motion reference now, not after a fade.
  if (supervisor_.state() == DaemonState::kFaultStop) parts_.shaper.reset();
}

bool ControlCycle::estimate_trusted_for_stop(const StateEstimate& e) const noexcept {
  if (!estimate_healthy(e)) return false;
  if (!has_fault(e.faults, EstimatorFault::kPositionRateMismatch)) return true;
  // An encoder's step disagreed with its velocity: trusted only when the platform's velocity
  // agrees with how far the estimate moved since the previous update.
  const double dt =
      static_cast<double>(cycle_ - previous_update_cycle_) * parts_.controller.sample_time();
  if (previous_update_cycle_ == 0 || dt <= 0.0 || dt > kStopConsistencyWindow) return false;
  const Vector3 moved = (e.x.head<3>() - previous_update_.head<3>()) / dt;
  const Vector3 mean_velocity =
      0.5 * (e.x.segment<3>(idx::kVelocity) + previous_update_.segment<3>(idx::kVelocity));
  return (moved - mean_velocity).norm() < kStopVelocityConsistency;
}

void ControlCycle::start_controlled_stop() noexcept {
  const ControllerSettings& cs = parts_.controller.settings();
  // From the last trusted estimate (this cycle's when it is trusted), at its own time.
  stop_open_loop_ = !estimate_trusted_;
  stop_plan_cycle_ = trusted_cycle_;
  stop_plan_ = plan_controlled_stop(trusted_state_, settings_.safety.controlled_stop,
                                    cs.position_min, cs.position_max);
  const double f_min = cs.cable_force_min_kN * 1e3, f_max = cs.cable_force_max_kN * 1e3;
  stop_forces_ = feedback_valid_ && feedback_.u0.allFinite()
                     ? Input(feedback_.u0.cwiseMax(f_min).cwiseMin(f_max))
                     : Input::Constant(0.5 * (f_min + f_max));
}

void ControlCycle::controlled_stop_step(const StateEstimate& estimate) noexcept {
  const RtiController& mpc = parts_.controller;
  const ControllerSettings& cs = mpc.settings();
  const double T = mpc.sample_time();
  // Open loop once the estimate has not been trusted: it may not be again after an encoder jump.
  if (!estimate_trusted_) stop_open_loop_ = true;
  const double t = static_cast<double>(cycle_ - stop_plan_cycle_) * T;
  const ControlledStopCommand cmd =
      controlled_stop_forces(mpc.model(), settings_.safety.controlled_stop, stop_plan_, t, T,
                             stop_open_loop_ ? nullptr : &estimate.x, stop_forces_,
                             cs.cable_force_min_kN * 1e3, cs.cable_force_max_kN * 1e3);
  stop_forces_ = cmd.forces;
  torque_Nm_ = winch_.torque_setpoints_along(
      mpc.model(), cmd.forces, stop_open_loop_ ? cmd.planned : estimate.x, cmd.planned_next, T);
}

bool ControlCycle::controlled_stop_done() const noexcept {
  if (mode_ != ControlMode::kControlledStop) return false;
  // The forces of the sample the ramp ends in have been applied.
  return static_cast<double>(cycle_ - stop_plan_cycle_) * parts_.controller.sample_time() >=
         stop_plan_.duration;
}

ReferenceView ControlCycle::reference_view() noexcept {
  if (parts_.udp != nullptr) return parts_.udp->latest(monotonic_ns());
  const bool playing = mode_ == ControlMode::kTrack || mode_ == ControlMode::kStop;
  if (!playing || parts_.playback->finished(playback_step_)) return ReferenceView{};
  return parts_.playback->at(playback_step_);
}

void ControlCycle::accumulate_tracking(const ReferenceView& view) noexcept {
  if (mode_ != ControlMode::kTrack || parts_.shaper.phase() != ShaperPhase::kTracking ||
      view.stale || view.columns < 1)
    return;
  tracking_.add(output_measured_, Eigen::Map<const Output>(view.samples), cueing_weights_.output);
}

void ControlCycle::compute_and_send(const SupervisorOutput& out,
                                    const StateEstimate& estimate) noexcept {
  RtiController& mpc = parts_.controller;
  torque_Nm_.setZero();
  view_ = reference_view();
  parts_.shaper.update(view_, mode_ == ControlMode::kTrack);
  if (mpc_mode(out.control) && parts_.estimator.calibrated()) {
    parts_.predictor.predict(parts_.shaper.knowledge(), horizon_);
    (void)mpc.set_reference(horizon_);
    const std::int64_t c0 = thread_cpu_ns();
    const std::int64_t t0 = monotonic_ns();
    State x0 = estimate.x;
    if (injected_qp_failures_ > 0) {  // test hook: an unusable QP, through the real fallback
      x0.setConstant(std::nan(""));
      --injected_qp_failures_;
    }
    feedback_ = mpc.feedback(x0);
    feedback_valid_ = true;
    stats_.feedback_cpu.record(thread_cpu_ns() - c0);
    feedback_us_ = static_cast<double>(monotonic_ns() - t0) * kUs;
    if (feedback_.used_fallback) {
      ++consecutive_qp_failures_;
      ++qp_fallbacks_;
    } else {
      consecutive_qp_failures_ = 0;
    }
    if (feedback_.qp_status == QpStatus::kSolved) ++qp_solved_;
    if (feedback_.qp_status == QpStatus::kMaxIterations) ++qp_max_iterations_;

    torque_Nm_ = winch_.torque_setpoints_along(mpc.model(), feedback_.u0, estimate.x,
                                               mpc.predicted_state(1), mpc.sample_time());
  } else {
    feedback_us_ = 0.0;
    injected_qp_failures_ = 0;  // an injection ends when the MPC stops (a fault, disabled)
    if (out.control == ControlMode::kControlledStop) controlled_stop_step(estimate);
  }
  const std::int64_t s0 = monotonic_ns();
  for (int i = 0; i < drives_; ++i) {
    const std::uint32_t rated_mNm =
        parts_.master.node(static_cast<std::size_t>(i)).rated_torque_mNm;
    const double rated = rated_mNm > 0 ? rated_mNm * 1e-3 : machine_.winch.rated_torque;
    torque_permille_[static_cast<std::size_t>(i)] = torque_Nm_(i) / rated * 1000.0;
  }
  parts_.master.send_setpoints(
      std::span<const double>(torque_permille_.data(), static_cast<std::size_t>(drives_)));
  const std::int64_t sent = monotonic_ns();
  send_us_ = static_cast<double>(sent - s0) * kUs;
  const std::int64_t data_ready =
      collected_.last_tpdo_time_ns > 0 ? collected_.last_tpdo_time_ns : collected_.sync_time_ns;
  if (moving_mode(out.control) && data_ready > 0) {
    stats_.feedback_latency.record(sent - data_ready);
    feedback_latency_us_ = static_cast<double>(sent - data_ready) * kUs;
  }
  output_measured_ = output(mpc.model(), estimate.x, force_measured_);
  accumulate_tracking(view_);
}

void ControlCycle::write_telemetry(const StateEstimate& estimate) noexcept {
  if (parts_.telemetry == nullptr) return;
  TelemetryRecord* r = parts_.telemetry->claim();
  if (r == nullptr) return;
  *r = TelemetryRecord{};
  r->cycle = cycle_;
  r->time_s = static_cast<double>(wakeup_ns_ - first_release_ns_) * 1e-9;
  r->daemon_state = static_cast<std::int32_t>(supervisor_.state());
  r->fault_code = static_cast<std::int32_t>(supervisor_.active_fault().cause);
  r->period_us = static_cast<double>(wakeup_ns_ - previous_wakeup_ns_) * kUs;
  r->wakeup_latency_us = static_cast<double>(wakeup_ns_ - release_ns_) * kUs;
  r->feedback_latency_us = feedback_latency_us_;
  r->cycle_time_us = static_cast<double>(monotonic_ns() - wakeup_ns_) * kUs;
  r->overruns = stats_.overruns;
  r->bus_us = bus_us_;
  r->estimate_us = estimate_us_;
  r->feedback_us = feedback_us_;
  r->send_us = send_us_;
  r->preparation_us = preparation_us_;
  r->reference_source = static_cast<std::int32_t>(view_.source);
  r->reference_phase = static_cast<std::int32_t>(parts_.shaper.phase());
  r->reference_sequence = view_.sequence;
  r->reference_age_s = std::isfinite(view_.age_s) ? view_.age_s : -1.0;
  r->reference_gain = parts_.shaper.gain();
  const Output y_ref = parts_.shaper.current();
  for (int i = 0; i < kNy; ++i) {
    r->reference[static_cast<std::size_t>(i)] = y_ref(i);
    r->output[static_cast<std::size_t>(i)] = output_measured_(i);
  }
  for (int i = 0; i < kNx; ++i) r->estimated_state[static_cast<std::size_t>(i)] = estimate.x(i);
  r->estimator_residual = estimate.residual_rms;
  r->estimator_rate_residual = estimate.rate_residual_rms;
  r->estimator_mismatch_max = estimate.position_rate_mismatch.cwiseAbs().maxCoeff();
  r->estimator_faults = estimate.faults;
  for (int i = 0; i < kNu; ++i) {
    const auto j = static_cast<std::size_t>(i);
    r->force_commanded_N[j] = mode_ == ControlMode::kControlledStop ? stop_forces_(i)
                              : feedback_valid_                     ? feedback_.u0(i)
                                                                    : 0.0;
    r->force_measured_N[j] = force_measured_(i);
    r->torque_setpoint_Nm[j] = torque_Nm_(i);
  }
  r->qp_status = static_cast<std::int32_t>(feedback_.qp_status);
  r->qp_iterations = feedback_.qp_iterations;
  r->qp_fallback = feedback_.used_fallback ? 1 : 0;
  parts_.telemetry->commit();
}

TrackingErrors ControlCycle::tracking() const { return tracking_.result(); }

void ControlCycle::publish_status() noexcept {
  if (cycle_ % 20 == 0) {
    summaries_[0] = summarize(stats_.wakeup_latency);
    summaries_[1] = summarize(stats_.period_jitter);
    summaries_[2] = summarize(stats_.execution);
    summaries_[3] = summarize(stats_.feedback_latency);
    summaries_[4] = summarize(stats_.preparation_cpu);
    summaries_[5] = summarize(stats_.feedback_cpu);
  }
  CycleStatus& s = status_buffer_.write_buffer();
  const StateEstimate& e = parts_.estimator.estimate();
  s.cycle = cycle_;
  s.time_s = static_cast<double>(wakeup_ns_ - first_release_ns_) * 1e-9;
  s.state = supervisor_.state();
  s.fault = supervisor_.active_fault();
  s.reaction = supervisor_.reaction();
  s.transitions = supervisor_.transition_count();
  s.reference_source = view_.source;
  s.reference_phase = parts_.shaper.phase();
  s.reference_gain = parts_.shaper.gain();
  s.reference_age_s = view_.age_s;
  s.reference_stale = view_.stale;
  s.reference_sequence = view_.sequence;
  s.calibrated = parts_.estimator.calibrated();
  s.estimator_status = e.status;
  s.estimator_faults = e.faults;
  s.estimator_residual = e.residual_rms;
  s.estimator_warnings = estimator_warnings_;
  s.estimated_state = e.x;
  s.qp_status = feedback_.qp_status;
  s.qp_iterations = feedback_.qp_iterations;
  s.qp_fallbacks = qp_fallbacks_;
  s.qp_solved = qp_solved_;
  s.qp_max_iterations = qp_max_iterations_;
  s.weights = cueing_weights_;
  s.neutral_position = cueing_neutral_;
  s.tracking = tracking();
  s.drive_count = drives_;
  for (int i = 0; i < drives_; ++i) {
    const auto j = static_cast<std::size_t>(i);
    const drivers::NodeStatus& n = parts_.master.node(j);
    DriveStatus& d = s.drives[j];
    d.node_id = n.node_id;
    d.nmt = static_cast<std::uint8_t>(n.nmt);
    d.power = static_cast<std::uint8_t>(parts_.master.feedback(j).state);
    d.heartbeat_lost = n.heartbeat_lost;
    d.pdo_timeout = n.pdo_timeout;
    d.emcy_active = n.emcy_active;
    d.emcy_code = n.last_emcy.error_code;
    d.missing_tpdo1 = n.missing_tpdo1;
    d.cable_force_N = force_measured_(i);
    d.torque_setpoint_Nm = torque_Nm_(i);
  }
  s.bus_state = parts_.bus.state();
  s.master = parts_.master.statistics();
  s.overruns = stats_.overruns;
  s.missed_releases = stats_.missed_releases;
  s.wakeup_latency = summaries_[0];
  s.period_jitter = summaries_[1];
  s.execution = summaries_[2];
  s.feedback_latency = summaries_[3];
  s.preparation_cpu = summaries_[4];
  s.feedback_cpu = summaries_[5];
  s.realtime = realtime_;
  s.shutdown_done = shutdown_done_;
  status_buffer_.publish();
}

std::int64_t ControlCycle::next_release(std::int64_t release_ns, std::int64_t end_ns,
                                        std::int64_t period_ns) noexcept {
  const std::int64_t next = release_ns + period_ns;
  if (was_start_up_) return end_ns + period_ns;
  if (end_ns <= next) {
    stats_.consecutive_overruns = 0;
    return next;
  }
  const std::int64_t skipped = (end_ns - next) / period_ns + 1;
  ++stats_.overruns;
  ++stats_.consecutive_overruns;
  stats_.missed_releases += static_cast<std::uint64_t>(skipped);
  return next + skipped * period_ns;
}

bool ControlCycle::run(std::int64_t release_ns, std::int64_t wakeup_ns) noexcept {
  if (cycle_ == 0) {
    first_release_ns_ = release_ns;
    previous_wakeup_ns_ = wakeup_ns;
  }
  release_ns_ = release_ns;
  wakeup_ns_ = wakeup_ns;
  previous_was_start_up_ = was_start_up_;
  was_start_up_ = false;
  if (!previous_was_start_up_ && cycle_ > 0) {
    stats_.wakeup_latency.record(wakeup_ns - release_ns);
    const std::int64_t period_ns = std::llround(parts_.controller.sample_time() * 1e9);
    stats_.period_jitter.record(std::abs(wakeup_ns - previous_wakeup_ns_ - period_ns));
  }
  ++stats_.cycles;

  apply_requests();
  if (injected_stall_cycles_ > 0) {  // test hook: overruns
    const std::int64_t until =
        monotonic_ns() + static_cast<std::int64_t>(injected_stall_us_) * 1000;
    while (monotonic_ns() < until) {
    }
    --injected_stall_cycles_;
  }

  // Read: drives up, SYNC, TPDOs.
  if (supervisor_.state() == DaemonState::kConnecting && !configured_ &&
      start_up_result_.status == drivers::StartUpStatus::kOk) {
    start_up();
  }
  const std::int64_t b0 = monotonic_ns();
  if (configured_) {
    parts_.master.begin_cycle();
    collected_ = parts_.master.collect(parts_.bus.now_ns() + window_ns_);
    read_measurements(collected_);
  } else {
    collected_ = drivers::CollectResult{};
    measured_.complete = false;
  }
  const std::int64_t e0 = monotonic_ns();
  bus_us_ = static_cast<double>(e0 - b0) * kUs;

  // Estimate.
  StateEstimator& estimator = parts_.estimator;
  if (configured_ && !estimator.calibrated() && measured_.complete) {
    (void)estimator.calibrate(neutral_state(settings_.calibration_position),
                              measured_.measurements);
    if (estimator.calibrated()) {
      CycleEvent ev;
      ev.kind = CycleEvent::Kind::kCalibrated;
      ev.cycle = cycle_;
      emit(ev);
    }
  }
  if (estimator.calibrated() && configured_) (void)estimator.update(measured_.measurements);
  const StateEstimate& estimate = estimator.estimate();
  estimate_us_ = static_cast<double>(monotonic_ns() - e0) * kUs;

  // Update: the supervisor decides, with the operator command of this cycle.
  Fault shutdown_fault{};
  if (shutdown_requested_ && pending_command_ == OperatorCommand::kNone) {
    switch (supervisor_.state()) {
      case DaemonState::kRunning:
      case DaemonState::kParking:
        pending_command_ = OperatorCommand::kStop;
        break;
      case DaemonState::kHolding:
      case DaemonState::kEnabling:
        // Back to neutral with the positioning weights (the cueing ones wash out over tens of
        // seconds), disabled once at rest; no rest in time is a quick stop.
        pending_command_ = OperatorCommand::kDisable;
        if (shutdown_wait_cycles_ == 0)
          (void)parts_.controller.set_weights(positioning_weights(cueing_weights_));
        if (++shutdown_wait_cycles_ > 2 * settings_.supervisor.stop_timeout_cycles)
          shutdown_fault = Fault{FaultCause::kStopTimeout, -1, 0, cycle_};
        break;
      default:
        break;
    }
    pending_command_id_ = 0;
  }
  if (parts_.playback != nullptr && mode_ == ControlMode::kTrack && !playback_ended_ &&
      parts_.playback->finished(playback_step_) && pending_command_ == OperatorCommand::kNone) {
    playback_ended_ = true;
    pending_command_ = OperatorCommand::kStop;
    pending_command_id_ = 0;
    CycleEvent ev;
    ev.kind = CycleEvent::Kind::kPlaybackEnded;
    ev.cycle = cycle_;
    emit(ev);
  }
  SupervisorInput in;
  in.drives_configured = configured_;
  in.drives_enabled = parts_.master.all_in(drivers::cia402::State::kOperationEnabled);
  bool all_disabled = true;
  for (int i = 0; i < drives_; ++i)
    all_disabled =
        all_disabled && drive_disabled(parts_.master.feedback(static_cast<std::size_t>(i)).state);
  in.drives_disabled = all_disabled;
  in.platform_at_rest =
      estimator.calibrated() &&
      estimate.x.segment<3>(idx::kVelocity).norm() < settings_.safety.rest_velocity &&
      estimate.x.segment<3>(idx::kAngularVelocity).norm() < settings_.safety.rest_angular_velocity;
  in.at_park_pose = (estimate.x.head<3>() - settings_.safety.park_position).norm() <
                    settings_.safety.park_tolerance;
  in.reference_faded = parts_.shaper.at_neutral();
  in.command = pending_command_;
  in.fault = detect_fault(estimate);
  if (in.fault.cause == FaultCause::kNone) in.fault = shutdown_fault;
  estimate_trusted_ = estimator.calibrated() && estimate_trusted_for_stop(estimate);
  if (estimate_healthy(estimate)) {
    previous_update_ = estimate.x;
    previous_update_cycle_ = cycle_;
  }
  if (estimate_trusted_) {
    trusted_state_ = estimate.x;
    trusted_cycle_ = cycle_;
  }
  // A controlled stop needs every drive: none of their TPDOs timed out, each in operation enabled.
  // (Not every TPDO of this very cycle: a busy host answers late now and then, and the estimate
  // it plans from is already checked.)
  int silent = 0, answering_enabled = 0;
  for (int i = 0; i < drives_; ++i) {
    const auto j = static_cast<std::size_t>(i);
    if (parts_.master.node(j).pdo_timeout)
      ++silent;
    else if (parts_.master.feedback(j).state == drivers::cia402::State::kOperationEnabled)
      ++answering_enabled;
  }
  in.drives_answering = configured_ && answering_enabled == drives_;
  in.one_drive_silent = configured_ && silent == 1 && answering_enabled == drives_ - 1;
  in.controlled_stop_done = controlled_stop_done();
  const std::uint64_t transitions_before = supervisor_.transition_count();
  const DaemonState state_before = supervisor_.state();
  output_ = supervisor_.update(in, cycle_);
  if (pending_command_ != OperatorCommand::kNone) {
    acknowledge(
        pending_command_id_, output_.command_accepted,
        output_.command_accepted ? CycleEvent::Detail::kNone : CycleEvent::Detail::kNotAllowedNow);
    if (output_.command_accepted && pending_command_ == OperatorCommand::kFaultReset) {
      parts_.master.request_fault_reset();
      start_up_result_ = drivers::StartUpResult{};
      consecutive_qp_failures_ = 0;
    }
    pending_command_ = OperatorCommand::kNone;
  }
  for (std::uint64_t t = transitions_before; t < supervisor_.transition_count(); ++t) {
    const Transition& tr = supervisor_.transition(t);
    CycleEvent ev;
    ev.kind = CycleEvent::Kind::kTransition;
    ev.cycle = tr.cycle;
    ev.from = tr.from;
    ev.to = tr.to;
    ev.cause = tr.cause;
    ev.command = tr.command;
    if (tr.cause != FaultCause::kNone) {
      ev.source = supervisor_.active_fault().source;
      ev.code = supervisor_.active_fault().code;
      ev.reaction = supervisor_.reaction();
    }
    emit(ev);
  }
  command_drives(output_);
  if (output_.control != mode_ || supervisor_.state() != state_before) {
    const ControlMode from = mode_;
    mode_ = output_.control;
    if (from != mode_ || supervisor_.state() == DaemonState::kFaultStop)
      on_mode_change(from, mode_);
  }

  // Write: reference, feedback, setpoints.
  compute_and_send(output_, estimate);
  if (mode_ == ControlMode::kTrack || mode_ == ControlMode::kStop) ++playback_step_;
  write_telemetry(estimate);

  // Prepare the next cycle.
  preparation_us_ = 0.0;
  if (mpc_mode(mode_) && estimator.calibrated()) {
    const std::int64_t c0 = thread_cpu_ns();
    const std::int64_t t0 = monotonic_ns();
    parts_.controller.prepare();
    stats_.preparation_cpu.record(thread_cpu_ns() - c0);
    preparation_us_ = static_cast<double>(monotonic_ns() - t0) * kUs;
  }
  if (!was_start_up_) stats_.execution.record(monotonic_ns() - wakeup_ns);

  if (shutdown_requested_ && !shutdown_done_) {
    const DaemonState s = supervisor_.state();
    const bool braked = s == DaemonState::kFault && supervisor_.brake_delay_left() == 0;
    if (s == DaemonState::kDisabled || braked || s == DaemonState::kConnecting) {
      // Leave the drives disabled (from quick stop too) before the process ends; their own
      // watchdogs would quick-stop them anyway once our heartbeat stops.
      if (s == DaemonState::kFault && last_drive_command_ != DriveCommand::kDisable) {
        parts_.master.request_disable();
        last_drive_command_ = DriveCommand::kDisable;
      }
      shutdown_done_ = !configured_ || in.drives_disabled || ++shutdown_disable_cycles_ > 40;
      if (shutdown_done_) {
        CycleEvent ev;
        ev.kind = CycleEvent::Kind::kShutdownDone;
        ev.cycle = cycle_;
        emit(ev);
      }
    }
  }
  publish_status();
  previous_wakeup_ns_ = wakeup_ns;
  ++cycle_;
  progress_.store(cycle_, std::memory_order_relaxed);
  return !shutdown_done_;
}

}  // namespace cablecue::daemon
