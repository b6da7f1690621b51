#include "cablecue/config/daemon_section.hpp"

#include <cmath>
#include <string>

namespace cablecue::config {

void read_daemon_section(MapReader& r, daemon::DaemonSettings& s) {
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
  }
  {
    MapReader sf = r.map("safety", Presence::kOptional);
    daemon::SafetySettings& safety = s.safety;
    sf.optional("qp_failure_cycles", safety.qp_failure_cycles, IntRange::at_least(1));
    sf.optional("overrun_cycles", safety.overrun_cycles, IntRange::at_least(1));
    sf.optional("rest_velocity", safety.rest_velocity, RealRange::positive());
    sf.optional("rest_angular_velocity", safety.rest_angular_velocity, RealRange::positive());
    sf.optional("workspace_margin", safety.workspace_margin, RealRange::non_negative());
    sf.optional("force_margin", safety.force_margin, RealRange::non_negative());
    sf.optional("park_position", safety.park_position);
    sf.optional("park_tolerance", safety.park_tolerance, RealRange::positive());
  }
  r.optional("command_socket", s.command_socket);
  r.optional("telemetry_directory", s.telemetry_directory);
}

void validate_daemon(const daemon::DaemonSettings& s, const ControllerSettings* controller,
                     Validator& v) {
  if (s.command_socket.empty() || s.command_socket.size() > kUnixSocketPathMax) {
    v.expected("daemon.command_socket",
               "a unix socket path of 1 to " + std::to_string(kUnixSocketPathMax) + " bytes",
               std::to_string(s.command_socket.size()) + " bytes");
  }
  if (s.telemetry_directory.empty()) {
    v.expected("daemon.telemetry_directory", "a directory", "an empty string");
  }
  if (controller != nullptr) {
    for (int i = 0; i < 3; ++i) {
      const std::string index = '[' + std::to_string(i) + ']';
      const std::string key = "daemon.safety.park_position" + index;
      v.at_least(key, s.safety.park_position(i), controller->position_min(i),
                 "controller.position_min" + index);
      v.at_most(key, s.safety.park_position(i), controller->position_max(i),
                "controller.position_max" + index);
    }
  }
}

}  // namespace cablecue::config
