#pragma once
/// @file
/// Scenario builders behind generate_maneuver() (maneuver.hpp): they plan the maneuver units of a
/// scenario on the file's timeline and return the vehicle's motion. Names are validated by the
/// caller; a duration below the scenario's minimum gives an empty plan (steady state only).

#include <cstdint>
#include <string_view>
#include <vector>

#include "maneuver/unit_plan.hpp"
#include "maneuver/vehicle_motion.hpp"

namespace cablecue::maneuver {

struct BuiltManeuver {
  VehicleMotion motion;
  std::vector<Segment> segments;
};

/// Seed of the random parts of the vehicle model (road, driver, turbulence) derived from the
/// scenario seed, so that noise and maneuver parameters are independent streams.
inline std::uint64_t noise_seed(std::uint64_t seed) {
  return seed ^ 0x9E3779B97F4A7C15ull;
}

/// Car: one of the car maneuver names, "mix" or "step".
BuiltManeuver build_car_maneuver(std::string_view scenario, double duration_s, double rate_hz,
                                 std::uint64_t seed);
/// Shortest duration for which the scenario holds one complete maneuver, s.
double car_minimum_duration(std::string_view scenario);

/// Helicopter: one of the helicopter maneuver names or "mix".
BuiltManeuver build_helicopter_maneuver(std::string_view scenario, double duration_s,
                                        double rate_hz, std::uint64_t seed);
double helicopter_minimum_duration(std::string_view scenario);

/// Rest: (0, 0, −9.81, 0, 0, 0) throughout.
BuiltManeuver build_still(double duration_s, double rate_hz);

}  // namespace cablecue::maneuver
