// Model, output, rest output, structure matrix, force distribution, RK4 sensitivities and the
// eq. (10) tracking-error accumulator.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include "cablecue/control/tracking_error.hpp"
#include "cablecue/model/force_distribution.hpp"
#include "cablecue/model/quaternion.hpp"
#include "cablecue/model/rk4.hpp"
#include "cablecue/model/robot_model.hpp"

namespace cablecue {
namespace {

class ModelTest : public ::testing::Test {
 protected:
  RobotModel model{default_machine()};
  std::mt19937 rng{12345};

  State random_state() {
    std::uniform_real_distribution<double> d(-1.0, 1.0);
    State x = neutral_state();
    for (int i = 0; i < 3; ++i) x(i) += 0.8 * d(rng);
    x.segment<4>(3) = quaternion_from_euler(0.4 * d(rng), 0.4 * d(rng), 0.1 * d(rng));
    for (int i = 7; i < 13; ++i) x(i) = 2.0 * d(rng);
    return x;
  }
  Input random_input() {
    std::uniform_real_distribution<double> d(1000.0, 9000.0);
    Input u;
    for (int i = 0; i < kNu; ++i) u(i) = d(rng);
    return u;
  }
};

// Relative error ‖A − B‖ / max(1, ‖B‖), entry-wise max.
template <typename A, typename B>
double rel_error(const A& a, const B& b) {
  return (a - b).cwiseAbs().maxCoeff() / std::max(1.0, b.cwiseAbs().maxCoeff());
}

TEST_F(ModelTest, AtRestUprightSpecificForceIsMinusG) {
  const State x = neutral_state();
  const ForceDistribution fd = distribute_forces(
      structure_matrix(model, x), static_wrench(model, x), Input::Constant(5000.0), 1000.0, 9000.0);
  ASSERT_EQ(fd.status, ForceDistributionStatus::kFeasible);
  const Output y = output(model, x, fd.forces);
  EXPECT_NEAR(y(0), 0.0, 1e-9);
  EXPECT_NEAR(y(1), 0.0, 1e-9);
  EXPECT_NEAR(y(2), -9.81, 1e-9);
  const State xdot = state_derivative(model, x, fd.forces);
  EXPECT_LT(xdot.cwiseAbs().maxCoeff(), 1e-9);
}

TEST_F(ModelTest, NeutralForceDistributionIsInsideDesignRange) {
  // docs/machine.md: the distribution nearest to 5 kN lies in [2.8, 6.3] kN (one decimal).
  const State x = neutral_state();
  const ForceDistribution fd =
      distribute_forces(structure_matrix(model, x), static_wrench(model, x),
                        Input::Constant(5000.0), 1000.0, 14000.0);
  ASSERT_EQ(fd.status, ForceDistributionStatus::kFeasible);
  EXPECT_GE(fd.forces.minCoeff(), 2750.0);
  EXPECT_LE(fd.forces.maxCoeff(), 6350.0);
}

TEST_F(ModelTest, ForceDistributionReportsInfeasibleWrench) {
  const State x = neutral_state();
  Vector6 w = static_wrench(model, x);
  w(2) *= 100.0;  // far beyond 8 × 9 kN
  const ForceDistribution fd =
      distribute_forces(structure_matrix(model, x), w, Input::Constant(5000.0), 1000.0, 9000.0);
  EXPECT_EQ(fd.status, ForceDistributionStatus::kInfeasible);
}

TEST_F(ModelTest, ForceDistributionRespectsActiveBounds) {
  // A tight upper bound makes faces active; the result must still produce the wrench.
  const State x = neutral_state();
  const StructureMatrix w = structure_matrix(model, x);
  const Vector6 wrench = static_wrench(model, x);
  const ForceDistribution fd =
      distribute_forces(w, wrench, Input::Constant(9000.0), 1000.0, 9000.0);
  ASSERT_EQ(fd.status, ForceDistributionStatus::kFeasible);
  EXPECT_LT((w * fd.forces - wrench).norm(), 1e-6);
  EXPECT_LE(fd.forces.maxCoeff(), 9000.0 + 1e-9);
  EXPECT_GE(fd.forces.minCoeff(), 1000.0 - 1e-9);
}

TEST_F(ModelTest, StateDerivativeJacobianMatchesFiniteDifferences) {
  for (int trial = 0; trial < 20; ++trial) {
    const State x = random_state();
    const Input u = random_input();
    State f;
    StateMatrix fx;
    InputMatrix fu;
    state_derivative_jacobian(model, x, u, f, fx, fu);
    EXPECT_LT(rel_error(f, state_derivative(model, x, u)), 1e-14);
    StateMatrix fx_num;
    InputMatrix fu_num;
    for (int j = 0; j < kNx; ++j) {
      const double h = 1e-6;
      State xp = x, xm = x;
      xp(j) += h;
      xm(j) -= h;
      fx_num.col(j) = (state_derivative(model, xp, u) - state_derivative(model, xm, u)) / (2 * h);
    }
    for (int j = 0; j < kNu; ++j) {
      const double h = 1e-2;
      Input up = u, um = u;
      up(j) += h;
      um(j) -= h;
      fu_num.col(j) = (state_derivative(model, x, up) - state_derivative(model, x, um)) / (2 * h);
    }
    EXPECT_LT(rel_error(fx, fx_num), 1e-6) << "trial " << trial;
    EXPECT_LT(rel_error(fu, fu_num), 1e-6) << "trial " << trial;
  }
}

TEST_F(ModelTest, OutputJacobianMatchesFiniteDifferences) {
  for (int trial = 0; trial < 20; ++trial) {
    const State x = random_state();
    const Input u = random_input();
    Output y;
    OutputStateMatrix yx;
    OutputInputMatrix yu;
    output_jacobian(model, x, u, y, yx, yu);
    EXPECT_LT(rel_error(y, output(model, x, u)), 1e-14);
    OutputStateMatrix yx_num;
    OutputInputMatrix yu_num;
    for (int j = 0; j < kNx; ++j) {
      const double h = 1e-6;
      State xp = x, xm = x;
      xp(j) += h;
      xm(j) -= h;
      yx_num.col(j) = (output(model, xp, u) - output(model, xm, u)) / (2 * h);
    }
    for (int j = 0; j < kNu; ++j) {
      const double h = 1e-2;
      Input up = u, um = u;
      up(j) += h;
      um(j) -= h;
      yu_num.col(j) = (output(model, x, up) - output(model, x, um)) / (2 * h);
    }
    EXPECT_LT(rel_error(yx, yx_num), 1e-6);
    EXPECT_LT(rel_error(yu, yu_num), 1e-6);
  }
}

TEST_F(ModelTest, Rk4SensitivitiesMatchFiniteDifferences) {
  const double h_step = 0.05;
  for (int trial = 0; trial < 10; ++trial) {
    const State x = random_state();
    const Input u = random_input();
    State xn;
    StateMatrix a;
    InputMatrix b;
    rk4_step(model, x, u, h_step, xn, a, b);
    EXPECT_LT(rel_error(xn, rk4_step(model, x, u, h_step)), 1e-14);
    StateMatrix a_num;
    InputMatrix b_num;
    for (int j = 0; j < kNx; ++j) {
      const double h = 1e-6;
      State xp = x, xm = x;
      xp(j) += h;
      xm(j) -= h;
      a_num.col(j) = (rk4_step(model, xp, u, h_step) - rk4_step(model, xm, u, h_step)) / (2 * h);
    }
    for (int j = 0; j < kNu; ++j) {
      const double h = 1e-2;
      Input up = u, um = u;
      up(j) += h;
      um(j) -= h;
      b_num.col(j) = (rk4_step(model, x, up, h_step) - rk4_step(model, x, um, h_step)) / (2 * h);
    }
    EXPECT_LT(rel_error(a, a_num), 1e-6) << "trial " << trial;
    EXPECT_LT(rel_error(b, b_num), 1e-6) << "trial " << trial;
  }
}

TEST_F(ModelTest, EulerRoundTrip) {
  const Vector4 q = quaternion_from_euler(0.3, -0.2, 0.05);
  EXPECT_NEAR(q.norm(), 1.0, 1e-15);
  const Vector3 e = euler_from_quaternion(q);
  EXPECT_NEAR(e(0), 0.3, 1e-12);
  EXPECT_NEAR(e(1), -0.2, 1e-12);
  EXPECT_NEAR(e(2), 0.05, 1e-12);
  const Matrix3 r = rotation_matrix(q);
  EXPECT_LT((r * r.transpose() - Matrix3::Identity()).norm(), 1e-14);
}

TEST(RestOutput, IsTheMachinesGravityWithNoRotation) {
  MachineParameters machine = default_machine();
  machine.gravity = Vector3(0.0, 0.0, -3.71);
  const RobotModel model(machine);
  EXPECT_EQ(rest_output(model), (Output() << 0.0, 0.0, -3.71, 0.0, 0.0, 0.0).finished());
  // It is what the model outputs at rest, hanging in its static force distribution.
  const State x = neutral_state();
  const ForceDistribution fd = distribute_forces(
      structure_matrix(model, x), static_wrench(model, x), Input::Constant(5000.0), 1000.0, 9000.0);
  ASSERT_EQ(fd.status, ForceDistributionStatus::kFeasible);
  EXPECT_LT((output(model, x, fd.forces) - rest_output(model)).norm(), 1e-9);
}

TEST(TrackingErrorAccumulator, IsTheRmsOfEquationTen) {
  control::TrackingErrorAccumulator acc;
  EXPECT_EQ(acc.result().samples, 0u);
  EXPECT_EQ(acc.result().e_y, 0.0);
  const Vector6 w = (Vector6() << 1, 1, 1, 100, 100, 100).finished();
  const Output ref = Output::Zero();
  // e = (3, 4, 0, 0.1, 0, 0) and e = (0, 0, 0, 0, 0, 0): Σ‖e_f‖² = 25, Σ‖e_ω‖² = 0.01.
  EXPECT_TRUE(acc.add((Output() << 3, 4, 0, 0.1, 0, 0).finished(), ref, w));
  EXPECT_TRUE(acc.add(ref, ref, w));
  Output bad = ref;
  bad(4) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(acc.add(bad, ref, w));  // not counted
  const control::TrackingErrors t = acc.result();
  EXPECT_EQ(t.samples, 2u);
  EXPECT_DOUBLE_EQ(t.e_f, std::sqrt(25.0 / 2.0));
  EXPECT_DOUBLE_EQ(t.e_omega, std::sqrt(0.01 / 2.0));
  EXPECT_DOUBLE_EQ(t.e_y, std::sqrt((25.0 + 100.0 * 0.01) / 2.0));
}

}  // namespace
}  // namespace cablecue
