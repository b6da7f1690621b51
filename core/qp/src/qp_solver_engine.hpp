#pragma once
// Internal: the interior-point engine, templated on the stage sizes (NX, NU) — compile-time
// constants for the cable robot, Eigen::Dynamic for the generic path. Instantiated in
// qp_solver_fixed.cpp and qp_solver_dynamic.cpp.
//
// Layout. Stage k keeps w_k = [u_k; x_k; pad] (np_k entries, pads zero) in one flat vector; the
// Hessian H_k = [R S; Sᵀ Q] and the factor W_k are np × np, [B A]ᵀ is stored as BAt (np × nx⁺)
// and [B A] as BA (nx⁺ padded × np). x_0 is eliminated: stage 0 carries only u_0 (its x part is
// identically zero; S x0 and A x0 are folded into r_0 and b_0). On the fixed path the terminal
// stage keeps nu = NU dummy inputs that are never factorized, so all stages have one type.
//
// Newton step. Bounds are eliminated with their slacks t and multipliers λ, which adds
// D = λ_l/t_l + λ_u/t_u to the Hessian diagonal. The resulting equality-constrained LQ problem
// is factorized by the square-root Riccati recursion
//   Mt = [B A]ᵀ L_{k+1},  W_k = chol(H_k + D_k + Mt Mtᵀ) = [Lu 0; Lxu L_k],  P_k = L_k L_kᵀ,
// once per iteration, and solved twice (Mehrotra predictor and corrector).

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "cablecue/qp/qp_solver.hpp"
#include "qp_solver_kernels.hpp"

namespace cablecue::qp {

/// Abstract engine behind OcpQpSolver (one per kernel size).
class OcpQpSolver::Engine {
 public:
  Engine(const OcpQpDims& d, const QpSettings& s) : dims(d), settings(s) {}
  virtual ~Engine() = default;
  Engine(const Engine&) = delete;
  Engine& operator=(const Engine&) = delete;
  virtual QpStatus solve(const OcpQp& qp, OcpQpSolution& sol) noexcept = 0;
  virtual bool fixed_size() const = 0;
  virtual double flops_per_iteration() const = 0;

  OcpQpDims dims;
  QpSettings settings;
};

namespace detail {

/// Per-stage matrices and vectors of the engine.
template <int NX, int NU>
struct StageData {
  using Z = StageSizes<NX, NU>;
  Eigen::Matrix<double, Z::kNp, Z::kNp> H;    ///< [R S; Sᵀ Q], symmetric, zero pads
  Eigen::Matrix<double, Z::kNp, Z::kNp> W;    ///< Riccati factor (lower)
  Eigen::Matrix<double, Z::kNp, NX> BAt;      ///< [Bᵀ; Aᵀ] (row nv: residual, transiently)
  Eigen::Matrix<double, Z::kNxp, Z::kNp> BA;  ///< [B A], zero pads
  Eigen::Matrix<double, Z::kNp, NX> Mt;       ///< BAt L_{k+1}
  Eigen::Matrix<double, Z::kNp, 1> g;         ///< [r; q]
  Eigen::Matrix<double, Z::kNp, 1> mtv;       ///< [B A]ᵀ P_{k+1} c_k
  Eigen::Matrix<double, Z::kNp, 1> lp;        ///< backward solve: [l_k; p_k]
  Eigen::Matrix<double, Z::kNp, 1> tmp;       ///< scratch
  Eigen::Matrix<double, NX, 1> b;             ///< b_k (stage 0: A x0 + b)
  Eigen::Matrix<double, NX, 1> c;             ///< dynamics residual
  Eigen::Matrix<double, NX, 1> pi, dpi;       ///< multipliers of x_{k+1} and their step
  Eigen::Matrix<double, NX, 1> v;             ///< L_{k+1}ᵀ c_k
  Eigen::Matrix<double, Z::kNxp, 1> vp;       ///< scratch, nx⁺ padded
  Eigen::Matrix<double, Z::kNp, 1> inv_diag;  ///< 1 / diagonal of the factor
  // Fixed path only: feedback gains (the stage-to-stage recursions become matrix-vector products).
  Eigen::Matrix<double, NU, NX> K;        ///< −R̃⁻¹ S̃
  Eigen::Matrix<double, Z::kNxp, NU> KT;  ///< Kᵀ, rows padded
  int nu = 0, nx = 0, nx1 = 0, nv = 0, np = 0, offset = 0;
  int bound_begin = 0, bound_end = 0;  ///< range in the flat bound arrays
};

/// Flat arrays over all bounds (lower and upper side of each bounded component). An absent side
/// has has_* = 0, t = 1 and λ = 0 throughout.
struct BoundData {
  std::vector<int> pos;                 ///< index into the flat w
  Eigen::ArrayXd lb, ub, has_l, has_u;  ///< has_*: 1 when that side is finite
  Eigen::ArrayXd t_l, t_u, lam_l, lam_u, r_l, r_u, inv_t_l, inv_t_u, inv_lam_l, inv_lam_u;
  Eigen::ArrayXd dt_l, dt_u, dlam_l, dlam_u, z, rc_l, rc_u;
  Eigen::ArrayXd diag;  ///< barrier term λ_l/t_l + λ_u/t_u on the Hessian diagonal
  void resize(Eigen::Index m);
};

/// Residuals of the current iterate.
struct IterateResiduals {
  QpResiduals r;
  double dual_only = 0.0;  ///< ‖Cᵀπ − Eᵀλ_l + Eᵀλ_u‖∞ (for the infeasibility certificate)
  double gap = 0.0;        ///< −πᵀd − λ_lᵀlb + λ_uᵀub
  double dual_norm = 0.0;  ///< max(‖π‖∞, ‖λ‖∞)
  bool finite = true;
};

template <int NX, int NU>
class RiccatiIpm final : public OcpQpSolver::Engine {
 public:
  using Z = StageSizes<NX, NU>;
  using Stage = StageData<NX, NU>;

  RiccatiIpm(const OcpQpDims& d, const QpSettings& s);
  QpStatus solve(const OcpQp& qp, OcpQpSolution& sol) noexcept override;
  bool fixed_size() const override { return Z::kFixed; }
  double flops_per_iteration() const override;

 private:
  enum class Load { kOk, kInvalid, kNonFinite, kInfeasible };
  Load load(const OcpQp& qp);
  void initialize();
  void compute_residuals(IterateResiduals& res);
  bool factorize();
  void solve_newton();  // direction for the complementarity targets bd_.rc_l, bd_.rc_u
  void bound_directions();
  double max_step() const;  ///< largest step keeping t, λ ≥ 0 (may exceed 1)
  bool solution_fits(const OcpQpSolution& sol) const;
  void write_solution(const OcpQp& qp, OcpQpSolution& sol, QpStatus status, int iterations,
                      const QpResiduals& res);

  auto seg(Eigen::VectorXd& v, const Stage& s) const {
    return v.segment(s.offset, Eigen::fix<Z::kNp>(s.np));
  }
  auto seg(const Eigen::VectorXd& v, const Stage& s) const {
    return v.segment(s.offset, Eigen::fix<Z::kNp>(s.np));
  }
  auto xseg(Eigen::VectorXd& v, const Stage& s) const {
    return v.segment(s.offset + s.nu, Eigen::fix<NX>(s.nx));
  }
  auto useg(Eigen::VectorXd& v, const Stage& s) const {
    return v.segment(s.offset, Eigen::fix<NU>(s.nu));
  }
  /// L_{k} = the state block of W_k.
  auto lower_factor(Stage& s) const {
    return s.W.block(s.nu, s.nu, Eigen::fix<NX>(s.nx), Eigen::fix<NX>(s.nx));
  }
  int horizon() const { return dims.horizon; }
  /// dst[j] = v[pos[j]] over the bounds.
  void gather(const Eigen::VectorXd& v, Eigen::ArrayXd& dst) const {
    for (Eigen::Index j = 0; j < m_; ++j) dst(j) = v[bd_.pos[static_cast<std::size_t>(j)]];
  }

  std::vector<Stage> st_;
  BoundData bd_;
  Eigen::Index m_ = 0;                       // number of bounded components
  double n_active_ = 0.0;                    // number of finite bound sides
  Eigen::VectorXd w_, dw_, res_, gt_, hdw_;  // flat over stages
};

}  // namespace detail
}  // namespace cablecue::qp
