#include "cablecue/drivers/canopen_master.hpp"

#include <cmath>
#include <cstdio>
#include <limits>

namespace cablecue::drivers {

using canopen::NmtCommand;
using canopen::NmtState;
using canopen::SdoCommand;
using canopen::SdoMessage;

namespace {
constexpr std::uint16_t kTpdoCommunicationBase = canopen::od::kTpdoCommunication;
}  // namespace

const char* to_string(SdoStatus status) {
  switch (status) {
    case SdoStatus::kOk:
      return "ok";
    case SdoStatus::kTimeout:
      return "timeout";
    case SdoStatus::kAborted:
      return "aborted";
    case SdoStatus::kBusError:
      return "bus error";
    case SdoStatus::kUnexpected:
      return "unexpected response";
  }
  return "?";
}

const char* to_string(StartUpStatus status) {
  switch (status) {
    case StartUpStatus::kOk:
      return "ok";
    case StartUpStatus::kBootTimeout:
      return "no boot-up";
    case StartUpStatus::kSdoFailed:
      return "SDO failed";
    case StartUpStatus::kModeMismatch:
      return "mode of operation not accepted";
    case StartUpStatus::kNotOperational:
      return "not operational";
    case StartUpStatus::kIdentityMismatch:
      return "identity mismatch";
    case StartUpStatus::kVerifyFailed:
      return "read-back mismatch";
  }
  return "?";
}

namespace {
constexpr std::int64_t kMs = 1'000'000;
constexpr const char* kIdentityNames[] = {"vendor id", "product code", "revision", "serial number"};
}  // namespace

std::string describe(const StartUpResult& r) {
  if (r.status == StartUpStatus::kOk) return "ok";
  char object[16];
  std::snprintf(object, sizeof object, "0x%04X:%02X", static_cast<unsigned>(r.index),
                static_cast<unsigned>(r.subindex));
  char buf[256];
  switch (r.status) {
    case StartUpStatus::kSdoFailed:
      if (r.sdo == SdoStatus::kAborted)
        std::snprintf(buf, sizeof buf, "node %u: SDO %s %s aborted 0x%08X (%s)",
                      static_cast<unsigned>(r.node_id), r.write ? "write" : "read", object,
                      static_cast<unsigned>(r.abort_code), canopen::sdo_abort_text(r.abort_code));
      else
        std::snprintf(buf, sizeof buf, "node %u: SDO %s %s failed: %s",
                      static_cast<unsigned>(r.node_id), r.write ? "write" : "read", object,
                      to_string(r.sdo));
      break;
    case StartUpStatus::kIdentityMismatch:
      std::snprintf(buf, sizeof buf, "node %u: identity %s (%s) expected 0x%08X, got 0x%08X",
                    static_cast<unsigned>(r.node_id), object,
                    r.subindex >= 1 && r.subindex <= 4 ? kIdentityNames[r.subindex - 1] : "?",
                    static_cast<unsigned>(r.expected), static_cast<unsigned>(r.got));
      break;
    case StartUpStatus::kVerifyFailed:
      std::snprintf(buf, sizeof buf, "node %u: %s read back 0x%08X, written 0x%08X",
                    static_cast<unsigned>(r.node_id), object, static_cast<unsigned>(r.got),
                    static_cast<unsigned>(r.expected));
      break;
    case StartUpStatus::kModeMismatch:
      std::snprintf(buf, sizeof buf, "node %u: %s mode of operation expected %d, got %d",
                    static_cast<unsigned>(r.node_id), object,
                    static_cast<int>(static_cast<std::int8_t>(r.expected & 0xFF)),
                    static_cast<int>(static_cast<std::int8_t>(r.got & 0xFF)));
      break;
    default:
      std::snprintf(buf, sizeof buf, "node %u: %s", static_cast<unsigned>(r.node_id),
                    to_string(r.status));
      break;
  }
  return buf;
}

CanopenMaster::CanopenMaster(CanBus& bus, const CanSettings& settings)
    : bus_(bus), settings_(settings) {
  const std::size_t n = settings_.node_ids.size();
  nodes_.resize(n);
  feedback_.resize(n);
  device_names_.resize(n);
  const auto route = [this](std::uint32_t id, Kind kind, std::size_t index) {
    if (id < routes_.size()) routes_[id] = Route{kind, static_cast<std::uint8_t>(index)};
  };
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint8_t id = settings_.node_ids[i];
    nodes_[i].node_id = id;
    route(settings_.tpdo1.cob_id(id), Kind::kTpdo1, i);
    route(settings_.tpdo2.cob_id(id), Kind::kTpdo2, i);
    route(settings_.emcy_cob_id_base + id, Kind::kEmcy, i);
    route(settings_.heartbeat_cob_id_base + id, Kind::kHeartbeat, i);
    route(settings_.sdo_response_cob_id_base + id, Kind::kSdo, i);
  }
  if (settings_.imu.enabled) {
    route(settings_.imu.accel.cob_id(0), Kind::kImuAccel, 0);
    route(settings_.imu.gyro.cob_id(0), Kind::kImuGyro, 0);
  }
}

int CanopenMaster::index_of(std::uint8_t node) const {
  for (std::size_t i = 0; i < nodes_.size(); ++i)
    if (nodes_[i].node_id == node) return static_cast<int>(i);
  return -1;
}

void CanopenMaster::dispatch(const CanFrame& f, bool in_window) {
  const Route r = (f.flags == 0 && f.id < routes_.size()) ? routes_[f.id] : Route{};
  if (r.kind == Kind::kNone) {
    ++stats_.unknown_frames;
    return;
  }
  NodeStatus& node = nodes_[r.index];
  DriveFeedback& fb = feedback_[r.index];
  switch (r.kind) {
    case Kind::kTpdo1:
    case Kind::kTpdo2: {
      const bool first = r.kind == Kind::kTpdo1;
      const PdoLayout& layout = first ? settings_.tpdo1 : settings_.tpdo2;
      if (!canopen::decode_pdo(layout, f, values_)) {
        ++stats_.malformed_frames;
        return;
      }
      if (!in_window) {
        ++node.late_tpdos;
        ++stats_.late_frames;
        return;
      }
      bool& fresh = first ? fb.tpdo1_fresh : fb.tpdo2_fresh;
      if (fresh) {
        ++stats_.duplicate_tpdos;
        return;
      }
      fresh = true;
      (first ? fb.tpdo1_time_ns : fb.tpdo2_time_ns) = f.timestamp_ns;
      if (f.timestamp_ns > last_tpdo_time_ns_) last_tpdo_time_ns_ = f.timestamp_ns;
      ++received_;
      for (const PdoField& field : layout.fields) {
        const double v = canopen::value(values_, field.signal);
        switch (field.signal) {
          case PdoSignal::kStatusword:
            fb.statusword = static_cast<std::uint16_t>(v);
            fb.state = cia402::decode_statusword(fb.statusword);
            break;
          case PdoSignal::kPositionActual:
            fb.position_counts = v;
            break;
          case PdoSignal::kVelocityActual:
            fb.velocity_counts_s = v;
            break;
          case PdoSignal::kTorqueActual:
            fb.torque_actual_permille = v;
            break;
          case PdoSignal::kCableForce:
            fb.cable_force_N = v;
            break;
          default:
            break;
        }
      }
      return;
    }
    case Kind::kEmcy: {
      canopen::EmcyMessage emcy;
      if (!canopen::decode_emcy(f, emcy)) {
        ++stats_.malformed_frames;
        return;
      }
      node.last_emcy = emcy;
      node.last_emcy_ns = f.timestamp_ns;
      node.emcy_active = emcy.error_code != canopen::emcy_code::kNoError;
      ++node.emcy_count;
      ++stats_.emcy_received;
      return;
    }
    case Kind::kHeartbeat: {
      if (f.len != 1) {
        ++stats_.malformed_frames;
        return;
      }
      const auto state = static_cast<NmtState>(f.data[0]);
      if (state != NmtState::kBootUp && state != NmtState::kStopped &&
          state != NmtState::kOperational && state != NmtState::kPreOperational) {
        ++stats_.malformed_frames;
        return;
      }
      if (state == NmtState::kBootUp) {
        node.boot_up_seen = true;
        if (started_) node.rebooted = true;
      }
      node.nmt = state == NmtState::kBootUp ? NmtState::kPreOperational : state;
      node.last_heartbeat_ns = f.timestamp_ns;
      node.heartbeat_lost = false;
      return;
    }
    case Kind::kSdo: {
      SdoMessage msg;
      if (!canopen::decode_sdo(f, msg)) {
        ++stats_.malformed_frames;
        return;
      }
      if (sdo_node_index_ == static_cast<int>(r.index) && !sdo_answered_) {
        // An answer that names another object is not this transfer's (a late abort of an
        // earlier one, a foreign frame): ignored, the wait goes on. Segments name none.
        const bool names_object = msg.command == SdoCommand::kAbort ||
                                  msg.command == SdoCommand::kUploadResponse ||
                                  msg.command == SdoCommand::kDownloadResponse ||
                                  msg.command == SdoCommand::kUploadSegmented;
        if (names_object && (msg.index != sdo_pending_index_ || msg.subindex != sdo_pending_sub_)) {
          ++stats_.sdo_stale_answers;
          return;
        }
        sdo_answer_ = msg;
        sdo_answer_frame_ = f;
        sdo_answered_ = true;
      }
      return;
    }
    case Kind::kImuAccel:
    case Kind::kImuGyro: {
      const bool accel = r.kind == Kind::kImuAccel;
      if (!canopen::decode_pdo(accel ? settings_.imu.accel : settings_.imu.gyro, f, values_)) {
        ++stats_.malformed_frames;
        return;
      }
      if (!in_window) {
        ++stats_.late_frames;
        return;
      }
      bool& fresh = accel ? imu_.accel_fresh : imu_.gyro_fresh;
      if (fresh) {
        ++stats_.duplicate_tpdos;
        return;
      }
      fresh = true;
      ++received_;
      if (f.timestamp_ns > last_tpdo_time_ns_) last_tpdo_time_ns_ = f.timestamp_ns;
      const PdoSignal first = accel ? PdoSignal::kImuAccelX : PdoSignal::kImuGyroX;
      auto& out = accel ? imu_.specific_force : imu_.angular_velocity;
      for (std::size_t k = 0; k < 3; ++k) out[k] = values_[static_cast<std::size_t>(first) + k];
      // Both vectors, whichever PDO arrives last.
      const auto inside = [](const std::array<double, 3>& v, double limit) {
        return std::abs(v[0]) <= limit && std::abs(v[1]) <= limit && std::abs(v[2]) <= limit;
      };
      imu_.in_range = inside(imu_.specific_force, settings_.imu.accel_range) &&
                      inside(imu_.angular_velocity, settings_.imu.gyro_range);
      return;
    }
    case Kind::kNone:
      return;
  }
}

std::size_t CanopenMaster::drain(std::int64_t deadline_ns, bool in_window) {
  const std::size_t n = bus_.receive(deadline_ns, rx_);
  for (std::size_t i = 0; i < n; ++i) dispatch(rx_[i], in_window);
  return n;
}

void CanopenMaster::check_heartbeats(std::int64_t now) {
  const std::int64_t timeout = static_cast<std::int64_t>(settings_.heartbeat_consumer_ms) * kMs;
  for (auto& node : nodes_) {
    if (node.heartbeat_lost || node.last_heartbeat_ns == 0) continue;
    if (now - node.last_heartbeat_ns > timeout) {
      node.heartbeat_lost = true;
      ++node.heartbeat_timeouts;
    }
  }
}

// --- per cycle ---

void CanopenMaster::begin_cycle() {
  // Whatever is queued now arrived after the previous window closed.
  while (drain(0, false) == rx_.size()) {
  }
  for (auto& fb : feedback_) fb.tpdo1_fresh = fb.tpdo2_fresh = false;
  imu_.accel_fresh = imu_.gyro_fresh = false;
  received_ = 0;
  last_tpdo_time_ns_ = 0;

  const std::int64_t now = bus_.now_ns();
  check_heartbeats(now);
  if (now >= next_heartbeat_ns_) {
    if (bus_.send(canopen::make_heartbeat(settings_.heartbeat_cob_id_base, settings_.master_node_id,
                                          NmtState::kOperational)) != SendResult::kSent)
      ++stats_.heartbeat_send_failures;
    next_heartbeat_ns_ = now + static_cast<std::int64_t>(settings_.heartbeat_producer_ms) * kMs;
  }
  sync_time_ns_ = bus_.now_ns();
  if (bus_.send(canopen::make_sync(settings_.sync_cob_id)) != SendResult::kSent)
    ++stats_.sync_send_failures;
  ++stats_.cycles;
}

CollectResult CanopenMaster::collect(std::int64_t deadline_ns) {
  CollectResult result;
  result.expected = static_cast<std::uint32_t>(2 * nodes_.size());
  if (settings_.imu.enabled) result.expected += 2;
  while (received_ < result.expected) {
    if (drain(deadline_ns, true) == 0 && bus_.now_ns() >= deadline_ns) break;
  }
  check_heartbeats(bus_.now_ns());
  for (std::size_t i = 0; i < nodes_.size(); ++i) {
    NodeStatus& node = nodes_[i];
    const DriveFeedback& fb = feedback_[i];
    if (!fb.tpdo1_fresh) {
      result.missing_tpdo1 |= 1u << i;
      ++node.missing_tpdo1;
    }
    if (!fb.tpdo2_fresh) {
      result.missing_tpdo2 |= 1u << i;
      ++node.missing_tpdo2;
    }
    // Each TPDO supervised alike: missing_pdo_fault_count windows in a row without it.
    node.consecutive_missing_tpdo1 = fb.tpdo1_fresh ? 0 : node.consecutive_missing_tpdo1 + 1;
    node.consecutive_missing_tpdo2 = fb.tpdo2_fresh ? 0 : node.consecutive_missing_tpdo2 + 1;
    if (node.consecutive_missing_tpdo1 >= settings_.missing_pdo_fault_count ||
        node.consecutive_missing_tpdo2 >= settings_.missing_pdo_fault_count)
      node.pdo_timeout = true;
    if (fb.tpdo1_fresh && fb.tpdo2_fresh) node.pdo_timeout = false;
    if (fb.tpdo1_fresh) check_state(node, fb.state);
  }
  result.received = received_;
  result.complete = received_ == result.expected;
  result.sync_time_ns = sync_time_ns_;
  result.last_tpdo_time_ns = last_tpdo_time_ns_;
  return result;
}

void CanopenMaster::check_state(NodeStatus& node, cia402::State state) {
  if (node.readings_since_target < std::numeric_limits<std::uint32_t>::max())
    ++node.readings_since_target;
  const bool enabled = state == cia402::State::kOperationEnabled;
  if (node.target == cia402::Target::kEnabled) {
    if (enabled) {
      node.enable_reached = true;
    } else if (node.enable_reached) {
      node.unexpected_state = true;  // it left operation enabled on its own
    }
  } else if (enabled && node.readings_since_target >= 2) {
    node.unexpected_state = true;  // the disable or quick stop was not followed
  }
}

void CanopenMaster::send_setpoints(std::span<const double> torque_permille) {
  const bool sizes_ok = torque_permille.size() == nodes_.size();
  if (!sizes_ok) stats_.setpoints_rejected += nodes_.size();
  const double limit = settings_.torque_limit_permille;
  canopen::PdoValues out{};
  for (std::size_t i = 0; i < nodes_.size(); ++i) {
    NodeStatus& node = nodes_[i];
    const DriveFeedback& fb = feedback_[i];
    // Without a fresh statusword the drive's state is not known: repeat the last command while
    // heading up; a stop is commanded whatever the state (quick stop: transition 11 from
    // operation enabled, else to switch on disabled; disable voltage from any state), so a drive
    // whose TPDOs are lost is not left enabled at zero torque with its brake open.
    // A drive that left operation enabled on its own is not stepped back up behind the
    // operator's back: it is held with its power stage off until a new target is requested.
    std::uint16_t cw = node.last_controlword;
    const bool resetting = fb.state == cia402::State::kFault && node.fault_reset_requested;
    if (node.target == cia402::Target::kEnabled && node.enable_reached &&
        fb.state != cia402::State::kOperationEnabled && !resetting)
      cw = cia402::controlword::kDisableVoltage;
    else if (fb.tpdo1_fresh)
      cw = cia402::next_controlword(fb.state, node.target, node.fault_reset_requested,
                                    node.last_controlword);
    else if (node.target == cia402::Target::kQuickStop)
      cw = cia402::controlword::kQuickStop;
    else if (node.target == cia402::Target::kDisabled)
      cw = cia402::controlword::kDisableVoltage;
    // The RPDO that enables operation (from switched on) already carries the torque, so that
    // the winch is held while the drive's brake opens.
    double torque = 0.0;
    const bool operating = fb.state == cia402::State::kOperationEnabled ||
                           fb.state == cia402::State::kSwitchedOn;
    if (operating && node.target == cia402::Target::kEnabled &&
        cw == cia402::controlword::kEnableOperation) {
      torque = sizes_ok ? torque_permille[i] : 0.0;
      if (!std::isfinite(torque)) {
        ++stats_.setpoints_rejected;
        torque = 0.0;
      } else if (torque > limit || torque < -limit) {
        ++stats_.setpoints_clipped;
        torque = torque > limit ? limit : -limit;
      }
    }
    if (fb.state != cia402::State::kFault) node.fault_reset_requested = false;
    canopen::value(out, PdoSignal::kControlword) = cw;
    canopen::value(out, PdoSignal::kTargetTorque) = torque;
    CanFrame frame;
    canopen::encode_pdo(settings_.rpdo1, node.node_id, out, frame);
    if (bus_.send(frame) != SendResult::kSent) ++stats_.rpdo_send_failures;
    node.last_controlword = cw;
    node.last_target_torque = static_cast<std::int16_t>(std::lround(torque));
  }
}

void CanopenMaster::request_enable() {
  set_target(cia402::Target::kEnabled);
}
void CanopenMaster::request_disable() {
  set_target(cia402::Target::kDisabled);
}
void CanopenMaster::request_quick_stop() {
  set_target(cia402::Target::kQuickStop);
}
void CanopenMaster::set_target(cia402::Target target) {
  for (auto& n : nodes_) {
    n.target = target;
    n.enable_reached = false;
    n.unexpected_state = false;
    n.readings_since_target = 0;
  }
}
bool CanopenMaster::any_rebooted() const {
  for (const auto& n : nodes_)
    if (n.rebooted) return true;
  return false;
}
void CanopenMaster::request_fault_reset() {
  for (std::size_t i = 0; i < nodes_.size(); ++i) {
    if (feedback_[i].state == cia402::State::kFault) nodes_[i].fault_reset_requested = true;
    nodes_[i].emcy_active = false;
  }
}

bool CanopenMaster::all_in(cia402::State state) const {
  for (const auto& fb : feedback_)
    if (fb.state != state) return false;
  return true;
}

std::uint32_t CanopenMaster::fault_mask() const {
  std::uint32_t mask = 0;
  for (std::size_t i = 0; i < nodes_.size(); ++i) {
    const NodeStatus& n = nodes_[i];
    const bool fault = feedback_[i].state == cia402::State::kFault ||
                       feedback_[i].state == cia402::State::kFaultReactionActive || n.emcy_active ||
                       n.heartbeat_lost || n.pdo_timeout || n.rebooted || n.unexpected_state;
    if (fault) mask |= 1u << i;
  }
  return mask;
}

// --- start-up ---

void CanopenMaster::send_nmt(NmtCommand command, std::uint8_t node) {
  (void)bus_.send(canopen::make_nmt(settings_.nmt_cob_id, command, node));
}

SdoStatus CanopenMaster::sdo_transfer(std::uint8_t node, const SdoMessage& request,
                                      SdoMessage& response, std::uint32_t* abort_code) {
  const int index = index_of(node);
  if (index < 0) return SdoStatus::kUnexpected;
  sdo_pending_index_ = request.index;
  sdo_pending_sub_ = request.subindex;
  const CanFrame frame = canopen::make_sdo(settings_.sdo_request_cob_id_base + node, request);
  for (std::uint32_t attempt = 0; attempt <= settings_.sdo_retries; ++attempt) {
    const SdoStatus e = sdo_exchange(index, frame);
    if (e == SdoStatus::kTimeout) continue;
    if (e != SdoStatus::kOk) return e;
    response = sdo_answer_;
    if (response.command == SdoCommand::kAbort) {
      ++stats_.sdo_aborts;
      if (abort_code) *abort_code = response.value;
      return SdoStatus::kAborted;
    }
    if (response.index != request.index || response.subindex != request.subindex)
      return SdoStatus::kUnexpected;
    return SdoStatus::kOk;
  }
  return SdoStatus::kTimeout;
}

SdoStatus CanopenMaster::sdo_exchange(int index, const CanFrame& request) {
  sdo_node_index_ = index;
  sdo_answered_ = false;
  if (bus_.send(request) != SendResult::kSent) {
    sdo_node_index_ = -1;
    return SdoStatus::kBusError;
  }
  const std::int64_t deadline =
      bus_.now_ns() + static_cast<std::int64_t>(settings_.sdo_timeout_ms) * kMs;
  while (!sdo_answered_ && bus_.now_ns() < deadline) drain(deadline, false);
  sdo_node_index_ = -1;
  if (!sdo_answered_) {
    ++stats_.sdo_timeouts;
    return SdoStatus::kTimeout;
  }
  return SdoStatus::kOk;
}

SdoStatus CanopenMaster::sdo_read_string(std::uint8_t node, std::uint16_t index,
                                         std::uint8_t subindex, std::string& value,
                                         std::uint32_t* abort_code) {
  const int i = index_of(node);
  if (i < 0) return SdoStatus::kUnexpected;
  SdoMessage req{SdoCommand::kUploadRequest, index, subindex, 0, 0};
  SdoMessage resp;
  const SdoStatus s = sdo_transfer(node, req, resp, abort_code);
  if (s != SdoStatus::kOk) return s;
  value.clear();
  if (resp.command == SdoCommand::kUploadResponse) {
    const std::size_t n = resp.size != 0 ? resp.size : 4;
    for (std::size_t k = 0; k < n; ++k) {
      const char c = static_cast<char>((resp.value >> (8 * k)) & 0xFF);
      if (resp.size == 0 && c == '\0') break;
      value.push_back(c);
    }
    return SdoStatus::kOk;
  }
  if (resp.command != SdoCommand::kUploadSegmented) return SdoStatus::kUnexpected;
  const std::uint32_t request_id = settings_.sdo_request_cob_id_base + node;
  const auto abort_transfer = [&](std::uint32_t code) {
    (void)bus_.send(
        canopen::make_sdo(request_id, SdoMessage{SdoCommand::kAbort, index, subindex, 0, code}));
  };
  const std::size_t size = resp.value;
  bool toggle = false;
  // At most size / 7 + 1 segments; a server sending more is cut off.
  for (std::size_t segments = 0; segments <= size / 7 + 1; ++segments) {
    const SdoStatus e =
        sdo_exchange(i, canopen::make_sdo_upload_segment_request(request_id, toggle));
    if (e == SdoStatus::kTimeout) abort_transfer(canopen::sdo_abort::kTimeout);
    if (e != SdoStatus::kOk) return e;
    if (sdo_answer_.command == SdoCommand::kAbort) {
      ++stats_.sdo_aborts;
      if (abort_code) *abort_code = sdo_answer_.value;
      return SdoStatus::kAborted;
    }
    bool t = false;
    bool last = false;
    std::size_t n = 0;
    std::array<std::uint8_t, 7> data{};
    if (!canopen::decode_sdo_upload_segment(sdo_answer_frame_, t, data, n, last)) {
      abort_transfer(canopen::sdo_abort::kUnknownCommand);
      return SdoStatus::kUnexpected;
    }
    if (t != toggle) {
      abort_transfer(canopen::sdo_abort::kToggleBit);
      return SdoStatus::kUnexpected;
    }
    value.append(reinterpret_cast<const char*>(data.data()), n);
    toggle = !toggle;
    if (last) return value.size() == size || size == 0 ? SdoStatus::kOk : SdoStatus::kUnexpected;
  }
  abort_transfer(canopen::sdo_abort::kGeneral);
  return SdoStatus::kUnexpected;
}

SdoStatus CanopenMaster::sdo_write(std::uint8_t node, std::uint16_t index, std::uint8_t subindex,
                                   std::uint32_t value, std::uint8_t size,
                                   std::uint32_t* abort_code) {
  SdoMessage req{SdoCommand::kDownloadRequest, index, subindex, size, value};
  SdoMessage resp;
  const SdoStatus s = sdo_transfer(node, req, resp, abort_code);
  if (s == SdoStatus::kOk && resp.command != SdoCommand::kDownloadResponse)
    return SdoStatus::kUnexpected;
  return s;
}

SdoStatus CanopenMaster::sdo_read(std::uint8_t node, std::uint16_t index, std::uint8_t subindex,
                                  std::uint32_t& value, std::uint32_t* abort_code) {
  SdoMessage req{SdoCommand::kUploadRequest, index, subindex, 0, 0};
  SdoMessage resp;
  const SdoStatus s = sdo_transfer(node, req, resp, abort_code);
  if (s != SdoStatus::kOk) return s;
  if (resp.command != SdoCommand::kUploadResponse) return SdoStatus::kUnexpected;
  value = resp.value;
  return SdoStatus::kOk;
}

bool CanopenMaster::all_booted() const {
  // State was cleared and stale frames dropped at the reset: any heartbeat since proves life
  // (the boot-up message itself may have been lost).
  for (const auto& n : nodes_)
    if (!n.boot_up_seen && n.last_heartbeat_ns == 0) return false;
  return true;
}

bool CanopenMaster::all_operational() const {
  for (const auto& n : nodes_)
    if (n.nmt != NmtState::kOperational) return false;
  return true;
}

bool CanopenMaster::wait_for(std::int64_t deadline_ns, bool (CanopenMaster::*done)() const) {
  while (!(this->*done)()) {
    if (bus_.now_ns() >= deadline_ns) return false;
    drain(deadline_ns, false);
  }
  return true;
}

bool CanopenMaster::configure_drive(NodeStatus& n, StartUpResult& result) {
  const std::uint8_t id = n.node_id;
  const auto sdo_failed = [&](std::uint16_t index, std::uint8_t sub, bool write, SdoStatus s,
                              std::uint32_t abort) {
    result.status = StartUpStatus::kSdoFailed;
    result.node_id = id;
    result.index = index;
    result.subindex = sub;
    result.write = write;
    result.sdo = s;
    result.abort_code = s == SdoStatus::kAborted ? abort : 0;
    return false;
  };
  const auto mismatch = [&](StartUpStatus status, std::uint16_t index, std::uint8_t sub,
                            std::uint32_t expected, std::uint32_t got) {
    result.status = status;
    result.node_id = id;
    result.index = index;
    result.subindex = sub;
    result.expected = expected;
    result.got = got;
    return false;
  };
  const auto mask_of = [](std::uint8_t size) {
    return size >= 4 ? 0xFFFFFFFFu : (1u << (8 * size)) - 1u;
  };
  const auto read = [&](std::uint16_t index, std::uint8_t sub, std::uint32_t& value) {
    std::uint32_t abort = 0;
    const SdoStatus s = sdo_read(id, index, sub, value, &abort);
    return s == SdoStatus::kOk || sdo_failed(index, sub, false, s, abort);
  };
  const auto write = [&](std::uint16_t index, std::uint8_t sub, std::uint32_t value,
                         std::uint8_t size) {
    std::uint32_t abort = 0;
    const SdoStatus s = sdo_write(id, index, sub, value & mask_of(size), size, &abort);
    return s == SdoStatus::kOk || sdo_failed(index, sub, true, s, abort);
  };
  const auto verify = [&](std::uint16_t index, std::uint8_t sub, std::uint32_t expected,
                          std::uint8_t size) {
    std::uint32_t got = 0;
    if (!read(index, sub, got)) return false;
    const std::uint32_t m = mask_of(size);
    return (got & m) == (expected & m) ||
           mismatch(StartUpStatus::kVerifyFailed, index, sub, expected & m, got & m);
  };

  // Identity first: a wrong drive is not configured at all.
  const std::optional<std::uint32_t>* expected_identity[] = {&settings_.identity.vendor_id,
                                                             &settings_.identity.product_code,
                                                             &settings_.identity.revision, nullptr};
  for (std::uint8_t sub = 1; sub <= 4; ++sub) {
    std::uint32_t& v = n.identity[sub - 1];
    if (!read(canopen::od::kIdentity, sub, v)) return false;
    const auto* e = expected_identity[sub - 1];
    if (e && e->has_value() && **e != v)
      return mismatch(StartUpStatus::kIdentityMismatch, canopen::od::kIdentity, sub, **e, v);
  }

  // The device name (optional in CiA 301): kept for diagnostics, never a reason to fail.
  {
    std::string name;
    std::uint32_t abort = 0;
    device_names_[static_cast<std::size_t>(&n - nodes_.data())] =
        sdo_read_string(id, canopen::od::kDeviceName, 0, name, &abort) == SdoStatus::kOk ? name
                                                                                         : "";
  }

  // PDOs by the CiA 301 procedure.
  const auto configure_pdo = [&](std::uint16_t comm, std::uint16_t map, const PdoLayout* layout,
                                 std::uint8_t type) {
    std::uint32_t cob = 0;
    if (layout == nullptr) {  // unused: disabled where the drive has it
      std::uint32_t abort = 0;
      const SdoStatus s = sdo_read(id, comm, 1, cob, &abort);
      if (s == SdoStatus::kAborted &&
          (abort == canopen::sdo_abort::kNoObject || abort == canopen::sdo_abort::kNoSubindex))
        return true;
      if (s != SdoStatus::kOk) return sdo_failed(comm, 1, false, s, abort);
      if ((cob & canopen::od::kCobIdNotValid) != 0) return true;
      return write(comm, 1, cob | canopen::od::kCobIdNotValid, 4) &&
             verify(comm, 1, cob | canopen::od::kCobIdNotValid, 4);
    }
    if (!read(comm, 1, cob)) return false;
    if ((cob & canopen::od::kCobIdNotValid) == 0 &&
        !write(comm, 1, cob | canopen::od::kCobIdNotValid, 4))
      return false;
    if (!write(comm, 2, type, 1)) return false;
    // Timing where given, while the PDO is disabled (sub 3 exists for TPDOs only).
    const bool tpdo = comm >= kTpdoCommunicationBase;
    if (tpdo && layout->inhibit_time_100us && !write(comm, 3, *layout->inhibit_time_100us, 2))
      return false;
    if (layout->event_timer_ms && !write(comm, 5, *layout->event_timer_ms, 2)) return false;
    if (!write(map, 0, 0, 1)) return false;
    std::array<std::uint32_t, 8> entries{};
    std::uint8_t count = 0;
    for (const PdoField& f : layout->fields) {
      if (count == entries.size()) break;
      std::uint16_t index = f.index;
      if (f.signal == PdoSignal::kPadding && index == 0)  // CiA 301 dummy entry
        index = f.size_bytes == 1 ? 0x0005 : (f.size_bytes == 2 ? 0x0006 : 0x0007);
      entries[count] = canopen::od::mapping_entry(index, f.subindex,
                                                  static_cast<std::uint8_t>(f.size_bytes * 8));
      if (!write(map, static_cast<std::uint8_t>(count + 1), entries[count], 4)) return false;
      ++count;
    }
    const std::uint32_t target =
        layout->cob_id(id) | (count == 0 ? canopen::od::kCobIdNotValid : 0u);
    if (!write(map, 0, count, 1) || !write(comm, 1, target, 4)) return false;
    if (!verify(comm, 1, target, 4) || !verify(comm, 2, type, 1) || !verify(map, 0, count, 1))
      return false;
    if (tpdo && layout->inhibit_time_100us && !verify(comm, 3, *layout->inhibit_time_100us, 2))
      return false;
    if (layout->event_timer_ms && !verify(comm, 5, *layout->event_timer_ms, 2)) return false;
    for (std::uint8_t k = 0; k < count; ++k)
      if (!verify(map, static_cast<std::uint8_t>(k + 1), entries[k], 4)) return false;
    return true;
  };
  using canopen::od::kRpdoCommunication;
  using canopen::od::kRpdoMapping;
  using canopen::od::kTpdoCommunication;
  using canopen::od::kTpdoMapping;
  if (!configure_pdo(kTpdoCommunication, kTpdoMapping, &settings_.tpdo1, 1) ||
      !configure_pdo(kTpdoCommunication + 1, kTpdoMapping + 1, &settings_.tpdo2, 1) ||
      !configure_pdo(kRpdoCommunication, kRpdoMapping, &settings_.rpdo1, 255))
    return false;
  for (std::uint16_t k = 2; k < 4; ++k)
    if (!configure_pdo(kTpdoCommunication + k, kTpdoMapping + k, nullptr, 0)) return false;
  for (std::uint16_t k = 1; k < 4; ++k)
    if (!configure_pdo(kRpdoCommunication + k, kRpdoMapping + k, nullptr, 0)) return false;

  // The drive's own RPDO timeout where the configuration names its object, then the vendor
  // objects in order.
  if (const auto& o = settings_.drive_rpdo_timeout_object) {
    if (!write(o->index, o->subindex, settings_.drive_rpdo_timeout_ms, o->size) ||
        !verify(o->index, o->subindex, settings_.drive_rpdo_timeout_ms, o->size))
      return false;
  }
  for (const DriveObject& o : settings_.drive_objects) {
    if (!o.applies_to(id)) continue;
    if (!write(o.object.index, o.object.subindex, o.value, o.object.size) ||
        !verify(o.object.index, o.object.subindex, o.value, o.object.size))
      return false;
  }

  // Heartbeats and mode.
  const std::uint32_t consumer = (static_cast<std::uint32_t>(settings_.master_node_id) << 16) |
                                 settings_.heartbeat_consumer_ms;
  const auto mode = static_cast<std::uint8_t>(settings_.operation_mode);
  if (!write(canopen::od::kProducerHeartbeatTime, 0, settings_.heartbeat_producer_ms, 2) ||
      !verify(canopen::od::kProducerHeartbeatTime, 0, settings_.heartbeat_producer_ms, 2) ||
      !write(canopen::od::kConsumerHeartbeatTime, 1, consumer, 4) ||
      !verify(canopen::od::kConsumerHeartbeatTime, 1, consumer, 4) ||
      !write(canopen::od::kModesOfOperation, 0, mode, 1) ||
      !verify(canopen::od::kModesOfOperation, 0, mode, 1))
    return false;
  std::uint32_t display = 0;
  if (!read(canopen::od::kModesOfOperationDisplay, 0, display)) return false;
  if ((display & 0xFF) != mode)
    return mismatch(StartUpStatus::kModeMismatch, canopen::od::kModesOfOperationDisplay, 0, mode,
                    display & 0xFF);
  return read(canopen::od::kMotorRatedTorque, 0, n.rated_torque_mNm);
}

StartUpResult CanopenMaster::start_up() {
  StartUpResult result;
  started_ = false;
  while (drain(bus_.now_ns(), false) == rx_.size()) {
  }  // whatever was said before the reset is stale
  const std::int64_t boot_timeout = static_cast<std::int64_t>(settings_.boot_timeout_ms) * kMs;
  for (auto& n : nodes_) {
    const std::uint8_t id = n.node_id;
    n = NodeStatus{};
    n.node_id = id;
  }
  for (auto& fb : feedback_) fb = DriveFeedback{};
  if (settings_.reset_nodes_on_start) send_nmt(NmtCommand::kResetNode, 0);
  if (!wait_for(bus_.now_ns() + boot_timeout, &CanopenMaster::all_booted)) {
    // Without a reset, a node already running shows up by its heartbeat instead.
    for (auto& n : nodes_) {
      if (n.boot_up_seen || n.last_heartbeat_ns != 0) continue;
      result.status = StartUpStatus::kBootTimeout;
      result.node_id = n.node_id;
      return result;
    }
  }
  for (auto& n : nodes_)
    if (!configure_drive(n, result)) return result;
  send_nmt(NmtCommand::kStart, 0);
  if (!wait_for(bus_.now_ns() + boot_timeout, &CanopenMaster::all_operational)) {
    for (const auto& n : nodes_) {
      if (n.nmt == NmtState::kOperational) continue;
      result.status = StartUpStatus::kNotOperational;
      result.node_id = n.node_id;
      return result;
    }
  }
  next_heartbeat_ns_ = 0;
  started_ = true;
  return result;
}

}  // namespace cablecue::drivers
