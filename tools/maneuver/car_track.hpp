#pragma once
/// @file
/// A car's inputs on a uniform time grid, filled by maneuver events, and the car model that turns
/// them into a VehicleMotion: longitudinal acceleration → speed (integrated); lateral acceleration
/// demand or yaw rate → yaw rate ψ̇ and lateral acceleration a_y = u ψ̇ (no side slip); body roll and
/// pitch from second-order suspension modes driven by a_y and a_x; road roughness, bumps and
/// driver noise as seeded band-limited random parts.

#include <cstdint>
#include <vector>

#include "maneuver/signal_tools.hpp"
#include "maneuver/vehicle_motion.hpp"

namespace cablecue::maneuver {

/// Car model constants (a mid-size saloon). Frames: body x forward, y left, z up.
struct CarParameters {
  double roll_gain = 0.006;      ///< steady body roll per lateral acceleration, rad/(m/s²)
  double roll_natural_hz = 1.4;  ///< roll mode
  double roll_damping = 0.5;
  double pitch_gain = 0.004;      ///< steady nose-down pitch per deceleration, rad/(m/s²)
  double pitch_natural_hz = 1.2;  ///< pitch mode
  double pitch_damping = 0.45;
  double heave_natural_hz = 1.3;  ///< body bounce mode (bumps)
  double heave_damping = 0.35;
  double wheelbase_m = 2.7;
  double heave_rms = 0.2;            ///< vertical acceleration RMS on a normal road at speed, m/s²
  double road_angle_rms = 0.001;     ///< roll and pitch RMS from the road surface, rad
  double steering_noise_rms = 0.15;  ///< lateral acceleration RMS of steering corrections, m/s²
  double throttle_noise_rms = 0.1;   ///< longitudinal acceleration RMS of pedal corrections, m/s²
  double full_noise_speed =
      15.0;                     ///< speed from which road and driver noise are at full level, m/s
  double min_turn_speed = 1.0;  ///< speed below which a lateral demand no longer raises ψ̇, m/s

  /// A rigid car on a perfect road with a perfect driver: exact kinematics only (for tests and
  /// test signals).
  static CarParameters rigid();
};

/// Inputs of one car run; events add profiles to them. Times are seconds from the file's start.
class CarTrack {
 public:
  CarTrack(double duration_s, double rate_hz, double initial_speed, const CarParameters& params,
           std::uint64_t noise_seed);

  /// Adds to the longitudinal acceleration u̇ (m/s²) from t0 on.
  void add_longitudinal(double t0, const Profile& accel);
  /// Adds to the lateral acceleration demand (m/s², positive to the left), met by yaw rate a/u.
  void add_lateral(double t0, const Profile& accel);
  /// Adds to the yaw rate ψ̇ directly (rad/s, positive to the left).
  void add_yaw_rate(double t0, const Profile& yaw_rate);
  /// Adds to the road roughness level (1 = normal road; the level scales heave and road angles).
  void add_roughness(double t0, const Profile& extra_level);
  /// A bump (height > 0) or pothole (< 0) of the given length hit by the front axle at t; the rear
  /// axle follows one wheelbase later.
  void add_bump(double t, double height_m, double length_m);

  /// Speed at t from the longitudinal events so far (without driver noise).
  double speed_at(double t) const;

  /// The car's motion over the whole track.
  VehicleMotion motion() const;

  double rate_hz() const { return rate_hz_; }
  std::size_t size() const { return longitudinal_.size(); }

 private:
  void add(std::vector<double>& channel, double t0, const Profile& p);

  double rate_hz_;
  double initial_speed_;
  CarParameters params_;
  std::uint64_t noise_seed_;
  std::vector<double> longitudinal_, lateral_, yaw_rate_, roughness_, road_front_, road_rear_;
};

}  // namespace cablecue::maneuver
