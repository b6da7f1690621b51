#pragma once
// Test support for the OCP-QP solver: random well-posed QPs and an independent dense solver.

#include <random>
#include <vector>

#include <Eigen/Core>

#include "cablecue/qp/ocp_qp.hpp"

namespace cablecue::testing {

/// The OCP-QP stacked as one dense QP over z = [u_0, x_1, u_1, …, x_N]:
/// min ½zᵀHz + fᵀz  s.t.  E z = e,  lb ≤ z ≤ ub (±kInfiniteBound: no bound).
struct DenseQp {
  Eigen::MatrixXd H, E;
  Eigen::VectorXd f, e, lb, ub;
  std::vector<int> u_offset, x_offset;  ///< where u_k, x_k start in z (x_0: −1)
};

DenseQp make_dense_qp(const qp::OcpQp& qp);

struct DenseSolution {
  bool converged = false;
  bool polished = false;  ///< the exact solution on the IPM's active set was accepted
  int iterations = 0;
  Eigen::VectorXd z;
};

/// Equality-constrained solve (bounds ignored) of the full KKT system by LU.
DenseSolution solve_dense_equality(const DenseQp& d);

/// Plain primal-dual path-following interior point method on the dense KKT system (LU),
/// fixed centring, run to tight tolerances, then polished on its active set (exact KKT solve).
/// Independent of the Riccati solver.
DenseSolution solve_dense_ipm(const DenseQp& d, double tol = 1e-11, int max_iterations = 300);

/// x_k, u_k of a dense solution.
Eigen::VectorXd dense_x(const DenseQp& d, const DenseSolution& s, const qp::OcpQp& qp, int k);
Eigen::VectorXd dense_u(const DenseQp& d, const DenseSolution& s, const qp::OcpQp& qp, int k);

struct RandomQpOptions {
  int horizon = 10;
  std::vector<int> nx;  ///< per stage (N + 1), or one value for all
  std::vector<int> nu;  ///< per stage (N), or one value for all
  bool bounds = true;
  double bound_width = 0.6;  ///< bounds ±width around zero: some become active
  double gradient_scale = 2.0;
};

/// A random strictly convex OCP-QP, feasible by construction: b_k is chosen so that a random
/// trajectory strictly inside the bounds (±width/2) satisfies the dynamics from x0.
qp::OcpQp make_random_qp(const RandomQpOptions& o, std::mt19937& rng);

}  // namespace cablecue::testing
