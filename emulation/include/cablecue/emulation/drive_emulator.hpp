#pragma once
/// @file
/// The drive side of the CANopen network: one emulated CiA 402 winch drive with its load cell
/// (NMT slave, heartbeat producer and consumer, SDO server for the objects the master uses,
/// synchronous TPDOs, event-driven RPDO, EMCY, power state machine and drive-side safety).
/// Physics is the caller's: it supplies the winch's measurements in SI units at each SYNC and
/// applies the torque; the drive converts between SI and the PDO units (counts, counts/s, ‰ of
/// rated torque, 0.1 N) at its wire, as a real drive's firmware does.
/// Used by `cablecue-sim` and by the unit tests of the master.
///
/// The drive holds a CiA 301 object dictionary as data: PDO communication parameters
/// (0x1400/0x1800 + n, n = 0 … 3: sub 1 COB-ID, bit 31 = not valid; sub 2 transmission type) and
/// PDO mappings (0x1600/0x1A00 + n: sub 0 count, sub 1 … 8 = index << 16 | sub << 8 | bit
/// length), and encodes its TPDOs and decodes its RPDOs from *its own* mapping.
///
/// **Factory layout** (the drive as delivered, restored by every power-on and NMT reset, and on
/// purpose not what config/can.yaml describes):
///   - TPDO1 (0x1800/0x1A00): COB-ID 0x180 + node, valid, transmission type 1; statusword 0x6041
///     (16 bit) and position actual 0x6064 (32 bit) only.
///   - TPDO2 (0x1801/0x1A01): COB-ID 0x280 + node, **not valid**, type 1; velocity actual 0x606C.
///   - TPDO3/4, RPDO2 … 4: not valid, no mapping.
///   - RPDO1 (0x1400/0x1600): COB-ID 0x200 + node, valid, type 255; controlword 0x6040 only.
/// A drive built with `DriveOptions::stored_layout` (and the compatible 4-argument constructor)
/// instead restores the layout of the given CanSettings, as a drive whose parameters were
/// stored (0x1010) would.
///
/// Mapping is accepted only by the CiA 301 procedure, with the aborts of a real drive:
///   - a mapping entry or sub 0 written while the PDO is valid, or an entry while sub 0 ≠ 0:
///     0x06010000 (unsupported access);
///   - an entry naming an object that does not exist, is not PDO-mappable (in that direction) or
///     with a bit length other than the object's: 0x06040041;
///   - sub 0 > 8, or a count whose entries add up to more than 64 bits: 0x06040042;
///   - sub 0 above the entries written (an entry 0): 0x06040043;
///   - a COB-ID change while the PDO is valid (anything but setting bit 31): 0x06090030.
/// Other objects: 0x1000, 0x1008 (device name, string; segmented upload when over 4 bytes),
/// 0x1016:1, 0x1017, 0x1018:1 … 4 identity, 0x6060/0x6061, 0x6076 and the mappable process
/// objects 0x6040, 0x6041, 0x6064, 0x606C, 0x6071, 0x6077 and the load cell (the index and
/// subindex the configured cable_force field names, default 0x2000:0, i32, in units of that
/// field's scale: 0.1 N by default).

#include <array>
#include <cstdint>
#include <string>

#include "cablecue/model/machine.hpp"
#include "cablecue/model/winch_measurements.hpp"

#include "cablecue/drivers/can_bus.hpp"
#include "cablecue/drivers/can_settings.hpp"
#include "cablecue/drivers/canopen.hpp"
#include "cablecue/drivers/cia402.hpp"

namespace cablecue::emulation {

/// What a received frame meant for the caller.
enum class DriveEvent : std::uint8_t {
  kNone,
  kSync,      ///< call `send_tpdos` with the measurement at this instant
  kSetpoint,  ///< an RPDO changed the command (see `torque_permille`)
  kReset,     ///< NMT reset: the drive rebooted
};

/// Why the drive stopped by itself.
enum class SafetyStop : std::uint8_t { kNone, kMasterHeartbeat, kRpdoTimeout, kNmt };

/// Counters of one emulated drive.
struct DriveStatistics {
  std::uint64_t syncs = 0;
  std::uint64_t rpdos = 0;
  std::uint64_t sdo_requests = 0;
  std::uint64_t sdo_aborts = 0;
  std::uint64_t tpdos_sent = 0;
  std::uint64_t malformed = 0;
  std::uint64_t emcys_sent = 0;
  std::uint64_t safety_stops = 0;
};

/// Identity object 0x1018 and device name 0x1008 of an emulated drive.
struct DriveIdentity {
  std::uint32_t vendor_id = 0x00000CAB;
  std::uint32_t product_code = 0x00001802;
  std::uint32_t revision = 0x00010000;
  std::uint32_t serial_number = 0;  ///< 0: the node id
  std::string device_name = "cablecue winch drive";
};

/// Construction options of an emulated drive.
struct DriveOptions {
  DriveIdentity identity;
  /// nullptr: the factory layout (see the file comment); else the PDO layout of these settings
  /// is what power-on and NMT reset restore (a pre-commissioned drive). Must outlive the drive.
  const drivers::CanSettings* stored_layout = nullptr;
};

/// One PDO's communication and mapping parameters as the drive holds them.
struct PdoParameters {
  std::uint32_t cob_id = 0x80000000;     ///< sub 1, bit 31 = not valid
  std::uint8_t transmission_type = 1;    ///< sub 2
  std::uint16_t inhibit_time_100us = 0;  ///< sub 3 (TPDOs only)
  std::uint16_t event_timer_ms = 0;      ///< sub 5 (held, not acted on)
  std::uint8_t count = 0;                ///< mapping sub 0
  std::array<std::uint32_t, 8> entries{};
  bool valid() const { return (cob_id & 0x80000000u) == 0; }
};

class EmulatedDrive {
 public:
  static constexpr std::size_t kPdos = 4;  ///< RPDO1 … 4, TPDO1 … 4
  /// Default heartbeat producer time before the master configures 0x1017.
  static constexpr std::uint16_t kDefaultHeartbeatMs = 100;
  /// The drive's RPDO watchdog time, ms (u16; 0 = off). Power-on and reset restore
  /// CanSettings::drive_rpdo_timeout_ms.
  static constexpr std::uint16_t kRpdoTimeoutIndex = 0x2000;
  static constexpr std::uint8_t kRpdoTimeoutSubindex = 1;
  /// A writable manufacturer area for vendor objects: kVendorFirst … kVendorLast, sub 0 … 8,
  /// 0 until written; other indices abort 0x06020000 (object does not exist).
  static constexpr std::uint16_t kVendorFirst = 0x2100;
  static constexpr std::uint16_t kVendorLast = 0x21FF;
  static constexpr std::uint8_t kVendorSubindices = 9;

  /// A drive of the winch `winch`: its encoder resolution gives the counts, its rated torque
  /// the ‰ and object 0x6076 (mN m, rounded).
  /// Compatible constructor: a pre-commissioned drive (DriveOptions::stored_layout = &settings).
  EmulatedDrive(drivers::CanBus& bus, const drivers::CanSettings& settings, std::uint8_t node_id,
                const WinchParameters& winch);
  /// A drive with `options` (default: the factory layout, default identity).
  EmulatedDrive(drivers::CanBus& bus, const drivers::CanSettings& settings, std::uint8_t node_id,
                const WinchParameters& winch, const DriveOptions& options);

  /// Power-on: initialises, sends boot-up, enters pre-operational.
  void power_on(std::int64_t now_ns);
  /// Handles any frame seen on the bus (frames for other nodes are ignored).
  DriveEvent handle(const drivers::CanFrame& frame, std::int64_t now_ns);
  /// Sends TPDO1 and TPDO2 (only when operational) with cable `cable`'s readings of `m`
  /// converted to PDO units: position and velocity round(θ / Δ) counts (Δ =
  /// motor_angle_per_count), torque actual round(τ / τ_rated · 1000) ‰, force in N (the PDO
  /// scale makes it 0.1 N); the statusword is the drive's. The SDO server reports these values.
  void send_tpdos(const WinchMeasurements& m, int cable);
  /// Timers: heartbeat producer, master heartbeat and RPDO watchdogs, fault reaction.
  void update(std::int64_t now_ns);

  // --- outputs ---
  std::uint8_t node_id() const { return node_id_; }
  drivers::cia402::State state() const { return state_; }
  drivers::canopen::NmtState nmt() const { return nmt_; }
  std::uint16_t statusword() const { return drivers::cia402::encode_statusword(state_); }
  /// Torque the drive applies, ‰ of rated: the target torque in operation enabled, else 0.
  double torque_permille() const;
  /// The same in N m (torque_permille() · rated torque / 1000).
  double motor_torque() const;
  /// Brake closed: in every state except operation enabled.
  bool brake_engaged() const { return state_ != drivers::cia402::State::kOperationEnabled; }
  SafetyStop safety_stop() const { return safety_stop_; }
  std::int64_t safety_stop_time_ns() const { return safety_stop_ns_; }
  std::int8_t mode_of_operation() const { return mode_; }
  const DriveStatistics& statistics() const { return stats_; }
  /// The PDO parameters the drive holds now (n = 0 … 3).
  const PdoParameters& tpdo(std::size_t n) const { return tpdo_[n]; }
  const PdoParameters& rpdo(std::size_t n) const { return rpdo_[n]; }
  const DriveIdentity& identity() const { return options_.identity; }
  std::uint16_t heartbeat_producer_ms() const { return heartbeat_producer_ms_; }
  std::uint32_t heartbeat_consumer() const { return heartbeat_consumer_; }
  std::uint16_t rpdo_timeout_ms() const { return rpdo_timeout_ms_; }
  /// Object `index`:`sub` as an SDO upload would read it (expedited objects): false with the
  /// CiA 301 abort code where the drive would abort. What a drive tool shows an engineer.
  bool read(std::uint16_t index, std::uint8_t sub, std::uint32_t& value, std::uint8_t& size,
            std::uint32_t& abort) const {
    return read_object(index, sub, value, size, abort);
  }
  /// 0x2200:00, VISIBLE_STRING rw: a label the engineer gives the drive, at most this many
  /// bytes (longer: abort 0x06070012), "" after a reset. Written by a segmented download when
  /// longer than 4 bytes, read by a segmented upload.
  static constexpr std::uint16_t kLabelIndex = 0x2200;
  static constexpr std::size_t kLabelMax = 32;
  const std::string& label() const { return label_; }
  /// A vendor object of the manufacturer area as last written (0 if never).
  std::uint32_t vendor_object(std::uint16_t index, std::uint8_t sub) const;
  /// The target torque of the RPDO that last moved the drive into operation enabled, ‰ (what
  /// holds the winch while its brake opens).
  double torque_at_enable_permille() const { return torque_at_enable_permille_; }

  // --- fault injection ---
  /// A silent drive neither sends nor hears anything (unplugged).
  void set_silent(bool silent) { silent_ = silent; }
  bool silent() const { return silent_; }
  /// A drive with muted TPDOs still sends its heartbeat and EMCYs and hears everything, but
  /// sends no TPDO1/TPDO2 (a PDO mapping or transmission fault).
  void set_tpdos_muted(bool muted) { tpdos_muted_ = muted; }
  /// A drive with TPDO2 muted (velocity, load cell) sends TPDO1 on (one PDO's mapping or
  /// transmission lost).
  void set_tpdo2_muted(bool muted) { tpdo2_muted_ = muted; }
  /// A drive under local control: it hears the RPDOs (its watchdog is fed) but obeys neither
  /// their controlword nor their torque.
  void set_rpdos_ignored(bool ignored) { rpdos_ignored_ = ignored; }
  /// A local stop (STO, a stop input at the cabinet): the power stage goes off, to switch on
  /// disabled, with neither an EMCY nor the fault state.
  void local_stop() { state_ = drivers::cia402::State::kSwitchOnDisabled; }
  /// A muted heartbeat producer works on but sends no heartbeat.
  void set_heartbeat_muted(bool muted) { heartbeat_muted_ = muted; }
  /// The identity 0x1018:1 … 3 becomes another product's (a drive swapped for another model or
  /// firmware); the serial number and the device name stay.
  void set_identity(std::uint32_t vendor_id, std::uint32_t product_code, std::uint32_t revision) {
    options_.identity.vendor_id = vendor_id;
    options_.identity.product_code = product_code;
    options_.identity.revision = revision;
  }
  /// Object `index`:`sub` can no longer be mapped into a PDO (a vendor's drive that lacks it);
  /// index 0 makes every object mappable again.
  void set_not_mappable(std::uint16_t index, std::uint8_t sub) {
    not_mappable_ = (static_cast<std::uint32_t>(index) << 8) | sub;
  }
  /// A write to `index`:`sub` is confirmed but `stored` is kept instead (read-back mismatch).
  void set_write_corruption(std::uint16_t index, std::uint8_t sub, std::uint32_t stored) {
    corrupt_object_ = (static_cast<std::uint32_t>(index) << 8) | sub;
    corrupt_value_ = stored;
    corrupt_written_ = false;
  }
  /// The next write to `index`:`sub` is carried out but its answer is lost on the wire (the
  /// master's retry then meets an object that already holds the value).
  void lose_write_answer_once(std::uint16_t index, std::uint8_t sub) {
    lost_answer_object_ = (static_cast<std::uint32_t>(index) << 8) | sub;
  }
  /// Before it answers the next request for `index`:`sub`, the drive sends an abort of another
  /// transfer (0x1008:00, "command specifier not valid"): a stale or foreign answer on the wire.
  void send_stale_abort_once(std::uint16_t index, std::uint8_t sub) {
    stale_abort_object_ = (static_cast<std::uint32_t>(index) << 8) | sub;
  }
  /// Drive fault: fault reaction → fault, EMCY with `error_code`.
  void inject_fault(std::uint16_t error_code, std::int64_t now_ns);

 private:
  void reset_application();
  static std::size_t vendor_slot(std::uint16_t index, std::uint8_t sub);
  void restore_layout();
  bool read_pdo_object(std::uint16_t index, std::uint8_t sub, std::uint32_t& value,
                       std::uint8_t& size, std::uint32_t& abort) const;
  bool write_pdo_object(std::uint16_t index, std::uint8_t sub, std::uint32_t value,
                        std::uint32_t& abort);
  /// Bit length of the mappable object `index`:`sub` (0: not mappable) for a TPDO or an RPDO.
  std::uint8_t mappable_bits(std::uint16_t index, std::uint8_t sub, bool tpdo,
                             bool& is_signed) const;
  /// Raw value of a TPDO-mappable object.
  std::int64_t object_raw(std::uint16_t index, std::uint8_t sub) const;
  void encode_tpdo(const PdoParameters& p, drivers::CanFrame& frame) const;
  void send(const drivers::CanFrame& frame);
  void send_emcy(std::uint16_t code, std::uint8_t error_register);
  void safety_quick_stop(SafetyStop why, std::uint16_t emcy_code, std::int64_t now_ns);
  void serve_sdo(const drivers::canopen::SdoMessage& request);
  void serve_upload_segment(bool toggle);
  void serve_download_initiate(std::uint16_t index, std::uint8_t sub, std::uint32_t size);
  void serve_download_segment(bool toggle, const std::array<std::uint8_t, 7>& data,
                              std::size_t n, bool last);
  /// The text object at index:sub (0x1008 device name, 0x2200 label), or null.
  const std::string* text_object(std::uint16_t index, std::uint8_t sub) const;
  bool read_object(std::uint16_t index, std::uint8_t sub, std::uint32_t& value, std::uint8_t& size,
                   std::uint32_t& abort) const;
  bool write_object(std::uint16_t index, std::uint8_t sub, std::uint32_t value, std::uint8_t size,
                    std::uint32_t& abort);

  drivers::CanBus& bus_;
  const drivers::CanSettings& settings_;
  std::uint8_t node_id_;
  DriveOptions options_;
  std::array<PdoParameters, kPdos> tpdo_{};
  std::array<PdoParameters, kPdos> rpdo_{};
  std::uint16_t load_cell_index_ = 0x2000;
  std::uint8_t load_cell_sub_ = 0;
  std::uint8_t load_cell_bits_ = 32;
  double load_cell_scale_ = 0.1;  ///< N per count
  std::uint32_t not_mappable_ = 0xFFFFFFFF;
  std::uint32_t corrupt_object_ = 0xFFFFFFFF;
  std::uint32_t corrupt_value_ = 0;
  std::uint32_t lost_answer_object_ = 0xFFFFFFFF;
  std::uint32_t stale_abort_object_ = 0xFFFFFFFF;
  bool corrupt_written_ = false;  ///< the corrupted object was written since
  std::string label_;  ///< 0x2200:00
  // The segmented upload in progress (of a text object), and the segmented download.
  bool upload_active_ = false;
  bool upload_toggle_ = false;
  std::size_t upload_offset_ = 0;
  std::uint16_t upload_index_ = 0;
  std::string upload_text_;
  bool download_active_ = false;
  bool download_toggle_ = false;
  std::uint32_t download_size_ = 0;  ///< as the initiation indicated it (0: not indicated)
  std::string download_text_;
  std::uint32_t sync_count_ = 0;
  double angle_per_count_;  ///< rad
  double rated_torque_;     ///< N m
  std::uint32_t rated_torque_mNm_;

  drivers::canopen::NmtState nmt_ = drivers::canopen::NmtState::kBootUp;
  drivers::cia402::State state_ = drivers::cia402::State::kNotReadyToSwitchOn;
  std::uint16_t last_controlword_ = 0;
  double target_torque_permille_ = 0.0;
  std::int8_t mode_ = 0;
  std::uint16_t heartbeat_producer_ms_ = kDefaultHeartbeatMs;
  std::uint32_t heartbeat_consumer_ = 0;  ///< 0x1016:1 = (node << 16) | ms
  std::int64_t next_heartbeat_ns_ = 0;
  std::int64_t last_master_heartbeat_ns_ = 0;  ///< 0: not yet heard (monitoring inactive)
  std::int64_t last_rpdo_ns_ = 0;
  std::uint16_t rpdo_timeout_ms_ = 0;  ///< kRpdoTimeoutIndex:kRpdoTimeoutSubindex
  std::array<std::uint32_t, (kVendorLast - kVendorFirst + 1) * kVendorSubindices> vendor_{};
  std::array<std::uint8_t, (kVendorLast - kVendorFirst + 1) * kVendorSubindices> vendor_size_{};
  std::int64_t fault_reaction_end_ns_ = 0;
  std::uint16_t pending_error_ = 0;
  SafetyStop safety_stop_ = SafetyStop::kNone;
  std::int64_t safety_stop_ns_ = 0;
  /// The last readings sent, PDO units.
  struct PdoReadings {
    double position_counts = 0.0;
    double velocity_counts_s = 0.0;
    double torque_actual_permille = 0.0;
    double cable_force_N = 0.0;
  };
  PdoReadings last_measurement_;
  bool silent_ = false;
  bool tpdos_muted_ = false;
  bool tpdo2_muted_ = false;
  bool rpdos_ignored_ = false;
  double torque_at_enable_permille_ = 0.0;
  bool heartbeat_muted_ = false;
  DriveStatistics stats_;
};

}  // namespace cablecue::emulation
