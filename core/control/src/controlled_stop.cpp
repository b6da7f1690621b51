#include "cablecue/control/controlled_stop.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include "cablecue/model/quaternion.hpp"

namespace cablecue::control {
namespace {

constexpr double kRadPerDeg = std::numbers::pi / 180.0;
constexpr double kUnbounded = std::numeric_limits<double>::infinity();

bool positive(double v) {
  return std::isfinite(v) && v > 0.0;
}

/// Fraction of the initial speed still left at t, and the distance factor ∫ of it.
double ramp(double t, double duration) {
  return duration > 0.0 ? std::clamp(1.0 - t / duration, 0.0, 1.0) : 0.0;
}
double ramp_integral(double t, double duration) {
  const double s = std::clamp(t, 0.0, duration);
  return duration > 0.0 ? s - s * s / (2.0 * duration) : 0.0;
}

Vector4 axis_angle(const Vector3& w, double angle_per_rate) {
  const double n = w.norm();
  if (n < 1e-12) return Vector4{1.0, 0.0, 0.0, 0.0};
  const double half = 0.5 * n * angle_per_rate;
  Vector4 q;
  q(0) = std::cos(half);
  q.tail<3>() = std::sin(half) * w / n;
  return q;
}

/// How far (rad) the attitude q0 may turn about the body axis n before a component of the
/// quaternion's vector part leaves its bound sin(θ_i / 2) (θ_i = attitude_max(i)); a component
/// already outside may not grow. Along q(s) = q0 ⊗ (cos(s/2), sin(s/2) n) component i is
/// a cos u + b sin u with u = s/2, so its magnitude is C |cos(u ∓ ψ)|, C = hypot(a, b),
/// ψ = atan2(|b|, |a|): growing from the start (a b ≥ 0) it reaches a level L at u = ψ − β,
/// shrinking first (a b < 0) at u = π − ψ − β, β = acos(L / C).
double workspace_turn(const Vector4& q0, const Vector3& n, const Vector3& attitude_max) {
  const Vector4 p = quaternion_product(q0, Vector4{0.0, n(0), n(1), n(2)});
  double half = std::numbers::pi;  // no component reaches its bound: no limit
  for (int i = 0; i < 3; ++i) {
    const double a = q0(1 + i), b = p(1 + i);
    const double level = std::max(std::sin(0.5 * attitude_max(i)), std::abs(a));
    const double c = std::hypot(a, b);
    if (c <= level) continue;  // never reaches the level
    const double psi = std::atan2(std::abs(b), std::abs(a));
    const double beta = std::acos(level / c);
    const double exit = a * b >= 0.0 ? psi - beta : std::numbers::pi - psi - beta;
    half = std::min(half, std::max(exit, 0.0));
  }
  return 2.0 * half;
}

}  // namespace

const char* ControlledStopSettings::invalid_reason() const {
  if (!positive(deceleration)) return "deceleration must be > 0";
  if (!positive(deceleration_max) || deceleration_max < deceleration)
    return "deceleration_max must be >= deceleration";
  if (!positive(angular_deceleration)) return "angular_deceleration must be > 0";
  if (!positive(duration_min)) return "duration_min must be > 0";
  if (!positive(position_bandwidth) || !positive(attitude_bandwidth))
    return "bandwidths must be > 0";
  return "";
}

ControlledStopLimits controlled_stop_limits(const ControllerSettings& controller,
                                            const MachineParameters& machine) {
  ControlledStopLimits limits;
  limits.position_min = controller.position_min;
  limits.position_max = controller.position_max;
  limits.attitude_max = (controller.rotational_workspace ? controller.attitude_max_deg
                                                         : machine.max_attitude_deg) *
                        kRadPerDeg;
  limits.angular_acceleration_max = machine.max_angular_acceleration_deg_s2 * kRadPerDeg;
  return limits;
}

ControlledStopPlan plan_controlled_stop(const State& x0, const ControlledStopSettings& settings,
                                        const ControlledStopLimits& limits) {
  ControlledStopPlan plan;
  plan.start = x0;
  plan.start.segment<4>(idx::kQuaternion).normalize();
  const Vector3 r = x0.segment<3>(idx::kPosition);
  const Vector3 v = x0.segment<3>(idx::kVelocity);
  const double speed = v.norm();
  const double omega = x0.segment<3>(idx::kAngularVelocity).norm();
  // Durations the limits allow at the shortest, and those the workspace allows at the longest.
  const double translation_min = speed / settings.deceleration_max;
  const double rotation_min = omega / limits.angular_acceleration_max;
  // Stopping point r + v T / 2: each moving axis needs T <= 2 room_i / |v_i|.
  double translation_max = kUnbounded;
  for (int i = 0; i < 3; ++i) {
    if (std::abs(v(i)) < 1e-9) continue;
    const double room = v(i) > 0.0 ? limits.position_max(i) - r(i) : r(i) - limits.position_min(i);
    translation_max = std::min(translation_max, 2.0 * room / std::abs(v(i)));
  }
  // The rotation turns |ω0| T / 2 about ω0's body axis: T <= 2 · (the angle it may turn) / |ω0|.
  const double rotation_max =
      omega > 1e-12 ? 2.0 * workspace_turn(plan.start.segment<4>(idx::kQuaternion),
                                           x0.segment<3>(idx::kAngularVelocity) / omega,
                                           limits.attitude_max) /
                          omega
                    : kUnbounded;
  // One duration at the preferred decelerations; where the workspace needs it, the
  // translation's or the rotation's ramp alone is shortened, never below what the limits allow.
  const double preferred = std::max(
      {speed / settings.deceleration, omega / settings.angular_deceleration, settings.duration_min});
  plan.translation_duration =
      speed > 0.0 ? std::max(std::min(preferred, translation_max), translation_min) : 0.0;
  plan.rotation_duration =
      omega > 0.0 ? std::max(std::min(preferred, rotation_max), rotation_min) : 0.0;
  plan.duration =
      std::max({plan.translation_duration, plan.rotation_duration, settings.duration_min});
  plan.outside_position_box = plan.translation_duration > translation_max * (1.0 + 1e-12);
  plan.outside_rotational_workspace = plan.rotation_duration > rotation_max * (1.0 + 1e-12);
  return plan;
}

ControlledStopPlan plan_controlled_stop(const State& x0, const ControlledStopSettings& settings,
                                        const Vector3& position_min, const Vector3& position_max) {
  const MachineParameters table1;
  ControlledStopLimits limits;
  limits.position_min = position_min;
  limits.position_max = position_max;
  limits.attitude_max = table1.max_attitude_deg * kRadPerDeg;
  limits.angular_acceleration_max = table1.max_angular_acceleration_deg_s2 * kRadPerDeg;
  return plan_controlled_stop(x0, settings, limits);
}

State controlled_stop_state(const ControlledStopPlan& plan, double t) {
  const State& x0 = plan.start;
  State x = x0;
  x.segment<3>(idx::kPosition) +=
      ramp_integral(t, plan.translation_duration) * x0.segment<3>(idx::kVelocity);
  x.segment<3>(idx::kVelocity) = ramp(t, plan.translation_duration) * x0.segment<3>(idx::kVelocity);
  const Vector3 w0 = x0.segment<3>(idx::kAngularVelocity);
  x.segment<4>(idx::kQuaternion) =
      quaternion_product(x0.segment<4>(idx::kQuaternion),
                         axis_angle(w0, ramp_integral(t, plan.rotation_duration)));
  x.segment<3>(idx::kAngularVelocity) = ramp(t, plan.rotation_duration) * w0;
  return x;
}

ControlledStopCommand controlled_stop_forces(const RobotModel& model,
                                             const ControlledStopSettings& settings,
                                             const ControlledStopPlan& plan, double t, double dt,
                                             const State* measured, const Input& u_ref,
                                             double u_min, double u_max) {
  ControlledStopCommand cmd;
  cmd.planned = controlled_stop_state(plan, t);
  cmd.planned_next = controlled_stop_state(plan, t + dt);
  // The mean acceleration over the sample: forces are held for dt, and the ramp may end inside it.
  const double h = dt > 0.0 ? dt : 1.0;
  Vector3 a_cmd =
      (cmd.planned_next.segment<3>(idx::kVelocity) - cmd.planned.segment<3>(idx::kVelocity)) / h;
  Vector3 alpha_cmd = (cmd.planned_next.segment<3>(idx::kAngularVelocity) -
                       cmd.planned.segment<3>(idx::kAngularVelocity)) /
                      h;
  // Open loop: the plan at mid-sample, where the held forces act on average.
  const State x_mid = controlled_stop_state(plan, t + 0.5 * dt);
  const State& x = measured != nullptr ? *measured : x_mid;
  const Vector3 w = x.segment<3>(idx::kAngularVelocity);
  if (measured != nullptr) {
    const double wc = settings.position_bandwidth;
    a_cmd += wc * wc * (cmd.planned.segment<3>(idx::kPosition) - x.segment<3>(idx::kPosition)) +
             2.0 * wc * (cmd.planned.segment<3>(idx::kVelocity) - x.segment<3>(idx::kVelocity));
    const Vector4 q = x.segment<4>(idx::kQuaternion).normalized();
    const Vector4 q_conj{q(0), -q(1), -q(2), -q(3)};
    Vector4 q_err = quaternion_product(q_conj, cmd.planned.segment<4>(idx::kQuaternion));
    if (q_err(0) < 0.0) q_err = -q_err;
    const double wa = settings.attitude_bandwidth;
    alpha_cmd += wa * wa * 2.0 * q_err.tail<3>() +
                 2.0 * wa * (cmd.planned.segment<3>(idx::kAngularVelocity) - w);
  }
  Vector6 wrench;
  wrench.head<3>() = model.mass * (a_cmd - model.gravity);
  wrench.tail<3>() = model.inertia * alpha_cmd + w.cross(model.inertia * w);
  Vector6 wrench_static;
  wrench_static.head<3>() = -model.mass * model.gravity;
  wrench_static.tail<3>() = w.cross(model.inertia * w);
  // The held forces act on average at mid-sample: the measured pose moved on as the plan moves.
  State x_eval = x_mid;
  if (measured != nullptr) {
    x_eval = x;
    x_eval.segment<3>(idx::kPosition) +=
        x_mid.segment<3>(idx::kPosition) - cmd.planned.segment<3>(idx::kPosition);
    const Vector4 qp = cmd.planned.segment<4>(idx::kQuaternion);
    x_eval.segment<4>(idx::kQuaternion) = quaternion_product(
        x.segment<4>(idx::kQuaternion),
        quaternion_product(Vector4{qp(0), -qp(1), -qp(2), -qp(3)},
                           x_mid.segment<4>(idx::kQuaternion)));
  }
  const WrenchDistribution wd = distribute_wrench(structure_matrix(model, x_eval), wrench,
                                                  wrench_static, u_ref, u_min, u_max);
  cmd.forces = wd.forces;
  cmd.status = wd.status;
  cmd.wrench_scale = wd.wrench_scale;
  return cmd;
}

}  // namespace cablecue::control
