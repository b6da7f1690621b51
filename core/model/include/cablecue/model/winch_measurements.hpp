#pragma once
/// @file
/// The one per-cable measurement type: what the eight winches (drive encoder, torque actual and
/// pulley load cell) measured at one instant, in SI units on the motor side. The drives plant
/// produces it, the emulated drives put it on the wire, the winch-drive boundary decodes the
/// wire into it and the state estimator consumes it. Counts, ‰ and 0.1 N exist only at the
/// CANopen wire (see winch.hpp for the conversion constants).

#include <cstdint>
#include <limits>

#include "cablecue/model/types.hpp"

namespace cablecue {

/// Bit i refers to cable i (0-based).
using CableMask = std::uint8_t;
inline constexpr CableMask kAllCables = 0xFF;

/// What the eight winches measured at one instant, SI units, motor side.
struct WinchMeasurements {
  Input motor_angle = Input::Zero();     ///< rad, encoder (multiples of one count)
  Input motor_velocity = Input::Zero();  ///< rad/s
  Input motor_torque = Input::Zero();    ///< N·m, torque actual
  Input cable_force = Input::Zero();     ///< N, pulley load cell
  CableMask fresh = kAllCables;          ///< bit i: cable i's readings are this cycle's
  double time = std::numeric_limits<double>::quiet_NaN();  ///< s, monotonic (SYNC time)
};

}  // namespace cablecue
