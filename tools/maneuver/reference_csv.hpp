#pragma once
/// @file
/// The reference signal file of DESIGN §12: `#` comment lines, the header
/// `t,f_x,f_y,f_z,omega_x,omega_y,omega_z`, then one row per sample (s, m/s², rad/s, platform
/// frame).

#include <Eigen/Core>
#include <iosfwd>
#include <string>
#include <vector>

namespace cablecue::maneuver {

/// Header line of a reference CSV file, exactly.
inline constexpr const char* kReferenceHeader = "t,f_x,f_y,f_z,omega_x,omega_y,omega_z";

/// A sampled reference: row k of `y` is [f_x, f_y, f_z, ω_x, ω_y, ω_z] at time t(k).
struct ReferenceSignal {
  Eigen::VectorXd t;
  Eigen::Matrix<double, Eigen::Dynamic, 6> y;

  Eigen::Index size() const { return t.size(); }
};

/// Writes comment lines (each prefixed with "# "), the header and the rows with 6 decimals.
/// Values that round to zero are written as 0.000000 (never "-0.000000").
void write_reference_csv(std::ostream& out, const ReferenceSignal& signal,
                         const std::vector<std::string>& comments);

enum class CsvStatus {
  kOk,
  kMissingHeader,  ///< first non-comment line is not kReferenceHeader
  kBadRow,         ///< not 7 numeric fields, or a non-finite value
  kTimeNotIncreasing,
  kEmpty,  ///< header but no rows
};

struct CsvReadResult {
  CsvStatus status = CsvStatus::kOk;
  int line = 0;         ///< 1-based line of the problem (0 when none)
  std::string message;  ///< human-readable reason, empty when kOk
};

/// Reads a reference CSV file; comment lines (starting with '#') and blank lines are skipped.
CsvReadResult read_reference_csv(std::istream& in, ReferenceSignal& signal,
                                 std::vector<std::string>* comments = nullptr);

}  // namespace cablecue::maneuver
