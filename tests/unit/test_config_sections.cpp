// Configuration sections `can`, `estimator` and `daemon`: the shipped files are copied into a
// temporary directory and one of them is replaced by a file with a mistake; the exact message is
// checked. (Core reader behaviour and the shipped defaults: test_config.cpp.)

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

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

TEST_F(SectionTest, TheRemovedTorqueLimitKeyNamesItsNewHome) {
  const auto r = load_with("can.yaml", "can:\n  torque_limit_permille: 1600\n");
  EXPECT_EQ(only_error(r), at("can.yaml") +
                               ":2:26: can.torque_limit_permille: removed: the torque limit is "
                               "machine.winch.max_torque (N m); the clamp in per mille of the "
                               "rated torque is derived from it");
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

TEST_F(SectionTest, PerceivedObjectiveAndVestibularParametersAreRead) {
  const auto r = load_with("controller.yaml",
                           "controller:\n  objective: perceived\n  perception:\n"
                           "    physical_weight: 0.25\n    canal_tau_l: [5.0, 6.0, 7.0]\n"
                           "    otolith_gain: [0.5, 0.4, 0.3]\n");
  ASSERT_TRUE(r.ok()) << r.error_text();
  const control::ControllerSettings& c = r.value().controller;
  EXPECT_EQ(c.objective, control::Objective::kPerceived);
  EXPECT_EQ(c.perception.physical_weight, 0.25);
  EXPECT_EQ(c.perception.parameters.canal[1].tau_l, 6.0);
  EXPECT_EQ(c.perception.parameters.canal[2].tau_s, 0.005);  // not given: the default
  EXPECT_EQ(c.perception.parameters.otolith[2].gain, 0.3);
  EXPECT_EQ(load_configuration(source_tree_config_path()).value().controller.objective,
            control::Objective::kPhysical);  // the shipped objective: the paper's

  const auto name = load_with("controller.yaml", "controller:\n  objective: perceptual\n");
  EXPECT_EQ(only_error(name), at("controller.yaml") +
                                  ":2:14: controller.objective: expected one of physical, "
                                  "perceived, got perceptual");
  const auto tau = load_with("controller.yaml",
                             "controller:\n  perception:\n    otolith_tau_s: [0.66, 0, 0.66]\n");
  EXPECT_EQ(only_error(tau), at("controller.yaml") +
                                 ":3:27: controller.perception.otolith_tau_s[1]: expected a real "
                                 "number > 0, got 0");
  const auto key = load_with("controller.yaml", "controller:\n  perception:\n    tau_l: 5\n");
  EXPECT_NE(only_error(key).find("controller.perception.tau_l: unknown key"), std::string::npos)
      << only_error(key);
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
  const auto calibration =
      load_with("daemon.yaml", "daemon:\n  calibration_position: [0, 2.5, 2]\n");
  EXPECT_EQ(only_error(calibration), at("daemon.yaml") +
                                         ":2:25: daemon.calibration_position[1]: expected at "
                                         "most 2 (controller.position_max[1]), got 2.5");
  const auto state = load_with("daemon.yaml", "daemon:\n  state_directory: ''\n");
  EXPECT_EQ(only_error(state),
            at("daemon.yaml") + ":2:20: daemon.state_directory: expected a directory, got \"\"");
  const auto short_vector = load_with("daemon.yaml", "daemon:\n  calibration_position: [0, 0]\n");
  EXPECT_EQ(only_error(short_vector), at("daemon.yaml") +
                                          ":2:25: daemon.calibration_position: expected a list of "
                                          "3 real numbers, got a list of 2 elements");
}

/// One key of a map of the daemon section with a bad value and the error it must give.
struct BadDaemonKey {
  const char* map;  ///< reference, telemetry or command
  const char* key;
  const char* value;     ///< as written after "key: "
  const char* expected;  ///< the message after "daemon.MAP.KEY: "
};

// Each key of daemon.reference, daemon.telemetry, daemon.command and daemon.calibration with one
// bad value.
constexpr BadDaemonKey kBadDaemonKeys[] = {
    {"reference", "source", "file", "expected one of udp, playback, got file"},
    {"reference", "address", "localhost", "expected an IPv4 address (a.b.c.d), got localhost"},
    {"reference", "port", "70000", "expected an integer in [0, 65535], got 70000"},
    {"reference", "allowed_senders", "127.0.0.1",
     "expected a list of 0 to 64 elements, each an IPv4 address or network (a.b.c.d or "
     "a.b.c.d/prefix, prefix 0 … 32), got 127.0.0.1"},
    {"reference", "rate_limit_hz", "0", "expected a real number > 0, got 0"},
    {"reference", "rate_burst", "0.5", "expected a real number >= 1, got 0.5"},
    {"reference", "stale_timeout", "-0.2", "expected a real number > 0, got -0.2"},
    {"reference", "sequence_forget_after", "0", "expected a real number > 0, got 0"},
    {"reference", "session_sender", "127.0.0.1",
     "expected \"\" or an IPv4 address and port (a.b.c.d:port, port 1 … 65535), got 127.0.0.1"},
    {"reference", "session_timeout", "0", "expected a real number > 0, got 0"},
    {"reference", "receive_buffer_bytes", "1024",
     "expected an integer in [4096, 67108864], got 1024"},
    {"reference", "specific_force_max", "0", "expected a real number > 0, got 0"},
    {"reference", "angular_velocity_max", ".inf", "expected a real number > 0, got .inf"},
    {"reference", "sample_spacing_min", "0", "expected a real number > 0, got 0"},
    {"reference", "sample_spacing_max", "-1", "expected a real number > 0, got -1"},
    {"reference", "fade_time", "-1", "expected a real number >= 0, got -1"},
    {"reference", "playback_loop", "yes", "expected true or false, got yes"},
    {"telemetry", "log_enabled", "1", "expected true or false, got 1"},
    {"telemetry", "directory", "''", "expected a directory, got \"\""},
    {"telemetry", "file_prefix", "logs/telemetry",
     "expected a file name prefix without '/', got logs/telemetry"},
    {"telemetry", "format", "json", "expected one of csv, binary, got json"},
    {"telemetry", "max_file_bytes", "1000", "expected an integer >= 4096, got 1000"},
    {"telemetry", "max_files", "-1", "expected an integer in [0, 2147483647], got -1"},
    {"telemetry", "flush_interval_s", "0", "expected a real number > 0, got 0"},
    {"telemetry", "poll_interval_s", "2", "expected a real number in (0, 1], got 2"},
    {"telemetry", "ring_capacity", "8", "expected an integer in [16, 1048576], got 8"},
    {"telemetry", "stream_enabled", "on", "expected true or false, got on"},
    {"telemetry", "stream_address", "127.0.0", "expected an IPv4 address (a.b.c.d), got 127.0.0"},
    {"telemetry", "stream_port", "0", "expected an integer in [1, 65535], got 0"},
    {"telemetry", "stream_every", "0", "expected an integer in [1, 2147483647], got 0"},
    {"command", "socket_path", "''", "expected a unix socket path of 1 to 107 bytes, got 0 bytes"},
    {"command", "socket_mode", "rw-rw----",
     "expected a file mode (octal like \"0660\", or an integer), got rw-rw----"},
    {"command", "socket_group", "cablecue_no_such_group",
     "expected a group name or gid, got cablecue_no_such_group (no such group)"},
    {"command", "allow_root", "no", "expected true or false, got no"},
    {"command", "allowed_users", "{root: 1}",
     "expected a list of 0 to 256 elements, each a user name or uid, got a map"},
    {"command", "allowed_groups", "root",
     "expected a list of 0 to 256 elements, each a group name or gid, got root"},
    {"command", "max_clients", "65", "expected an integer in [1, 64], got 65"},
    {"command", "client_idle_timeout_s", "0", "expected a real number > 0, got 0"},
    {"command", "max_request_bytes", "100", "expected an integer in [256, 1048576], got 100"},
    {"calibration", "encoder", "absolute",
     "expected one of absolute_multiturn, incremental, got absolute"},
    {"calibration", "home_at_start", "1", "expected true or false, got 1"},
    {"calibration", "force_tolerance", "0", "expected a real number > 0, got 0"},
    {"calibration", "moment_tolerance", "-5", "expected a real number > 0, got -5"},
    {"calibration", "residual_max", ".nan", "expected a real number > 0, got .nan"},
};

TEST_F(SectionTest, DaemonIoKeysAreRangeChecked) {
  for (const BadDaemonKey& bad : kBadDaemonKeys) {
    const std::string key = bad.key;
    SCOPED_TRACE(std::string(bad.map) + '.' + key);
    const auto r = load_with("daemon.yaml", std::string("daemon:\n  ") + bad.map + ":\n    " + key +
                                                ": " + bad.value + '\n');
    // Line 3, the value after "    key: ".
    EXPECT_EQ(only_error(r), at("daemon.yaml") + ":3:" + std::to_string(key.size() + 7) +
                                 ": daemon." + bad.map + '.' + key + ": " + bad.expected);
  }
}

TEST_F(SectionTest, DaemonListElementsAreCheckedOneByOne) {
  const auto network = load_with(
      "daemon.yaml", "daemon:\n  reference:\n    allowed_senders: [127.0.0.1, 10.0.0.0/33]\n");
  EXPECT_EQ(only_error(network), at("daemon.yaml") +
                                     ":3:34: daemon.reference.allowed_senders[1]: expected an "
                                     "IPv4 address or network (a.b.c.d or a.b.c.d/prefix, prefix "
                                     "0 … 32), got 10.0.0.0/33");
  const auto user = load_with(
      "daemon.yaml", "daemon:\n  command:\n    allowed_users: [root, cablecue_no_such_user]\n");
  EXPECT_EQ(only_error(user), at("daemon.yaml") +
                                  ":3:27: daemon.command.allowed_users[1]: expected a user name "
                                  "or uid, got cablecue_no_such_user (no such user)");
  const auto group = load_with(
      "daemon.yaml", "daemon:\n  command:\n    allowed_groups: [cablecue_no_such_group]\n");
  EXPECT_EQ(only_error(group), at("daemon.yaml") +
                                   ":3:22: daemon.command.allowed_groups[0]: expected a group "
                                   "name or gid, got cablecue_no_such_group (no such group)");
}

TEST_F(SectionTest, DaemonUsersAndGroupsResolveToIds) {
  const auto r = load_with("daemon.yaml",
                           "daemon:\n  command:\n    allowed_users: [root, 1000]\n"
                           "    allowed_groups: [root, 27]\n    socket_group: root\n");
  ASSERT_TRUE(r.ok()) << r.error_text();
  const config::PeerCredentialPolicy& policy = r.value().daemon.command.policy;
  EXPECT_EQ(policy.allowed_uids, (std::vector<uid_t>{0, 1000}));
  EXPECT_EQ(policy.allowed_gids, (std::vector<gid_t>{0, 27}));
  EXPECT_EQ(r.value().daemon.command.socket_group, "root");
  // The key index holds the resolved ids (what a reload compares).
  const KeyRecord* users = r.value().keys.find("daemon.command.allowed_users");
  ASSERT_NE(users, nullptr);
  EXPECT_EQ(users->value, "[0, 1000]");
}

TEST_F(SectionTest, DaemonSocketModeIsNeverWorldAccessible) {
  const auto world = load_with("daemon.yaml", "daemon:\n  command:\n    socket_mode: '0666'\n");
  EXPECT_EQ(only_error(world), at("daemon.yaml") +
                                   ":3:18: daemon.command.socket_mode: expected a mode without "
                                   "access for others (mode & 0007 must be 0: the command socket "
                                   "is never world-accessible), got 0666");
  const auto not_octal = load_with("daemon.yaml", "daemon:\n  command:\n    socket_mode: 0o680\n");
  EXPECT_EQ(only_error(not_octal), at("daemon.yaml") +
                                       ":3:18: daemon.command.socket_mode: expected a file mode "
                                       "(octal like \"0660\", or an integer), got 0o680");
  const auto big = load_with("daemon.yaml", "daemon:\n  command:\n    socket_mode: 1000\n");
  EXPECT_EQ(only_error(big), at("daemon.yaml") +
                                 ":3:18: daemon.command.socket_mode: expected a file mode of at "
                                 "most 0777, got 1000");
  // Octal text (quoted or plain, with or without 0o) or a plain integer.
  const std::pair<const char*, std::uint32_t> accepted[] = {
      {"'0640'", 0640}, {"0600", 0600}, {"0o660", 0660}, {"432", 0660}, {"0x1A0", 0640}};
  for (const auto& [text, mode] : accepted) {
    const auto r = load_with("daemon.yaml",
                             std::string("daemon:\n  command:\n    socket_mode: ") + text + '\n');
    ASSERT_TRUE(r.ok()) << text << '\n' << r.error_text();
    EXPECT_EQ(r.value().daemon.command.socket_mode, mode) << text;
  }
}

TEST_F(SectionTest, DaemonSocketPathLength) {
  const std::string path = '/' + std::string(107, 's');
  const auto r = load_with("daemon.yaml", "daemon:\n  command:\n    socket_path: " + path + '\n');
  EXPECT_EQ(only_error(r), at("daemon.yaml") +
                               ":3:18: daemon.command.socket_path: expected a unix socket path of "
                               "1 to 107 bytes, got 108 bytes");
}

TEST_F(SectionTest, DaemonSampleSpacingRange) {
  const auto r = load_with("daemon.yaml", "daemon:\n  reference:\n    sample_spacing_min: 2\n");
  EXPECT_EQ(only_error(r), at("daemon.yaml") +
                               ":3:25: daemon.reference.sample_spacing_min: expected at most 1 "
                               "(daemon.reference.sample_spacing_max), got 2");
}

TEST_F(SectionTest, DaemonPlaybackFile) {
  // Required with source playback.
  const auto missing = load_with("daemon.yaml", "daemon:\n  reference:\n    source: playback\n");
  EXPECT_EQ(only_error(missing), at("daemon.yaml") +
                                     ":2:3: daemon.reference.playback_file: expected a reference "
                                     "CSV file (daemon.reference.source is playback), got \"\" "
                                     "(default)");
  // Resolved relative to the file that names it; must exist.
  const auto absent =
      load_with("daemon.yaml", "daemon:\n  reference:\n    playback_file: nothing.csv\n");
  EXPECT_EQ(only_error(absent), at("daemon.yaml") +
                                    ":3:20: daemon.reference.playback_file: expected a readable "
                                    "file, got " +
                                    at("nothing.csv") + " (No such file or directory)");
  fs::create_directories(dir_ / "maneuvers");
  std::ofstream(dir_ / "maneuvers" / "ref.csv")
      << "t,f_x,f_y,f_z,omega_x,omega_y,omega_z\n0,0,0,-9.81,0,0,0\n1,1,0,-9.81,0,0,0\n";
  const auto ok = load_with("daemon.yaml",
                            "daemon:\n  reference:\n    source: playback\n"
                            "    playback_file: maneuvers/ref.csv\n    playback_loop: true\n");
  ASSERT_TRUE(ok.ok()) << ok.error_text();
  EXPECT_EQ(ok.value().daemon.reference.source, config::ReferenceSourceKind::kPlayback);
  EXPECT_EQ(ok.value().daemon.reference.playback_file, fs::absolute(dir_ / "maneuvers/ref.csv"));
  EXPECT_TRUE(ok.value().daemon.reference.playback_loop);
  // Its samples must respect the reference bounds.
  const auto strong = load_with("daemon.yaml",
                                "daemon:\n  reference:\n    playback_file: maneuvers/ref.csv\n"
                                "    specific_force_max: 5\n");
  EXPECT_EQ(only_error(strong),
            at("daemon.yaml") +
                ":3:20: daemon.reference.playback_file: not a usable reference file: " +
                fs::absolute(dir_ / "maneuvers/ref.csv").string() +
                ": sample at t = 0.000000: expected |value| <= 5.000000, got -9.810000");
}

constexpr const char* kKeyHex = "000102030405060708090a0b0c0d0e0f101112131415161718191a1B1C1D1E1F";

/// Writes `text` to `path` with `mode`.
void write_file(const fs::path& path, const std::string& text, fs::perms mode) {
  std::ofstream(path) << text;
  fs::permissions(path, mode);
}

TEST_F(SectionTest, ReferenceAuthenticationIsReadWithItsKey) {
  write_file(dir_ / "reference.key", std::string(kKeyHex) + "\n",
             fs::perms::owner_read | fs::perms::owner_write);
  const auto r = load_with("daemon.yaml",
                           "daemon:\n  reference:\n    authentication:\n      enabled: true\n"
                           "      key_file: reference.key\n      key_id: 4000000000\n"
                           "      time_window_s: 0.5\n");
  ASSERT_TRUE(r.ok()) << r.error_text();
  const ReferenceSettings& reference = r.value().daemon.reference;
  const ReferenceAuthentication& auth = reference.input.authentication;
  EXPECT_TRUE(auth.enabled);
  EXPECT_EQ(auth.key_id, 4000000000u);
  EXPECT_EQ(auth.time_window_s, 0.5);
  for (std::size_t i = 0; i < auth.key.size(); ++i) EXPECT_EQ(auth.key[i], i) << i;
  EXPECT_EQ(reference.authentication_key_file, fs::absolute(dir_ / "reference.key"));
  // The key is in no recorded value (what --check-config and reload show).
  for (const auto& [path, record] : r.value().keys.records())
    EXPECT_EQ(record.value.find("0a0b0c"), std::string::npos) << path;
  EXPECT_EQ(r.value().keys.find("daemon.reference.authentication.key_file")->value,
            fs::absolute(dir_ / "reference.key").string());

  // Without a newline, read-only: also a key file.
  write_file(dir_ / "reference.key", kKeyHex, fs::perms::owner_read);
  EXPECT_TRUE(load_configuration(dir_ / "cablecue.yaml").ok());
}

TEST_F(SectionTest, ReferenceAuthenticationIsOffByDefault) {
  const auto r = load_configuration(dir_ / "cablecue.yaml");
  ASSERT_TRUE(r.ok()) << r.error_text();
  EXPECT_FALSE(r.value().daemon.reference.input.authentication.enabled);
  EXPECT_TRUE(r.value().daemon.reference.authentication_key_file.empty());
}

TEST_F(SectionTest, ReferenceKeyFileMustBeTheOwnersOnly) {
  write_file(dir_ / "reference.key", std::string(kKeyHex) + "\n",
             fs::perms::owner_read | fs::perms::owner_write | fs::perms::group_read |
                 fs::perms::others_read);
  const std::string yaml =
      "daemon:\n  reference:\n    authentication:\n      key_file: reference.key\n";
  EXPECT_EQ(only_error(load_with("daemon.yaml", yaml)),
            at("daemon.yaml") +
                ":4:17: daemon.reference.authentication.key_file: expected a key file readable "
                "only by its owner (mode 0600 or 0400), got 0644 (" +
                at("reference.key") + ")");
  fs::permissions(dir_ / "reference.key", fs::perms::owner_read | fs::perms::group_write);
  EXPECT_NE(only_error(load_with("daemon.yaml", yaml)).find("got 0420 ("), std::string::npos);
}

TEST_F(SectionTest, ReferenceKeyFileMustHoldSixtyFourHexDigits) {
  const std::string yaml =
      "daemon:\n  reference:\n    authentication:\n      key_file: reference.key\n";
  const std::string prefix = at("daemon.yaml") +
                             ":4:17: daemon.reference.authentication.key_file: expected 64 "
                             "hexadecimal digits (a 32-byte key) and an optional newline in " +
                             at("reference.key") + ", got ";
  const struct {
    std::string content;
    std::string got;
  } cases[] = {
      {std::string(kKeyHex).substr(0, 63) + "g",
       "a character that is not a hexadecimal digit at offset 63"},
      {std::string(kKeyHex).substr(0, 62), "62 bytes"},
      {"", "0 bytes"},
      {std::string(kKeyHex) + "\n\n", "more than 65 bytes"},
      {std::string(kKeyHex) + " ", "65 bytes"},
      {std::string(kKeyHex) + "\r\n", "more than 65 bytes"},
      {" " + std::string(kKeyHex).substr(1),
       "a character that is not a hexadecimal digit at offset 0"},
      {std::string(kKeyHex) + std::string(kKeyHex), "more than 65 bytes"},
      {std::string(64, '0') + "\n", "a key of zeros (make a random one: openssl rand -hex 32)"},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(c.got);
    write_file(dir_ / "reference.key", c.content, fs::perms::owner_read | fs::perms::owner_write);
    const std::string error = only_error(load_with("daemon.yaml", yaml));
    EXPECT_EQ(error, prefix + c.got);
    EXPECT_EQ(error.find("0a0b0c"), std::string::npos);  // never the key's digits
  }
}

TEST_F(SectionTest, ReferenceKeyFileMustExistWhenAuthenticationIsOn) {
  const auto absent = load_with("daemon.yaml",
                                "daemon:\n  reference:\n    authentication:\n"
                                "      key_file: /nonexistent/reference.key\n");
  EXPECT_EQ(only_error(absent), at("daemon.yaml") +
                                    ":4:17: daemon.reference.authentication.key_file: expected a "
                                    "readable key file, got /nonexistent/reference.key (No such "
                                    "file or directory)");
  const auto none =
      load_with("daemon.yaml", "daemon:\n  reference:\n    authentication:\n      enabled: true\n");
  EXPECT_EQ(only_error(none), at("daemon.yaml") +
                                  ":3:5: daemon.reference.authentication.key_file: expected a key "
                                  "file (daemon.reference.authentication.enabled is true), got "
                                  "\"\" (default)");
  fs::create_directories(dir_ / "keys");
  const auto directory = load_with(
      "daemon.yaml", "daemon:\n  reference:\n    authentication:\n      key_file: keys\n");
  EXPECT_NE(only_error(directory).find("expected a regular key file, got "), std::string::npos);
}

TEST_F(SectionTest, ReferenceAuthenticationKeysAreRangeChecked) {
  const struct {
    const char* line;
    const char* error;
  } cases[] = {
      {"enabled: yes",
       ":4:16: daemon.reference.authentication.enabled: expected true or false, "
       "got yes"},
      {"key_id: -1",
       ":4:15: daemon.reference.authentication.key_id: expected an integer in [0, "
       "4294967295], got -1"},
      {"key_id: 4294967296",
       ":4:15: daemon.reference.authentication.key_id: expected an integer "
       "in [0, 4294967295], got 4294967296"},
      {"time_window_s: 0.01",
       ":4:22: daemon.reference.authentication.time_window_s: expected a "
       "real number in [0.05, 10], got 0.01"},
      {"time_window_s: 11",
       ":4:22: daemon.reference.authentication.time_window_s: expected a "
       "real number in [0.05, 10], got 11"},
      {"key: 00", ":4:7: daemon.reference.authentication.key: unknown key"},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(c.line);
    const auto r = load_with("daemon.yaml", std::string("daemon:\n  reference:\n    "
                                                        "authentication:\n      ") +
                                                c.line + "\n");
    EXPECT_EQ(only_error(r), at("daemon.yaml") + c.error);
  }
}

TEST_F(SectionTest, DaemonReferenceRunsOnTheControllerGrid) {
  for (const char* file : {"controller.yaml", "estimator.yaml"}) {
    std::ostringstream buffer;
    buffer << std::ifstream(dir_ / file).rdbuf();
    std::string text = buffer.str();
    const std::size_t at_key = text.find("sample_time: 0.05");
    ASSERT_NE(at_key, std::string::npos) << file;
    text.replace(at_key, 17, "sample_time: 0.04");
    std::ofstream(dir_ / file) << text;
  }
  const auto r = load_configuration(dir_ / "cablecue.yaml");
  ASSERT_TRUE(r.ok()) << r.error_text();
  EXPECT_EQ(r.value().daemon.reference.input.sample_time, 0.04);
}

TEST_F(SectionTest, CommandSocketNobodyMayUseWarns) {
  const auto r = load_with("daemon.yaml", "daemon:\n  command:\n    allow_root: false\n");
  ASSERT_TRUE(r.ok()) << r.error_text();
  ASSERT_EQ(r.value().warnings.size(), 1u);
  EXPECT_EQ(format_diagnostic(r.value().warnings[0]),
            at("daemon.yaml") +
                ":3:17: warning: daemon.command.allow_root: false with no allowed_users and no "
                "allowed_groups: nobody may use the command socket");
}

TEST_F(SectionTest, CommandRolesResolveUsersAndGroupsPerRole) {
  const auto r = load_with("daemon.yaml",
                           "daemon:\n  command:\n    allowed_users: [root, 1000, 1001]\n"
                           "    roles:\n      operator: {users: [1000], groups: [root, 27]}\n"
                           "      engineer: {users: [root, 1001]}\n");
  ASSERT_TRUE(r.ok()) << r.error_text();
  EXPECT_TRUE(r.value().warnings.empty());
  const CommandRoles& roles = r.value().daemon.command.roles;
  EXPECT_TRUE(roles.configured);
  EXPECT_EQ(roles[CommandRole::kOperator].uids, (std::vector<uid_t>{1000}));
  EXPECT_EQ(roles[CommandRole::kOperator].gids, (std::vector<gid_t>{0, 27}));
  EXPECT_EQ(roles[CommandRole::kEngineer].uids, (std::vector<uid_t>{0, 1001}));
  EXPECT_TRUE(roles[CommandRole::kTestBench].uids.empty());
  const KeyRecord* present = r.value().keys.find("daemon.command.roles");
  ASSERT_NE(present, nullptr);
  EXPECT_EQ(present->value, "present");
  const KeyRecord* groups = r.value().keys.find("daemon.command.roles.operator.groups");
  ASSERT_NE(groups, nullptr);
  EXPECT_EQ(groups->value, "[0, 27]");
  // Without the map: not configured (every admitted peer holds every role), recorded absent.
  const auto shipped = load_configuration(dir_ / "cablecue.yaml");
  std::ofstream(dir_ / "daemon.yaml") << "daemon: {}\n";
  const auto none = load_configuration(dir_ / "cablecue.yaml");
  ASSERT_TRUE(none.ok()) << none.error_text();
  EXPECT_FALSE(none.value().daemon.command.roles.configured);
  ASSERT_NE(none.value().keys.find("daemon.command.roles"), nullptr);
  EXPECT_EQ(none.value().keys.find("daemon.command.roles")->value, "absent");
  ASSERT_NE(none.value().keys.find("daemon.command.roles.test_bench.users"), nullptr);
}

TEST_F(SectionTest, CommandRolesErrorsNameTheKeyWhatWasExpectedAndGot) {
  EXPECT_EQ(only_error(load_with(
                "daemon.yaml", "daemon:\n  command:\n    roles:\n      admin: {users: [root]}\n")),
            at("daemon.yaml") +
                ":4:7: daemon.command.roles.admin: expected a role (observer, operator, engineer "
                "or test_bench), got admin");
  EXPECT_EQ(
      only_error(load_with(
          "daemon.yaml",
          "daemon:\n  command:\n    roles:\n      operator: {users: [cablecue_no_such_user]}\n")),
      at("daemon.yaml") +
          ":4:26: daemon.command.roles.operator.users[0]: expected a user name or uid, got "
          "cablecue_no_such_user (no such user)");
  EXPECT_EQ(
      only_error(load_with(
          "daemon.yaml",
          "daemon:\n  command:\n    roles:\n      engineer: {groups: [cablecue_no_such_group]}\n")),
      at("daemon.yaml") +
          ":4:27: daemon.command.roles.engineer.groups[0]: expected a group name or gid, got "
          "cablecue_no_such_group (no such group)");
  EXPECT_EQ(only_error(load_with("daemon.yaml",
                                 "daemon:\n  command:\n    roles:\n      operator: [root]\n")),
            at("daemon.yaml") +
                ":4:17: daemon.command.roles.operator: expected a map, got a list "
                "of 1 element");
  EXPECT_EQ(only_error(load_with("daemon.yaml", "daemon:\n  command:\n    roles: [operator]\n")),
            at("daemon.yaml") +
                ":3:12: daemon.command.roles: expected a map of roles (observer, operator, "
                "engineer or test_bench) to {users, groups}, got a list of 1 element");
  EXPECT_EQ(
      only_error(load_with("daemon.yaml",
                           "daemon:\n  command:\n    roles:\n      operator: {user: [root]}\n")),
      at("daemon.yaml") +
          ":4:18: daemon.command.roles.operator.user: unknown key (did you mean users?)");
}

TEST_F(SectionTest, ARoleForAUserWhoMayNotConnectWarns) {
  const auto r = load_with("daemon.yaml",
                           "daemon:\n  command:\n    roles:\n      operator: {users: [4000123]}\n");
  ASSERT_TRUE(r.ok()) << r.error_text();
  ASSERT_EQ(r.value().warnings.size(), 1u);
  EXPECT_EQ(format_diagnostic(r.value().warnings[0]),
            at("daemon.yaml") +
                ":4:25: warning: daemon.command.roles.operator.users: uid 4000123 holds the "
                "operator role but may not connect: admit it with daemon.command.allowed_users "
                "or allowed_groups");
}

TEST_F(SectionTest, CommandRolesAreNotLive) {
  // The shipped file has the map (empty grants: only root beyond observer); without it every
  // admitted peer would hold every role: a reload that drops it is refused.
  const auto running = load_configuration(dir_ / "cablecue.yaml");
  ASSERT_TRUE(running.ok()) << running.error_text();
  ASSERT_TRUE(running.value().daemon.command.roles.configured);
  std::ofstream(dir_ / "daemon.yaml") << "daemon:\n  command:\n    allow_root: true\n";
  auto reloaded = load_live_settings(dir_ / "cablecue.yaml", running.value());
  ASSERT_EQ(reloaded.errors().size(), 1u) << reloaded.error_text();
  EXPECT_EQ(format_diagnostic(reloaded.errors()[0]),
            at("daemon.yaml") +
                ":2:3: daemon.command.roles: cannot change while running (restart to apply): "
                "running present, file absent");
  std::ofstream(dir_ / "daemon.yaml")
      << "daemon:\n  command:\n    roles: {operator: {users: [0]}}\n";
  reloaded = load_live_settings(dir_ / "cablecue.yaml", running.value());
  ASSERT_EQ(reloaded.errors().size(), 1u) << reloaded.error_text();
  EXPECT_EQ(format_diagnostic(reloaded.errors()[0]),
            at("daemon.yaml") +
                ":3:31: daemon.command.roles.operator.users: cannot change while running "
                "(restart to apply): running [], file [0]");
}

TEST_F(SectionTest, NewSectionsAreNotLive) {
  const auto running = load_configuration(dir_ / "cablecue.yaml");
  ASSERT_TRUE(running.ok()) << running.error_text();
  std::ofstream(dir_ / "daemon.yaml")
      << "daemon:\n  realtime: {priority: 90}\n  command: {roles: {}}\n";
  const auto reloaded = load_live_settings(dir_ / "cablecue.yaml", running.value());
  ASSERT_EQ(reloaded.errors().size(), 1u) << reloaded.error_text();
  EXPECT_EQ(format_diagnostic(reloaded.errors()[0]),
            at("daemon.yaml") +
                ":2:24: daemon.realtime.priority: cannot change while running (restart to "
                "apply): running 80, file 90");
}

}  // namespace
}  // namespace cablecue::config
