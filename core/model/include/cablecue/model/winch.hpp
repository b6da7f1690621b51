#pragma once
/// @file
/// The winch model shared by the daemon, the drive emulator and the replay plant
/// (docs/machine.md, docs/architecture.md): encoder counts ↔ motor angle ↔ cable length, and cable
/// force ↔ motor torque with inertia and friction feed-forward, limits and the CiA 402
/// ‰-of-rated-torque scaling.
///
/// Sign conventions
/// - θ is the MOTOR angle as the drive's encoder counts it (rad, counts = θ · cpr / 2π).
/// - Cable length: l_i = l_i0 + s_i · r_drum · (θ_i − θ_i0) / G, with the winding sign s_i = +1
/// when
///   the cable pays out as θ increases and s_i = −1 when it is reeled in.
/// - Torque: a POSITIVE motor torque pulls the cable in (increases the tension), whatever s_i is
///   (the drive's torque polarity is configured that way). Rates in the torque formulas are
///   therefore wind-in rates: θ̇_in = −s_i θ̇ = −(G / r_drum) · l̇_i, positive while the cable is
///   reeled in. Motor-side equation: J_eq θ̈_in = τ − r_drum F / G − b θ̇_in − c sign(θ̇_in).
/// - Feed-forward: τ = r_drum F / G + J_eq θ̈_in + b θ̇_in + c sign(θ̇_in), J_eq = J_motor +
/// J_drum/G²,
///   then limited to ±max_torque.
///
/// Everything here is a pure function of constant data: no allocation, no exceptions after
/// construction.

#include <cmath>
#include <cstdint>
#include <numbers>

#include "cablecue/model/machine.hpp"
#include "cablecue/model/robot_model.hpp"
#include "cablecue/model/types.hpp"

namespace cablecue {

/// Motor angle of one encoder count, rad (2π / counts per revolution): the one constant between
/// the drives' counts and the motor angle in rad, for the plant's quantisation, the emulated
/// drives and the winch-drive boundary.
inline double motor_angle_per_count(const WinchParameters& parameters) {
  return 2.0 * std::numbers::pi / parameters.encoder_counts_per_rev;
}

/// Per-cable calibration of the length measurement, found at a known pose (docs/controller.md).
struct WinchCalibration {
  Input length_offset = Input::Zero();  ///< l_i0: cable length at the calibration angle, m
  Input angle_offset = Input::Zero();   ///< θ_i0: motor angle at the calibration pose, rad
  Input winding_sign = Input::Ones();   ///< s_i ∈ {+1, −1} (see the file comment)
};

/// True if every entry is finite, lengths are positive and signs are exactly ±1.
bool is_valid(const WinchCalibration& calibration);

/// Calibration at a pose: l_i0 = ‖l_i(pose)‖ and θ_i0 = the given motor angles.
WinchCalibration calibration_at_pose(const RobotModel& model, const State& pose,
                                     const Input& motor_angles = Input::Zero(),
                                     const Input& winding_signs = Input::Ones());

/// One winch drive train (all eight alike), built once from WinchParameters.
class WinchModel {
 public:
  /// Throws std::invalid_argument (set-up only) if the parameters are not physical.
  explicit WinchModel(const WinchParameters& parameters);

  /// True if radius, gear ratio, rated and max torque and counts per revolution are positive and
  /// inertias and frictions non-negative (all finite).
  static bool is_valid(const WinchParameters& parameters);

  const WinchParameters& parameters() const { return p_; }
  /// J_eq = J_motor + J_drum / G², kg m², motor side.
  double equivalent_inertia() const { return inertia_; }
  /// motor_angle_per_count(parameters()), rad.
  double angle_per_count() const { return angle_per_count_; }

  // --- Encoder -------------------------------------------------------------------------------
  /// θ = counts · angle_per_count() (also rad/s from counts/s).
  double angle_from_counts(double counts) const { return counts * angle_per_count_; }
  /// Exact (unrounded) counts of an angle or a rate (counts/s from rad/s): θ / angle_per_count().
  double counts_from_angle(double angle) const { return angle / angle_per_count_; }
  /// The angle (or rate) rounded to whole counts: round(θ / Δ) · Δ, Δ = angle_per_count().
  double quantize_angle(double angle) const {
    return std::round(angle / angle_per_count_) * angle_per_count_;
  }
  /// Counts as a drive reports them (CiA 402 0x6064/0x606C, i32): rounded to the nearest
  /// integer and saturated to the int32 range (NaN gives 0).
  std::int32_t encoder_counts(double angle) const;

  // --- Cable length --------------------------------------------------------------------------
  /// l_i = l_i0 + s_i r (θ − θ_i0) / G.
  double cable_length(double motor_angle, int cable, const WinchCalibration& c) const;
  /// θ = θ_i0 + s_i G (l − l_i0) / r (inverse of cable_length).
  double motor_angle(double cable_length, int cable, const WinchCalibration& c) const;
  /// All eight lengths from all eight motor angles.
  Input cable_lengths(const Input& motor_angles, const WinchCalibration& c) const;
  /// All eight motor angles from all eight lengths.
  Input motor_angles(const Input& cable_lengths, const WinchCalibration& c) const;
  /// l̇ = s r θ̇ / G.
  double cable_speed(double motor_rate, int cable, const WinchCalibration& c) const;
  /// θ̇ = s G l̇ / r.
  double motor_rate(double cable_speed, int cable, const WinchCalibration& c) const;
  /// Wind-in motor rate θ̇_in = −(G / r) l̇ (also converts accelerations).
  double wind_in_rate(double cable_speed) const { return -cable_to_motor_ * cable_speed; }

  // --- Torque (positive pulls the cable in) --------------------------------------------------
  /// τ = r F / G + J_eq θ̈_in + b θ̇_in + c sign(θ̇_in), not limited. Rates are wind-in rates
  /// (rad/s, rad/s²), sign(0) = 0.
  double feedforward_torque(double force, double wind_in_rate, double wind_in_acceleration) const;
  /// The feed-forward for a cable force and the cable's length rate and acceleration (m/s, m/s²),
  /// limited to ±max_torque.
  double torque_setpoint(double force, double cable_speed = 0.0,
                         double cable_acceleration = 0.0) const;
  /// torque_setpoint for all eight cables.
  Input torque_setpoints(const Input& forces, const Input& cable_speeds = Input::Zero(),
                         const Input& cable_accelerations = Input::Zero()) const;
  /// torque_setpoints along a motion: the cable speeds L̇ = −Wᵀ [v; ω] of the state `now` and
  /// their change to the state `next`, `dt` later, as the feed-forward (the set-points of the
  /// daemon, its controlled stop and cablecue-replay).
  Input torque_setpoints_along(const RobotModel& model, const Input& forces, const State& now,
                               const State& next, double dt) const;
  /// Clamp to ±max_torque (NaN stays NaN: callers validate).
  double limit_torque(double torque) const;
  /// Torque in ‰ of rated torque as CiA 402 0x6071/0x6077 carry it: rounded, saturated to int16
  /// (NaN gives 0).
  std::int16_t torque_to_permille(double torque) const;
  /// N m from ‰ of rated torque.
  double permille_to_torque(double permille) const { return permille * p_.rated_torque * 1e-3; }
  /// The torque rounded to whole ‰ of rated torque (as the drive's torque actual resolves it),
  /// N m, not saturated.
  double quantize_torque(double torque) const {
    return permille_to_torque(std::round(torque * (1e3 / p_.rated_torque)));
  }
  /// Cable force that a motor torque implies at steady state (no acceleration), moving at the
  /// given wind-in rate: F = G (τ − b θ̇_in − c sign(θ̇_in)) / r. At rest the Coulomb term is
  /// taken as zero (static friction is undetermined), so F = G τ / r.
  double force_from_torque(double torque, double wind_in_rate = 0.0) const;

 private:
  WinchParameters p_;
  double inertia_;          // J_eq
  double angle_per_count_;  // 2π / cpr
  double motor_to_cable_;   // r / G
  double cable_to_motor_;   // G / r
};

}  // namespace cablecue
