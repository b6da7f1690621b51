#include "cablecue/config/can_section.hpp"

#include <algorithm>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace cablecue::config {

namespace {

using drivers::CanSettings;
using drivers::PdoField;
using drivers::PdoLayout;

/// Type of a mapped object: its size and signedness.
enum class ObjectType : std::uint8_t { kU8, kI8, kU16, kI16, kU32, kI32 };

constexpr std::array<EnumName<ObjectType>, 6> kObjectTypeNames{{
    {ObjectType::kU8, "u8"},
    {ObjectType::kI8, "i8"},
    {ObjectType::kU16, "u16"},
    {ObjectType::kI16, "i16"},
    {ObjectType::kU32, "u32"},
    {ObjectType::kI32, "i32"},
}};

std::uint8_t size_of(ObjectType t) {
  switch (t) {
    case ObjectType::kU8:
    case ObjectType::kI8:
      return 1;
    case ObjectType::kU16:
    case ObjectType::kI16:
      return 2;
    case ObjectType::kU32:
    case ObjectType::kI32:
      return 4;
  }
  return 0;
}

bool is_signed(ObjectType t) {
  return t == ObjectType::kI8 || t == ObjectType::kI16 || t == ObjectType::kI32;
}

/// The type of a field as the struct holds it (nullopt for sizes other than 1, 2, 4).
std::optional<ObjectType> type_of(const PdoField& f) {
  switch (f.size_bytes) {
    case 1:
      return f.is_signed ? ObjectType::kI8 : ObjectType::kU8;
    case 2:
      return f.is_signed ? ObjectType::kI16 : ObjectType::kU16;
    case 4:
      return f.is_signed ? ObjectType::kI32 : ObjectType::kU32;
    default:
      return std::nullopt;
  }
}

constexpr IntRange kCobIdRange{0, 0x7FF};  // 11-bit identifiers
constexpr IntRange kNodeIdRange{1, 127};

/// A mapped object {signal, type, index, subindex, scale}; false on any error.
bool read_pdo_field(MapReader& r, PdoField& f) {
  bool ok = r.required("signal", f.signal, kPdoSignalNames);
  ObjectType type = type_of(f).value_or(ObjectType::kU16);
  if (r.required("type", type, kObjectTypeNames)) {
    f.size_bytes = size_of(type);
    f.is_signed = is_signed(type);
  } else {
    ok = false;
  }
  ok = r.optional("index", f.index) && ok;
  ok = r.optional("subindex", f.subindex) && ok;
  ok = r.optional("scale", f.scale, RealRange::positive()) && ok;
  return ok;
}

std::string payload_text(const std::vector<PdoField>& fields) {
  std::string text;
  for (const PdoField& f : fields) {
    if (!text.empty()) {
      text += " + ";
    }
    text += format_value(f.signal, kPdoSignalNames) + ' ' + std::to_string(f.size_bytes);
  }
  return text;
}

/// A PDO {cob_id_base, per_node, fields}; the mapped objects must fit one CAN frame.
void read_pdo(MapReader r, PdoLayout& pdo) {
  r.optional("cob_id_base", pdo.cob_id_base, kCobIdRange);
  r.optional("per_node", pdo.per_node);
  const std::optional<ValueNode> list =
      r.sequence("fields", Presence::kOptional, 1, kCanFramePayloadMax);
  if (!list) {
    return;
  }
  std::vector<PdoField> fields(list->size());
  bool ok = true;
  for (std::size_t i = 0; i < fields.size(); ++i) {
    MapReader field(list->element(i));
    ok = read_pdo_field(field, fields[i]) && ok;
  }
  if (!ok) {
    return;
  }
  std::size_t bytes = 0;
  for (const PdoField& f : fields) {
    bytes += f.size_bytes;
  }
  if (bytes > kCanFramePayloadMax) {
    list->error("expected mapped objects of at most " + std::to_string(kCanFramePayloadMax) +
                " bytes in all (one CAN frame), got " + std::to_string(bytes) + " bytes (" +
                payload_text(fields) + ")");
    return;
  }
  pdo.fields = std::move(fields);
}

/// The key a message of drivers::validate() is about: its leading name ("tpdo1: ...",
/// "heartbeat_consumer_ms must ...") mapped to the key path.
std::string key_of_driver_message(const std::string& message) {
  struct Alias {
    std::string_view name;
    std::string_view key;      // for messages about the layout
    std::string_view cob_key;  // for messages about a COB-ID
  };
  static constexpr std::array<Alias, 13> kAliases{{
      {"tpdo1", "tpdo1.fields", "tpdo1.cob_id_base"},
      {"tpdo2", "tpdo2.fields", "tpdo2.cob_id_base"},
      {"rpdo1", "rpdo1.fields", "rpdo1.cob_id_base"},
      {"imu.accel", "imu.accel.fields", "imu.accel.cob_id_base"},
      {"imu.gyro", "imu.gyro.fields", "imu.gyro.cob_id_base"},
      {"tpdo", "tpdo1.fields", "tpdo1.cob_id_base"},
      {"nmt", "nmt_cob_id", "nmt_cob_id"},
      {"sync", "sync_cob_id", "sync_cob_id"},
      {"emcy", "emcy_cob_id_base", "emcy_cob_id_base"},
      {"heartbeat", "heartbeat_cob_id_base", "heartbeat_cob_id_base"},
      {"master heartbeat", "master_node_id", "heartbeat_cob_id_base"},
      {"sdo request", "sdo_request_cob_id_base", "sdo_request_cob_id_base"},
      {"sdo response", "sdo_response_cob_id_base", "sdo_response_cob_id_base"},
  }};
  std::size_t end = message.find(':');
  if (end == std::string::npos) {
    end = message.find(' ');
  }
  const std::string_view name = std::string_view(message).substr(0, end);
  const bool about_cob_id = message.find("COB-ID") != std::string::npos;
  for (const Alias& a : kAliases) {
    if (a.name == name) {
      return "can." + std::string(about_cob_id ? a.cob_key : a.key);
    }
  }
  return "can." + std::string(name);
}

}  // namespace

void read_can_section(MapReader& r, CanSettings& s) {
  r.optional("backend", s.backend, kCanBackendNames);
  r.optional("interface", s.interface);
  r.optional("unix_link_path", s.unix_link_path);
  r.optional("bitrate", s.bitrate, IntRange{1, 1'000'000});

  r.optional("node_ids", s.node_ids, ListOf<IntRange>{1, 16, kNodeIdRange});
  r.optional("master_node_id", s.master_node_id, kNodeIdRange);

  r.optional("nmt_cob_id", s.nmt_cob_id, kCobIdRange);
  r.optional("sync_cob_id", s.sync_cob_id, kCobIdRange);
  r.optional("emcy_cob_id_base", s.emcy_cob_id_base, kCobIdRange);
  r.optional("heartbeat_cob_id_base", s.heartbeat_cob_id_base, kCobIdRange);
  r.optional("sdo_request_cob_id_base", s.sdo_request_cob_id_base, kCobIdRange);
  r.optional("sdo_response_cob_id_base", s.sdo_response_cob_id_base, kCobIdRange);

  read_pdo(r.map("tpdo1", Presence::kOptional), s.tpdo1);
  read_pdo(r.map("tpdo2", Presence::kOptional), s.tpdo2);
  read_pdo(r.map("rpdo1", Presence::kOptional), s.rpdo1);
  {
    MapReader imu = r.map("imu", Presence::kOptional);
    imu.optional("enabled", s.imu.enabled);
    read_pdo(imu.map("accel", Presence::kOptional), s.imu.accel);
    read_pdo(imu.map("gyro", Presence::kOptional), s.imu.gyro);
    imu.optional("accel_range", s.imu.accel_range, RealRange::positive());
    imu.optional("gyro_range", s.imu.gyro_range, RealRange::positive());
  }

  {
    // Expected identity of every drive (0x1018:1 … 3); 0 (the default) = not checked.
    MapReader identity = r.map("identity", Presence::kOptional);
    const auto expect = [&identity](std::string_view key, std::optional<std::uint32_t>& out) {
      std::uint32_t v = out.value_or(0);
      if (identity.optional(key, v, IntRange{0, 0xFFFFFFFFu}))
        out = v == 0 ? std::nullopt : std::optional<std::uint32_t>(v);
    };
    expect("vendor_id", s.identity.vendor_id);
    expect("product_code", s.identity.product_code);
    expect("revision", s.identity.revision);
  }
  r.optional("operation_mode", s.operation_mode);
  r.optional("heartbeat_producer_ms", s.heartbeat_producer_ms, IntRange::at_least(1));
  r.optional("heartbeat_consumer_ms", s.heartbeat_consumer_ms, IntRange::at_least(1));
  r.optional("drive_rpdo_timeout_ms", s.drive_rpdo_timeout_ms, IntRange::at_least(1));
  r.optional("sdo_timeout_ms", s.sdo_timeout_ms, IntRange::at_least(1));
  r.optional("sdo_retries", s.sdo_retries, IntRange{0, 100});
  r.optional("boot_timeout_ms", s.boot_timeout_ms, IntRange::at_least(1));
  r.optional("reset_nodes_on_start", s.reset_nodes_on_start);
  r.optional("tpdo_window_us", s.tpdo_window_us, IntRange::at_least(1));
  r.optional("missing_pdo_fault_count", s.missing_pdo_fault_count, IntRange::at_least(1));
  r.optional("send_failures_down", s.send_failures_down, IntRange::at_least(1));
  // Keys with a home elsewhere now: a file that still sets one is told where it went.
  const auto moved = [&r](std::string_view key, const char* home) {
    if (const std::optional<ValueNode> v = r.value(key, Presence::kOptional, "")) v->error(home);
  };
  moved("torque_limit_permille",
        "removed: the torque limit is machine.winch.max_torque (N m); the clamp in per mille of "
        "the rated torque is derived from it");
  moved("cable_force_min_N",
        "removed: the load-cell plausibility range is estimator.force_min / estimator.force_max");
  moved("cable_force_max_N",
        "removed: the load-cell plausibility range is estimator.force_min / estimator.force_max");
}

void validate_can(const CanSettings& s, const MachineParameters* /*machine: nothing to check*/,
                  const control::ControllerSettings* controller, Validator& v) {
  const std::vector<std::string> messages = drivers::validate(s);
  // A repeated node id makes COB-IDs collide: report the cause only.
  const bool ids_wrong = std::any_of(messages.begin(), messages.end(), [](const std::string& m) {
    return m.starts_with("node_ids:") || m.starts_with("master_node_id:");
  });
  for (const std::string& message : messages) {
    if (ids_wrong && message.ends_with(" used twice")) {
      continue;
    }
    const std::string key = key_of_driver_message(message);
    // "node_ids: 9 repeated" → "can.node_ids: 9 repeated"; other names keep the whole text.
    const std::string leaf = key.substr(key.find_last_of('.') + 1);
    if (message.starts_with(leaf + ": ")) {
      v.error(key, message.substr(leaf.size() + 2));
    } else {
      v.error(key, message);
    }
  }
  if (controller != nullptr) {
    const double cycle_us = controller->sample_time * 1e6;
    if (!(static_cast<double>(s.tpdo_window_us) < cycle_us)) {
      v.expected("can.tpdo_window_us",
                 "less than controller.sample_time (" + format_real(cycle_us) + " µs)",
                 std::to_string(s.tpdo_window_us));
    }
  }
}

}  // namespace cablecue::config
