#pragma once
/// @file
/// Settings of the verification plants (config key `plant`, docs/machine.md).

#include <cstdint>

namespace cablecue::plant {

struct PlantSettings {
  // Rigid-body plant (paper model), CVODES Adams.
  double relative_tolerance = 1e-10;
  double absolute_tolerance = 1e-12;
  // High-fidelity plant (winches, elastic cables), CVODES BDF.
  double drives_relative_tolerance = 1e-8;
  double drives_absolute_tolerance = 1e-10;
  double force_noise_std = 5.0;   ///< N, white noise on each load cell
  double force_bias_max = 20.0;   ///< N, per-sensor bias drawn uniformly in ±max
  bool quantize_encoders = true;  ///< encoder counts are integers
  bool quantize_torque = true;    ///< torque setpoints in whole ‰ of rated torque
  std::uint64_t seed = 1;         ///< noise and bias generator seed
};

}  // namespace cablecue::plant
