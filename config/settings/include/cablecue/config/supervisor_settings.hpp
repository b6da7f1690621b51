#pragma once
/// @file
/// Timeouts of the daemon's supervisor (config key `daemon.supervisor`, and
/// `daemon.safety.controlled_stop.enabled`). The supervisor acts on them (daemon/supervisor.hpp);
/// they live in the config layer so that the loader depends on nothing of the daemon.

namespace cablecue::config {

struct SupervisorSettings {
  int enable_timeout_cycles = 100;  ///< 5 s at 50 ms
  int stop_timeout_cycles = 200;    ///< 10 s to come to rest
  /// false: no controlled stop, its faults quick-stop at once (key
  /// `daemon.safety.controlled_stop.enabled`).
  bool controlled_stop = true;
  /// A controlled stop not done within this long ends in a quick stop (3 s at 50 ms).
  int controlled_stop_timeout_cycles = 60;
  /// Cycles from a pdo_missing fault until the silent drive's own RPDO watchdog brakes it; the
  /// quick stop of the others waits as long (0: at once). Not a configuration key: the daemon
  /// derives it from can.drive_rpdo_timeout_ms and can.missing_pdo_fault_count
  /// (silent_drive_brake_delay()).
  int silent_drive_brake_delay_cycles = 0;
};

}  // namespace cablecue::config
