// Car maneuver units. Magnitudes follow typical vehicle-dynamics test figures: lateral
// accelerations up to ~7.5 m/s² (double lane change, slalom, cornering), emergency braking to
// ~8.5 m/s², full-throttle launches of ~5.5 m/s² in first gear with torque dips at the shifts.
#include <array>
#include <cmath>
#include <numbers>
#include <optional>

#include "maneuver/car_track.hpp"
#include "maneuver/scenario_builders.hpp"

namespace cablecue::maneuver {

namespace {

constexpr double kPi = std::numbers::pi;
using CarUnit = Unit<CarTrack>;

enum class CarManeuver {
  kDoubleLaneChange,
  kBraking,
  kAcceleration,
  kSlalom,
  kRoadRoughness,
  kCornering,
  kStopAndGo,
};
constexpr std::array<std::string_view, 7> kCarUnitNames = {
    "double-lane-change", "braking",   "acceleration", "slalom",
    "road-roughness",     "cornering", "stop-and-go"};

std::optional<CarManeuver> car_maneuver(std::string_view name) {
  for (std::size_t i = 0; i < kCarUnitNames.size(); ++i) {
    if (kCarUnitNames[i] == name) return static_cast<CarManeuver>(i);
  }
  return std::nullopt;
}

// Events of one unit at offsets from its start.
struct CarEvents {
  enum class Channel { kLongitudinal, kLateral, kRoughness };
  struct Entry {
    Channel channel;
    double at;
    Profile profile;
  };
  struct Bump {
    double at, height, length;
  };
  std::vector<Entry> entries;
  std::vector<Bump> bumps;
  double speed_gain = 0.0;  // sum of the longitudinal integrals

  void longitudinal(double at, const Profile& p) {
    entries.push_back({Channel::kLongitudinal, at, p});
    speed_gain += p.integral();
  }
  void lateral(double at, const Profile& p) { entries.push_back({Channel::kLateral, at, p}); }
  void roughness(double at, const Profile& p) { entries.push_back({Channel::kRoughness, at, p}); }

  void emit(CarTrack& track, double t0) const {
    for (const auto& e : entries) {
      switch (e.channel) {
        case Channel::kLongitudinal:
          track.add_longitudinal(t0 + e.at, e.profile);
          break;
        case Channel::kLateral:
          track.add_lateral(t0 + e.at, e.profile);
          break;
        case Channel::kRoughness:
          track.add_roughness(t0 + e.at, e.profile);
          break;
      }
    }
    for (const auto& b : bumps) track.add_bump(t0 + b.at, b.height, b.length);  // needs speeds
  }
};

CarUnit make_unit(std::string_view name, double entry, double duration, CarEvents events) {
  const double exit = entry + events.speed_gain;
  return CarUnit{std::string(name), entry, exit, duration,
                 [ev = std::move(events)](CarTrack& track, double t0) { ev.emit(track, t0); }};
}

// Brings the car from the previous unit's speed to this unit's; returns the time used.
double adjust(CarEvents& ev, std::optional<double> entry, double speed) {
  const double from = entry.value_or(speed);
  const Profile p = speed_change(from, speed, speed > from ? 2.5 : 3.0, 0.8);
  ev.longitudinal(0.0, p);
  return p.duration();
}

CarUnit double_lane_change(Rng& rng, std::optional<double> entry, bool nominal) {
  const double speed = unit_speed(rng, entry, 18.0, 26.0, 22.0, nominal);
  const double accel = nominal ? 5.0 : rng.uniform(3.5, 7.5);
  const double width = nominal ? 3.5 : rng.uniform(3.2, 4.0);
  const double hold = nominal ? 1.5 : rng.uniform(0.8, 2.5);
  const double side = nominal ? 1.0 : rng.sign();
  const double lift = nominal ? 0.5 : rng.uniform(0.0, 1.2);
  const double period = std::sqrt(2.0 * kPi * width / accel);  // sine: W = a T² / 2π
  CarEvents ev;
  double t = adjust(ev, entry, speed) + 1.0;
  // Each lane change: ≈ one sine period of lateral acceleration, back to the initial heading.
  Profile lat;
  lat.wave(side * accel, period).hold(hold).wave(-side * accel, period);
  ev.lateral(t, lat);
  // The driver lifts off the throttle during the maneuver.
  ev.longitudinal(t, Profile().ramp_to(-lift, 0.6).hold(lat.duration() - 1.2).ramp_to(0.0, 0.6));
  t += lat.duration() + 1.0;
  return make_unit("double-lane-change", speed, t, std::move(ev));
}

CarUnit braking(Rng& rng, std::optional<double> entry, bool nominal) {
  const double speed = unit_speed(rng, entry, 24.0, 34.0, 28.0, nominal);
  const double decel = nominal ? 7.5 : rng.uniform(4.5, 8.5);
  const double onset = nominal ? 0.25 : rng.uniform(0.15, 0.4);
  const double release = nominal ? 0.35 : rng.uniform(0.25, 0.5);
  const double standstill = nominal ? 2.0 : rng.uniform(1.5, 3.0);
  CarEvents ev;
  double t = adjust(ev, entry, speed) + 1.0;
  // Stops exactly: decel · (onset/2 + hold + release/2) = speed.
  const double hold = speed / decel - 0.5 * (onset + release);
  const Profile brake = Profile().ramp_to(-decel, onset).hold(hold).ramp_to(0.0, release);
  ev.longitudinal(t, brake);
  t += brake.duration() + standstill;
  return make_unit("braking", speed, t, std::move(ev));
}

CarUnit acceleration(Rng& rng, std::optional<double> entry, bool nominal) {
  constexpr std::array<double, 4> kGearAccel = {5.5, 4.2, 3.0, 2.2};
  constexpr std::array<double, 4> kGearTime = {2.0, 2.8, 3.5, 4.0};
  const double standstill = nominal ? 1.5 : rng.uniform(1.0, 2.5);
  const int gears = nominal ? 3 : rng.integer(3, 4);
  const double grip = nominal ? 1.0 : rng.uniform(0.85, 1.05);
  CarEvents ev;
  double t = adjust(ev, entry, 0.0) + standstill;
  Profile p;
  for (int g = 0; g < gears; ++g) {
    const auto i = static_cast<std::size_t>(g);
    const double a = kGearAccel[i] * grip;
    const double time = kGearTime[i] * (nominal ? 1.0 : rng.uniform(0.85, 1.15));
    if (g == 0) {
      p.ramp_to(a, 0.35);
    } else {  // clutch open: torque drops, a little engine drag, then the next gear bites
      p.ramp_to(-0.3, 0.12).hold(nominal ? 0.18 : rng.uniform(0.12, 0.3)).ramp_to(a, 0.25);
    }
    p.linear_to(0.85 * a, time);  // falls with engine torque and drag
  }
  p.ramp_to(0.0, 0.6);
  ev.longitudinal(t, p);
  t += p.duration() + 1.0;
  return make_unit("acceleration", 0.0, t, std::move(ev));
}

CarUnit slalom(Rng& rng, std::optional<double> entry, bool nominal) {
  const double speed = unit_speed(rng, entry, 13.0, 19.0, 16.0, nominal);
  const double spacing = nominal ? 18.0 : rng.uniform(15.0, 21.0);  // cone spacing, m
  const double accel = nominal ? 5.0 : rng.uniform(4.0, 7.0);
  const int cycles = nominal ? 3 : rng.integer(3, 5);
  const double side = nominal ? 1.0 : rng.sign();
  const double period = 2.0 * spacing / speed;
  CarEvents ev;
  double t = adjust(ev, entry, speed) + 1.0;
  Profile lat;
  lat.ramp_to(0.5 * side * accel, period / 4);
  double sign = -side;
  for (int k = 0; k < 2 * cycles - 1; ++k, sign = -sign) lat.ramp_to(sign * accel, period / 2);
  lat.ramp_to(0.0, period / 4);
  ev.lateral(t, lat);
  t += lat.duration() + 1.0;
  return make_unit("slalom", speed, t, std::move(ev));
}

CarUnit road_roughness(Rng& rng, std::optional<double> entry, bool nominal) {
  const double speed = unit_speed(rng, entry, 18.0, 27.0, 22.0, nominal);
  const double span = nominal ? 10.0 : rng.uniform(10.0, 16.0);
  const double extra = nominal ? 2.0 : rng.uniform(1.5, 3.0);  // 2.5 … 4 × a normal road
  const int bumps = nominal ? 1 : rng.integer(1, 3);
  CarEvents ev;
  double t = adjust(ev, entry, speed) + 0.5;
  ev.roughness(t, Profile().ramp_to(extra, 1.5).hold(span - 3.0).ramp_to(0.0, 1.5));
  for (int k = 0; k < bumps; ++k) {
    const double slot = span / bumps;
    const double at = t + slot * (k + 0.5) + (nominal ? 0.0 : rng.uniform(-0.25, 0.25) * slot);
    const bool pothole = !nominal && rng.uniform() < 0.35;
    const double height =
        nominal ? 0.03 : (pothole ? -rng.uniform(0.02, 0.04) : rng.uniform(0.02, 0.05));
    ev.bumps.push_back({at, height, nominal ? 1.0 : rng.uniform(0.3, 3.0)});
  }
  t += span + 0.5;
  return make_unit("road-roughness", speed, t, std::move(ev));
}

CarUnit cornering(Rng& rng, std::optional<double> entry, bool nominal) {
  const double speed = unit_speed(rng, entry, 22.0, 29.0, 25.0, nominal);
  const double corner_speed = speed * (nominal ? 0.7 : rng.uniform(0.6, 0.8));
  const double decel = nominal ? 4.0 : rng.uniform(3.0, 6.0);
  const double accel = nominal ? 6.0 : rng.uniform(4.5, 7.5);
  const double rise = nominal ? 1.5 : rng.uniform(1.2, 2.0);  // clothoid entry and exit
  const double heading = nominal ? kPi / 2 : rng.uniform(kPi / 3, 2 * kPi / 3);
  const double side = nominal ? 1.0 : rng.sign();
  CarEvents ev;
  double t = adjust(ev, entry, speed) + 1.0;
  const Profile brake = speed_change(speed, corner_speed, decel, 0.4);
  ev.longitudinal(t, brake);
  t += std::max(0.0, brake.duration() - 0.3);  // turn in while still braking a little
  // Heading change = a / u · (rise + hold).
  const double hold = std::max(0.5, heading * corner_speed / accel - rise);
  ev.lateral(t, Profile().ramp_to(side * accel, rise).hold(hold).ramp_to(0.0, rise));
  const double exit = t + rise + hold;
  const Profile out = speed_change(corner_speed, speed, 3.0, 0.6);  // power out of the exit
  ev.longitudinal(exit, out);
  t = std::max(exit + rise, exit + out.duration()) + 0.5;
  return make_unit("cornering", speed, t, std::move(ev));
}

CarUnit stop_and_go(Rng& rng, std::optional<double> entry, bool nominal) {
  const double wait = nominal ? 2.0 : rng.uniform(1.5, 3.5);
  const double top = nominal ? 11.0 : rng.uniform(8.0, 14.0);
  const double a = nominal ? 2.5 : rng.uniform(1.8, 3.2);
  const double cruise = nominal ? 2.0 : rng.uniform(1.5, 5.0);
  const double b = nominal ? 3.0 : rng.uniform(2.2, 4.0);
  CarEvents ev;
  double t = adjust(ev, entry, 0.0) + wait;
  // Two equal holds around an automatic gear shift, sized to reach `top`.
  const auto pull_away = [a](double h) {
    return Profile()
        .ramp_to(a, 0.6)
        .hold(h)
        .ramp_to(0.4 * a, 0.2)
        .hold(0.15)
        .ramp_to(0.85 * a, 0.25)
        .hold(h)
        .ramp_to(0.0, 0.8);
  };
  const double h = std::max(0.0, (top - pull_away(0.0).integral()) / (1.85 * a));
  const Profile go = pull_away(h);
  ev.longitudinal(t, go);
  t += go.duration() + cruise;
  const double reached = go.integral();
  const Profile stop = Profile().ramp_to(-b, 0.6).hold(reached / b - 0.5).ramp_to(0.0, 0.4);
  ev.longitudinal(t, stop);
  t += stop.duration() + 0.5;
  return make_unit("stop-and-go", 0.0, t, std::move(ev));
}

CarUnit make_car_unit(CarManeuver kind, Rng& rng, std::optional<double> entry, UnitVariant v) {
  const bool nominal = v == UnitVariant::kNominal;
  switch (kind) {
    case CarManeuver::kDoubleLaneChange:
      return double_lane_change(rng, entry, nominal);
    case CarManeuver::kBraking:
      return braking(rng, entry, nominal);
    case CarManeuver::kAcceleration:
      return acceleration(rng, entry, nominal);
    case CarManeuver::kSlalom:
      return slalom(rng, entry, nominal);
    case CarManeuver::kRoadRoughness:
      return road_roughness(rng, entry, nominal);
    case CarManeuver::kCornering:
      return cornering(rng, entry, nominal);
    case CarManeuver::kStopAndGo:
      return stop_and_go(rng, entry, nominal);
  }
  return braking(rng, entry, nominal);
}

// Test signal: a rigid car at 10 m/s brakes at 2 m/s² from t = 5 s to standstill at t = 10 s,
// with raised-cosine edges of 0.1 s: f_x steps 0 → +2 → 0 in 70 ms (10–90 %) with 2 % ringing
// from the 10 Hz band limit (a 50 ms edge would ring by 6 %).
constexpr double kStepStart = 5.0;
constexpr double kStepEdge = 0.1;
constexpr double kStepSpeed = 10.0;
constexpr double kStepDecel = 2.0;
constexpr double kStepMinimum = 12.0;

BuiltManeuver build_step(double duration_s, double rate_hz, std::uint64_t seed) {
  CarTrack track(duration_s, rate_hz, kStepSpeed, CarParameters::rigid(), noise_seed(seed));
  const double hold = kStepSpeed / kStepDecel - kStepEdge;
  const Profile brake =
      Profile().ramp_to(-kStepDecel, kStepEdge).hold(hold).ramp_to(0.0, kStepEdge);
  track.add_longitudinal(kStepStart, brake);
  return BuiltManeuver{track.motion(),
                       {Segment{"step", kStepStart, kStepStart + brake.duration()}}};
}

}  // namespace

BuiltManeuver build_car_maneuver(std::string_view scenario, double duration_s, double rate_hz,
                                 std::uint64_t seed) {
  if (scenario == "step") return build_step(duration_s, rate_hz, seed);
  const std::optional<CarManeuver> fixed = car_maneuver(scenario);  // nullopt: mix
  Rng rng(seed);
  const auto make = [&](Rng& r, std::optional<double> entry, UnitVariant v) {
    const CarManeuver kind =
        fixed ? *fixed
              : static_cast<CarManeuver>(r.integer(0, static_cast<int>(kCarUnitNames.size()) - 1));
    return make_car_unit(kind, r, entry, v);
  };
  const UnitPlan<CarTrack> plan = plan_units<CarTrack>(duration_s, rng, make);
  CarTrack track(duration_s, rate_hz, plan.units.empty() ? 20.0 : plan.initial_speed,
                 CarParameters{}, noise_seed(seed));
  std::vector<Segment> segments = emit_plan(plan, track);
  return BuiltManeuver{track.motion(), std::move(segments)};
}

double car_minimum_duration(std::string_view scenario) {
  if (scenario == "step") return kStepMinimum;
  double longest = 0.0;
  for (std::size_t i = 0; i < kCarUnitNames.size(); ++i) {
    if (scenario != "mix" && scenario != kCarUnitNames[i]) continue;
    Rng unused(0);
    const CarUnit u =
        make_car_unit(static_cast<CarManeuver>(i), unused, std::nullopt, UnitVariant::kNominal);
    longest = std::max(longest, u.duration_s);
  }
  return std::ceil(longest + 2.0 * kLeadTimeS);
}

}  // namespace cablecue::maneuver
