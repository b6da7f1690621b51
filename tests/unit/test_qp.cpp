// Interior-point OCP-QP solver: agreement with an independent dense solver, LQR without
// bounds, robustness (infeasible, iteration caps, NaN, invalid input), no heap allocation in
// solve (operator new counted by tests/support/allocation_counter; Eigen's allocations in
// test_qp_no_malloc.cpp), linear growth in N. The QP dump I/O tests are in test_qp_dump.cpp.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <new>
#include <ostream>
#include <random>
#include <string>

#include "../support/allocation_counter.hpp"
#include "cable_robot_qp.hpp"
#include "cablecue/qp/qp_solver.hpp"
#include "qp_test_support.hpp"

namespace cablecue {
namespace {

using testing::DenseQp;

using AllocationScope = testing::AllocationCounter;
using testing::DenseSolution;

// Largest difference of the primal solutions (x_k, u_k) of the solver and the dense solver.
double primal_difference(const qp::OcpQp& qp, const qp::OcpQpSolution& sol, const DenseQp& d,
                         const DenseSolution& ds) {
  double diff = 0.0;
  for (int k = 0; k <= qp.horizon(); ++k) {
    const auto ks = static_cast<std::size_t>(k);
    diff = std::max(diff, (sol.x[ks] - testing::dense_x(d, ds, qp, k)).lpNorm<Eigen::Infinity>());
    if (k < qp.horizon())
      diff = std::max(diff, (sol.u[ks] - testing::dense_u(d, ds, qp, k)).lpNorm<Eigen::Infinity>());
  }
  return diff;
}

// Number of bound sides within tol of being active in the solution.
int active_bounds(const qp::OcpQp& qp, const qp::OcpQpSolution& sol, bool states,
                  double tol = 1e-6) {
  int count = 0;
  for (int k = 0; k <= qp.horizon(); ++k) {
    const auto ks = static_cast<std::size_t>(k);
    const qp::OcpQpStage& s = qp.stages[ks];
    if (states && k > 0)
      for (Eigen::Index i = 0; i < s.idxbx.size(); ++i) {
        const double v = sol.x[ks](s.idxbx(i));
        count += (v - s.lbx(i) < tol) + (s.ubx(i) - v < tol);
      }
    if (!states && k < qp.horizon())
      for (Eigen::Index i = 0; i < s.idxbu.size(); ++i) {
        const double v = sol.u[ks](s.idxbu(i));
        count += (v - s.lbu(i) < tol) + (s.ubu(i) - v < tol);
      }
  }
  return count;
}

// Tight tolerances for the agreement tests: the barrier solution is O(μ/λ) away from the
// optimum at bounds with small multipliers λ (and O(√μ) at degenerate ones).
qp::QpSettings tight_settings() {
  qp::QpSettings s;
  s.tol_stationarity = s.tol_equality = s.tol_inequality = 1e-10;
  s.tol_complementarity = 1e-12;
  return s;
}

struct RandomCase {
  int horizon;
  std::vector<int> nx, nu;
};

/// "8, 13" for one size on every stage, "3…6" where the stages differ.
std::string sizes_text(const std::vector<int>& sizes, const char* range) {
  const auto [lo, hi] = std::minmax_element(sizes.begin(), sizes.end());
  return *lo == *hi ? std::to_string(*lo) : std::to_string(*lo) + range + std::to_string(*hi);
}

/// Test name, e.g. "N8_nx13_nu8" or "N6_nx3to6_nu1to4" (stage sizes that vary).
std::string case_name(const ::testing::TestParamInfo<RandomCase>& info) {
  const RandomCase& c = info.param;
  return "N" + std::to_string(c.horizon) + "_nx" + sizes_text(c.nx, "to") + "_nu" +
         sizes_text(c.nu, "to");
}

void PrintTo(const RandomCase& c, std::ostream* os) {
  *os << "N = " << c.horizon << ", nx " << sizes_text(c.nx, "…") << ", nu "
      << sizes_text(c.nu, "…");
}

class RandomQpTest : public ::testing::TestWithParam<RandomCase> {};

TEST_P(RandomQpTest, MatchesDenseInteriorPoint) {
  const RandomCase& c = GetParam();
  std::mt19937 rng(1000 + c.horizon * 7 + c.nx[0]);
  int active = 0;
  for (int trial = 0; trial < 3; ++trial) {
    testing::RandomQpOptions o;
    o.horizon = c.horizon;
    o.nx = c.nx;
    o.nu = c.nu;
    const qp::OcpQp qp = testing::make_random_qp(o, rng);
    ASSERT_EQ(qp.validate(), "");
    qp::OcpQpSolver solver(qp.dims(), tight_settings());
    qp::OcpQpSolution sol(qp.dims());
    ASSERT_EQ(solver.solve(qp, sol), qp::QpStatus::kSolved) << "trial " << trial;
    EXPECT_TRUE(sol.all_finite());
    EXPECT_LE(sol.residuals.stationarity, 1e-6);
    EXPECT_LE(sol.residuals.equality, 1e-6);
    EXPECT_LE(sol.residuals.complementarity, 1e-6);
    const DenseQp d = testing::make_dense_qp(qp);
    const DenseSolution ds = testing::solve_dense_ipm(d);
    ASSERT_TRUE(ds.converged);
    EXPECT_TRUE(ds.polished);
    EXPECT_LT(primal_difference(qp, sol, d, ds), 1e-6) << "trial " << trial;
    active += active_bounds(qp, sol, true) + active_bounds(qp, sol, false);
  }
  EXPECT_GT(active, 0);  // the bounds matter
}

INSTANTIATE_TEST_SUITE_P(Sizes, RandomQpTest,
                         ::testing::Values(RandomCase{1, {2}, {1}}, RandomCase{3, {2}, {1}},
                                           RandomCase{10, {4}, {2}}, RandomCase{15, {6}, {3}},
                                           RandomCase{8, {13}, {8}}, RandomCase{6, {28}, {8}},
                                           RandomCase{6, {3, 5, 4, 2, 6, 3, 4}, {2, 1, 3, 2, 4, 1}},
                                           RandomCase{25, {5}, {5}}),
                         case_name);

TEST(QpSolver, WithoutBoundsEqualsOneRiccatiSolve) {
  std::mt19937 rng(7);
  for (const auto& [nx, nu] :
       {std::pair{4, 2}, std::pair{13, 8}, std::pair{7, 9}, std::pair{qp::kPerceptionNx, 8}}) {
    testing::RandomQpOptions o;
    o.horizon = 12;
    o.nx = {nx};
    o.nu = {nu};
    o.bounds = false;
    const qp::OcpQp qp = testing::make_random_qp(o, rng);
    qp::OcpQpSolver solver(qp.dims());
    EXPECT_EQ(solver.uses_fixed_size_kernels(), (nx == 13 || nx == qp::kPerceptionNx) && nu == 8);
    qp::OcpQpSolution sol(qp.dims());
    ASSERT_EQ(solver.solve(qp, sol), qp::QpStatus::kSolved);
    EXPECT_EQ(sol.iterations, 1);  // one Newton step from any start is the LQ solution
    const DenseQp d = testing::make_dense_qp(qp);
    const DenseSolution ds = testing::solve_dense_equality(d);
    const double scale = std::max(1.0, ds.z.lpNorm<Eigen::Infinity>());
    EXPECT_LT(primal_difference(qp, sol, d, ds) / scale, 1e-12) << nx << "x" << nu;
  }
}

TEST(QpSolver, InfiniteBoundsAreAbsent) {
  std::mt19937 rng(8);
  testing::RandomQpOptions o;
  o.horizon = 6;
  o.nx = {3};
  o.nu = {2};
  qp::OcpQp qp = testing::make_random_qp(o, rng);
  for (qp::OcpQpStage& s : qp.stages) {
    s.lbx.setConstant(-std::numeric_limits<double>::infinity());
    s.ubx.setConstant(qp::kInfiniteBound);
    s.lbu.setConstant(-2.0 * qp::kInfiniteBound);
    s.ubu.setConstant(std::numeric_limits<double>::infinity());
  }
  qp::OcpQpSolver solver(qp.dims());
  qp::OcpQpSolution sol(qp.dims());
  ASSERT_EQ(solver.solve(qp, sol), qp::QpStatus::kSolved);
  EXPECT_EQ(sol.iterations, 1);
  const DenseQp d = testing::make_dense_qp(qp);
  EXPECT_LT(primal_difference(qp, sol, d, testing::solve_dense_equality(d)), 1e-12);
}

// The paper's QP with bounds tightened so that force, position and terminal bounds are active.
bench::CableRobotQp tight_cable_robot_qp(int horizon) {
  bench::CableRobotQpOptions o;
  o.horizon = horizon;
  o.controller.position_min = {-0.05, -2.0, 2.45};
  o.controller.position_max = {0.05, 2.0, 2.55};
  o.controller.cable_force_min_kN = 2.0;
  o.controller.cable_force_max_kN = 8.0;
  o.reference_step_fx = 4.0;
  return bench::make_cable_robot_qp(o);
}

TEST(QpSolver, CableRobotQpMatchesDenseWithActiveBounds) {
  const bench::CableRobotQp cr = tight_cable_robot_qp(20);
  const qp::OcpQp& qp = cr.qp;
  qp::OcpQpSolver solver(qp.dims(), tight_settings());
  EXPECT_TRUE(solver.uses_fixed_size_kernels());
  qp::OcpQpSolution sol(qp.dims());
  ASSERT_EQ(solver.solve(qp, sol), qp::QpStatus::kSolved);
  EXPECT_TRUE(sol.all_finite());
  const DenseQp d = testing::make_dense_qp(qp);
  const DenseSolution ds = testing::solve_dense_ipm(d);
  ASSERT_TRUE(ds.converged);
  EXPECT_TRUE(ds.polished);
  EXPECT_LT(primal_difference(qp, sol, d, ds), 1e-6);
  // Active bounds of every kind: forces, positions (k < N) and terminal velocities.
  EXPECT_GT(active_bounds(qp, sol, false), 0);
  int position = 0, terminal = 0;
  for (int k = 1; k <= qp.horizon(); ++k) {
    const qp::OcpQpStage& s = qp.stages[static_cast<std::size_t>(k)];
    for (Eigen::Index i = 0; i < s.idxbx.size(); ++i) {
      const double v = sol.x[static_cast<std::size_t>(k)](s.idxbx(i));
      const bool active = v - s.lbx(i) < 1e-6 || s.ubx(i) - v < 1e-6;
      if (active && s.idxbx(i) < 3) ++position;
      if (active && k == qp.horizon()) ++terminal;
    }
  }
  EXPECT_GT(position, 0);
  EXPECT_GT(terminal, 0);
}

TEST(QpSolver, CableRobotQpAtDefaultBoundsConvergesTightly) {
  for (int n : {10, 40, 100}) {
    bench::CableRobotQpOptions o;
    o.horizon = n;
    const bench::CableRobotQp cr = bench::make_cable_robot_qp(o);
    qp::OcpQpSolver solver(cr.qp.dims());
    qp::OcpQpSolution sol(cr.qp.dims());
    ASSERT_EQ(solver.solve(cr.qp, sol), qp::QpStatus::kSolved) << "N = " << n;
    EXPECT_LE(sol.residuals.stationarity, 1e-6);
    EXPECT_LE(sol.residuals.equality, 1e-6);
    EXPECT_LE(sol.residuals.inequality, 1e-6);
    EXPECT_LE(sol.residuals.complementarity, 1e-6);
    EXPECT_LE(sol.iterations, 25);
  }
}

TEST(QpSolver, ContradictoryBoundsAreInfeasible) {
  std::mt19937 rng(9);
  testing::RandomQpOptions o;
  o.horizon = 5;
  o.nx = {3};
  o.nu = {2};
  qp::OcpQp qp = testing::make_random_qp(o, rng);
  qp::OcpQpStage& s = qp.stages[2];
  ASSERT_GT(s.idxbu.size() + s.idxbx.size(), 0);
  if (s.idxbu.size() > 0)
    s.lbu(0) = s.ubu(0) + 0.1;
  else
    s.lbx(0) = s.ubx(0) + 0.1;
  qp::OcpQpSolver solver(qp.dims());
  qp::OcpQpSolution sol(qp.dims());
  EXPECT_EQ(solver.solve(qp, sol), qp::QpStatus::kInfeasible);
  EXPECT_TRUE(sol.all_finite());
}

// x_{k+1} = x_k + u_k with |u| ≤ 1 cannot reach x_N ≥ 2N from 0.
qp::OcpQp unreachable_qp(int n) {
  qp::OcpQpDims d = qp::OcpQpDims::uniform(n, 1, 1, 0, 1, 1);
  qp::OcpQp qp(d);
  for (int k = 0; k <= n; ++k) {
    qp::OcpQpStage& s = qp.stages[static_cast<std::size_t>(k)];
    s.Q.setConstant(1.0);
    if (k < n) {
      s.A.setConstant(1.0);
      s.B.setConstant(1.0);
      s.R.setConstant(1.0);
      s.lbu.setConstant(-1.0);
      s.ubu.setConstant(1.0);
    }
  }
  qp.stages.back().lbx.setConstant(2.0 * n);
  qp.stages.back().ubx.setConstant(3.0 * n);
  return qp;
}

TEST(QpSolver, BoundsTheDynamicsCannotMeetAreInfeasible) {
  for (int n : {3, 10, 30}) {
    const qp::OcpQp qp = unreachable_qp(n);
    qp::OcpQpSolver solver(qp.dims());
    qp::OcpQpSolution sol(qp.dims());
    EXPECT_EQ(solver.solve(qp, sol), qp::QpStatus::kInfeasible) << "N = " << n;
    EXPECT_TRUE(sol.all_finite());
  }
  // The cable robot at 40 m/s: no cable forces in [1, 9] kN bring it below 5 m/s in one step.
  bench::CableRobotQpOptions o;
  o.horizon = 5;
  o.initial_velocity_offset = {40.0, 0.0, 0.0};
  const bench::CableRobotQp cr = bench::make_cable_robot_qp(o);
  qp::OcpQpSolver solver(cr.qp.dims());
  qp::OcpQpSolution sol(cr.qp.dims());
  EXPECT_EQ(solver.solve(cr.qp, sol), qp::QpStatus::kInfeasible);
  EXPECT_TRUE(sol.all_finite());
}

TEST(QpSolver, StateBoundsOnFixedX0AreChecked) {
  qp::OcpQpDims d = qp::OcpQpDims::uniform(3, 2, 1, 1, 0, 0);
  qp::OcpQp qp(d);
  for (qp::OcpQpStage& s : qp.stages) s.Q.setIdentity();
  for (int k = 0; k < 3; ++k) {
    qp.stages[static_cast<std::size_t>(k)].A.setIdentity();
    qp.stages[static_cast<std::size_t>(k)].B.setOnes();
    qp.stages[static_cast<std::size_t>(k)].R.setIdentity();
  }
  qp.stages[0].lbx << -1.0;
  qp.stages[0].ubx << 1.0;
  qp.x0 << 0.5, 3.0;
  qp::OcpQpSolver solver(qp.dims());
  qp::OcpQpSolution sol(qp.dims());
  EXPECT_EQ(solver.solve(qp, sol), qp::QpStatus::kSolved);
  qp.x0 << 1.5, 3.0;
  EXPECT_EQ(solver.solve(qp, sol), qp::QpStatus::kInfeasible);
  EXPECT_TRUE(sol.all_finite());
}

TEST(QpSolver, IterationCapGivesMaxIterationsWithFiniteIterate) {
  const bench::CableRobotQp cr = tight_cable_robot_qp(30);
  for (int cap : {1, 2, 5}) {
    qp::QpSettings s;
    s.max_iterations = cap;
    qp::OcpQpSolver solver(cr.qp.dims(), s);
    qp::OcpQpSolution sol(cr.qp.dims());
    EXPECT_EQ(solver.solve(cr.qp, sol), qp::QpStatus::kMaxIterations) << "cap " << cap;
    EXPECT_EQ(sol.iterations, cap);
    EXPECT_TRUE(sol.all_finite());
    EXPECT_GT(sol.residuals.complementarity, 0.0);
  }
}

TEST(QpSolver, NonFiniteDataGiveNumericalFailureAndFiniteOutput) {
  const double bad[] = {std::numeric_limits<double>::quiet_NaN(),
                        std::numeric_limits<double>::infinity()};
  for (double v : bad) {
    for (int where = 0; where < 6; ++where) {
      bench::CableRobotQp cr = tight_cable_robot_qp(10);
      qp::OcpQp& qp = cr.qp;
      switch (where) {
        case 0:
          qp.stages[3].A(2, 4) = v;
          break;
        case 1:
          qp.stages[4].Q(5, 1) = v;
          break;
        case 2:
          qp.stages[0].r(3) = v;
          break;
        case 3:
          qp.x0(2) = v;
          break;
        case 4:
          qp.stages[7].b(0) = v;
          break;
        default:
          qp.stages[2].lbu(0) = std::numeric_limits<double>::quiet_NaN();
          break;
      }
      qp::OcpQpSolver solver(qp.dims());
      qp::OcpQpSolution sol(qp.dims());
      EXPECT_EQ(solver.solve(qp, sol), qp::QpStatus::kNumericalFailure) << where;
      EXPECT_TRUE(sol.all_finite()) << where;
    }
  }
}

TEST(QpSolver, NonConvexInputCostIsNumericalFailure) {
  std::mt19937 rng(10);
  testing::RandomQpOptions o;
  o.horizon = 4;
  o.nx = {3};
  o.nu = {2};
  o.bounds = false;
  qp::OcpQp qp = testing::make_random_qp(o, rng);
  qp.stages[1].R = -10.0 * Eigen::MatrixXd::Identity(2, 2);
  qp::OcpQpSolver solver(qp.dims());
  qp::OcpQpSolution sol(qp.dims());
  EXPECT_EQ(solver.solve(qp, sol), qp::QpStatus::kNumericalFailure);
  EXPECT_TRUE(sol.all_finite());
}

TEST(QpSolver, MismatchedSizesAreInvalidInput) {
  const bench::CableRobotQp cr = tight_cable_robot_qp(6);
  qp::OcpQpSolver solver(cr.qp.dims());
  qp::OcpQpSolution sol(cr.qp.dims());
  qp::OcpQp bad = cr.qp;
  bad.stages[2].B.resize(13, 7);
  EXPECT_EQ(solver.solve(bad, sol), qp::QpStatus::kInvalidInput);
  bad = cr.qp;
  bad.stages[3].idxbx(0) = 13;
  EXPECT_EQ(solver.solve(bad, sol), qp::QpStatus::kInvalidInput);
  bad = cr.qp;
  bad.stages[3].idxbu(1) = bad.stages[3].idxbu(0);
  EXPECT_EQ(solver.solve(bad, sol), qp::QpStatus::kInvalidInput);
  qp::OcpQpSolution wrong(bench::cable_robot_dims(7));
  EXPECT_EQ(solver.solve(cr.qp, wrong), qp::QpStatus::kInvalidInput);
  EXPECT_EQ(solver.solve(cr.qp, sol), qp::QpStatus::kSolved);  // unharmed
}

TEST(QpSolver, SetUpRejectsBadDimensionsAndSettings) {
  qp::OcpQpDims d = qp::OcpQpDims::uniform(0, 2, 1, 0, 0, 0);
  EXPECT_THROW(qp::OcpQpSolver{d}, std::invalid_argument);
  d = qp::OcpQpDims::uniform(3, 2, 1, 3, 0, 0);  // nbx > nx
  EXPECT_THROW(qp::OcpQpSolver{d}, std::invalid_argument);
  d = qp::OcpQpDims::uniform(3, 2, 1, 0, 0, 0);
  d.ns[1] = 1;  // soft bounds: layout reserved, not implemented
  EXPECT_THROW(qp::OcpQpSolver{d}, std::invalid_argument);
  qp::QpSettings s;
  s.step_fraction = 1.0;
  EXPECT_THROW((qp::OcpQpSolver{qp::OcpQpDims::uniform(3, 2, 1, 0, 0, 0), s}),
               std::invalid_argument);
  s = {};
  s.tol_stationarity = 0.0;
  EXPECT_THROW(qp::OcpQpSolver::check_settings(s), std::invalid_argument);
}

TEST(QpSolver, StatusNames) {
  EXPECT_STREQ(to_string(qp::QpStatus::kSolved), "solved");
  EXPECT_STREQ(to_string(qp::QpStatus::kMaxIterations), "max_iter");
  EXPECT_STREQ(to_string(qp::QpStatus::kInfeasible), "infeasible");
  EXPECT_STREQ(to_string(qp::QpStatus::kNumericalFailure), "numerical_failure");
  EXPECT_STREQ(to_string(qp::QpStatus::kInvalidInput), "invalid_input");
}

TEST(QpSolver, SolveMakesNoHeapAllocation) {
  {  // The counter sees allocations.
    AllocationScope scope;
    std::vector<double> v(10);
    EXPECT_EQ(scope.count(), 1);
  }
  std::mt19937 rng(11);
  testing::RandomQpOptions o;
  o.horizon = 8;
  o.nx = {5};
  o.nu = {3};
  const qp::OcpQp dynamic_qp = testing::make_random_qp(o, rng);
  bench::CableRobotQp cr = tight_cable_robot_qp(20);
  for (const qp::OcpQp* qp : {static_cast<const qp::OcpQp*>(&cr.qp), &dynamic_qp}) {
    qp::QpSettings capped;
    capped.max_iterations = 2;
    for (const qp::QpSettings& s : {qp::QpSettings{}, capped}) {
      qp::OcpQpSolver solver(qp->dims(), s);
      qp::OcpQpSolution sol(qp->dims());
      AllocationScope scope;
      const qp::QpStatus status = solver.solve(*qp, sol);
      EXPECT_EQ(scope.count(), 0) << to_string(status);
      EXPECT_TRUE(status == qp::QpStatus::kSolved || status == qp::QpStatus::kMaxIterations);
    }
  }
  // Failure paths allocate nothing either: infeasible, non-finite, invalid.
  qp::OcpQpSolver solver(cr.qp.dims());
  qp::OcpQpSolution sol(cr.qp.dims());
  cr.qp.stages[3].lbu(0) = cr.qp.stages[3].ubu(0) + 1.0;
  {
    AllocationScope scope;
    EXPECT_EQ(solver.solve(cr.qp, sol), qp::QpStatus::kInfeasible);
    EXPECT_EQ(scope.count(), 0);
  }
  cr.qp.stages[3].Q(0, 0) = std::numeric_limits<double>::quiet_NaN();
  {
    AllocationScope scope;
    EXPECT_EQ(solver.solve(cr.qp, sol), qp::QpStatus::kNumericalFailure);
    EXPECT_EQ(scope.count(), 0);
  }
  cr.qp.stages[3].idxbu(0) = 99;
  {
    AllocationScope scope;
    EXPECT_EQ(solver.solve(cr.qp, sol), qp::QpStatus::kInvalidInput);
    EXPECT_EQ(scope.count(), 0);
  }
}

// Work per solve grows linearly in N: flops per iteration proportional to N, iteration counts
// bounded independently of N (wall time is measured in bench_qp, not asserted here).
TEST(QpSolver, WorkGrowsLinearlyInHorizon) {
  const int horizons[] = {10, 20, 40, 60, 100, 200};
  double flops_per_stage_min = 1e300, flops_per_stage_max = 0.0;
  int it_min = 1000, it_max = 0;
  for (int n : horizons) {
    bench::CableRobotQpOptions o;
    o.horizon = n;
    const bench::CableRobotQp cr = bench::make_cable_robot_qp(o);
    qp::OcpQpSolver solver(cr.qp.dims());
    qp::OcpQpSolution sol(cr.qp.dims());
    ASSERT_EQ(solver.solve(cr.qp, sol), qp::QpStatus::kSolved) << "N = " << n;
    const double per_stage = solver.flops_per_iteration() / n;
    flops_per_stage_min = std::min(flops_per_stage_min, per_stage);
    flops_per_stage_max = std::max(flops_per_stage_max, per_stage);
    it_min = std::min(it_min, sol.iterations);
    it_max = std::max(it_max, sol.iterations);
  }
  EXPECT_LT(flops_per_stage_max / flops_per_stage_min, 1.15);
  EXPECT_LE(it_max, 2.5 * it_min);
}

}  // namespace
}  // namespace cablecue
