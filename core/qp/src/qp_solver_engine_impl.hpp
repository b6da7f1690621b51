#pragma once
// Internal: definitions of the templated interior-point engine (see qp_solver_engine.hpp).

#include "qp_solver_engine.hpp"
#include "qp_solver_fixed_kernels.hpp"

namespace cablecue::qp::detail {

inline void BoundData::resize(Eigen::Index m) {
  pos.assign(static_cast<std::size_t>(m), 0);
  for (auto* v : {&lb,     &ub,     &has_l,   &has_u,   &t_l,       &t_u,       &lam_l, &lam_u,
                  &r_l,    &r_u,    &inv_t_l, &inv_t_u, &inv_lam_l, &inv_lam_u, &dt_l,  &dt_u,
                  &dlam_l, &dlam_u, &z,       &rc_l,    &rc_u,      &diag})
    *v = Eigen::ArrayXd::Zero(m);
}

template <int NX, int NU>
RiccatiIpm<NX, NU>::RiccatiIpm(const OcpQpDims& d, const QpSettings& s) : Engine(d, s) {
  const int n = d.horizon;
  st_.resize(static_cast<std::size_t>(n + 1));
  int offset = 0;
  std::size_t m = 0;
  for (int k = 0; k <= n; ++k) {
    const auto ks = static_cast<std::size_t>(k);
    Stage& S = st_[ks];
    S.nx = d.nx[ks];
    S.nu = Z::kFixed ? NU : d.nu[ks];  // fixed path: dummy inputs at N keep one stage type
    S.nx1 = k < n ? d.nx[ks + 1] : 0;
    S.nv = S.nu + S.nx;
    S.np = round_up_to_pad(S.nv + 1);
    S.offset = offset;
    offset += S.np;
    if constexpr (!Z::kFixed) {
      S.H.resize(S.np, S.np);
      S.W.resize(S.np, S.np);
      S.BAt.resize(S.np, S.nx1);
      S.BA.resize(round_up_to_pad(S.nx1), S.np);
      S.Mt.resize(S.np, S.nx1);
      for (auto* v : {&S.g, &S.mtv, &S.lp, &S.tmp, &S.inv_diag}) v->resize(S.np);
      for (auto* v : {&S.b, &S.c, &S.pi, &S.dpi, &S.v}) v->resize(S.nx1);
      S.vp.resize(round_up_to_pad(S.nx1));
    }
    S.H.setZero();
    S.W.setZero();
    S.BAt.setZero();
    S.BA.setZero();
    S.Mt.setZero();
    for (auto* v : {&S.g, &S.mtv, &S.lp, &S.tmp, &S.inv_diag}) v->setZero();
    for (auto* v : {&S.b, &S.c, &S.pi, &S.dpi, &S.v}) v->setZero();
    S.vp.setZero();
    S.K.setZero();
    S.KT.setZero();
    S.bound_begin = static_cast<int>(m);
    m += static_cast<std::size_t>(d.nbu[ks] + (k > 0 ? d.nbx[ks] : 0));
    S.bound_end = static_cast<int>(m);
  }
  m_ = static_cast<Eigen::Index>(m);
  bd_.resize(m_);
  for (auto* v : {&w_, &dw_, &res_, &gt_, &hdw_}) *v = Eigen::VectorXd::Zero(offset);
}

/// True when idx holds distinct indices in [0, range) (no allocation).
inline bool indices_valid(const Eigen::VectorXi& idx, int range) {
  for (Eigen::Index i = 0; i < idx.size(); ++i) {
    if (idx(i) < 0 || idx(i) >= range) return false;
    for (Eigen::Index j = 0; j < i; ++j)
      if (idx(j) == idx(i)) return false;
  }
  return true;
}

template <int NX, int NU>
typename RiccatiIpm<NX, NU>::Load RiccatiIpm<NX, NU>::load(const OcpQp& qp) {
  if (!(qp.dims() == dims) || !qp.has_consistent_sizes()) return Load::kInvalid;
  const int n = horizon();
  for (int k = 0; k <= n; ++k) {
    const OcpQpStage& q = qp.stages[static_cast<std::size_t>(k)];
    if (!indices_valid(q.idxbx, dims.nx[static_cast<std::size_t>(k)]) ||
        !indices_valid(q.idxbu, dims.nu[static_cast<std::size_t>(k)]))
      return Load::kInvalid;
  }
  bool finite = qp.x0.allFinite();
  bool infeasible = false;
  for (int k = 0; k <= n; ++k) {
    const OcpQpStage& q = qp.stages[static_cast<std::size_t>(k)];
    Stage& S = st_[static_cast<std::size_t>(k)];
    const auto nu = Eigen::fix<NU>(S.nu);
    const auto nx = Eigen::fix<NX>(S.nx);
    const auto nx1 = Eigen::fix<NX>(S.nx1);
    finite = finite && q.Q.allFinite() && q.q.allFinite() && q.R.allFinite() && q.S.allFinite() &&
             q.r.allFinite() && q.A.allFinite() && q.B.allFinite() && q.b.allFinite();
    if (k < n) {
      S.H.block(0, 0, nu, nu) = q.R.template selfadjointView<Eigen::Lower>();
      S.BAt.block(0, 0, nu, nx1) = q.B.transpose();
      S.BA.block(0, 0, nx1, nu) = q.B;
      S.b = q.b;
    }
    if (k == 0) {
      // x0 eliminated: S x0 → r_0, A x0 → b_0; the state part of stage 0 stays zero.
      S.g.head(nu).noalias() = q.S * qp.x0;
      S.g.head(nu) += q.r;
      S.b.noalias() += q.A * qp.x0;
    } else {
      S.H.block(S.nu, S.nu, nx, nx) = q.Q.template selfadjointView<Eigen::Lower>();
      S.g.segment(S.nu, nx) = q.q;
      if (k < n) {
        S.H.block(S.nu, 0, nx, nu) = q.S.transpose();
        S.H.block(0, S.nu, nu, nx) = q.S;
        S.g.head(nu) = q.r;
        S.BAt.block(S.nu, 0, nx, nx1) = q.A.transpose();
        S.BA.block(0, S.nu, nx1, nx) = q.A;
      }
    }
    // Bounds: inputs first, then states (stage 0's states are fixed: checked against x0).
    Eigen::Index j = S.bound_begin;
    auto add_bound = [&](int pos, double lb, double ub) {
      if (std::isnan(lb) || std::isnan(ub)) finite = false;
      bd_.pos[static_cast<std::size_t>(j)] = pos;
      const bool hl = lb > -kInfiniteBound, hu = ub < kInfiniteBound;
      bd_.has_l(j) = hl ? 1.0 : 0.0;
      bd_.has_u(j) = hu ? 1.0 : 0.0;
      bd_.lb(j) = hl ? lb : 0.0;
      bd_.ub(j) = hu ? ub : 0.0;
      if (hl && hu && lb > ub) infeasible = true;
      ++j;
    };
    if (k < n)
      for (Eigen::Index i = 0; i < q.idxbu.size(); ++i)
        add_bound(S.offset + q.idxbu(i), q.lbu(i), q.ubu(i));
    if (k > 0) {
      for (Eigen::Index i = 0; i < q.idxbx.size(); ++i)
        add_bound(S.offset + S.nu + q.idxbx(i), q.lbx(i), q.ubx(i));
    } else {
      for (Eigen::Index i = 0; i < q.idxbx.size(); ++i) {
        const double v = qp.x0(q.idxbx(i)), lb = q.lbx(i), ub = q.ubx(i);
        if (std::isnan(lb) || std::isnan(ub)) finite = false;
        if (v < lb - settings.tol_inequality || v > ub + settings.tol_inequality) infeasible = true;
      }
    }
  }
  n_active_ = bd_.has_l.sum() + bd_.has_u.sum();
  if (!finite) return Load::kNonFinite;
  return infeasible ? Load::kInfeasible : Load::kOk;
}

template <int NX, int NU>
void RiccatiIpm<NX, NU>::initialize() {
  w_.setZero();
  for (Stage& S : st_) S.pi.setZero();
  const double mu0 = settings.initial_barrier;
  const double t_min = settings.initial_slack_min;
  gather(w_, bd_.z);
  bd_.t_l = bd_.has_l * (bd_.z - bd_.lb).max(t_min) + (1.0 - bd_.has_l);
  bd_.t_u = bd_.has_u * (bd_.ub - bd_.z).max(t_min) + (1.0 - bd_.has_u);
  bd_.lam_l = bd_.has_l * mu0 / bd_.t_l;
  bd_.lam_u = bd_.has_u * mu0 / bd_.t_u;
}

template <int NX, int NU>
void RiccatiIpm<NX, NU>::compute_residuals(IterateResiduals& out) {
  const int n = horizon();
  double eq = 0.0, gap = 0.0, dual_norm = 0.0;
  // Dual part Cᵀπ first (for the infeasibility certificate), then bounds, then H w + g.
  for (int k = 0; k <= n; ++k) {
    Stage& S = st_[static_cast<std::size_t>(k)];
    auto r = seg(res_, S);
    if (k < n) {
      Stage& S1 = st_[static_cast<std::size_t>(k + 1)];
      if constexpr (Z::kFixed) {
        fixed::gemv<Z::kNp, 0, Z::kNp / fixed::kPs, NX, false>(S.BAt.data(), S.pi.data(), r.data());
        fixed::gemv<Z::kNxp, 0, Z::kNxp / fixed::kPs, Z::kNv, false>(
            S.BA.data(), w_.data() + S.offset, S.vp.data());
        S.c = S.vp.template head<NX>();
      } else {
        r.noalias() = S.BAt * S.pi;
        S.c.noalias() = S.BA.topRows(S.nx1) * seg(w_, S);
      }
      S.c += S.b;
      S.c -= xseg(w_, S1);
      eq = std::max(eq, S.c.cwiseAbs().maxCoeff());
      gap -= S.pi.dot(S.b);
      dual_norm = std::max(dual_norm, S.pi.cwiseAbs().maxCoeff());
    } else {
      r.setZero();
    }
    if (k > 0) xseg(res_, S) -= st_[static_cast<std::size_t>(k - 1)].pi;
  }
  for (Eigen::Index j = 0; j < m_; ++j)
    res_[bd_.pos[static_cast<std::size_t>(j)]] += bd_.lam_u(j) - bd_.lam_l(j);
  out.dual_only = res_.cwiseAbs().maxCoeff();
  gather(w_, bd_.z);
  bd_.r_l = bd_.has_l * (bd_.z - bd_.lb - bd_.t_l);
  bd_.r_u = bd_.has_u * (bd_.ub - bd_.z - bd_.t_u);
  const double ineq = m_ > 0 ? std::max(bd_.r_l.abs().maxCoeff(), bd_.r_u.abs().maxCoeff()) : 0.0;
  const double comp = (bd_.t_l * bd_.lam_l).sum() + (bd_.t_u * bd_.lam_u).sum();
  gap += (bd_.lam_u * bd_.ub).sum() - (bd_.lam_l * bd_.lb).sum();
  if (m_ > 0) dual_norm = std::max({dual_norm, bd_.lam_l.maxCoeff(), bd_.lam_u.maxCoeff()});
  for (int k = 0; k <= n; ++k) {
    Stage& S = st_[static_cast<std::size_t>(k)];
    if constexpr (Z::kFixed)
      fixed::gemv<Z::kNp, 0, Z::kNp / fixed::kPs, Z::kNv, true>(S.H.data(), w_.data() + S.offset,
                                                                res_.data() + S.offset);
    else
      seg(res_, S).noalias() += S.H * seg(w_, S);
    seg(res_, S) += S.g;
  }
  out.r.stationarity = res_.cwiseAbs().maxCoeff();
  out.r.equality = eq;
  out.r.inequality = ineq;
  out.r.complementarity = n_active_ > 0.0 ? comp / n_active_ : 0.0;
  out.gap = gap;
  out.dual_norm = dual_norm;
  out.finite = std::isfinite(out.r.stationarity + out.r.equality + out.r.inequality +
                             out.r.complementarity + gap);
}

template <int NX, int NU>
bool RiccatiIpm<NX, NU>::factorize() {
  const int n = horizon();
  bd_.inv_t_l = 1.0 / bd_.t_l;
  bd_.inv_t_u = 1.0 / bd_.t_u;
  bd_.inv_lam_l = bd_.has_l / (bd_.lam_l + (1.0 - bd_.has_l));
  bd_.inv_lam_u = bd_.has_u / (bd_.lam_u + (1.0 - bd_.has_u));
  bd_.diag = bd_.lam_l * bd_.inv_t_l + bd_.lam_u * bd_.inv_t_u;
  for (int k = n; k >= 0; --k) {
    Stage& S = st_[static_cast<std::size_t>(k)];
    const int begin = k == n ? S.nu : 0;   // the fixed path's dummy inputs at N stay out
    const int end = k == 0 ? S.nu : S.nv;  // stage 0 has no state (x0 eliminated)
    if (k < n) {
      Stage& S1 = st_[static_cast<std::size_t>(k + 1)];
      // Row nv of BAt carries c_kᵀ so that row nv of Mt is (L_{k+1}ᵀ c_k)ᵀ.
      S.BAt.row(S.nv).head(Eigen::fix<NX>(S.nx1)) = S.c.transpose();
      if constexpr (Z::kFixed) {
        constexpr int np = Z::kNp;
        fixed::trmm_lower<np, np, NX>(S.BAt.data(), S1.W.data() + S1.nu * (np + 1), S.Mt.data());
        S.v = S.Mt.row(S.nv).template head<NX>().transpose();
        fixed::gemv<np, 0, np / fixed::kPs, NX, false>(S.Mt.data(), S.v.data(), S.mtv.data());
        fixed::add_outer<np, NX>(S.H.data(), S.Mt.data(), S.W.data(), begin, end);
      } else {
        multiply_lower_right<NX>(S.BAt, lower_factor(S1), S.Mt, S.nx1);
        S.v = S.Mt.row(S.nv).head(S.nx1).transpose();
        S.mtv.noalias() = S.Mt * S.v;
        S.W = S.H;
        add_outer_lower<NX>(S.Mt, S.W, S.nx1, begin, end);
      }
      S.BAt.row(S.nv).setZero();
    } else {
      S.W = S.H;
    }
    for (int j = S.bound_begin; j < S.bound_end; ++j) {
      const int i = bd_.pos[static_cast<std::size_t>(j)] - S.offset;
      S.W(i, i) += bd_.diag(j);
    }
    if constexpr (Z::kFixed) {
      if (!fixed::cholesky<Z::kNp>(S.W.data(), S.inv_diag.data(), begin, end, S.nu,
                                   settings.pivot_tolerance))
        return false;
      if (k < n)
        fixed::feedback_gains<Z::kNp, NU, NX, Z::kNxp>(S.W.data(), S.inv_diag.data(), S.K.data(),
                                                       S.KT.data());
    } else {
      if (!cholesky_lower(S.W, begin, end, S.nu, settings.pivot_tolerance)) return false;
    }
  }
  return true;
}

template <int NX, int NU>
void RiccatiIpm<NX, NU>::solve_newton() {
  const int n = horizon();
  gt_ = res_;
  bd_.z = bd_.has_l * (bd_.rc_l + bd_.lam_l * bd_.r_l) * bd_.inv_t_l -
          bd_.has_u * (bd_.rc_u + bd_.lam_u * bd_.r_u) * bd_.inv_t_u;
  for (Eigen::Index j = 0; j < m_; ++j) gt_[bd_.pos[static_cast<std::size_t>(j)]] += bd_.z(j);
  // Backward: [l_k; p_k] with R̃ = Lu Luᵀ, l = Lu⁻¹ r̃, p_k = q̃ − Lxu l.
  {
    Stage& S = st_[static_cast<std::size_t>(n)];
    S.lp = seg(gt_, S);
    S.lp.head(Eigen::fix<NU>(S.nu)).setZero();
  }
  for (int k = n - 1; k >= 0; --k) {
    Stage& S = st_[static_cast<std::size_t>(k)];
    const Stage& S1 = st_[static_cast<std::size_t>(k + 1)];
    const auto nu = Eigen::fix<NU>(S.nu);
    S.lp = seg(gt_, S) + S.mtv;
    if constexpr (Z::kFixed) {
      // Fixed path: lp = [k; p_k] with p_k = q̃ + Kᵀ r̃ (the stage-to-stage chain) and the
      // feedforward k = −Lu⁻ᵀ Lu⁻¹ r̃, whose triangular solves are off that chain.
      constexpr int np = Z::kNp, P = np / fixed::kPs;
      fixed::gemv<np, 0, P, NX, true>(S.BAt.data(), S1.lp.data() + NU, S.lp.data());
      if (k > 0) {
        fixed::gemv<Z::kNxp, 0, Z::kNxp / fixed::kPs, NU, false>(S.KT.data(), S.lp.data(),
                                                                 S.vp.data());
        S.lp.template segment<NX>(NU) += S.vp.template head<NX>();
      }
      fixed::solve_lower<np, NU>(S.W.data(), S.inv_diag.data(), S.lp.data());
      fixed::solve_lower_transpose<np, NU>(S.W.data(), S.inv_diag.data(), S.lp.data());
      S.lp.template head<NU>() = -S.lp.template head<NU>();
    } else {
      S.lp.noalias() += S.BAt * S1.lp.segment(S1.nu, S1.nx);
      solve_lower<NU>(S.W, S.lp.head(nu), S.nu);
      if (k > 0)
        S.lp.segment(S.nu, S.nx).noalias() -= S.W.block(S.nu, 0, S.nx, S.nu) * S.lp.head(nu);
    }
  }
  // Forward: du = −Lu⁻ᵀ(l + Lxuᵀ dx), dx⁺ = A dx + B du + c.
  for (int k = 0; k < n; ++k) {
    Stage& S = st_[static_cast<std::size_t>(k)];
    Stage& S1 = st_[static_cast<std::size_t>(k + 1)];
    const auto nu = Eigen::fix<NU>(S.nu);
    auto t = S.tmp.head(nu);
    t = S.lp.head(nu);
    if constexpr (Z::kFixed) {
      // du = k + K dx
      if (k > 0)
        fixed::gemv<NU, 0, NU / fixed::kPs, NX, true>(S.K.data(), dw_.data() + S.offset + NU,
                                                      t.data());
      useg(dw_, S) = t;
      fixed::gemv<Z::kNxp, 0, Z::kNxp / fixed::kPs, Z::kNv, false>(
          S.BA.data(), dw_.data() + S.offset, S.vp.data());
      xseg(dw_, S1) = S.vp.template head<NX>() + S.c;
    } else {
      if (k > 0) t.noalias() += S.W.block(S.nu, 0, S.nx, S.nu).transpose() * xseg(dw_, S);
      solve_lower_transpose<NU>(S.W, t, S.nu);
      useg(dw_, S) = -t;
      xseg(dw_, S1).noalias() = S.BA.topRows(S.nx1) * seg(dw_, S);
      xseg(dw_, S1) += S.c;
    }
  }
  // Multiplier steps from the stationarity of x_k: dπ_{k−1} = [H̃ dw + g̃ + BAt dπ_k]_x.
  for (Eigen::Index j = 0; j < m_; ++j) {
    const int i = bd_.pos[static_cast<std::size_t>(j)];
    hdw_[i] = bd_.diag(j) * dw_[i];
  }
  for (int k = n; k >= 1; --k) {
    Stage& S = st_[static_cast<std::size_t>(k)];
    if constexpr (Z::kFixed) {
      constexpr int np = Z::kNp, P = np / fixed::kPs, P0 = NU / fixed::kPs;
      fixed::gemv<np, P0, P, Z::kNv, false>(S.H.data(), dw_.data() + S.offset, S.tmp.data());
      S.tmp.template tail<np - NU>() +=
          gt_.segment<np - NU>(S.offset + NU) + hdw_.segment<np - NU>(S.offset + NU);
      if (k < n) fixed::gemv<np, P0, P, NX, true>(S.BAt.data(), S.dpi.data(), S.tmp.data());
      st_[static_cast<std::size_t>(k - 1)].dpi = S.tmp.template segment<NX>(NU);
    } else {
      const Eigen::Index rows = S.np - S.nu;
      auto t = S.tmp.segment(S.nu, rows);
      t.noalias() = S.H.middleRows(S.nu, rows) * seg(dw_, S);
      t += seg(gt_, S).segment(S.nu, rows) + seg(hdw_, S).segment(S.nu, rows);
      if (k < n) t.noalias() += S.BAt.middleRows(S.nu, rows) * S.dpi;
      st_[static_cast<std::size_t>(k - 1)].dpi = S.tmp.segment(S.nu, S.nx);
    }
  }
}

template <int NX, int NU>
void RiccatiIpm<NX, NU>::bound_directions() {
  gather(dw_, bd_.z);
  bd_.dt_l = bd_.has_l * (bd_.z + bd_.r_l);
  bd_.dt_u = bd_.has_u * (bd_.r_u - bd_.z);
  bd_.dlam_l = -bd_.has_l * (bd_.rc_l + bd_.lam_l * bd_.dt_l) * bd_.inv_t_l;
  bd_.dlam_u = -bd_.has_u * (bd_.rc_u + bd_.lam_u * bd_.dt_u) * bd_.inv_t_u;
}

template <int NX, int NU>
double RiccatiIpm<NX, NU>::max_step() const {
  // 1 / α_max = max(−dv / v) over t and λ, by multiplication with the inverses (absent sides
  // have dv = 0). Unlimited (max double) when nothing decreases.
  if (m_ == 0) return std::numeric_limits<double>::max();
  const double r = std::max(
      {(-bd_.dt_l * bd_.inv_t_l).maxCoeff(), (-bd_.dt_u * bd_.inv_t_u).maxCoeff(),
       (-bd_.dlam_l * bd_.inv_lam_l).maxCoeff(), (-bd_.dlam_u * bd_.inv_lam_u).maxCoeff()});
  return r > 0.0 ? 1.0 / r : std::numeric_limits<double>::max();
}

template <int NX, int NU>
QpStatus RiccatiIpm<NX, NU>::solve(const OcpQp& qp, OcpQpSolution& sol) noexcept {
  if (!solution_fits(sol)) {
    sol.status = QpStatus::kInvalidInput;
    return sol.status;
  }
  const Load loaded = load(qp);
  if (loaded == Load::kInvalid) {
    sol.status = QpStatus::kInvalidInput;
    sol.iterations = 0;
    sol.residuals = {};
    return sol.status;
  }
  initialize();
  IterateResiduals res;
  if (loaded != Load::kOk) {
    const QpStatus status =
        loaded == Load::kNonFinite ? QpStatus::kNumericalFailure : QpStatus::kInfeasible;
    write_solution(qp, sol, status, 0, res.r);
    return sol.status;
  }
  const QpSettings& cfg = settings;
  const int n = horizon();
  int it = 0;
  QpStatus status = QpStatus::kMaxIterations;
  for (;;) {
    compute_residuals(res);
    if (!res.finite) {
      status = QpStatus::kNumericalFailure;
      break;
    }
    const double mu = res.r.complementarity;
    if (res.r.stationarity <= cfg.tol_stationarity && res.r.equality <= cfg.tol_equality &&
        res.r.inequality <= cfg.tol_inequality && mu <= cfg.tol_complementarity) {
      status = QpStatus::kSolved;
      break;
    }
    if (res.dual_norm > cfg.infeasibility_min_multiplier &&
        res.dual_only <= cfg.tol_infeasibility * res.dual_norm &&
        res.gap < -cfg.tol_infeasibility_gap * res.dual_norm) {
      status = QpStatus::kInfeasible;
      break;
    }
    if (it >= cfg.max_iterations) {
      status = QpStatus::kMaxIterations;
      break;
    }
    if (!factorize()) {
      status = QpStatus::kNumericalFailure;
      break;
    }
    // Predictor (affine scaling): complementarity target 0.
    bd_.rc_l = bd_.t_l * bd_.lam_l;
    bd_.rc_u = bd_.t_u * bd_.lam_u;
    solve_newton();
    bound_directions();
    if (n_active_ > 0.0) {
      const double a = std::min(1.0, max_step());
      const double mu_aff = (((bd_.t_l + a * bd_.dt_l) * (bd_.lam_l + a * bd_.dlam_l)).sum() +
                             ((bd_.t_u + a * bd_.dt_u) * (bd_.lam_u + a * bd_.dlam_u)).sum()) /
                            n_active_;
      const double ratio = mu > 0.0 ? std::clamp(mu_aff / mu, 0.0, 1.0) : 0.0;
      // Centring target σμ with σ = (μ_aff/μ)³, never far below the tolerance: driving μ to 0
      // only makes the barrier terms (λ/t) huge and the Newton systems ill-conditioned.
      const double sigma_mu = std::max(ratio * ratio * ratio * mu, 0.1 * cfg.tol_complementarity);
      // Corrector: second-order term of the predictor and the centring target.
      bd_.rc_l += bd_.has_l * (bd_.dt_l * bd_.dlam_l - sigma_mu);
      bd_.rc_u += bd_.has_u * (bd_.dt_u * bd_.dlam_u - sigma_mu);
      solve_newton();
      bound_directions();
    }
    const double alpha = std::min(1.0, cfg.step_fraction * max_step());
    bool finite = dw_.allFinite() && std::isfinite(alpha) && bd_.dt_l.allFinite() &&
                  bd_.dt_u.allFinite() && bd_.dlam_l.allFinite() && bd_.dlam_u.allFinite();
    for (int k = 0; k < n; ++k) finite = finite && st_[static_cast<std::size_t>(k)].dpi.allFinite();
    if (!finite) {
      status = QpStatus::kNumericalFailure;
      break;
    }
    w_ += alpha * dw_;
    for (int k = 0; k < n; ++k) {
      Stage& S = st_[static_cast<std::size_t>(k)];
      S.pi += alpha * S.dpi;
    }
    bd_.t_l += alpha * bd_.dt_l;  // absent sides: dt = 0, t stays 1
    bd_.t_u += alpha * bd_.dt_u;
    bd_.lam_l += alpha * bd_.dlam_l;
    bd_.lam_u += alpha * bd_.dlam_u;
    ++it;
  }
  write_solution(qp, sol, status, it, res.r);
  return sol.status;
}

template <int NX, int NU>
bool RiccatiIpm<NX, NU>::solution_fits(const OcpQpSolution& sol) const {
  const auto n = static_cast<std::size_t>(horizon() + 1);
  if (sol.x.size() != n || sol.u.size() != n || sol.pi.size() != n - 1 || sol.lam_lbx.size() != n ||
      sol.lam_ubx.size() != n || sol.lam_lbu.size() != n || sol.lam_ubu.size() != n)
    return false;
  for (std::size_t k = 0; k < n; ++k) {
    if (sol.x[k].size() != dims.nx[k] || sol.u[k].size() != dims.nu[k] ||
        sol.lam_lbx[k].size() != dims.nbx[k] || sol.lam_ubx[k].size() != dims.nbx[k] ||
        sol.lam_lbu[k].size() != dims.nbu[k] || sol.lam_ubu[k].size() != dims.nbu[k])
      return false;
    if (k + 1 < n && sol.pi[k].size() != dims.nx[k + 1]) return false;
  }
  return true;
}

template <int NX, int NU>
void RiccatiIpm<NX, NU>::write_solution(const OcpQp& qp, OcpQpSolution& sol, QpStatus status,
                                        int iterations, const QpResiduals& res) {
  const int n = horizon();
  if (qp.x0.allFinite())
    sol.x[0] = qp.x0;
  else
    sol.x[0].setZero();
  for (int k = 0; k <= n; ++k) {
    const auto ks = static_cast<std::size_t>(k);
    Stage& S = st_[ks];
    if (k > 0) sol.x[ks] = xseg(w_, S);
    if (k < n) {
      sol.u[ks] = w_.segment(S.offset, dims.nu[ks]);
      sol.pi[ks] = S.pi;
    }
    sol.lam_lbx[ks].setZero();
    sol.lam_ubx[ks].setZero();
    const int nbu = k < n ? dims.nbu[ks] : 0;
    if (nbu > 0) {
      sol.lam_lbu[ks] = bd_.lam_l.segment(S.bound_begin, nbu).matrix();
      sol.lam_ubu[ks] = bd_.lam_u.segment(S.bound_begin, nbu).matrix();
    }
    if (k > 0 && dims.nbx[ks] > 0) {
      sol.lam_lbx[ks] = bd_.lam_l.segment(S.bound_begin + nbu, dims.nbx[ks]).matrix();
      sol.lam_ubx[ks] = bd_.lam_u.segment(S.bound_begin + nbu, dims.nbx[ks]).matrix();
    }
  }
  auto finite_or_max = [](double v) {
    return std::isfinite(v) ? v : std::numeric_limits<double>::max();
  };
  sol.residuals.stationarity = finite_or_max(res.stationarity);
  sol.residuals.equality = finite_or_max(res.equality);
  sol.residuals.inequality = finite_or_max(res.inequality);
  sol.residuals.complementarity = finite_or_max(res.complementarity);
  sol.status = status;
  sol.iterations = iterations;
  if (!sol.all_finite()) {  // defence in depth: never hand out a non-finite "solution"
    for (auto* list :
         {&sol.x, &sol.u, &sol.pi, &sol.lam_lbx, &sol.lam_ubx, &sol.lam_lbu, &sol.lam_ubu})
      for (Eigen::VectorXd& v : *list) v.setZero();
    sol.status = QpStatus::kNumericalFailure;
  }
}

template <int NX, int NU>
double RiccatiIpm<NX, NU>::flops_per_iteration() const {
  // 2 flops per multiply-add of the kernels as implemented (padded rows included).
  double f = 0.0;
  const int n = horizon();
  for (int k = 0; k <= n; ++k) {
    const Stage& S = st_[static_cast<std::size_t>(k)];
    const double np = S.np, nx1 = S.nx1, nu = S.nu, nx = S.nx;
    const double cols = k == 0 ? nu : (k == n ? nx : S.nv);
    const double fact = np * nx1 * (nx1 + 1) / 2 + cols * nx1 * np + cols * (cols - 1) / 2 * np;
    const double gains = k < n ? nu * nu / 2 * round_up_to_pad(S.nx) : 0.0;  // fixed path
    const double one_solve =
        np * nx1 + nu * nu + 2 * nx * nu + round_up_to_pad(S.nx1) * np + (np - nu) * (np + nx1);
    const double residual = np * nx1 + round_up_to_pad(S.nx1) * np + np * np;
    f += 2.0 * (fact + gains + 2.0 * one_solve + residual);
  }
  return f;
}

}  // namespace cablecue::qp::detail
