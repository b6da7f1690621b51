#include "cablecue/qp/qp_solver.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

#include "cablecue/model/types.hpp"
#include "qp_solver_engine.hpp"

namespace cablecue::qp {

namespace detail {
// Defined in qp_solver_fixed.cpp and qp_solver_dynamic.cpp.
std::unique_ptr<OcpQpSolver::Engine> make_fixed_engine(const OcpQpDims& d, const QpSettings& s);
std::unique_ptr<OcpQpSolver::Engine> make_perception_engine(const OcpQpDims& d,
                                                            const QpSettings& s);
std::unique_ptr<OcpQpSolver::Engine> make_dynamic_engine(const OcpQpDims& d, const QpSettings& s);
}  // namespace detail

const char* to_string(QpStatus status) {
  switch (status) {
    case QpStatus::kSolved:
      return "solved";
    case QpStatus::kMaxIterations:
      return "max_iter";
    case QpStatus::kInfeasible:
      return "infeasible";
    case QpStatus::kNumericalFailure:
      return "numerical_failure";
    case QpStatus::kInvalidInput:
      return "invalid_input";
  }
  return "unknown";
}

OcpQpSolution::OcpQpSolution(const OcpQpDims& dims) {
  if (const std::string why = dims.validate(); !why.empty())
    throw std::invalid_argument("OcpQpSolution: " + why);
  const auto n = static_cast<std::size_t>(dims.horizon + 1);
  for (auto* v : {&x, &u, &lam_lbx, &lam_ubx, &lam_lbu, &lam_ubu}) v->resize(n);
  pi.resize(n - 1);
  for (std::size_t k = 0; k < n; ++k) {
    x[k] = Eigen::VectorXd::Zero(dims.nx[k]);
    u[k] = Eigen::VectorXd::Zero(dims.nu[k]);
    lam_lbx[k] = Eigen::VectorXd::Zero(dims.nbx[k]);
    lam_ubx[k] = Eigen::VectorXd::Zero(dims.nbx[k]);
    lam_lbu[k] = Eigen::VectorXd::Zero(dims.nbu[k]);
    lam_ubu[k] = Eigen::VectorXd::Zero(dims.nbu[k]);
    if (k + 1 < n) pi[k] = Eigen::VectorXd::Zero(dims.nx[k + 1]);
  }
}

bool OcpQpSolution::all_finite() const {
  for (const auto* list : {&x, &u, &pi, &lam_lbx, &lam_ubx, &lam_lbu, &lam_ubu})
    for (const Eigen::VectorXd& v : *list)
      if (!v.allFinite()) return false;
  return std::isfinite(residuals.stationarity) && std::isfinite(residuals.equality) &&
         std::isfinite(residuals.inequality) && std::isfinite(residuals.complementarity);
}

void OcpQpSolver::check_settings(const QpSettings& s) {
  auto positive = [](double v) { return v > 0.0 && std::isfinite(v); };
  if (s.max_iterations < 0) throw std::invalid_argument("qp.max_iterations must be ≥ 0");
  if (!positive(s.tol_stationarity) || !positive(s.tol_equality) || !positive(s.tol_inequality) ||
      !positive(s.tol_complementarity))
    throw std::invalid_argument("qp tolerances must be positive");
  if (!positive(s.initial_barrier)) throw std::invalid_argument("qp.initial_barrier must be > 0");
  if (!(s.step_fraction > 0.0 && s.step_fraction < 1.0))
    throw std::invalid_argument("qp.step_fraction must be in (0, 1)");
  if (!positive(s.initial_slack_min))
    throw std::invalid_argument("qp.initial_slack_min must be > 0");
  if (!(s.pivot_tolerance >= 0.0 && s.pivot_tolerance < 1.0))
    throw std::invalid_argument("qp.pivot_tolerance must be in [0, 1)");
  if (!positive(s.infeasibility_min_multiplier) || !positive(s.tol_infeasibility) ||
      !positive(s.tol_infeasibility_gap))
    throw std::invalid_argument("qp infeasibility tolerances must be positive");
}

namespace {

/// Every stage has nx states and kNu inputs (none at N).
bool is_uniform_size(const OcpQpDims& d, int nx) {
  for (int k = 0; k <= d.horizon; ++k) {
    const auto ks = static_cast<std::size_t>(k);
    if (d.nx[ks] != nx || d.nu[ks] != (k < d.horizon ? kNu : 0)) return false;
  }
  return true;
}

}  // namespace

OcpQpSolver::OcpQpSolver(const OcpQpDims& dims, const QpSettings& settings) {
  if (const std::string why = dims.validate(); !why.empty())
    throw std::invalid_argument("OcpQpSolver: " + why);
  check_settings(settings);
  if (is_uniform_size(dims, kNx)) {
    engine_ = detail::make_fixed_engine(dims, settings);
  } else if (is_uniform_size(dims, kPerceptionNx)) {
    engine_ = detail::make_perception_engine(dims, settings);
  } else {
    engine_ = detail::make_dynamic_engine(dims, settings);
  }
}

OcpQpSolver::~OcpQpSolver() = default;
OcpQpSolver::OcpQpSolver(OcpQpSolver&&) noexcept = default;
OcpQpSolver& OcpQpSolver::operator=(OcpQpSolver&&) noexcept = default;

QpStatus OcpQpSolver::solve(const OcpQp& qp, OcpQpSolution& solution) noexcept {
  return engine_->solve(qp, solution);
}

const OcpQpDims& OcpQpSolver::dims() const {
  return engine_->dims;
}
const QpSettings& OcpQpSolver::settings() const {
  return engine_->settings;
}

void OcpQpSolver::set_settings(const QpSettings& settings) {
  check_settings(settings);
  engine_->settings = settings;
}

bool OcpQpSolver::uses_fixed_size_kernels() const {
  return engine_->fixed_size();
}
double OcpQpSolver::flops_per_iteration() const {
  return engine_->flops_per_iteration();
}

}  // namespace cablecue::qp
