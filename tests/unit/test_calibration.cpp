// The encoder calibration kept between runs: the store (atomic file, machine hash, validation),
// homing, enable only with a trusted calibration, the plausibility check before an enable, and a
// restart after park. The cycle runs as in test_control_cycle.cpp: cablecue-sim's emulated drives
// with their CVODES plant on a fake CAN network with a simulated clock, the shipped
// configuration. A "restart" builds the daemon's side anew (master, drives boundary, estimator,
// controller, cycle) over the same emulated drives and plant, as a restarted cablecued meets the
// machine it left.
#include <gtest/gtest.h>

#include <sys/stat.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>

#include "../support/cycle_bench.hpp"
#include "cablecue/config/configuration.hpp"
#include "cablecue/daemon/calibration_store.hpp"
#include "cablecue/daemon/control_cycle.hpp"
#include "cablecue/emulation/fake_can_bus.hpp"
#include "cablecue/model/machine.hpp"
#include "drive_simulator.hpp"

namespace cablecue::daemon {
namespace {

namespace fs = std::filesystem;
constexpr std::int64_t kPeriodNs = 50'000'000;

fs::path fresh_directory(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() /
                       ("cablecue-test-calibration-" + std::to_string(getpid()) + "-" + name);
  fs::remove_all(dir);
  return dir;
}

struct Rig : testing::BenchConfiguration, testing::SimulatedMachine {
  fs::path state_directory;
  std::unique_ptr<testing::DaemonSide> d;  ///< what a restart builds anew
  std::int64_t release = 0;
  // Events seen (the daemon's monitor thread's part).
  std::vector<std::pair<std::uint64_t, CycleEvent>> acks;
  std::vector<CycleEvent> transitions;
  std::vector<CalibrationSource> calibrations;
  int stored = 0;

  explicit Rig(const std::string& name)
      : SimulatedMachine(cfg, sim::SimulatorOptions{}), state_directory(fresh_directory(name)) {}
  ~Rig() { fs::remove_all(state_directory); }

  /// Starts (or restarts) the daemon's side; `home_at_start` as the configuration key, `stored`
  /// a calibration handed in at start-up as cablecued does with a usable file.
  bool start(bool home_at_start, const StoredCalibration* stored_calibration = nullptr) {
    d.reset();
    acks.clear();
    transitions.clear();
    config::DaemonSettings settings = cfg.daemon;
    settings.calibration.home_at_start = home_at_start;
    d = std::make_unique<testing::DaemonSide>(bus, cfg, settings);
    release = network.now_ns() + kPeriodNs;
    return stored_calibration == nullptr || d->cycle->adopt_calibration(*stored_calibration);
  }

  ControlCycle& cycle() { return *d->cycle; }
  DaemonState state() { return d->cycle->supervisor().state(); }

  void drain() {
    CycleEvent ev;
    while (d->cycle->next_event(ev)) {
      if (ev.kind == CycleEvent::Kind::kAcknowledge) acks.emplace_back(ev.id, ev);
      if (ev.kind == CycleEvent::Kind::kTransition) transitions.push_back(ev);
      if (ev.kind == CycleEvent::Kind::kCalibrated)
        calibrations.push_back(static_cast<CalibrationSource>(ev.code));
      if (ev.kind == CycleEvent::Kind::kStoreCalibration) {
        std::string error;
        EXPECT_TRUE(store_calibration(state_directory, d->cycle->calibration_to_store(), error))
            << error;
        ++stored;
      }
    }
  }
  void step() {
    if (network.now_ns() < release) network.advance_to(release);
    (void)d->cycle->run(release, network.now_ns());
    release = d->cycle->next_release(release, network.now_ns(), kPeriodNs);
    drain();
  }
  void steps(int n) {
    for (int i = 0; i < n; ++i) step();
  }
  bool run_until(DaemonState s, int max_cycles) {
    for (int i = 0; i < max_cycles && state() != s; ++i) step();
    return state() == s;
  }
  void post(OperatorCommand command, std::uint64_t id) {
    CycleRequest r;
    r.kind = CycleRequest::Kind::kOperator;
    r.command = command;
    r.id = id;
    ASSERT_TRUE(d->cycle->post(r));
  }
  /// The acknowledgement of request `id` (received false when none came).
  CycleEvent ack(std::uint64_t id) const {
    for (const auto& [i, ev] : acks)
      if (i == id) return ev;
    CycleEvent none;
    none.kind = CycleEvent::Kind::kTransition;
    return none;
  }
  bool accepted(std::uint64_t id) const {
    const CycleEvent a = ack(id);
    return a.kind == CycleEvent::Kind::kAcknowledge && a.accepted;
  }
  /// |believed − true| of the platform position, m.
  double position_error() {
    const CycleStatus& s = d->cycle->status();
    return (s.estimated_state.head<3>() - sim->plant().platform_state().head<3>()).norm();
  }
  bool any_drive_enabled() const {
    for (std::size_t i = 0; i < d->master->drives(); ++i)
      if (d->master->feedback(i).state == drivers::cia402::State::kOperationEnabled) return true;
    return false;
  }
  /// Enables (homed at start), parks, and checks that the calibration was stored at the park pose.
  void park() {
    ASSERT_TRUE(start(true));
    ASSERT_TRUE(run_until(DaemonState::kDisabled, 100));
    post(OperatorCommand::kEnable, 1);
    ASSERT_TRUE(run_until(DaemonState::kHolding, 100)) << to_string(state());
    post(OperatorCommand::kPark, 2);
    ASSERT_TRUE(run_until(DaemonState::kParking, 5));
    ASSERT_TRUE(run_until(DaemonState::kDisabled, 600)) << to_string(state());
    steps(10);  // the brakes close
    ASSERT_EQ(stored, 1) << "a disable at rest stores the calibration";
    ASSERT_NEAR(sim->plant().platform_state()(2), cfg.daemon.safety.park_position(2),
                cfg.daemon.safety.park_tolerance);
  }
};

// --- the store -----------------------------------------------------------------------------

StoredCalibration sample(const MachineParameters& machine) {
  const RobotModel model(machine);
  StoredCalibration c;
  Input angles;
  for (int i = 0; i < kCables; ++i) angles(i) = 100.0 + 0.1 * i;
  Input signs = Input::Ones();
  signs(3) = -1.0;
  c.calibration = calibration_at_pose(model, neutral_state(Vector3(0.1, -0.2, 1.2)), angles, signs);
  c.tensions = Input::LinSpaced(4000.0, 6000.0);
  c.pose = neutral_state(Vector3(0.1, -0.2, 1.2));
  c.machine_hash = machine_hash(machine);
  return c;
}

TEST(CalibrationStore, RoundTripsExactlyAndLeavesNoTemporaryFile) {
  const MachineParameters machine = default_machine();
  const fs::path dir = fresh_directory("store") / "nested";  // created when missing
  const StoredCalibration c = sample(machine);
  std::string error;
  ASSERT_TRUE(store_calibration(dir, c, error)) << error;
  const CalibrationLoadResult r = load_calibration(dir, machine);
  ASSERT_EQ(r.status, CalibrationLoadStatus::kOk) << r.message;
  EXPECT_EQ(r.value.calibration.length_offset, c.calibration.length_offset);
  EXPECT_EQ(r.value.calibration.angle_offset, c.calibration.angle_offset);
  EXPECT_EQ(r.value.calibration.winding_sign, c.calibration.winding_sign);
  EXPECT_EQ(r.value.tensions, c.tensions);
  EXPECT_EQ(r.value.pose, c.pose);
  EXPECT_EQ(r.value.machine_hash, c.machine_hash);
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(dir)) names.push_back(e.path().filename());
  EXPECT_EQ(names, std::vector<std::string>{kCalibrationFileName});
  struct stat st {};
  ASSERT_EQ(::stat(calibration_file(dir).c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0007, 0u) << "not world-accessible";
  // A second store replaces the first.
  StoredCalibration moved = c;
  moved.pose = neutral_state(Vector3(0.0, 0.0, 2.5));
  ASSERT_TRUE(store_calibration(dir, moved, error)) << error;
  EXPECT_EQ(load_calibration(dir, machine).value.pose, moved.pose);
  fs::remove_all(dir.parent_path());
}

TEST(CalibrationStore, AFileOfAnotherMachineIsNotUsed) {
  const MachineParameters machine = default_machine();
  const fs::path dir = fresh_directory("hash");
  std::string error;
  ASSERT_TRUE(store_calibration(dir, sample(machine), error)) << error;
  MachineParameters other = machine;
  other.winch.drum_radius *= 1.001;
  EXPECT_NE(machine_hash(other), machine_hash(machine));
  const CalibrationLoadResult r = load_calibration(dir, other);
  EXPECT_EQ(r.status, CalibrationLoadStatus::kOtherMachine);
  EXPECT_NE(r.message.find("machine hash"), std::string::npos) << r.message;
  other = machine;
  other.outlets(2, 5) += 1e-6;
  EXPECT_EQ(load_calibration(dir, other).status, CalibrationLoadStatus::kOtherMachine);
  EXPECT_EQ(load_calibration(dir, machine).status, CalibrationLoadStatus::kOk);
  // The cycle refuses it too (a file read elsewhere, handed in unchecked).
  Rig rig("hash-cycle");
  StoredCalibration foreign = sample(machine);
  foreign.machine_hash ^= 1u;
  EXPECT_FALSE(rig.start(false, &foreign));
  EXPECT_EQ(rig.cycle().calibration_source(), CalibrationSource::kNone);
  fs::remove_all(dir);
}

TEST(CalibrationStore, MissingUnreadableOrMalformedFilesAreNotUsedAndSayWhy) {
  const MachineParameters machine = default_machine();
  const std::uint64_t hash = machine_hash(machine);
  const fs::path dir = fresh_directory("malformed");
  EXPECT_EQ(load_calibration(dir, machine).status, CalibrationLoadStatus::kMissing);
  fs::create_directories(calibration_file(dir));  // a directory where the file should be
  EXPECT_EQ(load_calibration(dir, machine).status, CalibrationLoadStatus::kUnreadable);
  fs::remove_all(dir);

  const std::string good = calibration_json(sample(machine));
  ASSERT_EQ(parse_calibration(good, hash).status, CalibrationLoadStatus::kOk);
  const auto with = [&](const std::string& from, const std::string& to) {
    std::string t = good;
    const std::size_t at = t.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    return at == std::string::npos ? t : t.replace(at, from.size(), to);
  };
  const auto expect_malformed = [&](const std::string& text, const std::string& says) {
    const CalibrationLoadResult r = parse_calibration(text, hash);
    EXPECT_EQ(r.status, CalibrationLoadStatus::kMalformed) << text;
    EXPECT_NE(r.message.find(says), std::string::npos) << r.message;
  };
  expect_malformed(good.substr(0, good.size() / 2), "not JSON");
  expect_malformed("[1, 2]", "expected a JSON object");
  expect_malformed(with("\"version\": 1", "\"version\": 2"), "version");
  expect_malformed(with("\"version\": 1", "\"version\": 1, \"extra\": 0"), "unknown key 'extra'");
  expect_malformed(with("\"pose\"", "\"posture\""), "unknown key 'posture'");
  expect_malformed(with("\"winding_sign\": [\n    1.0", "\"winding_sign\": [\n    0.5"),
                   "winding_sign");
  expect_malformed(with("\"tension_N\": [\n    4000.0", "\"tension_N\": [\n    -4000.0"),
                   "tension_N");
  expect_malformed(with("\"tension_N\": [\n    4000.0", "\"tension_N\": [\n    null"),
                   "'tension_N'[0]: expected a finite number");
  expect_malformed(with("\"tension_N\": [\n    4000.0,", "\"tension_N\": ["),
                   "expected an array of 8 numbers, got an array of 7");
  expect_malformed(with("\"machine_hash\": \"", "\"machine_hash\": \"x"), "machine_hash");
  // The quaternion of the pose must be a unit one.
  StoredCalibration c = sample(machine);
  c.pose(idx::kQuaternion) = 0.9;
  expect_malformed(calibration_json(c), "unit quaternion");
}

// Only multi-turn absolute encoders keep their counts over a power cycle: with incremental ones
// a valid file of this machine is still not used at start (a homing is needed).
TEST(CalibrationStore, IsUsedAtStartOnlyWithAbsoluteEncoders) {
  const MachineParameters machine = default_machine();
  const fs::path dir = fresh_directory("encoder");
  std::string why;
  EXPECT_FALSE(usable_at_start(load_calibration(dir, machine),
                               config::EncoderKind::kAbsoluteMultiturn, why));
  EXPECT_NE(why.find("no stored calibration"), std::string::npos) << why;
  std::string error;
  ASSERT_TRUE(store_calibration(dir, sample(machine), error)) << error;
  const CalibrationLoadResult loaded = load_calibration(dir, machine);
  EXPECT_TRUE(usable_at_start(loaded, config::EncoderKind::kAbsoluteMultiturn, why)) << why;
  EXPECT_FALSE(usable_at_start(loaded, config::EncoderKind::kIncremental, why));
  EXPECT_NE(why.find("incremental"), std::string::npos) << why;
  MachineParameters other = machine;
  other.cable.axial_stiffness *= 2.0;
  EXPECT_FALSE(usable_at_start(load_calibration(dir, other),
                               config::EncoderKind::kAbsoluteMultiturn, why));
  EXPECT_NE(why.find("other machine"), std::string::npos) << why;
  fs::remove_all(dir);
}

// --- the cycle -----------------------------------------------------------------------------

// Uncalibrated (nothing stored, no homing): enable is refused with the reason and no drive is
// enabled; disable (the brakes) is accepted.
TEST(ControlCycleCalibration, EnableIsRefusedUncalibratedAndDisableAccepted) {
  Rig rig("uncalibrated");
  ASSERT_TRUE(rig.start(false));
  ASSERT_TRUE(rig.run_until(DaemonState::kDisabled, 100));
  rig.steps(5);
  EXPECT_FALSE(rig.cycle().status().calibrated);
  rig.post(OperatorCommand::kEnable, 1);
  rig.steps(10);
  EXPECT_EQ(rig.state(), DaemonState::kDisabled);
  EXPECT_FALSE(rig.accepted(1));
  EXPECT_EQ(rig.ack(1).detail, CycleEvent::Detail::kNotCalibrated);
  EXPECT_FALSE(rig.any_drive_enabled());
  rig.post(OperatorCommand::kDisable, 2);
  rig.step();
  EXPECT_TRUE(rig.accepted(2));
  EXPECT_EQ(rig.state(), DaemonState::kDisabled);
  EXPECT_EQ(rig.stored, 0);
}

// `home` in disabled calibrates at daemon.calibration_position (where the emulated platform
// starts), is stored, and then enable holds the platform there; `home` is refused elsewhere.
TEST(ControlCycleCalibration, HomingCalibratesStoresAndAllowsTheEnable) {
  Rig rig("home");
  ASSERT_TRUE(rig.start(false));
  ASSERT_TRUE(rig.run_until(DaemonState::kDisabled, 100));
  rig.steps(2);
  rig.post(OperatorCommand::kHome, 1);
  rig.step();
  ASSERT_TRUE(rig.accepted(1)) << to_string(rig.ack(1).detail);
  EXPECT_EQ(rig.calibrations, std::vector<CalibrationSource>{CalibrationSource::kHomed});
  EXPECT_EQ(rig.stored, 1);
  const CalibrationLoadResult file = load_calibration(rig.state_directory, rig.cfg.machine);
  ASSERT_EQ(file.status, CalibrationLoadStatus::kOk) << file.message;
  EXPECT_LT((file.value.pose.head<3>() - rig.cfg.daemon.calibration_position).norm(), 1e-12);
  rig.steps(2);
  EXPECT_LT(rig.position_error(), 1e-3);
  rig.post(OperatorCommand::kEnable, 2);
  ASSERT_TRUE(rig.run_until(DaemonState::kHolding, 100)) << to_string(rig.ack(2).detail);
  EXPECT_TRUE(rig.accepted(2));
  rig.post(OperatorCommand::kHome, 3);
  rig.step();
  EXPECT_FALSE(rig.accepted(3));
  EXPECT_EQ(rig.ack(3).detail, CycleEvent::Detail::kNotAllowedNow);
  EXPECT_EQ(rig.state(), DaemonState::kHolding);
}

// Incremental encoders count from zero again whenever a drive restarts, and every start-up of
// the drives (after a drive rebooted, at fault-reset) resets them: the calibration is dropped
// there and the enable refused until the platform is homed again. With multi-turn absolute
// encoders the counts survive and the calibration stays.
TEST(ControlCycleCalibration, IncrementalEncodersNeedHomingAgainAfterTheDrivesRestart) {
  for (const bool incremental : {true, false}) {
    SCOPED_TRACE(incremental ? "incremental" : "absolute_multiturn");
    Rig rig(incremental ? "incremental" : "absolute");
    rig.cfg.daemon.calibration.encoder =
        incremental ? config::EncoderKind::kIncremental : config::EncoderKind::kAbsoluteMultiturn;
    ASSERT_TRUE(rig.start(false));  // homed by the operator (home_at_start would home again)
    ASSERT_TRUE(rig.run_until(DaemonState::kDisabled, 100));
    rig.steps(2);
    rig.post(OperatorCommand::kHome, 10);
    rig.step();
    ASSERT_TRUE(rig.accepted(10)) << to_string(rig.ack(10).detail);
    rig.post(OperatorCommand::kEnable, 1);
    ASSERT_TRUE(rig.run_until(DaemonState::kHolding, 100));
    ASSERT_EQ(rig.sim->command("reboot 3", rig.network.now_ns()).rfind("ok", 0), 0u);
    ASSERT_TRUE(rig.run_until(DaemonState::kFault, 40));
    EXPECT_EQ(rig.cycle().supervisor().active_fault().cause, FaultCause::kDriveRebooted);
    rig.steps(20);
    rig.post(OperatorCommand::kFaultReset, 2);
    ASSERT_TRUE(rig.run_until(DaemonState::kDisabled, 200)) << to_string(rig.state());
    rig.steps(3);
    rig.post(OperatorCommand::kEnable, 3);
    rig.steps(3);
    if (incremental) {
      EXPECT_FALSE(rig.accepted(3));
      EXPECT_EQ(rig.ack(3).detail, CycleEvent::Detail::kNotCalibrated);
      EXPECT_EQ(rig.state(), DaemonState::kDisabled);
      EXPECT_EQ(rig.cycle().status().calibration_source, CalibrationSource::kNone);
      rig.post(OperatorCommand::kHome, 4);
      rig.step();
      ASSERT_TRUE(rig.accepted(4)) << to_string(rig.ack(4).detail);
      rig.post(OperatorCommand::kEnable, 5);
    }
    EXPECT_TRUE(rig.run_until(DaemonState::kHolding, 100)) << to_string(rig.state());
  }
}

// Park, restart with the stored calibration (multi-turn absolute encoders): the believed pose is
// the true one, and enable holds the platform where it is.
TEST(ControlCycleCalibration, AfterParkAndRestartTheStoredCalibrationBelievesTheTruePose) {
  Rig rig("restart");
  rig.park();
  const CalibrationLoadResult file = load_calibration(rig.state_directory, rig.cfg.machine);
  ASSERT_EQ(file.status, CalibrationLoadStatus::kOk) << file.message;
  EXPECT_NEAR(file.value.pose(2), rig.cfg.daemon.safety.park_position(2),
              rig.cfg.daemon.safety.park_tolerance);

  rig.calibrations.clear();
  ASSERT_TRUE(rig.start(false, &file.value));
  ASSERT_TRUE(rig.run_until(DaemonState::kDisabled, 100));
  rig.steps(5);
  const double error = rig.position_error();
  const CycleStatus& s = rig.cycle().status();
  std::printf("after park + restart: believed z %.4f m, true z %.4f m, |error| %.2f mm, "
              "residual %.3f mm, force error %.0f N, moment error %.0f N m\n",
              s.estimated_state(2), rig.sim->plant().platform_state()(2), error * 1e3,
              s.calibration_figures.residual_m * 1e3, s.calibration_figures.force_error_N,
              s.calibration_figures.moment_error_Nm);
  EXPECT_EQ(rig.calibrations, std::vector<CalibrationSource>{CalibrationSource::kStored});
  EXPECT_LT(error, 2e-3) << "believed " << s.estimated_state.head<3>().transpose();
  rig.post(OperatorCommand::kEnable, 10);
  ASSERT_TRUE(rig.run_until(DaemonState::kHolding, 100))
      << to_string(rig.ack(10).detail) << ", fault "
      << to_string(rig.cycle().supervisor().active_fault().cause);
  rig.steps(20);
  EXPECT_EQ(rig.state(), DaemonState::kHolding);
  EXPECT_LT(rig.position_error(), 5e-3);
}

// Offsets from another pose (here: a start that assumes the homing pose while the platform is
// parked 1.3 m lower, as every start did before the calibration was kept): the lengths fit the
// wrong pose with no residual, but the load cells do not balance the platform there, so the
// enable is a calibration_mismatch fault and no drive is enabled.
TEST(ControlCycleCalibration, ThePlausibilityCheckCatchesOffsetsFromAnotherPose) {
  Rig rig("mismatch");
  rig.park();
  ASSERT_TRUE(rig.start(true));  // homes at calibration_position: the wrong pose
  ASSERT_TRUE(rig.run_until(DaemonState::kDisabled, 100));
  rig.steps(5);
  const CycleStatus& s = rig.cycle().status();
  const double error = rig.position_error();
  std::printf("restart assuming the homing pose: believed z %.4f m, true z %.4f m, |error| "
              "%.0f mm, residual %.3f mm, force error %.0f N, moment error %.0f N m\n",
              s.estimated_state(2), rig.sim->plant().platform_state()(2), error * 1e3,
              s.calibration_figures.residual_m * 1e3, s.calibration_figures.force_error_N,
              s.calibration_figures.moment_error_Nm);
  EXPECT_GT(error, 1.0);
  EXPECT_LT(s.estimator_residual, rig.cfg.daemon.calibration.residual_max) << "no residual";
  rig.post(OperatorCommand::kEnable, 1);
  rig.steps(10);
  EXPECT_FALSE(rig.accepted(1));
  EXPECT_EQ(rig.ack(1).detail, CycleEvent::Detail::kCalibrationMismatch);
  EXPECT_EQ(rig.state(), DaemonState::kFault);
  EXPECT_EQ(rig.cycle().supervisor().active_fault().cause, FaultCause::kCalibrationMismatch);
  EXPECT_EQ(rig.cycle().supervisor().active_fault().code,
            static_cast<std::uint32_t>(CalibrationCheck::kForce));
  EXPECT_FALSE(rig.any_drive_enabled());
  bool named = false;
  for (const CycleEvent& t : rig.transitions)
    named = named || (t.cause == FaultCause::kCalibrationMismatch &&
                      t.value > rig.cfg.daemon.calibration.force_tolerance);
  EXPECT_TRUE(named) << "the transition carries the force that differs";
}

// One cable's offset wrong (an encoder that jumped while the daemon was off): the lengths fit no
// pose, the enable is a calibration_mismatch naming that cable.
TEST(ControlCycleCalibration, ACableOffsetThatJumpedIsCaughtBeforeEnable) {
  Rig rig("jump");
  rig.park();
  CalibrationLoadResult file = load_calibration(rig.state_directory, rig.cfg.machine);
  ASSERT_EQ(file.status, CalibrationLoadStatus::kOk) << file.message;
  file.value.calibration.length_offset(4) += 0.01;  // 10 mm on cable 5
  ASSERT_TRUE(rig.start(false, &file.value));
  for (int i = 0; i < 100 && rig.state() == DaemonState::kConnecting; ++i) rig.step();
  rig.steps(5);
  if (rig.state() == DaemonState::kDisabled) {  // the running checks may already have it
    rig.post(OperatorCommand::kEnable, 1);
    rig.steps(10);
    EXPECT_FALSE(rig.accepted(1));
  }
  EXPECT_EQ(rig.state(), DaemonState::kFault);
  const Fault f = rig.cycle().supervisor().active_fault();
  EXPECT_TRUE(f.cause == FaultCause::kCalibrationMismatch ||
              f.cause == FaultCause::kEstimatorResidual)
      << to_string(f.cause);
  EXPECT_EQ(f.source, 4);
  EXPECT_FALSE(rig.any_drive_enabled());
}

}  // namespace
}  // namespace cablecue::daemon
