#include "cable_robot_qp.hpp"

#include <cmath>
#include <numbers>
#include <stdexcept>

#include "cablecue/model/force_distribution.hpp"
#include "cablecue/model/rk4.hpp"
#include "cablecue/model/robot_model.hpp"

namespace cablecue::bench {

namespace {

constexpr double kToKn = 1e-3;

// State components bounded at k = 1 … N−1 and at N.
std::vector<int> stage_state_bounds(bool terminal, bool rotational_workspace) {
  std::vector<int> idx;
  if (!terminal)
    for (int i = 0; i < 3; ++i) idx.push_back(idx::kPosition + i);
  if (rotational_workspace)
    for (int i = 1; i < 4; ++i) idx.push_back(idx::kQuaternion + i);
  for (int i = 0; i < 3; ++i) idx.push_back(idx::kVelocity + i);
  for (int i = 0; i < 3; ++i) idx.push_back(idx::kAngularVelocity + i);
  return idx;
}

}  // namespace

qp::OcpQpDims cable_robot_dims(int horizon, bool rotational_workspace) {
  const int nbx = static_cast<int>(stage_state_bounds(false, rotational_workspace).size());
  const int nbx_n = static_cast<int>(stage_state_bounds(true, rotational_workspace).size());
  qp::OcpQpDims d = qp::OcpQpDims::uniform(horizon, kNx, kNu, nbx, kNu, nbx_n);
  if (horizon >= 1) d.nbx[0] = 0;
  return d;
}

CableRobotQp make_cable_robot_qp(const CableRobotQpOptions& o) {
  const int n = o.horizon;
  if (n < 1) throw std::invalid_argument("make_cable_robot_qp: horizon < 1");
  const control::ControllerSettings& cs = o.controller;
  const RobotModel model{default_machine()};
  const State x_hat = neutral_state(cs.neutral_position);
  const ForceDistribution fd =
      distribute_forces(structure_matrix(model, x_hat), static_wrench(model, x_hat),
                        Input::Constant(cs.uniform_input_reference_kN / kToKn),
                        cs.cable_force_min_kN / kToKn, cs.cable_force_max_kN / kToKn);
  if (fd.status != ForceDistributionStatus::kFeasible)
    throw std::invalid_argument("make_cable_robot_qp: no static force distribution");
  const Input u_static = fd.forces;
  const Input u_hat_kn = cs.input_reference == control::InputReferenceMode::kStaticEquilibrium
                             ? Input(u_static * kToKn)
                             : Input::Constant(cs.uniform_input_reference_kN);

  const bool rot = cs.rotational_workspace;
  CableRobotQp out{qp::OcpQp(cable_robot_dims(n, rot)), {}, {}};
  qp::OcpQp& qp = out.qp;
  out.x_bar.resize(static_cast<std::size_t>(n + 1));
  out.u_bar.resize(static_cast<std::size_t>(n));
  out.x_bar[0] = x_hat;

  const Eigen::DiagonalMatrix<double, kNy> wy(cs.weights.output);
  const Eigen::DiagonalMatrix<double, kNx> wx(cs.weights.state);
  const Eigen::DiagonalMatrix<double, kNx> wxn(cs.weights.terminal_state);
  const Eigen::DiagonalMatrix<double, kNu> wu(cs.weights.input);
  const double scale = 2.0 / n;  // ½ zᵀHz convention of the QP, 1/N of the paper
  for (int k = 0; k < n; ++k) {
    const auto ks = static_cast<std::size_t>(k);
    const double t = k * cs.sample_time;
    Input u = u_static;
    for (int i = 0; i < kNu; ++i)
      u(i) += o.perturbation_kN / kToKn *
              std::sin(2.0 * std::numbers::pi * o.perturbation_hz * t + i * std::numbers::pi / 4);
    out.u_bar[ks] = u;
    State x_next;
    StateMatrix a;
    InputMatrix b;
    rk4_step(model, out.x_bar[ks], u, cs.sample_time, x_next, a, b);
    out.x_bar[ks + 1] = x_next;
    Output y;
    OutputStateMatrix cy;
    OutputInputMatrix dy;
    output_jacobian(model, out.x_bar[ks], u, y, cy, dy);
    dy /= kToKn;
    Output y_ref = rest_output(model);
    if (k >= o.reference_step_stage) y_ref(0) += o.reference_step_fx;
    const Output ey = y - y_ref;

    qp::OcpQpStage& s = qp.stages[ks];
    s.A = a;
    s.B = b / kToKn;
    s.b.setZero();  // x̄_{k+1} = F(x̄_k, ū_k) exactly
    s.Q = scale * (cy.transpose() * wy * cy + StateMatrix(wx));
    s.S = scale * (dy.transpose() * wy * cy);
    s.R = scale * (dy.transpose() * wy * dy + Eigen::Matrix<double, kNu, kNu>(wu));
    s.q = scale * (cy.transpose() * (wy * ey) + wx * (out.x_bar[ks] - x_hat));
    s.r = scale * (dy.transpose() * (wy * ey) + wu * (u * kToKn - u_hat_kn));
    for (int i = 0; i < kNu; ++i) {
      s.idxbu(i) = i;
      s.lbu(i) = cs.cable_force_min_kN - u(i) * kToKn;
      s.ubu(i) = cs.cable_force_max_kN - u(i) * kToKn;
    }
  }
  qp::OcpQpStage& sn = qp.stages[static_cast<std::size_t>(n)];
  sn.Q = 2.0 * StateMatrix(wxn);
  sn.q = 2.0 * (wxn * (out.x_bar[static_cast<std::size_t>(n)] - x_hat));

  // State bounds (delta form): Table 2 and the rotational workspace of docs/controller.md.
  State lo = State::Constant(-qp::kInfiniteBound), hi = State::Constant(qp::kInfiniteBound);
  lo.segment<3>(idx::kPosition) = cs.position_min;
  hi.segment<3>(idx::kPosition) = cs.position_max;
  const double deg = std::numbers::pi / 180.0;
  for (int i = 0; i < 3; ++i) {
    const double qmax = std::sin(cs.attitude_max_deg(i) * deg / 2.0);
    lo(idx::kQuaternion + 1 + i) = -qmax;
    hi(idx::kQuaternion + 1 + i) = qmax;
  }
  State lo_n = lo, hi_n = hi;
  for (int i = 0; i < 3; ++i) {
    lo(idx::kVelocity + i) = -cs.velocity_max;
    hi(idx::kVelocity + i) = cs.velocity_max;
    lo(idx::kAngularVelocity + i) = -cs.angular_velocity_max_deg_s * deg;
    hi(idx::kAngularVelocity + i) = cs.angular_velocity_max_deg_s * deg;
    lo_n(idx::kVelocity + i) = -cs.terminal_velocity_max;
    hi_n(idx::kVelocity + i) = cs.terminal_velocity_max;
    lo_n(idx::kAngularVelocity + i) = -cs.terminal_angular_velocity_max;
    hi_n(idx::kAngularVelocity + i) = cs.terminal_angular_velocity_max;
  }
  for (int k = 1; k <= n; ++k) {
    const bool terminal = k == n;
    const std::vector<int> idx = stage_state_bounds(terminal, rot);
    qp::OcpQpStage& s = qp.stages[static_cast<std::size_t>(k)];
    const State& xb = out.x_bar[static_cast<std::size_t>(k)];
    for (std::size_t i = 0; i < idx.size(); ++i) {
      const auto ii = static_cast<Eigen::Index>(i);
      s.idxbx(ii) = idx[i];
      s.lbx(ii) = (terminal ? lo_n : lo)(idx[i]) - xb(idx[i]);
      s.ubx(ii) = (terminal ? hi_n : hi)(idx[i]) - xb(idx[i]);
    }
  }
  qp.x0 = State::Zero();
  qp.x0.segment<3>(idx::kVelocity) = o.initial_velocity_offset;
  return out;
}

}  // namespace cablecue::bench
