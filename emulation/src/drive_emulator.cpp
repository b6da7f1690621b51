#include "cablecue/emulation/drive_emulator.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "cablecue/model/winch.hpp"

namespace cablecue::emulation {

namespace canopen = drivers::canopen;
namespace cia402 = drivers::cia402;
using canopen::NmtCommand;
using canopen::NmtState;
using canopen::SdoCommand;
using canopen::SdoMessage;
using cia402::State;
using drivers::CanBus;
using drivers::CanFrame;
using drivers::CanSettings;
using drivers::PdoSignal;

namespace {
constexpr std::int64_t kMs = 1'000'000;
constexpr std::uint32_t kDeviceTypeServo = 0x00020192;  // CiA 402, servo drive
constexpr std::int64_t kFaultReactionNs = 10 * kMs;
}  // namespace

namespace {
DriveOptions stored(const CanSettings& settings) {
  DriveOptions o;
  o.stored_layout = &settings;
  return o;
}
constexpr std::uint32_t key(std::uint16_t index, std::uint8_t sub) {
  return (static_cast<std::uint32_t>(index) << 8) | sub;
}
}  // namespace

EmulatedDrive::EmulatedDrive(CanBus& bus, const CanSettings& settings, std::uint8_t node_id,
                             const WinchParameters& winch)
    : EmulatedDrive(bus, settings, node_id, winch, stored(settings)) {}

EmulatedDrive::EmulatedDrive(CanBus& bus, const CanSettings& settings, std::uint8_t node_id,
                             const WinchParameters& winch, const DriveOptions& options)
    : bus_(bus),
      settings_(settings),
      node_id_(node_id),
      options_(options),
      angle_per_count_(motor_angle_per_count(winch)),
      rated_torque_(winch.rated_torque),
      rated_torque_mNm_(static_cast<std::uint32_t>(std::llround(winch.rated_torque * 1000.0))) {
  if (options_.identity.serial_number == 0) options_.identity.serial_number = node_id;
  // The load cell is wherever the configuration maps it, in units of its scale.
  for (const auto* layout : {&settings.tpdo1, &settings.tpdo2}) {
    for (const auto& f : layout->fields) {
      if (f.signal != PdoSignal::kCableForce) continue;
      load_cell_index_ = f.index;
      load_cell_sub_ = f.subindex;
      load_cell_bits_ = static_cast<std::uint8_t>(f.size_bytes * 8);
      if (f.scale != 0.0 && std::isfinite(f.scale)) load_cell_scale_ = f.scale;
    }
  }
  restore_layout();
}

void EmulatedDrive::restore_layout() {
  tpdo_.fill(PdoParameters{});
  rpdo_.fill(PdoParameters{});
  for (std::size_t n = 0; n < kPdos; ++n) {
    tpdo_[n].cob_id =
        canopen::od::kCobIdNotValid | static_cast<std::uint32_t>(0x180 + 0x100 * n + node_id_);
    rpdo_[n].cob_id =
        canopen::od::kCobIdNotValid | static_cast<std::uint32_t>(0x200 + 0x100 * n + node_id_);
    tpdo_[n].transmission_type = 1;
    rpdo_[n].transmission_type = 255;
  }
  if (const CanSettings* s = options_.stored_layout) {
    const auto copy = [this](const drivers::PdoLayout& l, PdoParameters& p, std::uint8_t type) {
      p.cob_id = l.cob_id(node_id_);
      p.transmission_type = type;
      p.count = 0;
      for (const auto& f : l.fields) {
        if (p.count >= p.entries.size()) break;
        p.entries[p.count++] = canopen::od::mapping_entry(
            f.index, f.subindex, static_cast<std::uint8_t>(f.size_bytes * 8));
      }
      if (p.count == 0) p.cob_id |= canopen::od::kCobIdNotValid;
    };
    copy(s->tpdo1, tpdo_[0], 1);
    copy(s->tpdo2, tpdo_[1], 1);
    copy(s->rpdo1, rpdo_[0], 255);
    return;
  }
  tpdo_[0].cob_id &= ~canopen::od::kCobIdNotValid;
  tpdo_[0].count = 2;
  tpdo_[0].entries[0] = canopen::od::mapping_entry(canopen::od::kStatusword, 0, 16);
  tpdo_[0].entries[1] = canopen::od::mapping_entry(canopen::od::kPositionActual, 0, 32);
  tpdo_[1].count = 1;
  tpdo_[1].entries[0] = canopen::od::mapping_entry(canopen::od::kVelocityActual, 0, 32);
  rpdo_[0].cob_id &= ~canopen::od::kCobIdNotValid;
  rpdo_[0].count = 1;
  rpdo_[0].entries[0] = canopen::od::mapping_entry(canopen::od::kControlword, 0, 16);
}

std::uint8_t EmulatedDrive::mappable_bits(std::uint16_t index, std::uint8_t sub, bool tpdo,
                                          bool& is_signed) const {
  is_signed = false;
  if (key(index, sub) == not_mappable_) return 0;
  // Dummy entries (CiA 301: the data type objects) fill an RPDO.
  if (!tpdo && sub == 0) {
    switch (index) {
      case 0x0002:
      case 0x0005:
        return 8;
      case 0x0003:
      case 0x0006:
        return 16;
      case 0x0004:
      case 0x0007:
        return 32;
      default:
        break;
    }
  }
  if (index == load_cell_index_ && sub == load_cell_sub_) {
    is_signed = true;
    return tpdo ? load_cell_bits_ : 0;
  }
  if (sub != 0) return 0;
  switch (index) {
    case canopen::od::kControlword:
      return 16;
    case canopen::od::kTargetTorque:
      is_signed = true;
      return 16;
    case canopen::od::kStatusword:
      return tpdo ? 16 : 0;
    case canopen::od::kTorqueActual:
      is_signed = true;
      return tpdo ? 16 : 0;
    case canopen::od::kPositionActual:
    case canopen::od::kVelocityActual:
      is_signed = true;
      return tpdo ? 32 : 0;
    default:
      return 0;
  }
}

std::int64_t EmulatedDrive::object_raw(std::uint16_t index, std::uint8_t sub) const {
  const auto raw = [](double v) -> std::int64_t {
    if (!std::isfinite(v)) return 0;
    if (v > 9.0e18) return std::numeric_limits<std::int64_t>::max();
    if (v < -9.0e18) return std::numeric_limits<std::int64_t>::min();
    return static_cast<std::int64_t>(std::llround(v));
  };
  if (index == load_cell_index_ && sub == load_cell_sub_)
    return raw(last_measurement_.cable_force_N / load_cell_scale_);
  switch (index) {
    case canopen::od::kStatusword:
      return statusword();
    case canopen::od::kControlword:
      return last_controlword_;
    case canopen::od::kPositionActual:
      return raw(last_measurement_.position_counts);
    case canopen::od::kVelocityActual:
      return raw(last_measurement_.velocity_counts_s);
    case canopen::od::kTorqueActual:
      return raw(last_measurement_.torque_actual_permille);
    case canopen::od::kTargetTorque:
      return raw(target_torque_permille_);
    default:
      return 0;
  }
}

void EmulatedDrive::encode_tpdo(const PdoParameters& p, CanFrame& f) const {
  f = CanFrame{};
  f.id = p.cob_id & 0x7FF;
  std::size_t pos = 0;
  for (std::size_t k = 0; k < p.count; ++k) {
    const std::uint32_t e = p.entries[k];
    const auto index = static_cast<std::uint16_t>(e >> 16);
    const auto sub = static_cast<std::uint8_t>(e >> 8);
    const std::size_t bytes = (e & 0xFF) / 8;
    bool is_signed = false;
    const std::uint8_t bits = mappable_bits(index, sub, true, is_signed);
    std::int64_t v = object_raw(index, sub);
    if (bits != 0 && bits < 64) {  // saturate to the field's range
      const std::int64_t hi =
          is_signed ? (std::int64_t{1} << (bits - 1)) - 1 : (std::int64_t{1} << bits) - 1;
      const std::int64_t lo = is_signed ? -(std::int64_t{1} << (bits - 1)) : 0;
      v = v > hi ? hi : (v < lo ? lo : v);
    }
    const auto u = static_cast<std::uint64_t>(v);
    for (std::size_t b = 0; b < bytes && pos < 8; ++b)
      f.data[pos++] = static_cast<std::uint8_t>(u >> (8 * b));
  }
  f.len = static_cast<std::uint8_t>(pos);
}

void EmulatedDrive::reset_application() {
  state_ = State::kSwitchOnDisabled;
  last_controlword_ = 0;
  target_torque_permille_ = 0.0;
  mode_ = 0;
  heartbeat_producer_ms_ = kDefaultHeartbeatMs;
  heartbeat_consumer_ = 0;
  last_master_heartbeat_ns_ = 0;
  last_rpdo_ns_ = 0;
  rpdo_timeout_ms_ = settings_.drive_rpdo_timeout_ms;
  vendor_.fill(0);
  vendor_size_.fill(0);
  label_.clear();
  download_active_ = false;
  upload_active_ = false;
  safety_stop_ = SafetyStop::kNone;
  pending_error_ = 0;
}

void EmulatedDrive::power_on(std::int64_t now_ns) {
  reset_application();
  restore_layout();  // a reboot loses whatever the master configured
  upload_active_ = false;
  nmt_ = NmtState::kPreOperational;
  send(canopen::make_heartbeat(settings_.heartbeat_cob_id_base, node_id_, NmtState::kBootUp));
  next_heartbeat_ns_ = now_ns + static_cast<std::int64_t>(heartbeat_producer_ms_) * kMs;
}

void EmulatedDrive::send(const CanFrame& frame) {
  if (!silent_) (void)bus_.send(frame);
}

void EmulatedDrive::send_emcy(std::uint16_t code, std::uint8_t error_register) {
  canopen::EmcyMessage m;
  m.error_code = code;
  m.error_register = error_register;
  m.vendor = {node_id_, static_cast<std::uint8_t>(state_), 0, 0, 0};
  send(canopen::make_emcy(settings_.emcy_cob_id_base, node_id_, m));
  ++stats_.emcys_sent;
}

double EmulatedDrive::torque_permille() const {
  return state_ == State::kOperationEnabled ? target_torque_permille_ : 0.0;
}

double EmulatedDrive::motor_torque() const {
  return torque_permille() * rated_torque_ * 1e-3;
}

void EmulatedDrive::safety_quick_stop(SafetyStop why, std::uint16_t emcy_code,
                                      std::int64_t now_ns) {
  if (state_ == State::kOperationEnabled) state_ = State::kQuickStopActive;
  target_torque_permille_ = 0.0;
  if (safety_stop_ == SafetyStop::kNone) {
    safety_stop_ = why;
    safety_stop_ns_ = now_ns;
    ++stats_.safety_stops;
    send_emcy(emcy_code, 0x11);  // generic + communication
  }
}

void EmulatedDrive::inject_fault(std::uint16_t error_code, std::int64_t now_ns) {
  if (state_ == State::kFault || state_ == State::kFaultReactionActive) return;
  state_ = State::kFaultReactionActive;
  target_torque_permille_ = 0.0;
  fault_reaction_end_ns_ = now_ns + kFaultReactionNs;
  pending_error_ = error_code;
  send_emcy(error_code, 0x01);
}

DriveEvent EmulatedDrive::handle(const CanFrame& f, std::int64_t now_ns) {
  if (silent_ || f.flags != 0) return DriveEvent::kNone;
  if (f.id == settings_.nmt_cob_id) {
    if (f.len != 2) {
      ++stats_.malformed;
      return DriveEvent::kNone;
    }
    if (f.data[1] != 0 && f.data[1] != node_id_) return DriveEvent::kNone;
    switch (static_cast<NmtCommand>(f.data[0])) {
      case NmtCommand::kStart:
        nmt_ = NmtState::kOperational;
        break;
      case NmtCommand::kStop:
        if (state_ == State::kOperationEnabled)
          safety_quick_stop(SafetyStop::kNmt, canopen::emcy_code::kHeartbeat, now_ns);
        nmt_ = NmtState::kStopped;
        break;
      case NmtCommand::kEnterPreOperational:
        if (state_ == State::kOperationEnabled)
          safety_quick_stop(SafetyStop::kNmt, canopen::emcy_code::kHeartbeat, now_ns);
        nmt_ = NmtState::kPreOperational;
        break;
      case NmtCommand::kResetNode:
      case NmtCommand::kResetCommunication:
        power_on(now_ns);
        return DriveEvent::kReset;
      default:
        ++stats_.malformed;
        break;
    }
    return DriveEvent::kNone;
  }
  if (f.id == settings_.sync_cob_id) {
    if (f.len != 0 && f.len != 1) {
      ++stats_.malformed;
      return DriveEvent::kNone;
    }
    ++stats_.syncs;
    ++sync_count_;
    return nmt_ == NmtState::kOperational ? DriveEvent::kSync : DriveEvent::kNone;
  }
  if (f.id ==
      static_cast<std::uint32_t>(settings_.heartbeat_cob_id_base + settings_.master_node_id)) {
    if (f.len == 1) last_master_heartbeat_ns_ = now_ns;
    return DriveEvent::kNone;
  }
  if (f.id == settings_.sdo_request_cob_id_base + node_id_) {
    SdoMessage req;
    if (nmt_ == NmtState::kStopped) return DriveEvent::kNone;
    bool toggle = false;
    if (upload_active_ && canopen::decode_sdo_upload_segment_request(f, toggle)) {
      serve_upload_segment(toggle);
      return DriveEvent::kNone;
    }
    upload_active_ = false;  // any other request ends the segmented upload
    std::array<std::uint8_t, 7> data{};
    std::size_t n = 0;
    bool last = false;
    if (download_active_ && canopen::decode_sdo_segment(f, toggle, data, n, last)) {
      serve_download_segment(toggle, data, n, last);
      return DriveEvent::kNone;
    }
    download_active_ = false;  // and the segmented download
    std::uint16_t index = 0;
    std::uint8_t sub = 0;
    std::uint32_t size = 0;
    if (canopen::decode_sdo_download_initiate(f, index, sub, size)) {
      serve_download_initiate(index, sub, size);
      return DriveEvent::kNone;
    }
    if (!canopen::decode_sdo(f, req)) {
      ++stats_.malformed;
      return DriveEvent::kNone;
    }
    if (req.command == SdoCommand::kAbort) return DriveEvent::kNone;  // unconfirmed (CiA 301)
    serve_sdo(req);
    return DriveEvent::kNone;
  }
  for (const PdoParameters& p : rpdo_) {
    if (!p.valid() || f.id != (p.cob_id & 0x7FF)) continue;
    if (nmt_ != NmtState::kOperational) return DriveEvent::kNone;
    std::size_t bytes = 0;
    for (std::size_t k = 0; k < p.count; ++k) bytes += (p.entries[k] & 0xFF) / 8;
    if (f.len != bytes || bytes == 0) {
      ++stats_.malformed;
      return DriveEvent::kNone;
    }
    bool has_cw = false;
    bool has_torque = false;
    std::uint16_t cw = last_controlword_;
    double torque = target_torque_permille_;
    std::size_t pos = 0;
    for (std::size_t k = 0; k < p.count; ++k) {
      const std::uint32_t e = p.entries[k];
      const std::size_t n = (e & 0xFF) / 8;
      std::uint32_t u = 0;
      for (std::size_t b = 0; b < n && b < 4; ++b)
        u |= static_cast<std::uint32_t>(f.data[pos + b]) << (8 * b);
      pos += n;
      const auto index = static_cast<std::uint16_t>(e >> 16);
      if (index == canopen::od::kControlword) {
        has_cw = true;
        cw = static_cast<std::uint16_t>(u);
      } else if (index == canopen::od::kTargetTorque) {
        has_torque = true;
        torque = static_cast<std::int16_t>(u & 0xFFFF);
      }
    }
    ++stats_.rpdos;
    last_rpdo_ns_ = now_ns;
    if (rpdos_ignored_) return DriveEvent::kNone;
    if (!has_cw) {
      if (has_torque) target_torque_permille_ = torque;
      return DriveEvent::kSetpoint;
    }
    const State before = state_;
    state_ = cia402::apply_controlword(state_, cw, last_controlword_);
    last_controlword_ = cw;
    if (before == State::kFault && state_ != State::kFault) {
      send_emcy(canopen::emcy_code::kNoError, 0);  // error reset
      pending_error_ = 0;
    }
    if (state_ == State::kSwitchOnDisabled && safety_stop_ != SafetyStop::kNone) {
      safety_stop_ = SafetyStop::kNone;  // the master took over again
      send_emcy(canopen::emcy_code::kNoError, 0);
    }
    // Without the target torque mapped the drive holds none (the factory RPDO1).
    target_torque_permille_ = has_torque ? torque : 0.0;
    if (before != State::kOperationEnabled && state_ == State::kOperationEnabled)
      torque_at_enable_permille_ = target_torque_permille_;
    return DriveEvent::kSetpoint;
  }
  return DriveEvent::kNone;
}

void EmulatedDrive::send_tpdos(const WinchMeasurements& w, int cable) {
  PdoReadings& m = last_measurement_;
  // std::round, not llround: a non-finite reading reaches encode_pdo, which sends 0 for it.
  m.position_counts = std::round(w.motor_angle(cable) / angle_per_count_);
  m.velocity_counts_s = std::round(w.motor_velocity(cable) / angle_per_count_);
  m.torque_actual_permille = std::round(w.motor_torque(cable) * (1e3 / rated_torque_));
  m.cable_force_N = w.cable_force(cable);
  if (nmt_ != NmtState::kOperational || tpdos_muted_) return;
  CanFrame f;
  for (std::size_t n = 0; n < kPdos; ++n) {
    const PdoParameters& p = tpdo_[n];
    if (!p.valid() || p.count == 0) continue;
    const std::uint8_t type = p.transmission_type;
    if (type == 0 || type > 240 || sync_count_ % type != 0) continue;  // synchronous only
    if (n == 1 && tpdo2_muted_) continue;
    encode_tpdo(p, f);
    send(f);
    ++stats_.tpdos_sent;
  }
}

void EmulatedDrive::update(std::int64_t now_ns) {
  if (state_ == State::kFaultReactionActive && now_ns >= fault_reaction_end_ns_)
    state_ = State::kFault;
  if (heartbeat_producer_ms_ > 0 && now_ns >= next_heartbeat_ns_) {
    if (!heartbeat_muted_)
      send(canopen::make_heartbeat(settings_.heartbeat_cob_id_base, node_id_, nmt_));
    next_heartbeat_ns_ = now_ns + static_cast<std::int64_t>(heartbeat_producer_ms_) * kMs;
  }
  const std::uint8_t watched = static_cast<std::uint8_t>((heartbeat_consumer_ >> 16) & 0x7F);
  const std::int64_t consumer_ms = heartbeat_consumer_ & 0xFFFF;
  if (consumer_ms > 0 && watched == settings_.master_node_id && last_master_heartbeat_ns_ != 0 &&
      now_ns - last_master_heartbeat_ns_ > consumer_ms * kMs) {
    last_master_heartbeat_ns_ = 0;  // monitoring restarts with the next heartbeat
    safety_quick_stop(SafetyStop::kMasterHeartbeat, canopen::emcy_code::kHeartbeat, now_ns);
  }
  if (state_ == State::kOperationEnabled && rpdo_timeout_ms_ > 0 && last_rpdo_ns_ != 0 &&
      now_ns - last_rpdo_ns_ > static_cast<std::int64_t>(rpdo_timeout_ms_) * kMs)
    safety_quick_stop(SafetyStop::kRpdoTimeout, canopen::emcy_code::kRpdoTimeout, now_ns);
}

// --- SDO server ---

bool EmulatedDrive::read_object(std::uint16_t index, std::uint8_t sub, std::uint32_t& value,
                                std::uint8_t& size, std::uint32_t& abort) const {
  const auto u32_of = [](double v) {
    return static_cast<std::uint32_t>(static_cast<std::int64_t>(v));
  };
  size = 4;
  if (index >= 0x1400 && index < 0x1C00 && (index & 0x01FC) == 0)
    return read_pdo_object(index, sub, value, size, abort);
  const bool load_cell = index == load_cell_index_ && sub == load_cell_sub_;
  if (!load_cell && index == kRpdoTimeoutIndex && sub == kRpdoTimeoutSubindex) {
    value = rpdo_timeout_ms_;
    size = 2;
    return true;
  }
  if (!load_cell && index >= kVendorFirst && index <= kVendorLast) {
    if (sub >= kVendorSubindices) {
      abort = canopen::sdo_abort::kNoSubindex;
      return false;
    }
    const std::size_t k = vendor_slot(index, sub);
    value = vendor_[k];
    size = vendor_size_[k] != 0 ? vendor_size_[k] : 4;
    return true;
  }
  if (index == load_cell_index_ && (sub == load_cell_sub_ || index >= 0x2000)) {
    if (sub != load_cell_sub_) {
      abort = canopen::sdo_abort::kNoSubindex;
      return false;
    }
    value = static_cast<std::uint32_t>(object_raw(index, sub));
    return true;
  }
  switch (index) {
    case canopen::od::kDeviceName:
    case kLabelIndex: {
      if (sub != 0) break;
      const std::string& name = *text_object(index, sub);
      if (name.size() > 4) {  // serve_sdo answers with a segmented upload
        value = static_cast<std::uint32_t>(name.size());
        size = 0;
        return true;
      }
      value = 0;
      for (std::size_t k = 0; k < name.size(); ++k)
        value |= static_cast<std::uint32_t>(static_cast<unsigned char>(name[k])) << (8 * k);
      size = static_cast<std::uint8_t>(name.size());
      return true;
    }
    case canopen::od::kIdentity: {
      const DriveIdentity& id = options_.identity;
      switch (sub) {
        case 0:
          value = 4;
          size = 1;
          return true;
        case 1:
          value = id.vendor_id;
          return true;
        case 2:
          value = id.product_code;
          return true;
        case 3:
          value = id.revision;
          return true;
        case 4:
          value = id.serial_number;
          return true;
        default:
          abort = canopen::sdo_abort::kNoSubindex;
          return false;
      }
    }
    case canopen::od::kDeviceType:
      value = kDeviceTypeServo;
      break;
    case canopen::od::kConsumerHeartbeatTime:
      if (sub == 0) {
        value = 1;
        size = 1;
        return true;
      }
      if (sub != 1) {
        abort = canopen::sdo_abort::kNoSubindex;
        return false;
      }
      value = heartbeat_consumer_;
      return true;
    case canopen::od::kProducerHeartbeatTime:
      value = heartbeat_producer_ms_;
      size = 2;
      break;
    case canopen::od::kControlword:
      value = last_controlword_;
      size = 2;
      break;
    case canopen::od::kStatusword:
      value = statusword();
      size = 2;
      break;
    case canopen::od::kModesOfOperation:
    case canopen::od::kModesOfOperationDisplay:
      value = static_cast<std::uint8_t>(mode_);
      size = 1;
      break;
    case canopen::od::kPositionActual:
      value = u32_of(last_measurement_.position_counts);
      break;
    case canopen::od::kVelocityActual:
      value = u32_of(last_measurement_.velocity_counts_s);
      break;
    case canopen::od::kTorqueActual:
      value = u32_of(last_measurement_.torque_actual_permille) & 0xFFFF;
      size = 2;
      break;
    case canopen::od::kTargetTorque:
      value = u32_of(target_torque_permille_) & 0xFFFF;
      size = 2;
      break;
    case canopen::od::kMotorRatedTorque:
      value = rated_torque_mNm_;
      break;
    default:
      abort = canopen::sdo_abort::kNoObject;
      return false;
  }
  if (sub != 0) {
    abort = canopen::sdo_abort::kNoSubindex;
    return false;
  }
  return true;
}

bool EmulatedDrive::write_object(std::uint16_t index, std::uint8_t sub, std::uint32_t value,
                                 std::uint8_t size, std::uint32_t& abort) {
  const auto size_ok = [&](std::uint8_t expected) {
    if (size != 0 && size != expected) {
      abort = canopen::sdo_abort::kLengthMismatch;
      return false;
    }
    return true;
  };
  if (index >= 0x1400 && index < 0x1C00 && (index & 0x01FC) == 0) {
    if (!write_pdo_object(index, sub, value, abort)) return false;
    (void)size;
    return true;
  }
  const bool load_cell = index == load_cell_index_ && sub == load_cell_sub_;
  if (!load_cell && index == kRpdoTimeoutIndex && sub == kRpdoTimeoutSubindex) {
    if (!size_ok(2)) return false;
    if (value > 0xFFFF) {
      abort = canopen::sdo_abort::kValueRange;
      return false;
    }
    rpdo_timeout_ms_ = static_cast<std::uint16_t>(value);
    return true;
  }
  if (!load_cell && index >= kVendorFirst && index <= kVendorLast) {
    if (sub >= kVendorSubindices) {
      abort = canopen::sdo_abort::kNoSubindex;
      return false;
    }
    if (size != 0 && size != 1 && size != 2 && size != 4) {
      abort = canopen::sdo_abort::kLengthMismatch;
      return false;
    }
    const std::size_t k = vendor_slot(index, sub);
    vendor_[k] = value;
    vendor_size_[k] = size;
    return true;
  }
  if (!load_cell && index == kLabelIndex) {  // expedited: up to 4 characters
    if (sub != 0) {
      abort = canopen::sdo_abort::kNoSubindex;
      return false;
    }
    label_.clear();
    for (std::size_t k = 0; k < (size != 0 ? size : 4u); ++k) {
      const char c = static_cast<char>((value >> (8 * k)) & 0xFF);
      if (size == 0 && c == '\0') break;
      label_.push_back(c);
    }
    return true;
  }
  switch (index) {
    case canopen::od::kModesOfOperation: {
      if (sub != 0) break;
      if (!size_ok(1)) return false;
      const auto mode = static_cast<std::int8_t>(value & 0xFF);
      if (mode != 0 && mode != 10) {  // only cyclic synchronous torque is emulated
        abort = canopen::sdo_abort::kValueRange;
        return false;
      }
      mode_ = mode;
      return true;
    }
    case canopen::od::kProducerHeartbeatTime:
      if (sub != 0) break;
      if (!size_ok(2)) return false;
      heartbeat_producer_ms_ = static_cast<std::uint16_t>(value);
      return true;
    case canopen::od::kConsumerHeartbeatTime:
      if (sub != 1) break;
      if (!size_ok(4)) return false;
      heartbeat_consumer_ = value;
      last_master_heartbeat_ns_ = 0;
      return true;
    case canopen::od::kDeviceType:
    case canopen::od::kDeviceName:
    case canopen::od::kIdentity:
    case canopen::od::kStatusword:
    case canopen::od::kModesOfOperationDisplay:
    case canopen::od::kPositionActual:
    case canopen::od::kVelocityActual:
    case canopen::od::kTorqueActual:
    case canopen::od::kMotorRatedTorque:
      abort = canopen::sdo_abort::kReadOnly;
      return false;
    default:
      abort = canopen::sdo_abort::kNoObject;
      return false;
  }
  abort = canopen::sdo_abort::kNoSubindex;
  return false;
}

std::size_t EmulatedDrive::vendor_slot(std::uint16_t index, std::uint8_t sub) {
  return static_cast<std::size_t>(index - kVendorFirst) * kVendorSubindices + sub;
}

std::uint32_t EmulatedDrive::vendor_object(std::uint16_t index, std::uint8_t sub) const {
  if (index < kVendorFirst || index > kVendorLast || sub >= kVendorSubindices) return 0;
  return vendor_[vendor_slot(index, sub)];
}

bool EmulatedDrive::read_pdo_object(std::uint16_t index, std::uint8_t sub, std::uint32_t& value,
                                    std::uint8_t& size, std::uint32_t& abort) const {
  const bool tpdo = index >= 0x1800;
  const bool mapping = (index & 0x0200) != 0;
  const PdoParameters& p = (tpdo ? tpdo_ : rpdo_)[index & 0x3];
  size = 4;
  if (mapping) {
    if (sub == 0) {
      value = p.count;
      size = 1;
      return true;
    }
    if (sub > 8) {
      abort = canopen::sdo_abort::kNoSubindex;
      return false;
    }
    value = p.entries[sub - 1];
    return true;
  }
  switch (sub) {
    case 0:
      value = 5;
      size = 1;
      return true;
    case 1:
      value = p.cob_id;
      return true;
    case 2:
      value = p.transmission_type;
      size = 1;
      return true;
    case 3:
      if (!tpdo) break;
      value = p.inhibit_time_100us;
      size = 2;
      return true;
    case 5:
      value = p.event_timer_ms;
      size = 2;
      return true;
    default:
      break;
  }
  abort = canopen::sdo_abort::kNoSubindex;
  return false;
}

bool EmulatedDrive::write_pdo_object(std::uint16_t index, std::uint8_t sub, std::uint32_t value,
                                     std::uint32_t& abort) {
  const bool tpdo = index >= 0x1800;
  const bool mapping = (index & 0x0200) != 0;
  PdoParameters& p = (tpdo ? tpdo_ : rpdo_)[index & 0x3];
  if (!mapping) {
    switch (sub) {
      case 0:
        abort = canopen::sdo_abort::kReadOnly;
        return false;
      case 1: {
        // While valid only bit 31 may change (CiA 301): anything else is refused.
        if (p.valid() && (value & ~canopen::od::kCobIdNotValid) != p.cob_id) {
          abort = canopen::sdo_abort::kValueRange;
          return false;
        }
        if ((value & 0x7FF) == 0 || (value & 0x3FFFF800u) != 0) {
          abort = canopen::sdo_abort::kValueRange;  // 29-bit ids and id 0 are not supported
          return false;
        }
        p.cob_id = value & (canopen::od::kCobIdNotValid | 0x7FF);
        return true;
      }
      case 2: {
        const bool ok = tpdo ? (value >= 1 && value <= 240) || value == 254 || value == 255
                             : value <= 240 || value == 254 || value == 255;
        if (value > 0xFF || !ok) {
          abort = canopen::sdo_abort::kValueRange;
          return false;
        }
        p.transmission_type = static_cast<std::uint8_t>(value);
        return true;
      }
      case 3:
      case 5: {
        if (sub == 3 && !tpdo) {  // an RPDO has no inhibit time
          abort = canopen::sdo_abort::kNoSubindex;
          return false;
        }
        // Like the COB-ID: changed only while the PDO is not valid.
        if (p.valid() || value > 0xFFFF) {
          abort = canopen::sdo_abort::kValueRange;
          return false;
        }
        (sub == 3 ? p.inhibit_time_100us : p.event_timer_ms) = static_cast<std::uint16_t>(value);
        return true;
      }
      default:
        abort = canopen::sdo_abort::kNoSubindex;
        return false;
    }
  }
  if (sub > 8) {
    abort = canopen::sdo_abort::kNoSubindex;
    return false;
  }
  if (p.valid()) {  // mapping changes only while the PDO is not valid
    abort = canopen::sdo_abort::kUnsupportedAccess;
    return false;
  }
  if (sub == 0) {
    if (value > 8) {
      abort = canopen::sdo_abort::kMappingTooLong;
      return false;
    }
    std::uint32_t bits = 0;
    for (std::uint32_t k = 0; k < value; ++k) {
      if (p.entries[k] == 0) {  // count over the entries written
        abort = canopen::sdo_abort::kParameterIncompatible;
        return false;
      }
      bits += p.entries[k] & 0xFF;
    }
    if (bits > 64) {
      abort = canopen::sdo_abort::kMappingTooLong;
      return false;
    }
    p.count = static_cast<std::uint8_t>(value);
    return true;
  }
  if (p.count != 0) {  // entries are written with sub 0 = 0 only
    abort = canopen::sdo_abort::kUnsupportedAccess;
    return false;
  }
  if (value != 0) {
    bool is_signed = false;
    const std::uint8_t bits = mappable_bits(static_cast<std::uint16_t>(value >> 16),
                                            static_cast<std::uint8_t>(value >> 8), tpdo, is_signed);
    if (bits == 0 || bits != (value & 0xFF)) {
      abort = canopen::sdo_abort::kNotMappable;
      return false;
    }
  }
  p.entries[sub - 1] = value;
  return true;
}

const std::string* EmulatedDrive::text_object(std::uint16_t index, std::uint8_t sub) const {
  if (sub != 0) return nullptr;
  if (index == canopen::od::kDeviceName) return &options_.identity.device_name;
  if (index == kLabelIndex) return &label_;
  return nullptr;
}

void EmulatedDrive::serve_download_initiate(std::uint16_t index, std::uint8_t sub,
                                            std::uint32_t size) {
  ++stats_.sdo_requests;
  const std::uint32_t cob = settings_.sdo_response_cob_id_base + node_id_;
  std::uint32_t abort = 0;
  if (index == kLabelIndex && sub == 0) {
    if (size > kLabelMax) abort = canopen::sdo_abort::kLengthTooHigh;
  } else if (text_object(index, sub) != nullptr) {
    abort = canopen::sdo_abort::kReadOnly;  // the device name
  } else {
    // Every other object takes at most 4 bytes: expedited only.
    std::uint32_t value = 0;
    std::uint8_t object_size = 0;
    abort = read_object(index, sub, value, object_size, abort) ? canopen::sdo_abort::kLengthMismatch
                                                                : abort;
  }
  if (abort != 0) {
    send(canopen::make_sdo(cob, SdoMessage{SdoCommand::kAbort, index, sub, 0, abort}));
    ++stats_.sdo_aborts;
    return;
  }
  download_active_ = true;
  download_toggle_ = false;
  download_size_ = size;
  download_text_.clear();
  send(canopen::make_sdo(cob, SdoMessage{SdoCommand::kDownloadResponse, index, sub, 0, 0}));
}

void EmulatedDrive::serve_download_segment(bool toggle, const std::array<std::uint8_t, 7>& data,
                                           std::size_t n, bool last) {
  ++stats_.sdo_requests;
  const std::uint32_t cob = settings_.sdo_response_cob_id_base + node_id_;
  const auto refuse = [&](std::uint32_t code) {
    send(canopen::make_sdo(cob, SdoMessage{SdoCommand::kAbort, kLabelIndex, 0, 0, code}));
    ++stats_.sdo_aborts;
    download_active_ = false;
  };
  if (toggle != download_toggle_) return refuse(canopen::sdo_abort::kToggleBit);
  download_text_.append(reinterpret_cast<const char*>(data.data()), n);
  if (download_text_.size() > kLabelMax) return refuse(canopen::sdo_abort::kLengthTooHigh);
  if (last && download_size_ != 0 && download_text_.size() != download_size_)
    return refuse(canopen::sdo_abort::kLengthMismatch);
  send(canopen::make_sdo_download_segment_response(cob, toggle));
  download_toggle_ = !download_toggle_;
  if (!last) return;
  download_active_ = false;
  label_ = download_text_;
}

void EmulatedDrive::serve_upload_segment(bool toggle) {
  ++stats_.sdo_requests;
  const std::string& name = upload_text_;
  const std::uint32_t cob = settings_.sdo_response_cob_id_base + node_id_;
  if (toggle != upload_toggle_) {
    SdoMessage abort{SdoCommand::kAbort, upload_index_, 0, 0, canopen::sdo_abort::kToggleBit};
    send(canopen::make_sdo(cob, abort));
    ++stats_.sdo_aborts;
    upload_active_ = false;
    return;
  }
  const std::size_t n = std::min<std::size_t>(7, name.size() - upload_offset_);
  const bool last = upload_offset_ + n >= name.size();
  send(canopen::make_sdo_segment(
      cob, toggle, reinterpret_cast<const std::uint8_t*>(name.data()) + upload_offset_, n, last));
  upload_offset_ += n;
  upload_toggle_ = !upload_toggle_;
  if (last) upload_active_ = false;
}

void EmulatedDrive::serve_sdo(const SdoMessage& req) {
  ++stats_.sdo_requests;
  if (key(req.index, req.subindex) == stale_abort_object_) {
    stale_abort_object_ = 0xFFFFFFFF;
    send(canopen::make_sdo(settings_.sdo_response_cob_id_base + node_id_,
                           SdoMessage{SdoCommand::kAbort, canopen::od::kDeviceName, 0, 0,
                                      canopen::sdo_abort::kUnknownCommand}));
  }
  SdoMessage resp;
  resp.index = req.index;
  resp.subindex = req.subindex;
  std::uint32_t abort = canopen::sdo_abort::kUnknownCommand;
  bool ok = false;
  const std::string* text = text_object(req.index, req.subindex);
  if (req.command == SdoCommand::kUploadRequest && text != nullptr && text->size() > 4) {
    resp.command = SdoCommand::kUploadSegmented;
    resp.value = static_cast<std::uint32_t>(text->size());
    upload_text_ = *text;
    upload_index_ = req.index;
    upload_active_ = true;
    upload_toggle_ = false;
    upload_offset_ = 0;
    send(canopen::make_sdo(settings_.sdo_response_cob_id_base + node_id_, resp));
    return;
  }
  if (req.command == SdoCommand::kUploadRequest) {
    ok = read_object(req.index, req.subindex, resp.value, resp.size, abort);
    if (ok && corrupt_written_ && key(req.index, req.subindex) == corrupt_object_)
      resp.value = corrupt_value_;
    resp.command = SdoCommand::kUploadResponse;
  } else if (req.command == SdoCommand::kDownloadRequest) {
    ok = write_object(req.index, req.subindex, req.value, req.size, abort);
    if (ok && key(req.index, req.subindex) == corrupt_object_) corrupt_written_ = true;
    resp.command = SdoCommand::kDownloadResponse;
    resp.value = 0;
    if (ok && key(req.index, req.subindex) == lost_answer_object_) {
      lost_answer_object_ = 0xFFFFFFFF;
      return;  // done, but the answer never arrives
    }
  }
  if (!ok) {
    resp.command = SdoCommand::kAbort;
    resp.size = 0;
    resp.value = abort;
    ++stats_.sdo_aborts;
  }
  send(canopen::make_sdo(settings_.sdo_response_cob_id_base + node_id_, resp));
}

}  // namespace cablecue::emulation
