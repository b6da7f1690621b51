#pragma once
/// @file
/// cablecued as an object (docs/architecture.md): builds every part from a validated Configuration,
/// runs the cycle on its SCHED_FIFO thread and the non-real-time threads around it, and is the
/// operator's CommandHandler.
///
/// Threads:
///  - cycle (SCHED_FIFO, verified): ControlCycle::run every period on absolute CLOCK_MONOTONIC
///    sleeps; touches nothing but the cycle's own lock-free rings and buffers;
///  - monitor: drains the cycle's events (transitions, faults, acknowledgements) into the log,
///    notifies systemd (READY once holding);
///  - watchdog: WATCHDOG=1 from a thread of its own, only while the cycle is healthy
///    (cycle_watchdog.hpp);
///  - calibration store: writes the calibration the cycle hands over (calibration_store.hpp);
///  - reference input (UDP), telemetry writer, command server: owned by their classes;
///  - the caller's thread: signals (SIGTERM → shutdown, SIGHUP → reload), see main.cpp.
/// Requests to the cycle from the non-real-time threads are serialised by a mutex on the
/// producer side only; the cycle never takes a lock.

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>

#include <nlohmann/json.hpp>

#include "cablecue/config/configuration.hpp"
#include "cablecue/config/live_settings.hpp"
#include "cablecue/daemon/command_server.hpp"
#include "cablecue/daemon/control_cycle.hpp"
#include "cablecue/daemon/cycle_stack.hpp"
#include "cablecue/daemon/journal.hpp"
#include "cablecue/drivers/can_bus.hpp"

namespace cablecue::daemon {

/// systemd notification (sd_notify), replaceable in tests.
/// The journal fields of a fault's message: FAULT_CAUSE, FAULT_CODE, FAULT_REACTION, and
/// FAULT_NODE (a drive's node id) or FAULT_CABLE (from 0) where the source is one.
std::vector<LogFields::Field> fault_journal_fields(FaultCause cause, int source, std::uint32_t code,
                                                   FaultReaction reaction);

class Notifier {
 public:
  virtual ~Notifier() = default;
  virtual void notify(const char* state) = 0;
  /// Watchdog period requested by the service manager, µs (0: none).
  virtual std::uint64_t watchdog_usec() = 0;
};
/// sd_notify(3) / sd_watchdog_enabled(3); harmless without systemd.
std::unique_ptr<Notifier> make_systemd_notifier();

/// What a request handed to the cycle came back with.
struct Acknowledgement {
  bool received = false;  ///< false: the cycle did not answer in time
  bool accepted = false;
  CycleEvent::Detail detail = CycleEvent::Detail::kNone;
  std::uint64_t posted_after_cycle = 0;  ///< cycles completed when the request was posted
  std::uint64_t applied_in_cycle = 0;    ///< the cycle that took it
  drivers::ObjectAccessResult access{};  ///< an sdo request's result
};

class Daemon final : public CommandHandler {
 public:
  /// `configuration` must have passed load_configuration; `config_path` is re-read on reload.
  Daemon(config::Configuration configuration, std::filesystem::path config_path,
         std::unique_ptr<Notifier> notifier);
  ~Daemon() override;
  Daemon(const Daemon&) = delete;
  Daemon& operator=(const Daemon&) = delete;

  /// Opens the bus, builds the parts, starts every thread. False with `error` (nothing left
  /// running) when something cannot be set up, e.g. SCHED_FIFO refused and not allowed to run
  /// without it.
  bool start(std::string& error);
  /// Asks the cycle to bring the platform to rest, disable the drives and end (SIGTERM).
  void request_shutdown();
  /// Waits until the cycle thread ended (true) or `timeout_s` passed (false).
  bool wait_until_ended(double timeout_s);
  bool cycle_ended() const { return cycle_ended_.load(); }
  /// Stops and joins every thread (after the cycle ended, or to abort).
  void stop();

  /// Re-reads the configuration file and hands the live settings to the cycle (SIGHUP and the
  /// `reload` command). Rejected whole, with the errors in `error`, when the file is invalid
  /// or changes a key that cannot change live; the running settings stay. One at a time
  /// (live_reload.hpp): a second caller waits for the first to finish.
  bool reload(std::string& error);
  /// The acknowledgement of the last successful reload (which cycle applied it).
  Acknowledgement last_reload() const;

  /// The operator's requests (command server thread).
  CommandReply handle(const CommandRequest& request, const PeerCredentials& peer) override;

  /// The status reply's data: state, fault, reference, estimate, drives, statistics, counters.
  nlohmann::json status_json();
  /// The final figures after the cycle ended (timing statistics, tracking errors): same form as
  /// status_json's "statistics" and "tracking", read from the joined cycle.
  nlohmann::json summary_json() const;

  /// The running configuration. Its live keys (controller weights, neutral position, input
  /// reference) change on a reload: read them only on a thread that cannot reload meanwhile.
  const config::Configuration& configuration() const { return configuration_; }
  /// The UDP port bound (with port 0 in the settings), 0 without UDP.
  std::uint16_t reference_port() const;

 private:
  void cycle_thread_main();
  void monitor_thread_main();
  void watchdog_thread_main(std::uint64_t watchdog_us);
  void log_event(const CycleEvent& event);
  /// Start-up, before the cycle runs: the stored calibration, when it is usable (absolute
  /// encoders, this machine), goes to the cycle; why not is logged.
  void adopt_stored_calibration();
  /// Monitor thread, on kStoreCalibration: hands the cycle's calibration to the store thread.
  void store_calibration_later(std::uint64_t cycle);
  /// Store thread: writes each calibration handed over (fsync can take long: not on the thread
  /// that sends WATCHDOG=1); errors logged.
  void store_thread_main();
  Acknowledgement post_and_wait(CycleRequest request, double timeout_s);
  /// sdo-read, sdo-write, nmt (daemon_drive_access.cpp): carried out by the cycle while the
  /// drives are disabled; the reply has the value or the drive's abort and its meaning.
  CommandReply handle_drive_access(const CommandRequest& request);

  /// Written after start only by reload(), and only its live keys, under reload_mutex_; the
  /// other threads (status_json on the command server's, the monitor, the store) read only keys
  /// that cannot change live, so they need no lock.
  config::Configuration configuration_;
  std::mutex reload_mutex_;  // one reload at a time (main thread's SIGHUP, command server)
  std::filesystem::path config_path_;
  std::unique_ptr<Notifier> notifier_;

  std::unique_ptr<drivers::CanBus> bus_;
  CycleStack stack_;  ///< master, drives, estimator, controller, predictor, shaper
  std::unique_ptr<ReferenceInput> udp_;
  std::unique_ptr<ReferencePlayback> playback_;
  std::unique_ptr<TelemetryWriter> telemetry_;
  std::unique_ptr<ControlCycle> cycle_;
  std::unique_ptr<CommandServer> server_;

  std::thread cycle_thread_;
  std::thread monitor_thread_;
  std::thread watchdog_thread_;  ///< feeds systemd's watchdog while the cycle is healthy
  std::thread store_thread_;
  std::mutex store_mutex_;
  std::condition_variable store_cv_;
  std::optional<std::pair<std::uint64_t, StoredCalibration>> store_pending_;  // under store_mutex_
  bool store_stop_ = false;                                                   // under store_mutex_
  std::atomic<bool> monitor_stop_{false};
  std::atomic<bool> cycle_abort_{false};
  std::atomic<bool> cycle_ended_{false};
  std::atomic<int> cycle_setup_{0};  // 0 pending, 1 ok, −1 failed
  std::string cycle_setup_message_;
  bool realtime_ = false;

  std::mutex post_mutex_;  // producers of cycle requests (non-real-time threads only)
  std::uint64_t next_request_id_ = 1;
  mutable std::mutex ack_mutex_;
  std::condition_variable ack_cv_;
  std::map<std::uint64_t, Acknowledgement> acks_;
  Acknowledgement last_reload_;  // under ack_mutex_

  std::mutex status_mutex_;  // one reader of the cycle's status buffer at a time
  std::atomic<bool> ready_notified_{false};
  std::atomic<int> last_state_{-1};
  bool calibrated_ = false;  // monitor thread: a kCalibrated event was seen
};

}  // namespace cablecue::daemon
