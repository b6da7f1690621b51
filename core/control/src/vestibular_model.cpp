#include "cablecue/control/vestibular_model.hpp"

#include <cmath>
#include <sstream>
#include <stdexcept>

#include <Eigen/LU>
#include <unsupported/Eigen/MatrixFunctions>

namespace cablecue::control {

namespace {

void check_positive(std::string& error, const char* group, int axis, const char* name,
                    double value) {
  if (!error.empty() || (std::isfinite(value) && value > 0.0)) return;
  std::ostringstream s;
  s << group << '[' << axis << "]." << name << ": expected a finite number > 0, got " << value;
  error = s.str();
}

template <int N>
LinearChannel<N> zoh(const LinearChannel<N>& c, double dt) {
  Eigen::Matrix<double, N + 1, N + 1> m = Eigen::Matrix<double, N + 1, N + 1>::Zero();
  m.template topLeftCorner<N, N>() = c.a * dt;
  m.template topRightCorner<N, 1>() = c.b * dt;
  const Eigen::Matrix<double, N + 1, N + 1> e = m.exp();
  LinearChannel<N> d;
  d.a = e.template topLeftCorner<N, N>();
  d.b = e.template topRightCorner<N, 1>();
  d.c = c.c;
  d.d = c.d;
  return d;
}

}  // namespace

std::string PerceptionParameters::validate() const {
  std::string error;
  for (int i = 0; i < 3; ++i) {
    const CanalParameters& c = canal[static_cast<std::size_t>(i)];
    check_positive(error, "canal", i, "tau_l", c.tau_l);
    check_positive(error, "canal", i, "tau_s", c.tau_s);
    check_positive(error, "canal", i, "tau_a", c.tau_a);
  }
  for (int i = 0; i < 3; ++i) {
    const OtolithParameters& o = otolith[static_cast<std::size_t>(i)];
    check_positive(error, "otolith", i, "gain", o.gain);
    check_positive(error, "otolith", i, "tau_a", o.tau_a);
    check_positive(error, "otolith", i, "tau_l", o.tau_l);
    check_positive(error, "otolith", i, "tau_s", o.tau_s);
  }
  return error;
}

CanalChannel canal_state_space(const CanalParameters& p) {
  // x1: low-pass 1/(1 + τ_s s) of ω; z = x1 − x2: high-pass τ_L s/(1 + τ_L s) of x1 with
  // x2' = (x1 − x2)/τ_L; ω̂ = z − x3: high-pass τ_a s/(1 + τ_a s) of z with x3' = (z − x3)/τ_a.
  CanalChannel c;
  c.a << -1.0 / p.tau_s, 0.0, 0.0,         //
      1.0 / p.tau_l, -1.0 / p.tau_l, 0.0,  //
      1.0 / p.tau_a, -1.0 / p.tau_a, -1.0 / p.tau_a;
  c.b << 1.0 / p.tau_s, 0.0, 0.0;
  c.c << 1.0, -1.0, -1.0;
  c.d = 0.0;
  return c;
}

OtolithChannel otolith_state_space(const OtolithParameters& p) {
  // x1: low-pass 1/(1 + τ_s s) of f; x2' = (x1 − x2)/τ_L, and
  // K (1 + τ_a s)/(1 + τ_L s) = K (τ_a/τ_L + (1 − τ_a/τ_L)/(1 + τ_L s)) gives the output.
  OtolithChannel c;
  const double r = p.tau_a / p.tau_l;
  c.a << -1.0 / p.tau_s, 0.0,  //
      1.0 / p.tau_l, -1.0 / p.tau_l;
  c.b << 1.0 / p.tau_s, 0.0;
  c.c << p.gain * r, p.gain * (1.0 - r);
  c.d = 0.0;
  return c;
}

CanalChannel discretise_zoh(const CanalChannel& continuous, double dt) {
  return zoh(continuous, dt);
}

OtolithChannel discretise_zoh(const OtolithChannel& continuous, double dt) {
  return zoh(continuous, dt);
}

VestibularModel::VestibularModel(const PerceptionParameters& parameters, double sample_time)
    : parameters_(parameters), sample_time_(sample_time) {
  std::string error = parameters.validate();
  if (error.empty() && !(std::isfinite(sample_time) && sample_time > 0.0)) {
    std::ostringstream s;
    s << "vestibular model: sample time: expected a finite number > 0, got " << sample_time;
    error = s.str();
  }
  if (!error.empty()) throw std::invalid_argument("perception: " + error);
  for (std::size_t i = 0; i < 3; ++i) {
    canal_c_[i] = canal_state_space(parameters.canal[i]);
    canal_d_[i] = discretise_zoh(canal_c_[i], sample_time);
    canal_rest_[i] = -canal_c_[i].a.partialPivLu().solve(canal_c_[i].b);
    otolith_c_[i] = otolith_state_space(parameters.otolith[i]);
    otolith_d_[i] = discretise_zoh(otolith_c_[i], sample_time);
    otolith_rest_[i] = -otolith_c_[i].a.partialPivLu().solve(otolith_c_[i].b);
    if (canal_d_[i].d != 0.0 || otolith_d_[i].d != 0.0)
      throw std::logic_error("vestibular model: a channel has feed-through");
    const int ic = 3 * static_cast<int>(i), io = 9 + 2 * static_cast<int>(i);
    system_.a.block<3, 3>(ic, ic) = canal_d_[i].a;
    system_.b.block<3, 1>(ic, 3 + static_cast<int>(i)) = canal_d_[i].b;
    system_.c.block<1, 3>(3 + static_cast<int>(i), ic) = canal_d_[i].c;
    system_.a.block<2, 2>(io, io) = otolith_d_[i].a;
    system_.b.block<2, 1>(io, static_cast<int>(i)) = otolith_d_[i].b;
    system_.c.block<1, 2>(static_cast<int>(i), io) = otolith_d_[i].c;
  }
}

VestibularVector flatten(const VestibularState& state) noexcept {
  VestibularVector w;
  for (int i = 0; i < 3; ++i) {
    w.segment<3>(3 * i) = state.canal.col(i);
    w.segment<2>(9 + 2 * i) = state.otolith.col(i);
  }
  return w;
}

VestibularState unflatten(const VestibularVector& w) noexcept {
  VestibularState state;
  for (int i = 0; i < 3; ++i) {
    state.canal.col(i) = w.segment<3>(3 * i);
    state.otolith.col(i) = w.segment<2>(9 + 2 * i);
  }
  return state;
}

VestibularState VestibularModel::rest_state(const Output& y) const noexcept {
  VestibularState s;
  for (int i = 0; i < 3; ++i) {
    s.otolith.col(i) = otolith_rest_[static_cast<std::size_t>(i)] * y(i);
    s.canal.col(i) = canal_rest_[static_cast<std::size_t>(i)] * y(3 + i);
  }
  return s;
}

Output VestibularModel::step(VestibularState& state, const Output& y) const noexcept {
  Output perceived;
  for (int i = 0; i < 3; ++i) {
    const OtolithChannel& o = otolith_d_[static_cast<std::size_t>(i)];
    const double f = y(i);
    perceived(i) = o.c.dot(state.otolith.col(i)) + o.d * f;
    state.otolith.col(i) = o.a * state.otolith.col(i) + o.b * f;
    const CanalChannel& c = canal_d_[static_cast<std::size_t>(i)];
    const double w = y(3 + i);
    perceived(3 + i) = c.c.dot(state.canal.col(i)) + c.d * w;
    state.canal.col(i) = c.a * state.canal.col(i) + c.b * w;
  }
  return perceived;
}

}  // namespace cablecue::control
