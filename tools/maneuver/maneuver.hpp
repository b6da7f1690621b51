#pragma once
/// @file
/// Generator of typical car and helicopter maneuvers as reference signals (docs/interfaces.md CSV):
/// the specific force f = Rᵀ (g − a) and the angular velocity ω an IMU in the vehicle records,
/// body frame ≈ platform frame (x forward, y left, z up; at rest f = (0, 0, −9.81)). Vehicle
/// kinematics are generated first (speed, yaw rate, roll, pitch, vertical motion, …) and the
/// signals derived from them; random parts are seeded and portable; everything is band-limited
/// to 10 Hz (paper §4.3) by a zero-phase low-pass before sampling at the requested rate.

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "cablecue/formats/reference_csv.hpp"
#include "maneuver/unit_plan.hpp"

namespace cablecue::maneuver {

enum class VehicleType { kCar, kHelicopter };

const char* to_string(VehicleType vehicle);
std::optional<VehicleType> parse_vehicle(std::string_view name);

/// One generatable scenario. Besides the maneuvers, each vehicle has "mix" (a seeded random
/// sequence of its maneuvers) and "still" (rest); the car also has "step" (a sharp step in f_x).
struct ScenarioInfo {
  VehicleType vehicle;
  std::string_view name;
  std::string_view summary;
  double default_duration_s;
};

/// The catalogue: every scenario of every vehicle.
std::span<const ScenarioInfo> scenarios();
/// nullptr when the vehicle has no scenario of that name.
const ScenarioInfo* find_scenario(VehicleType vehicle, std::string_view name);
/// Shortest duration holding one complete maneuver of the scenario, s (whole seconds).
double minimum_duration(const ScenarioInfo& scenario);

inline constexpr double kMinRateHz = 25.0;  ///< above twice the 12 Hz stopband edge
inline constexpr double kMaxRateHz = 1000.0;
inline constexpr double kMaxDurationS = 3600.0;
/// The signals are synthesised at an integer multiple of the output rate of at least this.
inline constexpr double kMinInternalRateHz = 200.0;
/// Bound on duration × synthesis rate (memory: ~0.3 kB per synthesis sample).
inline constexpr double kMaxInternalSamples = 1.0e6;

struct ManeuverRequest {
  VehicleType vehicle = VehicleType::kCar;
  std::string scenario;
  std::optional<double> duration_s;  ///< default: the scenario's
  std::uint64_t seed = 1;
  double rate_hz = 100.0;
};

enum class ManeuverStatus {
  kOk,
  kUnknownScenario,
  kBadDuration,  ///< not finite, below the scenario's minimum, above kMaxDurationS, or more
                 ///< than kMaxInternalSamples at the requested rate
  kBadRate,      ///< not finite or outside [kMinRateHz, kMaxRateHz]
};

struct ManeuverResult {
  ManeuverStatus status = ManeuverStatus::kOk;
  std::string message;  ///< why, when status != kOk
};

struct Maneuver {
  formats::ReferenceSignal signal;  ///< t(k) = k / rate, k = 0 … ⌊duration · rate⌋
  std::vector<Segment> segments;    ///< the maneuvers played, in order
  double duration_s = 0.0;          ///< duration used (the request's or the default)
  double internal_rate_hz = 0.0;    ///< synthesis rate before band-limiting and decimation
};

/// Validates the request and generates the maneuver. Deterministic in (request, library version).
ManeuverResult generate_maneuver(const ManeuverRequest& request, Maneuver& out);

/// Comment lines for the CSV file: generator, vehicle, scenario, seed, duration, rate, band limit,
/// conventions, the maneuvers played and the command that regenerates the file.
std::vector<std::string> describe(const ManeuverRequest& request, const Maneuver& maneuver);

}  // namespace cablecue::maneuver
