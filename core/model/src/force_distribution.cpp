#include "cablecue/model/force_distribution.hpp"

#include <Eigen/Cholesky>
#include <Eigen/SVD>
#include <cmath>
#include <limits>

namespace cablecue {

const char* to_string(ForceDistributionStatus status) {
  switch (status) {
    case ForceDistributionStatus::kFeasible:
      return "feasible";
    case ForceDistributionStatus::kInfeasible:
      return "infeasible";
    case ForceDistributionStatus::kSingular:
      return "singular";
  }
  return "unknown";
}

ForceDistribution distribute_forces(const StructureMatrix& w, const Vector6& wrench,
                                    const Input& u_ref, double u_min, double u_max) {
  ForceDistribution result;
  // Wᵀ = U Σ Vᵀ (8×6): range(Wᵀ) = first 6 columns of U, null(W) = the last two.
  Eigen::JacobiSVD<Eigen::Matrix<double, kCables, 6>> svd(
      w.transpose(), Eigen::ComputeFullU | Eigen::ComputeFullV);
  const auto& sigma = svd.singularValues();
  if (!(sigma(5) > 1e-9 * sigma(0))) {
    result.status = ForceDistributionStatus::kSingular;
    return result;
  }
  // Minimum-norm correction of u_ref onto W u = wrench.
  const Vector6 residual = wrench - w * u_ref;
  const Input u_p = u_ref + w.transpose() * (w * w.transpose()).ldlt().solve(residual);
  const Eigen::Matrix<double, kCables, 2> nb = svd.matrixU().rightCols<2>();

  // u = u_p + nb λ; ‖u − u_ref‖² = ‖u_p − u_ref‖² + ‖λ‖². Half-planes g_j·λ ≤ h_j.
  constexpr int kFaces = 2 * kCables;
  Eigen::Matrix<double, kFaces, 2> g;
  Eigen::Matrix<double, kFaces, 1> h;
  g.topRows<kCables>() = nb;
  h.head<kCables>() = Input::Constant(u_max) - u_p;
  g.bottomRows<kCables>() = -nb;
  h.tail<kCables>() = u_p - Input::Constant(u_min);
  const double tol = 1e-9 * std::max(1.0, std::max(std::abs(u_min), std::abs(u_max)));
  auto feasible = [&](const Eigen::Vector2d& l) { return ((g * l - h).array() <= tol).all(); };

  double best = std::numeric_limits<double>::infinity();
  Eigen::Vector2d best_lambda = Eigen::Vector2d::Zero();
  auto consider = [&](const Eigen::Vector2d& l) {
    if (l.squaredNorm() < best && feasible(l)) {
      best = l.squaredNorm();
      best_lambda = l;
    }
  };
  consider(Eigen::Vector2d::Zero());
  if (best > 0.0) {
    for (int j = 0; j < kFaces; ++j) {  // origin projected on each face line
      const double gg = g.row(j).squaredNorm();
      if (gg > 1e-24) consider(g.row(j).transpose() * (h(j) / gg));
    }
    for (int j = 0; j < kFaces; ++j) {  // vertices
      for (int k = j + 1; k < kFaces; ++k) {
        Eigen::Matrix2d m;
        m << g.row(j), g.row(k);
        const double det = m.determinant();
        if (std::abs(det) < 1e-12) continue;
        consider(m.inverse() * Eigen::Vector2d{h(j), h(k)});
      }
    }
  }
  if (!std::isfinite(best)) return result;
  result.status = ForceDistributionStatus::kFeasible;
  result.forces = (u_p + nb * best_lambda).cwiseMax(u_min).cwiseMin(u_max);
  return result;
}

WrenchDistribution distribute_wrench(const StructureMatrix& w, const Vector6& wrench,
                                     const Vector6& wrench_static, const Input& u_ref, double u_min,
                                     double u_max) {
  WrenchDistribution out;
  ForceDistribution fd = distribute_forces(w, wrench, u_ref, u_min, u_max);
  if (fd.status == ForceDistributionStatus::kFeasible) {
    out.status = WrenchDistributionStatus::kExact;
    out.forces = fd.forces;
    out.wrench_scale = 1.0;
    return out;
  }
  double lo = 0.0, hi = 1.0;
  bool found = false;
  for (int it = 0; it < 8; ++it) {
    const double s = it == 0 ? 0.0 : 0.5 * (lo + hi);
    fd = distribute_forces(w, wrench_static + s * (wrench - wrench_static), u_ref, u_min, u_max);
    if (fd.status == ForceDistributionStatus::kFeasible) {
      out.forces = fd.forces;
      found = true;
      lo = s;
    } else if (it == 0) {
      break;  // not even the static wrench
    } else {
      hi = s;
    }
  }
  if (found) {
    out.status = WrenchDistributionStatus::kScaled;
    out.wrench_scale = lo;
    return out;
  }
  out.status = WrenchDistributionStatus::kSaturated;
  const Eigen::Matrix<double, 6, 6> wwt = w * w.transpose();
  const Input u = u_ref + w.transpose() * wwt.ldlt().solve(wrench - w * u_ref);
  out.forces = (u.allFinite() ? u : u_ref).cwiseMax(u_min).cwiseMin(u_max);
  return out;
}

}  // namespace cablecue
