#pragma once
/// @file
/// Lays maneuver units out on a file's timeline. A unit is one self-contained maneuver (a lane
/// change, a pedal turn, …) that starts at some vehicle speed and leaves the vehicle at another; it
/// brings its own speed adjustment when the entry speed differs from what it needs. Units are drawn
/// one by one until none of a few draws fits any more; the time left over is spread as steady
/// cruise (or hover) between them, so every file starts and ends in a steady state.

#include <algorithm>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "maneuver/signal_tools.hpp"

namespace cablecue::maneuver {

/// A time span of a file with the name of the maneuver played in it.
struct Segment {
  std::string name;
  double begin_s = 0.0;
  double end_s = 0.0;
};

enum class UnitVariant {
  kRandom,   ///< parameters drawn from the scenario's ranges
  kNominal,  ///< the scenario's nominal parameters (shortest variant; defines its minimum duration)
};

template <class Track>
struct Unit {
  std::string name;
  double entry_speed = 0.0;  ///< speed the unit starts at (after nothing else)
  double exit_speed = 0.0;   ///< speed it leaves the vehicle at
  double duration_s = 0.0;
  std::function<void(Track&, double t0)> emit;  ///< writes the unit's events from t0 on
};

template <class Track>
struct UnitPlan {
  double initial_speed = 0.0;
  std::vector<Unit<Track>> units;
  std::vector<double> start_s;  ///< start time of each unit
};

/// Speed a unit runs at: its nominal value, or drawn from [lo, hi] — near the entry speed (±3 m/s)
/// when that is inside the range already, so that repeated maneuvers need little adjustment.
inline double unit_speed(Rng& rng, std::optional<double> entry, double lo, double hi,
                         double nominal_value, bool nominal) {
  if (nominal) return nominal_value;
  if (entry && *entry >= lo && *entry <= hi) {
    return std::clamp(*entry + rng.uniform(-3.0, 3.0), lo, hi);
  }
  return rng.uniform(lo, hi);
}

/// Steady time at either end of a file.
inline constexpr double kLeadTimeS = 2.5;
/// Random draws tried for the next unit before the plan is closed.
inline constexpr int kUnitAttempts = 8;

/// make(rng, entry_speed, variant) returns a unit for a vehicle at entry_speed (std::nullopt for
/// the first unit: it picks its own and needs no adjustment). Returns an empty plan when not even
/// the nominal first unit fits into duration_s.
template <class Track, class MakeUnit>
UnitPlan<Track> plan_units(double duration_s, Rng& rng, MakeUnit&& make) {
  UnitPlan<Track> plan;
  const double available = duration_s - 2.0 * kLeadTimeS;
  double used = 0.0;
  std::optional<double> speed;
  const auto fits = [&](const Unit<Track>& u) { return used + u.duration_s <= available; };
  for (;;) {
    std::optional<Unit<Track>> unit;
    for (int attempt = 0; attempt < kUnitAttempts && !unit; ++attempt) {
      Unit<Track> candidate = make(rng, speed, UnitVariant::kRandom);
      if (fits(candidate)) unit = std::move(candidate);
    }
    if (!unit && !speed) {
      Unit<Track> candidate = make(rng, speed, UnitVariant::kNominal);
      if (fits(candidate)) unit = std::move(candidate);
    }
    if (!unit) break;
    if (!speed) plan.initial_speed = unit->entry_speed;
    speed = unit->exit_speed;
    used += unit->duration_s;
    plan.units.push_back(std::move(*unit));
  }
  const double gap =
      plan.units.empty() ? 0.0 : (available - used) / static_cast<double>(plan.units.size() + 1);
  double t = kLeadTimeS + gap;
  for (const auto& u : plan.units) {
    plan.start_s.push_back(t);
    t += u.duration_s + gap;
  }
  return plan;
}

/// Emits the plan into the track and returns the segments it occupies.
template <class Track>
std::vector<Segment> emit_plan(const UnitPlan<Track>& plan, Track& track) {
  std::vector<Segment> segments;
  for (std::size_t i = 0; i < plan.units.size(); ++i) {
    const auto& u = plan.units[i];
    u.emit(track, plan.start_s[i]);
    segments.push_back(Segment{u.name, plan.start_s[i], plan.start_s[i] + u.duration_s});
  }
  return segments;
}

}  // namespace cablecue::maneuver
