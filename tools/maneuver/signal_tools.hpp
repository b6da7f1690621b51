#pragma once
/// @file
/// Building blocks of the maneuver generator: smooth time profiles, seeded band-limited noise,
/// the 10 Hz zero-phase low-pass, numerical derivatives and a second-order (suspension) response.
/// Everything works on uniformly sampled signals held in std::vector<double>; this is offline
/// code (file generation), not part of the control cycle.

#include <cstddef>
#include <cstdint>
#include <random>
#include <vector>

namespace cablecue::maneuver {

/// Band limit of every generated signal (paper §4.3): the low-pass passes 0 … 8 Hz, is at −6 dB
/// at 10 Hz and attenuates by at least 80 dB from 12 Hz on.
inline constexpr double kBandwidthHz = 10.0;
inline constexpr double kStopbandHz = 12.0;
inline constexpr double kStandardGravity = 9.81;  ///< |g| of docs/conventions.md, m/s²

/// Raised-cosine step: 0 for x ≤ 0, 1 for x ≥ 1, (1 − cos πx)/2 in between (C¹, area ½ on [0, 1]).
double smooth_step(double x);

/// A scalar time profile built from consecutive segments starting at τ = 0. Before τ = 0 it has its
/// start value, after the last segment it holds its end value. Its exact integral is known, which
/// lets planners book-keep speeds and headings without integrating numerically.
class Profile {
 public:
  explicit Profile(double start_value = 0.0);

  /// Raised-cosine transition from the current value to `value` over `duration_s`.
  Profile& ramp_to(double value, double duration_s);
  /// Straight-line transition from the current value to `value` over `duration_s`.
  Profile& linear_to(double value, double duration_s);
  /// Keeps the current value for `duration_s`.
  Profile& hold(double duration_s);
  /// One C¹ wave about the current value, ≈ a sine period: up by `amplitude`, down by it, back
  /// (raised-cosine pieces of period/4, period/2, period/4). Adds nothing to the integral.
  Profile& wave(double amplitude, double period_s);

  double duration() const { return duration_; }
  double start_value() const { return start_value_; }
  double end_value() const { return end_value_; }
  /// ∫ value(τ) dτ over [0, duration()].
  double integral() const { return integral_; }
  /// Value at τ seconds after the profile's start.
  double value(double tau) const;

 private:
  enum class Shape { kSmooth, kLinear };
  struct Segment {
    double begin;
    double duration;
    double from;
    double to;
    Shape shape;
  };
  Profile& append(double value, double duration_s, Shape shape);

  std::vector<Segment> segments_;
  double start_value_;
  double end_value_;
  double duration_ = 0.0;
  double integral_ = 0.0;
};

/// Adds profile `p`, starting at t0 (s), onto `channel` sampled at `rate_hz`: samples before t0
/// are untouched; once the profile has ended it keeps adding its end value (unless that is 0).
void add_profile(std::vector<double>& channel, double rate_hz, double t0, const Profile& p);

/// Acceleration profile changing a speed from `from` to `to`: raised-cosine ramps of `ramp_s` to
/// ±accel, a hold, and back to zero; its integral is exactly to − from. Gentler (no hold) when the
/// change is too small for the ramps at full acceleration; empty below 0.05 m/s.
Profile speed_change(double from, double to, double accel, double ramp_s);

/// Deterministic pseudo-random source. std::mt19937_64's sequence is fixed by the C++ standard; the
/// uniform and normal transforms are written here (the standard library's distributions are not
/// portable), so a seed gives the same files with every compiler.
class Rng {
 public:
  explicit Rng(std::uint64_t seed) : engine_(seed) {}

  double uniform();                      ///< [0, 1)
  double uniform(double lo, double hi);  ///< [lo, hi)
  double normal();                       ///< standard normal (Box–Muller)
  double sign() { return uniform() < 0.5 ? -1.0 : 1.0; }
  int integer(int lo, int hi);  ///< uniform in [lo, hi]

 private:
  std::mt19937_64 engine_;
  double spare_ = 0.0;
  bool has_spare_ = false;
};

/// Gaussian noise of unit RMS over the returned n samples, band-passed between f_lo and f_hi
/// (2nd-order Butterworth high-pass, 4th-order low-pass, run over a discarded warm-up first).
std::vector<double> band_noise(Rng& rng, std::size_t n, double rate_hz, double f_lo_hz,
                               double f_hi_hz);

/// Linear-phase FIR low-pass (Kaiser-windowed sinc, unit DC gain) applied without delay.
class LowPassFilter {
 public:
  /// cutoff_hz is the −6 dB point; the response falls from 1 at cutoff − transition/2 to the
  /// stopband attenuation at cutoff + transition/2.
  explicit LowPassFilter(double rate_hz, double cutoff_hz = kBandwidthHz,
                         double transition_hz = 2.0 * (kStopbandHz - kBandwidthHz),
                         double attenuation_db = 80.0);

  /// Zero-phase filtering; samples beyond either end are taken equal to the end sample.
  std::vector<double> apply(const std::vector<double>& x) const;
  const std::vector<double>& taps() const { return taps_; }

 private:
  std::vector<double> taps_;
};

/// dx/dt by the 5-point central difference (4th order); the grid is extended by its end values.
std::vector<double> derivative(const std::vector<double>& x, double dt);

/// x0 + ∫ x dt by the trapezoidal rule.
std::vector<double> cumulative_integral(const std::vector<double>& x, double dt, double x0);

/// Response of x'' + 2ζω x' + ω² x = ω² k u(t) from rest, with u linear between samples (RK4).
struct SecondOrderResponse {
  std::vector<double> x;
  std::vector<double> x_dot;
  std::vector<double> x_ddot;
};
SecondOrderResponse second_order_response(const std::vector<double>& u, double dt,
                                          double natural_hz, double damping, double gain);

}  // namespace cablecue::maneuver
