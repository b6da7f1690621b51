#include "cablecue/drivers/can_settings.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <set>

namespace cablecue::drivers {

std::size_t PdoLayout::payload_bytes() const {
  std::size_t n = 0;
  for (const auto& f : fields) n += f.size_bytes;
  return n;
}

ImuSettings::ImuSettings() {
  accel.cob_id_base = 0x18A;
  accel.per_node = false;
  accel.fields = {{PdoSignal::kImuAccelX, 0x2100, 1, 2, true, 0.001},
                  {PdoSignal::kImuAccelY, 0x2100, 2, 2, true, 0.001},
                  {PdoSignal::kImuAccelZ, 0x2100, 3, 2, true, 0.001}};
  gyro.cob_id_base = 0x28A;
  gyro.per_node = false;
  gyro.fields = {{PdoSignal::kImuGyroX, 0x2101, 1, 2, true, 0.0001},
                 {PdoSignal::kImuGyroY, 0x2101, 2, 2, true, 0.0001},
                 {PdoSignal::kImuGyroZ, 0x2101, 3, 2, true, 0.0001}};
}

CanSettings::CanSettings() {
  tpdo1.cob_id_base = 0x180;
  tpdo1.fields = {{PdoSignal::kStatusword, 0x6041, 0, 2, false, 1.0},
                  {PdoSignal::kPositionActual, 0x6064, 0, 4, true, 1.0},
                  {PdoSignal::kTorqueActual, 0x6077, 0, 2, true, 1.0}};
  tpdo2.cob_id_base = 0x280;
  tpdo2.fields = {{PdoSignal::kVelocityActual, 0x606C, 0, 4, true, 1.0},
                  {PdoSignal::kCableForce, 0x2000, 0, 4, true, 0.1}};
  rpdo1.cob_id_base = 0x200;
  rpdo1.fields = {{PdoSignal::kControlword, 0x6040, 0, 2, false, 1.0},
                  {PdoSignal::kTargetTorque, 0x6071, 0, 2, true, 1.0}};
}

namespace {

std::string hex(std::uint32_t v) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "0x%03X", v);
  return buf;
}

bool has_signal(const PdoLayout& layout, PdoSignal s) {
  return std::any_of(layout.fields.begin(), layout.fields.end(),
                     [s](const PdoField& f) { return f.signal == s; });
}

void check_layout(const PdoLayout& layout, const char* name, std::vector<std::string>& errors) {
  const std::string n = name;
  if (layout.payload_bytes() > 8)
    errors.push_back(n + ": payload of " + std::to_string(layout.payload_bytes()) +
                     " bytes does not fit a CAN frame (8)");
  if (layout.fields.empty()) errors.push_back(n + ": no mapped objects");
  for (const auto& f : layout.fields) {
    if (f.size_bytes != 1 && f.size_bytes != 2 && f.size_bytes != 4)
      errors.push_back(n + ": object size must be 1, 2 or 4 bytes");
    if (!(f.scale > 0.0 && std::isfinite(f.scale)))
      errors.push_back(n + ": scale must be positive and finite");
    // Bit fields (CiA 402 UNSIGNED16): any other mapping would decode to non-words.
    if ((f.signal == PdoSignal::kStatusword || f.signal == PdoSignal::kControlword) &&
        (f.size_bytes != 2 || f.is_signed || f.scale != 1.0))
      errors.push_back(n + ": statusword and controlword must be u16 objects with scale 1");
  }
  std::set<PdoSignal> seen;
  for (const auto& f : layout.fields)
    if (f.signal != PdoSignal::kPadding && !seen.insert(f.signal).second)
      errors.push_back(n + ": a signal is mapped twice");
}

}  // namespace

bool DriveObject::applies_to(std::uint8_t node) const {
  return nodes.empty() || std::find(nodes.begin(), nodes.end(), node) != nodes.end();
}

std::vector<std::string> validate(const CanSettings& s) {
  std::vector<std::string> errors;
  if (s.backend == CanBackend::kSocketCan && (s.interface.empty() || s.interface.size() > 15))
    errors.push_back("interface: name must have 1 to 15 characters");
  if (s.backend == CanBackend::kUnixLink && s.unix_link_path.empty())
    errors.push_back("unix_link_path: empty");
  if (s.node_ids.empty() || s.node_ids.size() > 16)
    errors.push_back("node_ids: 1 to 16 drives expected");
  std::set<int> ids;
  for (int id : s.node_ids) {
    if (id < 1 || id > 127) errors.push_back("node_ids: " + std::to_string(id) + " not in 1 … 127");
    if (!ids.insert(id).second) errors.push_back("node_ids: " + std::to_string(id) + " repeated");
  }
  if (s.master_node_id < 1 || s.master_node_id > 127 || ids.count(s.master_node_id))
    errors.push_back("master_node_id: must be in 1 … 127 and differ from the drives");
  check_layout(s.tpdo1, "tpdo1", errors);
  check_layout(s.tpdo2, "tpdo2", errors);
  check_layout(s.rpdo1, "rpdo1", errors);
  if (s.imu.enabled) {
    check_layout(s.imu.accel, "imu.accel", errors);
    check_layout(s.imu.gyro, "imu.gyro", errors);
  }
  if (!has_signal(s.tpdo1, PdoSignal::kStatusword) && !has_signal(s.tpdo2, PdoSignal::kStatusword))
    errors.push_back("tpdo: statusword (0x6041) must be mapped");
  if (!has_signal(s.rpdo1, PdoSignal::kControlword) ||
      !has_signal(s.rpdo1, PdoSignal::kTargetTorque))
    errors.push_back("rpdo1: controlword (0x6040) and target torque (0x6071) must be mapped");
  // Every COB-ID must fit 11 bits and be unique.
  std::set<std::uint32_t> cob;
  const auto add = [&](std::uint32_t id, const std::string& what) {
    if (id > 0x7FF) errors.push_back(what + ": COB-ID " + hex(id) + " exceeds 11 bits");
    if (!cob.insert(id).second) errors.push_back(what + ": COB-ID " + hex(id) + " used twice");
  };
  add(s.nmt_cob_id, "nmt");
  add(s.sync_cob_id, "sync");
  add(s.heartbeat_cob_id_base + s.master_node_id, "master heartbeat");
  for (std::uint8_t id : s.node_ids) {
    add(s.tpdo1.cob_id(id), "tpdo1");
    add(s.tpdo2.cob_id(id), "tpdo2");
    add(s.rpdo1.cob_id(id), "rpdo1");
    add(s.emcy_cob_id_base + id, "emcy");
    add(s.heartbeat_cob_id_base + id, "heartbeat");
    add(s.sdo_request_cob_id_base + id, "sdo request");
    add(s.sdo_response_cob_id_base + id, "sdo response");
  }
  if (s.imu.enabled) {
    add(s.imu.accel.cob_id(0), "imu.accel");
    add(s.imu.gyro.cob_id(0), "imu.gyro");
  }
  if (s.heartbeat_producer_ms == 0 || s.heartbeat_consumer_ms <= s.heartbeat_producer_ms)
    errors.push_back("heartbeat_consumer_ms must exceed heartbeat_producer_ms (> 0)");
  if (s.sdo_timeout_ms == 0) errors.push_back("sdo_timeout_ms: must be positive");
  if (s.tpdo_window_us == 0) errors.push_back("tpdo_window_us: must be positive");
  if (s.missing_pdo_fault_count == 0) errors.push_back("missing_pdo_fault_count: must be positive");
  if (s.send_failures_down == 0) errors.push_back("send_failures_down: must be positive");
  if (!(s.torque_limit_permille > 0.0 && s.torque_limit_permille <= 32767.0))
    errors.push_back("torque_limit_permille: must be in (0, 32767]");
  if (s.bitrate == 0 || s.bitrate > 1'000'000) errors.push_back("bitrate: 1 … 1000000 bit/s");
  const auto fits = [](std::uint64_t value, std::uint8_t size) {
    return size == 4 ? value <= 0xFFFFFFFFu : value < (1ull << (8 * size));
  };
  const auto object_ok = [](const DriveObjectAddress& o) {
    return o.index >= 0x2000 && o.index <= 0x9FFF && (o.size == 1 || o.size == 2 || o.size == 4);
  };
  if (const auto& o = s.drive_rpdo_timeout_object) {
    if (!object_ok(*o))
      errors.push_back(
          "drive_rpdo_timeout_object: index must be in 0x2000 … 0x9FFF and size 1, 2 or 4");
    else if (!fits(s.drive_rpdo_timeout_ms, o->size))
      errors.push_back("drive_rpdo_timeout_object: drive_rpdo_timeout_ms does not fit " +
                       std::to_string(o->size) + " byte(s)");
  }
  for (std::size_t k = 0; k < s.drive_objects.size(); ++k) {
    const DriveObject& o = s.drive_objects[k];
    const std::string what = "drive_objects: element " + std::to_string(k) + ": ";
    if (!object_ok(o.object))
      errors.push_back(what + "index must be in 0x2000 … 0x9FFF and size 1, 2 or 4");
    else if (!fits(o.value, o.object.size))
      errors.push_back(what + "value does not fit " + std::to_string(o.object.size) + " byte(s)");
    for (std::uint8_t n : o.nodes)
      if (!ids.count(n)) errors.push_back(what + "node " + std::to_string(n) + " is no drive");
  }
  return errors;
}

std::vector<std::uint32_t> master_receive_ids(const CanSettings& s) {
  std::vector<std::uint32_t> ids;
  for (std::uint8_t id : s.node_ids) {
    ids.push_back(s.tpdo1.cob_id(id));
    ids.push_back(s.tpdo2.cob_id(id));
    ids.push_back(s.emcy_cob_id_base + id);
    ids.push_back(s.heartbeat_cob_id_base + id);
    ids.push_back(s.sdo_response_cob_id_base + id);
  }
  if (s.imu.enabled) {
    ids.push_back(s.imu.accel.cob_id(0));
    ids.push_back(s.imu.gyro.cob_id(0));
  }
  return ids;
}

std::vector<std::uint32_t> drive_receive_ids(const CanSettings& s, std::uint8_t node) {
  return {s.nmt_cob_id, s.sync_cob_id, s.rpdo1.cob_id(node),
          static_cast<std::uint32_t>(s.sdo_request_cob_id_base + node),
          static_cast<std::uint32_t>(s.heartbeat_cob_id_base + s.master_node_id)};
}

std::uint32_t can_frame_bits(std::size_t payload, bool worst_case_stuffing) {
  const auto n = static_cast<std::uint32_t>(payload);
  std::uint32_t bits = 47 + 8 * n;
  if (worst_case_stuffing) bits += (34 + 8 * n - 1) / 4;
  return bits;
}

std::uint32_t cycle_bus_bits(const CanSettings& s, bool worst_case_stuffing) {
  const auto drives = static_cast<std::uint32_t>(s.node_ids.size());
  std::uint32_t bits = can_frame_bits(0, worst_case_stuffing);  // SYNC
  bits += drives * (can_frame_bits(s.tpdo1.payload_bytes(), worst_case_stuffing) +
                    can_frame_bits(s.tpdo2.payload_bytes(), worst_case_stuffing) +
                    can_frame_bits(s.rpdo1.payload_bytes(), worst_case_stuffing));
  if (s.imu.enabled)
    bits += can_frame_bits(s.imu.accel.payload_bytes(), worst_case_stuffing) +
            can_frame_bits(s.imu.gyro.payload_bytes(), worst_case_stuffing);
  return bits;
}

}  // namespace cablecue::drivers
