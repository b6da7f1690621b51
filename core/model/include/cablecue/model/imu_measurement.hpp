#pragma once
/// @file
/// What the optional platform IMU measured in one cycle, in SI units and the platform frame: the
/// winch-drive boundary fills it from its PDOs, the state estimator fuses it.

#include "cablecue/model/types.hpp"

namespace cablecue {

/// The optional IMU at the centre of mass, axes along the platform frame.
struct ImuMeasurement {
  bool valid = false;  ///< both vectors this cycle's and inside their ranges
  /// Specific force in the platform frame, docs/conventions.md convention f = Rᵀ (g − v̇): at rest
  /// (0, 0, −9.81). (An accelerometer reads the opposite sign: the driver converts.)
  Vector3 specific_force = Vector3::Zero();
  Vector3 angular_velocity = Vector3::Zero();  ///< rad/s, platform frame
};

}  // namespace cablecue
