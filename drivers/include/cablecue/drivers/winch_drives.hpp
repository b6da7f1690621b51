#pragma once
/// @file
/// The winch-drive boundary (the hardware interface of ros2_control): what the control cycle
/// knows of the eight winch drives. `read()` gives their measurements in SI units and one
/// aggregate health; `write()` takes torques in N·m and a drive command. Counts ↔ rad, ‰ of the
/// rated torque (0x6076, or the configured one), the torque limit, the CiA 402 power state
/// machine, statuswords and COB-IDs stay behind it, in the CANopen master it wraps.
///
/// `start_up()` blocks (NMT, SDO); `read`, `write`, `disable_now` and `reset_faults` are
/// per-cycle calls: no allocation, no exceptions, no logging.

#include <cstdint>

#include "cablecue/model/types.hpp"
#include "cablecue/model/winch.hpp"
#include "cablecue/model/imu_measurement.hpp"
#include "cablecue/model/winch_measurements.hpp"
#include "cablecue/drivers/can_bus.hpp"
#include "cablecue/drivers/canopen_master.hpp"
#include "cablecue/drivers/drive_command.hpp"

namespace cablecue::drivers {

/// Why the drives cannot be trusted, the first cause found (bus first, then drive by drive in
/// index order, for each drive in the order below).
enum class DrivesFaultCause : std::uint8_t {
  kNone,
  kBusOff,         ///< CAN controller bus-off
  kBusDown,        ///< interface down or sends failing persistently
  kHeartbeatLost,  ///< a drive's heartbeat timed out
  kEmergency,      ///< a drive's last EMCY carried an error code
  kDriveFault,     ///< a drive's statusword shows fault or fault reaction active
  kPdoMissing,     ///< a drive's TPDOs were missing for missing_pdo_fault_count cycles
  kRebooted,       ///< a boot-up message from a configured drive: it lost its configuration
  kUnexpectedState,  ///< a drive not in the commanded state (left operation enabled on its own)
  kSetpointInvalid,  ///< a torque set-point not finite or beyond the torque limit (not sent)
};
const char* to_string(DrivesFaultCause cause);

/// The first drives fault and where it came from.
struct DrivesFault {
  DrivesFaultCause cause = DrivesFaultCause::kNone;
  int drive = -1;               ///< drive index (0-based), −1 for the bus
  std::uint8_t node_id = 0;     ///< its CANopen node id, 0 for the bus
  std::uint16_t emcy_code = 0;  ///< the EMCY error code (kEmergency)
};

/// The drives as a whole, for the fault monitor and the supervisor.
struct DrivesHealth {
  BusState bus = BusState::kActive;
  DrivesFault fault;
  int drives = 0;     ///< how many drives there are
  int enabled = 0;    ///< in operation enabled (last statusword)
  int disabled = 0;   ///< power stage off: not ready, switch on disabled, ready, switched on
  int powered = 0;    ///< power stage on: operation enabled, quick stop or fault reaction active
  int silent = 0;     ///< TPDOs timed out (pdo_missing)
  int answering = 0;  ///< TPDOs not timed out and in operation enabled
  /// Bit i: drive i's readings are recent — each of its TPDOs missed fewer than
  /// missing_pdo_fault_count − 1 windows in a row (one window short of pdo_missing), so a
  /// lost frame or a late window does not count, a cable about to time out does.
  CableMask recent = 0;
};

/// One `read()`.
struct DrivesReading {
  /// Latest readings of every drive (held from earlier cycles where not `fresh`); `fresh` has
  /// bit i when both TPDOs of drive i arrived in this cycle's window; `time` is the SYNC time.
  WinchMeasurements winches;
  ImuMeasurement imu;
  DrivesHealth health;
  bool complete = false;           ///< every TPDO of this cycle arrived
  std::int64_t sync_ns = 0;        ///< when SYNC was handed to the bus (bus clock; 0: none)
  std::int64_t data_ready_ns = 0;  ///< the last TPDO's reception, else sync_ns
};

/// Per drive, for the status command (diagnostics; the cycle does not act on these).
struct DriveDiagnostics {
  std::uint8_t node_id = 0;
  std::uint8_t nmt = 0;    ///< canopen::NmtState
  std::uint8_t power = 0;  ///< cia402::State
  bool heartbeat_lost = false;
  bool pdo_timeout = false;
  bool emcy_active = false;
  std::uint16_t emcy_code = 0;
  std::uint64_t missing_tpdo1 = 0;
};

/// `can` with its ‰ torque clamp derived from the one torque limit: 1000 · max_torque /
/// rated_torque of `winch` (for the master the WinchDrives wrap).
CanSettings with_torque_limit(CanSettings can, const WinchParameters& winch);

class WinchDrives {
 public:
  /// The boundary over `master` (which talks on `bus`); `winch` gives the encoder resolution,
  /// the rated torque used until a drive reports its own and the torque limit. Throws
  /// std::invalid_argument (set-up only) unless the master has kCables drives.
  WinchDrives(CanBus& bus, CanopenMaster& master, const WinchParameters& winch);

  /// Blocking start-up of every drive (see CanopenMaster::start_up); `configured()` after kOk.
  StartUpResult start_up();
  bool configured() const { return configured_; }
  /// Not configured yet, or a drive rebooted since: start_up() must run before an enable.
  bool needs_start_up() const { return !configured_ || master_.any_rebooted(); }

  /// Once configured: heartbeat and SYNC, the TPDOs until every one arrived or `deadline_ns`
  /// (bus clock) passed, then the measurements and the health. Before: no bus traffic, nothing
  /// fresh, the health of what is known.
  const DrivesReading& read(std::int64_t deadline_ns) noexcept;
  /// The bus clock (for the deadline of `read`).
  std::int64_t now_ns() const { return bus_.now_ns(); }

  /// Applies `command` when it changed (a disable or quick stop also drops the frames still
  /// queued for transmission), then sends each drive its torque in ‰ of the drive's rated
  /// torque; 0 unless the drive is enabled (or being enabled: the enabling RPDO carries it). A
  /// torque that is not finite or beyond ±max_torque is not sent: that drive keeps the torque it
  /// was last sent, and the next reading names kSetpointInvalid (until the next command change).
  void write(const Input& torque_Nm, DriveCommand command) noexcept;
  /// Disable at the next `write` without dropping what is queued (the daemon's last act before
  /// it ends); later writes with kDisable change nothing.
  void disable_now() noexcept;
  /// Fault reset of every drive in fault, at the next write.
  void reset_faults() noexcept { master_.request_fault_reset(); }
  /// An engineer's access to one object of one drive (cablecuectl sdo): started here, advanced
  /// by service_object_access() each cycle after read(); never blocks (CanopenMaster).
  bool begin_object_access(const ObjectAccess& access) noexcept {
    return master_.begin_object_access(access);
  }
  bool service_object_access() noexcept { return master_.service_object_access(); }
  bool object_access_active() const { return master_.object_access_active(); }
  const ObjectAccessResult& object_access_result() const { return master_.object_access_result(); }
  /// An engineer's NMT command (cablecuectl nmt) to `node`, 0 = every drive. A drive reset
  /// boots again and must be started up (drive_rebooted until fault-reset).
  void send_nmt(canopen::NmtCommand command, std::uint8_t node) noexcept {
    master_.send_nmt(command, node);
  }

  /// The command in effect (the last one applied).
  DriveCommand command() const { return command_; }
  /// For status: the diagnostics of drive i and the counters of the master.
  DriveDiagnostics diagnostics(int i) const;
  const MasterStatistics& statistics() const { return master_.statistics(); }
  BusState bus_state() const { return bus_.state(); }
  int drives() const { return kCables; }
  const WinchModel& winch() const { return winch_; }
  const CanSettings& settings() const { return master_.settings(); }
  /// The rated torque drive i's set-points are scaled by, N·m: 0x6076 when it reported one.
  double rated_torque(int i) const;

 private:
  void fill_health() noexcept;

  CanBus& bus_;
  CanopenMaster& master_;
  WinchModel winch_;
  bool configured_ = false;
  DriveCommand command_ = DriveCommand::kDisable;
  DrivesReading reading_;
  std::array<double, kCables> torque_permille_{};
  int invalid_setpoint_drive_ = -1;  ///< first drive given an invalid set-point, −1: none
};

}  // namespace cablecue::drivers
