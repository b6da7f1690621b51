#include "maneuver/helicopter_track.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>

namespace cablecue::maneuver {

namespace {

// Same fade as the car: random parts are zero for the first and last second.
double fade(double t, double end) {
  return smooth_step((t - 1.0) / 1.5) * smooth_step((end - 1.0 - t) / 1.5);
}

}  // namespace

HelicopterParameters HelicopterParameters::ideal() {
  HelicopterParameters p;
  p.vibration_accel_x = p.vibration_accel_y = p.vibration_accel_z = p.vibration_rate = 0.0;
  p.correction_accel_rms = p.correction_yaw_rms = p.correction_heave_rms = 0.0;
  p.turbulence_attitude_rms = p.turbulence_heave_rms = 0.0;
  return p;
}

HelicopterTrack::HelicopterTrack(double duration_s, double rate_hz, double initial_speed,
                                 const HelicopterParameters& params, std::uint64_t noise_seed)
    : rate_hz_(rate_hz), initial_speed_(initial_speed), params_(params), noise_seed_(noise_seed) {
  const auto n = static_cast<std::size_t>(std::floor(duration_s * rate_hz + 1e-9)) + 1;
  for (auto* c : {&forward_, &sideways_, &vertical_, &yaw_rate_, &turbulence_, &vibration_}) {
    c->assign(n, 0.0);
  }
}

void HelicopterTrack::add(std::vector<double>& channel, double t0, const Profile& p) {
  add_profile(channel, rate_hz_, t0, p);
}

void HelicopterTrack::add_forward(double t0, const Profile& p) {
  add(forward_, t0, p);
}
void HelicopterTrack::add_sideways(double t0, const Profile& p) {
  add(sideways_, t0, p);
}
void HelicopterTrack::add_vertical(double t0, const Profile& p) {
  add(vertical_, t0, p);
}
void HelicopterTrack::add_yaw_rate(double t0, const Profile& p) {
  add(yaw_rate_, t0, p);
}
void HelicopterTrack::add_turbulence(double t0, const Profile& p) {
  add(turbulence_, t0, p);
}
void HelicopterTrack::add_vibration(double t0, const Profile& p) {
  add(vibration_, t0, p);
}

VehicleMotion HelicopterTrack::motion() const {
  const std::size_t n = size();
  const double dt = 1.0 / rate_hz_;
  const double end = static_cast<double>(n - 1) * dt;
  const HelicopterParameters& p = params_;
  Rng rng(noise_seed_);
  // Draw order is fixed: every noise is drawn even when its level is zero.
  const std::vector<double> corr_x = band_noise(rng, n, rate_hz_, 0.03, 0.4);
  const std::vector<double> corr_y = band_noise(rng, n, rate_hz_, 0.03, 0.4);
  const std::vector<double> corr_yaw = band_noise(rng, n, rate_hz_, 0.03, 0.4);
  const std::vector<double> corr_z = band_noise(rng, n, rate_hz_, 0.1, 1.0);
  const std::vector<double> turb_roll = band_noise(rng, n, rate_hz_, 0.3, 2.0);
  const std::vector<double> turb_pitch = band_noise(rng, n, rate_hz_, 0.3, 2.0);
  const std::vector<double> turb_z = band_noise(rng, n, rate_hz_, 0.3, 3.0);
  const std::vector<double> vib_mod = band_noise(rng, n, rate_hz_, 0.05, 0.3);

  const std::vector<double> planned_speed = cumulative_integral(forward_, dt, initial_speed_);
  std::vector<double> accel_fwd(n), accel_side(n), hover(n), envelope(n);
  for (std::size_t i = 0; i < n; ++i) {
    envelope[i] = fade(static_cast<double>(i) * dt, end);
    const double r = planned_speed[i] / p.correction_speed;
    hover[i] = envelope[i] / (1.0 + r * r);
    accel_fwd[i] = forward_[i] + p.correction_accel_rms * corr_x[i] * hover[i];
    accel_side[i] = sideways_[i] + p.correction_accel_rms * corr_y[i] * hover[i];
  }
  const std::vector<double> u = cumulative_integral(accel_fwd, dt, initial_speed_);
  const std::vector<double> w = cumulative_integral(accel_side, dt, 0.0);

  VehicleMotion m;
  m.rate_hz = rate_hz_;
  m.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    m.yaw_rate[i] = yaw_rate_[i] + p.correction_yaw_rms * corr_yaw[i] * hover[i];
  }
  const std::vector<double> yaw_accel = derivative(m.yaw_rate, dt);
  std::vector<double> level(n);
  for (std::size_t i = 0; i < n; ++i) {
    level[i] = std::max(0.0, 1.0 + turbulence_[i]) * envelope[i] *
               (1.0 + std::abs(u[i]) / p.turbulence_speed);
    const double r = m.yaw_rate[i];
    m.accel_x[i] = accel_fwd[i] - r * w[i];
    m.accel_y[i] = accel_side[i] + r * u[i];
    m.accel_z[i] = vertical_[i] + p.correction_heave_rms * corr_z[i] * hover[i];
    // Thrust / m = a − g − (drag + tail-rotor force) / m, in the heading frame.
    const double k = p.drag_per_speed2;
    const Eigen::Vector3d thrust(m.accel_x[i] + k * std::abs(u[i]) * u[i],
                                 m.accel_y[i] + p.side_drag_factor * k * std::abs(w[i]) * w[i] +
                                     p.tail_rotor_arm * yaw_accel[i],
                                 m.accel_z[i] + kStandardGravity);
    // Body z = R_y(θ) R_x(φ) e_z = (sin θ cos φ, −sin φ, cos θ cos φ) along the thrust.
    const double roll = -std::asin(thrust.y() / thrust.norm()) +
                        p.turbulence_attitude_rms * turb_roll[i] * level[i];
    const double pitch =
        std::atan2(thrust.x(), thrust.z()) + p.turbulence_attitude_rms * turb_pitch[i] * level[i];
    m.roll[i] = roll;
    m.pitch[i] = pitch;
    // A vertical gust changes the rotor thrust, not the attitude: it accelerates along body z.
    const double gust = p.turbulence_heave_rms * turb_z[i] * level[i];
    m.accel_x[i] += gust * std::sin(pitch) * std::cos(roll);
    m.accel_y[i] -= gust * std::sin(roll);
    m.accel_z[i] += gust * std::cos(pitch) * std::cos(roll);
  }
  m.roll_rate = derivative(m.roll, dt);
  m.pitch_rate = derivative(m.pitch, dt);

  // One-per-revolution vibration of the airframe, slowly modulated, growing with speed.
  constexpr std::array<double, 6> kPhase = {0.0, 1.1, 2.3, 0.4, 1.9, 2.8};
  const std::array<double, 6> amplitude = {p.vibration_accel_x, p.vibration_accel_y,
                                           p.vibration_accel_z, p.vibration_rate,
                                           p.vibration_rate,    0.5 * p.vibration_rate};
  m.body_vibration.setZero(static_cast<Eigen::Index>(n), 6);
  for (std::size_t i = 0; i < n; ++i) {
    const double t = static_cast<double>(i) * dt;
    const double s = u[i] / p.vibration_speed;
    const double gain = std::max(0.0, 1.0 + vibration_[i]) * envelope[i] * (1.0 + s * s) *
                        (1.0 + 0.25 * vib_mod[i]);
    for (std::size_t j = 0; j < 6; ++j) {
      m.body_vibration(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(j)) =
          amplitude[j] * gain * std::sin(2.0 * std::numbers::pi * p.rotor_hz * t + kPhase[j]);
    }
  }
  return m;
}

}  // namespace cablecue::maneuver
