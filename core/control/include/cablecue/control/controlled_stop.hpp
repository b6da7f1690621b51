#pragma once
/// @file
/// Controlled stop: brings a moving platform to rest along its own motion before the brakes
/// close, without the MPC. From the state x0 at the start, the translational velocity ramps down
/// linearly to zero over a duration T_t (straight line in position) and the angular velocity over
/// T_r (a fixed body axis in attitude), so the platform decelerates uniformly and every cable's
/// speed falls with it; then the drives brake a platform at rest instead of one at speed.
///
/// A tracking law turns the plan into cable forces: the plan's acceleration, PD feedback on
/// the measured state when there is a trusted one (open loop on the plan otherwise, e.g. after
/// an encoder or load-cell fault), inverse dynamics at the pose of mid-sample (where forces held
/// over the sample act on average), and the force distribution within the cable-force bounds (a
/// scaled-back dynamic wrench when the full one has none).
///
/// The plan keeps to the machine: its angular deceleration |ω0| / T_r never exceeds the
/// machine's angular acceleration limit, its linear deceleration |v0| / T_t never
/// `deceleration_max`, and its rates only fall from those at the start. Within those limits it
/// stays inside the workspace: the stopping point inside the position box, and every attitude
/// along the way inside the rotational workspace (the controller's bound |q_i| ≤ sin(θ_i / 2) on
/// the quaternion's vector part). Both ramps take T = max(|v0| / a, |ω0| / α, T_min) unless the
/// workspace needs one of them shorter; that one alone is shortened (its deceleration raised
/// towards its limit). When even the limit is not enough, that ramp decelerates at the limit (the
/// shortest stop the machine allows) and the plan says so. Free functions on fixed-size types:
/// no allocation, no exceptions.

#include "cablecue/control/controller_settings.hpp"
#include "cablecue/model/force_distribution.hpp"
#include "cablecue/model/machine.hpp"
#include "cablecue/model/robot_model.hpp"
#include "cablecue/model/types.hpp"

namespace cablecue::control {

/// How the stop prefers to decelerate (key `daemon.safety.controlled_stop`). The loader keeps
/// `deceleration_max` within the machine's linear and `angular_deceleration` within its angular
/// acceleration limit.
struct ControlledStopSettings {
  double deceleration = 2.5;          ///< a, m/s², of the translation
  double deceleration_max = 5.0;      ///< m/s², raised up to this to stop inside the position box
  double angular_deceleration = 1.5;  ///< α, rad/s²; raised up to the machine's limit
                                      ///< to stop inside the rotational workspace
  double duration_min = 0.1;          ///< T_min, s
  double position_bandwidth = 4.0;    ///< critically damped position loop, rad/s
  double attitude_bandwidth = 6.0;    ///< critically damped attitude loop, rad/s

  /// Empty when valid, else what is wrong (for the configuration loader's message).
  const char* invalid_reason() const;
};

/// The limits a stop keeps to, each from where it lives (controlled_stop_limits).
struct ControlledStopLimits {
  Vector3 position_min = Vector3::Zero();  ///< m, the box the stopping point stays in
  Vector3 position_max = Vector3::Zero();
  Vector3 attitude_max = Vector3::Zero();  ///< rad, roll, pitch, yaw: |q_i| ≤ sin(θ_i / 2)
  double angular_acceleration_max = 0.0;   ///< rad/s², of |ω̇|
};

/// The controller's position box; the controller's rotational workspace when its bound is on,
/// the machine's otherwise; the machine's angular acceleration limit.
ControlledStopLimits controlled_stop_limits(const ControllerSettings& controller,
                                            const MachineParameters& machine);

/// A planned stop: the start state and the ramps' durations.
struct ControlledStopPlan {
  State start = State::Zero();
  double translation_duration = 0.0;  ///< T_t, s (0 without translation)
  double rotation_duration = 0.0;     ///< T_r, s (0 without rotation)
  double duration = 0.0;              ///< max(T_t, T_r, T_min), s: at rest from then on
  /// The stopping point is outside the position box: even `deceleration_max` (or the start,
  /// already outside) does not keep it in. The translation decelerates at `deceleration_max`.
  bool outside_position_box = false;
  /// The rotation leaves the rotational workspace (or, started outside it, turns further out):
  /// even the machine's angular acceleration limit is not enough. It decelerates at the limit.
  bool outside_rotational_workspace = false;
};

/// Plans the stop from `x0` within `limits`.
ControlledStopPlan plan_controlled_stop(const State& x0, const ControlledStopSettings& settings,
                                        const ControlledStopLimits& limits);

/// Plans the stop from `x0` in the box `position_min/max`, with the rotational workspace and the
/// angular acceleration limit of MachineParameters' defaults (Table 1): for offline studies and
/// tests that vary only the box. The daemon passes the configured machine's limits.
ControlledStopPlan plan_controlled_stop(const State& x0, const ControlledStopSettings& settings,
                                        const Vector3& position_min, const Vector3& position_max);

/// The planned state at time t ≥ 0 after the start (at rest at the end point for t ≥ T).
State controlled_stop_state(const ControlledStopPlan& plan, double t);

/// Forces for one sample of the stop.
struct ControlledStopCommand {
  Input forces = Input::Zero();
  WrenchDistributionStatus status = WrenchDistributionStatus::kSaturated;
  double wrench_scale = 0.0;
  State planned = State::Zero();       ///< the plan at t
  State planned_next = State::Zero();  ///< the plan at t + dt (the drives' feed-forward)
};

/// Cable forces at time t of `plan`. `measured` is the trusted state estimate, or nullptr for
/// open loop on the plan (evaluated at mid-sample, t + dt/2, where the held forces act on
/// average). `u_ref` is the preferred distribution (e.g. the last forces), the
/// bounds those of the controller.
ControlledStopCommand controlled_stop_forces(const RobotModel& model,
                                             const ControlledStopSettings& settings,
                                             const ControlledStopPlan& plan, double t, double dt,
                                             const State* measured, const Input& u_ref,
                                             double u_min, double u_max);

}  // namespace cablecue::control
