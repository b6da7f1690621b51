#pragma once
/// @file
/// Controlled stop: brings a moving platform to rest along its own motion before the brakes
/// close, without the MPC. From the state x0 at the start, the translational and angular
/// velocities ramp down linearly to zero over one duration T (straight line in position, a
/// fixed body axis in attitude), so the platform decelerates uniformly and every cable's speed
/// falls with it; then the drives brake a platform at rest instead of one at speed.
///
/// A tracking law turns the plan into cable forces: the plan's acceleration, PD feedback on
/// the measured state when there is a trusted one (open loop on the plan otherwise, e.g. after
/// an encoder or load-cell fault), inverse dynamics, and the force distribution within the
/// cable-force bounds (a scaled-back dynamic wrench when the full one has none).
///
/// T = max(|v0| / a, |ω0| / α, T_min), with a raised (up to `deceleration_max`) where the
/// straight-line stopping point v0 |v0| / (2a) would leave the position box. Free functions on
/// fixed-size types: no allocation, no exceptions.

#include "cablecue/model/force_distribution.hpp"
#include "cablecue/model/robot_model.hpp"
#include "cablecue/model/types.hpp"

namespace cablecue::control {

struct ControlledStopSettings {
  double deceleration = 2.5;          ///< a, m/s², of the translation
  double deceleration_max = 5.0;      ///< m/s², to stop inside the position box
  double angular_deceleration = 3.0;  ///< α, rad/s²
  double duration_min = 0.1;          ///< T_min, s
  double position_bandwidth = 4.0;    ///< critically damped position loop, rad/s
  double attitude_bandwidth = 6.0;    ///< critically damped attitude loop, rad/s

  /// Empty when valid, else what is wrong (for the configuration loader's message).
  const char* invalid_reason() const;
};

/// A planned stop: the start state and the ramp's duration.
struct ControlledStopPlan {
  State start = State::Zero();
  double duration = 0.0;  ///< T, s
};

/// Plans the stop from `x0`; `position_min/max` is the box the stopping point must stay in.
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
