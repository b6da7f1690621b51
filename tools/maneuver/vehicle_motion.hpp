#pragma once
/// @file
/// Vehicle kinematics → inertial signal. The motion is described in the heading frame H (the world
/// frame of docs/conventions.md turned by the yaw angle ψ about z: x forward and horizontal, y
/// left, z up) and the body attitude by z-y'-x'' Euler angles, R = R_z(ψ) R_y(θ) R_x(φ). What an
/// IMU on the vehicle records is the specific force f = Rᵀ (g − a), g = (0, 0, −9.81), and the body
/// angular velocity ω (docs/conventions.md; at rest f = (0, 0, −9.81)). Since g is vertical, ψ
/// itself drops out of both.

#include <Eigen/Core>
#include <cstddef>
#include <vector>

#include "cablecue/formats/reference_csv.hpp"

namespace cablecue::maneuver {

using Vector6 = Eigen::Matrix<double, 6, 1>;

/// Vehicle motion sampled at rate_hz, starting at t = 0. All arrays have the same length.
struct VehicleMotion {
  double rate_hz = 0.0;
  std::vector<double> accel_x;     ///< acceleration of the vehicle along H_x (forward), m/s²
  std::vector<double> accel_y;     ///< … along H_y (left), m/s²
  std::vector<double> accel_z;     ///< … along z (up), m/s²
  std::vector<double> roll;        ///< φ, rad
  std::vector<double> pitch;       ///< θ, rad (positive: nose down)
  std::vector<double> roll_rate;   ///< φ̇, rad/s
  std::vector<double> pitch_rate;  ///< θ̇, rad/s
  std::vector<double> yaw_rate;    ///< ψ̇, rad/s
  /// Small structural vibration of the IMU mount, body frame, added to the rigid-body signal
  /// as [−a_vib; ω_vib]; empty when there is none.
  Eigen::Matrix<double, Eigen::Dynamic, 6> body_vibration;

  /// Makes every array n samples long, all zero.
  void resize(std::size_t n);
  std::size_t size() const { return accel_x.size(); }
};

/// [f; ω] of one sample: f = (R_y(θ) R_x(φ))ᵀ (g − a_H), ω from the Euler rates.
Vector6 inertial_sample(const Eigen::Vector3d& accel_heading, double roll, double pitch,
                        double roll_rate, double pitch_rate, double yaw_rate);

/// IMU signal of the motion at the motion's own rate (not yet band-limited), t(k) = k / rate.
formats::ReferenceSignal inertial_signal(const VehicleMotion& motion);

/// Band-limits every channel with the zero-phase 10 Hz low-pass at the signal's rate and keeps
/// every `decimation`-th sample; the output's rate is rate / decimation.
formats::ReferenceSignal band_limit(const formats::ReferenceSignal& signal, double rate_hz,
                                    int decimation);

}  // namespace cablecue::maneuver
