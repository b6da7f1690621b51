#pragma once
/// @file
/// Section `daemon` → daemon::DaemonSettings (daemon/daemon_settings.hpp): the cycle thread
/// (`realtime`), the supervisor's timeouts (`supervisor`), the safety thresholds (`safety`),
/// `command_socket` and `telemetry_directory`. Every key is optional and
/// defaults to the struct's value; keys are the field names, nested maps for the sub-structs.

#include <cstddef>

#include "cablecue/config/validation.hpp"
#include "cablecue/config/yaml_reader.hpp"
#include "cablecue/core/controller_settings.hpp"
#include "cablecue/daemon/daemon_settings.hpp"
#include "cablecue/drivers/can_settings.hpp"

namespace cablecue::config {

/// Longest path of a unix socket (sockaddr_un::sun_path without its terminating NUL), bytes.
inline constexpr std::size_t kUnixSocketPathMax = 107;

/// Reads the `daemon` map into `settings`.
void read_daemon_section(MapReader& reader, daemon::DaemonSettings& settings);

/// Checks of the daemon on its own (paths) and, when given (sections that read cleanly), against
/// the controller (park position inside the position box). The TPDO window is the CAN
/// section's (can.tpdo_window_us).
void validate_daemon(const daemon::DaemonSettings& settings, const ControllerSettings* controller,
                     Validator& validator);

}  // namespace cablecue::config
