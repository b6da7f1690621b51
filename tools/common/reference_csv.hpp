#pragma once
/// @file
/// Reference signal files (DESIGN §12): CSV with header `t,f_x,f_y,f_z,omega_x,omega_y,omega_z`,
/// `#` comment lines, t increasing with any spacing; resampled onto the controller's grid by
/// linear interpolation.

#include <filesystem>
#include <string>
#include <vector>

#include "cablecue/core/reference_prediction.hpp"

namespace cablecue::tools {

/// A reference signal as read from a file.
struct ReferenceSignal {
  std::string source;     ///< file name
  std::vector<double> t;  ///< s, strictly increasing
  ReferenceHorizon y;     ///< 6 × t.size(): f (m/s²), ω (rad/s), platform frame
};

/// Reads and validates a reference CSV. On failure returns false and sets `error` to
/// "FILE:LINE: what was expected, what was found".
bool read_reference_csv(const std::filesystem::path& path, ReferenceSignal& signal,
                        std::string& error);

/// Samples at t0 + k·dt, k = 0 … count−1, by linear interpolation (held at the ends).
ReferenceHorizon resample(const ReferenceSignal& signal, double t0, double dt, int count);

/// Number of grid points k·dt within [t_first, t_last] of the signal.
int grid_points(const ReferenceSignal& signal, double dt);

/// Writes a reference CSV (header and 9 significant digits).
bool write_reference_csv(const std::filesystem::path& path, const std::vector<double>& t,
                         const ReferenceHorizon& y, const std::string& comment, std::string& error);

}  // namespace cablecue::tools
