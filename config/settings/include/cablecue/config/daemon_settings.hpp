#pragma once
/// @file
/// Settings of the daemon (config key `daemon`): the cycle thread, the safety thresholds the
/// supervisor acts on, where the platform rests at start-up, the reference input, telemetry
/// and the operator command socket. Keys and ranges: docs/configuration.md, section `daemon`.
///
/// These are plain structs of the config layer (library cablecue_settings): the loader fills
/// them without including anything of the daemon, and the daemon's components take their own
/// part (RealtimeSettings, SupervisorSettings, ...) from here.

#include <filesystem>

#include "cablecue/config/command_settings.hpp"
#include "cablecue/config/realtime_settings.hpp"
#include "cablecue/config/reference_settings.hpp"
#include "cablecue/config/supervisor_settings.hpp"
#include "cablecue/config/telemetry_settings.hpp"
#include "cablecue/control/controlled_stop.hpp"
#include "cablecue/model/types.hpp"

namespace cablecue::config {

/// Thresholds of the fault detection in the cycle (each names the fault it raises).
struct SafetySettings {
  int qp_failure_cycles = 3;             ///< consecutive unusable QP results → qp_failure
  int overrun_cycles = 3;                ///< consecutive overruns → cycle_overrun
  int qp_iteration_cap_cycles = 20;      ///< consecutive QPs at the iteration cap → qp_iteration_cap
  int reduced_cables_cycles = 3;         ///< consecutive cycles with < 7 recent cables → fault
  double rest_velocity = 0.005;          ///< m/s: below this (and rest_angular_velocity) at rest
  double rest_angular_velocity = 0.005;  ///< rad/s
  double workspace_margin = 0.05;        ///< m beyond the controller's box → workspace
  double force_margin =
      200.0;  ///< N beyond the machine's cable force limits → cable_force_out_of_bounds
  /// Cycles after the drives reach operation enabled before the force bounds are checked: the
  /// brakes open and the preload takes over from the forces they held, which takes a few cycles.
  int force_check_delay_cycles = 5;
  /// The controlled stop's ramp (key `safety.controlled_stop`; `enabled` is
  /// SupervisorSettings::controlled_stop).
  control::ControlledStopSettings controlled_stop;
  Vector3 park_position{0.0, 0.0, 1.2};  ///< m, where `park` brings the platform
  /// m: parked when at rest this near the park pose. The MPC has no integral action, so it
  /// settles a little off the pose it is sent to (docs/configuration.md gives the offset).
  double park_tolerance = 0.03;
};

/// What the encoders keep over a power cycle of the drives (key `daemon.calibration.encoder`).
enum class EncoderKind : std::uint8_t {
  kAbsoluteMultiturn,  ///< multi-turn absolute: the stored calibration is valid after a restart
  kIncremental,        ///< counts restart at power-up: only a homing calibrates
};

/// The encoder calibration and the checks before every enable (key `daemon.calibration`).
struct CalibrationSettings {
  EncoderKind encoder = EncoderKind::kAbsoluteMultiturn;
  /// Home at `calibration_position` at start when nothing stored is usable: only where the
  /// platform is known to rest there at every start (a test bench around the emulated drives).
  bool home_at_start = false;
  /// N: largest |Σ forces| of the load cells off the static equilibrium at the believed pose.
  double force_tolerance = 300.0;
  /// N m: the same for the moment about the centre of mass.
  double moment_tolerance = 150.0;
  /// m: largest RMS length residual of the forward kinematics at the enable.
  double residual_max = 0.2e-3;
};

/// How much cablecued logs (key `daemon.log_level`): this and the more severe levels.
enum class LogLevel : std::uint8_t { kTrace, kDebug, kInfo, kWarning, kError, kCritical };

struct DaemonSettings {
  RealtimeSettings realtime;
  SupervisorSettings supervisor;
  SafetySettings safety;
  /// m, key `daemon.calibration_position`: the homing pose: where the platform rests (brakes
  /// closed, level attitude) when the operator homes (`cablecuectl home`); the encoders are
  /// calibrated there. Inside the controller's position box. Default: the position of
  /// cablecue::neutral_state()'s default argument.
  Vector3 calibration_position{0.0, 0.0, 2.5};
  CalibrationSettings calibration;  ///< key `daemon.calibration`
  /// Key `daemon.state_directory`: where the calibration is kept between runs (systemd's
  /// StateDirectory=cablecue).
  std::filesystem::path state_directory = "/var/lib/cablecue";
  /// Key `daemon.enable_at_start`: enable the drives as soon as they are configured, so the
  /// service reports READY once the platform is held at the neutral pose (docs/architecture.md).
  /// False: READY once the drives are configured (disabled); the operator enables them.
  bool enable_at_start = true;
  /// Key `daemon.log_level`: trace, debug, info, warning, error or critical.
  LogLevel log_level = LogLevel::kInfo;
  ReferenceSettings reference;    ///< key `daemon.reference`
  TelemetrySettings telemetry;    ///< key `daemon.telemetry`
  CommandServerSettings command;  ///< key `daemon.command`
};

}  // namespace cablecue::config
