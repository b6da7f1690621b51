// QP dump I/O (docs/interfaces.md): exact round trip, the contract checks, clear errors for
// malformed files, and cablecue-qpbench's JSON summary.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>
#include <string>

#include "cable_robot_qp.hpp"
#include "cablecue/qp/qp_solver.hpp"
#include "qp_dump.hpp"
#include "qp_test_support.hpp"

namespace cablecue {
namespace {

namespace fs = std::filesystem;

// The interface checks of tests/cablecue_test/contract.py (docs/interfaces.md).
const std::string kChecker = std::string(CABLECUE_SOURCE_DIR) + "/tests/cablecue_test/contract.py";

fs::path scratch_dir(const std::string& name) {
  const fs::path dir =
      fs::temp_directory_path() / ("cablecue_qp_dump_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

int run(const std::string& command) {
  return std::system(command.c_str());
}

void expect_same(const qp::OcpQp& a, const qp::OcpQp& b) {
  ASSERT_TRUE(a.dims() == b.dims());
  EXPECT_EQ(a.x0, b.x0);
  for (std::size_t k = 0; k < a.stages.size(); ++k) {
    const qp::OcpQpStage& s = a.stages[k];
    const qp::OcpQpStage& t = b.stages[k];
    EXPECT_EQ(s.A, t.A) << k;
    EXPECT_EQ(s.B, t.B) << k;
    EXPECT_EQ(s.b, t.b) << k;
    EXPECT_EQ(s.Q, t.Q) << k;
    EXPECT_EQ(s.S, t.S) << k;
    EXPECT_EQ(s.R, t.R) << k;
    EXPECT_EQ(s.q, t.q) << k;
    EXPECT_EQ(s.r, t.r) << k;
    EXPECT_EQ(s.idxbx, t.idxbx) << k;
    EXPECT_EQ(s.lbx, t.lbx) << k;
    EXPECT_EQ(s.ubx, t.ubx) << k;
    EXPECT_EQ(s.idxbu, t.idxbu) << k;
    EXPECT_EQ(s.lbu, t.lbu) << k;
    EXPECT_EQ(s.ubu, t.ubu) << k;
  }
}

TEST(QpDump, RoundTripIsExactAndPassesTheContract) {
  const fs::path dir = scratch_dir("roundtrip");
  bench::CableRobotQpOptions o;
  o.horizon = 6;
  const bench::CableRobotQp cr = bench::make_cable_robot_qp(o);
  std::mt19937 rng(3);
  testing::RandomQpOptions ro;
  ro.horizon = 4;
  ro.nx = {3, 5, 2, 4, 3};
  ro.nu = {2, 1, 3, 2};
  const qp::OcpQp random_qp = testing::make_random_qp(ro, rng);
  int i = 0;
  for (const qp::OcpQp* qp : {&cr.qp, &random_qp}) {
    const fs::path file = dir / ("qp_" + std::to_string(i++) + ".json");
    std::string error;
    ASSERT_TRUE(tools::write_qp_dump(file, *qp, error)) << error;
    const std::optional<qp::OcpQp> back = tools::read_qp_dump(file, error);
    ASSERT_TRUE(back) << error;
    expect_same(*qp, *back);
    // The checks take each stage's sizes from its own matrices: the random QP's too.
    EXPECT_EQ(run("/usr/bin/python3 " + kChecker + " qpdump " + file.string() + " > /dev/null"), 0)
        << file;
    // The same QP solves to the same numbers.
    qp::OcpQpSolver solver(qp->dims());
    qp::OcpQpSolution s1(qp->dims()), s2(qp->dims());
    ASSERT_EQ(solver.solve(*qp, s1), qp::QpStatus::kSolved);
    ASSERT_EQ(solver.solve(*back, s2), qp::QpStatus::kSolved);
    EXPECT_EQ(s1.x.back(), s2.x.back());
    EXPECT_EQ(s1.iterations, s2.iterations);
  }
  fs::remove_all(dir);
}

TEST(QpDump, InfiniteBoundsAreWrittenAsLargeFiniteValues) {
  qp::OcpQp qp(qp::OcpQpDims::uniform(2, 2, 1, 1, 1, 1));
  qp.stages[1].lbx(0) = -std::numeric_limits<double>::infinity();
  qp.stages[1].ubx(0) = 3.0;
  const std::string text = tools::qp_dump_string(qp);
  EXPECT_EQ(text.find("null"), std::string::npos);
  std::string error;
  const std::optional<qp::OcpQp> back = tools::parse_qp_dump(text, "mem", error);
  ASSERT_TRUE(back) << error;
  EXPECT_EQ(back->stages[1].lbx(0), -qp::kInfiniteBound);
  EXPECT_EQ(back->stages[1].ubx(0), 3.0);
}

// Error message for the dump text with `from` replaced by `to`.
std::string error_for(const std::string& from, const std::string& to) {
  qp::OcpQp qp(qp::OcpQpDims::uniform(2, 2, 1, 1, 1, 1));
  qp.stages[0].A << 1.5, 2.5, 3.5, 4.5;
  qp.stages[1].idxbx << 1;
  std::string text = tools::qp_dump_string(qp);
  const std::size_t at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) text.replace(at, from.size(), to);
  std::string error;
  EXPECT_FALSE(tools::parse_qp_dump(text, "bad.json", error));
  return error;
}

TEST(QpDump, MalformedFilesGiveFilePathExpectedAndGot) {
  EXPECT_EQ(error_for("[1.5,2.5]", "[1.5,\"x\"]"),
            "bad.json: stages[0].A[0][1]: expected a number, got a string");
  EXPECT_EQ(error_for("[1.5,2.5]", "[1.5]"),
            "bad.json: stages[0].A[0]: expected a list of 2, got a list of 1");
  EXPECT_EQ(error_for("\"idxbx\":[1]", "\"idxbx\":[2]"),
            "bad.json: stages[1].idxbx[0]: expected an index in [0, 2), got 2");
  EXPECT_EQ(error_for("\"idxbx\":[1]", "\"idxbx\":[1.0]"),
            "bad.json: stages[1].idxbx[0]: expected an integer index, got a number");
  EXPECT_EQ(error_for("\"N\":2", "\"M\":2"),
            "bad.json: N: expected a value, got nothing (missing key)");
  EXPECT_EQ(error_for("\"N\":2", "\"N\":3"),
            "bad.json: stages: expected a list of 4, got a list of 3");
  EXPECT_EQ(error_for("\"B\":", "\"Bx\":"),
            "bad.json: stages[0].B: expected a value, got nothing (missing key)");
  const std::string syntax = error_for("\"N\":2,", "\"N\":2,,");
  EXPECT_EQ(syntax.rfind("bad.json: JSON syntax error at byte ", 0), 0u) << syntax;
  std::string error;
  EXPECT_FALSE(tools::read_qp_dump("/nonexistent/qp.json", error));
  EXPECT_EQ(error, "/nonexistent/qp.json: cannot open for reading");
}

TEST(QpDump, IntegersAreAcceptedWhereRealsAreExpected) {
  qp::OcpQp qp(qp::OcpQpDims::uniform(1, 1, 1, 0, 0, 0));
  std::string text = tools::qp_dump_string(qp);
  ASSERT_NE(text.find("\"x0\":[0.0]"), std::string::npos) << text;
  text.replace(text.find("\"x0\":[0.0]"), 10, "\"x0\":[7]");
  std::string error;
  const std::optional<qp::OcpQp> back = tools::parse_qp_dump(text, "int.json", error);
  ASSERT_TRUE(back) << error;
  EXPECT_EQ(back->x0(0), 7.0);
}

TEST(QpBench, JsonSummaryFollowsTheContract) {
  const fs::path dir = scratch_dir("bench");
  for (int n : {5, 12}) {
    bench::CableRobotQpOptions o;
    o.horizon = n;
    std::string error;
    ASSERT_TRUE(tools::write_qp_dump(dir / ("qp_" + std::to_string(n) + ".json"),
                                     bench::make_cable_robot_qp(o).qp, error))
        << error;
  }
  const fs::path out = dir / "summary.out";
  ASSERT_EQ(run(std::string(CABLECUE_QPBENCH) + " --json --repeat 3 " + dir.string() + " > " +
                out.string()),
            0);
  EXPECT_EQ(run("/usr/bin/python3 " + kChecker + " qpbench " + out.string() + " > /dev/null"), 0);
  std::ifstream in(out);
  const nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_EQ(j["qps"], 2);
  EXPECT_EQ(j["failed"], 0);
  EXPECT_GT(j["iterations"]["mean"].get<double>(), 1.0);
  EXPECT_GT(j["solve_us"]["max"].get<double>(), 0.0);
  EXPECT_GT(j["per_iteration_us"]["median"].get<double>(), 0.0);
  // Plain output and a malformed dump: reported, counted as failed, exit code 1.
  std::ofstream(dir / "broken.json") << "{\"N\": 1}";
  EXPECT_NE(run(std::string(CABLECUE_QPBENCH) + " --repeat 1 " + dir.string() + " > " +
                out.string() + " 2>&1"),
            0);
  std::ifstream in2(out);
  std::stringstream text;
  text << in2.rdbuf();
  EXPECT_NE(text.str().find("broken.json: x0: expected a value"), std::string::npos) << text.str();
  EXPECT_NE(text.str().find("total: 3 QPs, 1 failed"), std::string::npos) << text.str();
  fs::remove_all(dir);
}

}  // namespace
}  // namespace cablecue
