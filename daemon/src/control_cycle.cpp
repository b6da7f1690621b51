#include "cablecue/daemon/control_cycle.hpp"

#include <cmath>
#include <cstdlib>
#include <limits>
#include <stdexcept>

namespace cablecue::daemon {
namespace {

constexpr double kUs = 1e-3;  // ns → µs

bool moving_mode(ControlMode m) {
  return m != ControlMode::kOff;
}

/// Controlled by the MPC (the controlled stop runs without it).
bool mpc_mode(ControlMode m) {
  return m != ControlMode::kOff && m != ControlMode::kControlledStop;
}

SupervisorSettings with_silent_drive_brake_delay(SupervisorSettings s,
                                                 const drivers::CanSettings& can, double period_s) {
  s.silent_drive_brake_delay_cycles = silent_drive_brake_delay(
      can.drive_rpdo_timeout_ms, static_cast<int>(can.missing_pdo_fault_count), period_s);
  return s;
}

}  // namespace

ControlCycle::ControlCycle(CycleParts parts, const MachineParameters& machine,
                           const DaemonSettings& settings)
    : parts_(parts),
      machine_(machine),
      settings_(settings),
      drives_(parts.drives.drives()),
      supervisor_(with_silent_drive_brake_delay(settings.supervisor, parts.drives.settings(),
                                                parts.controller.sample_time())),
      monitor_(settings.safety, machine, parts.controller.settings()),
      mpc_(parts.controller, parts.predictor, parts.shaper),
      stop_(parts.controller, machine, settings.safety.controlled_stop),
      requests_(kRequestCapacity),
      events_(kEventCapacity) {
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
  machine_hash_ = machine_hash(machine);
  cueing_weights_ = parts.controller.weights();
  cueing_neutral_ = parts.controller.state_reference().head<3>();
}

void ControlCycle::start_up() noexcept {
  was_start_up_ = true;
  // Incremental encoders count from zero again when a drive restarts (a reboot, the NMT reset of
  // the start-up): offsets taken before do not hold any more.
  if (settings_.calibration.encoder == config::EncoderKind::kIncremental &&
      parts_.estimator.calibrated()) {
    parts_.estimator.forget_calibration();
    calibration_source_ = CalibrationSource::kNone;
    emit(CycleEvent::Kind::kCalibrationLost);
  }
  start_up_result_ = parts_.drives.start_up();
  if (start_up_result_.status == drivers::StartUpStatus::kOk) return;
  CycleEvent e;
  e.kind = CycleEvent::Kind::kStartUpFailed;
  e.cycle = cycle_;
  e.source = start_up_result_.node_id;
  e.code = static_cast<std::uint32_t>(start_up_result_.status);
  e.start_up = start_up_result_;
  emit(e);
}

void ControlCycle::estimate(const drivers::DrivesReading& reading) noexcept {
  estimator::StateEstimator& estimator = parts_.estimator;
  const bool configured = parts_.drives.configured();
  if (configured) {
    const WinchMeasurements& w = reading.winches;
    for (int i = 0; i < kCables; ++i)
      if ((w.fresh >> i) & 1u) force_measured_(i) = w.cable_force(i);
    measurements_.winches = w;
    measurements_.imu = reading.imu;
  }
  if (configured) calibrate(reading);  // `home`, or home_at_start: nothing else calibrates
  if (estimator.calibrated() && configured) (void)estimator.update(measurements_);
}

SupervisorInput ControlCycle::observe(const drivers::DrivesReading& reading,
                                      const estimator::StateEstimate& e) noexcept {
  const drivers::DrivesHealth& h = reading.health;
  const bool configured = parts_.drives.configured();
  const bool calibrated = parts_.estimator.calibrated();
  const Fault shutdown_fault = internal_commands();
  SupervisorInput in;
  in.drives_configured = !parts_.drives.needs_start_up();  // a rebooted drive: start up again
  in.drives_enabled = h.enabled == h.drives;
  in.drives_disabled = h.disabled == h.drives;
  in.platform_at_rest =
      calibrated && e.x.segment<3>(idx::kVelocity).norm() < settings_.safety.rest_velocity &&
      e.x.segment<3>(idx::kAngularVelocity).norm() < settings_.safety.rest_angular_velocity;
  in.at_park_pose =
      (e.x.head<3>() - settings_.safety.park_position).norm() < settings_.safety.park_tolerance;
  in.reference_faded = parts_.shaper.at_neutral();
  in.command = pending_command_;
  FaultMonitorInput f;
  f.cycle = cycle_;
  f.drives_configured = configured;
  f.start_up = start_up_result_;
  f.drives = &h;
  f.torque_applied =
      output_.drives == DriveCommand::kEnable && supervisor_.state() != DaemonState::kEnabling;
  f.consecutive_overruns = stats_.consecutive_overruns;
  f.consecutive_qp_failures = mpc_.consecutive_failures();
  f.consecutive_qp_iteration_caps = mpc_.consecutive_iteration_caps();
  f.qp_status = mpc_.feedback().qp_status;
  f.calibrated = calibrated;
  f.estimate = &e;
  f.measured_force = &force_measured_;
  f.fresh = reading.winches.fresh;
  in.fault = monitor_.check(f);
  if (in.fault.cause == FaultCause::kNone) in.fault = shutdown_fault;
  check_calibration(e, in);
  stop_.observe(e, calibrated, cycle_);
  // A controlled stop needs every drive: none of their TPDOs timed out, each in operation enabled.
  // (Not every TPDO of this very cycle: a busy host answers late now and then, and the estimate
  // it plans from is already checked.)
  in.drives_answering = configured && h.answering == h.drives;
  in.one_drive_silent = configured && h.silent == 1 && h.answering == h.drives - 1;
  in.controlled_stop_done = mode_ == ControlMode::kControlledStop && stop_.done(cycle_);
  return in;
}

void ControlCycle::supervise(const SupervisorInput& in) noexcept {
  const std::uint64_t transitions_before = supervisor_.transition_count();
  const DaemonState state_before = supervisor_.state();
  output_ = supervisor_.update(in, cycle_);
  if (pending_command_ != OperatorCommand::kNone) {
    CycleEvent::Detail refusal = CycleEvent::Detail::kNotAllowedNow;
    if (pending_command_ == OperatorCommand::kEnable && state_before == DaemonState::kDisabled)
      refusal = enable_refusal_;
    bool accepted = output_.command_accepted;
    const bool operator_command = pending_command_id_ != 0;
    // The brakes are never refused while the drives hold the platform: a disable the state
    // machine cannot take now (the platform moves) is carried out after a stop.
    const bool moving_state =
        state_before == DaemonState::kHolding || state_before == DaemonState::kRunning ||
        state_before == DaemonState::kStopping || state_before == DaemonState::kParking;
    if (operator_command && pending_command_ == OperatorCommand::kDisable && !accepted &&
        moving_state) {
      disable_after_stop_ = true;
      accepted = true;
    } else if (operator_command && accepted && disable_after_stop_ &&
               pending_command_ != OperatorCommand::kDisable) {
      end_disable_after_stop(true);  // the operator chose otherwise (start, park, stop)
    }
    acknowledge(pending_command_id_, accepted, accepted ? CycleEvent::Detail::kNone : refusal);
    if (output_.command_accepted && pending_command_ == OperatorCommand::kFaultReset) {
      parts_.drives.reset_faults();
      start_up_result_ = drivers::StartUpResult{};
      mpc_.clear_failures();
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
      if (tr.cause == FaultCause::kCalibrationMismatch)
        ev.value = figure(calibration_figures_, static_cast<CalibrationCheck>(ev.code));
      ev.reaction = supervisor_.reaction();
    }
    emit(ev);
  }
  store_calibration_after(state_before);
  if (output_.control != mode_ || supervisor_.state() != state_before) {
    const ControlMode from = mode_;
    mode_ = output_.control;
    if (from != mode_ || supervisor_.state() == DaemonState::kFaultStop)
      on_mode_change(from, mode_);
  }
}

ReferenceView ControlCycle::reference_view() noexcept {
  if (parts_.udp != nullptr) {
    // A run is on while tracking: its reference session is the first valid sender's.
    parts_.udp->run_session(mode_ == ControlMode::kTrack);
    return parts_.udp->latest(monotonic_ns());
  }
  const bool playing = mode_ == ControlMode::kTrack || mode_ == ControlMode::kStop;
  if (!playing || parts_.playback->finished(playback_step_)) return ReferenceView{};
  return parts_.playback->at(playback_step_);
}

void ControlCycle::accumulate_tracking() noexcept {
  const ReferenceView& view = record_.view;
  if (mode_ != ControlMode::kTrack || parts_.shaper.phase() != ShaperPhase::kTracking ||
      view.stale || view.columns < 1)
    return;
  tracking_.add(record_.output, Eigen::Map<const Output>(view.samples), cueing_weights_.output);
}

void ControlCycle::control_and_write(const estimator::StateEstimate& estimate,
                                     std::int64_t data_ready_ns) noexcept {
  const control::RtiController& mpc = parts_.controller;
  CycleRecord& r = record_;
  r.torque.setZero();
  r.view = reference_view();
  parts_.shaper.update(r.view, mode_ == ControlMode::kTrack);
  CableController* controller = nullptr;
  if (mpc_mode(output_.control) && parts_.estimator.calibrated()) {
    controller = &mpc_;
  } else {
    r.feedback_us = 0.0;
    mpc_.idle();  // an injection ends when the MPC stops (a fault, disabled)
    if (output_.control == ControlMode::kControlledStop) controller = &stop_;
  }
  if (controller != nullptr) {
    const CableCommand c = controller->step(estimate.x, parts_.shaper.current());
    if (controller == &mpc_) {
      stats_.feedback_cpu.record(mpc_.cpu_ns());
      r.feedback_us = static_cast<double>(mpc_.wall_ns()) * kUs;
    }
    r.torque = parts_.drives.winch().torque_setpoints_along(mpc.model(), c.forces, c.from, c.next,
                                                            mpc.sample_time());
  }
  if (injected_bad_setpoints_ > 0) {  // test hook: a non-finite set-point reaches the boundary
    r.torque(0) = std::numeric_limits<double>::quiet_NaN();
    --injected_bad_setpoints_;
  }
  // Shutting down from a fault: the drives were disabled on purpose (finish_shutdown).
  DriveCommand command = output_.drives;
  if (shutdown_requested_ && command == DriveCommand::kQuickStop &&
      parts_.drives.command() == DriveCommand::kDisable &&
      supervisor_.state() == DaemonState::kFault)
    command = DriveCommand::kDisable;
  const std::int64_t s0 = monotonic_ns();
  parts_.drives.write(r.torque, command);
  const std::int64_t sent = monotonic_ns();
  r.send_us = static_cast<double>(sent - s0) * kUs;
  if (moving_mode(output_.control) && data_ready_ns > 0) {
    stats_.feedback_latency.record(sent - data_ready_ns);
    r.feedback_latency_us = static_cast<double>(sent - data_ready_ns) * kUs;
  }
  r.output = output(mpc.model(), estimate.x, force_measured_);
  accumulate_tracking();
}

void ControlCycle::record(const estimator::StateEstimate& estimate) noexcept {
  CycleRecord& r = record_;
  r.cycle = cycle_;
  r.time_s = static_cast<double>(wakeup_ns_ - first_release_ns_) * 1e-9;
  r.state = supervisor_.state();
  r.fault = supervisor_.active_fault();
  r.period_us = static_cast<double>(wakeup_ns_ - previous_wakeup_ns_) * kUs;
  r.wakeup_latency_us = static_cast<double>(wakeup_ns_ - release_ns_) * kUs;
  r.overruns = stats_.overruns;
  r.phase = parts_.shaper.phase();
  r.gain = parts_.shaper.gain();
  r.reference = parts_.shaper.current();
  r.estimate = &estimate;
  const control::FeedbackResult& fb = mpc_.feedback();
  r.force_commanded = mode_ == ControlMode::kControlledStop ? stop_.forces()
                      : mpc_.feedback_valid()               ? fb.u0
                                                            : Input::Zero();
  r.force_measured = force_measured_;
  r.qp_status = fb.qp_status;
  r.qp_iterations = fb.qp_iterations;
  r.qp_fallback = fb.used_fallback;
  const bool mpc_ran = mode_ != ControlMode::kControlledStop && mpc_.feedback_valid();
  r.perceived_reference =
      mpc_ran ? parts_.controller.perceived_reference() : Output(Output::Zero());
  r.perceived_output = mpc_ran ? parts_.controller.perceived_output() : Output(Output::Zero());
  if (parts_.telemetry == nullptr) return;
  TelemetryRecord* t = parts_.telemetry->claim();
  if (t == nullptr) return;
  fill_telemetry(r, static_cast<double>(monotonic_ns() - wakeup_ns_) * kUs, *t);
  parts_.telemetry->commit();
}

std::int64_t ControlCycle::next_release(std::int64_t release_ns, std::int64_t end_ns,
                                        std::int64_t period_ns) noexcept {
  const std::int64_t next = release_ns + period_ns;
  if (was_start_up_) return end_ns + period_ns;
  if (end_ns <= next) {
    stats_.consecutive_overruns = 0;
    overrun_streak_.store(0, std::memory_order_relaxed);
    return next;
  }
  const std::int64_t skipped = (end_ns - next) / period_ns + 1;
  ++stats_.overruns;
  ++stats_.consecutive_overruns;
  overrun_streak_.store(stats_.consecutive_overruns, std::memory_order_relaxed);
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
  const bool previous_was_start_up = was_start_up_;
  was_start_up_ = false;
  if (!previous_was_start_up && cycle_ > 0) {
    stats_.wakeup_latency.record(wakeup_ns - release_ns);
    const std::int64_t period_ns = std::llround(parts_.controller.sample_time() * 1e9);
    stats_.period_jitter.record(std::abs(wakeup_ns - previous_wakeup_ns_ - period_ns));
  }
  ++stats_.cycles;
  apply_requests();

  // Read: drives up, SYNC, TPDOs; the estimate.
  drivers::WinchDrives& drives = parts_.drives;
  if (supervisor_.state() == DaemonState::kConnecting && drives.needs_start_up() &&
      start_up_result_.status == drivers::StartUpStatus::kOk) {
    start_up();
  }
  const std::int64_t b0 = monotonic_ns();
  const std::int64_t window_ns = static_cast<std::int64_t>(drives.settings().tpdo_window_us) * 1000;
  const drivers::DrivesReading& reading = drives.read(drives.now_ns() + window_ns);
  service_object_access();
  const std::int64_t e0 = monotonic_ns();
  record_.bus_us = static_cast<double>(e0 - b0) * kUs;
  estimate(reading);
  const estimator::StateEstimate& estimate = parts_.estimator.estimate();
  record_.estimate_us = static_cast<double>(monotonic_ns() - e0) * kUs;

  // Update: faults, the supervisor with the operator command of this cycle, the controller.
  const SupervisorInput in = observe(reading, estimate);
  supervise(in);
  const DaemonState state = supervisor_.state();
  drives_request_allowed_ = (state == DaemonState::kDisabled || state == DaemonState::kFault) &&
                            reading.health.powered == 0;

  // Write: reference, feedback, set-points; the record; the preparation of the next cycle.
  control_and_write(estimate, reading.data_ready_ns);
  if (mode_ == ControlMode::kTrack || mode_ == ControlMode::kStop) ++playback_step_;
  record(estimate);
  record_.preparation_us = 0.0;
  if (mpc_mode(mode_) && parts_.estimator.calibrated()) {
    const std::int64_t c0 = thread_cpu_ns();
    const std::int64_t t0 = monotonic_ns();
    parts_.controller.prepare();
    stats_.preparation_cpu.record(thread_cpu_ns() - c0);
    record_.preparation_us = static_cast<double>(monotonic_ns() - t0) * kUs;
  }
  if (!was_start_up_) stats_.execution.record(monotonic_ns() - wakeup_ns);

  finish_shutdown(in.drives_disabled);
  publish_status();
  previous_wakeup_ns_ = wakeup_ns;
  ++cycle_;
  progress_.store(cycle_, std::memory_order_relaxed);
  return !shutdown_done_;
}

}  // namespace cablecue::daemon
