#pragma once
/// @file
/// One control cycle of cablecued (docs/architecture.md), as a read → update → write step that the
/// cycle thread calls once per period, over small named parts:
///
///   requests (operator commands, weights, live settings) at the cycle boundary
///   → read: the winch drives (drivers::WinchDrives: SYNC, TPDOs within the window, SI units,
///     one health) → state estimate
///   → update: fault monitor (FaultMonitor) → supervisor (Supervisor) → reference (source,
///     shaper) → controller (CableController: the MPC or the controlled stop)
///   → write: torques in N·m and the drive command to the drives → the cycle record
///     (CycleRecord, for telemetry and status) → RTI preparation for the next cycle.
///
/// Everything is sized in the constructor; `run()` allocates nothing, throws nothing and logs
/// nothing. What other threads need leaves through lock-free structures only: `CycleEvent`s
/// (transitions, faults, acknowledgements) through an SPSC ring for the logger, a
/// `CycleStatus` snapshot through a triple buffer for the status command, telemetry records
/// through the telemetry ring. Requests come in through an SPSC ring (`post`, one producer).

#include <array>
#include <atomic>
#include <cstdint>
#include <memory>

#include "cablecue/config/daemon_settings.hpp"
#include "cablecue/daemon/calibration_store.hpp"
#include "cablecue/control/reference_prediction.hpp"
#include "cablecue/control/rti_controller.hpp"
#include "cablecue/control/tracking_error.hpp"
#include "cablecue/daemon/cable_controller.hpp"
#include "cablecue/daemon/cycle_record.hpp"
#include "cablecue/daemon/fault_monitor.hpp"
#include "cablecue/daemon/realtime.hpp"
#include "cablecue/daemon/reference_input.hpp"
#include "cablecue/daemon/supervisor.hpp"
#include "cablecue/daemon/telemetry.hpp"
#include "cablecue/drivers/winch_drives.hpp"
#include "cablecue/estimator/state_estimator.hpp"

namespace cablecue::daemon {

using config::DaemonSettings;

/// A request to the cycle thread; applied at the start of the next cycle.
struct CycleRequest {
  enum class Kind : std::uint8_t {
    kOperator,          ///< `command`
    kWeights,           ///< `weights` (only the given diagonals change)
    kLiveSettings,      ///< `weights` (all four), `neutral_position`, `input_reference` (SIGHUP)
    kShutdown,          ///< stop the platform safely, disable the drives, then end the loop
    kInjectQpFailures,  ///< test hook: the next `count` QPs count as failed
    kInjectStall,       ///< test hook: busy-wait `count` µs in each of the next `repeat` cycles
    kInjectBadSetpoints,   ///< test hook: drive 1's torque is NaN in the next `count` cycles
    kInjectIterationCaps,  ///< test hook: the next `count` QPs count as ended at the cap
    /// An engineer's SDO access `access` (cablecuectl sdo), only while the drives are disabled;
    /// acknowledged when it has ended, with its result.
    kObjectAccess,
    /// An engineer's NMT command `nmt` to `nmt_node` (0: every drive), only while the drives
    /// are disabled.
    kNmt,
  };
  Kind kind = Kind::kOperator;
  std::uint64_t id = 0;  ///< echoed in the acknowledgement
  OperatorCommand command = OperatorCommand::kNone;
  control::CostWeightsUpdate weights{};
  Vector3 neutral_position = Vector3::Zero();
  control::InputReferenceMode input_reference = control::InputReferenceMode::kStaticEquilibrium;
  double uniform_input_reference_kN = 5.0;
  std::uint32_t count = 0;
  std::uint32_t repeat = 1;
  drivers::ObjectAccess access{};
  drivers::canopen::NmtCommand nmt = drivers::canopen::NmtCommand::kStart;
  std::uint8_t nmt_node = 0;
};

/// What the cycle tells the non-real-time side (logged there).
struct CycleEvent {
  enum class Kind : std::uint8_t {
    kTransition,     ///< from → to, with cause or command
    kAcknowledge,    ///< request `id` accepted or refused (`detail` says why when refused)
    kStartUpFailed,  ///< start_up result in `code` (StartUpStatus) for node `source`
    kCalibrated,     ///< the estimator has a trusted calibration (`code`: CalibrationSource)
    /// The drives restarted with incremental encoders: the calibration is dropped, home again.
    kCalibrationLost,
    /// A calibration to keep (a disable at rest, a homing): calibration_to_store() has it; the
    /// non-real-time side writes the file.
    kStoreCalibration,
    kPlaybackEnded,  ///< the played-back file ended: stop requested
    kShutdownDone,   ///< the drives are disabled; the loop ends
  };
  enum class Detail : std::uint8_t {
    kNone,
    kNotAllowedNow,   ///< the state machine refused the operator command
    kInvalidWeights,  ///< weights not finite / negative / zero input weight
    kInvalidNeutral,  ///< neutral position outside the box or without static forces
    kBusy,            ///< another operator command is waiting for this cycle
    kNotWhileCueing,  ///< weights and live settings change only in holding or running
    kNotCalibrated,   ///< enable: no trusted calibration (home the platform)
    kEstimateUnhealthy,    ///< enable: the estimate is not healthy now
    kCalibrationMismatch,  ///< enable: the plausibility check failed (fault calibration_mismatch)
    kHomingFailed,         ///< home: the readings of this cycle cannot calibrate (not all fresh,
                           ///< a load cell out of range)
    kDrivesNotDisabled,    ///< sdo/nmt: only in disabled or fault, with no drive powered
    kUnknownNode,          ///< sdo/nmt: the node is not one of can.node_ids
  };
  Kind kind = Kind::kTransition;
  std::uint64_t cycle = 0;
  std::uint64_t id = 0;
  bool accepted = true;
  Detail detail = Detail::kNone;
  DaemonState from = DaemonState::kConnecting;
  DaemonState to = DaemonState::kConnecting;
  FaultCause cause = FaultCause::kNone;
  FaultReaction reaction = FaultReaction::kQuickStop;  ///< for fault transitions
  OperatorCommand command = OperatorCommand::kNone;
  int source = -1;
  std::uint32_t code = 0;
  /// calibration_mismatch: the figure that differs (N, N m or m, by `code`: CalibrationCheck).
  double value = 0.0;
  /// kStartUpFailed: what failed (node, object, abort, expected and got), for the log.
  drivers::StartUpResult start_up{};
  /// kAcknowledge of a kObjectAccess request: its result.
  drivers::ObjectAccessResult access{};
};
const char* to_string(CycleEvent::Detail detail);

/// Where the estimator's calibration came from.
enum class CalibrationSource : std::uint8_t {
  kNone,           ///< not calibrated: enable is refused
  kStored,         ///< the stored file, read at start-up (multi-turn absolute encoders)
  kHomed,          ///< `home` at daemon.calibration_position
  kHomedAtStart,   ///< daemon.calibration.home_at_start (test benches)
};
const char* to_string(CalibrationSource source);

/// What the plausibility check before an enable compared (the fault code of
/// calibration_mismatch).
enum class CalibrationCheck : std::uint32_t {
  kPassed = 0,
  kForce = 1,     ///< Σ load-cell forces off the static equilibrium at the believed pose
  kMoment = 2,    ///< their moment about the centre of mass off it
  kResidual = 3,  ///< the forward kinematics' RMS length residual
};

/// The plausibility figures at the believed pose x̂ (at rest): e = W(x̂) f_measured − w_static(x̂).
struct CalibrationFigures {
  double force_error_N = 0.0;     ///< ‖e_force‖
  double moment_error_Nm = 0.0;   ///< ‖e_moment‖
  double residual_m = 0.0;        ///< the estimate's RMS length residual
};
/// The figure `check` compares (0 for kPassed).
double figure(const CalibrationFigures& figures, CalibrationCheck check);
/// The figures for the estimate `e` and the measured forces (N). Allocates nothing.
CalibrationFigures calibration_figures(const RobotModel& model, const estimator::StateEstimate& e,
                                       const Input& measured_force);

/// mean, p99, max of a LatencyHistogram, µs.
struct LatencySummary {
  double mean = 0.0;
  double p99 = 0.0;
  double max = 0.0;
  std::uint64_t count = 0;
};
LatencySummary summarize(const LatencyHistogram& histogram);

/// Per drive, for status: the boundary's diagnostics and what the cycle measured and sent.
struct DriveStatus : drivers::DriveDiagnostics {
  double cable_force_N = 0.0;
  double torque_setpoint_Nm = 0.0;
};

/// A consistent snapshot of the cycle for the status command (trivially copyable).
struct CycleStatus {
  std::uint64_t cycle = 0;
  double time_s = 0.0;
  DaemonState state = DaemonState::kConnecting;
  Fault fault;
  FaultReaction reaction = FaultReaction::kQuickStop;  ///< to `fault`, when there is one
  std::uint64_t transitions = 0;
  // Reference.
  ReferenceSource reference_source = ReferenceSource::kNone;
  ShaperPhase reference_phase = ShaperPhase::kNeutral;
  double reference_gain = 0.0;
  double reference_age_s = 0.0;
  bool reference_stale = true;
  std::uint64_t reference_sequence = 0;
  // Estimate.
  bool calibrated = false;
  CalibrationSource calibration_source = CalibrationSource::kNone;
  CalibrationFigures calibration_figures;  ///< of the latest cycle in disabled (calibrated)
  estimator::EstimatorStatus estimator_status = estimator::EstimatorStatus::kNotCalibrated;
  estimator::EstimatorFaults estimator_faults = 0;
  double estimator_residual = 0.0;
  std::uint64_t estimator_warnings = 0;  ///< cycles with only too-few-cables / rate mismatch
  State estimated_state = State::Zero();
  // Controller.
  qp::QpStatus qp_status = qp::QpStatus::kSolved;
  int qp_iterations = 0;
  std::uint64_t qp_fallbacks = 0;
  std::uint64_t qp_solved = 0;
  std::uint64_t qp_max_iterations = 0;
  control::CostWeights weights{};
  Vector3 neutral_position = Vector3::Zero();
  control::TrackingErrors tracking;
  // Drives and bus.
  std::array<DriveStatus, 16> drives{};
  int drive_count = 0;
  drivers::BusState bus_state = drivers::BusState::kActive;
  drivers::MasterStatistics master{};
  // Timing (summaries refreshed once a second).
  std::uint64_t overruns = 0;
  std::uint64_t missed_releases = 0;
  LatencySummary wakeup_latency, period_jitter, execution, feedback_latency, preparation_cpu,
      feedback_cpu;
  bool realtime = false;
  bool shutdown_done = false;
};

/// The parts a cycle works with; all owned by the daemon and alive for the cycle's life.
struct CycleParts {
  drivers::WinchDrives& drives;
  estimator::StateEstimator& estimator;
  control::RtiController& controller;
  control::ReferencePredictor& predictor;
  ReferenceShaper& shaper;
  ReferenceInput* udp = nullptr;                // the UDP source, or
  const ReferencePlayback* playback = nullptr;  // the played-back file
  TelemetryWriter* telemetry = nullptr;         // may be null (tests)
};

class ControlCycle {
 public:
  static constexpr std::size_t kRequestCapacity = 64;
  static constexpr std::size_t kEventCapacity = 1024;

  /// Sizes everything. Throws std::invalid_argument (set-up only) when the parts do not fit
  /// together (drive count, sample times, horizon of the shaper).
  ControlCycle(CycleParts parts, const MachineParameters& machine, const DaemonSettings& settings);

  /// One cycle released at `release_ns` (CLOCK_MONOTONIC) and woken at `wakeup_ns`. In state
  /// connecting it runs the (blocking) start-up of the drives. Returns false once a shutdown has
  /// completed (drives disabled).
  bool run(std::int64_t release_ns, std::int64_t wakeup_ns) noexcept;

  /// Whether the last run() spent its time in the blocking start-up (no timing statistics).
  bool was_start_up() const { return was_start_up_; }
  /// Cycle thread, after run(): the release time of the next cycle, given this one's release
  /// and the time its work ended. Work that ended after the next release is an overrun
  /// (counted, with the whole periods skipped to get back in phase); after a blocking start-up
  /// a new phase begins instead.
  std::int64_t next_release(std::int64_t release_ns, std::int64_t end_ns,
                            std::int64_t period_ns) noexcept;

  /// Any one non-real-time thread (single producer): queue a request; false when full.
  bool post(const CycleRequest& request) noexcept { return requests_.push(request); }
  /// Any one non-real-time thread (single consumer): the next event, false when none.
  bool next_event(CycleEvent& out) noexcept { return events_.pop(out); }
  std::uint64_t events_dropped() const { return events_.dropped(); }
  /// One non-real-time thread only (the status reader): the newest status (refreshed every
  /// cycle).
  const CycleStatus& status() noexcept {
    status_buffer_.update();
    return status_buffer_.read_buffer();
  }
  /// Set-up only (before the first run()): the calibration read from the state directory; the
  /// estimator starts from it (the stored pose as its first guess). False, nothing changed, when
  /// the estimator rejects it.
  bool adopt_calibration(const StoredCalibration& stored);
  /// One non-real-time thread only (the one that handles kStoreCalibration events): the newest
  /// calibration to store.
  const StoredCalibration& calibration_to_store() noexcept {
    calibration_buffer_.update();
    return calibration_buffer_.read_buffer();
  }
  CalibrationSource calibration_source() const { return calibration_source_; }
  /// Any thread: cycles completed (the watchdog's sign of progress).
  std::uint64_t progress() const noexcept { return progress_.load(std::memory_order_relaxed); }
  /// Any thread: the current streak of overruns (the watchdog's sign of health).
  std::uint64_t overrun_streak() const noexcept {
    return overrun_streak_.load(std::memory_order_relaxed);
  }

  /// Cycle thread / tests.
  const Supervisor& supervisor() const { return supervisor_; }
  const CycleStatistics& statistics() const { return stats_; }
  /// RMS tracking errors (paper eq. 10) over the cycles spent tracking a fresh reference at full
  /// gain: y(x̂, measured forces) against the source's reference.
  control::TrackingErrors tracking() const;
  void set_realtime(bool realtime) { realtime_ = realtime; }

 private:
  // Requests and acknowledgements (cycle_requests.cpp).
  void apply_requests() noexcept;
  void apply_request(const CycleRequest& r) noexcept;
  bool cueing_settings_may_change() const noexcept;
  void acknowledge(std::uint64_t id, bool accepted, CycleEvent::Detail detail) noexcept;
  /// sdo/nmt requests: refused unless the drives are disabled; an access in flight is advanced
  /// once a cycle after read() and acknowledged with its result when it ends.
  void apply_drive_request(const CycleRequest& r) noexcept;
  void service_object_access() noexcept;
  void emit(const CycleEvent& event) noexcept { (void)events_.push(event); }
  void emit(CycleEvent::Kind kind) noexcept;
  /// The operator command of this cycle from a shutdown or the end of a playback; a shutdown
  /// that finds no rest in time is a stop_timeout fault.
  Fault internal_commands() noexcept;
  /// Ends disable_after_stop_; the cueing weights back when it set the positioning ones and
  /// `restore_weights` (not under a fault's stop, which sets its own).
  void end_disable_after_stop(bool restore_weights) noexcept;
  void finish_shutdown(bool drives_disabled) noexcept;

  // The calibration (cycle_calibration.cpp).
  /// `home` (pending) or daemon.calibration.home_at_start with this cycle's reading.
  void calibrate(const drivers::DrivesReading& reading) noexcept;
  /// Before the supervisor: whether the estimate is trusted, and for an enable the plausibility
  /// check (a calibration_mismatch fault into `in`, the reason of a refusal kept).
  void check_calibration(const estimator::StateEstimate& e, SupervisorInput& in) noexcept;
  /// After the supervisor: a disable at rest hands the calibration over to be stored.
  void store_calibration_after(DaemonState before) noexcept;
  /// Hands the estimator's calibration with the believed `pose` over (kStoreCalibration).
  void publish_calibration(const State& pose) noexcept;

  // The cycle (control_cycle.cpp).
  void start_up() noexcept;
  void estimate(const drivers::DrivesReading& reading) noexcept;
  SupervisorInput observe(const drivers::DrivesReading& reading,
                          const estimator::StateEstimate& e) noexcept;
  void supervise(const SupervisorInput& in) noexcept;
  void on_mode_change(ControlMode from, ControlMode to) noexcept;
  ReferenceView reference_view() noexcept;
  void control_and_write(const estimator::StateEstimate& estimate,
                         std::int64_t data_ready_ns) noexcept;
  void accumulate_tracking() noexcept;
  void record(const estimator::StateEstimate& estimate) noexcept;
  void publish_status() noexcept;

  CycleParts parts_;
  MachineParameters machine_;
  DaemonSettings settings_;
  int drives_;

  Supervisor supervisor_;
  FaultMonitor monitor_;
  MpcControl mpc_;
  StopControl stop_;
  CycleStatistics stats_;
  SpscRing<CycleRequest> requests_;
  SpscRing<CycleEvent> events_;
  TripleBuffer<CycleStatus> status_buffer_;
  TripleBuffer<StoredCalibration> calibration_buffer_;
  std::uint64_t machine_hash_ = 0;
  CalibrationSource calibration_source_ = CalibrationSource::kNone;
  CalibrationFigures calibration_figures_;
  CycleEvent::Detail enable_refusal_ = CycleEvent::Detail::kNotAllowedNow;
  std::atomic<std::uint64_t> progress_{0};
  std::atomic<std::uint64_t> overrun_streak_{0};

  // Cycle state.
  std::uint64_t cycle_ = 0;
  std::int64_t first_release_ns_ = 0;
  std::int64_t previous_wakeup_ns_ = 0;
  std::int64_t release_ns_ = 0;
  std::int64_t wakeup_ns_ = 0;
  bool was_start_up_ = false;
  drivers::StartUpResult start_up_result_{};
  estimator::EstimatorMeasurements measurements_;
  OperatorCommand pending_command_ = OperatorCommand::kNone;
  std::uint64_t pending_command_id_ = 0;
  std::uint64_t object_access_id_ = 0;  // the engineer's SDO access in flight (0: none)
  bool drives_request_allowed_ = false;  // last cycle: disabled or fault, no drive powered
  bool shutdown_requested_ = false;
  bool shutdown_done_ = false;
  int shutdown_wait_cycles_ = 0;     // in holding, waiting for rest
  /// An operator's disable while the platform moved: stop, back to rest, then disabled (the
  /// shutdown's way, without the exit). Ended by disabled, a fault or another operator command.
  bool disable_after_stop_ = false;
  bool positioning_for_disable_ = false;  // the positioning weights set for it in holding
  int shutdown_disable_cycles_ = 0;  // waiting for the drives to report disabled
  ControlMode mode_ = ControlMode::kOff;
  SupervisorOutput output_{};
  std::uint32_t injected_stall_us_ = 0;
  std::uint32_t injected_stall_cycles_ = 0;
  std::uint32_t injected_bad_setpoints_ = 0;
  std::int64_t playback_step_ = 0;
  bool playback_ended_ = false;
  control::CostWeights cueing_weights_;
  Vector3 cueing_neutral_ = Vector3::Zero();
  control::TrackingErrorAccumulator tracking_;
  bool realtime_ = false;
  Input force_measured_ = Input::Zero();  // N, each cable's latest fresh reading
  CycleRecord record_;                    // this cycle's, filled once
  LatencySummary summaries_[6]{};
};

/// The weights a positioning move (park) uses: the cueing weights with the pose and velocity
/// weights raised, so the platform gets to the park pose within seconds, not a washout time.
control::CostWeights positioning_weights(const control::CostWeights& cueing);

}  // namespace cablecue::daemon
