#include "cablecue/config/can_section.hpp"

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "cablecue/drivers/electronic_data_sheet.hpp"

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

std::string hex4(std::uint32_t v) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "0x%04X", static_cast<unsigned>(v));
  return buf;
}

/// An optional 16-bit value: `null` (the default) = absent, not written to the drives.
struct OptionalU16 {
  std::optional<std::uint16_t> value;
};
bool parse_value(const ValueNode& node, OptionalU16& out, const IntRange& range) {
  if (node.is_null()) {
    out.value.reset();
    return true;
  }
  std::uint16_t v = 0;
  if (!config::parse_value(node, v, range)) {
    return false;
  }
  out.value = v;
  return true;
}
std::string format_value(const OptionalU16& v, const IntRange& /*range*/) {
  return v.value ? std::to_string(*v.value) : "null";
}
std::string describe_value(const OptionalU16& /*v*/, const IntRange& range) {
  return "null or " + range.describe();
}

/// Reads {index, subindex, size} of a drive object: index in the manufacturer (0x2000 … 0x5FFF)
/// or device-profile (0x6000 … 0x9FFF) area, size 1, 2 or 4 bytes. False on any error.
bool read_object_address(MapReader& m, drivers::DriveObjectAddress& a) {
  bool ok = true;
  if (const std::optional<ValueNode> v =
          m.value("index", Presence::kRequired, "an index in 0x2000 … 0x9FFF")) {
    std::int64_t index = 0;
    if (!config::parse_value(*v, index)) {
      ok = false;
    } else if (index < 0x2000 || index > 0x9FFF) {
      ok = v->expected(
          "an index in 0x2000 … 0x5FFF (manufacturer) or 0x6000 … 0x9FFF (device profile)");
    } else {
      a.index = static_cast<std::uint16_t>(index);
    }
  } else {
    ok = false;
  }
  ok = m.optional("subindex", a.subindex, IntRange{0, 255}) && ok;
  if (const std::optional<ValueNode> v = m.value("size", Presence::kRequired, "1, 2 or 4")) {
    std::int64_t size = 0;
    if (!config::parse_value(*v, size)) {
      ok = false;
    } else if (size != 1 && size != 2 && size != 4) {
      ok = v->expected("1, 2 or 4 (bytes)");
    } else {
      a.size = static_cast<std::uint8_t>(size);
    }
  } else {
    ok = false;
  }
  return ok;
}

/// Whether `value` fits `size` bytes, as unsigned or as two's complement.
bool fits(std::int64_t value, std::uint8_t size) {
  const std::int64_t bits = 8 * size;
  return value >= -(std::int64_t{1} << (bits - 1)) && value < (std::int64_t{1} << bits);
}

/// `can.drive_rpdo_timeout_object`: null (the default) or {index, subindex, size}.
struct OptionalObject {
  std::optional<drivers::DriveObjectAddress> value;
};
struct TimeoutSpec {
  std::uint16_t timeout_ms = 0;  ///< what will be written there
};
bool parse_value(const ValueNode& node, OptionalObject& out, const TimeoutSpec& spec) {
  if (node.is_null()) {
    out.value.reset();
    return true;
  }
  if (!node.is_map()) {
    return node.expected("null or a map {index, subindex, size}");
  }
  MapReader m(node);
  drivers::DriveObjectAddress a;
  if (!read_object_address(m, a)) {
    return false;
  }
  if (!fits(spec.timeout_ms, a.size)) {
    return node.error("can.drive_rpdo_timeout_ms (" + std::to_string(spec.timeout_ms) +
                      ") does not fit " + std::to_string(a.size) + " byte(s)");
  }
  out.value = a;
  return true;
}
std::string format_value(const OptionalObject& v, const TimeoutSpec& /*spec*/) {
  if (!v.value) {
    return "null";
  }
  return "{index: " + hex4(v.value->index) + ", subindex: " + std::to_string(v.value->subindex) +
         ", size: " + std::to_string(v.value->size) + "}";
}
std::string describe_value(const OptionalObject& /*v*/, const TimeoutSpec& /*spec*/) {
  return "null or a map {index, subindex, size}";
}

/// `can.drive_objects`: a list of {index, subindex, size, value, nodes}.
struct DriveObjectList {
  std::vector<drivers::DriveObject> items;
};
struct DriveObjectSpec {
  const std::vector<std::uint8_t>* node_ids = nullptr;
};
bool parse_value(const ValueNode& node, DriveObjectList& out, const DriveObjectSpec& spec) {
  if (node.is_null()) {
    out.items.clear();
    return true;
  }
  if (!node.is_sequence()) {
    return node.expected("a list of {index, subindex, size, value, nodes}");
  }
  std::vector<drivers::DriveObject> items(node.size());
  bool ok = true;
  for (std::size_t i = 0; i < items.size(); ++i) {
    const ValueNode element = node.element(i);
    if (!element.is_map()) {
      ok = element.expected("a map {index, subindex, size, value, nodes}");
      continue;
    }
    MapReader m(element);
    drivers::DriveObject& o = items[i];
    const bool address_ok = read_object_address(m, o.object);
    ok = address_ok && ok;
    if (const std::optional<ValueNode> v =
            m.value("value", Presence::kRequired, "an integer that fits `size` bytes")) {
      std::int64_t value = 0;
      if (!config::parse_value(*v, value, IntRange{-(std::int64_t{1} << 31), 0xFFFFFFFFu})) {
        ok = false;
      } else if (address_ok && !fits(value, o.object.size)) {
        ok = v->expected("an integer that fits " + std::to_string(o.object.size) + " byte(s)");
      } else {
        // Two's complement of a negative value, in `size` bytes.
        const std::uint32_t mask =
            o.object.size == 4 ? 0xFFFFFFFFu : (1u << (8 * o.object.size)) - 1u;
        o.value = static_cast<std::uint32_t>(value) & mask;
      }
    } else {
      ok = false;
    }
    if (const std::optional<ValueNode> v =
            m.value("nodes", Presence::kOptional, "a list of node ids")) {
      if (!config::parse_value(*v, o.nodes, ListOf<IntRange>{1, 16, kNodeIdRange})) {
        ok = false;
      } else {
        for (std::size_t k = 0; k < o.nodes.size(); ++k) {
          if (spec.node_ids != nullptr && std::find(spec.node_ids->begin(), spec.node_ids->end(),
                                                    o.nodes[k]) == spec.node_ids->end()) {
            ok = v->element(k).error("node " + std::to_string(o.nodes[k]) +
                                     " is not among can.node_ids");
          }
        }
      }
    }
  }
  if (ok) {
    out.items = std::move(items);
  }
  return ok;
}
std::string format_value(const DriveObjectList& v, const DriveObjectSpec& /*spec*/) {
  std::string text = "[";
  for (const drivers::DriveObject& o : v.items) {
    if (text.size() > 1) {
      text += ", ";
    }
    text += hex4(o.object.index) + ":" + std::to_string(o.object.subindex) + "=" +
            std::to_string(o.value);
  }
  return text + "]";
}
std::string describe_value(const DriveObjectList& /*v*/, const DriveObjectSpec& /*spec*/) {
  return "a list of {index, subindex, size, value, nodes}";
}

/// Which timing parameters a PDO of a drive has (none for the IMU's, not configured).
enum class PdoTiming : std::uint8_t { kNone, kTpdo, kRpdo };

/// A PDO {cob_id_base, per_node, fields} and, for a drive's, its optional timing
/// (inhibit_time_100us for TPDOs, event_timer_ms); the mapped objects must fit one CAN frame.
void read_pdo(MapReader r, PdoLayout& pdo, PdoTiming timing) {
  r.optional("cob_id_base", pdo.cob_id_base, kCobIdRange);
  r.optional("per_node", pdo.per_node);
  if (timing == PdoTiming::kTpdo) {
    OptionalU16 inhibit{pdo.inhibit_time_100us};
    if (r.optional("inhibit_time_100us", inhibit, IntRange{0, 0xFFFF})) {
      pdo.inhibit_time_100us = inhibit.value;
    }
  }
  if (timing != PdoTiming::kNone) {
    OptionalU16 timer{pdo.event_timer_ms};
    if (r.optional("event_timer_ms", timer, IntRange{0, 0xFFFF})) {
      pdo.event_timer_ms = timer.value;
    }
  }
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

  read_pdo(r.map("tpdo1", Presence::kOptional), s.tpdo1, PdoTiming::kTpdo);
  read_pdo(r.map("tpdo2", Presence::kOptional), s.tpdo2, PdoTiming::kTpdo);
  read_pdo(r.map("rpdo1", Presence::kOptional), s.rpdo1, PdoTiming::kRpdo);
  {
    MapReader imu = r.map("imu", Presence::kOptional);
    imu.optional("enabled", s.imu.enabled);
    read_pdo(imu.map("accel", Presence::kOptional), s.imu.accel, PdoTiming::kNone);
    read_pdo(imu.map("gyro", Presence::kOptional), s.imu.gyro, PdoTiming::kNone);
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
  {
    OptionalObject object{s.drive_rpdo_timeout_object};
    if (r.optional("drive_rpdo_timeout_object", object, TimeoutSpec{s.drive_rpdo_timeout_ms})) {
      s.drive_rpdo_timeout_object = object.value;
    }
    DriveObjectList objects{s.drive_objects};
    if (r.optional("drive_objects", objects, DriveObjectSpec{&s.node_ids})) {
      s.drive_objects = std::move(objects.items);
    }
  }
  {
    std::filesystem::path eds(s.eds_file);
    if (r.optional("eds_file", eds, ReadableFile{})) s.eds_file = eds.string();
  }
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
  // Last, with every other key read: what this section maps and writes, against the drives'
  // data sheet.
  if (!s.eds_file.empty()) {
    if (const std::optional<ValueNode> node = r.value("eds_file", Presence::kOptional, "")) {
      drivers::ElectronicDataSheet sheet;
      std::string error;
      if (!drivers::load_electronic_data_sheet(s.eds_file, sheet, error)) {
        node->error(error);
      } else {
        for (const std::string& finding : drivers::check_against_data_sheet(s, sheet))
          node->error(finding);
      }
    }
  }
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
