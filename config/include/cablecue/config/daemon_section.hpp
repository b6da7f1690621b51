#pragma once
/// @file
/// Section `daemon` → config::DaemonSettings (config/daemon_settings.hpp): the cycle thread
/// (`realtime`), the supervisor's timeouts (`supervisor`), the safety thresholds (`safety`), the
/// start-up pose (`calibration_position`), the reference input (`reference`), telemetry
/// (`telemetry`) and the operator command socket (`command`). Every key is optional and defaults
/// to the struct's value; keys are the field names, nested maps for the sub-structs (the
/// reference bounds are flat in `reference`, the credential policy flat in `command`).
///
/// Values of the system are checked while reading, each at its key: IPv4 addresses and
/// networks, user and group names (resolved to ids with getpwnam/getgrnam: the ids are what the
/// daemon uses), the socket mode (never world-accessible) and the playback file (resolved
/// relative to the file that names it, must be readable).

#include <cstddef>

#include "cablecue/config/daemon_settings.hpp"
#include "cablecue/config/validation.hpp"
#include "cablecue/config/yaml_reader.hpp"
#include "cablecue/control/controller_settings.hpp"
#include "cablecue/model/machine.hpp"

namespace cablecue::config {

/// Longest path of a unix socket (sockaddr_un::sun_path without its terminating NUL), bytes.
inline constexpr std::size_t kUnixSocketPathMax = 107;

/// Reads the `daemon` map into `settings`.
void read_daemon_section(MapReader& reader, DaemonSettings& settings);

/// Completes and checks the daemon settings after reading. With the machine (when it is
/// valid): the controlled stop's decelerations within the machine's acceleration limits. With
/// the controller (when its section read cleanly): sets `reference.input.sample_time` to
/// controller.sample_time, checks the park and calibration positions against the position box
/// and the playback file's content (readable as a reference CSV within the reference bounds).
/// Always: the controlled stop's deceleration_max not below its deceleration, the sample
/// spacing bounds, the playback file required by source = playback, a command socket nobody may
/// use (warning), and the settings' own validate() functions, each finding reported at the key
/// it names. The TPDO window is the CAN section's (can.tpdo_window_us).
void validate_daemon(DaemonSettings& settings, const MachineParameters* machine,
                     const control::ControllerSettings* controller, Validator& validator);

}  // namespace cablecue::config
