#include "cablecue/emulation/drive_emulator.hpp"

#include <cmath>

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

EmulatedDrive::EmulatedDrive(CanBus& bus, const CanSettings& settings, std::uint8_t node_id,
                             const WinchParameters& winch)
    : bus_(bus),
      settings_(settings),
      node_id_(node_id),
      angle_per_count_(motor_angle_per_count(winch)),
      rated_torque_(winch.rated_torque),
      rated_torque_mNm_(static_cast<std::uint32_t>(std::llround(winch.rated_torque * 1000.0))) {}

void EmulatedDrive::reset_application() {
  state_ = State::kSwitchOnDisabled;
  last_controlword_ = 0;
  target_torque_permille_ = 0.0;
  mode_ = 0;
  heartbeat_producer_ms_ = kDefaultHeartbeatMs;
  heartbeat_consumer_ = 0;
  last_master_heartbeat_ns_ = 0;
  last_rpdo_ns_ = 0;
  safety_stop_ = SafetyStop::kNone;
  pending_error_ = 0;
}

void EmulatedDrive::power_on(std::int64_t now_ns) {
  reset_application();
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
    if (!canopen::decode_sdo(f, req)) {
      ++stats_.malformed;
      return DriveEvent::kNone;
    }
    serve_sdo(req);
    return DriveEvent::kNone;
  }
  if (f.id == settings_.rpdo1.cob_id(node_id_)) {
    if (nmt_ != NmtState::kOperational) return DriveEvent::kNone;
    canopen::PdoValues v{};
    if (!canopen::decode_pdo(settings_.rpdo1, f, v)) {
      ++stats_.malformed;
      return DriveEvent::kNone;
    }
    ++stats_.rpdos;
    last_rpdo_ns_ = now_ns;
    if (rpdos_ignored_) return DriveEvent::kNone;
    const auto cw = static_cast<std::uint16_t>(canopen::value(v, PdoSignal::kControlword));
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
    target_torque_permille_ = canopen::value(v, PdoSignal::kTargetTorque);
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
  canopen::PdoValues v{};
  canopen::value(v, PdoSignal::kStatusword) = statusword();
  canopen::value(v, PdoSignal::kPositionActual) = m.position_counts;
  canopen::value(v, PdoSignal::kTorqueActual) = m.torque_actual_permille;
  canopen::value(v, PdoSignal::kVelocityActual) = m.velocity_counts_s;
  canopen::value(v, PdoSignal::kCableForce) = m.cable_force_N;
  CanFrame f;
  canopen::encode_pdo(settings_.tpdo1, node_id_, v, f);
  send(f);
  ++stats_.tpdos_sent;
  if (tpdo2_muted_) return;
  canopen::encode_pdo(settings_.tpdo2, node_id_, v, f);
  send(f);
  ++stats_.tpdos_sent;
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
  if (state_ == State::kOperationEnabled && settings_.drive_rpdo_timeout_ms > 0 &&
      last_rpdo_ns_ != 0 &&
      now_ns - last_rpdo_ns_ > static_cast<std::int64_t>(settings_.drive_rpdo_timeout_ms) * kMs)
    safety_quick_stop(SafetyStop::kRpdoTimeout, canopen::emcy_code::kRpdoTimeout, now_ns);
}

// --- SDO server ---

bool EmulatedDrive::read_object(std::uint16_t index, std::uint8_t sub, std::uint32_t& value,
                                std::uint8_t& size, std::uint32_t& abort) const {
  const auto u32_of = [](double v) {
    return static_cast<std::uint32_t>(static_cast<std::int64_t>(v));
  };
  size = 4;
  switch (index) {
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

void EmulatedDrive::serve_sdo(const SdoMessage& req) {
  ++stats_.sdo_requests;
  SdoMessage resp;
  resp.index = req.index;
  resp.subindex = req.subindex;
  std::uint32_t abort = canopen::sdo_abort::kUnknownCommand;
  bool ok = false;
  if (req.command == SdoCommand::kUploadRequest) {
    ok = read_object(req.index, req.subindex, resp.value, resp.size, abort);
    resp.command = SdoCommand::kUploadResponse;
  } else if (req.command == SdoCommand::kDownloadRequest) {
    ok = write_object(req.index, req.subindex, req.value, req.size, abort);
    resp.command = SdoCommand::kDownloadResponse;
    resp.value = 0;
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
