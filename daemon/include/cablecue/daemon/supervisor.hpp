#pragma once
/// @file
/// The daemon's state machine and safety supervisor (docs/architecture.md): pure logic, stepped
/// once per cycle with what the cycle observed; no I/O, no allocation, no exceptions.
///
///   connecting → disabled → enabling → holding ⇄ running, running → stopping → holding,
///   holding → parking → disabled, and from any state: fault-stop → fault (or fault directly).
///
/// Every fault has a named cause and a reaction, the mildest that is still safe:
///  - mpc_stop: sensors, estimate, controller and all drives trusted: the MPC itself brings the
///    platform to rest (fault-stop; terminal constraints make it feasible), then the brakes;
///  - controlled_stop: the estimate or the controller is not trusted (or a drive's heartbeat or
///    an EMCY warns) but every drive still answers and follows: the controlled stop
///    (core/controlled_stop.hpp) ramps the motion down along its own path, in closed loop on the
///    estimate when it is trusted, open loop from the last trusted one otherwise, then the
///    brakes (a platform braked at speed meets peaks beyond the cable limit);
///  - quick_stop: a drive does not answer, the bus is down, or a stop took too long: every
///    drive quick-stops and brakes at once. When one drive's PDOs stopped (pdo_missing) while
///    the platform moved, that drive may not hear the quick stop either: it keeps its last
///    torque until its own RPDO watchdog brakes it. The answering drives then go on with the
///    controlled stop until that watchdog has fired (`silent_drive_brake_delay_cycles`), so
///    that every brake closes in the same cycle: brakes closing at different times lock the
///    drums at lengths that disagree, and the platform can come to rest on a slack cable.
/// A further fault during a stop can only make the reaction more severe.

#include <array>
#include <cstdint>

#include "cablecue/config/supervisor_settings.hpp"
#include "cablecue/drivers/drive_command.hpp"

namespace cablecue::daemon {

enum class DaemonState : std::uint8_t {
  kConnecting,  ///< bringing the drives up (NMT, SDO configuration)
  kDisabled,    ///< drives configured, power stage off
  kEnabling,    ///< CiA 402 power-up, one transition per cycle, torque preloaded
  kHolding,     ///< MPC holds the neutral pose
  kRunning,     ///< MPC tracks the reference
  kStopping,    ///< reference fading out to neutral, then holding
  kParking,     ///< moving to the park pose, then disabled
  kFaultStop,   ///< a fault: the MPC brings the platform to rest
  kFault,       ///< drives quick-stopped / disabled; waits for fault-reset
};

enum class FaultCause : std::uint8_t {
  kNone,
  kStartUpFailed,          ///< NMT/SDO configuration of a drive failed (node)
  kDriveHeartbeatLost,     ///< a drive's heartbeat timed out (node)
  kDriveEmergency,         ///< EMCY from a drive (node, code)
  kDriveFault,             ///< statusword shows fault (node)
  kPdoMissing,             ///< TPDOs of a drive missing for too many cycles (node)
  kBusOff,                 ///< CAN controller bus-off
  kBusDown,                ///< interface down or sends failing persistently
  kEstimatorResidual,      ///< pose estimate inconsistent with the cable lengths (cable)
  kSensorOutOfRange,       ///< a sensor reading outside its range or non-finite (cable)
  kCableForceOutOfBounds,  ///< measured cable force outside the machine's limits (cable)
  kQpFailure,              ///< QP failed or non-finite for too many consecutive cycles
  kCycleOverrun,           ///< the cycle overran for too many consecutive cycles
  kEnableTimeout,          ///< drives did not reach operation enabled in time
  kStopTimeout,            ///< the platform did not come to rest in time
  kWorkspace,              ///< estimated pose outside the safe workspace
  kDriveRebooted,          ///< boot-up from a configured drive: configuration lost (node)
  kDriveStateUnexpected,   ///< a drive not in the commanded state, e.g. left operation enabled
                           ///< without EMCY or fault (STO, a local stop input) (node)
  kSetpointInvalid,        ///< a torque set-point not finite or beyond the limit, not sent (node)
  kCableRedundancyLost,    ///< too few cables with recent readings (cable: the first missing)
  kQpIterationCap,         ///< the QP ended at its iteration cap for too many cycles in a row
  /// At an enable: the load cells or the cable lengths disagree with the believed pose (code:
  /// CalibrationCheck, source: the cable that differs most), so the calibration is not trusted.
  kCalibrationMismatch,
  kOperatorQuickStop,  ///< the operator's quick-stop command (brakes now)
};

/// "start_up_failed", "drive_heartbeat_lost", ... (stable names used in logs and status).
const char* to_string(FaultCause cause);
/// What the operator checks and does to clear a fault: docs/operating.md's fault table, column
/// "to clear it", as `cablecuectl status` shows it (test_fault_docs keeps the two the same).
const char* fault_action(FaultCause cause);
const char* to_string(DaemonState state);

/// Ordered by severity.
enum class FaultReaction : std::uint8_t {
  kMpcStop,         ///< sensors and actuators trusted: the MPC stops the motion
  kControlledStop,  ///< every drive answers: the controlled stop ramps the motion down
  kQuickStop,       ///< drives quick-stop and brake
};

/// "mpc_stop", "controlled_stop", "quick_stop" (status and logs).
const char* to_string(FaultReaction reaction);

/// The reaction a cause calls for; `drives_answering`: every drive's PDOs arrive and it is in
/// operation enabled (otherwise nothing milder than a quick stop is possible).
FaultReaction reaction_for(FaultCause cause, bool drives_answering = true);

/// A fault with its cause and where it came from.
struct Fault {
  FaultCause cause = FaultCause::kNone;
  int source = -1;          ///< node id or cable index (0-based), −1 if none
  std::uint32_t code = 0;   ///< e.g. EMCY error code
  std::uint64_t cycle = 0;  ///< cycle number it was detected in
};

enum class OperatorCommand : std::uint8_t {
  kNone,
  kEnable,
  kStart,
  kStop,
  kPark,
  kFaultReset,
  kDisable,
  kHome,  ///< calibrate the encoders at the homing pose (the cycle takes it, in disabled only)
  kQuickStop,  ///< brake now: fault operator_quick_stop from any state with powered drives
};
const char* to_string(OperatorCommand command);

/// What the drives should do (the winch-drive boundary's command type).
using drivers::DriveCommand;
/// What the controller should do.
enum class ControlMode : std::uint8_t {
  kOff,             ///< no setpoints (drives not enabled)
  kHold,            ///< still reference at the neutral pose
  kTrack,           ///< the (shaped) reference
  kStop,            ///< reference faded to neutral, come to rest
  kPark,            ///< move to the park pose
  kControlledStop,  ///< no MPC: the controlled stop ramps the motion down
};

using config::SupervisorSettings;

/// The cycles between a pdo_missing fault (raised after `missing_pdo_fault_count` cycles without
/// a drive's TPDOs) and that drive's RPDO watchdog (`drive_rpdo_timeout_ms` after the last RPDO
/// it heard), rounded up: the answering drives brake with or just after the silent one, never
/// before; 0 when the watchdog fires first or is off (0 ms).
int silent_drive_brake_delay(double rpdo_timeout_ms, int missing_pdo_fault_count, double period_s);

/// What the cycle observed, for one supervisor step.
struct SupervisorInput {
  bool drives_configured = false;  ///< start-up done (all drives operational, configured)
  bool drives_enabled = false;     ///< every drive in operation enabled
  bool drives_disabled = false;    ///< every drive at or below switch on disabled/ready
  bool platform_at_rest = false;   ///< estimated velocities below the rest thresholds
  /// A trusted calibration (stored or homed) and a healthy estimate: enable needs it; without
  /// it a disable in holding brakes at once (no estimate to wait for rest with).
  bool estimate_trusted = false;
  bool at_park_pose = false;       ///< estimated pose at the park pose
  bool reference_faded = true;     ///< the shaped reference has reached neutral
  /// No drive's TPDOs timed out and each is in operation enabled.
  bool drives_answering = true;
  /// Exactly one drive's TPDOs timed out; every other one answers in operation enabled.
  bool one_drive_silent = false;
  bool controlled_stop_done = false;  ///< the controlled stop's ramp has ended
  OperatorCommand command = OperatorCommand::kNone;
  Fault fault;  ///< the first fault detected this cycle, if any
};

struct SupervisorOutput {
  DaemonState state = DaemonState::kConnecting;
  DriveCommand drives = DriveCommand::kDisable;
  ControlMode control = ControlMode::kOff;
  bool command_accepted = true;  ///< false when the operator command is not allowed now
};

/// One recorded transition.
struct Transition {
  std::uint64_t cycle = 0;
  DaemonState from = DaemonState::kConnecting;
  DaemonState to = DaemonState::kConnecting;
  FaultCause cause = FaultCause::kNone;              ///< for fault transitions
  OperatorCommand command = OperatorCommand::kNone;  ///< for operator transitions
};

class Supervisor {
 public:
  static constexpr int kHistory = 64;

  explicit Supervisor(const SupervisorSettings& settings = {}) : settings_(settings) {}

  /// One step; `cycle` is the cycle counter (for the records).
  SupervisorOutput update(const SupervisorInput& input, std::uint64_t cycle);

  DaemonState state() const { return state_; }
  /// The fault that led to fault-stop/fault (cause kNone otherwise).
  const Fault& active_fault() const { return fault_; }
  /// The reaction to it (meaningful in fault-stop and fault).
  FaultReaction reaction() const { return reaction_; }
  /// In fault: cycles the quick stop still waits for a silent drive's watchdog (0: braked).
  int brake_delay_left() const;
  /// Transitions, newest last; `transition_count()` may exceed kHistory (the ring keeps the
  /// newest).
  std::uint64_t transition_count() const { return transitions_; }
  const Transition& transition(std::uint64_t i) const { return history_[i % kHistory]; }

 private:
  void go(DaemonState to, std::uint64_t cycle, FaultCause cause, OperatorCommand command);
  /// reaction_for(), with a disabled controlled stop replaced by a quick stop.
  FaultReaction reaction_to(FaultCause cause, bool drives_answering) const;
  SupervisorOutput output(bool accepted) const;
  /// To fault with a quick stop; timed to a silent drive's watchdog when `fault` is its
  /// pdo_missing while the platform `moving` and the others answer.
  void quick_stop(const Fault& fault, const SupervisorInput& in, bool moving, std::uint64_t cycle);
  /// A fault during the wait for a silent drive's watchdog that ends the wait: any but the
  /// silent drive's own (its missing PDOs, its heartbeat), or a second silent drive.
  bool ends_brake_delay(const Fault& fault, const SupervisorInput& in) const;

  SupervisorSettings settings_;
  DaemonState state_ = DaemonState::kConnecting;
  Fault fault_;
  FaultReaction reaction_ = FaultReaction::kQuickStop;
  int cycles_in_state_ = 0;
  int brake_delay_cycles_ = 0;  ///< of the current fault state (silent_drive_brake_delay_cycles)
  int silent_node_ = -1;        ///< the drive the brake delay waits for
  std::array<Transition, kHistory> history_{};
  std::uint64_t transitions_ = 0;
};

}  // namespace cablecue::daemon
