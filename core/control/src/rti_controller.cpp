#include "cablecue/control/rti_controller.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

#include "cablecue/model/force_distribution.hpp"
#include "cablecue/model/rk4.hpp"

namespace cablecue::control {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kNewtonsPerKilonewton = 1000.0;

void require(bool condition, const std::string& what) {
  if (!condition) throw std::invalid_argument("RtiController: " + what);
}

}  // namespace

RtiController::RtiController(const MachineParameters& machine, const ControllerSettings& settings)
    : machine_(machine),
      settings_(settings),
      model_(machine),
      n_(settings.horizon),
      weights_(settings.weights),
      qp_([&] {
        require(settings.horizon >= 2 && settings.horizon <= 1000, "horizon must be in [2, 1000]");
        const int nbx = 3 + (settings.rotational_workspace ? 3 : 0) + 6;
        qp::OcpQpDims dims = qp::OcpQpDims::uniform(settings.horizon, kNx, kNu, nbx, kNu, nbx);
        dims.nbx[0] = 0;  // x0 is fixed by the initial-value embedding
        return dims;
      }()),
      solver_(qp_.dims(), settings.qp),
      solution_(qp_.dims()) {
  const ControllerSettings& s = settings_;
  require(std::isfinite(s.sample_time) && s.sample_time > 0.0, "sample_time must be > 0");
  require(weights_.is_valid(), "weights must be finite, >= 0, input weight > 0");
  require((s.position_min.array() < s.position_max.array()).all(), "position_min < position_max");
  require(s.cable_force_min_kN < s.cable_force_max_kN, "cable_force_min_kN < cable_force_max_kN");
  require(s.velocity_max > 0.0 && s.angular_velocity_max_deg_s > 0.0, "velocity bounds > 0");
  require(s.terminal_velocity_max >= 0.0 && s.terminal_angular_velocity_max >= 0.0,
          "terminal bounds >= 0");

  x_ref_ = neutral_state(s.neutral_position);
  u_min_kN_.setConstant(s.cable_force_min_kN);
  u_max_kN_.setConstant(s.cable_force_max_kN);
  if (s.input_reference == InputReferenceMode::kStaticEquilibrium) {
    const ForceDistribution fd = distribute_forces(
        structure_matrix(model_, x_ref_), static_wrench(model_, x_ref_),
        Input::Constant(s.uniform_input_reference_kN * kNewtonsPerKilonewton),
        s.cable_force_min_kN * kNewtonsPerKilonewton, s.cable_force_max_kN * kNewtonsPerKilonewton);
    require(
        fd.status == ForceDistributionStatus::kFeasible,
        std::string("no static force distribution at the neutral pose: ") + to_string(fd.status));
    u_ref_kN_ = fd.forces / kNewtonsPerKilonewton;
  } else {
    u_ref_kN_.setConstant(s.uniform_input_reference_kN);
  }

  // State bounds, k = 1 … N−1, and terminal bounds at N.
  const double omega_max = s.angular_velocity_max_deg_s * kPi / 180.0;
  x_min_.setConstant(-qp::kInfiniteBound);
  x_max_.setConstant(qp::kInfiniteBound);
  x_min_.segment<3>(idx::kPosition) = s.position_min;
  x_max_.segment<3>(idx::kPosition) = s.position_max;
  for (int i = 0; i < 3; ++i) {
    const double q_max = std::sin(0.5 * s.attitude_max_deg(i) * kPi / 180.0);
    x_min_(idx::kQuaternion + 1 + i) = -q_max;
    x_max_(idx::kQuaternion + 1 + i) = q_max;
  }
  x_min_.segment<3>(idx::kVelocity).setConstant(-s.velocity_max);
  x_max_.segment<3>(idx::kVelocity).setConstant(s.velocity_max);
  x_min_.segment<3>(idx::kAngularVelocity).setConstant(-omega_max);
  x_max_.segment<3>(idx::kAngularVelocity).setConstant(omega_max);
  x_min_terminal_ = x_min_;
  x_max_terminal_ = x_max_;
  x_min_terminal_.segment<3>(idx::kVelocity).setConstant(-s.terminal_velocity_max);
  x_max_terminal_.segment<3>(idx::kVelocity).setConstant(s.terminal_velocity_max);
  x_min_terminal_.segment<3>(idx::kAngularVelocity).setConstant(-s.terminal_angular_velocity_max);
  x_max_terminal_.segment<3>(idx::kAngularVelocity).setConstant(s.terminal_angular_velocity_max);
  for (int i = 0; i < 3; ++i) bounded_states_.push_back(idx::kPosition + i);
  if (s.rotational_workspace)
    for (int i = 1; i < 4; ++i) bounded_states_.push_back(idx::kQuaternion + i);
  for (int i = 0; i < 6; ++i) bounded_states_.push_back(idx::kVelocity + i);
  for (int k = 1; k <= n_; ++k) {
    qp::OcpQpStage& st = qp_.stages[static_cast<std::size_t>(k)];
    for (std::size_t j = 0; j < bounded_states_.size(); ++j)
      st.idxbx(static_cast<Eigen::Index>(j)) = bounded_states_[j];
  }

  x_.assign(static_cast<std::size_t>(n_) + 1, x_ref_);
  u_.assign(static_cast<std::size_t>(n_), u_ref_kN_);
  y_.resize(static_cast<std::size_t>(n_));
  dydx_.resize(static_cast<std::size_t>(n_));
  dydu_.resize(static_cast<std::size_t>(n_));
  reference_.resize(kNy, n_ + 1);
  reference_.colwise() = rest_output(model_);
  initialize(x_ref_);
}

void RtiController::initialize(const State& x) {
  for (auto& xk : x_) xk = x;
  for (auto& uk : u_) uk = u_ref_kN_;
  shift_pending_ = false;
}

bool RtiController::set_reference(const Eigen::Ref<const ReferenceHorizon>& reference) {
  if (reference.cols() != n_ + 1 || !reference.allFinite()) return false;
  reference_ = reference;
  return true;
}

bool RtiController::set_neutral_position(const Vector3& position) {
  return set_references(position, settings_.input_reference, settings_.uniform_input_reference_kN);
}

bool RtiController::set_input_reference(InputReferenceMode mode, double uniform_kN) {
  return set_references(x_ref_.head<3>(), mode, uniform_kN);
}

bool RtiController::set_references(const Vector3& position, InputReferenceMode mode,
                                   double uniform_kN) {
  ControllerSettings& s = settings_;
  if (!position.allFinite() || (position.array() < s.position_min.array()).any() ||
      (position.array() > s.position_max.array()).any() || !std::isfinite(uniform_kN) ||
      uniform_kN < s.cable_force_min_kN || uniform_kN > s.cable_force_max_kN) {
    return false;
  }
  const State x_ref = neutral_state(position);
  Input u_ref_kN = Input::Constant(uniform_kN);
  if (mode == InputReferenceMode::kStaticEquilibrium) {
    const ForceDistribution fd = distribute_forces(
        structure_matrix(model_, x_ref), static_wrench(model_, x_ref),
        Input::Constant(uniform_kN * kNewtonsPerKilonewton),
        s.cable_force_min_kN * kNewtonsPerKilonewton, s.cable_force_max_kN * kNewtonsPerKilonewton);
    if (fd.status != ForceDistributionStatus::kFeasible) return false;
    u_ref_kN = fd.forces / kNewtonsPerKilonewton;
  }
  x_ref_ = x_ref;
  u_ref_kN_ = u_ref_kN;  // the gradient (built in feedback) is where x̂ and û enter
  s.neutral_position = position;
  s.input_reference = mode;
  s.uniform_input_reference_kN = uniform_kN;
  return true;
}

bool RtiController::set_weights(const CostWeights& weights) {
  if (!weights.is_valid()) return false;
  weights_ = weights;
  hessian_stale_ = true;
  return true;
}

void RtiController::prepare() {
  const double t = settings_.sample_time;
  if (shift_pending_) {
    for (int k = 0; k < n_; ++k) x_[k] = x_[k + 1];
    for (int k = 0; k + 1 < n_; ++k) u_[k] = u_[k + 1];
    x_[n_] = rk4_step(model_, x_[n_ - 1], kNewtonsPerKilonewton * u_[n_ - 1], t);
    normalize_quaternions();
    shift_pending_ = false;
  }
  State x_next;
  StateMatrix a;
  InputMatrix b;
  for (int k = 0; k < n_; ++k) {
    const Input u_newton = kNewtonsPerKilonewton * u_[k];
    rk4_step(model_, x_[k], u_newton, t, x_next, a, b);
    qp::OcpQpStage& st = qp_.stages[static_cast<std::size_t>(k)];
    st.A = a;
    st.B = kNewtonsPerKilonewton * b;
    st.b = x_next - x_[k + 1];
    output_jacobian(model_, x_[k], u_newton, y_[k], dydx_[k], dydu_[k]);
    dydu_[k] *= kNewtonsPerKilonewton;
  }
  build_cost_hessian();
  build_bounds();
}

void RtiController::build_cost_hessian() {
  const double w = 2.0 / n_;  // ½ H of (1/N) Σ ‖·‖² is (2/N) JᵀWJ
  const auto wy = weights_.output.asDiagonal();
  for (int k = 0; k < n_; ++k) {
    qp::OcpQpStage& st = qp_.stages[static_cast<std::size_t>(k)];
    const OutputStateMatrix wc = wy * dydx_[k];
    const OutputInputMatrix wd = wy * dydu_[k];
    StateMatrix q = dydx_[k].transpose() * wc;
    q.diagonal() += weights_.state;
    st.Q = w * q;
    st.S = w * (dydu_[k].transpose() * wc);
    Eigen::Matrix<double, kNu, kNu> r = dydu_[k].transpose() * wd;
    r.diagonal() += weights_.input;
    st.R = w * r;
  }
  qp::OcpQpStage& last = qp_.stages[static_cast<std::size_t>(n_)];
  last.Q.setZero();
  last.Q.diagonal() = 2.0 * weights_.terminal_state;
  hessian_stale_ = false;
}

void RtiController::build_cost_gradient() {
  const double w = 2.0 / n_;
  for (int k = 0; k < n_; ++k) {
    qp::OcpQpStage& st = qp_.stages[static_cast<std::size_t>(k)];
    const Output e = weights_.output.cwiseProduct(y_[k] - reference_.col(k));
    st.q = w * (dydx_[k].transpose() * e + weights_.state.cwiseProduct(x_[k] - x_ref_));
    st.r = w * (dydu_[k].transpose() * e + weights_.input.cwiseProduct(u_[k] - u_ref_kN_));
  }
  qp_.stages[static_cast<std::size_t>(n_)].q =
      2.0 * weights_.terminal_state.cwiseProduct(x_[n_] - x_ref_);
}

void RtiController::build_bounds() {
  for (int k = 1; k <= n_; ++k) {
    qp::OcpQpStage& st = qp_.stages[static_cast<std::size_t>(k)];
    const State& lo = k < n_ ? x_min_ : x_min_terminal_;
    const State& hi = k < n_ ? x_max_ : x_max_terminal_;
    for (std::size_t j = 0; j < bounded_states_.size(); ++j) {
      const int i = bounded_states_[j];
      st.lbx(static_cast<Eigen::Index>(j)) = lo(i) - x_[k](i);
      st.ubx(static_cast<Eigen::Index>(j)) = hi(i) - x_[k](i);
    }
  }
  for (int k = 0; k < n_; ++k) {
    qp::OcpQpStage& st = qp_.stages[static_cast<std::size_t>(k)];
    st.lbu = u_min_kN_ - u_[k];
    st.ubu = u_max_kN_ - u_[k];
  }
}

void RtiController::normalize_quaternions() {
  for (auto& xk : x_) xk.segment<4>(idx::kQuaternion).normalize();
}

FeedbackResult RtiController::iterate(const State& x0) {
  normalize_quaternions();
  shift_pending_ = false;
  prepare();
  return feedback(x0);
}

FeedbackResult RtiController::feedback(const State& x0) {
  FeedbackResult result;
  shift_pending_ = true;
  if (!x0.allFinite()) {
    result.qp_status = qp::QpStatus::kInvalidInput;
    result.used_fallback = true;
    result.u0 = kNewtonsPerKilonewton * u_[0].cwiseMax(u_min_kN_).cwiseMin(u_max_kN_);
    return result;
  }
  if (hessian_stale_) build_cost_hessian();
  build_cost_gradient();
  qp_.x0 = x0 - x_[0];
  result.qp_status = solver_.solve(qp_, solution_);
  result.qp_iterations = solution_.iterations;
  const bool usable = (result.qp_status == qp::QpStatus::kSolved ||
                       result.qp_status == qp::QpStatus::kMaxIterations) &&
                      solution_.all_finite();
  if (usable) {
    x_[0] = x0;
    for (int k = 1; k <= n_; ++k) x_[k] += solution_.x[static_cast<std::size_t>(k)];
    for (int k = 0; k < n_; ++k) {
      u_[k] = (u_[k] + solution_.u[static_cast<std::size_t>(k)])
                  .cwiseMax(u_min_kN_)
                  .cwiseMin(u_max_kN_);
    }
  } else {
    result.used_fallback = true;
  }
  result.u0 = kNewtonsPerKilonewton * u_[0].cwiseMax(u_min_kN_).cwiseMin(u_max_kN_);
  return result;
}

}  // namespace cablecue::control
