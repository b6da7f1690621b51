// The master's cycle: frames routed to their drives, SYNC and set-points each cycle, heartbeat
// and PDO supervision, and the CiA 402 state each drive is stepped to. Start-up and the SDO
// client are in canopen_start_up.cpp and canopen_sdo_client.cpp.
#include "cablecue/drivers/canopen_master.hpp"

#include <cmath>
#include <limits>

namespace cablecue::drivers {

using canopen::NmtState;
using canopen::SdoCommand;
using canopen::SdoMessage;

namespace {
constexpr std::int64_t kMs = 1'000'000;
}  // namespace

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
        // A drive that has restarted has reported no power state yet: its last statusword is
        // not its state any more.
        feedback_[r.index].state = cia402::State::kUnknown;
        feedback_[r.index].statusword = 0;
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

void CanopenMaster::receive() {
  while (drain(0, false) == rx_.size()) {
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
    const bool operating =
        fb.state == cia402::State::kOperationEnabled || fb.state == cia402::State::kSwitchedOn;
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

}  // namespace cablecue::drivers
