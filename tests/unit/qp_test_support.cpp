#include "qp_test_support.hpp"

#include <Eigen/LU>
#include <algorithm>
#include <cmath>

namespace cablecue::testing {

DenseQp make_dense_qp(const qp::OcpQp& qp) {
  const qp::OcpQpDims& dm = qp.dims();
  const int n = dm.horizon;
  DenseQp d;
  d.u_offset.assign(static_cast<std::size_t>(n + 1), -1);
  d.x_offset.assign(static_cast<std::size_t>(n + 1), -1);
  int nz = 0, ne = 0;
  for (int k = 0; k <= n; ++k) {
    const auto ks = static_cast<std::size_t>(k);
    if (k > 0) {
      d.x_offset[ks] = nz;
      nz += dm.nx[ks];
      ne += dm.nx[ks];
    }
    if (k < n) {
      d.u_offset[ks] = nz;
      nz += dm.nu[ks];
    }
  }
  d.H = Eigen::MatrixXd::Zero(nz, nz);
  d.f = Eigen::VectorXd::Zero(nz);
  d.E = Eigen::MatrixXd::Zero(ne, nz);
  d.e = Eigen::VectorXd::Zero(ne);
  d.lb = Eigen::VectorXd::Constant(nz, -qp::kInfiniteBound);
  d.ub = Eigen::VectorXd::Constant(nz, qp::kInfiniteBound);
  int row = 0;
  for (int k = 0; k <= n; ++k) {
    const auto ks = static_cast<std::size_t>(k);
    const qp::OcpQpStage& s = qp.stages[ks];
    const int xo = d.x_offset[ks], uo = d.u_offset[ks];
    const int nx = dm.nx[ks], nu = dm.nu[ks];
    const Eigen::MatrixXd qsym = s.Q.selfadjointView<Eigen::Lower>();
    const Eigen::MatrixXd rsym = s.R.selfadjointView<Eigen::Lower>();
    if (k > 0) {
      d.H.block(xo, xo, nx, nx) = qsym;
      d.f.segment(xo, nx) = s.q;
      for (int i = 0; i < dm.nbx[ks]; ++i) {
        d.lb(xo + s.idxbx(i)) = s.lbx(i);
        d.ub(xo + s.idxbx(i)) = s.ubx(i);
      }
    }
    if (k < n) {
      d.H.block(uo, uo, nu, nu) = rsym;
      d.f.segment(uo, nu) = s.r;
      if (k > 0) {
        d.H.block(uo, xo, nu, nx) = s.S;
        d.H.block(xo, uo, nx, nu) = s.S.transpose();
      } else {
        d.f.segment(uo, nu) += s.S * qp.x0;
      }
      for (int i = 0; i < dm.nbu[ks]; ++i) {
        d.lb(uo + s.idxbu(i)) = s.lbu(i);
        d.ub(uo + s.idxbu(i)) = s.ubu(i);
      }
      // x_{k+1} − A x_k − B u_k = b_k (+ A x0 at k = 0)
      const int nx1 = dm.nx[ks + 1];
      d.E.block(row, d.x_offset[ks + 1], nx1, nx1) = Eigen::MatrixXd::Identity(nx1, nx1);
      d.E.block(row, uo, nx1, nu) = -s.B;
      d.e.segment(row, nx1) = s.b;
      if (k > 0)
        d.E.block(row, xo, nx1, nx) = -s.A;
      else
        d.e.segment(row, nx1) += s.A * qp.x0;
      row += nx1;
    }
  }
  return d;
}

DenseSolution solve_dense_equality(const DenseQp& d) {
  const Eigen::Index nz = d.H.rows(), ne = d.E.rows();
  Eigen::MatrixXd kkt = Eigen::MatrixXd::Zero(nz + ne, nz + ne);
  kkt.topLeftCorner(nz, nz) = d.H;
  kkt.topRightCorner(nz, ne) = d.E.transpose();
  kkt.bottomLeftCorner(ne, nz) = d.E;
  Eigen::VectorXd rhs(nz + ne);
  rhs << -d.f, d.e;
  const Eigen::VectorXd sol = kkt.partialPivLu().solve(rhs);
  return {true, true, 1, sol.head(nz)};
}

DenseSolution solve_dense_ipm(const DenseQp& d, double tol, int max_iterations) {
  const Eigen::Index nz = d.H.rows(), ne = d.E.rows();
  const Eigen::ArrayXd hl = (d.lb.array() > -qp::kInfiniteBound).cast<double>();
  const Eigen::ArrayXd hu = (d.ub.array() < qp::kInfiniteBound).cast<double>();
  const Eigen::ArrayXd lb = hl * d.lb.array(), ub = hu * d.ub.array();
  const double m = std::max(1.0, hl.sum() + hu.sum());
  Eigen::VectorXd z = Eigen::VectorXd::Zero(nz), y = Eigen::VectorXd::Zero(ne);
  Eigen::ArrayXd sl = (z.array() - lb).max(1.0), su = (ub - z.array()).max(1.0);
  Eigen::ArrayXd ll = hl / sl, lu = hu / su;
  sl = hl * sl + (1 - hl);
  su = hu * su + (1 - hu);
  DenseSolution out;
  Eigen::MatrixXd kkt(nz + ne, nz + ne);
  Eigen::VectorXd rhs(nz + ne);
  for (int it = 0; it < max_iterations; ++it) {
    const Eigen::VectorXd rd =
        d.H * z + d.f + d.E.transpose() * y + Eigen::VectorXd((lu - ll).matrix());
    const Eigen::VectorXd re = d.E * z - d.e;
    const Eigen::ArrayXd rl = hl * (z.array() - lb - sl), ru = hu * (ub - z.array() - su);
    const double mu = ((sl * ll).sum() + (su * lu).sum()) / m;
    const double res = std::max({rd.lpNorm<Eigen::Infinity>(), re.lpNorm<Eigen::Infinity>(),
                                 rl.abs().maxCoeff(), ru.abs().maxCoeff()});
    if (res < tol && mu < tol) {
      out.converged = true;
      out.iterations = it;
      break;
    }
    const double target = 0.1 * mu;
    const Eigen::ArrayXd cl = hl * (sl * ll - target), cu = hu * (su * lu - target);
    const Eigen::ArrayXd dg = ll / sl + lu / su;
    kkt.setZero();
    kkt.topLeftCorner(nz, nz) = d.H;
    kkt.topLeftCorner(nz, nz).diagonal() += dg.matrix();
    kkt.topRightCorner(nz, ne) = d.E.transpose();
    kkt.bottomLeftCorner(ne, nz) = d.E;
    const Eigen::ArrayXd gmod = (cl + ll * rl) / sl - (cu + lu * ru) / su;
    rhs << -(rd + gmod.matrix()), -re;
    const Eigen::VectorXd step = kkt.partialPivLu().solve(rhs);
    const Eigen::ArrayXd dz = step.head(nz).array();
    const Eigen::ArrayXd dsl = hl * (dz + rl), dsu = hu * (ru - dz);
    const Eigen::ArrayXd dll = -hl * (cl + ll * dsl) / sl, dlu = -hu * (cu + lu * dsu) / su;
    double alpha = 1.0;
    for (Eigen::Index i = 0; i < nz; ++i) {
      if (dsl(i) < 0) alpha = std::min(alpha, -sl(i) / dsl(i));
      if (dsu(i) < 0) alpha = std::min(alpha, -su(i) / dsu(i));
      if (dll(i) < 0) alpha = std::min(alpha, -ll(i) / dll(i));
      if (dlu(i) < 0) alpha = std::min(alpha, -lu(i) / dlu(i));
    }
    alpha = std::min(1.0, 0.99 * alpha);
    z += alpha * step.head(nz);
    y += alpha * step.tail(ne);
    sl = hl * (sl + alpha * dsl) + (1 - hl);
    su = hu * (su + alpha * dsu) + (1 - hu);
    ll += alpha * dll;
    lu += alpha * dlu;
    out.iterations = it + 1;
  }
  out.z = z;
  if (!out.converged) return out;
  // Polish: the active set of the IPM iterate (slack below multiplier), solved exactly as an
  // equality-constrained KKT system; kept when its multipliers have the right signs and it is
  // feasible. Removes the O(√μ) error of the barrier solution at weakly active bounds.
  std::vector<Eigen::Index> act;
  std::vector<double> val, sign;
  for (Eigen::Index i = 0; i < nz; ++i) {
    if (hl(i) > 0 && sl(i) < ll(i)) {
      act.push_back(i);
      val.push_back(lb(i));
      sign.push_back(-1.0);
    } else if (hu(i) > 0 && su(i) < lu(i)) {
      act.push_back(i);
      val.push_back(ub(i));
      sign.push_back(1.0);
    }
  }
  const auto na = static_cast<Eigen::Index>(act.size());
  Eigen::MatrixXd k2 = Eigen::MatrixXd::Zero(nz + ne + na, nz + ne + na);
  k2.topLeftCorner(nz, nz) = d.H;
  k2.block(0, nz, nz, ne) = d.E.transpose();
  k2.block(nz, 0, ne, nz) = d.E;
  Eigen::VectorXd r2 = Eigen::VectorXd::Zero(nz + ne + na);
  r2.head(nz) = -d.f;
  r2.segment(nz, ne) = d.e;
  for (Eigen::Index a = 0; a < na; ++a) {
    const Eigen::Index i = act[static_cast<std::size_t>(a)];
    k2(i, nz + ne + a) = 1.0;
    k2(nz + ne + a, i) = 1.0;
    r2(nz + ne + a) = val[static_cast<std::size_t>(a)];
  }
  const Eigen::VectorXd x2 = k2.partialPivLu().solve(r2);
  bool ok = x2.allFinite();
  for (Eigen::Index a = 0; a < na && ok; ++a)  // ν = λ_u − λ_l: sign(ν) = side, or ≈ 0
    ok = sign[static_cast<std::size_t>(a)] * x2(nz + ne + a) > -1e-9;
  const Eigen::ArrayXd zp = x2.head(nz).array();
  ok = ok && (hl * (lb - zp)).maxCoeff() < 1e-9 && (hu * (zp - ub)).maxCoeff() < 1e-9;
  if (ok) out.z = x2.head(nz);
  out.polished = ok;
  return out;
}

Eigen::VectorXd dense_x(const DenseQp& d, const DenseSolution& s, const qp::OcpQp& qp, int k) {
  if (k == 0) return qp.x0;
  const auto ks = static_cast<std::size_t>(k);
  return s.z.segment(d.x_offset[ks], qp.dims().nx[ks]);
}

Eigen::VectorXd dense_u(const DenseQp& d, const DenseSolution& s, const qp::OcpQp& qp, int k) {
  const auto ks = static_cast<std::size_t>(k);
  return s.z.segment(d.u_offset[ks], qp.dims().nu[ks]);
}

qp::OcpQp make_random_qp(const RandomQpOptions& o, std::mt19937& rng) {
  const int n = o.horizon;
  qp::OcpQpDims dm;
  dm.horizon = n;
  for (int k = 0; k <= n; ++k) {
    const auto ks = static_cast<std::size_t>(k);
    dm.nx.push_back(o.nx.size() == 1 ? o.nx[0] : o.nx[ks]);
    dm.nu.push_back(k == n ? 0 : (o.nu.size() == 1 ? o.nu[0] : o.nu[ks]));
  }
  std::uniform_real_distribution<double> uni(-1.0, 1.0);
  std::uniform_int_distribution<int> coin(0, 1);
  auto random_matrix = [&](Eigen::Index r, Eigen::Index c) {
    Eigen::MatrixXd m(r, c);
    for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = uni(rng);
    return m;
  };
  // Which components are bounded (about half), fixed before the data are drawn.
  std::vector<std::vector<int>> bx(static_cast<std::size_t>(n + 1)), bu(bx.size());
  for (int k = 0; k <= n; ++k) {
    const auto ks = static_cast<std::size_t>(k);
    if (!o.bounds) break;
    if (k > 0)
      for (int i = 0; i < dm.nx[ks]; ++i)
        if (coin(rng)) bx[ks].push_back(i);
    for (int i = 0; i < dm.nu[ks]; ++i)
      if (coin(rng)) bu[ks].push_back(i);
  }
  for (int k = 0; k <= n; ++k) {
    const auto ks = static_cast<std::size_t>(k);
    dm.nbx.push_back(static_cast<int>(bx[ks].size()));
    dm.nbu.push_back(static_cast<int>(bu[ks].size()));
    dm.ns.push_back(0);
  }
  qp::OcpQp qp(dm);
  // A strictly feasible trajectory (inside every bound) fixes b: the QP is feasible.
  std::vector<Eigen::VectorXd> xf, uf;
  for (int k = 0; k <= n; ++k) {
    const auto ks = static_cast<std::size_t>(k);
    xf.push_back(0.5 * o.bound_width * random_matrix(dm.nx[ks], 1));
    uf.push_back(0.5 * o.bound_width * random_matrix(dm.nu[ks], 1));
  }
  for (int k = 0; k <= n; ++k) {
    const auto ks = static_cast<std::size_t>(k);
    qp::OcpQpStage& s = qp.stages[ks];
    const int nx = dm.nx[ks], nu = dm.nu[ks];
    // Strictly convex stage cost: [Q Sᵀ; S R] = M Mᵀ / n + 0.1 I.
    const Eigen::MatrixXd m = random_matrix(nx + nu, nx + nu);
    const Eigen::MatrixXd h =
        m * m.transpose() / (nx + nu) + 0.1 * Eigen::MatrixXd::Identity(nx + nu, nx + nu);
    s.Q = h.topLeftCorner(nx, nx);
    s.q = o.gradient_scale * random_matrix(nx, 1);
    if (k < n) {
      const int nx1 = dm.nx[ks + 1];
      s.R = h.bottomRightCorner(nu, nu);
      s.S = h.bottomLeftCorner(nu, nx);
      s.r = o.gradient_scale * random_matrix(nu, 1);
      // Dynamics with spectral radius below 1 (about 0.7).
      s.A = random_matrix(nx1, nx) * (1.2 / std::sqrt(static_cast<double>(std::max(nx, nx1))));
      s.B = random_matrix(nx1, nu);
      s.b = xf[ks + 1] - s.A * xf[ks] - s.B * uf[ks];
    }
    for (std::size_t i = 0; i < bx[ks].size(); ++i) {
      const auto ii = static_cast<Eigen::Index>(i);
      s.idxbx(ii) = bx[ks][i];
      s.lbx(ii) = -o.bound_width * (1.0 + 0.5 * std::abs(uni(rng)));
      s.ubx(ii) = o.bound_width * (1.0 + 0.5 * std::abs(uni(rng)));
    }
    for (std::size_t i = 0; i < bu[ks].size(); ++i) {
      const auto ii = static_cast<Eigen::Index>(i);
      s.idxbu(ii) = bu[ks][i];
      s.lbu(ii) = -o.bound_width * (1.0 + 0.5 * std::abs(uni(rng)));
      s.ubu(ii) = o.bound_width * (1.0 + 0.5 * std::abs(uni(rng)));
    }
  }
  qp.x0 = xf[0];
  return qp;
}

}  // namespace cablecue::testing
