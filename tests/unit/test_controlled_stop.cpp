// Controlled stop (core/controlled_stop.hpp): the plan's kinematics against numerical
// differentiation, the stopping point kept in the box, the rotation kept within the machine's
// angular acceleration limit and rotational workspace (Table 1, as MachineParameters holds it),
// and closed- and open-loop stops of the rigid-body model from speed: at rest at the plan's end,
// forces within the bounds throughout, no allocation per sample.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>

#include "../support/allocation_counter.hpp"
#include "cablecue/control/controlled_stop.hpp"
#include "cablecue/control/controller_settings.hpp"
#include "cablecue/model/quaternion.hpp"
#include "cablecue/model/rk4.hpp"

namespace cablecue {
namespace {

constexpr double kT = 0.05;
constexpr double kDeg = std::numbers::pi / 180.0;
const Vector3 kBoxMin{-2.0, -2.0, 1.0};
const Vector3 kBoxMax{2.0, 2.0, 4.0};

/// Table 1's limits: the defaults of MachineParameters (docs/machine.md).
const MachineParameters kTable1;
const double kAngularAccelerationMax = kTable1.max_angular_acceleration_deg_s2 * kDeg;  // rad/s²

/// The extremes of a planned stop, sampled every `dt` from its start to past its end: the
/// largest |Δω| / dt, the largest |ω|, and the largest attitude per axis as the rotational
/// workspace bounds it (2 asin |q_i|, degrees).
struct Extremes {
  double angular_acceleration = 0.0;
  double angular_rate = 0.0;
  Vector3 attitude_deg = Vector3::Zero();
};
Extremes plan_extremes(const control::ControlledStopPlan& plan, double dt = 1e-3) {
  Extremes e;
  for (double t = 0.0; t < plan.duration + 2.0 * dt; t += dt) {
    const State x = control::controlled_stop_state(plan, t);
    const State xn = control::controlled_stop_state(plan, t + dt);
    e.angular_acceleration = std::max(e.angular_acceleration,
                                      (xn.segment<3>(idx::kAngularVelocity) -
                                       x.segment<3>(idx::kAngularVelocity))
                                              .norm() /
                                          dt);
    e.angular_rate = std::max(e.angular_rate, x.segment<3>(idx::kAngularVelocity).norm());
    for (int i = 0; i < 3; ++i)
      e.attitude_deg(i) = std::max(
          e.attitude_deg(i), 2.0 * std::asin(std::abs(x(idx::kQuaternion + 1 + i))) / kDeg);
  }
  return e;
}

/// At the neutral position, rolled 38°, rolling outward at `rate` rad/s.
State rolled_state(double rate) {
  State x = neutral_state(Vector3{0.0, 0.0, 2.5});
  x.segment<4>(idx::kQuaternion) = quaternion_from_euler(38.0 * kDeg, 0.0, 0.0);
  x(idx::kAngularVelocity) = rate;
  return x;
}

/// The largest rate at 38° roll from which a stop at the machine's angular acceleration limit
/// ends inside ±40°: ω² / (2 α) = 2°.
const double kLargestStoppableRate = std::sqrt(2.0 * kAngularAccelerationMax * 2.0 * kDeg);

State moving_state() {
  State x = neutral_state(Vector3{0.3, -0.2, 2.4});
  x.segment<4>(idx::kQuaternion) = quaternion_from_euler(0.1, -0.05, 0.02);
  x.segment<3>(idx::kVelocity) = Vector3{0.9, -0.4, 0.2};
  x.segment<3>(idx::kAngularVelocity) = Vector3{0.3, -0.2, 0.05};
  return x;
}

TEST(ControlledStop, PlanRampsBothVelocitiesToZeroInOneDuration) {
  const control::ControlledStopSettings s;
  const State x0 = moving_state();
  const control::ControlledStopPlan plan = control::plan_controlled_stop(x0, s, kBoxMin, kBoxMax);
  const double speed = x0.segment<3>(idx::kVelocity).norm();
  EXPECT_NEAR(plan.duration,
              std::max(speed / s.deceleration,
                       x0.segment<3>(idx::kAngularVelocity).norm() / s.angular_deceleration),
              1e-12);
  const State end = control::controlled_stop_state(plan, plan.duration);
  EXPECT_LT(end.segment<6>(idx::kVelocity).norm(), 1e-12);
  EXPECT_TRUE(end.segment<3>(idx::kPosition)
                  .isApprox(x0.segment<3>(idx::kPosition) +
                                0.5 * plan.duration * x0.segment<3>(idx::kVelocity),
                            1e-12));
  const State later = control::controlled_stop_state(plan, plan.duration + 3.0);
  EXPECT_TRUE(later.isApprox(end, 1e-12));
}

TEST(ControlledStop, PlannedPoseDerivativesAreThePlannedVelocities) {
  const control::ControlledStopPlan plan = control::plan_controlled_stop(
      moving_state(), control::ControlledStopSettings{}, kBoxMin, kBoxMax);
  const double h = 1e-6;
  for (double t : {0.0, 0.1, 0.25, 0.9 * plan.duration}) {
    const State x = control::controlled_stop_state(plan, t);
    const State xp = control::controlled_stop_state(plan, t + h);
    const State xm = control::controlled_stop_state(plan, t - h < 0.0 ? 0.0 : t - h);
    const double span = t - h < 0.0 ? h : 2.0 * h;
    const Vector3 dr = (xp.segment<3>(idx::kPosition) - xm.segment<3>(idx::kPosition)) / span;
    EXPECT_TRUE(dr.isApprox(x.segment<3>(idx::kVelocity), 1e-5)) << t;
    // q̇ = ½ q ⊗ (0, ω): the body rate from the numerical quaternion derivative.
    const Vector4 q = x.segment<4>(idx::kQuaternion);
    const Vector4 dq = (xp.segment<4>(idx::kQuaternion) - xm.segment<4>(idx::kQuaternion)) / span;
    const Vector4 w = 2.0 * quaternion_product(Vector4{q(0), -q(1), -q(2), -q(3)}, dq);
    EXPECT_NEAR(w(0), 0.0, 1e-6) << t;
    EXPECT_TRUE(w.tail<3>().isApprox(x.segment<3>(idx::kAngularVelocity), 1e-5)) << t;
    const Vector3 dv = (xp.segment<3>(idx::kVelocity) - xm.segment<3>(idx::kVelocity)) / span;
    EXPECT_TRUE(dv.isApprox(-plan.start.segment<3>(idx::kVelocity) / plan.duration, 1e-5)) << t;
  }
}

TEST(ControlledStop, StoppingPointStaysInTheBox) {
  control::ControlledStopSettings s;
  State x0 = neutral_state(Vector3{1.7, 0.0, 2.5});
  x0(idx::kVelocity) = 1.5;  // 0.45 m at 2.5 m/s²: past the wall at 2 m
  const control::ControlledStopPlan plan = control::plan_controlled_stop(x0, s, kBoxMin, kBoxMax);
  const State end = control::controlled_stop_state(plan, plan.duration);
  EXPECT_LE(end(idx::kPosition), kBoxMax(0) + 1e-9);
  EXPECT_GT(end(idx::kPosition), 1.9);  // at the wall, not short of it
  // Capped at deceleration_max: from 0.05 m away it overshoots rather than exceed the cap.
  x0(idx::kPosition) = 1.95;
  const control::ControlledStopPlan capped = control::plan_controlled_stop(x0, s, kBoxMin, kBoxMax);
  EXPECT_NEAR(capped.duration, 1.5 / s.deceleration_max, 1e-12);
}

TEST(ControlledStop, SettingsAreValidated) {
  EXPECT_STREQ(control::ControlledStopSettings{}.invalid_reason(), "");
  control::ControlledStopSettings s;
  s.deceleration = 0.0;
  EXPECT_STRNE(s.invalid_reason(), "");
  s = control::ControlledStopSettings{};
  s.deceleration_max = 1.0;  // below deceleration
  EXPECT_STRNE(s.invalid_reason(), "");
  s = control::ControlledStopSettings{};
  s.angular_deceleration = std::nan("");
  EXPECT_STRNE(s.invalid_reason(), "");
}

TEST(ControlledStop, DefaultDecelerationsAreWithinTable1) {
  const control::ControlledStopSettings s;
  EXPECT_LE(s.angular_deceleration, kAngularAccelerationMax);
  EXPECT_LE(s.deceleration, s.deceleration_max);
  EXPECT_LE(s.deceleration_max, kTable1.max_linear_acceleration);
}

TEST(ControlledStop, ANearLimitRollStopsInsideTheWorkspaceWithinTheAccelerationLimit) {
  // Just below the largest rate from which the machine can stop inside, with the default
  // deceleration and with a gentler configured one that would carry the roll past 40°.
  const State x0 = rolled_state(0.95 * kLargestStoppableRate);
  control::ControlledStopSettings gentle;
  gentle.angular_deceleration = 1.0;
  for (const control::ControlledStopSettings& s : {control::ControlledStopSettings{}, gentle}) {
    const control::ControlledStopPlan plan =
        control::plan_controlled_stop(x0, s, kBoxMin, kBoxMax);
    const Extremes e = plan_extremes(plan);
    EXPECT_LE(e.angular_acceleration, kAngularAccelerationMax + 1e-6) << s.angular_deceleration;
    EXPECT_LE(e.angular_rate, x0.segment<3>(idx::kAngularVelocity).norm() + 1e-12);
    EXPECT_LE(e.attitude_deg(0), 40.0 + 1e-9) << s.angular_deceleration;
    const State end = control::controlled_stop_state(plan, plan.duration);
    EXPECT_LT(end.segment<3>(idx::kAngularVelocity).norm(), 1e-12);
  }
}

/// The limits of the shipped controller and machine (Table 1).
control::ControlledStopLimits table1_limits() {
  return control::controlled_stop_limits(control::ControllerSettings{}, kTable1);
}

TEST(ControlledStop, LimitsAreTheControllersBoxesAndTheMachinesAcceleration) {
  control::ControllerSettings c;
  c.position_min = Vector3{-1.0, -1.5, 1.2};
  c.position_max = Vector3{1.0, 1.5, 3.8};
  c.attitude_max_deg = Vector3{30.0, 35.0, 4.0};
  MachineParameters m;
  m.max_angular_acceleration_deg_s2 = 80.0;
  m.max_attitude_deg = Vector3{45.0, 42.0, 6.0};
  control::ControlledStopLimits l = control::controlled_stop_limits(c, m);
  EXPECT_TRUE(l.position_min == c.position_min);
  EXPECT_TRUE(l.position_max == c.position_max);
  EXPECT_TRUE(l.attitude_max.isApprox(c.attitude_max_deg * kDeg, 1e-15));
  EXPECT_NEAR(l.angular_acceleration_max, 80.0 * kDeg, 1e-15);
  // Without the controller's rotational workspace bound: the machine's workspace.
  c.rotational_workspace = false;
  l = control::controlled_stop_limits(c, m);
  EXPECT_TRUE(l.attitude_max.isApprox(m.max_attitude_deg * kDeg, 1e-15));
}

TEST(ControlledStop, FromTheLargestRateTheMachineAllowsNearTheRollLimitItBrakesAtTheLimit) {
  // 100 °/s at 38°: even at 100 °/s² the roll turns 50° more. The plan decelerates at the
  // limit, the shortest stop the machine allows, and says it leaves the workspace.
  const control::ControllerSettings c;
  const State x0 = rolled_state(c.angular_velocity_max_deg_s * kDeg);
  const control::ControlledStopPlan plan =
      control::plan_controlled_stop(x0, control::ControlledStopSettings{}, table1_limits());
  EXPECT_TRUE(plan.outside_rotational_workspace);
  EXPECT_FALSE(plan.outside_position_box);
  EXPECT_NEAR(plan.rotation_duration, x0(idx::kAngularVelocity) / kAngularAccelerationMax, 1e-12);
  const Extremes e = plan_extremes(plan);
  EXPECT_LE(e.angular_acceleration, kAngularAccelerationMax + 1e-6);
  EXPECT_NEAR(e.attitude_deg(0), 38.0 + 50.0, 1e-6);
  // At the largest stoppable rate it just stays in, without raising the flag.
  const control::ControlledStopPlan edge = control::plan_controlled_stop(
      rolled_state(kLargestStoppableRate * (1.0 - 1e-9)), control::ControlledStopSettings{},
      table1_limits());
  EXPECT_FALSE(edge.outside_rotational_workspace);
  EXPECT_LE(plan_extremes(edge).attitude_deg(0), 40.0 + 1e-6);
}

TEST(ControlledStop, AtTheRollBoundMovingOutItBrakesAtTheLimitMovingInItStaysIn) {
  const control::ControlledStopSettings s;
  for (const double roll_deg : {40.0 - 1e-9, 40.0, 40.5}) {
    State x0 = rolled_state(0.2);
    x0.segment<4>(idx::kQuaternion) = quaternion_from_euler(roll_deg * kDeg, 0.0, 0.0);
    const control::ControlledStopPlan out = control::plan_controlled_stop(x0, s, table1_limits());
    EXPECT_TRUE(out.outside_rotational_workspace) << roll_deg;
    EXPECT_NEAR(out.rotation_duration, 0.2 / kAngularAccelerationMax, 1e-12) << roll_deg;
    x0(idx::kAngularVelocity) = -0.2;
    const control::ControlledStopPlan in = control::plan_controlled_stop(x0, s, table1_limits());
    EXPECT_FALSE(in.outside_rotational_workspace) << roll_deg;
    EXPECT_NEAR(in.rotation_duration, 0.2 / s.angular_deceleration, 1e-12) << roll_deg;
    EXPECT_LE(plan_extremes(in).attitude_deg(0), std::max(roll_deg, 40.0) + 1e-6) << roll_deg;
  }
}

TEST(ControlledStop, ARotationNearItsLimitDoesNotWaitForTheTranslation) {
  // 2 m/s takes 0.8 s at the preferred deceleration (0.4 s even at deceleration_max); the roll,
  // 2° from its limit at 15 °/s, has 0.27 s. Each ramps down on its own: both stay inside.
  State x0 = rolled_state(15.0 * kDeg);
  x0(idx::kVelocity + 1) = 2.0;
  const control::ControlledStopSettings s;
  const control::ControlledStopPlan plan = control::plan_controlled_stop(x0, s, table1_limits());
  EXPECT_FALSE(plan.outside_rotational_workspace);
  EXPECT_FALSE(plan.outside_position_box);
  EXPECT_NEAR(plan.translation_duration, 2.0 / s.deceleration, 1e-12);  // not hurried by it
  EXPECT_NEAR(plan.rotation_duration, 2.0 * (2.0 * kDeg) / (15.0 * kDeg), 1e-9);
  EXPECT_EQ(plan.duration, plan.translation_duration);
  const Extremes e = plan_extremes(plan);
  EXPECT_LE(e.attitude_deg(0), 40.0 + 1e-6);
  EXPECT_LE(e.angular_acceleration, kAngularAccelerationMax + 1e-6);
  const State end = control::controlled_stop_state(plan, plan.duration);
  EXPECT_LT(end.segment<6>(idx::kVelocity).norm(), 1e-12);
}

TEST(ControlledStop, AnyStartInsideStaysInsideWithinTheLimitsOrSaysWhy) {
  // Attitudes inside the rotational workspace, rates within the controller's bound, any
  // direction: the sampled plan keeps the angular acceleration limit; it keeps every attitude
  // along the way inside unless it says it cannot, and then it brakes at the limit.
  std::mt19937 rng(17);
  const auto uniform = [&rng](double lo, double hi) {
    return lo + (hi - lo) * static_cast<double>(rng()) / 4294967296.0;
  };
  const control::ControllerSettings c;
  const control::ControlledStopLimits limits = table1_limits();
  const double rate_max = c.angular_velocity_max_deg_s * kDeg;
  int outside = 0;
  for (int n = 0; n < 400; ++n) {
    State x0 = neutral_state(c.neutral_position);
    const Vector3 a = c.attitude_max_deg * kDeg;
    bool inside = false;
    while (!inside) {  // inside as the controller bounds it: |q_i| <= sin(θ_i / 2)
      x0.segment<4>(idx::kQuaternion) = quaternion_from_euler(
          uniform(-a(0), a(0)), uniform(-a(1), a(1)), uniform(-a(2), a(2)));
      inside = (x0.segment<3>(idx::kQuaternion + 1).array().abs() <=
                (0.5 * a).array().sin())
                   .all();
    }
    const double rate_scale = n % 2 == 0 ? 1.0 : 0.2;  // half of them slow
    for (int i = 0; i < 3; ++i)
      x0(idx::kAngularVelocity + i) = rate_scale * uniform(-rate_max, rate_max);
    const control::ControlledStopPlan plan =
        control::plan_controlled_stop(x0, control::ControlledStopSettings{}, limits);
    const Extremes e = plan_extremes(plan, 2e-3);
    EXPECT_LE(e.angular_acceleration, kAngularAccelerationMax + 1e-6) << n;
    if (plan.outside_rotational_workspace) {
      ++outside;
      EXPECT_NEAR(plan.rotation_duration,
                  x0.segment<3>(idx::kAngularVelocity).norm() / kAngularAccelerationMax, 1e-12)
          << n;
    } else {
      for (int i = 0; i < 3; ++i)
        EXPECT_LE(e.attitude_deg(i), c.attitude_max_deg(i) + 1e-6) << n << " axis " << i;
    }
  }
  // Both kinds occur (fast yaw near ±5° cannot stop inside).
  EXPECT_GT(outside, 0);
  EXPECT_LT(outside, 400);
}

/// Runs a stop of the rigid-body model from `x0` (RK4, 1 ms steps, forces held per sample)
/// until `after` s past the plan's end; returns the state then, with the extreme forces and the
/// allocations on the way, and, when asked, the body's extremes sampled at the controller's
/// samples (the angular acceleration as |Δω| / T between them).
State run_stop(const State& x0, bool closed_loop, double after, double* peak_force,
               double* low_force, std::size_t* allocations, Extremes* body = nullptr) {
  const RobotModel model(default_machine());
  const control::ControlledStopSettings s;
  const double u_min = 1000.0, u_max = 9000.0;
  const control::ControlledStopPlan plan = control::plan_controlled_stop(x0, s, kBoxMin, kBoxMax);
  State x = x0;
  Input u = Input::Constant(5000.0);
  *peak_force = 0.0;
  *low_force = 1e9;
  *allocations = 0;
  const int samples = static_cast<int>(std::ceil((plan.duration + after) / kT));
  for (int k = 0; k < samples; ++k) {
    control::ControlledStopCommand cmd;
    {
      testing::AllocationCounter counter;
      cmd = control::controlled_stop_forces(model, s, plan, k * kT, kT, closed_loop ? &x : nullptr,
                                            u, u_min, u_max);
      *allocations += counter.count();
    }
    u = cmd.forces;
    *peak_force = std::max(*peak_force, u.maxCoeff());
    *low_force = std::min(*low_force, u.minCoeff());
    const State before = x;
    for (int i = 0; i < 50; ++i) x = rk4_step(model, x, u, kT / 50);
    if (body != nullptr) {
      const Vector3 dw =
          x.segment<3>(idx::kAngularVelocity) - before.segment<3>(idx::kAngularVelocity);
      body->angular_acceleration = std::max(body->angular_acceleration, dw.norm() / kT);
      body->angular_rate =
          std::max(body->angular_rate, x.segment<3>(idx::kAngularVelocity).norm());
      for (int j = 0; j < 3; ++j)
        body->attitude_deg(j) = std::max(
            body->attitude_deg(j), 2.0 * std::asin(std::abs(x(idx::kQuaternion + 1 + j))) / kDeg);
    }
  }
  return x;
}

TEST(ControlledStop, ClosedLoopBringsTheRigidBodyToRestWithinTheForceBounds) {
  double hi = 0.0, lo = 0.0;
  std::size_t allocations = 0;
  const State x = run_stop(moving_state(), true, 0.5, &hi, &lo, &allocations);
  EXPECT_LT(x.segment<3>(idx::kVelocity).norm(), 0.01);
  EXPECT_LT(x.segment<3>(idx::kAngularVelocity).norm(), 0.01);
  EXPECT_LE(hi, 9000.0);
  EXPECT_GE(lo, 1000.0);
  EXPECT_EQ(allocations, 0u);
}

TEST(ControlledStop, OpenLoopFromTheLastTrustedStateComesNearlyToRest) {
  double hi = 0.0, lo = 0.0;
  std::size_t allocations = 0;
  const State x0 = moving_state();
  const State x = run_stop(x0, false, 0.0, &hi, &lo, &allocations);
  // No feedback: at the end of the ramp (where the drives brake) the ideal model has followed
  // its own plan from 1 m/s and 0.36 rad/s (forces from the plan at mid-sample).
  EXPECT_LT(x.segment<3>(idx::kVelocity).norm(), 0.02);
  EXPECT_LT(x.segment<3>(idx::kAngularVelocity).norm(), 0.02);
  const control::ControlledStopPlan plan =
      control::plan_controlled_stop(x0, control::ControlledStopSettings{}, kBoxMin, kBoxMax);
  const State end = control::controlled_stop_state(plan, plan.duration);
  EXPECT_LT((x.segment<3>(idx::kPosition) - end.segment<3>(idx::kPosition)).norm(), 0.005);
  EXPECT_LE(hi, 9000.0);
  EXPECT_GE(lo, 1000.0);
  EXPECT_EQ(allocations, 0u);
}

TEST(ControlledStop, ClosedLoopNearTheRollLimitStaysInsideWithinTheAccelerationLimit) {
  double hi = 0.0, lo = 0.0;
  std::size_t allocations = 0;
  Extremes body;
  const State x0 = rolled_state(0.95 * kLargestStoppableRate);
  const State x = run_stop(x0, true, 0.5, &hi, &lo, &allocations, &body);
  EXPECT_LT(x.segment<3>(idx::kAngularVelocity).norm(), 0.01);
  // The plan ends at the bound when it must raise its deceleration to stay inside; the body
  // follows it under forces held per sample within a tenth of a degree.
  EXPECT_LE(body.attitude_deg(0), 40.1);
  EXPECT_LE(body.angular_acceleration, kAngularAccelerationMax);
  EXPECT_LE(body.angular_rate, x0.segment<3>(idx::kAngularVelocity).norm() + 1e-3);
  EXPECT_LE(hi, 9000.0);
  EXPECT_GE(lo, 1000.0);
  EXPECT_EQ(allocations, 0u);
}

}  // namespace
}  // namespace cablecue
