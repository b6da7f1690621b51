#pragma once
/// @file
/// The structured optimal-control QP (OCP-QP) solved in the feedback phase (docs/controller.md and
/// docs/interfaces.md):
///
///   min  Σ_{k=0}^{N} ½[x_k;u_k]ᵀ[Q_k S_kᵀ; S_k R_k][x_k;u_k] + q_kᵀx_k + r_kᵀu_k
///   s.t. x_0 = x0 (fixed: initial-value embedding),
///        x_{k+1} = A_k x_k + B_k u_k + b_k,            k = 0 … N−1,
///        lbx_k ≤ x_k[idxbx_k] ≤ ubx_k,  lbu_k ≤ u_k[idxbu_k] ≤ ubu_k.
///
/// Stage N has no input (nu_N = 0). The same conventions as the QP dump of docs/interfaces.md.
/// Dimensions are fixed at set-up (`OcpQpDims`); the data (`OcpQp`) are preallocated from them
/// and overwritten in place each sample. Bounds with |value| ≥ `kInfiniteBound` are absent.
/// Soft state bounds (slacks with L1/L2 penalties, HPIPM's idxs/Zl/zl) have their layout
/// reserved (`ns`, `idxs`, `Zl`, `Zu`, `zl`, `zu`) but are not implemented yet: `ns` must be 0.

#include <string>
#include <vector>

#include <Eigen/Core>

namespace cablecue::qp {

/// A bound value at or beyond this magnitude means "no bound" on that side.
inline constexpr double kInfiniteBound = 1e20;

/// Sizes of an OCP-QP, per stage k = 0 … N (vectors of length N + 1).
struct OcpQpDims {
  int horizon = 0;       ///< N ≥ 1
  std::vector<int> nx;   ///< states per stage
  std::vector<int> nu;   ///< inputs per stage (nu[N] = 0)
  std::vector<int> nbx;  ///< number of bounded state components
  std::vector<int> nbu;  ///< number of bounded inputs
  std::vector<int> ns;   ///< reserved: number of soft state bounds (must be 0 for now)

  /// Equal sizes on every stage: nx, nu (0 at N), nbx (at N: nbx_terminal), nbu (0 at N).
  static OcpQpDims uniform(int horizon, int nx, int nu, int nbx, int nbu, int nbx_terminal);

  /// Empty when the dimensions are consistent, else the reason.
  std::string validate() const;
};

bool operator==(const OcpQpDims& a, const OcpQpDims& b);

/// Data of one stage. Matrices of stage N that do not exist (A, B, b, S, R, r) are 0-sized.
struct OcpQpStage {
  Eigen::MatrixXd A;      ///< nx_{k+1} × nx_k
  Eigen::MatrixXd B;      ///< nx_{k+1} × nu_k
  Eigen::VectorXd b;      ///< nx_{k+1}
  Eigen::MatrixXd Q;      ///< nx_k × nx_k, symmetric (its lower triangle is used)
  Eigen::MatrixXd S;      ///< nu_k × nx_k
  Eigen::MatrixXd R;      ///< nu_k × nu_k, symmetric (its lower triangle is used)
  Eigen::VectorXd q;      ///< nx_k
  Eigen::VectorXd r;      ///< nu_k
  Eigen::VectorXi idxbx;  ///< nbx_k distinct indices into x_k
  Eigen::VectorXd lbx;    ///< nbx_k
  Eigen::VectorXd ubx;    ///< nbx_k
  Eigen::VectorXi idxbu;  ///< nbu_k distinct indices into u_k
  Eigen::VectorXd lbu;    ///< nbu_k
  Eigen::VectorXd ubu;    ///< nbu_k
  // Reserved for soft state bounds (ns_k entries each); unused until slacks are implemented.
  Eigen::VectorXi idxs;    ///< which of the nbx_k state bounds are soft
  Eigen::VectorXd Zl, Zu;  ///< L2 penalties of the lower/upper slacks (diagonal)
  Eigen::VectorXd zl, zu;  ///< L1 penalties of the lower/upper slacks
};

/// An OCP-QP with its memory sized from the dimensions. Fill the stages in place; the sizes of
/// the matrices must not change (the solver checks them and reports invalid input).
class OcpQp {
 public:
  /// Zero matrices and vectors, bound indices 0 … nb−1, bounds ±kInfiniteBound.
  /// Throws std::invalid_argument when the dimensions are inconsistent (set-up only).
  explicit OcpQp(const OcpQpDims& dims);

  const OcpQpDims& dims() const { return dims_; }
  int horizon() const { return dims_.horizon; }

  Eigen::VectorXd x0;              ///< fixed initial state, nx_0
  std::vector<OcpQpStage> stages;  ///< N + 1 stages

  /// Empty when every matrix has the size the dimensions give and the indices are valid
  /// (in range, distinct), else the first problem found. Does not allocate
  /// unless it reports a problem.
  std::string validate() const;

  /// True when the sizes match the dimensions (no index checks, no allocation).
  bool has_consistent_sizes() const;

 private:
  OcpQpDims dims_;
};

}  // namespace cablecue::qp
