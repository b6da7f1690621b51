// Built with EIGEN_RUNTIME_NO_MALLOC and assertions enabled, together with the solver's sources
// (tests/unit/CMakeLists.txt): with Eigen::internal::set_is_malloc_allowed(false) any heap
// allocation through Eigen inside solve() aborts the test.
#include <gtest/gtest.h>

#include <limits>
#include <random>

#include "cablecue/qp/qp_solver.hpp"
#include "qp_test_support.hpp"

#ifndef EIGEN_RUNTIME_NO_MALLOC
#error "this test must be compiled with EIGEN_RUNTIME_NO_MALLOC"
#endif

namespace cablecue {
namespace {

qp::QpStatus solve_without_malloc(qp::OcpQpSolver& solver, const qp::OcpQp& qp,
                                  qp::OcpQpSolution& sol) {
  Eigen::internal::set_is_malloc_allowed(false);
  const qp::QpStatus status = solver.solve(qp, sol);
  Eigen::internal::set_is_malloc_allowed(true);
  return status;
}

TEST(QpSolverNoMalloc, EigenAllocatesNothingInSolve) {
  {  // The check is live: an allocation while forbidden would abort; allowed ones pass.
    Eigen::internal::set_is_malloc_allowed(true);
    Eigen::VectorXd v(10);
    EXPECT_EQ(v.size(), 10);
  }
  std::mt19937 rng(5);
  struct Size {
    std::vector<int> nx, nu;
  };
  for (const Size& size : {Size{{13}, {8}}, Size{{qp::kPerceptionNx}, {8}}, Size{{4}, {2}},
                           Size{{3, 5, 2, 4, 3, 2}, {2, 1, 3, 2, 1}}}) {
    testing::RandomQpOptions o;
    o.horizon = static_cast<int>(size.nx.size() == 1 ? 12 : size.nx.size() - 1);
    o.nx = size.nx;
    o.nu = size.nu;
    qp::OcpQp qp = testing::make_random_qp(o, rng);
    qp::OcpQpSolver solver(qp.dims());
    EXPECT_EQ(solver.uses_fixed_size_kernels(),
              size.nx[0] == 13 || size.nx[0] == qp::kPerceptionNx);
    qp::OcpQpSolution sol(qp.dims());
    EXPECT_EQ(solve_without_malloc(solver, qp, sol), qp::QpStatus::kSolved);
    qp::QpSettings capped;
    capped.max_iterations = 1;
    solver.set_settings(capped);
    EXPECT_EQ(solve_without_malloc(solver, qp, sol), qp::QpStatus::kMaxIterations);
    qp.stages[1].Q(0, 0) = std::numeric_limits<double>::quiet_NaN();
    EXPECT_EQ(solve_without_malloc(solver, qp, sol), qp::QpStatus::kNumericalFailure);
    EXPECT_TRUE(sol.all_finite());
  }
}

}  // namespace
}  // namespace cablecue
