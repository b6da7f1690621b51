#pragma once
/// @file
/// Primal-dual interior-point solver for the OCP-QP of `ocp_qp.hpp` (docs/controller.md; the role
/// HPMPC plays in the paper): Mehrotra predictor–corrector, Newton systems by a square-root Riccati
/// recursion (linear in N), x0 eliminated, box bounds on chosen states and inputs.
///
/// Model/data split as in HPIPM: the solver is built once for the dimensions (all memory is
/// allocated there) and `solve()` allocates nothing, throws nothing and prints nothing. When
/// every stage has nx = 13 and nu = 8 (the cable robot), or nx = kPerceptionNx = 28 and nu = 8
/// (the cable robot with the vestibular models of the perceived objective), kernels of
/// compile-time size are used; any other sizes take the generic path.
///
/// Whatever the status, the solution holds finite numbers: non-finite data give
/// kNumericalFailure with the initial point; a failing iteration keeps the last finite iterate.

#include <memory>
#include <vector>

#include <Eigen/Core>

#include "cablecue/qp/ocp_qp.hpp"
#include "cablecue/qp/qp_settings.hpp"

namespace cablecue::qp {

/// States of the perceived objective's QP: the cable robot's 13 and the vestibular models' 15
/// (control/vestibular_model.hpp, kVestibularStates); the second compile-time size.
inline constexpr int kPerceptionNx = 28;

/// Outcome of one solve.
enum class QpStatus {
  kSolved,            ///< all residuals below their tolerances
  kMaxIterations,     ///< iteration cap reached; the solution holds the last iterate
  kInfeasible,        ///< bounds contradict each other or cannot be met under the dynamics
  kNumericalFailure,  ///< non-finite data, a non-convex stage or a breakdown of the iteration
  kInvalidInput,      ///< the QP's sizes or indices do not match the solver's dimensions
};

/// "solved", "max_iter", "infeasible", "numerical_failure", "invalid_input".
const char* to_string(QpStatus status);

/// Final residuals, ∞-norms (complementarity: mean t·λ over the active bound sides).
struct QpResiduals {
  double stationarity = 0.0;     ///< ‖∇ₓᵤ Lagrangian‖∞
  double equality = 0.0;         ///< ‖x_{k+1} − A x − B u − b‖∞
  double inequality = 0.0;       ///< ‖bound residual (with slacks)‖∞
  double complementarity = 0.0;  ///< μ
};

/// Primal-dual solution, sized from the dimensions at construction.
struct OcpQpSolution {
  explicit OcpQpSolution(const OcpQpDims& dims);

  std::vector<Eigen::VectorXd> x;        ///< x_k, k = 0 … N (x_0 = x0)
  std::vector<Eigen::VectorXd> u;        ///< u_k, k = 0 … N (u_N empty)
  std::vector<Eigen::VectorXd> pi;       ///< multipliers of x_{k+1} = A x + B u + b, k < N
  std::vector<Eigen::VectorXd> lam_lbx;  ///< ≥ 0, per stage, nbx_k (stage 0: zero)
  std::vector<Eigen::VectorXd> lam_ubx;
  std::vector<Eigen::VectorXd> lam_lbu;  ///< ≥ 0, per stage, nbu_k
  std::vector<Eigen::VectorXd> lam_ubu;

  QpStatus status = QpStatus::kInvalidInput;
  int iterations = 0;
  QpResiduals residuals;

  /// True when every number above is finite.
  bool all_finite() const;
};

/// Interior-point OCP-QP solver with preallocated workspace.
class OcpQpSolver {
 public:
  /// Sizes all memory. Throws std::invalid_argument for inconsistent dimensions or settings.
  explicit OcpQpSolver(const OcpQpDims& dims, const QpSettings& settings = {});
  ~OcpQpSolver();
  OcpQpSolver(OcpQpSolver&&) noexcept;
  OcpQpSolver& operator=(OcpQpSolver&&) noexcept;
  OcpQpSolver(const OcpQpSolver&) = delete;
  OcpQpSolver& operator=(const OcpQpSolver&) = delete;

  /// Solves qp (whose dimensions must equal the solver's) into solution (built from the same
  /// dimensions). No allocation, no exceptions. Returns solution.status.
  QpStatus solve(const OcpQp& qp, OcpQpSolution& solution) noexcept;

  const OcpQpDims& dims() const;
  const QpSettings& settings() const;
  /// Replaces the settings (checked like at construction; throws std::invalid_argument).
  void set_settings(const QpSettings& settings);

  /// True when compile-time kernels ((13, 8) or (kPerceptionNx, 8)) are in use.
  bool uses_fixed_size_kernels() const;

  /// Floating-point operations of one IPM iteration as implemented (factorization, two
  /// solves, residuals), counted from the dimensions: a work measure that grows with N.
  double flops_per_iteration() const;

  /// Throws std::invalid_argument when the settings are out of range.
  static void check_settings(const QpSettings& settings);

  class Engine;  ///< implementation (per kernel size)

 private:
  std::unique_ptr<Engine> engine_;
};

}  // namespace cablecue::qp
