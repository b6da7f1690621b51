#pragma once
/// @file
/// CANopen master of the winch drives (docs/can-protocol.md and docs/architecture.md): start-up
/// over NMT and SDO, then per cycle SYNC → collect TPDOs in a bounded window → RPDO torque
/// setpoints, with heartbeat supervision, EMCY decoding and the CiA 402 power state machine per
/// drive.
///
/// Set-up calls (`start_up`, `sdo_*`) block and are for the non-real-time start-up. The per-cycle
/// calls (`begin_cycle`, `collect`, `send_setpoints`, `request_*`) never allocate, throw or log.

#include <array>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "cablecue/drivers/can_bus.hpp"
#include "cablecue/drivers/can_settings.hpp"
#include "cablecue/drivers/canopen.hpp"
#include "cablecue/drivers/cia402.hpp"

namespace cablecue::drivers {

/// Latest feedback of one drive (TPDO1 + TPDO2).
struct DriveFeedback {
  std::uint16_t statusword = 0;
  cia402::State state = cia402::State::kUnknown;
  double position_counts = 0.0;
  double velocity_counts_s = 0.0;
  double torque_actual_permille = 0.0;
  double cable_force_N = 0.0;  ///< as read (its plausibility is the estimator's to judge)
  bool tpdo1_fresh = false;    ///< received in this cycle's window
  bool tpdo2_fresh = false;
  std::int64_t tpdo1_time_ns = 0;  ///< reception time (bus clock)
  std::int64_t tpdo2_time_ns = 0;
};

/// Supervision state of one node.
struct NodeStatus {
  std::uint8_t node_id = 0;
  canopen::NmtState nmt = canopen::NmtState::kUnknown;
  bool boot_up_seen = false;
  bool heartbeat_lost = false;  ///< no heartbeat within heartbeat_consumer_ms
  std::int64_t last_heartbeat_ns = 0;
  std::uint32_t heartbeat_timeouts = 0;
  bool emcy_active = false;  ///< last EMCY carried a non-zero error code
  canopen::EmcyMessage last_emcy;
  std::int64_t last_emcy_ns = 0;
  std::uint32_t emcy_count = 0;
  /// missing_pdo_fault_count consecutive cycles without both TPDOs (TPDO1: statusword, position,
  /// torque; TPDO2: velocity, load cell)
  bool pdo_timeout = false;
  /// A boot-up message after start-up: the drive rebooted and lost its configuration; cleared
  /// only by the next start_up().
  bool rebooted = false;
  /// Not in the commanded state: left operation enabled after reaching it under this enable,
  /// or still in operation enabled two readings after a disable or quick stop was commanded.
  /// Cleared when a new target is requested.
  bool unexpected_state = false;
  bool enable_reached = false;          ///< reached operation enabled under the current target
  std::uint32_t readings_since_target = 0;  ///< fresh statuswords since the target was set
  std::uint32_t consecutive_missing_tpdo1 = 0;  ///< windows in a row without TPDO1
  std::uint32_t consecutive_missing_tpdo2 = 0;  ///< windows in a row without TPDO2
  std::uint64_t missing_tpdo1 = 0;
  std::uint64_t missing_tpdo2 = 0;
  std::uint64_t late_tpdos = 0;        ///< arrived after their window
  std::uint32_t rated_torque_mNm = 0;  ///< read from 0x6076 at start-up
  /// 0x1018:1 … 4 as read at start-up: vendor id, product code, revision, serial number.
  std::array<std::uint32_t, 4> identity{};
  cia402::Target target = cia402::Target::kDisabled;
  bool fault_reset_requested = false;
  std::uint16_t last_controlword = 0;
  std::int16_t last_target_torque = 0;  ///< ‰ as sent
};

/// Optional IMU feedback.
struct ImuFeedback {
  std::array<double, 3> specific_force{};    ///< m/s², platform frame
  std::array<double, 3> angular_velocity{};  ///< rad/s, platform frame
  bool accel_fresh = false;
  bool gyro_fresh = false;
  bool in_range = false;
};

/// Counters of the master.
struct MasterStatistics {
  std::uint64_t cycles = 0;
  std::uint64_t malformed_frames = 0;  ///< known id, wrong length / content
  std::uint64_t unknown_frames = 0;    ///< id not in use
  std::uint64_t duplicate_tpdos = 0;
  std::uint64_t late_frames = 0;
  std::uint64_t sync_send_failures = 0;
  std::uint64_t rpdo_send_failures = 0;
  std::uint64_t heartbeat_send_failures = 0;
  std::uint64_t setpoints_rejected = 0;  ///< non-finite setpoints replaced by 0
  std::uint64_t setpoints_clipped = 0;   ///< beyond torque_limit_permille
  std::uint64_t sdo_timeouts = 0;
  std::uint64_t sdo_aborts = 0;
  /// SDO answers naming another object than the request in flight (ignored).
  std::uint64_t sdo_stale_answers = 0;
  std::uint64_t emcy_received = 0;
};

/// Outcome of one `collect`.
struct CollectResult {
  std::uint32_t missing_tpdo1 = 0;  ///< bit i: drive i (index, not node id) missing
  std::uint32_t missing_tpdo2 = 0;
  std::uint32_t received = 0;  ///< TPDOs received in the window
  std::uint32_t expected = 0;
  bool complete = false;
  std::int64_t sync_time_ns = 0;       ///< when SYNC was handed to the bus
  std::int64_t last_tpdo_time_ns = 0;  ///< reception of the last TPDO (0: none)
};

/// Result of an SDO transfer.
enum class SdoStatus : std::uint8_t { kOk, kTimeout, kAborted, kBusError, kUnexpected };
const char* to_string(SdoStatus status);

/// An operator's access to one object of one drive (cablecuectl sdo), carried out by the cycle
/// a step each cycle: expedited up- and download, segmented upload of a string.
struct ObjectAccess {
  std::uint8_t node = 0;
  std::uint16_t index = 0;
  std::uint8_t subindex = 0;
  bool write = false;
  std::uint8_t size = 4;    ///< a write's size, 1, 2 or 4 bytes
  std::uint32_t value = 0;  ///< a write's value (little-endian data, two's complement)
  bool text = false;        ///< a read of a string: a segmented upload is followed
};
/// Longest string an ObjectAccess reads; a longer one is cut off and aborted.
inline constexpr std::size_t kObjectTextMax = 64;
/// What an ObjectAccess ended with.
struct ObjectAccessResult {
  SdoStatus status = SdoStatus::kOk;
  std::uint32_t value = 0;  ///< a read's data (expedited)
  std::uint8_t size = 0;    ///< bytes the drive indicated (0: not indicated)
  std::uint32_t abort_code = 0;
  std::array<char, kObjectTextMax> text{};  ///< a string read, `text_size` bytes
  std::uint8_t text_size = 0;
};

/// Outcome of `start_up`.
enum class StartUpStatus : std::uint8_t {
  kOk,
  kBootTimeout,       ///< a drive sent no boot-up / heartbeat
  kSdoFailed,         ///< a configuration SDO failed (see sdo/abort_code)
  kModeMismatch,      ///< 0x6061 does not show the configured mode
  kNotOperational,    ///< a drive did not report operational after NMT start
  kIdentityMismatch,  ///< 0x1018:sub differs from can.identity (expected / got)
  kVerifyFailed,      ///< an object read back differs from what was written (expected / got)
};
const char* to_string(StartUpStatus status);

struct StartUpResult {
  StartUpStatus status = StartUpStatus::kOk;
  std::uint8_t node_id = 0;  ///< failing node
  std::uint16_t index = 0;   ///< failing object
  std::uint8_t subindex = 0;
  bool write = false;  ///< kSdoFailed: the failing transfer was a write (else a read)
  SdoStatus sdo = SdoStatus::kOk;
  std::uint32_t abort_code = 0;
  std::uint32_t expected = 0;  ///< kIdentityMismatch, kVerifyFailed, kModeMismatch
  std::uint32_t got = 0;
};

/// One line for the log (not real-time), e.g. "node 3: SDO write 0x1A00:01 aborted 0x06040041
/// (object cannot be mapped to the PDO)"; "ok" for success.
std::string describe(const StartUpResult& result);

/// The master. `settings` must have passed `validate`.
class CanopenMaster {
 public:
  CanopenMaster(CanBus& bus, const CanSettings& settings);

  // --- start-up (blocking) ---
  /// Resets the nodes (if configured), waits for boot-up, then per drive: reads and checks the
  /// identity 0x1018 against `can.identity`, configures TPDO1, TPDO2 and RPDO1 by the CiA 301
  /// procedure (COB-ID bit 31 set, sub 0 = 0, entries, count, COB-ID valid; transmission type 1
  /// for the TPDOs, 255 for the RPDO; inhibit time and event timer where the layout gives them;
  /// TPDO3/4 and RPDO2 … 4 disabled), the drive's RPDO timeout where `drive_rpdo_timeout_object`
  /// names it, the vendor objects `drive_objects` for this node, the heartbeat producer and
  /// consumer and the mode of operation, reading back and comparing everything written;
  /// reads the rated torque; starts the nodes and waits for them to be operational.
  StartUpResult start_up();
  SdoStatus sdo_write(std::uint8_t node, std::uint16_t index, std::uint8_t subindex,
                      std::uint32_t value, std::uint8_t size, std::uint32_t* abort_code = nullptr);
  SdoStatus sdo_read(std::uint8_t node, std::uint16_t index, std::uint8_t subindex,
                     std::uint32_t& value, std::uint32_t* abort_code = nullptr);
  /// Reads a string object (expedited or segmented upload), e.g. 0x1008 device name. Allocates.
  SdoStatus sdo_read_string(std::uint8_t node, std::uint16_t index, std::uint8_t subindex,
                            std::string& value, std::uint32_t* abort_code = nullptr);
  /// Writes `data` into an object: expedited up to 4 bytes, else a segmented download (7 bytes
  /// a segment, the toggle bit checked; a timed-out or wrong answer is answered with an abort).
  /// The initiation is tried like every SDO request, the segments once (a segment cannot be
  /// repeated without breaking the toggle sequence).
  SdoStatus sdo_write_bytes(std::uint8_t node, std::uint16_t index, std::uint8_t subindex,
                            std::span<const std::uint8_t> data,
                            std::uint32_t* abort_code = nullptr);
  void send_nmt(canopen::NmtCommand command, std::uint8_t node /* 0 = all */);

  // --- operator object access (non-blocking: the cycle drives it) ---
  /// Sends the first request of `access`; false when one is in flight or `access.node` is not
  /// one of node_ids. The answer is collected by begin_cycle/collect like every frame.
  bool begin_object_access(const ObjectAccess& access);
  /// Advances the access in flight: a timed-out request is sent again (`sdo_retries`), a
  /// segmented upload asks for its next segment. True once it has ended (see
  /// object_access_result()), false while it goes on or when none is in flight. Never waits,
  /// never allocates. start_up() ends one in flight with kUnexpected.
  bool service_object_access();
  bool object_access_active() const { return access_active_; }
  const ObjectAccessResult& object_access_result() const { return access_result_; }

  /// Processes the frames queued now (SDO answers, heartbeats, EMCY) without a SYNC: the
  /// cycle of drives that are not started up.
  void receive();

  // --- per cycle ---
  /// Processes frames that arrived since the last window (late TPDOs are counted, not used),
  /// produces the master heartbeat when due, and sends SYNC.
  void begin_cycle();
  /// Receives until every TPDO of this cycle arrived or `deadline_ns` (bus clock) passed.
  CollectResult collect(std::int64_t deadline_ns);
  /// Steps each drive's power state machine by one transition towards its target and sends the
  /// RPDOs: target torque (‰ of rated) is sent only in operation enabled, 0 otherwise.
  /// `torque_permille.size()` must equal `drives()`, else all setpoints count as 0.
  void send_setpoints(std::span<const double> torque_permille);
  /// Drops stale frames the bus still holds for transmission (call on stop).
  void flush_pending() { bus_.flush_pending(); }

  // --- commands (effective at the next send_setpoints) ---
  void request_enable();
  void request_disable();
  void request_quick_stop();
  /// Requests a fault reset of every drive in fault (rising edge of controlword bit 7).
  void request_fault_reset();

  // --- status ---
  std::size_t drives() const { return nodes_.size(); }
  const DriveFeedback& feedback(std::size_t i) const { return feedback_[i]; }
  const NodeStatus& node(std::size_t i) const { return nodes_[i]; }
  const ImuFeedback& imu() const { return imu_; }
  /// 0x1008 device name of drive i as read at start-up ("" when the drive has none).
  const std::string& device_name(std::size_t i) const { return device_names_[i]; }
  const MasterStatistics& statistics() const { return stats_; }
  const CanSettings& settings() const { return settings_; }
  bool all_in(cia402::State state) const;
  /// Bit i: drive i has a fault (statusword fault, active EMCY, heartbeat lost, PDO timeout,
  /// rebooted, unexpected state).
  std::uint32_t fault_mask() const;
  /// Some drive sent a boot-up message since start-up (it must be configured again).
  bool any_rebooted() const;

 private:
  enum class Kind : std::uint8_t {
    kNone,
    kTpdo1,
    kTpdo2,
    kEmcy,
    kHeartbeat,
    kSdo,
    kImuAccel,
    kImuGyro
  };
  struct Route {
    Kind kind = Kind::kNone;
    std::uint8_t index = 0;
  };
  void dispatch(const CanFrame& frame, bool in_window);
  void check_heartbeats(std::int64_t now);
  void check_state(NodeStatus& node, cia402::State state);
  void set_target(cia402::Target target);
  std::size_t drain(std::int64_t deadline_ns, bool in_window);
  SdoStatus sdo_transfer(std::uint8_t node, const canopen::SdoMessage& request,
                         canopen::SdoMessage& response, std::uint32_t* abort_code);
  bool wait_for(std::int64_t deadline_ns, bool (CanopenMaster::*done)() const);
  bool all_booted() const;
  bool configure_drive(NodeStatus& node, StartUpResult& result);
  bool all_operational() const;
  int index_of(std::uint8_t node) const;

  CanBus& bus_;
  CanSettings settings_;
  std::vector<NodeStatus> nodes_;
  std::vector<DriveFeedback> feedback_;
  std::vector<std::string> device_names_;
  ImuFeedback imu_;
  MasterStatistics stats_;
  std::array<Route, 2048> routes_{};
  std::array<CanFrame, 64> rx_{};
  canopen::PdoValues values_{};
  std::int64_t sync_time_ns_ = 0;
  std::int64_t last_tpdo_time_ns_ = 0;
  std::int64_t next_heartbeat_ns_ = 0;
  bool started_ = false;  ///< start_up() succeeded: a boot-up from now on is a reboot
  std::uint32_t received_ = 0;
  // The one SDO transfer in progress.
  int sdo_node_index_ = -1;
  std::uint16_t sdo_pending_index_ = 0;  ///< the object of the transfer in flight
  std::uint8_t sdo_pending_sub_ = 0;
  bool sdo_answered_ = false;
  canopen::SdoMessage sdo_answer_;
  CanFrame sdo_answer_frame_{};
  /// Sends `request` and waits for the answer (no retry); false on timeout or bus error.
  SdoStatus sdo_exchange(int node_index, const CanFrame& request);
  // The operator's object access in flight (begin_object_access).
  void send_access_request(const CanFrame& request);
  void end_object_access(SdoStatus status);
  bool access_active_ = false;
  bool access_ended_ = false;  ///< ended since the last service_object_access
  bool access_segmented_ = false;
  bool access_toggle_ = false;
  std::uint32_t access_attempt_ = 0;
  std::uint32_t access_text_expected_ = 0;
  std::int64_t access_deadline_ns_ = 0;
  int access_node_index_ = -1;
  ObjectAccess access_;
  ObjectAccessResult access_result_;
  CanFrame access_frame_{};
  /// Ends the transfer of index:subindex with an abort (unconfirmed, CiA 301).
  void send_sdo_abort(std::uint8_t node, std::uint16_t index, std::uint8_t subindex,
                      std::uint32_t code);
};

}  // namespace cablecue::drivers
