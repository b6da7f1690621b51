// Configuration loader: one test per error class with the exact message, the shipped defaults,
// live reload and the default path rule. Test YAML is written into a temporary directory.

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>
#include <tuple>

#include "cablecue/config/config_path.hpp"
#include "cablecue/config/configuration.hpp"
#include "cablecue/config/live_settings.hpp"
#include "cablecue/config/yaml_reader.hpp"
#include "cablecue/model/robot_model.hpp"

namespace cablecue::config {
namespace {

namespace fs = std::filesystem;

// A valid machine section; line numbers matter to the expected messages (line 1 = "machine:").
constexpr const char* kMachine = R"(machine:
  mass: 190
  inertia: [[82.88, -6.42, 1.33], [-6.42, 82.49, 2.20], [1.33, 2.20, 94.98]]
  gravity: [0, 0, -9.81]
  cables:
    - {outlet: [-5.247, 7.865, 6.262], anchor: [-1.383, 0.528, -0.747]}
    - {outlet: [-5.246, 7.853, -1.035], anchor: [-0.799, 1.2448, 0.7457]}
    - {outlet: [5.263, 7.581, 6.309], anchor: [1.4535, 0.3697, -0.7482]}
    - {outlet: [5.267, 7.568, -0.486], anchor: [0.9539, 1.1471, 0.745]}
    - {outlet: [5.140, -6.415, 6.338], anchor: [0.8187, -1.2676, -0.7465]}
    - {outlet: [5.148, -6.430, -0.458], anchor: [1.4027, -0.5507, 0.7464]}
    - {outlet: [-5.638, -6.503, 6.326], anchor: [-0.9346, -1.1698, -0.7458]}
    - {outlet: [-5.636, -6.517, -0.969], anchor: [-1.4342, -0.3925, 0.7475]}
  cable_force_min: 1000
  cable_force_max: 14000
  workspace_min: [-2, -2.5, 0]
  workspace_max: [2, 2.5, 5]
  max_linear_velocity: 5
  max_angular_velocity_deg_s: 100
  max_linear_acceleration: 14
  max_angular_acceleration_deg_s2: 100
  max_attitude_deg: [40, 40, 5]
  winch: {drum_radius: 0.1, gear_ratio: 10, rated_torque: 150, max_torque: 225, motor_inertia: 0.008, drum_inertia: 0.15, viscous_friction: 0.02, coulomb_friction: 1, encoder_counts_per_rev: 131072}
  cable: {axial_stiffness: 1e7, damping_ratio: 0.05}
)";

std::string replaced(std::string text, const std::string& from, const std::string& to) {
  const std::size_t at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) {
    text.replace(at, from.size(), to);
  }
  return text;
}

class ConfigTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("cablecue_test_config_" + std::to_string(::getpid()) + '_' +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  /// Name of `file` in the temp dir as messages show it.
  [[nodiscard]] std::string at(const std::string& file) const {
    return (dir_ / file).lexically_normal().string();
  }
  void write(const std::string& file, const std::string& text) const {
    std::ofstream(dir_ / file) << text;
  }
  /// cablecue.yaml including machine.yaml (kMachine unless given) and controller.yaml.
  ConfigResult<Configuration> load(const std::string& controller,
                                   const std::string& machine = kMachine) const {
    write("cablecue.yaml", "include: [machine.yaml, controller.yaml]\n");
    write("machine.yaml", machine);
    write("controller.yaml", controller);
    return load_configuration(dir_ / "cablecue.yaml");
  }
  /// The single error of a failed load, formatted.
  static std::string only_error(const ConfigResult<Configuration>& result) {
    EXPECT_FALSE(result.ok());
    EXPECT_EQ(result.errors().size(), 1u) << result.error_text();
    return result.errors().empty() ? std::string() : format_diagnostic(result.errors().front());
  }

  fs::path dir_;
};

TEST_F(ConfigTest, CanIdentityKeysAreOptionalAndChecked) {
  const auto ok = load("can:\n  identity: {vendor_id: 0x9A, revision: 0x00010000}\n");
  ASSERT_TRUE(ok.ok()) << ok.error_text();
  EXPECT_EQ(ok.value().can.identity.vendor_id, std::optional<std::uint32_t>(0x9A));
  EXPECT_FALSE(ok.value().can.identity.product_code.has_value());
  EXPECT_EQ(ok.value().can.identity.revision, std::optional<std::uint32_t>(0x00010000));
  const auto none = load("");
  ASSERT_TRUE(none.ok()) << none.error_text();
  EXPECT_FALSE(none.value().can.identity.vendor_id.has_value());
  const auto zero = load("can:\n  identity: {vendor_id: 0}\n");  // 0 = not checked
  ASSERT_TRUE(zero.ok()) << zero.error_text();
  EXPECT_FALSE(zero.value().can.identity.vendor_id.has_value());
  EXPECT_EQ(only_error(load("can:\n  identity: {vendor_id: -1}\n")),
            at("controller.yaml") +
                ":2:25: can.identity.vendor_id: expected an integer in [0, 4294967295], got -1");
  EXPECT_EQ(only_error(load("can:\n  identity:\n    product: 3\n")),
            at("controller.yaml") + ":3:5: can.identity.product: unknown key");
}

TEST_F(ConfigTest, CanPdoTimingIsOptionalAndNullMeansNotWritten) {
  const auto none = load("");
  ASSERT_TRUE(none.ok()) << none.error_text();
  EXPECT_FALSE(none.value().can.tpdo1.inhibit_time_100us.has_value());
  EXPECT_FALSE(none.value().can.rpdo1.event_timer_ms.has_value());
  const auto ok = load(
      "can:\n  tpdo1: {inhibit_time_100us: 10, event_timer_ms: null}\n"
      "  rpdo1: {event_timer_ms: 300}\n");
  ASSERT_TRUE(ok.ok()) << ok.error_text();
  EXPECT_EQ(ok.value().can.tpdo1.inhibit_time_100us, std::optional<std::uint16_t>(10));
  EXPECT_FALSE(ok.value().can.tpdo1.event_timer_ms.has_value());
  EXPECT_EQ(ok.value().can.rpdo1.event_timer_ms, std::optional<std::uint16_t>(300));
  EXPECT_FALSE(ok.value().can.tpdo1.fields.empty());  // the default layout is kept
  EXPECT_EQ(only_error(load("can:\n  tpdo2:\n    event_timer_ms: 70000\n")),
            at("controller.yaml") +
                ":3:21: can.tpdo2.event_timer_ms: expected an integer in [0, 65535], got 70000");
  // An RPDO has no inhibit time.
  EXPECT_EQ(only_error(load("can:\n  rpdo1:\n    inhibit_time_100us: 1\n")),
            at("controller.yaml") + ":3:5: can.rpdo1.inhibit_time_100us: unknown key");
}

TEST_F(ConfigTest, CanDriveRpdoTimeoutObjectIsOptionalAndChecked) {
  const auto none = load("");
  ASSERT_TRUE(none.ok()) << none.error_text();
  EXPECT_FALSE(none.value().can.drive_rpdo_timeout_object.has_value());
  EXPECT_TRUE(none.value().can.drive_objects.empty());
  const auto ok =
      load("can:\n  drive_rpdo_timeout_object: {index: 0x2000, subindex: 1, size: 2}\n");
  ASSERT_TRUE(ok.ok()) << ok.error_text();
  ASSERT_TRUE(ok.value().can.drive_rpdo_timeout_object.has_value());
  EXPECT_EQ(ok.value().can.drive_rpdo_timeout_object->index, 0x2000);
  EXPECT_EQ(ok.value().can.drive_rpdo_timeout_object->subindex, 1);
  EXPECT_EQ(ok.value().can.drive_rpdo_timeout_object->size, 2);
  EXPECT_EQ(
      only_error(load("can:\n  drive_rpdo_timeout_object:\n    index: 0x1017\n    size: 2\n")),
      at("controller.yaml") +
          ":3:12: can.drive_rpdo_timeout_object.index: expected an index in 0x2000 … "
          "0x5FFF (manufacturer) or 0x6000 … 0x9FFF (device profile), got 0x1017");
  EXPECT_EQ(
      only_error(load("can:\n  drive_rpdo_timeout_object:\n    index: 0x2000\n    size: 3\n")),
      at("controller.yaml") +
          ":4:11: can.drive_rpdo_timeout_object.size: expected 1, 2 or 4 (bytes), got 3");
  // 300 ms does not fit one byte.
  const std::string small = only_error(
      load("can:\n  drive_rpdo_timeout_ms: 300\n  drive_rpdo_timeout_object:\n    index: 0x2000\n"
           "    size: 1\n"));
  EXPECT_EQ(small, at("controller.yaml") +
                       ":4:5: can.drive_rpdo_timeout_object: can.drive_rpdo_timeout_ms (300) "
                       "does not fit 1 byte(s)");
}

TEST_F(ConfigTest, CanDriveObjectsAreReadInOrderAndChecked) {
  const auto ok = load(
      "can:\n  drive_objects:\n"
      "    - {index: 0x2100, subindex: 1, size: 4, value: 0x12345678}\n"
      "    - {index: 0x6073, size: 2, value: -1, nodes: [3, 5]}\n");
  ASSERT_TRUE(ok.ok()) << ok.error_text();
  const auto& objects = ok.value().can.drive_objects;
  ASSERT_EQ(objects.size(), 2u);
  EXPECT_EQ(objects[0].object.index, 0x2100);
  EXPECT_EQ(objects[0].object.subindex, 1);
  EXPECT_EQ(objects[0].value, 0x12345678u);
  EXPECT_TRUE(objects[0].nodes.empty());
  EXPECT_TRUE(objects[0].applies_to(8));
  EXPECT_EQ(objects[1].object.index, 0x6073);
  EXPECT_EQ(objects[1].object.subindex, 0);
  EXPECT_EQ(objects[1].value, 0xFFFFu);  // two's complement in 2 bytes
  EXPECT_EQ(objects[1].nodes, (std::vector<std::uint8_t>{3, 5}));
  EXPECT_FALSE(objects[1].applies_to(4));
  const std::string head = "can:\n  drive_objects:\n";
  EXPECT_EQ(only_error(load(head + "    - {index: 0x1000, size: 2, value: 1}\n")),
            at("controller.yaml") +
                ":3:15: can.drive_objects[0].index: expected an index in 0x2000 … 0x5FFF "
                "(manufacturer) or 0x6000 … 0x9FFF (device profile), got 0x1000");
  EXPECT_EQ(only_error(load(head + "    - {index: 0x2100, size: 1, value: 256}\n")),
            at("controller.yaml") +
                ":3:39: can.drive_objects[0].value: expected an integer that fits 1 byte(s), "
                "got 256");
  EXPECT_EQ(only_error(load(head + "    - {index: 0x2100, size: 8, value: 1}\n")),
            at("controller.yaml") +
                ":3:29: can.drive_objects[0].size: expected 1, 2 or 4 (bytes), got 8");
  EXPECT_EQ(only_error(load(head + "    - {index: 0x2100, size: 1, value: 1, nodes: [2, 9]}\n")),
            at("controller.yaml") +
                ":3:53: can.drive_objects[0].nodes[1]: node 9 is not among can.node_ids");
  const auto missing = load(head + "    - {index: 0x2100, size: 1}\n");
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.error_text().find("can.drive_objects[0].value"), std::string::npos)
      << missing.error_text();
}

TEST_F(ConfigTest, UnknownKeyIsAnErrorWithSuggestion) {
  const auto r = load("controller:\n  horizn: 40\n");
  EXPECT_EQ(only_error(r),
            at("controller.yaml") + ":2:3: controller.horizn: unknown key (did you mean horizon?)");
}

TEST_F(ConfigTest, WrongTypeNamesExpectedAndFound) {
  const auto r = load("", replaced(kMachine, "mass: 190", "mass: heavy"));
  EXPECT_EQ(only_error(r),
            at("machine.yaml") + ":2:9: machine.mass: expected a real number > 0, got heavy");
}

TEST_F(ConfigTest, MissingRequiredKeyIsLocatedAtItsMap) {
  const auto r = load("", replaced(kMachine, "  mass: 190\n", ""));
  EXPECT_EQ(only_error(r), at("machine.yaml") +
                               ":1:1: machine.mass: missing required key (expected a real "
                               "number > 0)");
}

TEST_F(ConfigTest, OutOfRangeInteger) {
  const auto r = load("controller:\n  horizon: 1\n");
  EXPECT_EQ(
      only_error(r),
      at("controller.yaml") + ":2:12: controller.horizon: expected an integer in [2, 1000], got 1");
}

TEST_F(ConfigTest, IntegerAcceptedWhereRealExpected) {
  const auto r = load("controller:\n  velocity_max: 4\n  cable_force_max_kN: 8\n");
  ASSERT_TRUE(r.ok()) << r.error_text();
  EXPECT_EQ(r.value().controller.velocity_max, 4.0);
  EXPECT_EQ(r.value().controller.cable_force_max_kN, 8.0);
  EXPECT_EQ(r.value().machine.mass, 190.0);  // "mass: 190" in kMachine
}

TEST_F(ConfigTest, RealRejectedWhereIntegerExpected) {
  const auto r = load("controller:\n  horizon: 40.0\n");
  EXPECT_EQ(only_error(r),
            at("controller.yaml") +
                ":2:12: controller.horizon: expected an integer in [2, 1000], got 40.0");
}

TEST_F(ConfigTest, QuotedNumberIsAString) {
  const auto r = load("controller:\n  sample_time: \"0.05\"\n");
  EXPECT_EQ(only_error(r), at("controller.yaml") +
                               ":2:16: controller.sample_time: expected a real number in "
                               "[0.001, 1], got \"0.05\"");
}

TEST_F(ConfigTest, WrongVectorLength) {
  const auto r = load("controller:\n  output_weight: [1, 1, 1, 100, 100]\n");
  EXPECT_EQ(only_error(r), at("controller.yaml") +
                               ":2:18: controller.output_weight: expected a list of 6 real "
                               "numbers >= 0, got a list of 5 elements");
}

TEST_F(ConfigTest, BadVectorElementIsNamedByIndex) {
  const auto r = load("controller:\n  position_min: [-2, x, 1]\n");
  EXPECT_EQ(only_error(r), at("controller.yaml") +
                               ":2:22: controller.position_min[1]: expected a real number, got x");
}

TEST_F(ConfigTest, BadEnumListsTheChoices) {
  const auto r = load("controller:\n  input_reference: equilibrium\n");
  EXPECT_EQ(only_error(r), at("controller.yaml") +
                               ":2:20: controller.input_reference: expected one of "
                               "static_equilibrium, uniform, got equilibrium");
  const auto p = load("controller:\n  prediction: constnat\n");
  EXPECT_EQ(only_error(p), at("controller.yaml") +
                               ":2:15: controller.prediction: expected one of constant, oracle, "
                               "decay, predict, got constnat (did you mean constant?)");
  const auto l = load("daemon:\n  log_level: loud\n");
  EXPECT_EQ(only_error(l), at("controller.yaml") +  // the test writes every snippet there
                               ":2:14: daemon.log_level: expected one of trace, debug, info, "
                               "warning, error, critical, got loud");
}

TEST_F(ConfigTest, BooleanIsTrueOrFalse) {
  const auto r = load("controller:\n  rotational_workspace: yes\n");
  EXPECT_EQ(only_error(r), at("controller.yaml") +
                               ":2:25: controller.rotational_workspace: expected true or false, "
                               "got yes");
}

TEST_F(ConfigTest, YamlSyntaxErrorHasPosition) {
  const auto r = load("controller:\n  horizon: 40\n position_min: [1, 2, 3]\n");
  EXPECT_EQ(only_error(r), at("controller.yaml") + ":3:2: YAML syntax error: end of map not found");
}

TEST_F(ConfigTest, OneDocumentPerFile) {
  const auto r = load("controller:\n  horizon: 40\n---\nplant: {}\n");
  EXPECT_EQ(only_error(r), at("controller.yaml") + ":3:1: expected one YAML document, got more");
}

TEST_F(ConfigTest, StrayFlowIndicatorTerminates) {
  // yaml-cpp 0.7's LoadAll never returns on this input; the loader must.
  const auto r = load(", horizon: 40\n");
  EXPECT_EQ(only_error(r), at("controller.yaml") + ":1:1: expected one YAML document, got more");
}

TEST_F(ConfigTest, MissingIncludeFile) {
  write("machine.yaml", kMachine);
  write("cablecue.yaml", "include: [machine.yaml, can.yaml]\n");
  const auto r = load_configuration(dir_ / "cablecue.yaml");
  EXPECT_EQ(only_error(r), at("cablecue.yaml") + ":1:25: include: " + at("can.yaml") +
                               " cannot be opened: No such file or directory");
}

TEST_F(ConfigTest, MissingEntryFile) {
  const auto r = load_configuration(dir_ / "nothing.yaml");
  EXPECT_EQ(only_error(r),
            at("nothing.yaml") + ": file cannot be opened: No such file or directory");
}

TEST_F(ConfigTest, DuplicateSectionAcrossFiles) {
  write("plant.yaml", "plant:\n  seed: 2\n");
  write("cablecue.yaml",
        "include: [machine.yaml, controller.yaml, plant.yaml]\nplant:\n  seed: 3\n");
  write("machine.yaml", kMachine);
  write("controller.yaml", "");
  const auto r = load_configuration(dir_ / "cablecue.yaml");
  EXPECT_EQ(only_error(r), at("plant.yaml") + ":1:1: plant: duplicate section (first defined at " +
                               at("cablecue.yaml") + ":2:1)");
}

TEST_F(ConfigTest, DuplicateKeyInAMap) {
  const auto r = load("controller:\n  horizon: 40\n  horizon: 50\n");
  EXPECT_EQ(only_error(r),
            at("controller.yaml") +
                ":3:3: controller.horizon: duplicate key (first at line 2, column 3)");
}

TEST_F(ConfigTest, IncludeCycleIsAnError) {
  write("cablecue.yaml", "include: [machine.yaml]\n");
  write("machine.yaml", std::string(kMachine) + "include: cablecue.yaml\n");
  const auto r = load_configuration(dir_ / "cablecue.yaml");
  EXPECT_EQ(only_error(r), at("machine.yaml") + ":25:10: include: " + at("cablecue.yaml") +
                               " includes itself (include cycle)");
}

TEST_F(ConfigTest, UnknownAndMissingSections) {
  write("cablecue.yaml", "contoller:\n  horizon: 40\n");
  const auto r = load_configuration(dir_ / "cablecue.yaml");
  ASSERT_EQ(r.errors().size(), 2u) << r.error_text();
  EXPECT_EQ(r.error_text(), at("cablecue.yaml") + ": machine: missing required section\n" +
                                at("cablecue.yaml") +
                                ":1:1: contoller: unknown section (did you mean controller?)\n");
}

TEST_F(ConfigTest, MinNotBelowMax) {
  const auto r = load(
      "controller:\n  cable_force_min_kN: 9\n  cable_force_max_kN: 9\n  "
      "uniform_input_reference_kN: 9\n");
  EXPECT_EQ(only_error(r), at("controller.yaml") +
                               ":2:23: controller.cable_force_min_kN: expected less than "
                               "controller.cable_force_max_kN (9), got 9");
}

TEST_F(ConfigTest, ControlledStopKeysAreReadAndChecked) {
  const auto ok = load(
      "daemon:\n  supervisor:\n    controlled_stop_timeout_cycles: 40\n  safety:\n"
      "    controlled_stop:\n      enabled: false\n      deceleration: 2\n"
      "      deceleration_max: 4\n      angular_deceleration: 1.5\n");
  ASSERT_TRUE(ok.ok()) << ok.error_text();
  const config::DaemonSettings& d = ok.value().daemon;
  EXPECT_FALSE(d.supervisor.controlled_stop);
  EXPECT_EQ(d.supervisor.controlled_stop_timeout_cycles, 40);
  EXPECT_EQ(d.safety.controlled_stop.deceleration, 2.0);
  EXPECT_EQ(d.safety.controlled_stop.deceleration_max, 4.0);
  EXPECT_EQ(d.safety.controlled_stop.angular_deceleration, 1.5);

  EXPECT_EQ(only_error(load("daemon:\n  safety:\n    controlled_stop:\n      deceleration: 0\n")),
            at("controller.yaml") +
                ":4:21: daemon.safety.controlled_stop.deceleration: expected a real number > 0, "
                "got 0");
  EXPECT_EQ(only_error(load("daemon:\n  safety:\n    controlled_stop:\n      deceleration: 6\n")),
            at("controller.yaml") +
                ":3:5: daemon.safety.controlled_stop.deceleration_max: expected at least 6 "
                "(daemon.safety.controlled_stop.deceleration), got 5 (default)");
}

TEST_F(ConfigTest, TheReferenceSessionKeysAreReadAndChecked) {
  const auto ok = load(
      "daemon:\n  reference:\n    session_sender: 127.0.0.1:47900\n    session_timeout: 0.5\n");
  ASSERT_TRUE(ok.ok()) << ok.error_text();
  EXPECT_EQ(ok.value().daemon.reference.input.session_sender, "127.0.0.1:47900");
  EXPECT_EQ(ok.value().daemon.reference.input.session_timeout, 0.5);
  EXPECT_EQ(only_error(load("daemon:\n  reference:\n    session_timeout: 0.1\n")),
            at("controller.yaml") +
                ":3:22: daemon.reference.session_timeout: expected at least 0.2 "
                "(daemon.reference.stale_timeout), got 0.1");
}

TEST_F(ConfigTest, ControlledStopDecelerationsAboveTheMachineLimitsAreRefused) {
  // Table 1 (kMachine): 100 °/s² angular, 14 m/s² linear.
  EXPECT_EQ(
      only_error(load("daemon:\n  safety:\n    controlled_stop:\n      angular_deceleration: 3\n")),
      at("controller.yaml") +
          ":4:29: daemon.safety.controlled_stop.angular_deceleration: expected at most "
          "1.7453292519943295 (machine.max_angular_acceleration_deg_s2 = 100 °/s² in rad/s²), "
          "got 3");
  EXPECT_EQ(only_error(load("daemon:\n  safety:\n    controlled_stop:\n      deceleration: 2\n"
                            "      deceleration_max: 15\n")),
            at("controller.yaml") +
                ":5:25: daemon.safety.controlled_stop.deceleration_max: expected at most 14 "
                "(machine.max_linear_acceleration), got 15");
  // The limit is the configured machine's, not Table 1's.
  EXPECT_EQ(only_error(load("daemon:\n  safety:\n    controlled_stop:\n      "
                            "angular_deceleration: 1\n",
                            replaced(kMachine, "max_angular_acceleration_deg_s2: 100",
                                     "max_angular_acceleration_deg_s2: 50"))),
            at("controller.yaml") +
                ":4:29: daemon.safety.controlled_stop.angular_deceleration: expected at most "
                "0.8726646259971648 (machine.max_angular_acceleration_deg_s2 = 50 °/s² in rad/s²), "
                "got 1");
}

TEST_F(ConfigTest, BoundOutsideMachineLimitMarksDefaults) {
  // The controller's default 9 kN exceeds a machine limited to 8 kN.
  const auto r = load("controller:\n  horizon: 40\n",
                      replaced(kMachine, "cable_force_max: 14000", "cable_force_max: 8000"));
  EXPECT_EQ(only_error(r), at("controller.yaml") +
                               ":1:1: controller.cable_force_max_kN: expected at most 8 "
                               "(machine.cable_force_max in kN), got 9 (default)");
}

TEST_F(ConfigTest, PositionBoxInsideWorkspace) {
  const auto r = load("controller:\n  position_max: [2, 3, 4]\n");
  EXPECT_EQ(only_error(r), at("controller.yaml") +
                               ":2:17: controller.position_max[1]: expected at most 2.5 "
                               "(machine.workspace_max[1]), got 3");
}

TEST_F(ConfigTest, InfeasibleForceDistribution) {
  const auto r = load(
      "controller:\n  cable_force_min_kN: 1\n  cable_force_max_kN: 2\n"
      "  uniform_input_reference_kN: 1.5\n");
  EXPECT_EQ(only_error(r), at("controller.yaml") +
                               ":2:23: controller.cable_force_min_kN, "
                               "controller.cable_force_max_kN: no static cable-force distribution "
                               "within [1, 2] kN holds the platform at "
                               "controller.neutral_position [0, 0, 2.5] m (load: machine.mass, "
                               "machine.gravity; geometry: machine.cables)");
}

TEST_F(ConfigTest, InertiaMustBePositiveDefinite) {
  const auto r = load("", replaced(kMachine, "[1.33, 2.20, 94.98]]", "[1.33, 2.20, -94.98]]"));
  ASSERT_EQ(r.errors().size(), 1u) << r.error_text();
  EXPECT_EQ(r.errors()[0].key, "machine.inertia");
  EXPECT_EQ(r.errors()[0].where.line, 3);
  EXPECT_EQ(r.errors()[0].where.column, 12);
  EXPECT_TRUE(r.errors()[0].message.starts_with(
      "expected a positive-definite matrix, got principal moments [-"))
      << r.errors()[0].message;
}

TEST_F(ConfigTest, InertiaMustBeSymmetric) {
  const auto r = load("", replaced(kMachine, "[-6.42, 82.49, 2.20]", "[-6.4, 82.49, 2.20]"));
  EXPECT_EQ(only_error(r), at("machine.yaml") +
                               ":3:12: machine.inertia: expected a symmetric matrix, got "
                               "machine.inertia[0][1] = -6.42 but machine.inertia[1][0] = -6.4");
}

TEST_F(ConfigTest, WinchMustHoldTheLargestCableForce) {
  const auto r = load("", replaced(kMachine, "drum_radius: 0.1", "drum_radius: 0.2"));
  EXPECT_EQ(only_error(r), at("machine.yaml") +
                               ":23:76: machine.winch.max_torque: expected at least 280 "
                               "(machine.cable_force_max · drum_radius / gear_ratio, to hold the "
                               "largest force), got 225");
}

TEST_F(ConfigTest, MissingRequiredMapIsReportedOnce) {
  const auto r =
      load("", replaced(kMachine, "  cable: {axial_stiffness: 1e7, damping_ratio: 0.05}\n", ""));
  EXPECT_EQ(only_error(r),
            at("machine.yaml") + ":1:1: machine.cable: missing required key (expected a map)");
}

TEST_F(ConfigTest, WrongCableCount) {
  const auto r = load(
      "", replaced(kMachine,
                   "    - {outlet: [-5.636, -6.517, -0.969], anchor: [-1.4342, -0.3925, 0.7475]}\n",
                   ""));
  EXPECT_EQ(only_error(r), at("machine.yaml") +
                               ":6:5: machine.cables: expected a list of 8 elements, got a list "
                               "of 7 elements");
}

TEST_F(ConfigTest, AllErrorsOfAFileAreCollectedInOrder) {
  const auto r = load("controller:\n  horizon: 0\n  bogus: 1\n  sample_time: -1\n");
  ASSERT_EQ(r.errors().size(), 3u) << r.error_text();
  EXPECT_EQ(r.errors()[0].where.line, 2);
  EXPECT_EQ(r.errors()[1].where.line, 3);
  EXPECT_EQ(r.errors()[2].where.line, 4);
  EXPECT_EQ(r.errors()[1].key, "controller.bogus");
}

TEST_F(ConfigTest, NullValueIsAnErrorAtItsKey) {
  const auto r = load("controller:\n  horizon:\n  sample_time: 0.05\n");
  EXPECT_EQ(only_error(r),
            at("controller.yaml") +
                ":2:3: controller.horizon: expected an integer in [2, 1000], got null");
}

TEST_F(ConfigTest, ShortHorizonWarns) {
  const auto r = load("controller:\n  horizon: 10\n");
  ASSERT_TRUE(r.ok()) << r.error_text();
  ASSERT_EQ(r.value().warnings.size(), 1u);
  EXPECT_EQ(r.value().warnings[0].key, "controller.horizon");
  EXPECT_TRUE(format_diagnostic(r.value().warnings[0])
                  .starts_with(at("controller.yaml") + ":2:12: warning: controller.horizon: "
                                                       "horizon · sample_time = 0.5 s"));
}

void expect_machine_equal(const MachineParameters& a, const MachineParameters& b) {
  EXPECT_EQ(a.mass, b.mass);
  EXPECT_TRUE(a.inertia == b.inertia);
  EXPECT_TRUE(a.gravity == b.gravity);
  EXPECT_TRUE(a.outlets == b.outlets);
  EXPECT_TRUE(a.anchors == b.anchors);
  EXPECT_EQ(a.cable_force_min, b.cable_force_min);
  EXPECT_EQ(a.cable_force_max, b.cable_force_max);
  EXPECT_TRUE(a.workspace_min == b.workspace_min);
  EXPECT_TRUE(a.workspace_max == b.workspace_max);
  EXPECT_EQ(a.max_linear_velocity, b.max_linear_velocity);
  EXPECT_EQ(a.max_angular_velocity_deg_s, b.max_angular_velocity_deg_s);
  EXPECT_EQ(a.max_linear_acceleration, b.max_linear_acceleration);
  EXPECT_EQ(a.max_angular_acceleration_deg_s2, b.max_angular_acceleration_deg_s2);
  EXPECT_TRUE(a.max_attitude_deg == b.max_attitude_deg);
  EXPECT_EQ(a.winch.drum_radius, b.winch.drum_radius);
  EXPECT_EQ(a.winch.gear_ratio, b.winch.gear_ratio);
  EXPECT_EQ(a.winch.rated_torque, b.winch.rated_torque);
  EXPECT_EQ(a.winch.max_torque, b.winch.max_torque);
  EXPECT_EQ(a.winch.motor_inertia, b.winch.motor_inertia);
  EXPECT_EQ(a.winch.drum_inertia, b.winch.drum_inertia);
  EXPECT_EQ(a.winch.viscous_friction, b.winch.viscous_friction);
  EXPECT_EQ(a.winch.coulomb_friction, b.winch.coulomb_friction);
  EXPECT_EQ(a.winch.encoder_counts_per_rev, b.winch.encoder_counts_per_rev);
  EXPECT_EQ(a.cable.axial_stiffness, b.cable.axial_stiffness);
  EXPECT_EQ(a.cable.damping_ratio, b.cable.damping_ratio);
}

void expect_controller_equal(const control::ControllerSettings& a,
                             const control::ControllerSettings& b) {
  EXPECT_EQ(a.sample_time, b.sample_time);
  EXPECT_EQ(a.horizon, b.horizon);
  EXPECT_TRUE(a.weights == b.weights);
  EXPECT_TRUE(a.position_min == b.position_min);
  EXPECT_TRUE(a.position_max == b.position_max);
  EXPECT_EQ(a.velocity_max, b.velocity_max);
  EXPECT_EQ(a.angular_velocity_max_deg_s, b.angular_velocity_max_deg_s);
  EXPECT_EQ(a.terminal_velocity_max, b.terminal_velocity_max);
  EXPECT_EQ(a.terminal_angular_velocity_max, b.terminal_angular_velocity_max);
  EXPECT_EQ(a.cable_force_min_kN, b.cable_force_min_kN);
  EXPECT_EQ(a.cable_force_max_kN, b.cable_force_max_kN);
  EXPECT_EQ(a.rotational_workspace, b.rotational_workspace);
  EXPECT_TRUE(a.attitude_max_deg == b.attitude_max_deg);
  EXPECT_EQ(a.input_reference, b.input_reference);
  EXPECT_EQ(a.uniform_input_reference_kN, b.uniform_input_reference_kN);
  EXPECT_TRUE(a.neutral_position == b.neutral_position);
  EXPECT_EQ(a.prediction, b.prediction);
  EXPECT_EQ(a.qp.max_iterations, b.qp.max_iterations);
  EXPECT_EQ(a.qp.tol_stationarity, b.qp.tol_stationarity);
  EXPECT_EQ(a.qp.tol_equality, b.qp.tol_equality);
  EXPECT_EQ(a.qp.tol_inequality, b.qp.tol_inequality);
  EXPECT_EQ(a.qp.tol_complementarity, b.qp.tol_complementarity);
  EXPECT_EQ(a.qp.initial_barrier, b.qp.initial_barrier);
  EXPECT_EQ(a.qp.step_fraction, b.qp.step_fraction);
  EXPECT_EQ(a.qp.initial_slack_min, b.qp.initial_slack_min);
  EXPECT_EQ(a.qp.pivot_tolerance, b.qp.pivot_tolerance);
  EXPECT_EQ(a.qp.infeasibility_min_multiplier, b.qp.infeasibility_min_multiplier);
  EXPECT_EQ(a.qp.tol_infeasibility, b.qp.tol_infeasibility);
  EXPECT_EQ(a.qp.tol_infeasibility_gap, b.qp.tol_infeasibility_gap);
}

void expect_plant_equal(const plant::PlantSettings& a, const plant::PlantSettings& b) {
  EXPECT_EQ(a.relative_tolerance, b.relative_tolerance);
  EXPECT_EQ(a.absolute_tolerance, b.absolute_tolerance);
  EXPECT_EQ(a.drives_relative_tolerance, b.drives_relative_tolerance);
  EXPECT_EQ(a.drives_absolute_tolerance, b.drives_absolute_tolerance);
  EXPECT_EQ(a.force_noise_std, b.force_noise_std);
  EXPECT_EQ(a.force_bias_max, b.force_bias_max);
  EXPECT_EQ(a.quantize_encoders, b.quantize_encoders);
  EXPECT_EQ(a.quantize_torque, b.quantize_torque);
  EXPECT_EQ(a.seed, b.seed);
}

void expect_estimator_equal(const estimator::EstimatorSettings& a,
                            const estimator::EstimatorSettings& b) {
  EXPECT_EQ(a.sample_time, b.sample_time);
  EXPECT_EQ(a.max_iterations, b.max_iterations);
  EXPECT_EQ(a.cold_start_iterations, b.cold_start_iterations);
  EXPECT_EQ(a.step_tolerance, b.step_tolerance);
  EXPECT_EQ(a.initial_damping, b.initial_damping);
  EXPECT_EQ(a.compensate_cable_stretch, b.compensate_cable_stretch);
  EXPECT_EQ(a.compensate_stretch_rate, b.compensate_stretch_rate);
  EXPECT_EQ(a.force_min, b.force_min);
  EXPECT_EQ(a.force_max, b.force_max);
  EXPECT_EQ(a.residual_rms_max, b.residual_rms_max);
  EXPECT_EQ(a.normalized_residual_max, b.normalized_residual_max);
  EXPECT_EQ(a.position_rate_mismatch_max, b.position_rate_mismatch_max);
  EXPECT_EQ(a.position_rate_mismatch_std, b.position_rate_mismatch_std);
  EXPECT_EQ(a.rate_residual_rms_max, b.rate_residual_rms_max);
  EXPECT_EQ(a.isolate_faulty_cable, b.isolate_faulty_cable);
  EXPECT_EQ(a.filter, b.filter);
  EXPECT_EQ(a.enable_imu, b.enable_imu);
  EXPECT_EQ(a.length_noise_std, b.length_noise_std);
  EXPECT_EQ(a.length_rate_noise_std, b.length_rate_noise_std);
  EXPECT_EQ(a.force_noise_std, b.force_noise_std);
  EXPECT_EQ(a.force_bias_std, b.force_bias_std);
  EXPECT_EQ(a.force_bias_random_walk, b.force_bias_random_walk);
  EXPECT_EQ(a.missing_force_std, b.missing_force_std);
  EXPECT_EQ(a.acceleration_noise_std, b.acceleration_noise_std);
  EXPECT_EQ(a.angular_acceleration_noise_std, b.angular_acceleration_noise_std);
  EXPECT_EQ(a.gyro_noise_std, b.gyro_noise_std);
  EXPECT_EQ(a.accelerometer_noise_std, b.accelerometer_noise_std);
  EXPECT_EQ(a.innovation_gate, b.innovation_gate);
}

void expect_pdo_equal(const drivers::PdoLayout& a, const drivers::PdoLayout& b) {
  EXPECT_EQ(a.cob_id_base, b.cob_id_base);
  EXPECT_EQ(a.per_node, b.per_node);
  ASSERT_EQ(a.fields.size(), b.fields.size());
  for (std::size_t i = 0; i < a.fields.size(); ++i) {
    const drivers::PdoField& f = a.fields[i];
    const drivers::PdoField& g = b.fields[i];
    EXPECT_EQ(std::tie(f.signal, f.index, f.subindex, f.size_bytes, f.is_signed, f.scale),
              std::tie(g.signal, g.index, g.subindex, g.size_bytes, g.is_signed, g.scale))
        << "field " << i << " of the PDO at " << a.cob_id_base;
  }
}

void expect_can_equal(const drivers::CanSettings& a, const drivers::CanSettings& b) {
  EXPECT_EQ(a.identity.vendor_id, b.identity.vendor_id);
  EXPECT_EQ(a.identity.product_code, b.identity.product_code);
  EXPECT_EQ(a.identity.revision, b.identity.revision);
  EXPECT_EQ(a.backend, b.backend);
  EXPECT_EQ(a.interface, b.interface);
  EXPECT_EQ(a.unix_link_path, b.unix_link_path);
  EXPECT_EQ(a.bitrate, b.bitrate);
  EXPECT_EQ(a.node_ids, b.node_ids);
  EXPECT_EQ(a.master_node_id, b.master_node_id);
  EXPECT_EQ(std::tie(a.nmt_cob_id, a.sync_cob_id, a.emcy_cob_id_base, a.heartbeat_cob_id_base,
                     a.sdo_request_cob_id_base, a.sdo_response_cob_id_base),
            std::tie(b.nmt_cob_id, b.sync_cob_id, b.emcy_cob_id_base, b.heartbeat_cob_id_base,
                     b.sdo_request_cob_id_base, b.sdo_response_cob_id_base));
  expect_pdo_equal(a.tpdo1, b.tpdo1);
  expect_pdo_equal(a.tpdo2, b.tpdo2);
  expect_pdo_equal(a.rpdo1, b.rpdo1);
  EXPECT_EQ(a.imu.enabled, b.imu.enabled);
  expect_pdo_equal(a.imu.accel, b.imu.accel);
  expect_pdo_equal(a.imu.gyro, b.imu.gyro);
  EXPECT_EQ(a.imu.accel_range, b.imu.accel_range);
  EXPECT_EQ(a.imu.gyro_range, b.imu.gyro_range);
  EXPECT_EQ(a.operation_mode, b.operation_mode);
  EXPECT_EQ(std::tie(a.heartbeat_producer_ms, a.heartbeat_consumer_ms, a.drive_rpdo_timeout_ms),
            std::tie(b.heartbeat_producer_ms, b.heartbeat_consumer_ms, b.drive_rpdo_timeout_ms));
  EXPECT_EQ(std::tie(a.sdo_timeout_ms, a.sdo_retries, a.boot_timeout_ms, a.reset_nodes_on_start),
            std::tie(b.sdo_timeout_ms, b.sdo_retries, b.boot_timeout_ms, b.reset_nodes_on_start));
  EXPECT_EQ(std::tie(a.tpdo_window_us, a.missing_pdo_fault_count, a.send_failures_down),
            std::tie(b.tpdo_window_us, b.missing_pdo_fault_count, b.send_failures_down));
  EXPECT_EQ(a.torque_limit_permille, b.torque_limit_permille);
}

void expect_daemon_equal(const config::DaemonSettings& a, const config::DaemonSettings& b) {
  EXPECT_EQ(std::tie(a.realtime.priority, a.realtime.cpu, a.realtime.allow_non_realtime,
                     a.realtime.lock_memory, a.realtime.stack_prefault_kib),
            std::tie(b.realtime.priority, b.realtime.cpu, b.realtime.allow_non_realtime,
                     b.realtime.lock_memory, b.realtime.stack_prefault_kib));
  EXPECT_EQ(a.supervisor.enable_timeout_cycles, b.supervisor.enable_timeout_cycles);
  EXPECT_EQ(a.supervisor.stop_timeout_cycles, b.supervisor.stop_timeout_cycles);
  const config::SafetySettings& s = a.safety;
  const config::SafetySettings& t = b.safety;
  EXPECT_EQ(
      std::tie(s.qp_failure_cycles, s.overrun_cycles, s.rest_velocity, s.rest_angular_velocity,
               s.workspace_margin, s.force_margin, s.park_tolerance),
      std::tie(t.qp_failure_cycles, t.overrun_cycles, t.rest_velocity, t.rest_angular_velocity,
               t.workspace_margin, t.force_margin, t.park_tolerance));
  EXPECT_TRUE(s.park_position == t.park_position);
  EXPECT_EQ(std::tie(a.supervisor.controlled_stop, a.supervisor.controlled_stop_timeout_cycles),
            std::tie(b.supervisor.controlled_stop, b.supervisor.controlled_stop_timeout_cycles));
  EXPECT_EQ(std::tie(s.controlled_stop.deceleration, s.controlled_stop.deceleration_max,
                     s.controlled_stop.angular_deceleration),
            std::tie(t.controlled_stop.deceleration, t.controlled_stop.deceleration_max,
                     t.controlled_stop.angular_deceleration));
  EXPECT_TRUE(a.calibration_position == b.calibration_position);
  EXPECT_EQ(a.enable_at_start, b.enable_at_start);
  EXPECT_EQ(
      std::tie(a.calibration.encoder, a.calibration.home_at_start, a.calibration.force_tolerance,
               a.calibration.moment_tolerance, a.calibration.residual_max, a.state_directory),
      std::tie(b.calibration.encoder, b.calibration.home_at_start, b.calibration.force_tolerance,
               b.calibration.moment_tolerance, b.calibration.residual_max, b.state_directory));

  const config::ReferenceSettings& r = a.reference;
  const config::ReferenceSettings& q = b.reference;
  EXPECT_EQ(r.source, q.source);
  EXPECT_EQ(std::tie(r.input.address, r.input.port, r.input.allowed_senders, r.input.rate_limit_hz,
                     r.input.rate_burst, r.input.sample_time, r.input.stale_timeout,
                     r.input.sequence_forget_after, r.input.receive_buffer_bytes),
            std::tie(q.input.address, q.input.port, q.input.allowed_senders, q.input.rate_limit_hz,
                     q.input.rate_burst, q.input.sample_time, q.input.stale_timeout,
                     q.input.sequence_forget_after, q.input.receive_buffer_bytes));
  EXPECT_EQ(std::tie(r.input.bounds.specific_force_max, r.input.bounds.angular_velocity_max,
                     r.input.bounds.sample_spacing_min, r.input.bounds.sample_spacing_max),
            std::tie(q.input.bounds.specific_force_max, q.input.bounds.angular_velocity_max,
                     q.input.bounds.sample_spacing_min, q.input.bounds.sample_spacing_max));
  EXPECT_EQ(std::tie(r.fade_time, r.playback_file, r.playback_loop),
            std::tie(q.fade_time, q.playback_file, q.playback_loop));
  const config::ReferenceAuthentication& ra = r.input.authentication;
  const config::ReferenceAuthentication& qa = q.input.authentication;
  EXPECT_EQ(std::tie(ra.enabled, ra.key_id, ra.key, ra.time_window_s, r.authentication_key_file),
            std::tie(qa.enabled, qa.key_id, qa.key, qa.time_window_s, q.authentication_key_file));

  const config::TelemetrySettings& m = a.telemetry;
  const config::TelemetrySettings& n = b.telemetry;
  EXPECT_EQ(std::tie(m.ring_capacity, m.log_enabled, m.directory, m.file_prefix, m.format,
                     m.max_file_bytes, m.max_files, m.flush_interval_s, m.poll_interval_s),
            std::tie(n.ring_capacity, n.log_enabled, n.directory, n.file_prefix, n.format,
                     n.max_file_bytes, n.max_files, n.flush_interval_s, n.poll_interval_s));
  EXPECT_EQ(std::tie(m.stream_enabled, m.stream_address, m.stream_port, m.stream_every),
            std::tie(n.stream_enabled, n.stream_address, n.stream_port, n.stream_every));

  const config::CommandServerSettings& c = a.command;
  const config::CommandServerSettings& d = b.command;
  EXPECT_EQ(std::tie(c.socket_path, c.socket_mode, c.socket_group, c.max_request_bytes,
                     c.max_clients, c.client_idle_timeout_s),
            std::tie(d.socket_path, d.socket_mode, d.socket_group, d.max_request_bytes,
                     d.max_clients, d.client_idle_timeout_s));
  EXPECT_EQ(std::tie(c.policy.allow_root, c.policy.allowed_uids, c.policy.allowed_gids),
            std::tie(d.policy.allow_root, d.policy.allowed_uids, d.policy.allowed_gids));
}

TEST(ShippedConfig, ValidatesAndEqualsBuiltInDefaults) {
  const auto r = load_configuration(source_tree_config_path());
  ASSERT_TRUE(r.ok()) << r.error_text();
  const Configuration& cfg = r.value();
  EXPECT_TRUE(cfg.warnings.empty()) << format_errors(cfg.warnings);
  EXPECT_EQ(cfg.files.size(), 7u);
  expect_machine_equal(cfg.machine, default_machine());
  expect_controller_equal(cfg.controller, control::ControllerSettings{});
  expect_plant_equal(cfg.plant, plant::PlantSettings{});
  expect_estimator_equal(cfg.estimator, estimator::EstimatorSettings{});
  expect_can_equal(cfg.can, drivers::CanSettings{});
  expect_daemon_equal(cfg.daemon, config::DaemonSettings{});
  // The start-up pose defaults to the model's neutral state.
  EXPECT_TRUE(config::DaemonSettings{}.calibration_position ==
              neutral_state().segment<3>(idx::kPosition));
  for (std::string_view section : {"estimator", "can", "daemon"}) {
    EXPECT_NE(cfg.keys.location(section).line, 0) << section << " is not in the shipped files";
  }
  // The files state every value: nothing came from a built-in default.
  for (const auto& [path, record] : cfg.keys.records()) {
    EXPECT_TRUE(record.from_file) << path << " is not in the shipped files";
  }
}

TEST_F(ConfigTest, LiveReloadAcceptsWeightsAndRejectsOtherChanges) {
  const auto running = load("controller:\n  horizon: 40\n");
  ASSERT_TRUE(running.ok()) << running.error_text();

  write("controller.yaml", "controller:\n  horizon: 40\n  output_weight: [2, 2, 2, 50, 50, 50]\n");
  const auto live = load_live_settings(dir_ / "cablecue.yaml", running.value());
  ASSERT_TRUE(live.ok()) << live.error_text();
  EXPECT_EQ(live.value().weights.output(3), 50.0);
  control::ControllerSettings applied = running.value().controller;
  apply_live_settings(live.value(), applied);
  EXPECT_EQ(applied.weights.output(0), 2.0);

  // An explicit value equal to the running default is no change.
  write("controller.yaml", "controller:\n  horizon: 40\n  sample_time: 0.050\n");
  EXPECT_TRUE(load_live_settings(dir_ / "cablecue.yaml", running.value()).ok());

  write("controller.yaml",
        "controller:\n  horizon: 60\n  input_weight: [1, 1, 1, 1, 1, 1, 1, 1]\n");
  const auto rejected = load_live_settings(dir_ / "cablecue.yaml", running.value());
  ASSERT_EQ(rejected.errors().size(), 1u) << rejected.error_text();
  EXPECT_EQ(format_diagnostic(rejected.errors()[0]),
            at("controller.yaml") +
                ":2:12: controller.horizon: cannot change while running (restart to apply): "
                "running 40, file 60");

  write("controller.yaml", "controller:\n  horizon: 1\n");
  EXPECT_EQ(load_live_settings(dir_ / "cablecue.yaml", running.value()).errors().size(), 1u);
}

TEST(ConfigPath, DefaultRule) {
  const fs::path src = "/home/dev/cablecue";
  const fs::path installed(kInstalledConfigPath);
  const fs::path in_tree = src / "config" / "cablecue.yaml";
  // A program in the build tree uses the source tree's file even if one is installed.
  EXPECT_EQ(choose_default_config_path(src / "build/bin/cablecued", src, true, true), in_tree);
  // An installed program uses /etc/cablecue when it exists, else falls back to the source tree.
  EXPECT_EQ(choose_default_config_path("/usr/bin/cablecued", src, true, true), installed);
  EXPECT_EQ(choose_default_config_path("/usr/bin/cablecued", src, false, true), in_tree);
  EXPECT_EQ(choose_default_config_path("/usr/bin/cablecued", src, false, false), installed);
  // A sibling directory whose name starts like the source dir is not inside it.
  EXPECT_EQ(choose_default_config_path("/home/dev/cablecue2/bin/x", src, true, true), installed);
  EXPECT_EQ(resolve_config_path("my.yaml"), fs::path("my.yaml"));
  // This process: a build inside the source tree uses the source tree's file.
  const fs::path exe = fs::read_symlink("/proc/self/exe");
  const fs::path source_dir =
      fs::weakly_canonical(source_tree_config_path()).parent_path().parent_path();
  const auto rel = exe.lexically_relative(source_dir);
  if (!rel.empty() && *rel.begin() != "..") {
    EXPECT_EQ(resolve_config_path(""), source_tree_config_path());
  } else {
    const fs::path chosen = resolve_config_path("");
    EXPECT_TRUE(chosen == source_tree_config_path() || chosen == installed) << chosen;
  }
}

TEST(ReaderLayer, ArraysHexAndKeyRecords) {
  Diagnostics diagnostics;
  KeyIndex keys;
  ReadContext context{diagnostics, keys};
  const YAML::Node root = YAML::Load("ids: [1, 0x7F, 3]\nbad: [1, 200]\nname: can0\n");
  std::array<int, 3> ids{};
  std::array<std::uint8_t, 2> bad{7, 7};
  std::string name;
  double period = 0.05;
  {
    MapReader r(ValueNode(root, "can", "t.yaml", YAML::Mark(), context));
    EXPECT_TRUE(r.required("ids", ids, IntRange{1, 127}));
    EXPECT_FALSE(r.optional("bad", bad, IntRange{1, 127}));
    EXPECT_TRUE(r.optional("name", name));
    EXPECT_TRUE(r.optional("period", period, RealRange::positive()));
  }
  EXPECT_EQ(ids, (std::array<int, 3>{1, 127, 3}));
  EXPECT_EQ(bad, (std::array<std::uint8_t, 2>{7, 7}));  // unchanged on error
  EXPECT_EQ(name, "can0");
  ASSERT_EQ(diagnostics.errors().size(), 1u);
  EXPECT_EQ(format_diagnostic(diagnostics.errors()[0]),
            "t.yaml:2:10: can.bad[1]: expected an integer in [1, 127], got 200");
  const KeyRecord* ids_record = keys.find("can.ids");
  ASSERT_NE(ids_record, nullptr);
  EXPECT_EQ(ids_record->value, "[1, 127, 3]");
  EXPECT_TRUE(ids_record->from_file);
  const KeyRecord* period_record = keys.find("can.period");
  ASSERT_NE(period_record, nullptr);
  EXPECT_FALSE(period_record->from_file);
  EXPECT_EQ(period_record->value, "0.05");
}

TEST(ScalarSyntax, NumbersAndBooleans) {
  EXPECT_EQ(parse_real("1e-10"), 1e-10);
  EXPECT_EQ(parse_real("+.5"), 0.5);
  EXPECT_FALSE(parse_real(".inf"));
  EXPECT_FALSE(parse_real("nan"));
  EXPECT_FALSE(parse_real("1e999"));
  EXPECT_FALSE(parse_real("0x10"));
  EXPECT_FALSE(parse_real(""));
  const auto hex = parse_integer("0x1F");
  ASSERT_TRUE(hex);
  EXPECT_EQ(hex->magnitude, 31u);
  const auto neg = parse_integer("-9223372036854775808");
  ASSERT_TRUE(neg);
  EXPECT_EQ(to_int64(*neg), std::numeric_limits<std::int64_t>::min());
  EXPECT_FALSE(parse_integer("1.0"));
  EXPECT_FALSE(parse_integer("1e3"));
  EXPECT_FALSE(parse_integer("--1"));
  EXPECT_FALSE(parse_integer("18446744073709551616"));  // 2^64
  EXPECT_TRUE(IntRange{}.clamped_to<std::uint8_t>().contains({false, 255}));
  EXPECT_FALSE(IntRange{}.clamped_to<std::uint8_t>().contains({false, 256}));
  EXPECT_FALSE(IntRange{}.clamped_to<std::uint8_t>().contains({true, 1}));
  EXPECT_TRUE(IntRange{}.clamped_to<std::int8_t>().contains({true, 128}));
  EXPECT_FALSE(IntRange{}.clamped_to<std::int8_t>().contains({true, 129}));
  EXPECT_EQ(parse_bool("True"), true);
  EXPECT_FALSE(parse_bool("yes"));
}

}  // namespace
}  // namespace cablecue::config
