#pragma once
/// @file
/// Reference signal files (docs/interfaces.md): `#` comment lines, the header
/// `t,f_x,f_y,f_z,omega_x,omega_y,omega_z`, then one row per sample: t in s, strictly increasing
/// with any spacing, the specific force f in m/s² and the angular velocity ω in rad/s, platform
/// frame. The one reader and writer of the format, for the replay, the sender, the daemon's
/// playback and the maneuver generator; and the resampling onto the controller's grid by linear
/// interpolation. Set-up code: these functions allocate.

#include <filesystem>
#include <iosfwd>
#include <string>
#include <string_view>
#include <vector>

#include "cablecue/control/reference_prediction.hpp"

namespace cablecue::formats {

/// Header line of a reference CSV file, exactly.
inline constexpr std::string_view kReferenceHeader = "t,f_x,f_y,f_z,omega_x,omega_y,omega_z";

/// Largest |f| (m/s²) and |ω| (rad/s) a file may hold: far beyond any vehicle, so a larger value
/// is a unit or column mistake.
inline constexpr double kMaxSpecificForce = 100.0;
inline constexpr double kMaxAngularVelocity = 20.0;

/// A reference signal: sample k is t[k] and column k of y, [f_x, f_y, f_z, ω_x, ω_y, ω_z].
struct ReferenceSignal {
  std::string source;                 ///< where it was read from (file name), for messages
  std::vector<double> t;              ///< s, strictly increasing
  control::ReferenceHorizon y;        ///< 6 × t.size()
  std::vector<std::string> comments;  ///< the comment lines' text, without "# "
};

/// Reads and validates a reference CSV from `in`, named `source` in messages. On failure returns
/// false and sets `error` to "SOURCE:LINE: expected …, got …".
bool read_reference_csv(std::istream& in, const std::string& source, ReferenceSignal& signal,
                        std::string& error);
/// The same for a file (its name is the source).
bool read_reference_csv(const std::filesystem::path& path, ReferenceSignal& signal,
                        std::string& error);

/// Writes `signal.comments` (each prefixed with "# "), the header and the rows with 6 decimals;
/// values that round to zero are written as 0.000000 (never "-0.000000"), so the output is
/// stable across platforms.
void write_reference_csv(std::ostream& out, const ReferenceSignal& signal);

/// Samples at t0 + k·dt, k = 0 … count−1, by linear interpolation (held at the ends).
control::ReferenceHorizon resample(const ReferenceSignal& signal, double t0, double dt, int count);

/// Number of grid points k·dt within [t_first, t_last] of the signal.
int grid_points(const ReferenceSignal& signal, double dt);

}  // namespace cablecue::formats
