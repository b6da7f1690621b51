#include "cablecue/config/daemon_section.hpp"

#include "command_section.hpp"

#include <arpa/inet.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <numbers>
#include <optional>
#include <string>
#include <string_view>
#include <system_error>
#include <vector>

namespace cablecue::config {

namespace {

namespace fs = std::filesystem;

// --- Value specs of system values (found by MapReader through argument-dependent lookup) ------

/// A dotted-quad IPv4 address (std::string).
struct Ipv4Address {};
/// An IPv4 address or network "a.b.c.d[/prefix]" (std::string).
struct Ipv4Network {};
/// Empty, or an IPv4 address and port "a.b.c.d:port" (std::string).
struct OptionalIpv4Endpoint {};
/// A non-empty directory path (fs::path).
struct DirectoryPath {};
/// A non-empty file name prefix without '/' (std::string).
struct FileNamePrefix {};
/// The key file of authenticated reference datagrams (fs::path): empty (none), or resolved like
/// ReadableFile and read at once (read_reference_key_file) into `*key`; its value text is the
/// path only.
struct KeyFile {
  std::array<unsigned char, kReferenceKeyBytes>* key = nullptr;
};

std::string describe_value(const std::string& value, const Ipv4Network& spec);
std::string describe_value(const std::string& value, const FileNamePrefix& spec);

bool all_digits(std::string_view text) {
  return !text.empty() &&
         std::all_of(text.begin(), text.end(), [](char c) { return c >= '0' && c <= '9'; });
}

bool is_ipv4_address(const std::string& text) {
  in_addr address{};
  return inet_pton(AF_INET, text.c_str(), &address) == 1;
}

bool is_ipv4_network(const std::string& text) {
  const std::size_t slash = text.find('/');
  if (slash == std::string::npos) {
    return is_ipv4_address(text);
  }
  const std::string_view prefix = std::string_view(text).substr(slash + 1);
  if (!all_digits(prefix) || prefix.size() > 2 || std::stoi(std::string(prefix)) > 32) {
    return false;
  }
  return is_ipv4_address(text.substr(0, slash));
}

bool parse_value(const ValueNode& node, std::string& out, const Ipv4Address&) {
  if (!node.is_scalar() || !is_ipv4_address(node.scalar())) {
    return node.expected("an IPv4 address (a.b.c.d)");
  }
  out = node.scalar();
  return true;
}
std::string format_value(const std::string& value, const Ipv4Address&) {
  return value;
}
std::string describe_value(const std::string&, const Ipv4Address&) {
  return "an IPv4 address (a.b.c.d)";
}

bool parse_value(const ValueNode& node, std::string& out, const Ipv4Network& spec) {
  if (!node.is_scalar() || !is_ipv4_network(node.scalar())) {
    return node.expected(describe_value(out, spec));
  }
  out = node.scalar();
  return true;
}
std::string format_value(const std::string& value, const Ipv4Network&) {
  return value;
}
std::string describe_value(const std::string&, const Ipv4Network&) {
  return "an IPv4 address or network (a.b.c.d or a.b.c.d/prefix, prefix 0 … 32)";
}

bool parse_value(const ValueNode& node, std::string& out, const OptionalIpv4Endpoint&) {
  std::uint32_t address = 0;
  std::uint16_t port = 0;
  if (!node.is_scalar() ||
      !(node.scalar().empty() || parse_ipv4_endpoint(node.scalar(), address, port))) {
    return node.expected("\"\" or an IPv4 address and port (a.b.c.d:port, port 1 … 65535)");
  }
  out = node.scalar();
  return true;
}
std::string format_value(const std::string& value, const OptionalIpv4Endpoint&) {
  return value;
}
std::string describe_value(const std::string&, const OptionalIpv4Endpoint&) {
  return "\"\" or an IPv4 address and port (a.b.c.d:port, port 1 … 65535)";
}

bool parse_value(const ValueNode& node, fs::path& out, const DirectoryPath&) {
  if (!node.is_scalar() || node.scalar().empty()) {
    return node.expected("a directory");
  }
  out = node.scalar();
  return true;
}
std::string format_value(const fs::path& value, const DirectoryPath&) {
  return value.string();
}
std::string describe_value(const fs::path&, const DirectoryPath&) {
  return "a directory";
}

bool parse_value(const ValueNode& node, std::string& out, const FileNamePrefix& spec) {
  if (!node.is_scalar() || node.scalar().empty() || node.scalar().find('/') != std::string::npos) {
    return node.expected(describe_value(out, spec));
  }
  out = node.scalar();
  return true;
}
std::string format_value(const std::string& value, const FileNamePrefix&) {
  return value;
}
std::string describe_value(const std::string&, const FileNamePrefix&) {
  return "a file name prefix without '/'";
}

bool parse_value(const ValueNode& node, fs::path& out, const KeyFile& spec) {
  if (!node.is_scalar()) {
    return node.expected("a key file, or \"\" (none)");
  }
  if (node.scalar().empty()) {
    out.clear();
    return true;
  }
  const fs::path name(node.scalar());
  const fs::path resolved =
      (name.is_absolute() ? name : fs::path(node.file()).parent_path() / name).lexically_normal();
  std::array<unsigned char, kReferenceKeyBytes> key{};
  std::string problem;
  if (!read_reference_key_file(resolved, key, problem)) {
    return node.error(std::move(problem));
  }
  if (spec.key != nullptr) {
    *spec.key = key;
  }
  std::error_code ec;
  out = fs::absolute(resolved, ec);
  if (ec) {
    out = resolved;
  }
  return true;
}
std::string format_value(const fs::path& value, const KeyFile&) {
  return value.string();
}
std::string describe_value(const fs::path&, const KeyFile&) {
  return "a key file, or \"\" (none)";
}

// --- Sub-sections -------------------------------------------------------------------------------

constexpr std::array kReferenceSourceNames{
    EnumName<ReferenceSourceKind>{ReferenceSourceKind::kUdp, "udp"},
    EnumName<ReferenceSourceKind>{ReferenceSourceKind::kPlayback, "playback"},
};
constexpr std::array kTelemetryFormatNames{
    EnumName<TelemetryFormat>{TelemetryFormat::kCsv, "csv"},
    EnumName<TelemetryFormat>{TelemetryFormat::kBinary, "binary"},
};

constexpr std::array kEncoderKindNames{
    EnumName<EncoderKind>{EncoderKind::kAbsoluteMultiturn, "absolute_multiturn"},
    EnumName<EncoderKind>{EncoderKind::kIncremental, "incremental"},
};

constexpr std::array kLogLevelNames{
    EnumName<LogLevel>{LogLevel::kTrace, "trace"},
    EnumName<LogLevel>{LogLevel::kDebug, "debug"},
    EnumName<LogLevel>{LogLevel::kInfo, "info"},
    EnumName<LogLevel>{LogLevel::kWarning, "warning"},
    EnumName<LogLevel>{LogLevel::kError, "error"},
    EnumName<LogLevel>{LogLevel::kCritical, "critical"},
};

constexpr IntRange kPortRange{0, 65535};
constexpr std::size_t kMaxAllowedSenders = 64;

void read_reference(MapReader& r, ReferenceSettings& s) {
  ReferenceInputSettings& in = s.input;
  r.optional("source", s.source, kReferenceSourceNames);
  r.optional("address", in.address, Ipv4Address{});
  r.optional("port", in.port, kPortRange);
  r.optional("allowed_senders", in.allowed_senders, ListOf<Ipv4Network>{0, kMaxAllowedSenders, {}});
  r.optional("rate_limit_hz", in.rate_limit_hz, RealRange::positive());
  r.optional("rate_burst", in.rate_burst, RealRange::at_least(1.0));
  r.optional("stale_timeout", in.stale_timeout, RealRange::positive());
  r.optional("sequence_forget_after", in.sequence_forget_after, RealRange::positive());
  r.optional("session_sender", in.session_sender, OptionalIpv4Endpoint{});
  r.optional("session_timeout", in.session_timeout, RealRange::positive());
  r.optional("receive_buffer_bytes", in.receive_buffer_bytes, IntRange{4096, 64u << 20});
  r.optional("specific_force_max", in.bounds.specific_force_max, RealRange::positive());
  r.optional("angular_velocity_max", in.bounds.angular_velocity_max, RealRange::positive());
  r.optional("sample_spacing_min", in.bounds.sample_spacing_min, RealRange::positive());
  r.optional("sample_spacing_max", in.bounds.sample_spacing_max, RealRange::positive());
  r.optional("fade_time", s.fade_time, RealRange::non_negative());
  r.optional("playback_file", s.playback_file, ReadableFile{});
  r.optional("playback_loop", s.playback_loop);
  MapReader a = r.map("authentication", Presence::kOptional);
  ReferenceAuthentication& auth = in.authentication;
  a.optional("enabled", auth.enabled);
  a.optional("key_file", s.authentication_key_file, KeyFile{&auth.key});
  a.optional("key_id", auth.key_id);
  a.optional("time_window_s", auth.time_window_s,
             RealRange::closed(kReferenceTimeWindowMin, kReferenceTimeWindowMax));
}

void read_telemetry(MapReader& r, TelemetrySettings& s) {
  r.optional("log_enabled", s.log_enabled);
  r.optional("directory", s.directory, DirectoryPath{});
  r.optional("file_prefix", s.file_prefix, FileNamePrefix{});
  r.optional("format", s.format, kTelemetryFormatNames);
  r.optional("max_file_bytes", s.max_file_bytes, IntRange::at_least(4096));
  r.optional("max_files", s.max_files, IntRange::at_least(0));
  r.optional("flush_interval_s", s.flush_interval_s, RealRange::positive());
  r.optional("poll_interval_s", s.poll_interval_s, RealRange::left_open(0.0, 1.0));
  r.optional("ring_capacity", s.ring_capacity, IntRange{16, 1u << 20});
  r.optional("stream_enabled", s.stream_enabled);
  r.optional("stream_address", s.stream_address, Ipv4Address{});
  r.optional("stream_port", s.stream_port, IntRange{1, 65535});
  r.optional("stream_every", s.stream_every, IntRange::at_least(1));
}

/// A finding of a daemon I/O validate() ("key: message") at `map.key` when that key was read,
/// else at the map.
void report_io_finding(Validator& v, const std::string& map, const std::string& finding) {
  if (finding.empty()) {
    return;
  }
  const std::size_t colon = finding.find(": ");
  if (colon != std::string::npos) {
    const std::string key = map + '.' + finding.substr(0, colon);
    if (v.keys().find(key) != nullptr) {
      v.error(key, finding.substr(colon + 2));
      return;
    }
  }
  v.error(map, finding);
}

void check_inside_box(const Vector3& position, const std::string& key,
                      const control::ControllerSettings& controller, Validator& v) {
  for (int i = 0; i < 3; ++i) {
    const std::string index = '[' + std::to_string(i) + ']';
    v.at_least(key + index, position(i), controller.position_min(i),
               "controller.position_min" + index);
    v.at_most(key + index, position(i), controller.position_max(i),
              "controller.position_max" + index);
  }
}

}  // namespace

void read_daemon_section(MapReader& r, DaemonSettings& s) {
  {
    MapReader rt = r.map("realtime", Presence::kOptional);
    rt.optional("priority", s.realtime.priority, IntRange{1, 99});  // SCHED_FIFO
    rt.optional("cpu", s.realtime.cpu, IntRange{-1, 4095});
    rt.optional("allow_non_realtime", s.realtime.allow_non_realtime);
    rt.optional("lock_memory", s.realtime.lock_memory);
    rt.optional("stack_prefault_kib", s.realtime.stack_prefault_kib, IntRange{0, 65536});
  }
  {
    MapReader sv = r.map("supervisor", Presence::kOptional);
    sv.optional("enable_timeout_cycles", s.supervisor.enable_timeout_cycles, IntRange::at_least(1));
    sv.optional("stop_timeout_cycles", s.supervisor.stop_timeout_cycles, IntRange::at_least(1));
    sv.optional("controlled_stop_timeout_cycles", s.supervisor.controlled_stop_timeout_cycles,
                IntRange::at_least(1));
  }
  {
    MapReader sf = r.map("safety", Presence::kOptional);
    SafetySettings& safety = s.safety;
    sf.optional("qp_failure_cycles", safety.qp_failure_cycles, IntRange::at_least(1));
    sf.optional("overrun_cycles", safety.overrun_cycles, IntRange::at_least(1));
    sf.optional("qp_iteration_cap_cycles", safety.qp_iteration_cap_cycles, IntRange::at_least(1));
    sf.optional("reduced_cables_cycles", safety.reduced_cables_cycles, IntRange::at_least(1));
    sf.optional("rest_velocity", safety.rest_velocity, RealRange::positive());
    sf.optional("rest_angular_velocity", safety.rest_angular_velocity, RealRange::positive());
    sf.optional("workspace_margin", safety.workspace_margin, RealRange::non_negative());
    sf.optional("force_margin", safety.force_margin, RealRange::non_negative());
    sf.optional("force_check_delay_cycles", safety.force_check_delay_cycles, IntRange{0, 100});
    {
      MapReader cs = sf.map("controlled_stop", Presence::kOptional);
      control::ControlledStopSettings& stop = safety.controlled_stop;
      cs.optional("enabled", s.supervisor.controlled_stop);
      cs.optional("deceleration", stop.deceleration, RealRange::positive());
      cs.optional("deceleration_max", stop.deceleration_max, RealRange::positive());
      cs.optional("angular_deceleration", stop.angular_deceleration, RealRange::positive());
    }
    sf.optional("park_position", safety.park_position);
    sf.optional("park_tolerance", safety.park_tolerance, RealRange::positive());
  }
  r.optional("calibration_position", s.calibration_position);
  {
    MapReader c = r.map("calibration", Presence::kOptional);
    c.optional("encoder", s.calibration.encoder, kEncoderKindNames);
    c.optional("home_at_start", s.calibration.home_at_start);
    c.optional("force_tolerance", s.calibration.force_tolerance, RealRange::positive());
    c.optional("moment_tolerance", s.calibration.moment_tolerance, RealRange::positive());
    c.optional("residual_max", s.calibration.residual_max, RealRange::positive());
  }
  r.optional("state_directory", s.state_directory, DirectoryPath{});
  r.optional("enable_at_start", s.enable_at_start);
  r.optional("log_level", s.log_level, kLogLevelNames);
  {
    MapReader reference = r.map("reference", Presence::kOptional);
    read_reference(reference, s.reference);
  }
  {
    MapReader telemetry = r.map("telemetry", Presence::kOptional);
    read_telemetry(telemetry, s.telemetry);
  }
  {
    MapReader command = r.map("command", Presence::kOptional);
    read_command_section(command, s.command);
  }
}

void validate_daemon(DaemonSettings& s, const MachineParameters* machine,
                     const control::ControllerSettings* controller, Validator& v) {
  const std::size_t errors_before = v.diagnostics().error_count();
  const control::ControlledStopSettings& stop = s.safety.controlled_stop;
  v.at_least("daemon.safety.controlled_stop.deceleration_max", stop.deceleration_max,
             stop.deceleration, "daemon.safety.controlled_stop.deceleration");
  if (machine != nullptr) {
    // The stop raises its decelerations up to these; the machine's limits bound them.
    v.at_most("daemon.safety.controlled_stop.deceleration_max", stop.deceleration_max,
              machine->max_linear_acceleration, "machine.max_linear_acceleration");
    v.at_most("daemon.safety.controlled_stop.angular_deceleration", stop.angular_deceleration,
              machine->max_angular_acceleration_deg_s2 * std::numbers::pi / 180.0,
              "machine.max_angular_acceleration_deg_s2 = " +
                  format_real(machine->max_angular_acceleration_deg_s2) + " °/s² in rad/s²");
  }
  ReferenceSettings& reference = s.reference;
  const ReferenceBounds& bounds = reference.input.bounds;
  v.at_most("daemon.reference.sample_spacing_min", bounds.sample_spacing_min,
            bounds.sample_spacing_max, "daemon.reference.sample_spacing_max");
  v.at_least("daemon.reference.session_timeout", reference.input.session_timeout,
             reference.input.stale_timeout, "daemon.reference.stale_timeout");
  if (reference.source == ReferenceSourceKind::kPlayback && reference.playback_file.empty()) {
    v.expected("daemon.reference.playback_file",
               "a reference CSV file (daemon.reference.source is playback)", "\"\"");
  }
  check_command_section(s.command, v);
  if (reference.input.authentication.enabled && reference.authentication_key_file.empty()) {
    v.expected("daemon.reference.authentication.key_file",
               "a key file (daemon.reference.authentication.enabled is true)", "\"\"");
  }

  if (controller != nullptr) {
    reference.input.sample_time = controller->sample_time;
    check_inside_box(s.safety.park_position, "daemon.safety.park_position", *controller, v);
    check_inside_box(s.calibration_position, "daemon.calibration_position", *controller, v);
    if (!reference.playback_file.empty() && bounds.is_valid()) {
      // The daemon's playback reads the file with the same function (ReferencePlayback::load).
      formats::ReferenceSignal signal;
      std::string error;
      if (!read_reference_file(reference.playback_file, bounds, signal, error)) {
        v.error("daemon.reference.playback_file", "not a usable reference file: " + error);
      }
    }
  }

  // The I/O classes' own checks. The checks above are at least as strict, so these only catch
  // drift between the two; run only when everything else passed (no duplicate findings).
  if (v.diagnostics().error_count() != errors_before) {
    return;
  }
  report_io_finding(v, "daemon.reference", validate(reference.input));
  report_io_finding(v, "daemon.telemetry", validate(s.telemetry));
  report_io_finding(v, "daemon.command", validate(s.command));
}

}  // namespace cablecue::config
