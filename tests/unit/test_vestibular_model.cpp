// The vestibular models of core/control/include/cablecue/control/vestibular_model.hpp against
// their transfer functions, computed independently of the state-space code: step responses by
// partial fractions, frequency responses by evaluating H(jω), DC gains, the discretisation
// against a fine RK4 integration, parameter validation, and an allocation-free step.
#include <gtest/gtest.h>

#include <cmath>
#include <complex>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <vector>

#include "../support/allocation_counter.hpp"
#include "cablecue/control/vestibular_model.hpp"

namespace {

using cablecue::Output;
using cablecue::control::CanalChannel;
using cablecue::control::CanalParameters;
using cablecue::control::OtolithChannel;
using cablecue::control::OtolithParameters;
using cablecue::control::PerceptionParameters;
using cablecue::control::VestibularModel;
using cablecue::control::VestibularState;

constexpr double kPi = std::numbers::pi;

/// Parameters that differ per axis (axis 0 the defaults), so that a mixed-up axis shows.
PerceptionParameters per_axis_parameters() {
  PerceptionParameters p;
  p.canal[1] = {4.0, 0.01, 60.0};
  p.canal[2] = {7.5, 0.002, 100.0};
  p.otolith[1] = {0.8, 10.0, 4.0, 0.3};
  p.otolith[2] = {1.2, 20.0, 8.0, 1.1};
  return p;
}

/// Inverse Laplace transform of g · N(s) / Π_i (s + p_i) with distinct p_i, by partial
/// fractions: y(t) = g Σ_i N(−p_i) / Π_{j≠i} (p_j − p_i) · e^{−p_i t}.
template <class Numerator>
double inverse_laplace(double g, Numerator numerator, const std::vector<double>& poles, double t) {
  double y = 0.0;
  for (std::size_t i = 0; i < poles.size(); ++i) {
    double den = 1.0;
    for (std::size_t j = 0; j < poles.size(); ++j)
      if (j != i) den *= poles[j] - poles[i];
    y += numerator(-poles[i]) / den * std::exp(-poles[i] * t);
  }
  return g * y;
}

/// Unit step response of the canal: H(s)/s = (1/τ_s) s / ((s + 1/τ_a)(s + 1/τ_L)(s + 1/τ_s)).
double canal_step(const CanalParameters& p, double t) {
  return inverse_laplace(
      1.0 / p.tau_s, [](double s) { return s; }, {1.0 / p.tau_a, 1.0 / p.tau_l, 1.0 / p.tau_s}, t);
}

/// Unit step response of the otolith:
/// H(s)/s = K τ_a/(τ_L τ_s) · (s + 1/τ_a) / (s (s + 1/τ_L)(s + 1/τ_s)).
double otolith_step(const OtolithParameters& p, double t) {
  return inverse_laplace(
      p.gain * p.tau_a / (p.tau_l * p.tau_s), [&](double s) { return s + 1.0 / p.tau_a; },
      {0.0, 1.0 / p.tau_l, 1.0 / p.tau_s}, t);
}

std::complex<double> canal_h(const CanalParameters& p, double w) {
  const std::complex<double> s(0.0, w);
  return (p.tau_a * s) / (1.0 + p.tau_a * s) * (p.tau_l * s) / (1.0 + p.tau_l * s) /
         (1.0 + p.tau_s * s);
}

std::complex<double> otolith_h(const OtolithParameters& p, double w) {
  const std::complex<double> s(0.0, w);
  return p.gain * (1.0 + p.tau_a * s) / ((1.0 + p.tau_l * s) * (1.0 + p.tau_s * s));
}

TEST(VestibularModel, DefaultsAreTelbanCardullo2005) {
  const PerceptionParameters p;
  EXPECT_EQ(p.validate(), "");
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(p.canal[i].tau_l, 5.73);
    EXPECT_EQ(p.canal[i].tau_s, 0.005);
    EXPECT_EQ(p.canal[i].tau_a, 80.0);
    EXPECT_EQ(p.otolith[i].gain, 0.4);
    EXPECT_EQ(p.otolith[i].tau_a, 13.2);
    EXPECT_EQ(p.otolith[i].tau_l, 5.33);
    EXPECT_EQ(p.otolith[i].tau_s, 0.66);
  }
}

// (a) ZOH is exact for a step: the discrete model's samples equal the analytic step response
// up to rounding accumulated over the steps.
TEST(VestibularModel, StepResponseMatchesPartialFractions) {
  const PerceptionParameters p = per_axis_parameters();
  const double dt = 0.01;
  const VestibularModel model(p, dt);
  VestibularState state;  // at rest: zero
  const Output u = Output::Ones();
  const std::vector<int> checks = {0, 1, 2, 7, 50, 300, 1000, 2500, 6000, 12000};
  int next = 0;
  for (int k = 0; k <= checks.back(); ++k) {
    const Output y = model.step(state, u);  // ŷ(t_k), t_k = k dt
    if (k != checks[static_cast<std::size_t>(next)]) continue;
    ++next;
    const double t = k * dt;
    for (int i = 0; i < 3; ++i) {
      const double f = otolith_step(p.otolith[i], t), w = canal_step(p.canal[i], t);
      // Relative 1e-9, with an absolute floor for the zero crossings (the responses are O(1)).
      EXPECT_NEAR(y(i), f, 1e-9 * std::abs(f) + 1e-11) << "otolith axis " << i << " t " << t;
      EXPECT_NEAR(y(3 + i), w, 1e-9 * std::abs(w) + 1e-11) << "canal axis " << i << " t " << t;
    }
  }
  EXPECT_EQ(next, static_cast<int>(checks.size()));
}

// (b) Steady-state sinusoidal response against |H(jω)| and ∠H(jω).
TEST(VestibularModel, SinusoidalResponseMatchesFrequencyResponse) {
  const PerceptionParameters p = per_axis_parameters();
  const double dt = 2.5e-4;
  const VestibularModel model(p, dt);
  // Tolerance: the model is exact for the staircase input it is given; against the continuous
  // sine that staircase (sampled at the interval midpoints, so without delay) differs by the
  // factor sinc(ω dt/2) (1 − 4e-7 at 2 Hz) and by images at m/dt ± f of amplitude ≈ f·dt/|m|,
  // attenuated by |H(2π m/dt)| ≈ dt/(2π |m| τ_s) (the canal's lag) and aliased onto f when the
  // output is sampled: in all ≈ f dt²/(2 τ_s) ≈ 3e-5 of |H| (rad in phase) for the canal with
  // τ_s = 2 ms at 2 Hz (at dt = 1 ms it was a measured 5e-4). 2e-4 is above that and well below
  // what a 20 % change of τ_s does to the phase at 2 Hz (≈ 1.3e-2 rad).
  const double tol = 2e-4;
  for (double hz : {0.05, 0.5, 2.0}) {
    const double w = 2.0 * kPi * hz;
    const int period = static_cast<int>(std::lround(1.0 / (hz * dt)));
    // The slowest pole is τ_a = 100 s (canal axis 2): 15 τ_a lets its transient decay to e^−15.
    const int settle = static_cast<int>(1500.0 / dt);
    const int periods = std::max(1, static_cast<int>(std::ceil(40.0 * hz)));
    VestibularState state;
    std::array<double, 6> a{}, b{};
    const int total = settle + periods * period;
    for (int k = 0; k < total; ++k) {
      const double t = k * dt;
      const Output u = Output::Constant(std::sin(w * (t + 0.5 * dt)));
      const Output y = model.step(state, u);
      if (k < settle) continue;
      for (int c = 0; c < 6; ++c) {
        a[c] += y(c) * std::sin(w * t);
        b[c] += y(c) * std::cos(w * t);
      }
    }
    const double m = static_cast<double>(periods * period);
    for (int c = 0; c < 6; ++c) {
      const double sa = 2.0 * a[c] / m, sb = 2.0 * b[c] / m;  // y ≈ sa sin ωt + sb cos ωt
      const std::complex<double> h =
          c < 3 ? otolith_h(p.otolith[c], w) : canal_h(p.canal[c - 3], w);
      const double gain = std::hypot(sa, sb), phase = std::atan2(sb, sa);
      EXPECT_NEAR(gain, std::abs(h), tol * std::abs(h)) << "channel " << c << " at " << hz << " Hz";
      EXPECT_NEAR(std::remainder(phase - std::arg(h), 2.0 * kPi), 0.0, tol)
          << "channel " << c << " at " << hz << " Hz";
    }
  }
}

// (c) DC gains: the canals sense no constant rate, the otoliths K times a constant force; the
// rest state is the equilibrium that keeps them there.
TEST(VestibularModel, DcGainsAndRestState) {
  const PerceptionParameters p = per_axis_parameters();
  const VestibularModel model(p, 0.005);
  for (int i = 0; i < 3; ++i) {
    const CanalChannel& cc = model.canal_continuous(i);
    const OtolithChannel& oc = model.otolith_continuous(i);
    EXPECT_NEAR(cc.d - cc.c * cc.a.inverse() * cc.b, 0.0, 1e-12) << "axis " << i;
    EXPECT_NEAR(oc.d - oc.c * oc.a.inverse() * oc.b, p.otolith[i].gain, 1e-12) << "axis " << i;
    const CanalChannel& cd = model.canal_discrete(i);
    const OtolithChannel& od = model.otolith_discrete(i);
    EXPECT_NEAR(cd.d + cd.c * (Eigen::Matrix3d::Identity() - cd.a).inverse() * cd.b, 0.0, 1e-9);
    EXPECT_NEAR(od.d + od.c * (Eigen::Matrix2d::Identity() - od.a).inverse() * od.b,
                p.otolith[i].gain, 1e-9);
  }
  Output rest;
  rest << 0.3, -1.5, -9.81, 0.2, -0.1, 0.05;
  VestibularState state = model.rest_state(rest);
  for (int k = 0; k < 1000; ++k) {
    const Output y = model.step(state, rest);
    for (int i = 0; i < 3; ++i) {
      EXPECT_NEAR(y(i), p.otolith[i].gain * rest(i), 1e-9) << "k " << k;
      EXPECT_NEAR(y(3 + i), 0.0, 1e-9) << "k " << k;
    }
  }
  // From zero, a constant input ends there too (after 20 of the slowest time constant, 100 s).
  VestibularState from_zero;
  Output y;
  for (int k = 0; k < static_cast<int>(2000.0 / 0.005); ++k) y = model.step(from_zero, rest);
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(y(i), p.otolith[i].gain * rest(i), 1e-6);
    EXPECT_NEAR(y(3 + i), 0.0, 1e-6);
  }
}

/// x(dt) of x' = A x + B u, u constant, by RK4 with `n` substeps.
template <int N>
Eigen::Matrix<double, N, 1> rk4(const cablecue::control::LinearChannel<N>& c,
                                Eigen::Matrix<double, N, 1> x, double u, double dt, int n) {
  const double h = dt / n;
  auto f = [&](const Eigen::Matrix<double, N, 1>& v) -> Eigen::Matrix<double, N, 1> {
    return c.a * v + c.b * u;
  };
  for (int k = 0; k < n; ++k) {
    const auto k1 = f(x), k2 = f(x + 0.5 * h * k1), k3 = f(x + 0.5 * h * k2), k4 = f(x + h * k3);
    x += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
  }
  return x;
}

template <int N>
void expect_discretisation(const cablecue::control::LinearChannel<N>& continuous,
                           const cablecue::control::LinearChannel<N>& discrete, double dt) {
  using V = Eigen::Matrix<double, N, 1>;
  for (int j = 0; j < N; ++j) {
    const V column = rk4<N>(continuous, V(V::Unit(j)), 0.0, dt, 4000);
    EXPECT_LT((discrete.a.col(j) - column).cwiseAbs().maxCoeff(), 1e-12) << "A_d column " << j;
  }
  const V b = rk4<N>(continuous, V(V::Zero()), 1.0, dt, 4000);
  EXPECT_LT((discrete.b - b).cwiseAbs().maxCoeff(), 1e-12) << "B_d";
  EXPECT_EQ(discrete.c, continuous.c);
  EXPECT_EQ(discrete.d, continuous.d);
}

// (d) exp of the augmented matrix against an independent integration over one sample.
TEST(VestibularModel, DiscretisationMatchesFineIntegration) {
  const PerceptionParameters p = per_axis_parameters();
  for (double dt : {0.001, 0.01, 0.05}) {
    const VestibularModel model(p, dt);
    EXPECT_EQ(model.sample_time(), dt);
    for (int i = 0; i < 3; ++i) {
      SCOPED_TRACE(testing::Message() << "dt " << dt << " axis " << i);
      expect_discretisation(model.canal_continuous(i), model.canal_discrete(i), dt);
      expect_discretisation(model.otolith_continuous(i), model.otolith_discrete(i), dt);
    }
  }
}

// (e) Every time constant and gain must be finite and > 0; the error names it.
TEST(VestibularModel, RejectsInvalidParameters) {
  const double bad[] = {0.0, -1.0, std::numeric_limits<double>::quiet_NaN(),
                        std::numeric_limits<double>::infinity()};
  struct Field {
    const char* name;
    double* (*get)(PerceptionParameters&);
  };
  const Field fields[] = {
      {"canal[1].tau_l", [](PerceptionParameters& p) { return &p.canal[1].tau_l; }},
      {"canal[0].tau_s", [](PerceptionParameters& p) { return &p.canal[0].tau_s; }},
      {"canal[2].tau_a", [](PerceptionParameters& p) { return &p.canal[2].tau_a; }},
      {"otolith[0].gain", [](PerceptionParameters& p) { return &p.otolith[0].gain; }},
      {"otolith[2].tau_a", [](PerceptionParameters& p) { return &p.otolith[2].tau_a; }},
      {"otolith[1].tau_l", [](PerceptionParameters& p) { return &p.otolith[1].tau_l; }},
      {"otolith[1].tau_s", [](PerceptionParameters& p) { return &p.otolith[1].tau_s; }},
  };
  for (const Field& field : fields) {
    for (double v : bad) {
      PerceptionParameters p;
      *field.get(p) = v;
      const std::string error = p.validate();
      EXPECT_NE(error.find(field.name), std::string::npos) << error;
      EXPECT_THROW(VestibularModel(p, 0.01), std::invalid_argument) << field.name << " = " << v;
    }
  }
  for (double dt : bad)
    EXPECT_THROW(VestibularModel(PerceptionParameters{}, dt), std::invalid_argument);
  EXPECT_NO_THROW(VestibularModel(PerceptionParameters{}, 0.01));
}

TEST(VestibularModel, StepDoesNotAllocate) {
  const VestibularModel model(PerceptionParameters{}, 0.01);
  VestibularState state;
  Output sum = Output::Zero();
  {
    const cablecue::testing::AllocationCounter counter;
    for (int k = 0; k < 1000; ++k) sum += model.step(state, Output::Constant(std::sin(0.01 * k)));
    EXPECT_EQ(counter.count(), 0u);
  }
  EXPECT_TRUE(sum.allFinite());
}

}  // namespace
