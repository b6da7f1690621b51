// The classical washout baseline: filter discretisation, holding at rest, tilt coordination
// with its rate and angle limits, washout of sustained cues back to neutral, force bounds,
// parameter checks, no allocation per step, the closed-loop replay of a shipped maneuver, and
// the position box on braking maneuvers the washout was not tuned on.
#include "cablecue/control/washout.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "../support/allocation_counter.hpp"
#include "cablecue/config/configuration.hpp"
#include "cablecue/formats/reference_csv.hpp"
#include "cablecue/model/quaternion.hpp"
#include "cablecue/plant/rigid_body_plant.hpp"
#include "maneuver/maneuver.hpp"
#include "replay.hpp"

namespace cablecue {
namespace {

namespace fs = std::filesystem;
constexpr double kPi = 3.14159265358979323846;
constexpr double kT = 0.05;

Output at_rest() {
  Output y = Output::Zero();
  y(2) = -9.81;
  return y;
}

double dc_gain(const control::BiquadCoefficients& c) {
  return (c.b0 + c.b1 + c.b2) / (1.0 + c.a1 + c.a2);
}
double nyquist_gain(const control::BiquadCoefficients& c) {
  return (c.b0 - c.b1 + c.b2) / (1.0 - c.a1 + c.a2);
}

/// Closed loop of the washout and the CVODES plant over `steps` samples of one reference.
struct Loop {
  MachineParameters machine = default_machine();
  control::ControllerSettings settings;
  control::WashoutModel model;
  control::WashoutData data;
  plant::RigidBodyPlant plant;
  control::WashoutCommand last;

  explicit Loop(const control::WashoutParameters& p = {})
      : model(machine, settings, p), plant(machine, plant::PlantSettings{}) {
    const State x0 = neutral_state(settings.neutral_position);
    EXPECT_EQ(plant.reset(x0), plant::PlantStatus::kOk);
    control::washout_reset(model, data, x0);
  }
  void run(const Output& y, int steps) {
    for (int k = 0; k < steps; ++k) {
      last = control::washout_step(model, data, y, plant.state());
      ASSERT_EQ(plant.step(last.forces, kT), plant::PlantStatus::kOk);
    }
  }
};

TEST(Washout, FiltersAreHighAndLowPassAfterDiscretisation) {
  const control::WashoutModel m(default_machine(), control::ControllerSettings{});
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(dc_gain(m.translation_hp2[i]), 0.0, 1e-12);
    EXPECT_NEAR(dc_gain(m.translation_hp1[i]), 0.0, 1e-12);
    EXPECT_NEAR(dc_gain(m.rotation_hp2[i]), 0.0, 1e-12);
    EXPECT_NEAR(nyquist_gain(m.translation_hp2[i]), 1.0, 1e-9);
    EXPECT_NEAR(nyquist_gain(m.rotation_hp2[i]), 1.0, 1e-9);
  }
  EXPECT_NEAR(dc_gain(m.tilt_lp2), 1.0, 1e-12);
  EXPECT_NEAR(nyquist_gain(m.tilt_lp2), 0.0, 1e-9);
}

TEST(Washout, HoldsThePlatformAtRest) {
  Loop loop;
  loop.run(at_rest(), 100);
  const State x = loop.plant.state();
  EXPECT_EQ(loop.last.status, control::WashoutStatus::kTracked);
  EXPECT_LT((x.segment<3>(idx::kPosition) - loop.settings.neutral_position).norm(), 1e-3);
  EXPECT_LT(x.segment<3>(idx::kQuaternion + 1).norm(), 1e-4);
  EXPECT_LT(x.segment<3>(idx::kVelocity).norm(), 1e-3);
  // The specific force felt is the reference's (gravity only).
  const Output y = output(RobotModel(loop.machine), x, loop.last.forces);
  EXPECT_LT((y - at_rest()).norm(), 1e-3);
}

TEST(Washout, TiltCoordinationIsRateLimitedAndSustainsTheCue) {
  control::WashoutParameters p;
  p.tilt_rate_max_deg_s = 4.0;
  p.tilt_max_deg = 20.0;
  Loop loop(p);
  Output brake = at_rest();
  brake(0) = 2.0;  // sustained braking, f_x = +2 m/s²
  double previous_pitch = 0.0;
  for (int k = 0; k < 400; ++k) {  // 20 s
    loop.run(brake, 1);
    const double pitch = loop.data.tilt(1);
    EXPECT_LE(std::abs(pitch - previous_pitch), 4.0 * kPi / 180.0 * kT + 1e-12);
    EXPECT_LE(std::abs(pitch), 20.0 * kPi / 180.0 + 1e-12);
    previous_pitch = pitch;
  }
  // Pitched nose up so that gravity supplies the sustained f_x; the translational channel has
  // washed out back towards the neutral position.
  const double expected_pitch = std::asin(p.tilt_gain * 2.0 / 9.81);
  EXPECT_NEAR(loop.data.tilt(1), expected_pitch, 1e-3);
  const State x = loop.plant.state();
  EXPECT_NEAR(euler_from_quaternion(x.segment<4>(idx::kQuaternion))(1), expected_pitch, 0.01);
  const Output y = output(RobotModel(loop.machine), x, loop.last.forces);
  EXPECT_NEAR(y(0), 9.81 * std::sin(expected_pitch), 0.05);
  EXPECT_LT(std::abs(x(idx::kPosition) - loop.settings.neutral_position(0)), 0.2);
}

TEST(Washout, SustainedYawRateWashesOutToNeutral) {
  Loop loop;
  Output turn = at_rest();
  turn(5) = 0.3;  // rad/s
  loop.run(turn, 40);
  const double yaw_early = euler_from_quaternion(loop.plant.state().segment<4>(3))(2);
  EXPECT_GT(yaw_early, 0.001);  // the onset is reproduced ...
  loop.run(turn, 400);
  const State x = loop.plant.state();
  EXPECT_LT(std::abs(euler_from_quaternion(x.segment<4>(3))(2)), 0.2 * yaw_early);  // ... not held
  EXPECT_LT(std::abs(x(idx::kAngularVelocity + 2)), 0.01);
}

TEST(Washout, ForcesStayWithinTheBoundsForAnImpossibleCue) {
  Loop loop;
  Output y = at_rest();
  y(0) = 400.0;
  y(1) = -400.0;
  y(3) = 20.0;
  y(4) = 20.0;
  const control::WashoutCommand c =
      control::washout_step(loop.model, loop.data, y, loop.plant.state());
  EXPECT_NE(c.status, control::WashoutStatus::kTracked);
  EXPECT_TRUE(c.forces.allFinite());
  EXPECT_GE(c.forces.minCoeff(), loop.model.force_min());
  EXPECT_LE(c.forces.maxCoeff(), loop.model.force_max());
  EXPECT_LT(c.wrench_scale, 1.0);
}

TEST(Washout, NonFiniteReferenceIsTreatedAsRest) {
  Loop a, b;
  Output bad = at_rest();
  bad(1) = std::numeric_limits<double>::quiet_NaN();
  const control::WashoutCommand ca = control::washout_step(a.model, a.data, bad, a.plant.state());
  const control::WashoutCommand cb =
      control::washout_step(b.model, b.data, at_rest(), b.plant.state());
  EXPECT_TRUE(ca.forces.allFinite());
  EXPECT_EQ(ca.forces, cb.forces);
}

TEST(Washout, RejectsInvalidParametersAndSetsThemByName) {
  const MachineParameters m = default_machine();
  const control::ControllerSettings s;
  control::WashoutParameters p;
  p.translation_frequency(1) = 0.0;
  EXPECT_THROW(control::WashoutModel(m, s, p), std::invalid_argument);
  p = {};
  p.tilt_max_deg = 95.0;
  EXPECT_THROW(control::WashoutModel(m, s, p), std::invalid_argument);
  p = {};
  p.rotation_frequency(2) = 100.0;  // above π/T
  EXPECT_THROW(control::WashoutModel(m, s, p), std::invalid_argument);

  p = {};
  p.position_limit_width(0) = 0.0;
  EXPECT_THROW(control::WashoutModel(m, s, p), std::invalid_argument);
  p = {};
  p.position_limit_margin(1) = -0.01;
  EXPECT_THROW(control::WashoutModel(m, s, p), std::invalid_argument);
  p = {};
  p.position_limit_margin(2) = 0.3;
  p.position_limit_width(2) = 1.2;  // 2 (0.3 + 1.2) = 3 m: no linear zone left in z (1 … 4 m)
  EXPECT_THROW(control::WashoutModel(m, s, p), std::invalid_argument);

  p = {};
  EXPECT_TRUE(control::set_washout_parameter(p, "tilt_gain", 0.25));
  EXPECT_TRUE(control::set_washout_parameter(p, "position_limit_margin_x", 0.2));
  EXPECT_EQ(p.position_limit_margin(0), 0.2);
  EXPECT_EQ(p.tilt_gain, 0.25);
  EXPECT_TRUE(control::set_washout_parameter(p, "translation_gain_y", 0.9));
  EXPECT_EQ(p.translation_gain(1), 0.9);
  EXPECT_TRUE(control::set_washout_parameter(p, "rotation_frequency", 1.5));
  EXPECT_EQ(p.rotation_frequency, Vector3::Constant(1.5));
  EXPECT_FALSE(control::set_washout_parameter(p, "tilt_gainx", 1.0));
  EXPECT_FALSE(control::set_washout_parameter(p, "translation_gain_w", 1.0));
  for (const auto& name : control::washout_parameter_names())
    EXPECT_TRUE(control::set_washout_parameter(p, name, 1.0)) << name;
}

TEST(Washout, StepAllocatesNothing) {
  Loop loop;
  Output y = at_rest();
  y(0) = 3.0;
  y(3) = 0.2;
  State x = loop.plant.state();
  testing::AllocationCounter counter;
  for (int k = 0; k < 50; ++k) {
    y(1) = 30.0 * std::sin(0.3 * k);  // also through the scaled and saturated paths
    const control::WashoutCommand c = control::washout_step(loop.model, loop.data, y, x);
    x = loop.data.predicted_next;
    EXPECT_TRUE(c.forces.allFinite());
  }
  control::washout_reset(loop.model, loop.data, neutral_state());
  EXPECT_EQ(counter.count(), 0u);
}

TEST(Washout, ReplaysAShippedManeuverInsideTheWorkspace) {
  const fs::path source = CABLECUE_SOURCE_DIR;
  auto loaded = config::load_configuration(source / "config" / "cablecue.yaml");
  ASSERT_TRUE(loaded.ok()) << loaded.error_text();
  formats::ReferenceSignal reference;
  std::string error;
  ASSERT_TRUE(formats::read_reference_csv(source / "data" / "maneuvers" / "car_braking.csv",
                                          reference, error))
      << error;
  tools::ReplayOptions options;
  options.controller = "washout";
  nlohmann::json summary;
  ASSERT_TRUE(tools::run_replay(loaded.value(), reference, options, summary, error)) << error;
  EXPECT_EQ(summary["controller"], "washout");
  EXPECT_EQ(summary["violations"]["workspace"], 0);
  EXPECT_EQ(summary["violations"]["velocity"], 0);
  EXPECT_EQ(summary["violations"]["cable_force"], 0);
  // It moves the platform and cues better than a platform that stays still.
  EXPECT_GT(summary["peak"]["position_m"][0].get<double>(), 0.2);
  EXPECT_LT(summary["rms"]["e_y"].get<double>(),
            0.9 * summary["still_platform_rms"]["e_y"].get<double>());
  const fs::path out = fs::temp_directory_path() / "cablecue_test_washout.json";
  std::ofstream(out) << summary.dump();
  const fs::path checker = source / "tests" / "cablecue_test" / "contract.py";
  const std::string cmd =
      "/usr/bin/python3 " + checker.string() + " replay " + out.string() + " > /dev/null";
  EXPECT_EQ(std::system(cmd.c_str()), 0);
}

// The position limiter: a cue that would carry the filters' position far past the box (a held
// forward push of 15 m/s², filters at 2.5 m/s at the knee) leaves the command braking before
// the bound less the margin, with a continuous velocity (the exact derivative of the limited
// position; the braking is what stopping 2.5 m/s in the 0.5 m soft zone takes), and the command
// is the filters' own while they stay within the knees.
TEST(Washout, PositionLimiterApproachesTheShrunkBoxSmoothly) {
  Loop loop;
  const control::WashoutParameters& p = loop.model.parameters();
  const double bound = loop.settings.position_max(0) - p.position_limit_margin(0);
  Output push = at_rest();
  push(0) = -15.0;  // forward acceleration of 15 m/s², held (the filters' onset jump at k = 0)
  double previous_velocity = 0.0, largest_jump = 0.0, filter_peak = 0.0, peak = 0.0;
  for (int k = 0; k < 45; ++k) {  // 2.25 s, while the filters still move outwards
    const bool inside = loop.data.filter_position(0) < loop.model.position_knee_max(0);
    if (inside) {
      EXPECT_EQ(loop.data.position(0), loop.data.filter_position(0));
    }
    loop.run(push, 1);
    EXPECT_LT(loop.data.position(0), bound);
    filter_peak = std::max(filter_peak, loop.data.filter_position(0));
    peak = std::max(peak, loop.plant.state()(idx::kPosition));
    largest_jump = std::max(largest_jump, std::abs(loop.data.velocity(0) - previous_velocity));
    previous_velocity = loop.data.velocity(0);
  }
  EXPECT_GT(filter_peak, loop.settings.position_max(0) + 0.5);  // the filters alone leave the box
  EXPECT_GT(peak, loop.model.position_knee_max(0));             // the command uses the soft zone
  EXPECT_LT(peak, loop.settings.position_max(0));               // the platform stays inside
  EXPECT_LT(largest_jump, 0.5);  // m/s per sample, i.e. braking at < 10 m/s², not a stop
  EXPECT_LT(std::abs(loop.data.velocity(0)), 0.01);  // held at the shrunk box ...
  EXPECT_GT(loop.data.filter_velocity(0), 0.1);      // ... while the filters still move out
}

/// A car braking of the generator outside the shipped set, through the CSV form (6 decimals), so
/// that it is the file `cablecue-maneuver --type car --scenario braking --duration 40 --seed S
/// --rate 100` writes.
formats::ReferenceSignal braking_reference(std::uint64_t seed) {
  maneuver::ManeuverRequest request;
  request.vehicle = maneuver::VehicleType::kCar;
  request.scenario = "braking";
  request.duration_s = 40.0;
  request.seed = seed;
  maneuver::Maneuver m;
  const maneuver::ManeuverResult result = maneuver::generate_maneuver(request, m);
  EXPECT_EQ(result.status, maneuver::ManeuverStatus::kOk) << result.message;
  std::stringstream csv;
  formats::write_reference_csv(csv, m.signal);
  formats::ReferenceSignal signal;
  std::string error;
  EXPECT_TRUE(formats::read_reference_csv(csv, "braking", signal, error)) << error;
  return signal;
}

// The washout was tuned (with a 5 % margin) on the shipped maneuvers; other brakings of the same
// generator drove the platform out of the position box before it had a position limiter: seed 13 to
// x = −2.06 m (bound −2.0 m), seed 27 to z = 4.15 m (bound 4.0 m). The check is on the simulated
// platform, at every sample.
TEST(Washout, KeepsThePlatformInsideThePositionBoxOnBrakingsItWasNotTunedOn) {
  for (const std::uint64_t seed : {13u, 27u}) {
    SCOPED_TRACE("braking seed " + std::to_string(seed));
    const formats::ReferenceSignal reference = braking_reference(seed);
    const int steps = formats::grid_points(reference, kT);
    ASSERT_GT(steps, 700);
    const control::ReferenceHorizon grid =
        formats::resample(reference, reference.t.front(), kT, steps);
    Loop loop;
    const Vector3 lo = loop.settings.position_min, hi = loop.settings.position_max;
    Vector3 low = loop.settings.neutral_position, high = low;
    for (int k = 0; k < steps; ++k) {
      loop.run(grid.col(k), 1);
      const Vector3 r = loop.plant.state().segment<3>(idx::kPosition);
      low = low.cwiseMin(r);
      high = high.cwiseMax(r);
    }
    for (int i = 0; i < 3; ++i) {
      EXPECT_GE(low(i), lo(i)) << "axis " << i;
      EXPECT_LE(high(i), hi(i)) << "axis " << i;
    }
    // It still moves the platform for the braking (the limiter is not a standstill).
    const double x0 = loop.settings.neutral_position(0);
    EXPECT_GT(std::max(high(0) - x0, x0 - low(0)), 1.0);
  }
}

}  // namespace
}  // namespace cablecue
