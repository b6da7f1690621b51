#include "cablecue/control/controlled_stop.hpp"

#include <algorithm>
#include <cmath>

#include "cablecue/model/quaternion.hpp"

namespace cablecue::control {
namespace {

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

ControlledStopPlan plan_controlled_stop(const State& x0, const ControlledStopSettings& settings,
                                        const Vector3& position_min, const Vector3& position_max) {
  ControlledStopPlan plan;
  plan.start = x0;
  plan.start.segment<4>(idx::kQuaternion).normalize();
  const Vector3 r = x0.segment<3>(idx::kPosition);
  const Vector3 v = x0.segment<3>(idx::kVelocity);
  const double speed = v.norm();
  // Stopping point r + v |v| / (2a): each axis needs a >= |v_i| |v| / (2 d_i).
  double a = settings.deceleration;
  for (int i = 0; i < 3; ++i) {
    if (std::abs(v(i)) < 1e-9) continue;
    const double room = v(i) > 0.0 ? position_max(i) - r(i) : r(i) - position_min(i);
    const double needed =
        room > 1e-3 ? std::abs(v(i)) * speed / (2.0 * room) : settings.deceleration_max;
    a = std::max(a, std::min(needed, settings.deceleration_max));
  }
  const double omega = x0.segment<3>(idx::kAngularVelocity).norm();
  plan.duration =
      std::max({speed / a, omega / settings.angular_deceleration, settings.duration_min});
  return plan;
}

State controlled_stop_state(const ControlledStopPlan& plan, double t) {
  const State& x0 = plan.start;
  const double left = ramp(t, plan.duration);
  const double travelled = ramp_integral(t, plan.duration);
  State x = x0;
  x.segment<3>(idx::kPosition) += travelled * x0.segment<3>(idx::kVelocity);
  x.segment<3>(idx::kVelocity) = left * x0.segment<3>(idx::kVelocity);
  const Vector3 w0 = x0.segment<3>(idx::kAngularVelocity);
  x.segment<4>(idx::kQuaternion) =
      quaternion_product(x0.segment<4>(idx::kQuaternion), axis_angle(w0, travelled));
  x.segment<3>(idx::kAngularVelocity) = left * w0;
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
  const WrenchDistribution wd =
      distribute_wrench(structure_matrix(model, x), wrench, wrench_static, u_ref, u_min, u_max);
  cmd.forces = wd.forces;
  cmd.status = wd.status;
  cmd.wrench_scale = wd.wrench_scale;
  return cmd;
}

}  // namespace cablecue::control
