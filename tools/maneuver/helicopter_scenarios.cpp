// Helicopter maneuver units: gentle flight-path accelerations (≤ ~3 m/s²), large and fast
// rotations (pedal turns up to ~50 °/s, banks up to 40°, pitch ±15° in transitions).
#include <array>
#include <cmath>
#include <numbers>
#include <optional>

#include "maneuver/helicopter_track.hpp"
#include "maneuver/scenario_builders.hpp"

namespace cablecue::maneuver {

namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kDeg = kPi / 180.0;
using HeliUnit = Unit<HelicopterTrack>;

enum class HeliManeuver { kHover, kPedalTurn, kTransition, kClimbDescent, kBankedTurn, kVibration };
constexpr std::array<std::string_view, 6> kHeliUnitNames = {
    "hover", "pedal-turn", "transition", "climb-descent", "banked-turn", "rotor-vibration"};

std::optional<HeliManeuver> heli_maneuver(std::string_view name) {
  for (std::size_t i = 0; i < kHeliUnitNames.size(); ++i) {
    if (kHeliUnitNames[i] == name) return static_cast<HeliManeuver>(i);
  }
  return std::nullopt;
}

struct HeliEvents {
  enum class Channel { kForward, kSideways, kVertical, kYawRate, kTurbulence, kVibration };
  struct Entry {
    Channel channel;
    double at;
    Profile profile;
  };
  std::vector<Entry> entries;
  double speed_gain = 0.0;  // sum of the forward integrals

  void add(Channel c, double at, const Profile& p) {
    entries.push_back({c, at, p});
    if (c == Channel::kForward) speed_gain += p.integral();
  }
  void emit(HelicopterTrack& track, double t0) const {
    for (const auto& e : entries) {
      const double t = t0 + e.at;
      switch (e.channel) {
        case Channel::kForward:
          track.add_forward(t, e.profile);
          break;
        case Channel::kSideways:
          track.add_sideways(t, e.profile);
          break;
        case Channel::kVertical:
          track.add_vertical(t, e.profile);
          break;
        case Channel::kYawRate:
          track.add_yaw_rate(t, e.profile);
          break;
        case Channel::kTurbulence:
          track.add_turbulence(t, e.profile);
          break;
        case Channel::kVibration:
          track.add_vibration(t, e.profile);
          break;
      }
    }
  }
};
using Ch = HeliEvents::Channel;

HeliUnit make_unit(std::string_view name, double entry, double duration, HeliEvents events) {
  const double exit = entry + events.speed_gain;
  return HeliUnit{
      std::string(name), entry, exit, duration,
      [ev = std::move(events)](HelicopterTrack& track, double t0) { ev.emit(track, t0); }};
}

double adjust(HeliEvents& ev, std::optional<double> entry, double speed) {
  const Profile p = speed_change(entry.value_or(speed), speed, 2.5, 1.5);
  ev.add(Ch::kForward, 0.0, p);
  return p.duration();
}

HeliUnit hover(Rng& rng, std::optional<double> entry, bool nominal) {
  const double accel = nominal ? 0.6 : rng.uniform(0.4, 1.0);
  const double period = nominal ? 5.0 : rng.uniform(4.0, 7.0);
  const double direction = nominal ? 0.5 * kPi : rng.uniform(-kPi, kPi);
  const double yaw = (nominal ? 1.0 : rng.sign()) * (nominal ? 0.15 : rng.uniform(0.08, 0.25));
  const double climb = (nominal ? 1.0 : rng.sign()) * (nominal ? 0.5 : rng.uniform(0.3, 0.8));
  HeliEvents ev;
  double t = adjust(ev, entry, 0.0) + 1.0;
  // Reposition a few metres, then correct heading and height together.
  ev.add(Ch::kForward, t, Profile().wave(accel * std::cos(direction), period));
  ev.add(Ch::kSideways, t, Profile().wave(accel * std::sin(direction), period));
  t += period + 1.0;
  ev.add(Ch::kYawRate, t, Profile().ramp_to(yaw, 1.0).ramp_to(0.0, 1.0));
  ev.add(Ch::kVertical, t, Profile().wave(climb, 4.0));
  t += 5.0;
  return make_unit("hover", 0.0, t, std::move(ev));
}

HeliUnit pedal_turn(Rng& rng, std::optional<double> entry, bool nominal) {
  const double rate = nominal ? 0.7 : rng.uniform(0.45, 0.9);
  const double rise = nominal ? 1.5 : rng.uniform(1.2, 2.0);
  const double angle = (nominal || rng.uniform() < 0.5) ? kPi : 2.0 * kPi;  // half or full turn
  const double side = nominal ? 1.0 : rng.sign();
  HeliEvents ev;
  double t = adjust(ev, entry, 0.0) + 1.0;
  // Turned angle = rate · (rise + hold).
  const double hold = std::max(0.0, angle / rate - rise);
  ev.add(Ch::kYawRate, t, Profile().ramp_to(side * rate, rise).hold(hold).ramp_to(0.0, rise));
  t += 2.0 * rise + hold + 1.5;
  return make_unit("pedal-turn", 0.0, t, std::move(ev));
}

HeliUnit transition(Rng& rng, std::optional<double> entry, bool nominal) {
  const double cruise = nominal ? 30.0 : rng.uniform(25.0, 38.0);
  const double accel = nominal ? 2.5 : rng.uniform(1.8, 3.0);
  const double decel = nominal ? 2.5 : rng.uniform(1.8, 3.0);
  const double dwell = nominal ? 3.0 : rng.uniform(2.0, 6.0);
  HeliEvents ev;
  double t = adjust(ev, entry, 0.0) + 1.0;
  // Nose down and accelerate into forward flight, gaining some height; then flare back to hover.
  const Profile go = speed_change(0.0, cruise, accel, 1.5);
  ev.add(Ch::kForward, t, go);
  ev.add(Ch::kVertical, t, Profile().wave(0.8, 6.0));
  t += go.duration() + dwell;
  const Profile stop = speed_change(cruise, 0.0, decel, 1.5);
  ev.add(Ch::kForward, t, stop);
  ev.add(Ch::kVertical, t, Profile().wave(-0.6, 6.0));
  t += stop.duration() + 1.5;
  return make_unit("transition", 0.0, t, std::move(ev));
}

HeliUnit climb_descent(Rng& rng, std::optional<double> entry, bool nominal) {
  const double speed = unit_speed(rng, entry, 28.0, 40.0, 32.0, nominal);
  const double accel = nominal ? 1.8 : rng.uniform(1.2, 2.5);
  const double climb = nominal ? 2.5 : rng.uniform(2.0, 4.0);
  const double descent = nominal ? 2.5 : rng.uniform(2.0, 4.0);
  HeliEvents ev;
  double t = adjust(ev, entry, speed) + 1.0;
  const auto push = [&](double sign) {  // collective step: climb rate changes by 1.2 · accel
    ev.add(Ch::kVertical, t, Profile().ramp_to(sign * accel, 0.8).hold(0.4).ramp_to(0.0, 0.8));
    t += 2.0;
  };
  push(1.0);
  t += climb;
  push(-1.0);
  t += 1.0;
  push(-1.0);
  t += descent;
  push(1.0);
  t += 1.0;
  return make_unit("climb-descent", speed, t, std::move(ev));
}

HeliUnit banked_turn(Rng& rng, std::optional<double> entry, bool nominal) {
  const double speed = unit_speed(rng, entry, 35.0, 48.0, 40.0, nominal);
  const double bank = (nominal ? 30.0 : rng.uniform(20.0, 40.0)) * kDeg;
  const double roll_rate = (nominal ? 15.0 : rng.uniform(10.0, 20.0)) * kDeg;  // peak
  const double heading = nominal ? 0.5 * kPi : rng.uniform(kPi / 3.0, kPi);
  const double side = nominal ? 1.0 : rng.sign();
  HeliEvents ev;
  double t = adjust(ev, entry, speed) + 1.0;
  // Coordinated turn: u ψ̇ = g tan(bank); a raised-cosine roll-in peaks at π/2 · bank / rise.
  const double yaw_rate = kStandardGravity * std::tan(bank) / speed;
  const double rise = 0.5 * kPi * bank / roll_rate;
  const double hold = std::max(0.0, heading / yaw_rate - rise);
  ev.add(Ch::kYawRate, t, Profile().ramp_to(side * yaw_rate, rise).hold(hold).ramp_to(0.0, rise));
  t += 2.0 * rise + hold + 1.0;
  return make_unit("banked-turn", speed, t, std::move(ev));
}

HeliUnit rotor_vibration(Rng& rng, std::optional<double> entry, bool nominal) {
  const double speed = unit_speed(rng, entry, 55.0, 68.0, 60.0, nominal);
  const double span = nominal ? 10.0 : rng.uniform(10.0, 14.0);
  const double vibration = nominal ? 2.0 : rng.uniform(1.5, 3.0);
  const double turbulence = nominal ? 1.5 : rng.uniform(1.0, 2.5);
  const double pull = nominal ? 0.8 : rng.uniform(0.5, 1.2);
  HeliEvents ev;
  double t = adjust(ev, entry, speed) + 0.5;
  // High-speed flight in rough air: the rotor vibrates more, worst in a pull-up.
  ev.add(Ch::kVibration, t, Profile().ramp_to(vibration, 2.0).hold(span - 4.0).ramp_to(0.0, 2.0));
  ev.add(Ch::kTurbulence, t, Profile().ramp_to(turbulence, 2.0).hold(span - 4.0).ramp_to(0.0, 2.0));
  ev.add(Ch::kVertical, t + 0.5 * span - 2.0, Profile().wave(pull, 4.0));
  t += span + 0.5;
  return make_unit("rotor-vibration", speed, t, std::move(ev));
}

HeliUnit make_heli_unit(HeliManeuver kind, Rng& rng, std::optional<double> entry, UnitVariant v) {
  const bool nominal = v == UnitVariant::kNominal;
  switch (kind) {
    case HeliManeuver::kHover:
      return hover(rng, entry, nominal);
    case HeliManeuver::kPedalTurn:
      return pedal_turn(rng, entry, nominal);
    case HeliManeuver::kTransition:
      return transition(rng, entry, nominal);
    case HeliManeuver::kClimbDescent:
      return climb_descent(rng, entry, nominal);
    case HeliManeuver::kBankedTurn:
      return banked_turn(rng, entry, nominal);
    case HeliManeuver::kVibration:
      return rotor_vibration(rng, entry, nominal);
  }
  return hover(rng, entry, nominal);
}

}  // namespace

BuiltManeuver build_helicopter_maneuver(std::string_view scenario, double duration_s,
                                        double rate_hz, std::uint64_t seed) {
  const std::optional<HeliManeuver> fixed = heli_maneuver(scenario);  // nullopt: mix
  Rng rng(seed);
  const auto make = [&](Rng& r, std::optional<double> entry, UnitVariant v) {
    const HeliManeuver kind =
        fixed
            ? *fixed
            : static_cast<HeliManeuver>(r.integer(0, static_cast<int>(kHeliUnitNames.size()) - 1));
    return make_heli_unit(kind, r, entry, v);
  };
  const UnitPlan<HelicopterTrack> plan = plan_units<HelicopterTrack>(duration_s, rng, make);
  HelicopterTrack track(duration_s, rate_hz, plan.units.empty() ? 0.0 : plan.initial_speed,
                        HelicopterParameters{}, noise_seed(seed));
  std::vector<Segment> segments = emit_plan(plan, track);
  return BuiltManeuver{track.motion(), std::move(segments)};
}

double helicopter_minimum_duration(std::string_view scenario) {
  double longest = 0.0;
  for (std::size_t i = 0; i < kHeliUnitNames.size(); ++i) {
    if (scenario != "mix" && scenario != kHeliUnitNames[i]) continue;
    Rng unused(0);
    const HeliUnit u =
        make_heli_unit(static_cast<HeliManeuver>(i), unused, std::nullopt, UnitVariant::kNominal);
    longest = std::max(longest, u.duration_s);
  }
  return std::ceil(longest + 2.0 * kLeadTimeS);
}

}  // namespace cablecue::maneuver
