#include "maneuver/signal_tools.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace cablecue::maneuver {

double smooth_step(double x) {
  if (x <= 0.0) return 0.0;
  if (x >= 1.0) return 1.0;
  return 0.5 * (1.0 - std::cos(std::numbers::pi * x));
}

// ---------------------------------------------------------------------------------------------
// Profile

Profile::Profile(double start_value) : start_value_(start_value), end_value_(start_value) {}

Profile& Profile::append(double value, double duration_s, Shape shape) {
  if (!(duration_s > 0.0)) {  // zero-length transitions jump; no segment needed
    end_value_ = value;
    return *this;
  }
  segments_.push_back(Segment{duration_, duration_s, end_value_, value, shape});
  integral_ += 0.5 * (end_value_ + value) * duration_s;  // both shapes are point-symmetric
  duration_ += duration_s;
  end_value_ = value;
  return *this;
}

Profile& Profile::ramp_to(double value, double duration_s) {
  return append(value, duration_s, Shape::kSmooth);
}

Profile& Profile::linear_to(double value, double duration_s) {
  return append(value, duration_s, Shape::kLinear);
}

Profile& Profile::hold(double duration_s) {
  return append(end_value_, duration_s, Shape::kLinear);
}

Profile& Profile::wave(double amplitude, double period_s) {
  const double base = end_value_;
  return ramp_to(base + amplitude, period_s / 4)
      .ramp_to(base - amplitude, period_s / 2)
      .ramp_to(base, period_s / 4);
}

Profile speed_change(double from, double to, double accel, double ramp_s) {
  const double du = to - from;
  if (std::abs(du) < 0.05) return Profile();
  double a = std::copysign(accel, du);
  double hold = du / a - ramp_s;
  if (hold < 0.0) {
    a = du / ramp_s;
    hold = 0.0;
  }
  return Profile().ramp_to(a, ramp_s).hold(hold).ramp_to(0.0, ramp_s);
}

double Profile::value(double tau) const {
  if (segments_.empty() || tau <= 0.0) return segments_.empty() ? end_value_ : start_value_;
  if (tau >= duration_) return end_value_;
  const auto it = std::upper_bound(segments_.begin(), segments_.end(), tau,
                                   [](double t, const Segment& s) { return t < s.begin; });
  const Segment& s = *(it - 1);
  const double x = (tau - s.begin) / s.duration;
  const double w = s.shape == Shape::kSmooth ? smooth_step(x) : std::clamp(x, 0.0, 1.0);
  return s.from + (s.to - s.from) * w;
}

// ---------------------------------------------------------------------------------------------
// Rng

double Rng::uniform() {
  return static_cast<double>(engine_() >> 11) * 0x1.0p-53;  // 53 random bits
}

double Rng::uniform(double lo, double hi) {
  return lo + (hi - lo) * uniform();
}

int Rng::integer(int lo, int hi) {
  const int n = hi - lo + 1;
  return lo + std::min(n - 1, static_cast<int>(uniform() * n));
}

double Rng::normal() {
  if (has_spare_) {
    has_spare_ = false;
    return spare_;
  }
  const double u1 = 1.0 - uniform();  // (0, 1]
  const double u2 = uniform();
  const double r = std::sqrt(-2.0 * std::log(u1));
  const double a = 2.0 * std::numbers::pi * u2;
  spare_ = r * std::sin(a);
  has_spare_ = true;
  return r * std::cos(a);
}

// ---------------------------------------------------------------------------------------------
// Noise

namespace {

// Direct-form-I biquad (RBJ audio-EQ cookbook).
struct Biquad {
  double b0, b1, b2, a1, a2;
  double x1 = 0, x2 = 0, y1 = 0, y2 = 0;

  static Biquad make(double rate_hz, double f_hz, bool high_pass, double q) {
    const double w0 = 2.0 * std::numbers::pi * f_hz / rate_hz;
    const double c = std::cos(w0);
    const double alpha = std::sin(w0) / (2.0 * q);
    const double a0 = 1.0 + alpha;
    const double b = high_pass ? (1.0 + c) / 2.0 : (1.0 - c) / 2.0;
    const double b_mid = high_pass ? -(1.0 + c) : (1.0 - c);
    return Biquad{b / a0, b_mid / a0, b / a0, -2.0 * c / a0, (1.0 - alpha) / a0};
  }
  double step(double x) {
    const double y = b0 * x + b1 * x1 + b2 * x2 - a1 * y1 - a2 * y2;
    x2 = x1;
    x1 = x;
    y2 = y1;
    y1 = y;
    return y;
  }
};

}  // namespace

std::vector<double> band_noise(Rng& rng, std::size_t n, double rate_hz, double f_lo_hz,
                               double f_hi_hz) {
  // 2nd-order Butterworth high-pass, 4th-order Butterworth low-pass (so that derivatives of the
  // noise, e.g. angular rates from angles, stay band-limited too).
  Biquad hp = Biquad::make(rate_hz, f_lo_hz, true, 1.0 / std::numbers::sqrt2);
  Biquad lp1 = Biquad::make(rate_hz, f_hi_hz, false, 0.54119610);
  Biquad lp2 = Biquad::make(rate_hz, f_hi_hz, false, 1.30656296);
  const auto next = [&] { return lp2.step(lp1.step(hp.step(rng.normal()))); };
  const auto warm_up = static_cast<std::size_t>(std::ceil(4.0 / f_lo_hz * rate_hz));
  for (std::size_t i = 0; i < warm_up; ++i) next();
  std::vector<double> out(n);
  double sum2 = 0.0;
  for (auto& v : out) {
    v = next();
    sum2 += v * v;
  }
  if (n > 0 && sum2 > 0.0) {
    const double scale = 1.0 / std::sqrt(sum2 / static_cast<double>(n));
    for (auto& v : out) v *= scale;
  }
  return out;
}

// ---------------------------------------------------------------------------------------------
// Low-pass

LowPassFilter::LowPassFilter(double rate_hz, double cutoff_hz, double transition_hz,
                             double attenuation_db) {
  // Kaiser's design formulas for the window parameter and the length.
  const double beta = attenuation_db > 50.0 ? 0.1102 * (attenuation_db - 8.7)
                                            : 0.5842 * std::pow(attenuation_db - 21.0, 0.4) +
                                                  0.07886 * (attenuation_db - 21.0);
  const double d_omega = 2.0 * std::numbers::pi * transition_hz / rate_hz;
  int length = static_cast<int>(std::ceil((attenuation_db - 8.0) / (2.285 * d_omega))) + 1;
  if (length % 2 == 0) ++length;
  const int half = length / 2;
  const double fc = cutoff_hz / rate_hz;  // cycles per sample
  const double i0_beta = std::cyl_bessel_i(0.0, beta);
  taps_.resize(static_cast<std::size_t>(length));
  double sum = 0.0;
  for (int i = 0; i < length; ++i) {
    const double m = i - half;
    const double sinc =
        m == 0 ? 2.0 * fc : std::sin(2.0 * std::numbers::pi * fc * m) / (std::numbers::pi * m);
    const double r = m / half;
    const double window = std::cyl_bessel_i(0.0, beta * std::sqrt(1.0 - r * r)) / i0_beta;
    taps_[static_cast<std::size_t>(i)] = sinc * window;
    sum += sinc * window;
  }
  for (auto& t : taps_) t /= sum;
}

std::vector<double> LowPassFilter::apply(const std::vector<double>& x) const {
  const auto n = static_cast<std::ptrdiff_t>(x.size());
  const auto length = static_cast<std::ptrdiff_t>(taps_.size());
  const std::ptrdiff_t half = length / 2;
  std::vector<double> y(x.size(), 0.0);
  if (n == 0) return y;
  for (std::ptrdiff_t i = 0; i < n; ++i) {
    double acc = 0.0;
    for (std::ptrdiff_t k = 0; k < length; ++k) {
      const std::ptrdiff_t j = std::clamp<std::ptrdiff_t>(i + k - half, 0, n - 1);
      acc += taps_[static_cast<std::size_t>(k)] * x[static_cast<std::size_t>(j)];
    }
    y[static_cast<std::size_t>(i)] = acc;
  }
  return y;
}

// ---------------------------------------------------------------------------------------------
// Calculus

std::vector<double> derivative(const std::vector<double>& x, double dt) {
  const auto n = static_cast<std::ptrdiff_t>(x.size());
  std::vector<double> d(x.size(), 0.0);
  const auto at = [&](std::ptrdiff_t i) {
    return x[static_cast<std::size_t>(std::clamp<std::ptrdiff_t>(i, 0, n - 1))];
  };
  for (std::ptrdiff_t i = 0; i < n; ++i) {
    d[static_cast<std::size_t>(i)] =
        (-at(i + 2) + 8.0 * at(i + 1) - 8.0 * at(i - 1) + at(i - 2)) / (12.0 * dt);
  }
  return d;
}

std::vector<double> cumulative_integral(const std::vector<double>& x, double dt, double x0) {
  std::vector<double> y(x.size(), x0);
  for (std::size_t i = 1; i < x.size(); ++i) y[i] = y[i - 1] + 0.5 * dt * (x[i - 1] + x[i]);
  return y;
}

SecondOrderResponse second_order_response(const std::vector<double>& u, double dt,
                                          double natural_hz, double damping, double gain) {
  const double w = 2.0 * std::numbers::pi * natural_hz;
  const std::size_t n = u.size();
  SecondOrderResponse r{std::vector<double>(n, 0.0), std::vector<double>(n, 0.0),
                        std::vector<double>(n, 0.0)};
  const auto accel = [&](double x, double v, double input) {
    return w * w * (gain * input - x) - 2.0 * damping * w * v;
  };
  double x = 0.0;
  double v = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    r.x[i] = x;
    r.x_dot[i] = v;
    r.x_ddot[i] = accel(x, v, u[i]);
    if (i + 1 == n) break;
    const double u0 = u[i];
    const double um = 0.5 * (u[i] + u[i + 1]);
    const double u1 = u[i + 1];
    const double k1x = v, k1v = accel(x, v, u0);
    const double k2x = v + 0.5 * dt * k1v, k2v = accel(x + 0.5 * dt * k1x, k2x, um);
    const double k3x = v + 0.5 * dt * k2v, k3v = accel(x + 0.5 * dt * k2x, k3x, um);
    const double k4x = v + dt * k3v, k4v = accel(x + dt * k3x, k4x, u1);
    x += dt / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x);
    v += dt / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
  }
  return r;
}

void add_profile(std::vector<double>& channel, double rate_hz, double t0, const Profile& p) {
  const double t_end = t0 + p.duration();
  const auto first = static_cast<std::size_t>(std::max(0.0, std::ceil(t0 * rate_hz)));
  for (std::size_t i = first; i < channel.size(); ++i) {
    const double t = static_cast<double>(i) / rate_hz;
    if (t > t_end && p.end_value() == 0.0) break;
    channel[i] += p.value(t - t0);
  }
}

}  // namespace cablecue::maneuver
