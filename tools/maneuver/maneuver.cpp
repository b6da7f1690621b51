#include "maneuver/maneuver.hpp"

#include <array>
#include <cmath>
#include <cstdio>

#include "maneuver/scenario_builders.hpp"
#include "maneuver/signal_tools.hpp"

#ifndef CABLECUE_VERSION
#define CABLECUE_VERSION "unknown"
#endif

namespace cablecue::maneuver {

namespace {

using V = VehicleType;
constexpr std::array<ScenarioInfo, 18> kScenarios = {{
    {V::kCar, "double-lane-change",
     "ISO 3888-style double lane change at 65-95 km/h, lateral acceleration up to 7.5 m/s^2", 35},
    {V::kCar, "braking", "braking to a stop from 85-120 km/h, 4.5-8.5 m/s^2, nose dive", 40},
    {V::kCar, "acceleration",
     "full-throttle launch through 3-4 gears with torque dips at each shift", 45},
    {V::kCar, "slalom", "slalom through cones 15-21 m apart at 45-70 km/h, up to 7 m/s^2", 35},
    {V::kCar, "road-roughness",
     "rough road stretches (band-limited vertical vibration) with bumps and potholes", 40},
    {V::kCar, "cornering",
     "brake, turn in on a clothoid, hold 60-120 deg of curve at up to 7.5 m/s^2, power out", 45},
    {V::kCar, "stop-and-go", "city traffic: pull away, cruise at 30-50 km/h, brake to a stop", 37},
    {V::kCar, "mix", "seeded random sequence of the car maneuvers above", 60},
    {V::kCar, "still", "vehicle at rest: (0, 0, -9.81, 0, 0, 0) throughout", 60},
    {V::kCar, "step",
     "sharp step in f_x: rigid car at 36 km/h brakes at 2 m/s^2 from t = 5 s to a stop at 10 s",
     20},
    {V::kHelicopter, "hover",
     "hover with position, heading and height corrections and a small reposition", 40},
    {V::kHelicopter, "pedal-turn", "hover turn of 180 or 360 deg at 26-52 deg/s", 40},
    {V::kHelicopter, "transition",
     "hover to forward flight (nose down, up to 3 m/s^2) and flare back to hover", 50},
    {V::kHelicopter, "climb-descent",
     "collective climbs and descents in cruise, vertical acceleration up to 2.5 m/s^2", 40},
    {V::kHelicopter, "banked-turn", "coordinated turns at 125-170 km/h, bank 20-40 deg", 42},
    {V::kHelicopter, "rotor-vibration",
     "fast cruise in rough air: strong 7 Hz one-per-revolution vibration and a pull-up", 30},
    {V::kHelicopter, "mix", "seeded random sequence of the helicopter maneuvers above", 60},
    {V::kHelicopter, "still", "vehicle at rest: (0, 0, -9.81, 0, 0, 0) throughout", 60},
}};
constexpr double kStillMinimum = 1.0;

// %g: shortest form of durations and rates.
std::string number(double v) {
  std::array<char, 64> buf{};
  std::snprintf(buf.data(), buf.size(), "%g", v);
  return buf.data();
}

std::string seconds(double v) {
  std::array<char, 64> buf{};
  std::snprintf(buf.data(), buf.size(), "%.2f", v);
  return buf.data();
}

}  // namespace

const char* to_string(VehicleType vehicle) {
  return vehicle == VehicleType::kCar ? "car" : "helicopter";
}

std::optional<VehicleType> parse_vehicle(std::string_view name) {
  if (name == "car") return VehicleType::kCar;
  if (name == "helicopter") return VehicleType::kHelicopter;
  return std::nullopt;
}

std::span<const ScenarioInfo> scenarios() {
  return kScenarios;
}

const ScenarioInfo* find_scenario(VehicleType vehicle, std::string_view name) {
  for (const auto& s : scenarios()) {
    if (s.vehicle == vehicle && s.name == name) return &s;
  }
  return nullptr;
}

double minimum_duration(const ScenarioInfo& s) {
  if (s.name == "still") return kStillMinimum;
  return s.vehicle == VehicleType::kCar ? car_minimum_duration(s.name)
                                        : helicopter_minimum_duration(s.name);
}

BuiltManeuver build_still(double duration_s, double rate_hz) {
  BuiltManeuver b;
  b.motion.rate_hz = rate_hz;
  b.motion.resize(static_cast<std::size_t>(std::floor(duration_s * rate_hz + 1e-9)) + 1);
  b.segments.push_back(Segment{"still", 0.0, duration_s});
  return b;
}

ManeuverResult generate_maneuver(const ManeuverRequest& request, Maneuver& out) {
  const ScenarioInfo* info = find_scenario(request.vehicle, request.scenario);
  if (info == nullptr) {
    std::string names;
    for (const auto& s : scenarios()) {
      if (s.vehicle != request.vehicle) continue;
      names += names.empty() ? "" : ", ";
      names += s.name;
    }
    return {ManeuverStatus::kUnknownScenario, "unknown " + std::string(to_string(request.vehicle)) +
                                                  " scenario '" + request.scenario +
                                                  "' (known: " + names + ")"};
  }
  if (!std::isfinite(request.rate_hz) || request.rate_hz < kMinRateHz ||
      request.rate_hz > kMaxRateHz) {
    return {ManeuverStatus::kBadRate, "rate " + number(request.rate_hz) + " Hz is outside [" +
                                          number(kMinRateHz) + ", " + number(kMaxRateHz) + "] Hz"};
  }
  const double duration = request.duration_s.value_or(info->default_duration_s);
  const double minimum = minimum_duration(*info);
  if (!std::isfinite(duration) || duration < minimum || duration > kMaxDurationS) {
    return {ManeuverStatus::kBadDuration, "duration " + number(duration) + " s is outside [" +
                                              number(minimum) + ", " + number(kMaxDurationS) +
                                              "] s for " + to_string(request.vehicle) +
                                              " scenario '" + request.scenario + "'"};
  }

  const int decimation = static_cast<int>(std::ceil(kMinInternalRateHz / request.rate_hz - 1e-9));
  const double internal_rate = decimation * request.rate_hz;
  if (duration * internal_rate > kMaxInternalSamples) {
    return {ManeuverStatus::kBadDuration,
            "duration " + number(duration) + " s at " + number(request.rate_hz) +
                " Hz is too long: at most " + number(kMaxInternalSamples / internal_rate) +
                " s at this rate"};
  }
  // Whole output samples only: the last internal sample is an output sample.
  const double span = std::floor(duration * request.rate_hz + 1e-9) / request.rate_hz;
  BuiltManeuver built;
  if (info->name == "still") {
    built = build_still(span, internal_rate);
  } else if (request.vehicle == VehicleType::kCar) {
    built = build_car_maneuver(info->name, span, internal_rate, request.seed);
  } else {
    built = build_helicopter_maneuver(info->name, span, internal_rate, request.seed);
  }
  out.signal = band_limit(inertial_signal(built.motion), internal_rate, decimation);
  out.segments = std::move(built.segments);
  out.duration_s = duration;
  out.internal_rate_hz = internal_rate;
  return {};
}

std::vector<std::string> describe(const ManeuverRequest& request, const Maneuver& m) {
  const ScenarioInfo* info = find_scenario(request.vehicle, request.scenario);
  std::vector<std::string> lines;
  lines.push_back(std::string("generator: cablecue-maneuver ") + CABLECUE_VERSION);
  lines.push_back(std::string("vehicle: ") + to_string(request.vehicle));
  lines.push_back("scenario: " + request.scenario +
                  (info != nullptr ? " - " + std::string(info->summary) : std::string()));
  lines.push_back("seed: " + std::to_string(request.seed));
  lines.push_back("duration_s: " + number(m.duration_s));
  lines.push_back("rate_hz: " + number(request.rate_hz) + " (synthesised at " +
                  number(m.internal_rate_hz) + " Hz)");
  lines.push_back(
      "band limit: zero-phase Kaiser FIR low-pass, -6 dB at 10 Hz, >= 80 dB from 12 Hz");
  lines.push_back(
      "convention: body frame x forward, y left, z up; f = R^T (g - a) in m/s^2 "
      "(at rest 0, 0, -9.81); omega in rad/s");
  for (const auto& s : m.segments) {
    lines.push_back("maneuver: " + s.name + " " + seconds(s.begin_s) + " - " + seconds(s.end_s) +
                    " s");
  }
  lines.push_back(std::string("command: cablecue-maneuver --type ") + to_string(request.vehicle) +
                  " --scenario " + request.scenario + " --duration " + number(m.duration_s) +
                  " --seed " + std::to_string(request.seed) + " --rate " + number(request.rate_hz) +
                  " --out FILE");
  return lines;
}

}  // namespace cablecue::maneuver
