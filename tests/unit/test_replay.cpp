// cablecue-replay's engine: contract form of the summary, violations on the ideal plant, QP dumps
// that read back (the reference CSV reader's own tests are in test_reference_csv.cpp).
#include <gtest/gtest.h>
#include <unistd.h>
#include <algorithm>
#include <sstream>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <vector>

#include "cablecue/config/configuration.hpp"
#include "cablecue/control/tracking_error.hpp"
#include "cablecue/control/vestibular_model.hpp"
#include "cablecue/daemon/telemetry.hpp"
#include "cablecue/formats/reference_csv.hpp"
#include "qp_dump.hpp"
#include "replay.hpp"

namespace cablecue::tools {
namespace {

namespace fs = std::filesystem;
using formats::read_reference_csv;
using formats::ReferenceSignal;

const fs::path kSource = CABLECUE_SOURCE_DIR;
// The interface checks of tests/cablecue_test/contract.py (docs/interfaces.md).
const fs::path kChecker = kSource / "tests" / "cablecue_test" / "contract.py";

fs::path temp_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("cablecue_test_replay_" + name);
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

int check_contract(const std::string& kind, const fs::path& file) {
  const std::string cmd =
      "/usr/bin/python3 " + kChecker.string() + " " + kind + " " + file.string() + " > /dev/null";
  return std::system(cmd.c_str());
}

config::Configuration default_configuration() {
  auto loaded = config::load_configuration(kSource / "config" / "cablecue.yaml");
  EXPECT_TRUE(loaded.ok()) << loaded.error_text();
  return loaded.value();
}

ReferenceSignal read(const fs::path& p) {
  ReferenceSignal s;
  std::string error;
  EXPECT_TRUE(read_reference_csv(p, s, error)) << error;
  return s;
}

/// The summary of a replay of step.csv with `o` (the test fails on an error).
nlohmann::json replay_step(const ReplayOptions& o) {
  nlohmann::json summary;
  std::string error;
  EXPECT_TRUE(run_replay(default_configuration(), read(kSource / "data" / "maneuvers" / "step.csv"),
                         o, summary, error))
      << error;
  return summary;
}

/// The error of a replay of step.csv that must refuse `o`.
std::string refusal(const ReplayOptions& o) {
  nlohmann::json summary;
  std::string error;
  EXPECT_FALSE(run_replay(default_configuration(),
                          read(kSource / "data" / "maneuvers" / "step.csv"), o, summary, error));
  return error;
}

/// The comma-separated fields of one line of the per-step log.
std::vector<std::string> split_fields(const std::string& line) {
  std::vector<std::string> fields;
  std::stringstream ls(line);
  for (std::string f; std::getline(ls, f, ',');) fields.push_back(f);
  return fields;
}

// One set of column names: the per-step log names each quantity as the daemon's telemetry does
// (only controller_status is its own: a status name where the telemetry has a code; the
// perceived_* columns are the telemetry's too since record version 3), and every row has a value
// for every column.
TEST(Replay, TheLogSpeaksTheTelemetrysColumnNames) {
  ReplayOptions o;
  o.horizon = 10;
  o.log_csv =
      fs::temp_directory_path() / ("cablecue-replay-log-" + std::to_string(getpid()) + ".csv");
  replay_step(o);
  std::ifstream in(o.log_csv);
  ASSERT_TRUE(in);
  std::string header;
  std::getline(in, header);
  EXPECT_EQ(header, kReplayLogHeader);
  const std::vector<std::string> columns = split_fields(header);
  const std::vector<std::string>& telemetry = daemon::telemetry_field_names();
  for (const std::string& c : columns) {
    if (c != "controller_status") {
      EXPECT_NE(std::find(telemetry.begin(), telemetry.end(), c), telemetry.end())
          << c << " is not a telemetry column";
    }
  }
  int rows = 0;
  for (std::string line; std::getline(in, line); ++rows) {
    std::size_t n = 1;
    for (char ch : line) n += ch == ',';
    ASSERT_EQ(n, columns.size()) << "row " << rows;
  }
  EXPECT_GT(rows, 10);
  fs::remove(o.log_csv);
}

/// The log's rows as numbers by column name (controller_status left out).
std::map<std::string, std::vector<double>> read_log(const fs::path& file) {
  std::ifstream in(file);
  EXPECT_TRUE(in) << file;
  std::string line;
  std::getline(in, line);
  const std::vector<std::string> names = split_fields(line);
  std::map<std::string, std::vector<double>> columns;
  while (std::getline(in, line)) {
    const std::vector<std::string> values = split_fields(line);
    for (std::size_t i = 0; i < values.size(); ++i)
      if (names.at(i) != "controller_status") columns[names[i]].push_back(std::stod(values[i]));
  }
  return columns;
}

// The perceived columns are the logged y and reference through the vestibular model (from
// rest, one state each), and pe_f, pe_omega, pe_y are eq. (10)'s measure on them; the output
// columns themselves are what e_f, e_omega, e_y measure.
TEST(Replay, PerceivedErrorIsTheTrackingMeasureOnThePerceivedOutputs) {
  const config::Configuration cfg = default_configuration();
  for (const char* controller : {"mpc", "washout"}) {
    SCOPED_TRACE(controller);
    ReplayOptions o;
    o.controller = controller;
    o.horizon = 20;
    o.log_csv = fs::temp_directory_path() /
                ("cablecue-replay-perceived-" + std::to_string(getpid()) + ".csv");
    const nlohmann::json summary = replay_step(o);
    auto log = read_log(o.log_csv);
    fs::remove(o.log_csv);
    const char* axes[] = {"f_x", "f_y", "f_z", "omega_x", "omega_y", "omega_z"};
    const std::size_t rows = log["cycle"].size();
    ASSERT_GT(rows, 10u);
    const control::VestibularModel model(control::PerceptionParameters{},
                                         cfg.controller.sample_time);
    const control::VestibularState rest = model.rest_state(rest_output(cfg.machine.gravity));
    control::VestibularState sy = rest, sr = rest;
    control::TrackingErrorAccumulator measured, perceived_logged;
    Vector6 wy;
    for (int i = 0; i < kNy; ++i) wy(i) = summary["e_y_weight"][i].get<double>();
    double worst = 0.0;
    for (std::size_t k = 0; k < rows; ++k) {
      Output y, ref, py_logged, pr_logged;
      for (int i = 0; i < kNy; ++i) {
        y(i) = log[std::string("y_") + axes[i]][k];
        ref(i) = log[std::string("ref_") + axes[i]][k];
        py_logged(i) = log[std::string("perceived_y_") + axes[i]][k];
        pr_logged(i) = log[std::string("perceived_ref_") + axes[i]][k];
      }
      const Output py = model.step(sy, y), pr = model.step(sr, ref);
      worst = std::max(
          {worst, (py - py_logged).cwiseAbs().maxCoeff(), (pr - pr_logged).cwiseAbs().maxCoeff()});
      measured.add(y, ref, wy);
      perceived_logged.add(py_logged, pr_logged, wy);
    }
    // The log prints 6 significant digits: |f| ≈ 10 m/s² rounds by ≈ 5e-5, and the models'
    // impulse responses sum to O(1) in absolute value, so 1e-3 bounds the recomputation.
    EXPECT_LT(worst, 1e-3);
    const control::TrackingErrors e = measured.result(), pe = perceived_logged.result();
    const nlohmann::json& rms = summary["rms"];
    EXPECT_NEAR(rms["e_f"].get<double>(), e.e_f, 1e-4 * e.e_f);
    EXPECT_NEAR(rms["pe_f"].get<double>(), pe.e_f, 1e-3 * pe.e_f + 1e-6);
    EXPECT_NEAR(rms["pe_omega"].get<double>(), pe.e_omega, 1e-3 * pe.e_omega + 1e-6);
    EXPECT_NEAR(rms["pe_y"].get<double>(), pe.e_y, 1e-3 * pe.e_y + 1e-6);
    // A step in specific force is a sustained cue the otolith passes at K = 0.4 and less above
    // its corner: the perceived error is the smaller one, and not zero.
    EXPECT_GT(rms["pe_f"].get<double>(), 0.0);
    EXPECT_LT(rms["pe_f"].get<double>(), rms["e_f"].get<double>());
  }
}

TEST(Replay, IdealPlantSummaryHasTheContractFormAndNoViolations) {
  const config::Configuration cfg = default_configuration();
  const ReferenceSignal ref = read(kSource / "data" / "maneuvers" / "step.csv");
  ReplayOptions o;
  o.horizon = 20;
  nlohmann::json summary;
  std::string error;
  ASSERT_TRUE(run_replay(cfg, ref, o, summary, error)) << error;
  const fs::path d = temp_dir("ideal");
  std::ofstream(d / "summary.json") << summary.dump();
  EXPECT_EQ(check_contract("replay", d / "summary.json"), 0);
  EXPECT_EQ(summary["horizon"], 20);
  EXPECT_EQ(summary["plant"], "ideal");
  EXPECT_EQ(summary["qp_status"]["failed"], 0);
  EXPECT_EQ(summary["violations"]["cable_force"], 0);
  EXPECT_EQ(summary["violations"]["workspace"], 0);
  EXPECT_EQ(summary["violations"]["velocity"], 0);
  // The controller does better than a platform standing still.
  EXPECT_LT(summary["rms"]["e_y"].get<double>(),
            summary["still_platform_rms"]["e_y"].get<double>());
  EXPECT_GE(summary["cable_force_N"]["min"].get<double>(), 1000.0 - 1e-6);
  EXPECT_LE(summary["cable_force_N"]["max"].get<double>(), 9000.0 + 1e-6);
}

TEST(Replay, OracleBeatsConstantOnTheStep) {
  const config::Configuration cfg = default_configuration();
  const ReferenceSignal ref = read(kSource / "data" / "maneuvers" / "step.csv");
  double e[2];
  int i = 0;
  for (const char* strategy : {"constant", "oracle"}) {
    ReplayOptions o;
    o.horizon = 30;
    o.strategy = strategy;
    nlohmann::json summary;
    std::string error;
    ASSERT_TRUE(run_replay(cfg, ref, o, summary, error)) << error;
    e[i++] = summary["rms"]["e_y"].get<double>();
  }
  EXPECT_LT(e[1], e[0]);
}

// The slalom's alternating cues lie where the canals and otoliths are least like unity: the
// perceived objective trades physical for perceived error there (measured 0.876 of the physical
// objective's pe_y, docs/evaluation.md), within the same limits.
TEST(Replay, ThePerceivedObjectiveLowersThePerceivedErrorOnTheSlalom) {
  const config::Configuration cfg = default_configuration();
  const ReferenceSignal ref = read(kSource / "data" / "maneuvers" / "car_slalom.csv");
  double pe[2], e[2];
  int i = 0;
  for (const char* objective : {"physical", "perceived"}) {
    SCOPED_TRACE(objective);
    ReplayOptions o;
    o.strategy = "predict";
    o.objective = objective;
    nlohmann::json summary;
    std::string error;
    ASSERT_TRUE(run_replay(cfg, ref, o, summary, error)) << error;
    EXPECT_EQ(summary["objective"], objective);
    for (const char* v : {"cable_force", "workspace", "velocity"})
      EXPECT_EQ(summary["violations"][v].get<int>(), 0) << v;
    pe[i] = summary["rms"]["pe_y"].get<double>();
    e[i++] = summary["rms"]["e_y"].get<double>();
  }
  EXPECT_LT(pe[1], 0.95 * pe[0]) << "perceived " << pe[1] << ", physical " << pe[0];
  EXPECT_NE(e[1], e[0]);
}

TEST(Replay, OutputWeightChangesTheCostButNotTheMeasureOfE_y) {
  const Vector6 configured = default_configuration().controller.weights.output;
  nlohmann::json s[2];
  for (int i = 0; i < 2; ++i) {
    ReplayOptions o;
    o.horizon = 30;
    if (i == 1) o.output_weight = (Vector6() << 1, 1, 1, 1000, 1000, 1000).finished();
    s[i] = replay_step(o);
    for (int j = 0; j < 6; ++j) EXPECT_EQ(s[i]["e_y_weight"][j].get<double>(), configured(j));
    const double ef = s[i]["rms"]["e_f"].get<double>(), ew = s[i]["rms"]["e_omega"].get<double>();
    const double ey = s[i]["rms"]["e_y"].get<double>();
    // Table 2's W_y is 1 on f and 100 on ω: e_y² = e_f² + 100 e_ω² with either cost.
    EXPECT_NEAR(ey * ey, ef * ef + configured(3) * ew * ew, 1e-9 * ey * ey);
  }
  EXPECT_EQ(s[0]["output_weight"][3].get<double>(), configured(3));
  EXPECT_EQ(s[1]["output_weight"][3].get<double>(), 1000.0);
  // A heavier ω weight in the cost: less false rotation, paid for in specific force.
  EXPECT_LT(s[1]["rms"]["e_omega"].get<double>(), 0.9 * s[0]["rms"]["e_omega"].get<double>());
  EXPECT_GT(s[1]["rms"]["e_f"].get<double>(), s[0]["rms"]["e_f"].get<double>());

  ReplayOptions o;
  o.output_weight = (Vector6() << 1, 1, 1, 100, -1, 100).finished();
  EXPECT_EQ(refusal(o),
            "--output-weight: expected 6 finite weights >= 0, got [1, 1, 1, 100, -1, 100]");
  o.output_weight->setConstant(std::numeric_limits<double>::quiet_NaN());
  const std::string nan_error = refusal(o);
  EXPECT_EQ(nan_error.rfind("--output-weight: expected 6 finite weights >= 0, got [nan", 0), 0u)
      << nan_error;
  o.output_weight->setOnes();
  o.controller = "washout";
  EXPECT_EQ(refusal(o),
            "--output-weight: applies to --controller mpc only (the washout has no cost)");
}

TEST(Replay, MoreGaussNewtonIterationsPerSampleChangeLittleAndAreCounted) {
  nlohmann::json s[2];
  for (int i = 0; i < 2; ++i) {
    ReplayOptions o;
    o.horizon = 30;
    o.sqp_iterations = 1 + 2 * i;
    s[i] = replay_step(o);
    EXPECT_EQ(s[i]["sqp_iterations"], 1 + 2 * i);
  }
  // Three QPs per sample take more interior-point iterations than one ...
  EXPECT_GT(s[1]["qp_iterations"]["mean"].get<double>(),
            1.5 * s[0]["qp_iterations"]["mean"].get<double>());
  // ... and land near the RTI's result, which is one step of the same Newton-type iteration.
  const double rti = s[0]["rms"]["e_y"].get<double>(), sqp = s[1]["rms"]["e_y"].get<double>();
  EXPECT_NE(rti, sqp);
  EXPECT_NEAR(sqp, rti, 0.05 * rti);

  ReplayOptions o;
  o.sqp_iterations = 0;
  EXPECT_EQ(refusal(o), "--sqp-iterations: expected an integer in [1, 100], got 0");
  o.sqp_iterations = 2;
  o.controller = "washout";
  EXPECT_EQ(refusal(o), "--sqp-iterations: applies to --controller mpc only");
}

TEST(Replay, DrivesPlantRunsThroughTheTorquePath) {
  const config::Configuration cfg = default_configuration();
  const ReferenceSignal ref = read(kSource / "data" / "maneuvers" / "still.csv");
  ReplayOptions o;
  o.horizon = 20;
  o.plant = "drives";
  nlohmann::json summary;
  std::string error;
  ASSERT_TRUE(run_replay(cfg, ref, o, summary, error)) << error;
  EXPECT_EQ(summary["plant"], "drives");
  EXPECT_EQ(summary["qp_status"]["failed"], 0);
  // At rest the load cells see the holding forces (within friction, noise and bias).
  EXPECT_GT(summary["cable_force_N"]["min"].get<double>(), 2000.0);
  EXPECT_LT(summary["cable_force_N"]["max"].get<double>(), 7000.0);
  EXPECT_LT(summary["rms"]["e_f"].get<double>(), 0.1);
}

TEST(Replay, RejectsBadOptionsWithAMessage) {
  const config::Configuration cfg = default_configuration();
  const ReferenceSignal ref = read(kSource / "data" / "maneuvers" / "step.csv");
  nlohmann::json summary;
  std::string error;
  ReplayOptions o;
  o.plant = "moon";
  EXPECT_FALSE(run_replay(cfg, ref, o, summary, error));
  EXPECT_EQ(error, "--plant: expected ideal or drives, got 'moon'");
  o = ReplayOptions{};
  o.strategy = "psychic";
  EXPECT_FALSE(run_replay(cfg, ref, o, summary, error));
  EXPECT_EQ(error, "--strategy: unknown prediction strategy 'psychic'");
  o = ReplayOptions{};
  o.horizon = 1;
  EXPECT_FALSE(run_replay(cfg, ref, o, summary, error));
  EXPECT_EQ(error, "--horizon: expected an integer in [2, 1000], got 1");
}

TEST(Replay, DumpsQpsThatReadBackAndPassTheContract) {
  const config::Configuration cfg = default_configuration();
  const ReferenceSignal ref = read(kSource / "data" / "maneuvers" / "step.csv");
  const fs::path d = temp_dir("dump");
  ReplayOptions o;
  o.horizon = 10;
  o.dump_dir = d;
  o.dump_every = 50;
  nlohmann::json summary;
  std::string error;
  ASSERT_TRUE(run_replay(cfg, ref, o, summary, error)) << error;
  int files = 0;
  for (const auto& e : fs::directory_iterator(d)) {
    ++files;
    EXPECT_EQ(check_contract("qpdump", e.path()), 0) << e.path();
    const auto qp = read_qp_dump(e.path(), error);
    ASSERT_TRUE(qp.has_value()) << error;
    EXPECT_EQ(qp->horizon(), 10);
  }
  EXPECT_EQ(files, (summary["steps"].get<int>() + 49) / 50);
}

}  // namespace
}  // namespace cablecue::tools
