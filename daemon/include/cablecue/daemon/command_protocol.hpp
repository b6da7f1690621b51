#pragma once
/// @file
/// The operator command protocol (docs/architecture.md, cablecuectl ↔ cablecued over a Unix stream
/// socket): one JSON object per line each way.
///
/// Requests: `{"command":"status"}`, `enable`, `start`, `stop`, `park`, `fault-reset`, `reload`,
/// `home` (calibrate the encoders at the homing pose), `disable` (brakes), `quick-stop`;
/// `{"command":"sdo-read","node":N,"index":I,"subindex":S,"type":T}` (type optional, default
/// u32), `{"command":"sdo-write","node":N,"index":I,"subindex":S,"type":T,"value":V}` (T not
/// string), `{"command":"nmt","node":N,"nmt":"start"|"stop"|"reset"}` (node 0: every drive);
/// and `{"command":"set-weights","output_weight":[6],"state_weight":[13],
/// "terminal_state_weight":[13],"input_weight":[8]}` (at least one of the four; the diagonals of
/// W_y, W_x, W_xN, W_u; finite, ≥ 0, input weights > 0; integers accepted as reals), and for
/// tests of the safety reactions `{"command":"inject","qp_failures":N}` (the next N QPs count as
/// failed, 1 … 10 000) or `{"command":"inject","stall_us":N,"stall_cycles":K}` (each of the next
/// K cycles, default 1, at most 1 000, busy-waits N µs, 1 … 5 000 000), exactly one of
/// qp_failures and stall_us; the daemon refuses `inject` unless
/// `daemon.command.allow_fault_injection` is true.
/// Unknown commands or keys, wrong types or sizes and non-finite numbers are refused with an
/// error naming the key, what was expected and what was found.
///
/// Replies: `{"ok":true,"command":NAME,...}` with the command's data (status: the daemon's
/// state and statistics), or `{"ok":false,"error":"..."}`.

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

#include "cablecue/config/command_settings.hpp"
#include "cablecue/control/cost_weights.hpp"
#include "cablecue/model/types.hpp"

namespace cablecue::daemon {

/// Default path of the command socket and request size limit (config: `daemon.command`).
using config::kDefaultCommandSocket;
using config::kDefaultMaxRequestBytes;

enum class CommandKind : std::uint8_t {
  kStatus,
  kEnable,
  kStart,
  kStop,
  kPark,
  kFaultReset,
  kReload,
  kSetWeights,
  kInject,
  kHome,       ///< calibrate the encoders at the homing pose (disabled only)
  kDisable,    ///< disable the drives, brakes closed (at once at rest, else after a stop)
  kQuickStop,  ///< brake now (fault operator_quick_stop); never refused
  kSdoRead,    ///< read one object of one drive (drives disabled only)
  kSdoWrite,   ///< write one object of one drive (drives disabled only)
  kNmt,        ///< an NMT command to one drive or all (drives disabled only)
};
inline constexpr int kCommandKindCount = 15;

/// The wire name ("status", "fault-reset", ...).
const char* to_string(CommandKind kind);

using config::CommandRole;
/// The role a peer needs for `kind` (docs/operating.md, "Command roles"), checked by the command
/// server before the daemon sees the request:
///  - observer: status, and quick-stop — an emergency brake must never be refused for want of a
///    role, and braking at once is the safe direction, so every admitted peer may pull it;
///  - operator: enable, start, stop, park, disable, fault-reset, home (running the ride);
///  - engineer: reload, set-weights, sdo-read, sdo-write, nmt (changing how it runs);
///  - test_bench: inject (and daemon.command.allow_fault_injection must be true).
CommandRole required_role(CommandKind kind);
/// The kind for a wire name; nullopt when unknown.
std::optional<CommandKind> command_kind(std::string_view name);

/// Largest `qp_failures`, `bad_setpoints`, `iteration_caps` and `stall_us` of an inject request.
inline constexpr std::uint32_t kMaxInjectedQpFailures = 10000;
inline constexpr std::uint32_t kMaxInjectedStallUs = 5000000;
inline constexpr std::uint32_t kMaxInjectedStallCycles = 1000;

/// What an inject request asks for (exactly one is non-zero).
struct FaultInjection {
  std::uint32_t qp_failures = 0;  ///< the next N QPs count as failed
  std::uint32_t stall_us = 0;     ///< each of the next `stall_cycles` cycles busy-waits this long
  std::uint32_t stall_cycles = 1;
  std::uint32_t bad_setpoints = 0;   ///< the next N cycles' torque for drive 1 is NaN
  std::uint32_t iteration_caps = 0;  ///< the next N QPs count as ended at the iteration cap
};

/// How `sdo-read` / `sdo-write` read and write an object's data (`type`): 1, 2 or 4 bytes,
/// unsigned or two's complement, or a string (read only; up to drivers::kObjectTextMax bytes).
enum class SdoValueType : std::uint8_t { kU8, kI8, kU16, kI16, kU32, kI32, kString };
/// "u8", "i8", "u16", "i16", "u32", "i32", "string".
const char* to_string(SdoValueType type);
/// Bytes of the type (0 for a string).
std::uint8_t size_of(SdoValueType type);
/// An `sdo-read` / `sdo-write` request: node 1 … 127, index 0 … 0xFFFF, subindex 0 … 255;
/// `value` (sdo-write) within the type's range.
struct SdoRequest {
  std::uint8_t node = 0;
  std::uint16_t index = 0;
  std::uint8_t subindex = 0;
  SdoValueType type = SdoValueType::kU32;
  std::int64_t value = 0;
};
/// The NMT command of an `nmt` request; node 0 = every drive.
enum class NmtRequest : std::uint8_t { kStart, kStop, kReset };
const char* to_string(NmtRequest request);

/// A validated request.
struct CommandRequest {
  CommandKind kind = CommandKind::kStatus;
  /// set-weights only: the diagonals named (the others stay as they are). Fixed size, so a
  /// request can be handed to the cycle thread by value through a lock-free queue
  /// (`SpscRing<CommandRequest>` of telemetry.hpp) without allocating.
  control::CostWeightsUpdate weights;
  FaultInjection injection;             ///< inject only
  SdoRequest sdo;                       ///< sdo-read, sdo-write
  NmtRequest nmt = NmtRequest::kStart;  ///< nmt (node in sdo.node, 0 = every drive)
};

/// Parses and validates one request line (without its newline). On failure returns false and
/// sets `error` to the message the reply carries. Never throws.
bool parse_command_request(std::string_view line, CommandRequest& out, std::string& error);

/// The request as JSON (what cablecuectl sends).
nlohmann::json command_request_json(const CommandRequest& request);

/// What a handler answers.
struct CommandReply {
  bool ok = true;
  std::string error;                               ///< when !ok
  nlohmann::json data = nlohmann::json::object();  ///< extra keys of the reply when ok

  static CommandReply success(nlohmann::json data = nlohmann::json::object()) {
    return CommandReply{true, {}, std::move(data)};
  }
  static CommandReply failure(std::string error) {
    return CommandReply{false, std::move(error), nlohmann::json::object()};
  }
};

/// The reply line (without the newline): {"ok":true,"command":...,<data>} or
/// {"ok":false,"error":...}. `command` may be null when the request could not be parsed.
std::string format_command_reply(const CommandReply& reply, const CommandKind* command);

/// Parses a reply line (cablecuectl). False with `error` when it is not a reply object.
bool parse_command_reply(std::string_view line, CommandReply& out, std::string& error);

}  // namespace cablecue::daemon
