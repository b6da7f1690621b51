#include "cablecue/daemon/command_protocol.hpp"

#include <cmath>
#include <vector>

namespace cablecue::daemon {

namespace {

using nlohmann::json;

constexpr std::array<CommandKind, kCommandKindCount> kKinds = {
    CommandKind::kStatus,  CommandKind::kEnable,     CommandKind::kStart,
    CommandKind::kStop,    CommandKind::kPark,       CommandKind::kFaultReset,
    CommandKind::kReload,  CommandKind::kSetWeights, CommandKind::kInject,
    CommandKind::kHome,    CommandKind::kDisable,    CommandKind::kQuickStop,
    CommandKind::kSdoRead, CommandKind::kSdoWrite,   CommandKind::kNmt};

constexpr std::array<SdoValueType, 7> kSdoTypes = {
    SdoValueType::kU8,  SdoValueType::kI8,  SdoValueType::kU16,   SdoValueType::kI16,
    SdoValueType::kU32, SdoValueType::kI32, SdoValueType::kString};
constexpr std::array<NmtRequest, 3> kNmtRequests = {NmtRequest::kStart, NmtRequest::kStop,
                                                    NmtRequest::kReset};

constexpr std::array<const char*, 5> kInjectKeys = {"qp_failures", "stall_us", "stall_cycles",
                                                    "bad_setpoints", "iteration_caps"};

constexpr std::array<const char*, 4> kWeightKeys = {"output_weight", "state_weight",
                                                    "terminal_state_weight", "input_weight"};

std::string kind_list() {
  std::string s;
  for (auto k : kKinds) s += std::string(s.empty() ? "" : ", ") + to_string(k);
  return s;
}

std::string got(const json& value) {
  if (value.is_array()) return "an array of " + std::to_string(value.size());
  if (value.is_number()) return value.dump();
  return value.type_name();
}

// Reads a weight vector: `size` finite numbers, each >= 0 (> 0 when `positive`).
template <class Vector>
bool read_weights(const json& value, const char* key, bool positive, Vector& out,
                  std::string& error) {
  const auto size = static_cast<std::size_t>(Vector::RowsAtCompileTime);
  const std::string k(key);
  if (!value.is_array() || value.size() != size) {
    error = "key '" + k + "': expected an array of " + std::to_string(size) + " numbers, got " +
            got(value);
    return false;
  }
  Vector v;
  for (std::size_t i = 0; i < size; ++i) {
    const json& e = value[i];
    const std::string where = "key '" + k + "[" + std::to_string(i) + "]'";
    if (!e.is_number()) {
      error = where + ": expected a number, got " + got(e);
      return false;
    }
    const double d = e.get<double>();
    if (!std::isfinite(d)) {
      error = where + ": expected a finite number, got a non-finite number";
      return false;
    }
    if (positive ? !(d > 0.0) : !(d >= 0.0)) {
      error = where + ": expected a number " + (positive ? "> 0" : ">= 0") + ", got " + e.dump();
      return false;
    }
    v(static_cast<Eigen::Index>(i)) = d;
  }
  out = v;
  return true;
}

// Reads an integer in [min, max].
bool read_integer(const json& value, const char* key, std::int64_t min, std::int64_t max,
                  std::int64_t& out, std::string& error) {
  const std::string range =
      "an integer in [" + std::to_string(min) + ", " + std::to_string(max) + "]";
  if (!value.is_number_integer()) {
    error = "key '" + std::string(key) + "': expected " + range + ", got " + got(value);
    return false;
  }
  const bool in_range =
      value.is_number_unsigned()
          ? value.get<std::uint64_t>() <= static_cast<std::uint64_t>(max) &&
                (min <= 0 || value.get<std::uint64_t>() >= static_cast<std::uint64_t>(min))
          : value.get<std::int64_t>() >= min && value.get<std::int64_t>() <= max;
  if (!in_range) {
    error = "key '" + std::string(key) + "': expected " + range + ", got " + value.dump();
    return false;
  }
  out = value.is_number_unsigned() ? static_cast<std::int64_t>(value.get<std::uint64_t>())
                                   : value.get<std::int64_t>();
  return true;
}

// Reads an integer count in [1, max].
bool read_count(const json& value, const char* key, std::uint32_t max, std::uint32_t& out,
                std::string& error) {
  std::int64_t v = 0;
  if (!read_integer(value, key, 1, max, v, error)) return false;
  out = static_cast<std::uint32_t>(v);
  return true;
}

// Reads one of `names` (by to_string) from a string value.
template <class E, std::size_t N>
bool read_name(const json& value, const char* key, const std::array<E, N>& names, E& out,
               std::string& error) {
  std::string list;
  for (const E e : names) list += std::string(list.empty() ? "" : ", ") + to_string(e);
  if (value.is_string())
    for (const E e : names)
      if (value.get<std::string>() == to_string(e)) {
        out = e;
        return true;
      }
  error = "key '" + std::string(key) + "': expected one of " + list + ", got " +
          (value.is_string() ? "'" + value.get<std::string>() + "'" : std::string(got(value)));
  return false;
}

// The range of a value of `type`.
void value_range(SdoValueType type, std::int64_t& min, std::int64_t& max) {
  const int bits = 8 * size_of(type);
  const bool is_signed =
      type == SdoValueType::kI8 || type == SdoValueType::kI16 || type == SdoValueType::kI32;
  min = is_signed ? -(std::int64_t{1} << (bits - 1)) : 0;
  max = is_signed ? (std::int64_t{1} << (bits - 1)) - 1 : (std::int64_t{1} << bits) - 1;
}

// The keys each sdo/nmt request may carry.
const std::vector<const char*>& drive_request_keys(CommandKind kind) {
  static const std::vector<const char*> read = {"node", "index", "subindex", "type"};
  static const std::vector<const char*> write = {"node", "index", "subindex", "type", "value"};
  static const std::vector<const char*> nmt = {"node", "nmt"};
  static const std::vector<const char*> none;
  return kind == CommandKind::kSdoRead    ? read
         : kind == CommandKind::kSdoWrite ? write
         : kind == CommandKind::kNmt      ? nmt
                                          : none;
}

// Reads the keys of an sdo-read, sdo-write or nmt request into `r`.
bool read_drive_request(const json& j, const std::string& name, CommandRequest& r,
                        std::string& error) {
  for (const char* key : drive_request_keys(r.kind)) {
    const std::string k(key);
    if (j.contains(k) || (k == "type" && r.kind == CommandKind::kSdoRead)) continue;
    error = "command '" + name + "' needs key '" + k + "'";
    return false;
  }
  std::int64_t v = 0;
  if (!read_integer(j["node"], "node", r.kind == CommandKind::kNmt ? 0 : 1, 127, v, error))
    return false;
  r.sdo.node = static_cast<std::uint8_t>(v);
  if (r.kind == CommandKind::kNmt) return read_name(j["nmt"], "nmt", kNmtRequests, r.nmt, error);
  if (!read_integer(j["index"], "index", 0, 0xFFFF, v, error)) return false;
  r.sdo.index = static_cast<std::uint16_t>(v);
  if (!read_integer(j["subindex"], "subindex", 0, 0xFF, v, error)) return false;
  r.sdo.subindex = static_cast<std::uint8_t>(v);
  if (j.contains("type") && !read_name(j["type"], "type", kSdoTypes, r.sdo.type, error))
    return false;
  if (r.kind == CommandKind::kSdoRead) return true;
  if (r.sdo.type == SdoValueType::kString) {
    error = "key 'type': sdo-write takes u8, i8, u16, i16, u32 or i32, got 'string'";
    return false;
  }
  std::int64_t min = 0, max = 0;
  value_range(r.sdo.type, min, max);
  if (!read_integer(j["value"], "value", min, max, r.sdo.value, error)) return false;
  return true;
}

template <class Vector>
json to_array(const Vector& v) {
  json a = json::array();
  for (Eigen::Index i = 0; i < v.size(); ++i) a.push_back(v(i));
  return a;
}

}  // namespace

const char* to_string(CommandKind kind) {
  switch (kind) {
    case CommandKind::kStatus:
      return "status";
    case CommandKind::kEnable:
      return "enable";
    case CommandKind::kStart:
      return "start";
    case CommandKind::kStop:
      return "stop";
    case CommandKind::kPark:
      return "park";
    case CommandKind::kFaultReset:
      return "fault-reset";
    case CommandKind::kReload:
      return "reload";
    case CommandKind::kSetWeights:
      return "set-weights";
    case CommandKind::kInject:
      return "inject";
    case CommandKind::kHome:
      return "home";
    case CommandKind::kDisable:
      return "disable";
    case CommandKind::kQuickStop:
      return "quick-stop";
    case CommandKind::kSdoRead:
      return "sdo-read";
    case CommandKind::kSdoWrite:
      return "sdo-write";
    case CommandKind::kNmt:
      return "nmt";
  }
  return "unknown";
}

const char* to_string(SdoValueType type) {
  switch (type) {
    case SdoValueType::kU8:
      return "u8";
    case SdoValueType::kI8:
      return "i8";
    case SdoValueType::kU16:
      return "u16";
    case SdoValueType::kI16:
      return "i16";
    case SdoValueType::kU32:
      return "u32";
    case SdoValueType::kI32:
      return "i32";
    case SdoValueType::kString:
      return "string";
  }
  return "?";
}

std::uint8_t size_of(SdoValueType type) {
  switch (type) {
    case SdoValueType::kU8:
    case SdoValueType::kI8:
      return 1;
    case SdoValueType::kU16:
    case SdoValueType::kI16:
      return 2;
    case SdoValueType::kU32:
    case SdoValueType::kI32:
      return 4;
    case SdoValueType::kString:
      return 0;
  }
  return 0;
}

const char* to_string(NmtRequest request) {
  switch (request) {
    case NmtRequest::kStart:
      return "start";
    case NmtRequest::kStop:
      return "stop";
    case NmtRequest::kReset:
      return "reset";
  }
  return "?";
}

CommandRole required_role(CommandKind kind) {
  switch (kind) {  // no default: a new kind is a -Wswitch warning here
    case CommandKind::kStatus:
    case CommandKind::kQuickStop:
      return CommandRole::kObserver;
    case CommandKind::kEnable:
    case CommandKind::kStart:
    case CommandKind::kStop:
    case CommandKind::kPark:
    case CommandKind::kFaultReset:
    case CommandKind::kHome:
    case CommandKind::kDisable:
      return CommandRole::kOperator;
    case CommandKind::kReload:
    case CommandKind::kSetWeights:
    case CommandKind::kSdoRead:
    case CommandKind::kSdoWrite:
    case CommandKind::kNmt:
      return CommandRole::kEngineer;
    case CommandKind::kInject:
      return CommandRole::kTestBench;
  }
  return CommandRole::kTestBench;  // not a kind: the most restricted role
}

std::optional<CommandKind> command_kind(std::string_view name) {
  for (auto k : kKinds)
    if (name == to_string(k)) return k;
  return std::nullopt;
}

bool parse_command_request(std::string_view line, CommandRequest& out, std::string& error) {
  json request;
  try {
    request = json::parse(line.begin(), line.end());
  } catch (const json::exception& e) {
    std::string what = e.what();
    // "[json.exception.parse_error.101] parse error at ..." → "parse error at ..."
    if (const auto p = what.find("] "); p != std::string::npos) what = what.substr(p + 2);
    error = "invalid JSON: " + what;
    return false;
  }
  if (!request.is_object()) {
    error = std::string("request must be a JSON object, got ") + request.type_name();
    return false;
  }
  const auto command = request.find("command");
  if (command == request.end()) {
    error = "missing key 'command'";
    return false;
  }
  if (!command->is_string()) {
    error = "key 'command': expected a string, got " + got(*command);
    return false;
  }
  const auto name = command->get<std::string>();
  const auto kind = command_kind(name);
  if (!kind) {
    error = "unknown command '" + name + "'; expected one of: " + kind_list();
    return false;
  }
  CommandRequest r;
  r.kind = *kind;
  for (const auto& [key, value] : request.items()) {
    if (key == "command") continue;
    bool known = false;
    if (r.kind == CommandKind::kSetWeights) {
      for (const char* w : kWeightKeys) known = known || key == w;
    }
    if (r.kind == CommandKind::kInject) {
      for (const char* w : kInjectKeys) known = known || key == w;
    }
    for (const char* w : drive_request_keys(r.kind)) known = known || key == w;
    if (!known) {
      std::string allowed = "command";
      if (r.kind == CommandKind::kSetWeights)
        for (const char* w : kWeightKeys) allowed += std::string(", ") + w;
      if (r.kind == CommandKind::kInject)
        for (const char* w : kInjectKeys) allowed += std::string(", ") + w;
      for (const char* w : drive_request_keys(r.kind)) allowed += std::string(", ") + w;
      error = "unknown key '" + key + "' for command '" + name + "'; allowed: " + allowed;
      return false;
    }
  }
  if (r.kind == CommandKind::kSetWeights) {
    auto& w = r.weights;
    const json& j = request;
    // Reads one diagonal when the request names it, and marks it given.
    auto part = [&](const char* key, bool positive, auto& values,
                    control::CostWeightsUpdate::Part bit) {
      if (!j.contains(key)) return true;
      if (!read_weights(j[key], key, positive, values, error)) return false;
      w.given |= bit;
      return true;
    };
    if (!part("output_weight", false, w.values.output, control::CostWeightsUpdate::kOutput) ||
        !part("state_weight", false, w.values.state, control::CostWeightsUpdate::kState) ||
        !part("terminal_state_weight", false, w.values.terminal_state,
              control::CostWeightsUpdate::kTerminalState) ||
        !part("input_weight", true, w.values.input, control::CostWeightsUpdate::kInput))
      return false;
    if (w.empty()) {
      error =
          "command 'set-weights' needs at least one of: output_weight, state_weight, "
          "terminal_state_weight, input_weight";
      return false;
    }
  }
  if (r.kind == CommandKind::kInject) {
    const json& j = request;
    const int kinds = static_cast<int>(j.contains("qp_failures")) +
                      static_cast<int>(j.contains("stall_us")) +
                      static_cast<int>(j.contains("bad_setpoints")) +
                      static_cast<int>(j.contains("iteration_caps"));
    if (kinds != 1) {
      error =
          "command 'inject' needs exactly one of: qp_failures, stall_us, bad_setpoints, "
          "iteration_caps";
      return false;
    }
    if (j.contains("bad_setpoints") &&
        !read_count(j["bad_setpoints"], "bad_setpoints", kMaxInjectedQpFailures,
                    r.injection.bad_setpoints, error))
      return false;
    if (j.contains("iteration_caps") &&
        !read_count(j["iteration_caps"], "iteration_caps", kMaxInjectedQpFailures,
                    r.injection.iteration_caps, error))
      return false;
    if (j.contains("qp_failures") &&
        !read_count(j["qp_failures"], "qp_failures", kMaxInjectedQpFailures,
                    r.injection.qp_failures, error))
      return false;
    if (j.contains("stall_us") &&
        !read_count(j["stall_us"], "stall_us", kMaxInjectedStallUs, r.injection.stall_us, error))
      return false;
    if (j.contains("stall_cycles")) {
      if (!j.contains("stall_us")) {
        error = "key 'stall_cycles' goes with stall_us";
        return false;
      }
      if (!read_count(j["stall_cycles"], "stall_cycles", kMaxInjectedStallCycles,
                      r.injection.stall_cycles, error))
        return false;
    }
  }
  if (!drive_request_keys(r.kind).empty() && !read_drive_request(request, name, r, error))
    return false;
  out = r;
  return true;
}

json command_request_json(const CommandRequest& request) {
  json j = {{"command", to_string(request.kind)}};
  if (request.kind == CommandKind::kSdoRead || request.kind == CommandKind::kSdoWrite) {
    j["node"] = request.sdo.node;
    j["index"] = request.sdo.index;
    j["subindex"] = request.sdo.subindex;
    j["type"] = to_string(request.sdo.type);
    if (request.kind == CommandKind::kSdoWrite) j["value"] = request.sdo.value;
  }
  if (request.kind == CommandKind::kNmt) {
    j["node"] = request.sdo.node;
    j["nmt"] = to_string(request.nmt);
  }
  if (request.kind == CommandKind::kSetWeights) {
    const auto& w = request.weights;
    if (w.has(control::CostWeightsUpdate::kOutput)) j["output_weight"] = to_array(w.values.output);
    if (w.has(control::CostWeightsUpdate::kState)) j["state_weight"] = to_array(w.values.state);
    if (w.has(control::CostWeightsUpdate::kTerminalState))
      j["terminal_state_weight"] = to_array(w.values.terminal_state);
    if (w.has(control::CostWeightsUpdate::kInput)) j["input_weight"] = to_array(w.values.input);
  }
  if (request.kind == CommandKind::kInject) {
    if (request.injection.qp_failures > 0) j["qp_failures"] = request.injection.qp_failures;
    if (request.injection.bad_setpoints > 0) j["bad_setpoints"] = request.injection.bad_setpoints;
    if (request.injection.iteration_caps > 0)
      j["iteration_caps"] = request.injection.iteration_caps;
    if (request.injection.stall_us > 0) {
      j["stall_us"] = request.injection.stall_us;
      j["stall_cycles"] = request.injection.stall_cycles;
    }
  }
  return j;
}

std::string format_command_reply(const CommandReply& reply, const CommandKind* command) {
  json j = json::object();
  j["ok"] = reply.ok;
  if (command != nullptr) j["command"] = to_string(*command);
  if (reply.ok) {
    if (reply.data.is_object())
      for (const auto& [key, value] : reply.data.items())
        if (key != "ok" && key != "command") j[key] = value;
  } else {
    j["error"] = reply.error;
  }
  // Replace invalid UTF-8 rather than throwing on a handler's odd error text.
  return j.dump(-1, ' ', false, json::error_handler_t::replace);
}

bool parse_command_reply(std::string_view line, CommandReply& out, std::string& error) {
  json j;
  try {
    j = json::parse(line.begin(), line.end());
  } catch (const json::exception& e) {
    error = std::string("invalid reply from the daemon: ") + e.what();
    return false;
  }
  if (!j.is_object() || !j.contains("ok") || !j["ok"].is_boolean()) {
    error = "invalid reply from the daemon: expected an object with a boolean 'ok'";
    return false;
  }
  out = CommandReply{};
  out.ok = j["ok"].get<bool>();
  if (!out.ok) {
    out.error = j.contains("error") && j["error"].is_string() ? j["error"].get<std::string>()
                                                              : std::string("(no error text)");
  }
  j.erase("ok");
  j.erase("error");
  out.data = std::move(j);
  return true;
}

}  // namespace cablecue::daemon
