#pragma once
/// @file
/// Settings of the daemon (config key `daemon`): the cycle thread, the safety thresholds the
/// supervisor acts on, and where the non-real-time threads listen and write.

#include <cstdint>
#include <string>

#include "cablecue/core/types.hpp"
#include "cablecue/daemon/realtime.hpp"
#include "cablecue/daemon/supervisor.hpp"

namespace cablecue::daemon {

/// Thresholds of the fault detection in the cycle (each names the fault it raises).
struct SafetySettings {
  int qp_failure_cycles = 3;             ///< consecutive unusable QP results → qp_failure
  int overrun_cycles = 3;                ///< consecutive overruns → cycle_overrun
  double rest_velocity = 0.005;          ///< m/s: below this (and rest_angular_velocity) at rest
  double rest_angular_velocity = 0.005;  ///< rad/s
  double workspace_margin = 0.05;        ///< m beyond the controller's box → workspace
  double force_margin =
      200.0;  ///< N beyond the machine's cable force limits → cable_force_out_of_bounds
  Vector3 park_position{0.0, 0.0, 1.2};  ///< m, where `park` brings the platform
  double park_tolerance = 0.01;          ///< m
};

struct DaemonSettings {
  RealtimeSettings realtime;
  SupervisorSettings supervisor;
  SafetySettings safety;
  std::string command_socket = "/run/cablecue/cablecued.sock";
  std::string telemetry_directory = "/var/log/cablecue";
};

}  // namespace cablecue::daemon
