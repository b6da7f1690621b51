// cablecuectl: the operator's command-line client of cablecued's command socket
// (docs/architecture.md).
//   cablecuectl [--socket PATH] [--json] [--timeout S]
//               status [--watch [--interval S]] | home | enable | start | stop | park | disable |
//               quick-stop | fault-reset | reload |
//               set-weights [--output-weight a,b,c,d,e,f] [--state-weight ...13]
//               [--terminal-state-weight ...13] [--input-weight ...8] |
//               inject --qp-failures N | --stall-us N [--stall-cycles K] | --bad-setpoints N |
//                      --iteration-caps N   (test benches only) |
//               sdo read NODE INDEX SUB [TYPE] | sdo write NODE INDEX SUB TYPE VALUE |
//               nmt NODE start|stop|reset   (drives disabled only; NODE 0: every drive)
// The global options may also follow the command (`cablecuectl status --json`).
// Exit status: 0 ok, 1 the daemon refused (its reason is printed), 2 usage (bad arguments,
// refused locally before anything is sent), 3 the daemon is not reachable or gave no reply.
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <csignal>
#include <thread>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "cablecue/daemon/command_protocol.hpp"
#include "status_view.hpp"

namespace {

/// Exit status (the man page lists them).
constexpr int kExitOk = 0;
constexpr int kExitRefused = 1;
constexpr int kExitUsage = 2;
constexpr int kExitUnreachable = 3;

std::atomic<bool> g_interrupted{false};
extern "C" void on_interrupt(int) { g_interrupted = true; }

using cablecue::control::CostWeightsUpdate;
using cablecue::daemon::CommandReply;
using nlohmann::json;

// Sends one request line and reads one reply line. False with `error` on a transport failure.
bool exchange(const std::string& socket_path, const std::string& request, double timeout_s,
              std::string& reply, std::string& error) {
  const int fd = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) {
    error = std::string("socket: ") + std::strerror(errno);
    return false;
  }
  sockaddr_un address{};
  address.sun_family = AF_UNIX;
  if (socket_path.size() >= sizeof(address.sun_path)) {
    error = socket_path + ": path too long";
    close(fd);
    return false;
  }
  std::strncpy(address.sun_path, socket_path.c_str(), sizeof(address.sun_path) - 1);
  timeval tv{};
  tv.tv_sec = static_cast<time_t>(timeout_s);
  tv.tv_usec = static_cast<suseconds_t>((timeout_s - static_cast<double>(tv.tv_sec)) * 1e6);
  setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof(tv));
  setsockopt(fd, SOL_SOCKET, SO_SNDTIMEO, &tv, sizeof(tv));
  if (connect(fd, reinterpret_cast<const sockaddr*>(&address), sizeof(address)) != 0) {
    const int e = errno;
    error = "cannot connect to " + socket_path + ": " + std::strerror(e);
    if (e == ENOENT || e == ECONNREFUSED) error += " (is cablecued running?)";
    if (e == EACCES) error += " (operators need to be in the socket's group)";
    close(fd);
    return false;
  }
  const std::string line = request + "\n";
  // A refused peer may be disconnected before the request is written; its reply is still read.
  [[maybe_unused]] const ssize_t sent = send(fd, line.data(), line.size(), MSG_NOSIGNAL);
  reply.clear();
  char buffer[4096];
  for (;;) {
    const ssize_t n = recv(fd, buffer, sizeof(buffer), 0);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) break;
    reply.append(buffer, static_cast<std::size_t>(n));
    if (reply.find('\n') != std::string::npos) break;
  }
  close(fd);
  const auto nl = reply.find('\n');
  if (nl == std::string::npos) {
    error = "no reply from the daemon on " + socket_path +
            (reply.empty() ? std::string(" (timed out or closed)") : " (incomplete reply)");
    return false;
  }
  reply.resize(nl);
  return true;
}

void print_human(const json& value, const std::string& prefix) {
  if (value.is_object()) {
    for (const auto& [key, item] : value.items())
      print_human(item, prefix.empty() ? key : prefix + "." + key);
    return;
  }
  const std::string text = value.is_string() ? value.get<std::string>() : value.dump();
  std::printf("%s: %s\n", prefix.c_str(), text.c_str());
}

// Fills `out` from `values` and marks `part` given, unless the option was not used.
template <class Vector>
bool parse_list(const std::vector<double>& values, const char* option, Vector& out,
                CostWeightsUpdate& update, CostWeightsUpdate::Part part) {
  if (values.empty()) return true;
  const auto n = static_cast<std::size_t>(Vector::RowsAtCompileTime);
  if (values.size() != n) {
    std::fprintf(stderr, "cablecuectl: %s: expected %zu comma-separated numbers, got %zu\n", option,
                 n, values.size());
    return false;
  }
  Vector v;
  for (std::size_t i = 0; i < n; ++i) v(static_cast<Eigen::Index>(i)) = values[i];
  out = v;
  update.given |= part;
  return true;
}

// An integer of a command line in C notation (0x… hexadecimal), within [min, max].
bool parse_integer(const std::string& text, const char* what, long long min, long long max,
                   long long& out) {
  char* end = nullptr;
  errno = 0;
  const long long v = std::strtoll(text.c_str(), &end, 0);
  if (errno != 0 || end == text.c_str() || *end != '\0' || v < min || v > max) {
    std::fprintf(stderr, "cablecuectl: %s: expected an integer in [%lld, %lld] (0x… for hex), "
                 "got '%s'\n", what, min, max, text.c_str());
    return false;
  }
  out = v;
  return true;
}

// "node 3 0x1018:02" for the human output of sdo replies.
std::string object_name(const json& data) {
  char buf[48];
  std::snprintf(buf, sizeof buf, "node %d 0x%04X:%02X", data.value("node", 0),
                static_cast<unsigned>(data.value("index", 0)),
                static_cast<unsigned>(data.value("subindex", 0)));
  return buf;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace cablecue::daemon;
  CLI::App app{
      "cablecuectl: operate cablecued (status, home, enable, start, stop, park, disable, "
      "quick-stop, fault-reset, reload, set-weights, inject, sdo, nmt) over its command "
      "socket."};
  const char* env_socket = std::getenv("CABLECUE_SOCKET");
  std::string socket_path = env_socket != nullptr ? env_socket : kDefaultCommandSocket;
  bool raw_json = false;
  double timeout_s = 5.0;
  app.add_option(
      "--socket", socket_path,
      "Command socket (default: $CABLECUE_SOCKET or " + std::string(kDefaultCommandSocket) + ")");
  app.add_flag("--json", raw_json, "Print the daemon's JSON reply as is (for scripts)");
  app.add_option("--timeout", timeout_s, "Seconds to wait for the reply")
      ->check(CLI::Range(0.1, 600.0));
  app.set_version_flag("--version", std::string("cablecuectl ") + CABLECUE_VERSION,
                       "Print the version and exit");
  app.require_subcommand(1);
  app.fallthrough();  // --json, --socket, --timeout after the command too

  const std::vector<std::pair<CommandKind, const char*>> simple = {
      {CommandKind::kStatus, "State, faults, statistics and reference source"},
      {CommandKind::kHome,
       "Calibrate the encoders: the platform rests on its brakes at daemon.calibration_position"},
      {CommandKind::kEnable, "Power the drives and hold the platform at the neutral pose"},
      {CommandKind::kStart, "Start tracking the reference (fades in)"},
      {CommandKind::kStop, "Fade the reference out, come to rest, hold"},
      {CommandKind::kPark, "Bring the platform to its parking pose and disable the drives"},
      {CommandKind::kDisable,
       "Disable the drives (brakes): at once at rest; while moving, after a stop to rest"},
      {CommandKind::kQuickStop,
       "Brake now: the drives quick-stop (fault operator_quick_stop; fault-reset, enable)"},
      {CommandKind::kFaultReset, "Clear a fault whose cause is gone"},
      {CommandKind::kReload, "Reload the live settings from the configuration (like SIGHUP)"}};
  std::vector<std::pair<CLI::App*, CommandKind>> subcommands;
  for (const auto& [kind, help] : simple)
    subcommands.emplace_back(app.add_subcommand(to_string(kind), help), kind);
  bool watch_flag = false;
  double watch_s = 1.0;
  CLI::App* status_cmd = subcommands.front().first;
  status_cmd->add_flag("--watch", watch_flag, "Repeat until Ctrl-C (every --interval seconds)");
  status_cmd->add_option("--interval", watch_s, "Seconds between reports with --watch (default 1)")
      ->check(CLI::Range(0.1, 3600.0));
  CLI::App* weights_cmd =
      app.add_subcommand("set-weights", "Change cost weights while running (diagonals)");
  subcommands.emplace_back(weights_cmd, CommandKind::kSetWeights);
  std::vector<double> output_w, state_w, terminal_w, input_w;
  weights_cmd->add_option("--output-weight", output_w, "W_y: 6 values f_x,f_y,f_z,ω_x,ω_y,ω_z")
      ->delimiter(',');
  weights_cmd->add_option("--state-weight", state_w, "W_x: 13 values")->delimiter(',');
  weights_cmd->add_option("--terminal-state-weight", terminal_w, "W_xN: 13 values")->delimiter(',');
  weights_cmd->add_option("--input-weight", input_w, "W_u: 8 values (> 0)")->delimiter(',');
  CLI::App* inject_cmd = app.add_subcommand(
      "inject",
      "Test benches only (daemon.command.allow_fault_injection): force QP failures, a stall, "
      "a non-finite set-point or QPs at the iteration cap");
  subcommands.emplace_back(inject_cmd, CommandKind::kInject);
  std::uint32_t qp_failures = 0;
  std::uint32_t stall_us = 0;
  inject_cmd->add_option("--qp-failures", qp_failures, "the next N QPs count as failed");
  std::uint32_t stall_cycles = 1;
  inject_cmd->add_option("--stall-us", stall_us, "busy-wait this many µs in a cycle");
  inject_cmd->add_option("--stall-cycles", stall_cycles,
                         "in each of the next K cycles (with --stall-us; default 1)");
  std::uint32_t bad_setpoints = 0, iteration_caps = 0;
  inject_cmd->add_option("--bad-setpoints", bad_setpoints,
                         "drive 1's torque is NaN in the next N cycles");
  inject_cmd->add_option("--iteration-caps", iteration_caps,
                         "the next N QPs count as ended at the iteration cap");
  // Engineers: the drives' objects and NMT states, while the drives are disabled.
  CLI::App* sdo_cmd = app.add_subcommand(
      "sdo", "Read or write one object of a drive (SDO; only while the drives are disabled)");
  sdo_cmd->require_subcommand(1);
  CLI::App* sdo_read_cmd = sdo_cmd->add_subcommand("read", "Read NODE INDEX SUB [TYPE]");
  CLI::App* sdo_write_cmd = sdo_cmd->add_subcommand("write", "Write NODE INDEX SUB TYPE VALUE");
  subcommands.emplace_back(sdo_read_cmd, CommandKind::kSdoRead);
  subcommands.emplace_back(sdo_write_cmd, CommandKind::kSdoWrite);
  std::string sdo_node, sdo_index, sdo_sub, sdo_type = "u32", sdo_value;
  for (CLI::App* c : {sdo_read_cmd, sdo_write_cmd}) {
    c->add_option("node", sdo_node, "node id (can.node_ids)")->required();
    c->add_option("index", sdo_index, "object index, e.g. 0x6041")->required();
    c->add_option("subindex", sdo_sub, "subindex, e.g. 0")->required();
  }
  sdo_read_cmd->add_option("type", sdo_type, "u8 i8 u16 i16 u32 i32 string (default u32)");
  sdo_write_cmd->add_option("type", sdo_type, "u8 i8 u16 i16 u32 i32")->required();
  sdo_write_cmd->add_option("value", sdo_value, "the value, e.g. 250 or 0xFA")->required();
  CLI::App* nmt_cmd = app.add_subcommand(
      "nmt", "Send an NMT command: NODE start|stop|reset (0: every drive; drives disabled only)");
  subcommands.emplace_back(nmt_cmd, CommandKind::kNmt);
  std::string nmt_node, nmt_what;
  nmt_cmd->add_option("node", nmt_node, "node id, 0 = every drive")->required();
  nmt_cmd->add_option("command", nmt_what, "start, stop or reset")
      ->required()
      ->check(CLI::IsMember({"start", "stop", "reset"}));
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? kExitOk : kExitUsage;  // --help and --version are not errors
  }

  CommandRequest request;
  for (const auto& [sub, kind] : subcommands)
    if (sub->parsed()) request.kind = kind;
  if (request.kind == CommandKind::kSetWeights) {
    auto& w = request.weights;
    using P = CostWeightsUpdate;
    if (!parse_list(output_w, "--output-weight", w.values.output, w, P::kOutput) ||
        !parse_list(state_w, "--state-weight", w.values.state, w, P::kState) ||
        !parse_list(terminal_w, "--terminal-state-weight", w.values.terminal_state, w,
                    P::kTerminalState) ||
        !parse_list(input_w, "--input-weight", w.values.input, w, P::kInput))
      return kExitUsage;
  }
  if (request.kind == CommandKind::kSdoRead || request.kind == CommandKind::kSdoWrite ||
      request.kind == CommandKind::kNmt) {
    long long node = 0, index = 0, sub = 0, value = 0;
    const bool nmt = request.kind == CommandKind::kNmt;
    if (!parse_integer(nmt ? nmt_node : sdo_node, "NODE", nmt ? 0 : 1, 127, node))
      return kExitUsage;
    request.sdo.node = static_cast<std::uint8_t>(node);
    if (nmt) {
      request.nmt = nmt_what == "stop"    ? NmtRequest::kStop
                    : nmt_what == "reset" ? NmtRequest::kReset
                                          : NmtRequest::kStart;
    } else {
      if (!parse_integer(sdo_index, "INDEX", 0, 0xFFFF, index) ||
          !parse_integer(sdo_sub, "SUB", 0, 0xFF, sub))
        return kExitUsage;
      request.sdo.index = static_cast<std::uint16_t>(index);
      request.sdo.subindex = static_cast<std::uint8_t>(sub);
      bool known = false;
      for (const SdoValueType t : {SdoValueType::kU8, SdoValueType::kI8, SdoValueType::kU16,
                                   SdoValueType::kI16, SdoValueType::kU32, SdoValueType::kI32,
                                   SdoValueType::kString})
        if (sdo_type == to_string(t)) {
          request.sdo.type = t;
          known = true;
        }
      if (!known) {
        std::fprintf(stderr,
                     "cablecuectl: TYPE: expected u8, i8, u16, i16, u32, i32 or string, got "
                     "'%s'\n",
                     sdo_type.c_str());
        return kExitUsage;
      }
      // The range is checked with the daemon's rules below (parse_command_request).
      if (request.kind == CommandKind::kSdoWrite &&
          !parse_integer(sdo_value, "VALUE", -2147483648LL, 4294967295LL, value))
        return kExitUsage;
      request.sdo.value = value;
    }
  }
  request.injection.qp_failures = qp_failures;
  request.injection.stall_us = stall_us;
  request.injection.stall_cycles = stall_cycles;
  request.injection.bad_setpoints = bad_setpoints;
  request.injection.iteration_caps = iteration_caps;
  // Validate locally with the daemon's own rules, for an immediate, precise message.
  const std::string line = command_request_json(request).dump();
  CommandRequest checked;
  std::string error;
  if (!parse_command_request(line, checked, error)) {
    std::fprintf(stderr, "cablecuectl: %s\n", error.c_str());
    return kExitUsage;
  }
  const bool watch = request.kind == CommandKind::kStatus && watch_flag;
  if (watch) {
    std::signal(SIGINT, on_interrupt);
    std::signal(SIGTERM, on_interrupt);
  }
  const bool terminal = isatty(STDOUT_FILENO) != 0;
  for (;;) {
    std::string reply_line;
    if (!exchange(socket_path, line, timeout_s, reply_line, error)) {
      std::fprintf(stderr, "cablecuectl: %s\n", error.c_str());
      return kExitUnreachable;
    }
    CommandReply reply;
    if (!parse_command_reply(reply_line, reply, error)) {
      std::fprintf(stderr, "cablecuectl: %s\n", error.c_str());
      return kExitUnreachable;
    }
    if (raw_json) {
      std::printf("%s\n", reply_line.c_str());
    } else if (!reply.ok) {
      std::fprintf(stderr, "cablecuectl: %s: %s\n", to_string(request.kind), reply.error.c_str());
    } else {
      reply.data.erase("command");
      if (watch && terminal) std::printf("\033[H\033[2J");  // home, clear: one screen a report
      if (request.kind == CommandKind::kStatus && reply.data.contains("drives"))
        std::printf("%s", cablecue::tools::status_report(reply.data).c_str());
      else if (request.kind == CommandKind::kSdoRead)
        std::printf("%s %s = %s%s\n", object_name(reply.data).c_str(),
                    reply.data.value("type", "").c_str(), reply.data["value"].dump().c_str(),
                    reply.data.contains("raw")
                        ? (" (" + reply.data.value("raw", "") + ")").c_str()
                        : "");
      else if (request.kind == CommandKind::kSdoWrite)
        std::printf("%s %s := %s: ok\n", object_name(reply.data).c_str(),
                    reply.data.value("type", "").c_str(), reply.data["value"].dump().c_str());
      else if (request.kind == CommandKind::kNmt)
        std::printf("nmt %s: %s: ok\n", reply.data.value("nmt", "").c_str(),
                    reply.data.value("node", 0) == 0
                        ? "every drive"
                        : ("node " + std::to_string(reply.data.value("node", 0))).c_str());
      else if (reply.data.empty())
        std::printf("%s: ok\n", to_string(request.kind));
      else
        print_human(reply.data, "");
    }
    std::fflush(stdout);
    if (!watch || !reply.ok) return reply.ok ? kExitOk : kExitRefused;
    const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(watch_s);
    while (!g_interrupted && std::chrono::steady_clock::now() < until)
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    if (g_interrupted) return kExitOk;
    if (!terminal) std::printf("\n");
  }
}
