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
static_assert(kNx + kVestibularStates == qp::kPerceptionNx,
              "the perceived objective's QP has the solver's second compile-time size");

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
      perceived_(settings.objective == Objective::kPerceived),
      vestibular_(settings.perception.parameters, settings.sample_time),
      vs_(vestibular_.discrete_system()),
      qp_([&] {
        require(settings.horizon >= 2 && settings.horizon <= 1000, "horizon must be in [2, 1000]");
        const int nbx = 3 + (settings.rotational_workspace ? 3 : 0) + 6;
        const int nx = kNx + (settings.objective == Objective::kPerceived ? kVestibularStates : 0);
        qp::OcpQpDims dims = qp::OcpQpDims::uniform(settings.horizon, nx, kNu, nbx, kNu, nbx);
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
  const PerceptionSettings& ps = s.perception;
  require(ps.weight.allFinite() && (ps.weight.array() >= 0.0).all(),
          "perception.weight must be finite and >= 0");
  require(std::isfinite(ps.physical_weight) && ps.physical_weight >= 0.0,
          "perception.physical_weight must be finite and >= 0");
  require(std::isfinite(ps.state_weight) && ps.state_weight > 0.0,
          "perception.state_weight must be finite and > 0");
  perceived_hessian_ = vs_.c.transpose() * ps.weight.asDiagonal() * vs_.c;
  // Terminal cost: the perceived error a vestibular-state deviation δw at N still causes after
  // the horizon when it decays freely, Σ_j ‖C_v A_vʲ δw‖²_Wp = δwᵀ P δw with
  // P = A_vᵀ P A_v + C_vᵀ W_p C_v (by doubling: P ← P + Aᵀ P A, A ← A², from P = C_vᵀW_pC_v).
  {
    Eigen::Matrix<double, kVestibularStates, kVestibularStates> p = perceived_hessian_, a = vs_.a;
    for (int i = 0; i < 64 && a.cwiseAbs().maxCoeff() > 1e-12; ++i) {
      p += a.transpose() * p * a;
      a = a * a;
    }
    perceived_terminal_hessian_ = p;
  }
  perceived_hessian_.diagonal().array() += ps.state_weight;
  perceived_terminal_hessian_.diagonal().array() += ps.state_weight;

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
  w_.assign(static_cast<std::size_t>(n_) + 1, VestibularVector::Zero());
  w_bar_.assign(static_cast<std::size_t>(n_) + 1, VestibularVector::Zero());
  if (perceived_) set_perception_blocks();
  initialize(x_ref_);
}

void RtiController::set_perception_blocks() {
  // The QP's data start at zero (OcpQp), so the zero blocks of [x; w] (A's x rows in w, b's w
  // rows, Q's and S's x–w and u–w couplings: C_v has no feed-through) need no writing.
  constexpr int nw = kVestibularStates;
  const double w = 2.0 / n_;
  for (int k = 0; k < n_; ++k) {
    qp::OcpQpStage& st = qp_.stages[static_cast<std::size_t>(k)];
    st.A.bottomRightCorner<nw, nw>() = vs_.a;
    st.Q.bottomRightCorner<nw, nw>() = w * perceived_hessian_;
  }
  // The perceived output at N is the last one the inputs reach (through y_{N−1}).
  qp_.stages[static_cast<std::size_t>(n_)].Q.bottomRightCorner<nw, nw>() =
      w * perceived_terminal_hessian_;
}

void RtiController::initialize(const State& x) {
  for (auto& xk : x_) xk = x;
  for (auto& uk : u_) uk = u_ref_kN_;
  shift_pending_ = false;
  // The rider and the reference start at rest (the models are linear: only their difference
  // enters the perceived error).
  const Output y_rest = rest_output(model_);
  w_platform_ = flatten(vestibular_.rest_state(y_rest));
  w_reference_ = w_platform_;
  w_platform_previous_ = w_platform_;
  w_reference_previous_ = w_platform_;
  for (auto& wk : w_) wk = w_platform_;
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
  if (perceived_) w_[0] = w_platform_;
  for (int k = 0; k < n_; ++k) {
    const Input u_newton = kNewtonsPerKilonewton * u_[k];
    rk4_step(model_, x_[k], u_newton, t, x_next, a, b);
    qp::OcpQpStage& st = qp_.stages[static_cast<std::size_t>(k)];
    output_jacobian(model_, x_[k], u_newton, y_[k], dydx_[k], dydu_[k]);
    dydu_[k] *= kNewtonsPerKilonewton;
    if (!perceived_) {
      st.A = a;
      st.B = kNewtonsPerKilonewton * b;
      st.b = x_next - x_[k + 1];
      continue;
    }
    // [x; w]: the models are linear, so w is rolled forward over the trajectory's outputs
    // from the rider's state and its defect is zero.
    // The constant blocks (A_v, the zeros) were written at set-up.
    constexpr int nw = kVestibularStates;
    w_[k + 1] = vs_.a * w_[k] + vs_.b * y_[k];
    st.A.topLeftCorner<kNx, kNx>() = a;
    st.A.bottomLeftCorner<nw, kNx>() = vs_.b * dydx_[k];
    st.B.topRows<kNx>() = kNewtonsPerKilonewton * b;
    st.B.bottomRows<nw>() = vs_.b * dydu_[k];
    st.b.head<kNx>() = x_next - x_[k + 1];
  }
  build_cost_hessian();
  build_bounds();
}

Output RtiController::physical_output_weight() const {
  return perceived_ ? Output(settings_.perception.physical_weight * weights_.output)
                    : weights_.output;
}

void RtiController::build_cost_hessian() {
  const double w = 2.0 / n_;  // ½ H of (1/N) Σ ‖·‖² is (2/N) JᵀWJ
  const Output wy_diag = physical_output_weight();
  const auto wy = wy_diag.asDiagonal();
  for (int k = 0; k < n_; ++k) {
    qp::OcpQpStage& st = qp_.stages[static_cast<std::size_t>(k)];
    const OutputStateMatrix wc = wy * dydx_[k];
    const OutputInputMatrix wd = wy * dydu_[k];
    StateMatrix q = dydx_[k].transpose() * wc;
    q.diagonal() += weights_.state;
    Eigen::Matrix<double, kNu, kNu> r = dydu_[k].transpose() * wd;
    r.diagonal() += weights_.input;
    st.R = w * r;
    if (!perceived_) {
      st.Q = w * q;
      st.S = w * (dydu_[k].transpose() * wc);
      continue;
    }
    // The w blocks are constant (set_perception_blocks()); only the x and u parts change.
    st.Q.topLeftCorner<kNx, kNx>() = w * q;
    st.S.leftCols<kNx>() = w * (dydu_[k].transpose() * wc);
  }
  qp::OcpQpStage& last = qp_.stages[static_cast<std::size_t>(n_)];
  last.Q.topLeftCorner<kNx, kNx>().setZero();
  last.Q.diagonal().head<kNx>() = 2.0 * weights_.terminal_state;
  hessian_stale_ = false;
}

void RtiController::build_cost_gradient() {
  const double w = 2.0 / n_;
  const Output wy = physical_output_weight();
  constexpr int nw = kVestibularStates;
  if (perceived_) propagate_reference_perception();
  for (int k = 0; k < n_; ++k) {
    qp::OcpQpStage& st = qp_.stages[static_cast<std::size_t>(k)];
    const Output e = wy.cwiseProduct(y_[k] - reference_.col(k));
    st.q.head<kNx>() = w * (dydx_[k].transpose() * e + weights_.state.cwiseProduct(x_[k] - x_ref_));
    st.r = w * (dydu_[k].transpose() * e + weights_.input.cwiseProduct(u_[k] - u_ref_kN_));
    if (perceived_) st.q.tail<nw>() = w * (perceived_hessian_ * (w_[k] - w_bar_[k]));
  }
  qp::OcpQpStage& last = qp_.stages[static_cast<std::size_t>(n_)];
  last.q.head<kNx>() = 2.0 * weights_.terminal_state.cwiseProduct(x_[n_] - x_ref_);
  if (perceived_) last.q.tail<nw>() = w * (perceived_terminal_hessian_ * (w_[n_] - w_bar_[n_]));
}

void RtiController::propagate_reference_perception() {
  w_bar_[0] = w_reference_;
  for (int k = 0; k < n_; ++k) w_bar_[k + 1] = vs_.a * w_bar_[k] + vs_.b * reference_.col(k);
}

void RtiController::advance_perception(const Output& y_platform) {
  w_platform_previous_ = w_platform_;
  w_reference_previous_ = w_reference_;
  w_platform_ = vs_.a * w_platform_ + vs_.b * y_platform;
  w_reference_ = vs_.a * w_reference_ + vs_.b * reference_.col(0);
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
  // The same sample again: the vestibular states go back to where this sample's feedback found
  // them.
  w_platform_ = w_platform_previous_;
  w_reference_ = w_reference_previous_;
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
    advance_perception(y_[0]);  // no measured output: the linearisation's
    return result;
  }
  if (hessian_stale_) build_cost_hessian();
  build_cost_gradient();
  qp_.x0.head<kNx>() = x0 - x_[0];
  if (perceived_) qp_.x0.tail<kVestibularStates>() = w_platform_ - w_[0];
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
  advance_perception(output(model_, x0, result.u0));
  return result;
}

}  // namespace cablecue::control
