// Configuration sections `can`, `estimator` and `daemon`: the shipped files are copied into a
// temporary directory and one of them is replaced by a file with a mistake; the exact message is
// checked. (Core reader behaviour and the shipped defaults: test_config.cpp.)

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "cablecue/config/config_path.hpp"
#include "cablecue/config/configuration.hpp"
#include "cablecue/config/live_settings.hpp"

namespace cablecue::config {
namespace {

namespace fs = std::filesystem;

class SectionTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("cablecue_test_config_sections_" + std::to_string(::getpid()) + '_' +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    for (const auto& entry : fs::directory_iterator(source_tree_config_path().parent_path())) {
      if (entry.path().extension() == ".yaml") {
        fs::copy_file(entry.path(), dir_ / entry.path().filename());
      }
    }
  }
  void TearDown() override { fs::remove_all(dir_); }

  [[nodiscard]] std::string at(const std::string& file) const {
    return (dir_ / file).lexically_normal().string();
  }
  /// The shipped configuration with `file` replaced by `text`.
  [[nodiscard]] ConfigResult<Configuration> load_with(const std::string& file,
                                                      const std::string& text) const {
    std::ofstream(dir_ / file) << text;
    return load_configuration(dir_ / "cablecue.yaml");
  }
  static std::string only_error(const ConfigResult<Configuration>& result) {
    EXPECT_FALSE(result.ok());
    EXPECT_EQ(result.errors().size(), 1u) << result.error_text();
    return result.errors().empty() ? std::string() : format_diagnostic(result.errors().front());
  }

  fs::path dir_;
};

TEST_F(SectionTest, SectionsMayBeOmitted) {
  const auto r = load_with("cablecue.yaml", "include: [machine.yaml]\n");
  ASSERT_TRUE(r.ok()) << r.error_text();
  EXPECT_EQ(r.value().can.node_ids.size(), 8u);
  EXPECT_EQ(r.value().daemon.realtime.priority, 80);
}

TEST_F(SectionTest, PdoPayloadMustFitOneFrame) {
  const auto r = load_with("can.yaml",
                           "can:\n"
                           "  tpdo2:\n"
                           "    fields:\n"
                           "      - {signal: velocity_actual, type: i32, index: 0x606C}\n"
                           "      - {signal: cable_force, type: i32, index: 0x2000, scale: 0.1}\n"
                           "      - {signal: padding, type: u16}\n");
  EXPECT_EQ(only_error(r), at("can.yaml") +
                               ":4:7: can.tpdo2.fields: expected mapped objects of at most 8 "
                               "bytes in all (one CAN frame), got 10 bytes (velocity_actual 4 + "
                               "cable_force 4 + padding 2)");
}

TEST_F(SectionTest, PdoLayoutIsRead) {
  const auto r = load_with("can.yaml",
                           "can:\n"
                           "  tpdo2:\n"
                           "    cob_id_base: 0x2C0\n"
                           "    fields:\n"
                           "      - {signal: velocity_actual, type: i32, index: 0x606C}\n"
                           "      - {signal: cable_force, type: i16, index: 0x2000, scale: 0.5}\n");
  ASSERT_TRUE(r.ok()) << r.error_text();
  const drivers::PdoLayout& pdo = r.value().can.tpdo2;
  EXPECT_EQ(pdo.cob_id_base, 0x2C0);
  ASSERT_EQ(pdo.fields.size(), 2u);
  EXPECT_EQ(pdo.fields[1].signal, drivers::PdoSignal::kCableForce);
  EXPECT_EQ(pdo.fields[1].size_bytes, 2);
  EXPECT_TRUE(pdo.fields[1].is_signed);
  EXPECT_EQ(pdo.fields[1].scale, 0.5);
  EXPECT_EQ(pdo.fields[0].scale, 1.0);  // default
  const KeyRecord* signal = r.value().keys.find("can.tpdo2.fields[1].signal");
  ASSERT_NE(signal, nullptr);
  EXPECT_EQ(signal->value, "cable_force");
}

TEST_F(SectionTest, PdoFieldTypeIsChecked) {
  const auto r = load_with("can.yaml",
                           "can:\n  rpdo1:\n    fields:\n"
                           "      - {signal: controlword, type: u24}\n");
  EXPECT_EQ(only_error(r), at("can.yaml") +
                               ":4:37: can.rpdo1.fields[0].type: expected one of u8, i8, u16, "
                               "i16, u32, i32, got u24");
}

TEST_F(SectionTest, BadNodeId) {
  const auto r = load_with("can.yaml", "can:\n  node_ids: [1, 2, 3, 4, 5, 6, 7, 128]\n");
  EXPECT_EQ(only_error(r),
            at("can.yaml") + ":2:35: can.node_ids[7]: expected an integer in [1, 127], got 128");
  const auto many = load_with("can.yaml", "can:\n  node_ids: []\n");
  EXPECT_EQ(only_error(many), at("can.yaml") +
                                  ":2:13: can.node_ids: expected a list of 1 to 16 elements, each "
                                  "an integer in [1, 127], got an empty list");
}

TEST_F(SectionTest, RepeatedNodeIdIsFoundByTheDriversCheck) {
  // The COB-IDs of the repeated drive collide too: those follow-up errors are not reported.
  const auto r = load_with("can.yaml", "can:\n  node_ids: [1, 2, 3, 3, 5, 6, 7, 8]\n");
  EXPECT_EQ(only_error(r), at("can.yaml") + ":2:13: can.node_ids: 3 repeated");
  const auto master = load_with("can.yaml", "can:\n  master_node_id: 8\n");
  EXPECT_EQ(only_error(master), at("can.yaml") +
                                    ":2:19: can.master_node_id: must be in 1 … 127 and differ "
                                    "from the drives");
}

TEST_F(SectionTest, CobIdCollisionIsLocatedAtThePdo) {
  const auto r = load_with("can.yaml", "can:\n  tpdo2: {cob_id_base: 0x180}\n");
  ASSERT_EQ(r.errors().size(), 8u) << r.error_text();  // one per drive
  EXPECT_EQ(format_diagnostic(r.errors()[0]),
            at("can.yaml") + ":2:24: can.tpdo2.cob_id_base: tpdo2: COB-ID 0x181 used twice");
}

TEST_F(SectionTest, UnknownBackend) {
  const auto r = load_with("can.yaml", "can:\n  backend: socketcna\n");
  EXPECT_EQ(only_error(r), at("can.yaml") +
                               ":2:12: can.backend: expected one of socketcan, unix_link, got "
                               "socketcna (did you mean socketcan?)");
  const auto link = load_with("can.yaml", "can:\n  backend: unix_link\n  unix_link_path: '@hub'\n");
  ASSERT_TRUE(link.ok()) << link.error_text();
  EXPECT_EQ(link.value().can.backend, drivers::CanBackend::kUnixLink);
  EXPECT_EQ(link.value().can.unix_link_path, "@hub");
}

TEST_F(SectionTest, TorqueLimitWithinTheWinch) {
  const auto r = load_with("can.yaml", "can:\n  torque_limit_permille: 1600\n");
  EXPECT_EQ(only_error(r), at("can.yaml") +
                               ":2:26: can.torque_limit_permille: expected at most 1500 "
                               "(machine.winch.max_torque in ‰ of machine.winch.rated_torque), "
                               "got 1600");
}

TEST_F(SectionTest, EstimatorSettingOutOfRange) {
  const auto r = load_with("estimator.yaml", "estimator:\n  max_iterations: 0\n");
  EXPECT_EQ(only_error(r), at("estimator.yaml") +
                               ":2:19: estimator.max_iterations: expected an integer in [1, 100], "
                               "got 0");
  const auto f = load_with("estimator.yaml", "estimator:\n  filter: kalman\n");
  EXPECT_EQ(only_error(f), at("estimator.yaml") +
                               ":2:11: estimator.filter: expected one of kinematic, ekf, got "
                               "kalman");
  const auto forces = load_with("estimator.yaml", "estimator:\n  force_min: 30000\n");
  EXPECT_EQ(only_error(forces), at("estimator.yaml") +
                                    ":2:14: estimator.force_min: expected less than "
                                    "estimator.force_max (20000), got 30000");
}

TEST_F(SectionTest, EstimatorRunsOncePerCycle) {
  const auto r = load_with("estimator.yaml", "estimator:\n  sample_time: 0.01\n");
  EXPECT_EQ(only_error(r), at("estimator.yaml") +
                               ":2:16: estimator.sample_time: expected equal to "
                               "controller.sample_time (0.05 s, one update per control cycle), "
                               "got 0.01");
}

TEST_F(SectionTest, ImuFusedButNotReceivedWarns) {
  const auto r = load_with("estimator.yaml", "estimator:\n  enable_imu: true\n");
  ASSERT_TRUE(r.ok()) << r.error_text();
  ASSERT_EQ(r.value().warnings.size(), 1u);
  EXPECT_EQ(format_diagnostic(r.value().warnings[0]),
            at("estimator.yaml") +
                ":2:15: warning: estimator.enable_imu: the IMU is fused but can.imu.enabled is "
                "false: no IMU data will arrive");
}

TEST_F(SectionTest, DaemonPriorityOutOfRange) {
  const auto r = load_with("daemon.yaml", "daemon:\n  realtime:\n    priority: 100\n");
  EXPECT_EQ(only_error(r), at("daemon.yaml") +
                               ":3:15: daemon.realtime.priority: expected an integer in [1, 99], "
                               "got 100");
  const auto zero = load_with("daemon.yaml", "daemon:\n  realtime: {priority: 0}\n");
  EXPECT_EQ(only_error(zero), at("daemon.yaml") +
                                  ":2:24: daemon.realtime.priority: expected an integer in [1, "
                                  "99], got 0");
}

TEST_F(SectionTest, DaemonAgainstControllerAndCan) {
  const auto park = load_with("daemon.yaml", "daemon:\n  safety: {park_position: [0, 0, 0.5]}\n");
  EXPECT_EQ(only_error(park), at("daemon.yaml") +
                                  ":2:27: daemon.safety.park_position[2]: expected at least 1 "
                                  "(controller.position_min[2]), got 0.5");
  const auto window = load_with("daemon.yaml", "daemon:\n  tpdo_window_ms: 4\n");
  EXPECT_NE(only_error(window).find("daemon.tpdo_window_ms: unknown key"), std::string::npos)
      << only_error(window);  // the TPDO window is can.tpdo_window_us only
  const auto socket = load_with("daemon.yaml", "daemon:\n  command_socket: ''\n");
  EXPECT_EQ(only_error(socket), at("daemon.yaml") +
                                    ":2:19: daemon.command_socket: expected a unix socket path "
                                    "of 1 to 107 bytes, got 0 bytes");
}

TEST_F(SectionTest, NewSectionsAreNotLive) {
  const auto running = load_configuration(dir_ / "cablecue.yaml");
  ASSERT_TRUE(running.ok()) << running.error_text();
  std::ofstream(dir_ / "daemon.yaml") << "daemon:\n  realtime: {priority: 90}\n";
  const auto reloaded = load_live_settings(dir_ / "cablecue.yaml", running.value());
  ASSERT_EQ(reloaded.errors().size(), 1u) << reloaded.error_text();
  EXPECT_EQ(format_diagnostic(reloaded.errors()[0]),
            at("daemon.yaml") +
                ":2:24: daemon.realtime.priority: cannot change while running (restart to "
                "apply): running 80, file 90");
}

}  // namespace
}  // namespace cablecue::config
