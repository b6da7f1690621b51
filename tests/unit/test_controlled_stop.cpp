// Controlled stop (core/controlled_stop.hpp): the plan's kinematics against numerical
// differentiation, the stopping point kept in the box, the rotation kept within the machine's
// angular acceleration limit and rotational workspace (Table 1, as MachineParameters holds it),
// and closed- and open-loop stops of the rigid-body model from speed: at rest at the plan's end,
// forces within the bounds throughout, no allocation per sample.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>

#include "../support/allocation_counter.hpp"
#include "cablecue/control/controlled_stop.hpp"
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
