#pragma once
/// @file
/// Settings of the CAN link and the CANopen network (config key `can`), defaults from
/// docs/can-protocol.md.

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace cablecue::drivers {

/// Which CanBus backend to open.
enum class CanBackend : std::uint8_t {
  kSocketCan,  ///< raw socket on `interface` (production, HIL)
  kUnixLink,   ///< unix SEQPACKET link to the emulator's hub at `unix_link_path`
};

/// Quantities a PDO can carry. Units after scaling: counts, counts/s, ‰ of rated torque, N,
/// m/s², rad/s; status/control words as their integer value.
enum class PdoSignal : std::uint8_t {
  kPadding,         ///< bytes skipped on decode, zero on encode
  kStatusword,      ///< 0x6041
  kPositionActual,  ///< 0x6064, counts
  kTorqueActual,    ///< 0x6077, ‰ of rated torque
  kVelocityActual,  ///< 0x606C, counts/s
  kCableForce,      ///< pulley load cell, N
  kControlword,     ///< 0x6040
  kTargetTorque,    ///< 0x6071, ‰ of rated torque
  kImuAccelX,       ///< IMU specific force, platform frame, m/s²
  kImuAccelY,
  kImuAccelZ,
  kImuGyroX,  ///< IMU angular velocity, platform frame, rad/s
  kImuGyroY,
  kImuGyroZ,
  kCount
};
inline constexpr std::size_t kPdoSignalCount = static_cast<std::size_t>(PdoSignal::kCount);

/// One mapped object: `size_bytes` little-endian bytes; value = raw · scale.
struct PdoField {
  PdoSignal signal = PdoSignal::kPadding;
  std::uint16_t index = 0;  ///< object dictionary index (documentation / mapping SDOs)
  std::uint8_t subindex = 0;
  std::uint8_t size_bytes = 2;  ///< 1, 2 or 4
  bool is_signed = false;
  double scale = 1.0;
};

/// A PDO: COB-ID = cob_id_base + node id (or cob_id_base alone when `per_node` is false).
struct PdoLayout {
  std::uint16_t cob_id_base = 0;
  bool per_node = true;
  std::vector<PdoField> fields;
  /// Communication parameter sub 3 (TPDOs only), 100 µs units; absent: not written.
  std::optional<std::uint16_t> inhibit_time_100us;
  /// Communication parameter sub 5, ms; absent: not written.
  std::optional<std::uint16_t> event_timer_ms;
  /// Payload length in bytes (sum of the field sizes).
  std::size_t payload_bytes() const;
  std::uint32_t cob_id(std::uint8_t node) const {
    return per_node ? cob_id_base + node : cob_id_base;
  }
};

/// Optional IMU on the platform sending two PDOs (docs/controller.md).
struct ImuSettings {
  bool enabled = false;
  PdoLayout accel;            ///< default 0x18A: 3 × i16, 0.001 m/s² per count
  PdoLayout gyro;             ///< default 0x28A: 3 × i16, 0.0001 rad/s per count
  double accel_range = 30.0;  ///< m/s², a larger |component| is out of range
  double gyro_range = 3.0;    ///< rad/s
  ImuSettings();
};

/// Expected identity (0x1018) of every winch drive, config key `can.identity`; an absent value
/// is not checked.
struct IdentityExpectation {
  std::optional<std::uint32_t> vendor_id;     ///< 0x1018:1
  std::optional<std::uint32_t> product_code;  ///< 0x1018:2
  std::optional<std::uint32_t> revision;      ///< 0x1018:3
};

/// An object of a drive's dictionary written as an unsigned value of `size` bytes (1, 2, 4).
struct DriveObjectAddress {
  std::uint16_t index = 0;
  std::uint8_t subindex = 0;
  std::uint8_t size = 2;
};

/// A vendor object written at start-up (after the PDOs) and read back, config key
/// `can.drive_objects`.
struct DriveObject {
  DriveObjectAddress object;
  std::uint32_t value = 0;          ///< fits `object.size` bytes
  std::vector<std::uint8_t> nodes;  ///< the drives it applies to; empty: every drive
  bool applies_to(std::uint8_t node) const;
};

/// The whole CAN / CANopen configuration.
struct CanSettings {
  CanBackend backend = CanBackend::kSocketCan;
  std::string interface = "can0";
  std::string unix_link_path = "/run/cablecue/can.sock";
  std::uint32_t bitrate =
      1'000'000;  ///< bit/s; informational (set with `ip link`), bus-load figures

  std::vector<std::uint8_t> node_ids{1, 2, 3, 4, 5, 6, 7, 8};  ///< winch drives, cable 1 … 8
  std::uint8_t master_node_id = 0x7F;                          ///< the daemon's own heartbeat id

  std::uint16_t nmt_cob_id = 0x000;
  std::uint16_t sync_cob_id = 0x080;
  std::uint16_t emcy_cob_id_base = 0x080;
  std::uint16_t heartbeat_cob_id_base = 0x700;
  std::uint16_t sdo_request_cob_id_base = 0x600;   ///< client → server
  std::uint16_t sdo_response_cob_id_base = 0x580;  ///< server → client

  PdoLayout tpdo1;  ///< drive → master: statusword, position, torque actual
  PdoLayout tpdo2;  ///< drive → master: velocity, cable force
  PdoLayout rpdo1;  ///< master → drive: controlword, target torque (event-driven)
  ImuSettings imu;
  IdentityExpectation identity;

  std::int8_t operation_mode = 10;            ///< 0x6060: cyclic synchronous torque
  std::uint16_t heartbeat_producer_ms = 100;  ///< 0x1017 of drives, and the master's period
  /// Timeout: master watching drives, drives the master. 3.5 producer periods: two heartbeats
  /// lost in a row (as many as missing_pdo_fault_count − 1 TPDOs) are ridden through with up
  /// to 50 ms lateness of the next; three are a loss.
  std::uint16_t heartbeat_consumer_ms = 350;
  /// The drives quick-stop when RPDOs stop this long while enabled (the emulator's watchdog; real
  /// drives set alike): the daemon times the others' quick stop to a silent drive's by it.
  std::uint16_t drive_rpdo_timeout_ms = 250;
  /// Where the drive holds its RPDO timeout (vendor-specific); given: drive_rpdo_timeout_ms is
  /// written there at start-up and read back. Absent: not written (set the drives alike).
  std::optional<DriveObjectAddress> drive_rpdo_timeout_object;
  /// Vendor objects, written in order after the PDOs (config key `can.drive_objects`).
  std::vector<DriveObject> drive_objects;
  /// The drives' EDS or DCF (CiA 306), absolute; given: config load checks every object this
  /// configuration maps or writes against it (electronic_data_sheet.hpp). Empty: not checked.
  std::string eds_file;
  std::uint32_t sdo_timeout_ms = 200;
  std::uint32_t sdo_retries = 2;
  std::uint32_t boot_timeout_ms = 5000;       ///< start-up: boot-up / operational wait
  bool reset_nodes_on_start = true;           ///< NMT reset node before configuring
  std::uint32_t tpdo_window_us = 5000;        ///< collect window after SYNC
  std::uint32_t missing_pdo_fault_count = 3;  ///< consecutive cycles without a TPDO → fault
  std::uint32_t send_failures_down = 20;      ///< consecutive failing sends → bus down
  /// |target torque| clamp, ‰ of the configured rated torque. Not a configuration key: derived
  /// from the one torque limit, machine.winch.max_torque (with_torque_limit() in
  /// winch_drives.hpp), wherever the master of the winch drives is built.
  double torque_limit_permille = 1500.0;

  CanSettings();
};

/// Checks a configuration: ids in range and unique, PDO payloads fit 8 bytes, required signals
/// mapped, timing consistent. Returns one message per problem (empty when valid).
std::vector<std::string> validate(const CanSettings& settings);

/// Every COB-ID the master receives (receive-filter list).
std::vector<std::uint32_t> master_receive_ids(const CanSettings& settings);
/// Every COB-ID drive `node` receives.
std::vector<std::uint32_t> drive_receive_ids(const CanSettings& settings, std::uint8_t node);

/// Bits on the wire of a classical CAN frame with an 11-bit id and `payload` bytes, including the
/// 3-bit interframe space: 47 + 8n without stuff bits, plus ⌊(34 + 8n − 1)/4⌋ in the worst case.
std::uint32_t can_frame_bits(std::size_t payload, bool worst_case_stuffing);

/// Bits one control cycle puts on the bus: SYNC, all TPDOs, all RPDOs (and IMU PDOs if enabled).
std::uint32_t cycle_bus_bits(const CanSettings& settings, bool worst_case_stuffing);

}  // namespace cablecue::drivers
