#include "cablecue/qp/ocp_qp.hpp"

#include <stdexcept>

namespace cablecue::qp {

namespace {

bool size_is(const Eigen::MatrixXd& m, int rows, int cols) {
  return m.rows() == rows && m.cols() == cols;
}
bool size_is(const Eigen::VectorXd& v, int n) {
  return v.size() == n;
}
bool size_is(const Eigen::VectorXi& v, int n) {
  return v.size() == n;
}

// Empty when idx has n distinct entries in [0, range).
std::string check_indices(const Eigen::VectorXi& idx, int range, const char* name, int k) {
  for (Eigen::Index i = 0; i < idx.size(); ++i) {
    if (idx(i) < 0 || idx(i) >= range)
      return "stage " + std::to_string(k) + ": " + name + "[" + std::to_string(i) +
             "] = " + std::to_string(idx(i)) + " out of range [0, " + std::to_string(range) + ")";
    for (Eigen::Index j = 0; j < i; ++j)
      if (idx(j) == idx(i))
        return "stage " + std::to_string(k) + ": " + name + " repeats index " +
               std::to_string(idx(i));
  }
  return {};
}

}  // namespace

OcpQpDims OcpQpDims::uniform(int horizon, int nx, int nu, int nbx, int nbu, int nbx_terminal) {
  OcpQpDims d;
  d.horizon = horizon;
  const auto n = static_cast<std::size_t>(horizon < 0 ? 0 : horizon + 1);
  d.nx.assign(n, nx);
  d.nu.assign(n, nu);
  d.nbx.assign(n, nbx);
  d.nbu.assign(n, nbu);
  d.ns.assign(n, 0);
  if (n > 0) {
    d.nu.back() = 0;
    d.nbu.back() = 0;
    d.nbx.back() = nbx_terminal;
  }
  return d;
}

std::string OcpQpDims::validate() const {
  if (horizon < 1) return "horizon N = " + std::to_string(horizon) + " (want N ≥ 1)";
  const auto n = static_cast<std::size_t>(horizon + 1);
  if (nx.size() != n || nu.size() != n || nbx.size() != n || nbu.size() != n || ns.size() != n)
    return "per-stage dimension vectors must have N + 1 = " + std::to_string(n) + " entries";
  for (std::size_t k = 0; k < n; ++k) {
    const std::string at = "stage " + std::to_string(k) + ": ";
    if (nx[k] < 1) return at + "nx = " + std::to_string(nx[k]) + " (want ≥ 1)";
    if (nu[k] < 0) return at + "nu = " + std::to_string(nu[k]) + " (want ≥ 0)";
    if (k + 1 == n && nu[k] != 0) return at + "the terminal stage has no input (nu must be 0)";
    if (k + 1 < n && nu[k] < 1) return at + "nu = 0 before the terminal stage";
    if (nbx[k] < 0 || nbx[k] > nx[k])
      return at + "nbx = " + std::to_string(nbx[k]) + " not in [0, nx]";
    if (nbu[k] < 0 || nbu[k] > nu[k])
      return at + "nbu = " + std::to_string(nbu[k]) + " not in [0, nu]";
    if (ns[k] != 0) return at + "soft bounds (ns > 0) are not implemented yet";
  }
  return {};
}

bool operator==(const OcpQpDims& a, const OcpQpDims& b) {
  return a.horizon == b.horizon && a.nx == b.nx && a.nu == b.nu && a.nbx == b.nbx &&
         a.nbu == b.nbu && a.ns == b.ns;
}

OcpQp::OcpQp(const OcpQpDims& dims) : dims_(dims) {
  if (const std::string why = dims.validate(); !why.empty())
    throw std::invalid_argument("OcpQp: " + why);
  const int n = dims.horizon;
  x0 = Eigen::VectorXd::Zero(dims.nx[0]);
  stages.resize(static_cast<std::size_t>(n + 1));
  for (int k = 0; k <= n; ++k) {
    const auto ks = static_cast<std::size_t>(k);
    OcpQpStage& s = stages[ks];
    const int nx = dims.nx[ks], nu = dims.nu[ks];
    const int nx1 = k < n ? dims.nx[ks + 1] : 0;
    s.A = Eigen::MatrixXd::Zero(nx1, k < n ? nx : 0);
    s.B = Eigen::MatrixXd::Zero(nx1, nu);
    s.b = Eigen::VectorXd::Zero(nx1);
    s.Q = Eigen::MatrixXd::Zero(nx, nx);
    s.S = Eigen::MatrixXd::Zero(nu, nx);
    s.R = Eigen::MatrixXd::Zero(nu, nu);
    s.q = Eigen::VectorXd::Zero(nx);
    s.r = Eigen::VectorXd::Zero(nu);
    s.idxbx = Eigen::VectorXi::LinSpaced(dims.nbx[ks], 0, dims.nbx[ks] - 1);
    s.lbx = Eigen::VectorXd::Constant(dims.nbx[ks], -kInfiniteBound);
    s.ubx = Eigen::VectorXd::Constant(dims.nbx[ks], kInfiniteBound);
    s.idxbu = Eigen::VectorXi::LinSpaced(dims.nbu[ks], 0, dims.nbu[ks] - 1);
    s.lbu = Eigen::VectorXd::Constant(dims.nbu[ks], -kInfiniteBound);
    s.ubu = Eigen::VectorXd::Constant(dims.nbu[ks], kInfiniteBound);
    const int ns = dims.ns[ks];
    s.idxs = Eigen::VectorXi::Zero(ns);
    s.Zl = Eigen::VectorXd::Zero(ns);
    s.Zu = Eigen::VectorXd::Zero(ns);
    s.zl = Eigen::VectorXd::Zero(ns);
    s.zu = Eigen::VectorXd::Zero(ns);
  }
}

bool OcpQp::has_consistent_sizes() const {
  const int n = dims_.horizon;
  if (x0.size() != dims_.nx[0] || stages.size() != static_cast<std::size_t>(n + 1)) return false;
  for (int k = 0; k <= n; ++k) {
    const auto ks = static_cast<std::size_t>(k);
    const OcpQpStage& s = stages[ks];
    const int nx = dims_.nx[ks], nu = dims_.nu[ks];
    const int nx1 = k < n ? dims_.nx[ks + 1] : 0;
    const int nbx = dims_.nbx[ks], nbu = dims_.nbu[ks];
    if (!size_is(s.A, nx1, k < n ? nx : 0) || !size_is(s.B, nx1, nu) || !size_is(s.b, nx1) ||
        !size_is(s.Q, nx, nx) || !size_is(s.S, nu, nx) || !size_is(s.R, nu, nu) ||
        !size_is(s.q, nx) || !size_is(s.r, nu) || !size_is(s.idxbx, nbx) || !size_is(s.lbx, nbx) ||
        !size_is(s.ubx, nbx) || !size_is(s.idxbu, nbu) || !size_is(s.lbu, nbu) ||
        !size_is(s.ubu, nbu))
      return false;
  }
  return true;
}

std::string OcpQp::validate() const {
  if (!has_consistent_sizes()) {
    const int n = dims_.horizon;
    if (x0.size() != dims_.nx[0]) return "x0 has " + std::to_string(x0.size()) + " entries";
    if (stages.size() != static_cast<std::size_t>(n + 1))
      return std::to_string(stages.size()) + " stages for N = " + std::to_string(n);
    for (int k = 0; k <= n; ++k) {
      const auto ks = static_cast<std::size_t>(k);
      const OcpQpStage& s = stages[ks];
      const int nx = dims_.nx[ks], nu = dims_.nu[ks];
      const int nx1 = k < n ? dims_.nx[ks + 1] : 0;
      const int nbx = dims_.nbx[ks], nbu = dims_.nbu[ks];
      const std::string at = "stage " + std::to_string(k) + ": ";
      if (!size_is(s.A, nx1, k < n ? nx : 0) || !size_is(s.B, nx1, nu) || !size_is(s.b, nx1))
        return at + "A, B or b has the wrong size";
      if (!size_is(s.Q, nx, nx) || !size_is(s.S, nu, nx) || !size_is(s.R, nu, nu) ||
          !size_is(s.q, nx) || !size_is(s.r, nu))
        return at + "Q, S, R, q or r has the wrong size";
      if (!size_is(s.idxbx, nbx) || !size_is(s.lbx, nbx) || !size_is(s.ubx, nbx))
        return at + "idxbx, lbx or ubx does not have nbx = " + std::to_string(nbx) + " entries";
      if (!size_is(s.idxbu, nbu) || !size_is(s.lbu, nbu) || !size_is(s.ubu, nbu))
        return at + "idxbu, lbu or ubu does not have nbu = " + std::to_string(nbu) + " entries";
    }
  }
  for (int k = 0; k <= dims_.horizon; ++k) {
    const auto ks = static_cast<std::size_t>(k);
    if (std::string why = check_indices(stages[ks].idxbx, dims_.nx[ks], "idxbx", k); !why.empty())
      return why;
    if (std::string why = check_indices(stages[ks].idxbu, dims_.nu[ks], "idxbu", k); !why.empty())
      return why;
  }
  return {};
}

}  // namespace cablecue::qp
