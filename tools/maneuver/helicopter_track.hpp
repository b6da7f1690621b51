#pragma once
/// @file
/// A helicopter's flight-path inputs on a uniform time grid, filled by maneuver events, and the
/// flight model that turns them into a VehicleMotion. The path (accelerations in the heading frame
/// and yaw rate) is designed; the attitude follows from it as in real flight: the main-rotor thrust
/// must supply m (a − g) plus drag and the tail-rotor side force, and the fuselage tilts so that
/// the thrust points that way (pitch down to accelerate, bank into a turn; rotor flapping relative
/// to the fuselage is neglected, so the fuselage takes the rotor's tilt). The specific force is
/// then mostly along the body z axis — helicopters move with gentle accelerations and large
/// rotations. Pilot corrections, turbulence and rotor vibration (one per revolution, ≤ 10 Hz) are
/// seeded random parts.

#include <cstdint>
#include <vector>

#include "maneuver/signal_tools.hpp"
#include "maneuver/vehicle_motion.hpp"

namespace cablecue::maneuver {

/// Helicopter model constants (a light twin-engine helicopter). Frames: body x forward, y left, z
/// up.
struct HelicopterParameters {
  double drag_per_speed2 = 2.5e-4;   ///< parasite drag / mass per speed², 1/m
  double side_drag_factor = 3.0;     ///< side drag relative to forward drag
  double tail_rotor_arm = 0.4;       ///< tail-rotor side force / mass per yaw acceleration, m
  double rotor_hz = 7.0;             ///< main rotor speed (1/rev vibration), Hz
  double vibration_accel_x = 0.025;  ///< 1/rev vibration amplitudes in hover, m/s²
  double vibration_accel_y = 0.04;
  double vibration_accel_z = 0.06;
  double vibration_rate = 0.003;            ///< 1/rev angular vibration amplitude in hover, rad/s
  double vibration_speed = 50.0;            ///< vibration grows as 1 + (u / this)², m/s
  double correction_accel_rms = 0.2;        ///< hover position-keeping accelerations, m/s²
  double correction_yaw_rms = 0.04;         ///< hover heading-keeping yaw rate, rad/s
  double correction_heave_rms = 0.15;       ///< hover height-keeping vertical acceleration, m/s²
  double correction_speed = 10.0;           ///< corrections fade as 1 / (1 + (u / this)²), m/s
  double turbulence_attitude_rms = 0.0015;  ///< attitude disturbance at level 1 in hover, rad
  double turbulence_heave_rms = 0.15;  ///< vertical gust acceleration at level 1 in hover, m/s²
  double turbulence_speed = 60.0;      ///< turbulence grows as 1 + |u| / this, m/s

  /// No corrections, turbulence or vibration: exact flight mechanics only (tests).
  static HelicopterParameters ideal();
};

/// Inputs of one helicopter flight; events add profiles to them. Times in s from the file's start.
class HelicopterTrack {
 public:
  HelicopterTrack(double duration_s, double rate_hz, double initial_speed,
                  const HelicopterParameters& params, std::uint64_t noise_seed);

  /// Adds to the forward acceleration u̇ in the heading frame, m/s².
  void add_forward(double t0, const Profile& accel);
  /// Adds to the sideways acceleration (left positive) in the heading frame, m/s².
  void add_sideways(double t0, const Profile& accel);
  /// Adds to the vertical acceleration (up positive), m/s².
  void add_vertical(double t0, const Profile& accel);
  /// Adds to the yaw rate ψ̇ (left positive), rad/s. At forward speed u the turn is coordinated:
  /// its centripetal acceleration u ψ̇ is produced by banking.
  void add_yaw_rate(double t0, const Profile& rate);
  /// Adds to the turbulence level (1 = calm air's light turbulence).
  void add_turbulence(double t0, const Profile& extra_level);
  /// Adds to the rotor-vibration level (1 = a well-tracked rotor).
  void add_vibration(double t0, const Profile& extra_level);

  /// The flight's motion over the whole track.
  VehicleMotion motion() const;

  double rate_hz() const { return rate_hz_; }
  std::size_t size() const { return forward_.size(); }

 private:
  void add(std::vector<double>& channel, double t0, const Profile& p);

  double rate_hz_;
  double initial_speed_;
  HelicopterParameters params_;
  std::uint64_t noise_seed_;
  std::vector<double> forward_, sideways_, vertical_, yaw_rate_, turbulence_, vibration_;
};

}  // namespace cablecue::maneuver
