// Maneuver generator: rest signal, band limit, kinematic consistency, the file it writes, CLI.
#include <gtest/gtest.h>

#include <unistd.h>
#include <cmath>
#include <complex>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <set>
#include <sstream>

#include "cablecue/model/quaternion.hpp"
#include "maneuver/car_track.hpp"
#include "maneuver/helicopter_track.hpp"
#include "maneuver/maneuver.hpp"
#include "maneuver/maneuver_cli.hpp"
#include "maneuver/signal_tools.hpp"
#include "maneuver/vehicle_motion.hpp"

namespace cablecue::maneuver {
namespace {

using formats::ReferenceSignal;

constexpr double kG = 9.81;

Maneuver generate(VehicleType vehicle, const std::string& scenario, double duration,
                  std::uint64_t seed = 1, double rate = 100.0) {
  ManeuverRequest r;
  r.vehicle = vehicle;
  r.scenario = scenario;
  r.duration_s = duration;
  r.seed = seed;
  r.rate_hz = rate;
  Maneuver m;
  const ManeuverResult result = generate_maneuver(r, m);
  EXPECT_EQ(result.status, ManeuverStatus::kOk) << result.message;
  return m;
}

// Sample of a band-limited track at time t (the output grid is k / rate).
Vector6 at(const ReferenceSignal& s, double t, double rate) {
  return s.y.col(static_cast<Eigen::Index>(std::lround(t * rate)));
}

ReferenceSignal band_limited(const VehicleMotion& m) {
  return band_limit(inertial_signal(m), m.rate_hz, 2);
}

// Fraction of the (mean-removed, Hann-windowed) energy of channel `c` of `s` above f_hz, by a
// direct DFT.
double energy_fraction_above(const ReferenceSignal& s, int c, double rate_hz, double f_hz) {
  const auto x = s.y.row(c);
  const auto n = x.size();
  Eigen::VectorXd w(n);
  const double mean = x.mean();
  for (Eigen::Index i = 0; i < n; ++i) {
    const double hann = 0.5 - 0.5 * std::cos(2.0 * std::numbers::pi * static_cast<double>(i) /
                                             static_cast<double>(n - 1));
    w(i) = (x(i) - mean) * hann;
  }
  const double total = w.squaredNorm() * static_cast<double>(n);  // Parseval: Σ|X_k|² = N Σ|x|²
  if (total == 0.0) return 0.0;
  double above = 0.0;
  for (Eigen::Index k = 1; k <= n / 2; ++k) {
    if (static_cast<double>(k) * rate_hz / static_cast<double>(n) <= f_hz) continue;
    std::complex<double> acc = 0.0;
    const double step = -2.0 * std::numbers::pi * static_cast<double>(k) / static_cast<double>(n);
    for (Eigen::Index i = 0; i < n; ++i)
      acc += w(i) * std::polar(1.0, step * static_cast<double>(i));
    above += 2.0 * std::norm(acc);  // bins k and n − k
  }
  return above / total;
}

// ---------------------------------------------------------------------------------------------
// Rest and conventions

TEST(Maneuver, StillIsExactlyRestForBothVehicles) {
  for (const VehicleType v : {VehicleType::kCar, VehicleType::kHelicopter}) {
    const Maneuver m = generate(v, "still", 60.0);
    ASSERT_EQ(m.signal.t.size(), 6001u);
    EXPECT_DOUBLE_EQ(m.signal.t[6000], 60.0);
    Vector6 rest;
    rest << 0.0, 0.0, -kG, 0.0, 0.0, 0.0;
    EXPECT_LT((m.signal.y.colwise() - rest).cwiseAbs().maxCoeff(), 1e-12);
  }
}

TEST(Maneuver, FilesStartAtRestOrInTrimmedFlight) {
  // Cars start cruising straight and hover-type helicopter scenarios in hover: both read as rest.
  // Helicopter scenarios in forward flight start in unaccelerated level flight: only gravity, in
  // a body pitched nose-down against drag, so |f| = g with f_x = g sin θ > 0.
  for (const auto& s : scenarios()) {
    const bool heli = s.vehicle == VehicleType::kHelicopter;
    const bool cruise = heli && (s.name == "banked-turn" || s.name == "climb-descent" ||
                                 s.name == "rotor-vibration");
    const Maneuver m = generate(s.vehicle, std::string(s.name), minimum_duration(s));
    const Vector6 y0 = m.signal.y.col(0);
    EXPECT_LT(y0.tail<3>().cwiseAbs().maxCoeff(), 1e-9) << s.name;
    EXPECT_NEAR(y0(1), 0.0, 1e-9) << s.name;
    EXPECT_NEAR(y0.head<3>().norm(), kG, 1e-9) << s.name;
    if (cruise) {
      EXPECT_GT(y0(0), 0.05) << s.name;
    } else if (!(heli && s.name == "mix")) {  // a helicopter mix may start either way
      EXPECT_NEAR(y0(0), 0.0, 1e-9) << s.name;
    }
  }
}

TEST(Maneuver, InertialSampleMatchesRotationMatrixOfTheCoreModel) {
  // f = Rᵀ (g − a) with R from the core's quaternion, ω from a finite difference of R(t).
  Rng rng(3);
  for (int trial = 0; trial < 20; ++trial) {
    const double roll = rng.uniform(-0.6, 0.6), pitch = rng.uniform(-0.6, 0.6);
    const double yaw = rng.uniform(-3.0, 3.0);
    const double roll_rate = rng.uniform(-1, 1), pitch_rate = rng.uniform(-1, 1);
    const double yaw_rate = rng.uniform(-1, 1);
    const Eigen::Vector3d a_heading(rng.uniform(-8, 8), rng.uniform(-8, 8), rng.uniform(-3, 3));
    const Vector6 y = inertial_sample(a_heading, roll, pitch, roll_rate, pitch_rate, yaw_rate);

    const Matrix3 r = rotation_matrix(quaternion_from_euler(roll, pitch, yaw));
    const Eigen::Vector3d a_world = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) * a_heading;
    const Eigen::Vector3d f = r.transpose() * (Eigen::Vector3d(0, 0, -kG) - a_world);
    EXPECT_LT((y.head<3>() - f).norm(), 1e-12);

    const double h = 1e-6;
    const auto rot = [&](double s) {
      return rotation_matrix(
          quaternion_from_euler(roll + s * roll_rate, pitch + s * pitch_rate, yaw + s * yaw_rate));
    };
    const Matrix3 omega_skew = r.transpose() * (rot(h) - rot(-h)) / (2.0 * h);
    const Eigen::Vector3d omega(omega_skew(2, 1), omega_skew(0, 2), omega_skew(1, 0));
    EXPECT_LT((y.tail<3>() - omega).norm(), 1e-8);
  }
}

// ---------------------------------------------------------------------------------------------
// Kinematic consistency

TEST(CarTrack, PureYawTurnAtConstantSpeedGivesLateralForceSpeedTimesYawRate) {
  const double speed = 20.0, yaw_rate = 0.3;
  CarTrack track(12.0, 200.0, speed, CarParameters::rigid(), 1);
  track.add_yaw_rate(2.0, Profile().ramp_to(yaw_rate, 1.0).hold(6.0).ramp_to(0.0, 1.0));
  const ReferenceSignal s = band_limited(track.motion());
  for (double t = 4.0; t <= 8.0; t += 0.5) {
    const Vector6 y = at(s, t, 100.0);
    // docs/conventions.md sign: f = Rᵀ(g − a); the centripetal a_y = v ψ̇ (to the left) gives f_y =
    // −v ψ̇.
    EXPECT_NEAR(y(1), -speed * yaw_rate, 1e-6) << t;
    EXPECT_NEAR(y(0), 0.0, 1e-6);
    EXPECT_NEAR(y(2), -kG, 1e-6);
    EXPECT_NEAR(y(5), yaw_rate, 1e-9);
    EXPECT_NEAR(y(3), 0.0, 1e-9);
  }
}

TEST(CarTrack, LateralDemandIsMetByYawRateAndBodyRollsOutOfTheTurn) {
  const double speed = 25.0, accel = 5.0;
  const CarParameters p;  // default suspension, noise faded out: fade needs ≥ 1 s at the ends
  CarParameters quiet = p;
  quiet.heave_rms = quiet.road_angle_rms = quiet.steering_noise_rms = 0.0;
  quiet.throttle_noise_rms = 0.0;
  CarTrack track(14.0, 200.0, speed, quiet, 1);
  track.add_lateral(2.0, Profile().ramp_to(accel, 1.5).hold(7.0).ramp_to(0.0, 1.5));
  const ReferenceSignal s = band_limited(track.motion());
  const double roll = p.roll_gain * accel;  // steady roll, right side down in a left turn
  const Vector6 y = at(s, 9.0, 100.0);
  EXPECT_NEAR(y(1), -(std::cos(roll) * accel + std::sin(roll) * kG), 1e-4);
  EXPECT_NEAR(y(5), accel / speed * std::cos(roll), 1e-5);
  EXPECT_LT(y(1), -accel);  // the rolled IMU feels more than the lateral acceleration
}

TEST(HelicopterTrack, CoordinatedBankedTurnKeepsSpecificForceAlongBodyZ) {
  const double speed = 40.0, yaw_rate = 0.14;
  HelicopterTrack track(20.0, 200.0, speed, HelicopterParameters::ideal(), 1);
  track.add_yaw_rate(3.0, Profile().ramp_to(yaw_rate, 3.0).hold(10.0).ramp_to(0.0, 3.0));
  const ReferenceSignal s = band_limited(track.motion());
  const Vector6 y = at(s, 11.0, 100.0);
  const double centripetal = speed * yaw_rate;
  const double load = std::hypot(kG, centripetal);  // drag adds < 0.3 %
  EXPECT_NEAR(std::abs(y(1)), 0.0, 0.05);           // the ball stays centred
  EXPECT_NEAR(y(2), -load, 0.01 * load);
  const double bank = std::atan(centripetal / kG);
  EXPECT_NEAR(y(5), yaw_rate * std::cos(bank), 2e-3);  // yaw rate seen about the tilted body z
  EXPECT_NEAR(y(4), -yaw_rate * std::sin(bank), 2e-3);
}

TEST(HelicopterTrack, ForwardAccelerationPitchesTheNoseDown) {
  HelicopterTrack track(20.0, 200.0, 0.0, HelicopterParameters::ideal(), 1);
  track.add_forward(3.0, Profile().ramp_to(2.5, 1.5).hold(8.0).ramp_to(0.0, 1.5));
  const VehicleMotion m = track.motion();
  const auto i = static_cast<std::size_t>(8.0 * 200.0);
  EXPECT_GT(m.pitch[i], 0.2);  // ≈ atan(2.5 / g) plus drag
  const Vector6 y = at(band_limited(m), 8.0, 100.0);
  EXPECT_LT(std::abs(y(0)), 0.35);  // thrust tilts with the body: little f_x
}

// ---------------------------------------------------------------------------------------------
// Band limit

TEST(LowPassFilter, PassesBelowEightHertzAndStopsAboveTwelve) {
  const double rate = 200.0;
  const LowPassFilter filter(rate);
  double dc = 0.0;
  for (double t : filter.taps()) dc += t;
  EXPECT_NEAR(dc, 1.0, 1e-12);
  const auto gain = [&](double f_hz) {
    std::complex<double> h = 0.0;
    const auto half = static_cast<double>(filter.taps().size() / 2);
    for (std::size_t k = 0; k < filter.taps().size(); ++k) {
      h += filter.taps()[k] *
           std::polar(1.0, -2.0 * std::numbers::pi * f_hz / rate * (static_cast<double>(k) - half));
    }
    return std::abs(h);
  };
  for (double f : {0.5, 2.0, 5.0, 8.0}) EXPECT_NEAR(gain(f), 1.0, 1e-3) << f;
  EXPECT_NEAR(gain(10.0), 0.5, 0.01);
  for (double f : {12.0, 15.0, 30.0, 60.0, 99.0}) EXPECT_LT(gain(f), 1e-4) << f;
}

TEST(Maneuver, SpectralEnergyAboveTwelveHertzIsNegligible) {
  const std::vector<std::pair<VehicleType, std::string>> cases = {
      {VehicleType::kCar, "road-roughness"},
      {VehicleType::kCar, "step"},
      {VehicleType::kHelicopter, "rotor-vibration"}};
  for (const auto& [vehicle, name] : cases) {
    const Maneuver m = generate(vehicle, name, 20.0, 5);
    for (int j = 0; j < 6; ++j) {
      const double fraction = energy_fraction_above(m.signal, j, 100.0, 12.0);
      EXPECT_LT(fraction, 1e-7) << name << " channel " << j;
    }
  }
}

TEST(Maneuver, RotorVibrationIsPresentBelowTheBandLimit) {
  const Maneuver m = generate(VehicleType::kHelicopter, "rotor-vibration", 20.0, 5);
  const double above_5hz = energy_fraction_above(m.signal, 2, 100.0, 5.0);
  EXPECT_GT(above_5hz, 0.05);  // the 7 Hz one-per-revolution component carries real energy
}

// ---------------------------------------------------------------------------------------------
// Scenarios

TEST(Maneuver, StepIsSharpAndFlat) {
  const Maneuver m = generate(VehicleType::kCar, "step", 20.0);
  const ReferenceSignal& s = m.signal;
  EXPECT_NEAR(at(s, 4.0, 100)(0), 0.0, 1e-6);
  EXPECT_NEAR(at(s, 7.5, 100)(0), 2.0, 1e-6);
  EXPECT_NEAR(at(s, 12.0, 100)(0), 0.0, 1e-6);
  // Nothing but f_x moves: the test vehicle is rigid and noise-free.
  EXPECT_LT((s.y.row(2).array() + kG).abs().maxCoeff(), 1e-9);
  for (int c : {1, 3, 4, 5}) EXPECT_LT(s.y.row(c).cwiseAbs().maxCoeff(), 1e-9) << c;
  // 10 % → 90 % within 0.1 s, ringing of the band limit small.
  double t10 = 0, t90 = 0;
  for (std::size_t k = 0; k < s.t.size() && s.t[k] < 7.0; ++k) {
    const auto c = static_cast<Eigen::Index>(k);
    if (t10 == 0 && s.y(0, c) > 0.2) t10 = s.t[k];
    if (t90 == 0 && s.y(0, c) > 1.8) t90 = s.t[k];
  }
  EXPECT_GT(t10, 4.8);
  EXPECT_LT(t90 - t10, 0.1);
  EXPECT_LT(s.y.row(0).maxCoeff(), 2.0 * 1.03);
  EXPECT_GT(s.y.row(0).minCoeff(), -2.0 * 0.03);
}

TEST(Maneuver, MagnitudesAreRealistic) {
  double car_long = 0, car_lat = 0, heli_xy = 0, heli_rate = 0;
  for (const auto& s : scenarios()) {
    if (s.name == "still" || s.name == "step") continue;
    const Maneuver m = generate(s.vehicle, std::string(s.name), s.default_duration_s, 2);
    const auto& y = m.signal.y;
    EXPECT_TRUE(y.allFinite()) << s.name;
    if (s.vehicle == VehicleType::kCar) {
      car_long = std::max(car_long, y.row(0).cwiseAbs().maxCoeff());
      car_lat = std::max(car_lat, y.row(1).cwiseAbs().maxCoeff());
    } else {
      heli_xy = std::max({heli_xy, y.row(0).cwiseAbs().maxCoeff(), y.row(1).cwiseAbs().maxCoeff()});
      heli_rate = std::max(heli_rate, y.bottomRows<3>().colwise().norm().maxCoeff());
    }
    EXPECT_LT(y.row(2).maxCoeff(), -5.0) << s.name;  // never weightless
    EXPECT_GT(y.row(2).minCoeff(), -15.0) << s.name;
  }
  EXPECT_GT(car_long, 6.0);
  EXPECT_LT(car_long, 9.5);
  EXPECT_GT(car_lat, 5.0);
  EXPECT_LT(car_lat, 9.5);
  EXPECT_LT(heli_xy, 3.5);    // gentler accelerations …
  EXPECT_GT(heli_rate, 0.5);  // … larger rotations
}

TEST(Maneuver, DeterministicPerSeedAndSegmentsInsideTheFile) {
  const Maneuver a = generate(VehicleType::kCar, "mix", 120.0, 11);
  const Maneuver b = generate(VehicleType::kCar, "mix", 120.0, 11);
  const Maneuver c = generate(VehicleType::kCar, "mix", 120.0, 12);
  EXPECT_EQ(a.signal.y, b.signal.y);
  EXPECT_GT((a.signal.y - c.signal.y).cwiseAbs().maxCoeff(), 0.5);
  std::set<std::string> names;
  double last_end = 0.0;
  for (const auto& s : a.segments) {
    EXPECT_GE(s.begin_s, last_end);
    EXPECT_GT(s.end_s, s.begin_s);
    last_end = s.end_s;
    names.insert(s.name);
  }
  EXPECT_LE(last_end, 120.0 - kLeadTimeS + 1e-9);
  EXPECT_GE(names.size(), 2u);
}

TEST(Maneuver, RejectsBadRequests) {
  Maneuver m;
  ManeuverRequest r;
  r.scenario = "hover";  // a helicopter scenario asked of the car
  EXPECT_EQ(generate_maneuver(r, m).status, ManeuverStatus::kUnknownScenario);
  r.scenario = "braking";
  r.duration_s = 3.0;
  const ManeuverResult short_file = generate_maneuver(r, m);
  EXPECT_EQ(short_file.status, ManeuverStatus::kBadDuration);
  EXPECT_NE(short_file.message.find("braking"), std::string::npos);
  r.duration_s = std::nan("");
  EXPECT_EQ(generate_maneuver(r, m).status, ManeuverStatus::kBadDuration);
  r.duration_s.reset();
  r.rate_hz = 20.0;
  EXPECT_EQ(generate_maneuver(r, m).status, ManeuverStatus::kBadRate);
  r.vehicle = VehicleType::kHelicopter;
  r.scenario = "step";
  r.rate_hz = 100.0;
  EXPECT_EQ(generate_maneuver(r, m).status, ManeuverStatus::kUnknownScenario);
}

// ---------------------------------------------------------------------------------------------
// CSV

TEST(Maneuver, FileRoundTripsWithinTheSixDecimals) {
  Maneuver m = generate(VehicleType::kHelicopter, "pedal-turn", 20.0, 4, 50.0);
  m.signal.comments = {"first comment", "second"};
  std::stringstream io;
  formats::write_reference_csv(io, m.signal);
  ReferenceSignal back;
  std::string error;
  ASSERT_TRUE(formats::read_reference_csv(io, "io", back, error)) << error;
  ASSERT_EQ(back.t.size(), m.signal.t.size());
  for (std::size_t k = 0; k < back.t.size(); ++k) EXPECT_NEAR(back.t[k], m.signal.t[k], 5e-7);
  EXPECT_LT((back.y - m.signal.y).cwiseAbs().maxCoeff(), 5.0001e-7);
  EXPECT_EQ(back.comments, m.signal.comments);
}

// ---------------------------------------------------------------------------------------------
// Command line

struct CliRun {
  int code;
  std::string out, err;
};

CliRun run_cli(const std::vector<std::string>& args) {
  std::vector<const char*> argv = {"cablecue-maneuver"};
  for (const auto& a : args) argv.push_back(a.c_str());
  std::ostringstream out, err;
  const int code = run_maneuver_cli(static_cast<int>(argv.size()), argv.data(), out, err);
  return CliRun{code, out.str(), err.str()};
}

TEST(ManeuverCli, RejectsBadArgumentsWithAMessage) {
  const std::vector<std::pair<std::vector<std::string>, std::string>> cases = {
      {{"--type", "boat", "--scenario", "mix", "--out", "-"}, "--type"},
      {{"--scenario", "mix", "--out", "-"}, "--type is required"},
      {{"--type", "car", "--out", "-"}, "--scenario is required"},
      {{"--type", "car", "--scenario", "mix"}, "--out is required"},
      {{"--type", "car", "--scenario", "drift", "--out", "-"}, "unknown car scenario 'drift'"},
      {{"--type", "car", "--scenario", "braking", "--duration", "4", "--out", "-"}, "duration"},
      {{"--type", "car", "--scenario", "braking", "--rate", "10", "--out", "-"}, "rate"},
      {{"--type", "car", "--scenario", "braking", "--rate", "fast", "--out", "-"}, "--rate"},
      {{"--type", "car", "--scenario", "braking", "--seed", "-3", "--out", "-"}, "--seed"},
      {{"--type", "car", "--scenario", "braking", "--frobnicate", "--out", "-"}, "frobnicate"},
  };
  for (const auto& [args, expected] : cases) {
    const CliRun r = run_cli(args);
    EXPECT_EQ(r.code, kExitUsage) << expected;
    EXPECT_NE(r.err.find(expected), std::string::npos) << r.err;
    EXPECT_TRUE(r.out.empty()) << r.out;
  }
  const CliRun unwritable =
      run_cli({"--type", "car", "--scenario", "still", "--out", "/nonexistent-dir/x.csv"});
  EXPECT_EQ(unwritable.code, kExitIoError);
  EXPECT_NE(unwritable.err.find("cannot open"), std::string::npos);
}

TEST(ManeuverCli, ListsScenariosAndWritesAReadableFile) {
  const CliRun list = run_cli({"--list"});
  EXPECT_EQ(list.code, kExitOk);
  for (const auto& s : scenarios())
    EXPECT_NE(list.out.find(std::string(s.name)), std::string::npos);

  const auto path = std::filesystem::temp_directory_path() /
                    ("test_maneuver_" + std::to_string(::getpid()) + ".csv");
  const CliRun r = run_cli({"--type", "helicopter", "--scenario", "hover", "--duration", "25",
                            "--seed", "7", "--rate", "50", "--out", path.string()});
  ASSERT_EQ(r.code, kExitOk) << r.err;
  ReferenceSignal s;
  std::string error;
  ASSERT_TRUE(formats::read_reference_csv(path, s, error)) << error;
  std::filesystem::remove(path);
  EXPECT_EQ(s.t.size(), 25u * 50u + 1u);
  EXPECT_NEAR(s.t[1], 0.02, 1e-12);
  bool seed_named = false, scenario_named = false;
  for (const auto& c : s.comments) {
    seed_named |= c == "seed: 7";
    scenario_named |= c.rfind("scenario: hover", 0) == 0;
  }
  EXPECT_TRUE(seed_named);
  EXPECT_TRUE(scenario_named);
}

}  // namespace
}  // namespace cablecue::maneuver
