#include "cablecue/model/winch.hpp"

#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>

namespace cablecue {

namespace {

double sign(double v) {
  return (v > 0.0) ? 1.0 : ((v < 0.0) ? -1.0 : 0.0);
}

template <typename Int>
Int round_saturate(double v) {
  if (std::isnan(v)) return 0;
  constexpr double kLow = static_cast<double>(std::numeric_limits<Int>::min());
  constexpr double kHigh = static_cast<double>(std::numeric_limits<Int>::max());
  const double r = std::round(v);
  if (r <= kLow) return std::numeric_limits<Int>::min();
  if (r >= kHigh) return std::numeric_limits<Int>::max();
  return static_cast<Int>(r);
}

}  // namespace

bool is_valid(const WinchCalibration& c) {
  for (int i = 0; i < kCables; ++i) {
    if (!std::isfinite(c.length_offset(i)) || !(c.length_offset(i) > 0.0)) return false;
    if (!std::isfinite(c.angle_offset(i))) return false;
    if (c.winding_sign(i) != 1.0 && c.winding_sign(i) != -1.0) return false;
  }
  return true;
}

WinchCalibration calibration_at_pose(const RobotModel& model, const State& pose,
                                     const Input& motor_angles, const Input& winding_signs) {
  WinchCalibration c;
  c.length_offset = cable_lengths(model, pose);
  c.angle_offset = motor_angles;
  c.winding_sign = winding_signs;
  return c;
}

bool WinchModel::is_valid(const WinchParameters& p) {
  const auto positive = [](double v) { return std::isfinite(v) && v > 0.0; };
  const auto non_negative = [](double v) { return std::isfinite(v) && v >= 0.0; };
  return positive(p.drum_radius) && positive(p.gear_ratio) && positive(p.rated_torque) &&
         positive(p.max_torque) && positive(p.encoder_counts_per_rev) &&
         non_negative(p.motor_inertia) && non_negative(p.drum_inertia) &&
         non_negative(p.viscous_friction) && non_negative(p.coulomb_friction);
}

WinchModel::WinchModel(const WinchParameters& parameters)
    : p_(parameters),
      inertia_(parameters.motor_inertia +
               parameters.drum_inertia / (parameters.gear_ratio * parameters.gear_ratio)),
      angle_per_count_(motor_angle_per_count(parameters)),
      motor_to_cable_(parameters.drum_radius / parameters.gear_ratio),
      cable_to_motor_(parameters.gear_ratio / parameters.drum_radius) {
  if (!is_valid(parameters)) throw std::invalid_argument("WinchModel: invalid winch parameters");
}

std::int32_t WinchModel::encoder_counts(double angle) const {
  return round_saturate<std::int32_t>(counts_from_angle(angle));
}

double WinchModel::cable_length(double motor_angle, int cable, const WinchCalibration& c) const {
  return c.length_offset(cable) +
         c.winding_sign(cable) * motor_to_cable_ * (motor_angle - c.angle_offset(cable));
}

double WinchModel::motor_angle(double cable_length, int cable, const WinchCalibration& c) const {
  return c.angle_offset(cable) +
         c.winding_sign(cable) * cable_to_motor_ * (cable_length - c.length_offset(cable));
}

Input WinchModel::cable_lengths(const Input& motor_angles, const WinchCalibration& c) const {
  Input l;
  for (int i = 0; i < kCables; ++i) l(i) = cable_length(motor_angles(i), i, c);
  return l;
}

Input WinchModel::motor_angles(const Input& cable_lengths, const WinchCalibration& c) const {
  Input theta;
  for (int i = 0; i < kCables; ++i) theta(i) = motor_angle(cable_lengths(i), i, c);
  return theta;
}

double WinchModel::cable_speed(double motor_rate, int cable, const WinchCalibration& c) const {
  return c.winding_sign(cable) * motor_to_cable_ * motor_rate;
}

double WinchModel::motor_rate(double cable_speed, int cable, const WinchCalibration& c) const {
  return c.winding_sign(cable) * cable_to_motor_ * cable_speed;
}

double WinchModel::feedforward_torque(double force, double wind_in_rate,
                                      double wind_in_acceleration) const {
  return motor_to_cable_ * force + inertia_ * wind_in_acceleration +
         p_.viscous_friction * wind_in_rate + p_.coulomb_friction * sign(wind_in_rate);
}

double WinchModel::torque_setpoint(double force, double cable_speed,
                                   double cable_acceleration) const {
  return limit_torque(
      feedforward_torque(force, wind_in_rate(cable_speed), wind_in_rate(cable_acceleration)));
}

Input WinchModel::torque_setpoints(const Input& forces, const Input& cable_speeds,
                                   const Input& cable_accelerations) const {
  Input tau;
  for (int i = 0; i < kCables; ++i)
    tau(i) = torque_setpoint(forces(i), cable_speeds(i), cable_accelerations(i));
  return tau;
}

Input WinchModel::torque_setpoints_along(const RobotModel& model, const Input& forces,
                                         const State& now, const State& next, double dt) const {
  const Input speed = -structure_matrix(model, now).transpose() * now.tail<6>();
  const Input speed_next = -structure_matrix(model, next).transpose() * next.tail<6>();
  return torque_setpoints(forces, speed, (speed_next - speed) / dt);
}

double WinchModel::limit_torque(double torque) const {
  if (torque > p_.max_torque) return p_.max_torque;
  if (torque < -p_.max_torque) return -p_.max_torque;
  return torque;
}

std::int16_t WinchModel::torque_to_permille(double torque) const {
  return round_saturate<std::int16_t>(1e3 * torque / p_.rated_torque);
}

double WinchModel::force_from_torque(double torque, double wind_in_rate) const {
  return cable_to_motor_ *
         (torque - p_.viscous_friction * wind_in_rate - p_.coulomb_friction * sign(wind_in_rate));
}

}  // namespace cablecue
