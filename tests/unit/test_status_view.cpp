// `cablecuectl status` for a person: the state, the fault with what to do, and one row per drive,
// from a reply shaped like the daemon's (docs/interfaces.md); fields it lacks are left out.
#include <gtest/gtest.h>

#include <string>

#include "../../tools/status_view.hpp"

namespace cablecue::tools {
namespace {

using nlohmann::json;

json drive(int node, const char* power, double torque, double force) {
  return {{"node", node},           {"nmt", "operational"},
          {"power", power},         {"heartbeat_lost", false},
          {"pdo_timeout", false},   {"emcy_active", false},
          {"emcy_code", 0},         {"missing_tpdo1", 0},
          {"cable_force_N", force}, {"torque_setpoint_Nm", torque}};
}

TEST(StatusView, StateFaultWithWhatToDoAndOneRowPerDrive) {
  json s = {{"state", "fault"},
            {"cycle", 182},
            {"time_s", 9.1},
            {"fault",
             {{"cause", "pdo_missing"},
              {"source", 5},
              {"code", 0},
              {"cycle", 182},
              {"reaction", "quick_stop"},
              {"action", "bus load, loss, the drive's PDO configuration; fault-reset"}}},
            {"reference", {{"source", "udp"}, {"phase", "off"}, {"gain", 0.0}, {"stale", true}}},
            {"estimator", {{"status", "ok"}, {"residual_m", 2e-5}, {"calibrated", true}}},
            {"drives", json::array()}};
  for (int n = 1; n <= 8; ++n)
    s["drives"].push_back(drive(n, "quick stop active", 1.5 * n, 3000 + n));
  s["drives"][4]["pdo_timeout"] = true;
  s["drives"][2]["emcy_active"] = true;
  s["drives"][2]["emcy_code"] = 0x2310;
  const std::string r = status_report(s);
  EXPECT_NE(r.find("state      fault  (cycle 182, 9.1 s)\n"), std::string::npos) << r;
  EXPECT_NE(r.find("fault      pdo_missing (source 5, code 0, cycle 182), reaction quick_stop\n"),
            std::string::npos)
      << r;
  EXPECT_NE(r.find("to clear it: bus load, loss, the drive's PDO configuration; fault-reset\n"),
            std::string::npos)
      << r;
  EXPECT_NE(r.find("reference  udp, off, gain 0.00, stale\n"), std::string::npos) << r;
  EXPECT_NE(r.find("estimate   ok, residual 0.020 mm\n"), std::string::npos) << r;
  EXPECT_EQ(r.find("sender"), std::string::npos) << r;  // no input counts: no sender line
  s["reference"]["input"] = {{"rate_limited", 247040},
                             {"rejected", {{"foreign_sender", 498}, {"bad_magic", 3}}},
                             {"session", {{"open", true}, {"sender", "127.0.0.1:40001"}}}};
  EXPECT_NE(status_report(s).find(
                "sender     127.0.0.1:40001 (refused: 498 foreign, 247040 rate-limited)\n"),
            std::string::npos)
      << status_report(s);
  s["reference"]["input"] = {{"rate_limited", 0},
                             {"rejected", {{"foreign_sender", 0}}},
                             {"session", {{"open", false}, {"sender", nullptr}}}};
  EXPECT_NE(status_report(s).find("sender     no run\n"), std::string::npos) << status_report(s);
  // A header and eight rows, each drive's faults named.
  std::size_t rows = 0;
  for (std::size_t at = r.find("quick stop active"); at != std::string::npos;
       at = r.find("quick stop active", at + 1))
    ++rows;
  EXPECT_EQ(rows, 8u) << r;
  EXPECT_NE(r.find("node  power"), std::string::npos) << r;
  EXPECT_NE(r.find("3005  pdo_timeout\n"), std::string::npos) << r;
  EXPECT_NE(r.find("3003  emcy 0x2310\n"), std::string::npos) << r;
  EXPECT_NE(r.find("   12.0      3008  -\n"), std::string::npos) << r;
}

TEST(StatusView, NoFaultAndMissingFieldsAreLeftOut) {
  const std::string r = status_report(json{{"state", "holding"}});
  EXPECT_EQ(r, "state      holding\nfault      none\n");
}

}  // namespace
}  // namespace cablecue::tools
