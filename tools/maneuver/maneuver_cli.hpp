#pragma once
/// @file
/// The command line of cablecue-maneuver, callable in-process (the executable's main() and the
/// tests use it):
///   cablecue-maneuver --type car|helicopter --scenario NAME|mix [--duration S] [--seed K]
///                     [--rate HZ] --out FILE.csv|-
///   cablecue-maneuver --list [--type car|helicopter]

#include <iosfwd>

namespace cablecue::maneuver {

/// Exit codes of run_maneuver_cli().
inline constexpr int kExitOk = 0;
inline constexpr int kExitIoError = 1;  ///< the output file could not be written
inline constexpr int kExitUsage = 2;    ///< bad or missing arguments (message on err)

/// Parses the arguments, generates the maneuver and writes it; messages go to out / err.
int run_maneuver_cli(int argc, const char* const* argv, std::ostream& out, std::ostream& err);

}  // namespace cablecue::maneuver
