#include "maneuver/car_track.hpp"

#include <algorithm>
#include <cmath>

namespace cablecue::maneuver {

namespace {

// Random parts are zero for the first and last second and fade in over 1.5 s, so every file
// starts and ends exactly in its steady state.
std::vector<double> fade_envelope(std::size_t n, double rate_hz) {
  std::vector<double> e(n);
  const double end = static_cast<double>(n - 1) / rate_hz;
  for (std::size_t i = 0; i < n; ++i) {
    const double t = static_cast<double>(i) / rate_hz;
    e[i] = smooth_step((t - 1.0) / 1.5) * smooth_step((end - 1.0 - t) / 1.5);
  }
  return e;
}

}  // namespace

CarParameters CarParameters::rigid() {
  CarParameters p;
  p.roll_gain = 0.0;
  p.pitch_gain = 0.0;
  p.heave_rms = 0.0;
  p.road_angle_rms = 0.0;
  p.steering_noise_rms = 0.0;
  p.throttle_noise_rms = 0.0;
  return p;
}

CarTrack::CarTrack(double duration_s, double rate_hz, double initial_speed,
                   const CarParameters& params, std::uint64_t noise_seed)
    : rate_hz_(rate_hz), initial_speed_(initial_speed), params_(params), noise_seed_(noise_seed) {
  const auto n = static_cast<std::size_t>(std::floor(duration_s * rate_hz + 1e-9)) + 1;
  for (auto* c : {&longitudinal_, &lateral_, &yaw_rate_, &roughness_, &road_front_, &road_rear_}) {
    c->assign(n, 0.0);
  }
}

void CarTrack::add(std::vector<double>& channel, double t0, const Profile& p) {
  add_profile(channel, rate_hz_, t0, p);
}

void CarTrack::add_longitudinal(double t0, const Profile& accel) {
  add(longitudinal_, t0, accel);
}
void CarTrack::add_lateral(double t0, const Profile& accel) {
  add(lateral_, t0, accel);
}
void CarTrack::add_yaw_rate(double t0, const Profile& rate) {
  add(yaw_rate_, t0, rate);
}
void CarTrack::add_roughness(double t0, const Profile& level) {
  add(roughness_, t0, level);
}

void CarTrack::add_bump(double t, double height_m, double length_m) {
  const double u = speed_at(t);
  if (u < 0.5) return;  // a standing car hits nothing
  const double tau = std::max(length_m / u, 0.08);
  const Profile shape = Profile().ramp_to(height_m, 0.5 * tau).ramp_to(0.0, 0.5 * tau);
  add(road_front_, t, shape);
  add(road_rear_, t + params_.wheelbase_m / u, shape);
}

double CarTrack::speed_at(double t) const {
  const double dt = 1.0 / rate_hz_;
  double u = initial_speed_;
  for (std::size_t i = 1; i < longitudinal_.size() && static_cast<double>(i) * dt <= t + 1e-12;
       ++i) {
    u += 0.5 * dt * (longitudinal_[i - 1] + longitudinal_[i]);
  }
  return u;
}

VehicleMotion CarTrack::motion() const {
  const std::size_t n = size();
  const double dt = 1.0 / rate_hz_;
  const CarParameters& p = params_;
  Rng rng(noise_seed_);
  const std::vector<double> fade = fade_envelope(n, rate_hz_);
  // Draw order is fixed: every noise is drawn even when its level is zero.
  const std::vector<double> throttle = band_noise(rng, n, rate_hz_, 0.3, 2.0);
  const std::vector<double> steering = band_noise(rng, n, rate_hz_, 0.1, 1.0);
  const std::vector<double> heave = band_noise(rng, n, rate_hz_, 0.8, 8.0);
  const std::vector<double> road_roll = band_noise(rng, n, rate_hz_, 0.5, 4.0);
  const std::vector<double> road_pitch = band_noise(rng, n, rate_hz_, 0.5, 4.0);

  std::vector<double> speed = cumulative_integral(longitudinal_, dt, initial_speed_);
  std::vector<double> drive(n), level(n), accel_x(n);
  for (std::size_t i = 0; i < n; ++i) {
    drive[i] = fade[i] * std::clamp(speed[i] / p.full_noise_speed, 0.0, 1.0);
    level[i] = std::max(0.0, 1.0 + roughness_[i]) * drive[i];
    accel_x[i] = longitudinal_[i] + p.throttle_noise_rms * throttle[i] * drive[i];
  }
  speed = cumulative_integral(accel_x, dt, initial_speed_);

  VehicleMotion m;
  m.rate_hz = rate_hz_;
  m.resize(n);
  std::vector<double> roll_noise(n), pitch_noise(n);
  for (std::size_t i = 0; i < n; ++i) {
    const double u = std::max(speed[i], 0.0);
    const double lateral = lateral_[i] + p.steering_noise_rms * steering[i] * drive[i];
    const double yaw_rate = yaw_rate_[i] + lateral / std::max(u, p.min_turn_speed);
    m.accel_x[i] = accel_x[i];
    m.yaw_rate[i] = yaw_rate;
    m.accel_y[i] = u * yaw_rate;
    m.accel_z[i] = p.heave_rms * heave[i] * level[i];
    roll_noise[i] = p.road_angle_rms * road_roll[i] * level[i];
    pitch_noise[i] = p.road_angle_rms * road_pitch[i] * level[i];
  }

  // Suspension: body rolls out of the turn (φ > 0 lifts the left side) and dives under braking.
  const auto roll =
      second_order_response(m.accel_y, dt, p.roll_natural_hz, p.roll_damping, p.roll_gain);
  const auto pitch =
      second_order_response(m.accel_x, dt, p.pitch_natural_hz, p.pitch_damping, -p.pitch_gain);
  // Bumps: each axle excites the bounce mode; heave is the mean, pitch the difference.
  const auto front =
      second_order_response(road_front_, dt, p.heave_natural_hz, p.heave_damping, 1.0);
  const auto rear = second_order_response(road_rear_, dt, p.heave_natural_hz, p.heave_damping, 1.0);
  const std::vector<double> roll_noise_rate = derivative(roll_noise, dt);
  const std::vector<double> pitch_noise_rate = derivative(pitch_noise, dt);
  for (std::size_t i = 0; i < n; ++i) {
    m.accel_z[i] += 0.5 * (front.x_ddot[i] + rear.x_ddot[i]);
    m.roll[i] = roll.x[i] + roll_noise[i];
    m.roll_rate[i] = roll.x_dot[i] + roll_noise_rate[i];
    m.pitch[i] = pitch.x[i] + pitch_noise[i] + (rear.x[i] - front.x[i]) / p.wheelbase_m;
    m.pitch_rate[i] =
        pitch.x_dot[i] + pitch_noise_rate[i] + (rear.x_dot[i] - front.x_dot[i]) / p.wheelbase_m;
  }
  return m;
}

}  // namespace cablecue::maneuver
