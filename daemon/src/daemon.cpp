#include "cablecue/daemon/daemon.hpp"

#include <systemd/sd-daemon.h>

#include <chrono>
#include <cmath>
#include <cstring>
#include <optional>

#include <spdlog/spdlog.h>

#include "cablecue/daemon/cycle_watchdog.hpp"
#include "cablecue/daemon/live_reload.hpp"
#include "cablecue/drivers/socketcan_bus.hpp"
#include "cablecue/drivers/unix_link_bus.hpp"

namespace cablecue::daemon {
namespace {

using nlohmann::json;

class SystemdNotifier final : public Notifier {
 public:
  void notify(const char* state) override { (void)sd_notify(0, state); }
  std::uint64_t watchdog_usec() override {
    std::uint64_t usec = 0;
    return sd_watchdog_enabled(0, &usec) > 0 ? usec : 0;
  }
};

std::optional<OperatorCommand> operator_command(CommandKind kind) {
  switch (kind) {
    case CommandKind::kEnable:
      return OperatorCommand::kEnable;
    case CommandKind::kStart:
      return OperatorCommand::kStart;
    case CommandKind::kStop:
      return OperatorCommand::kStop;
    case CommandKind::kPark:
      return OperatorCommand::kPark;
    case CommandKind::kFaultReset:
      return OperatorCommand::kFaultReset;
    case CommandKind::kHome:
      return OperatorCommand::kHome;
    case CommandKind::kDisable:
      return OperatorCommand::kDisable;
    case CommandKind::kQuickStop:
      return OperatorCommand::kQuickStop;
    default:
      return std::nullopt;
  }
}

}  // namespace

std::unique_ptr<Notifier> make_systemd_notifier() {
  return std::make_unique<SystemdNotifier>();
}

Daemon::Daemon(config::Configuration configuration, std::filesystem::path config_path,
               std::unique_ptr<Notifier> notifier)
    : configuration_(std::move(configuration)),
      config_path_(std::move(config_path)),
      notifier_(notifier ? std::move(notifier) : make_systemd_notifier()) {}

Daemon::~Daemon() {
  stop();
}

std::uint16_t Daemon::reference_port() const {
  return udp_ ? udp_->port() : 0;
}

bool Daemon::start(std::string& error) {
  const config::Configuration& cfg = configuration_;
  const DaemonSettings& ds = cfg.daemon;
  const double sample_time = cfg.controller.sample_time;
  try {
    // Bus.
    if (cfg.can.backend == drivers::CanBackend::kSocketCan) {
      auto bus = std::make_unique<drivers::SocketCanBus>();
      const auto ids = drivers::master_receive_ids(cfg.can);
      const drivers::OpenStatus st = bus->open(cfg.can.interface, ids, cfg.can.send_failures_down);
      if (st != drivers::OpenStatus::kOk) {
        error = "can.interface " + cfg.can.interface + ": " + to_string(st) + " (" +
                std::strerror(bus->os_error()) + ")";
        return false;
      }
      bus_ = std::move(bus);
    } else {
      auto bus = std::make_unique<drivers::UnixLinkBus>();
      if (bus->open(cfg.can.unix_link_path, cfg.can.send_failures_down) !=
          drivers::OpenStatus::kOk) {
        error = "can.unix_link_path " + cfg.can.unix_link_path + ": cannot connect to the hub";
        return false;
      }
      bus_ = std::move(bus);
    }
    if (!build_cycle_stack(*bus_, cfg, ds.reference.fade_time, stack_, error)) return false;
    if (ds.reference.source == ReferenceSourceKind::kUdp) {
      ReferenceInputSettings in = ds.reference.input;
      in.sample_time = sample_time;
      udp_ = std::make_unique<ReferenceInput>(in);
      if (stack_.predictor->needs_future())
        spdlog::warn(
            "controller.prediction {} uses the future of the reference: with UDP input "
            "it has only the horizon the sender sends",
            cfg.controller.prediction);
    } else {
      playback_ = std::make_unique<ReferencePlayback>();
      std::string e;
      if (!playback_->load(ds.reference.playback_file, sample_time, ds.reference.input.bounds,
                           ds.reference.playback_loop, stack_.controller->horizon() + 1, e)) {
        error = "daemon.reference.playback_file: " + e;
        return false;
      }
    }
    telemetry_ = std::make_unique<TelemetryWriter>(ds.telemetry);
    CycleParts parts{*stack_.drives, *stack_.estimator, *stack_.controller, *stack_.predictor,
                     *stack_.shaper, udp_.get(),        playback_.get(),    telemetry_.get()};
    cycle_ = std::make_unique<ControlCycle>(parts, cfg.machine, ds);
    adopt_stored_calibration();
  } catch (const std::exception& e) {
    error = std::string("set-up failed: ") + e.what();
    return false;
  }

  std::string e;
  if (!telemetry_->start(e)) {
    error = "daemon.telemetry: " + e;
    return false;
  }
  if (udp_ && !udp_->start(e)) {
    error = "daemon.reference: " + e;
    stop();
    return false;
  }
  server_ = std::make_unique<CommandServer>(ds.command, *this);
  if (!server_->start(e)) {
    error = "daemon.command: " + e;
    stop();
    return false;
  }
  cycle_thread_ = std::thread([this] { cycle_thread_main(); });
  while (cycle_setup_.load() == 0) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  if (cycle_setup_.load() < 0) {
    error = cycle_setup_message_;
    stop();
    return false;
  }
  spdlog::info("cycle thread: {}", cycle_setup_message_);
  store_thread_ = std::thread([this] { store_thread_main(); });
  monitor_thread_ = std::thread([this] { monitor_thread_main(); });
  if (const std::uint64_t watchdog_us = notifier_->watchdog_usec(); watchdog_us > 0)
    watchdog_thread_ = std::thread([this, watchdog_us] { watchdog_thread_main(watchdog_us); });
  return true;
}

void Daemon::adopt_stored_calibration() {
  const DaemonSettings& ds = configuration_.daemon;
  const std::string homing =
      "home the platform at daemon.calibration_position (cablecuectl home) before enabling";
  const CalibrationLoadResult loaded = load_calibration(ds.state_directory, configuration_.machine);
  std::string why;
  if (!usable_at_start(loaded, ds.calibration.encoder, why)) {
    spdlog::warn("{}: {}", why, homing);
  } else if (!cycle_->adopt_calibration(loaded.value)) {
    spdlog::warn("stored calibration {} rejected by the estimator; {}",
                 calibration_file(ds.state_directory).string(), homing);
  } else {
    const State& x = loaded.value.pose;
    spdlog::info(
        "calibration read from {} (stored at [{:.4f}, {:.4f}, {:.4f}] m); it is checked "
        "against the load cells before every enable",
        calibration_file(ds.state_directory).string(), x(0), x(1), x(2));
    return;
  }
  if (ds.calibration.home_at_start)
    spdlog::warn(
        "daemon.calibration.home_at_start: homing at daemon.calibration_position as soon "
        "as the drives answer (test benches only)");
}

void Daemon::store_calibration_later(std::uint64_t cycle) {
  {
    std::lock_guard lock(store_mutex_);
    store_pending_.emplace(cycle, cycle_->calibration_to_store());  // a newer one replaces it
  }
  store_cv_.notify_one();
}

void Daemon::store_thread_main() {
  const std::filesystem::path& dir = configuration_.daemon.state_directory;
  std::unique_lock lock(store_mutex_);
  while (true) {
    store_cv_.wait(lock, [this] { return store_pending_.has_value() || store_stop_; });
    if (!store_pending_) break;  // stopping, nothing left to write
    const auto [cycle, c] = *store_pending_;
    store_pending_.reset();
    lock.unlock();
    std::string error;
    if (!store_calibration(dir, c, error))
      spdlog::error("cycle {}: calibration not stored: {}", cycle, error);
    else
      spdlog::info("cycle {}: calibration stored in {} (platform at [{:.4f}, {:.4f}, {:.4f}] m)",
                   cycle, calibration_file(dir).string(), c.pose(0), c.pose(1), c.pose(2));
    lock.lock();
  }
}

void Daemon::cycle_thread_main() {
  const RealtimeSetup rt = prepare_realtime_thread(configuration_.daemon.realtime);
  cycle_setup_message_ = rt.message;
  realtime_ = rt.realtime;
  if (!rt.ok) {
    cycle_ended_ = true;
    cycle_setup_ = -1;
    return;
  }
  cycle_->set_realtime(rt.realtime);
  cycle_setup_ = 1;
  const auto period =
      static_cast<std::int64_t>(std::llround(configuration_.controller.sample_time * 1e9));
  std::int64_t release = monotonic_ns() + period;
  while (!cycle_abort_.load(std::memory_order_relaxed)) {
    sleep_until_ns(release);
    const std::int64_t wakeup = monotonic_ns();
    if (!cycle_->run(release, wakeup)) break;
    release = cycle_->next_release(release, monotonic_ns(), period);
  }
  cycle_ended_ = true;
}

namespace {

/// What a fault's source is: a drive's node id, a cable (from 0), or neither.
enum class SourceKind { kNone, kNode, kCable };
SourceKind source_kind(FaultCause cause) {
  switch (cause) {
    case FaultCause::kStartUpFailed:
    case FaultCause::kDriveHeartbeatLost:
    case FaultCause::kDriveEmergency:
    case FaultCause::kDriveFault:
    case FaultCause::kPdoMissing:
    case FaultCause::kDriveRebooted:
    case FaultCause::kDriveStateUnexpected:
    case FaultCause::kSetpointInvalid:
      return SourceKind::kNode;
    case FaultCause::kEstimatorResidual:
    case FaultCause::kSensorOutOfRange:
    case FaultCause::kCableForceOutOfBounds:
    case FaultCause::kCableRedundancyLost:
    case FaultCause::kCalibrationMismatch:
      return SourceKind::kCable;
    default:
      return SourceKind::kNone;
  }
}

}  // namespace

std::vector<LogFields::Field> fault_journal_fields(FaultCause cause, int source, std::uint32_t code,
                                                   FaultReaction reaction) {
  std::vector<LogFields::Field> f{{"FAULT_CAUSE", to_string(cause)},
                                  {"FAULT_CODE", std::to_string(code)},
                                  {"FAULT_REACTION", to_string(reaction)}};
  const SourceKind kind = source_kind(cause);
  if (kind == SourceKind::kNode && source > 0) f.emplace_back("FAULT_NODE", std::to_string(source));
  if (kind == SourceKind::kCable && source >= 0)
    f.emplace_back("FAULT_CABLE", std::to_string(source));
  return f;
}

void Daemon::log_event(const CycleEvent& ev) {
  std::optional<LogFields> fields;
  if (ev.kind == CycleEvent::Kind::kTransition) {
    std::vector<LogFields::Field> f{{"DAEMON_STATE", to_string(ev.to)}};
    if (ev.cause != FaultCause::kNone)
      for (auto& x : fault_journal_fields(ev.cause, ev.source, ev.code, ev.reaction))
        f.push_back(std::move(x));
    fields.emplace(std::move(f));
  } else if (ev.kind == CycleEvent::Kind::kStartUpFailed) {
    fields.emplace(fault_journal_fields(FaultCause::kStartUpFailed, ev.source, ev.code,
                                        FaultReaction::kQuickStop));
  }
  switch (ev.kind) {
    case CycleEvent::Kind::kTransition:
      if (ev.cause == FaultCause::kCalibrationMismatch) {
        const config::CalibrationSettings& t = configuration_.daemon.calibration;
        const auto check = static_cast<CalibrationCheck>(ev.code);
        std::string what;
        if (check == CalibrationCheck::kForce)
          what = fmt::format(
              "the load cells' force is {:.0f} N off the static equilibrium at "
              "the believed pose (daemon.calibration.force_tolerance {:.0f} N)",
              ev.value, t.force_tolerance);
        else if (check == CalibrationCheck::kMoment)
          what = fmt::format(
              "the load cells' moment is {:.0f} N m off the static equilibrium at "
              "the believed pose (daemon.calibration.moment_tolerance {:.0f} N m)",
              ev.value, t.moment_tolerance);
        else
          what = fmt::format(
              "the cable lengths fit no pose: RMS residual {:.2f} mm, cable {} "
              "differs most (daemon.calibration.residual_max {:.2f} mm)",
              ev.value * 1e3, ev.source + 1, t.residual_max * 1e3);
        spdlog::error(
            "cycle {}: {} -> {}: fault calibration_mismatch: {}; drives not enabled, "
            "home the platform again (cablecuectl home)",
            ev.cycle, to_string(ev.from), to_string(ev.to), what);
      } else if (ev.cause != FaultCause::kNone) {
        spdlog::error("cycle {}: {} -> {}: fault {} (source {}, code 0x{:x}), reaction {}",
                      ev.cycle, to_string(ev.from), to_string(ev.to), to_string(ev.cause),
                      ev.source, ev.code, to_string(ev.reaction));
      } else if (ev.command != OperatorCommand::kNone) {
        spdlog::info("cycle {}: {} -> {} (command {})", ev.cycle, to_string(ev.from),
                     to_string(ev.to), to_string(ev.command));
      } else {
        spdlog::info("cycle {}: {} -> {}", ev.cycle, to_string(ev.from), to_string(ev.to));
      }
      last_state_ = static_cast<int>(ev.to);
      break;
    case CycleEvent::Kind::kAcknowledge: {
      {
        std::lock_guard lock(ack_mutex_);
        acks_[ev.id] = Acknowledgement{true, ev.accepted, ev.detail, 0, ev.cycle, ev.access};
      }
      ack_cv_.notify_all();
      break;
    }
    case CycleEvent::Kind::kCalibrationLost:
      calibrated_ = false;
      spdlog::warn(
          "cycle {}: the drives start up again and their encoders are incremental "
          "(daemon.calibration.encoder): the calibration is lost; home the platform "
          "at daemon.calibration_position (cablecuectl home) before enabling",
          ev.cycle);
      break;
    case CycleEvent::Kind::kStartUpFailed:
      spdlog::error("cycle {}: drive start-up failed: {} ({})", ev.cycle,
                    drivers::describe(ev.start_up),
                    drivers::to_string(static_cast<drivers::StartUpStatus>(ev.code)));
      break;
    case CycleEvent::Kind::kCalibrated:
      calibrated_ = true;
      if (static_cast<CalibrationSource>(ev.code) == CalibrationSource::kStored)
        spdlog::info("encoders calibrated from the stored calibration");
      else
        spdlog::info("cycle {}: encoders calibrated at daemon.calibration_position ({})", ev.cycle,
                     to_string(static_cast<CalibrationSource>(ev.code)));
      break;
    case CycleEvent::Kind::kStoreCalibration:
      store_calibration_later(ev.cycle);
      break;
    case CycleEvent::Kind::kPlaybackEnded:
      spdlog::info("cycle {}: reference playback ended: stopping", ev.cycle);
      break;
    case CycleEvent::Kind::kShutdownDone:
      spdlog::info("cycle {}: drives disabled, cycle ends", ev.cycle);
      break;
  }
}

void Daemon::watchdog_thread_main(std::uint64_t watchdog_us) {
  // Nothing else on this thread: no logging, no lock the logger holds.
  CycleWatchdog dog(static_cast<std::int64_t>(watchdog_us) * 1000,
                    std::llround(configuration_.controller.sample_time * 1e9),
                    static_cast<std::uint64_t>(configuration_.daemon.safety.overrun_cycles));
  while (!monitor_stop_.load()) {
    if (dog.poll(monotonic_ns(), cycle_->progress(), cycle_->overrun_streak(), cycle_ended_.load()))
      notifier_->notify("WATCHDOG=1");
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
}

void Daemon::monitor_thread_main() {
  bool enable_requested = false;
  std::optional<std::chrono::steady_clock::time_point> disabled_since;
  CycleEvent ev;
  while (!monitor_stop_.load()) {
    while (cycle_->next_event(ev)) log_event(ev);
    const int state = last_state_.load();
    const bool disabled = state == static_cast<int>(DaemonState::kDisabled);
    if (disabled && !disabled_since) disabled_since = std::chrono::steady_clock::now();
    // home_at_start calibrates with the first complete reading: give it a moment.
    const bool calibration_due =
        configuration_.daemon.calibration.home_at_start && disabled_since &&
        std::chrono::steady_clock::now() - *disabled_since < std::chrono::seconds(5);
    if (!enable_requested && configuration_.daemon.enable_at_start && disabled && !calibrated_ &&
        !calibration_due) {
      // Nothing to enable with: the service is up, the operator homes and enables.
      enable_requested = true;
      spdlog::warn(
          "daemon.enable_at_start: not enabled, no trusted calibration (cablecuectl "
          "home, then cablecuectl enable)");
      if (!ready_notified_) {
        ready_notified_ = true;
        notifier_->notify("READY=1\nSTATUS=disabled: not calibrated");
        spdlog::info("ready (disabled, not calibrated)");
      }
    }
    if (!enable_requested && configuration_.daemon.enable_at_start && disabled && calibrated_) {
      enable_requested = true;
      CycleRequest r;
      r.kind = CycleRequest::Kind::kOperator;
      r.command = OperatorCommand::kEnable;
      std::lock_guard lock(post_mutex_);
      (void)cycle_->post(r);  // id 0: internal
    }
    const auto ready_state =
        configuration_.daemon.enable_at_start ? DaemonState::kHolding : DaemonState::kDisabled;
    if (!ready_notified_ && state == static_cast<int>(ready_state)) {
      ready_notified_ = true;
      notifier_->notify("READY=1\nSTATUS=holding");
      spdlog::info("ready ({})", to_string(ready_state));
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  while (cycle_->next_event(ev)) log_event(ev);
}

Acknowledgement Daemon::post_and_wait(CycleRequest request, double timeout_s) {
  std::uint64_t posted_after = 0;
  {
    std::lock_guard lock(post_mutex_);
    request.id = next_request_id_++;
    if (!cycle_ || cycle_ended_.load()) return Acknowledgement{};
    posted_after = cycle_->progress();
    if (!cycle_->post(request)) return Acknowledgement{};
  }
  std::unique_lock lock(ack_mutex_);
  const bool got = ack_cv_.wait_for(lock, std::chrono::duration<double>(timeout_s),
                                    [&] { return acks_.count(request.id) > 0; });
  if (!got) return Acknowledgement{};
  Acknowledgement a = acks_[request.id];
  acks_.erase(request.id);
  a.posted_after_cycle = posted_after;
  return a;
}

void Daemon::request_shutdown() {
  CycleRequest r;
  r.kind = CycleRequest::Kind::kShutdown;
  std::lock_guard lock(post_mutex_);
  if (cycle_) (void)cycle_->post(r);
}

bool Daemon::wait_until_ended(double timeout_s) {
  const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (!cycle_ended_.load()) {
    if (std::chrono::steady_clock::now() > until) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return true;
}

void Daemon::stop() {
  cycle_abort_ = true;
  if (cycle_thread_.joinable()) cycle_thread_.join();
  monitor_stop_ = true;
  if (monitor_thread_.joinable()) monitor_thread_.join();
  if (watchdog_thread_.joinable()) watchdog_thread_.join();
  if (store_thread_.joinable()) {  // after the monitor: the last calibration is written first
    {
      std::lock_guard lock(store_mutex_);
      store_stop_ = true;
    }
    store_cv_.notify_one();
    store_thread_.join();
  }
  if (server_) server_->stop();
  if (udp_) udp_->stop();
  if (telemetry_) telemetry_->stop();
}

bool Daemon::reload(std::string& error) {
  Acknowledgement a;
  const auto hand_over = [&](const config::LiveSettings& live) -> std::string {
    CycleRequest r;
    r.kind = CycleRequest::Kind::kLiveSettings;
    r.weights = control::CostWeightsUpdate::all(live.weights);
    r.neutral_position = live.neutral_position;
    r.input_reference = live.input_reference;
    r.uniform_input_reference_kN = live.uniform_input_reference_kN;
    a = post_and_wait(r, 2.0);
    if (!a.received) return "the cycle did not take the new settings (not running?)";
    if (!a.accepted) return to_string(a.detail);
    std::lock_guard lock(ack_mutex_);
    last_reload_ = a;
    return {};
  };
  if (!reload_live_settings(config_path_, configuration_, reload_mutex_, hand_over, error))
    return false;
  spdlog::info("reload: live settings applied in cycle {} (posted after cycle {})",
               a.applied_in_cycle, a.posted_after_cycle);
  return true;
}

Acknowledgement Daemon::last_reload() const {
  std::lock_guard lock(ack_mutex_);
  return last_reload_;
}

CommandReply Daemon::handle(const CommandRequest& request, const PeerCredentials& peer) {
  // The command server checked the peer's role and journals the outcome (command_server.hpp).
  (void)peer;
  if (request.kind == CommandKind::kStatus) return CommandReply::success(status_json());
  if (request.kind == CommandKind::kReload) {
    std::string error;
    notifier_->notify("RELOADING=1");
    const bool ok = reload(error);
    notifier_->notify("READY=1");
    if (!ok) return CommandReply::failure("reload rejected: " + error);
    return CommandReply::success();
  }
  if (request.kind == CommandKind::kSdoRead || request.kind == CommandKind::kSdoWrite ||
      request.kind == CommandKind::kNmt)
    return handle_drive_access(request);
  CycleRequest r;
  if (request.kind == CommandKind::kInject) {
    if (!configuration_.daemon.command.allow_fault_injection)
      return CommandReply::failure(
          "inject refused: fault injection is off (daemon.command.allow_fault_injection: false)");
    const FaultInjection& f = request.injection;
    if (f.qp_failures > 0) {
      r.kind = CycleRequest::Kind::kInjectQpFailures;
      r.count = f.qp_failures;
    } else if (f.bad_setpoints > 0) {
      r.kind = CycleRequest::Kind::kInjectBadSetpoints;
      r.count = f.bad_setpoints;
    } else if (f.iteration_caps > 0) {
      r.kind = CycleRequest::Kind::kInjectIterationCaps;
      r.count = f.iteration_caps;
    } else {
      r.kind = CycleRequest::Kind::kInjectStall;
      r.count = f.stall_us;
      r.repeat = f.stall_cycles;
    }
  } else if (request.kind == CommandKind::kSetWeights) {
    r.kind = CycleRequest::Kind::kWeights;
    r.weights = request.weights;
  } else if (const auto command = operator_command(request.kind)) {
    r.kind = CycleRequest::Kind::kOperator;
    r.command = *command;
  } else {
    return CommandReply::failure(std::string("unsupported command ") + to_string(request.kind));
  }
  const Acknowledgement a = post_and_wait(r, 2.0);
  if (!a.received) return CommandReply::failure("the control cycle did not answer");
  if (!a.accepted) {
    const int state = last_state_.load();
    return CommandReply::failure(
        std::string(to_string(request.kind)) + " refused: " + to_string(a.detail) +
        (state >= 0 ? std::string(" (state ") + to_string(static_cast<DaemonState>(state)) + ")"
                    : std::string()));
  }
  return CommandReply::success({{"state", status_json()["state"]}});
}

}  // namespace cablecue::daemon
