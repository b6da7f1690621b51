// The daemon's state machine: normal life cycle, every fault's reaction, timeouts, refusals.
#include <gtest/gtest.h>

#include "cablecue/daemon/fault_monitor.hpp"
#include "cablecue/daemon/supervisor.hpp"

namespace cablecue::daemon {
namespace {

/// Connecting → running in cycles 1…4; `i` is left with the drives configured and enabled.
bool bring_to_running(Supervisor& s, SupervisorInput& i) {
  i.drives_configured = true;
  i.estimate_trusted = true;
  s.update(i, 1);
  i.command = OperatorCommand::kEnable;
  s.update(i, 2);
  i.command = OperatorCommand::kNone;
  i.drives_enabled = true;
  s.update(i, 3);
  i.command = OperatorCommand::kStart;
  s.update(i, 4);
  i.command = OperatorCommand::kNone;
  return s.state() == DaemonState::kRunning;
}

class SupervisorTest : public ::testing::Test {
 protected:
  Supervisor sup{SupervisorSettings{10, 20}};
  std::uint64_t cycle = 0;
  SupervisorInput in;

  SupervisorOutput step(OperatorCommand cmd = OperatorCommand::kNone, Fault fault = {}) {
    SupervisorInput i = in;
    i.command = cmd;
    i.fault = fault;
    return sup.update(i, ++cycle);
  }
  void bring_to_holding() {
    in.drives_configured = true;
    in.estimate_trusted = true;
    step();
    ASSERT_EQ(sup.state(), DaemonState::kDisabled);
    step(OperatorCommand::kEnable);
    ASSERT_EQ(sup.state(), DaemonState::kEnabling);
    in.drives_enabled = true;
    const SupervisorOutput out = step();
    ASSERT_EQ(sup.state(), DaemonState::kHolding);
    EXPECT_EQ(out.drives, DriveCommand::kEnable);
    EXPECT_EQ(out.control, ControlMode::kHold);
  }
};

TEST_F(SupervisorTest, StartsConnectingWithDrivesOff) {
  const SupervisorOutput out = step();
  EXPECT_EQ(out.state, DaemonState::kConnecting);
  EXPECT_EQ(out.drives, DriveCommand::kDisable);
  EXPECT_EQ(out.control, ControlMode::kOff);
}

TEST_F(SupervisorTest, FullLifeCycle) {
  bring_to_holding();
  EXPECT_EQ(step(OperatorCommand::kStart).control, ControlMode::kTrack);
  EXPECT_EQ(sup.state(), DaemonState::kRunning);
  EXPECT_EQ(step(OperatorCommand::kStop).control, ControlMode::kStop);
  EXPECT_EQ(sup.state(), DaemonState::kStopping);
  in.platform_at_rest = false;
  in.reference_faded = false;
  step();
  EXPECT_EQ(sup.state(), DaemonState::kStopping);  // still fading out
  in.reference_faded = true;
  step();  // faded: holding, while the MPC washes the platform back to neutral
  EXPECT_EQ(sup.state(), DaemonState::kHolding);
  step(OperatorCommand::kDisable);
  EXPECT_EQ(sup.state(), DaemonState::kHolding);  // not while it moves
  in.platform_at_rest = true;
  step(OperatorCommand::kDisable);
  EXPECT_EQ(sup.state(), DaemonState::kDisabled);
  // Every transition was recorded with its command.
  ASSERT_GE(sup.transition_count(), 6u);
  const Transition& last = sup.transition(sup.transition_count() - 1);
  EXPECT_EQ(last.from, DaemonState::kHolding);
  EXPECT_EQ(last.to, DaemonState::kDisabled);
  EXPECT_EQ(last.command, OperatorCommand::kDisable);
}

TEST_F(SupervisorTest, CommandsNotAllowedAreRefused) {
  in.drives_configured = true;
  step();
  EXPECT_FALSE(step(OperatorCommand::kStart).command_accepted);  // disabled: enable first
  EXPECT_EQ(sup.state(), DaemonState::kDisabled);
  bring_to_holding();
  step(OperatorCommand::kStart);
  EXPECT_FALSE(step(OperatorCommand::kDisable).command_accepted);  // running: stop first
  EXPECT_EQ(sup.state(), DaemonState::kRunning);
  EXPECT_FALSE(step(OperatorCommand::kFaultReset).command_accepted);
}

// Enable needs a trusted calibration and a healthy estimate; without them the drives stay off.
TEST_F(SupervisorTest, EnableNeedsATrustedEstimate) {
  in.drives_configured = true;
  step();
  in.estimate_trusted = false;
  const SupervisorOutput out = step(OperatorCommand::kEnable);
  EXPECT_FALSE(out.command_accepted);
  EXPECT_EQ(sup.state(), DaemonState::kDisabled);
  EXPECT_EQ(out.drives, DriveCommand::kDisable);
  EXPECT_TRUE(step(OperatorCommand::kDisable).command_accepted);
  in.estimate_trusted = true;
  EXPECT_TRUE(step(OperatorCommand::kEnable).command_accepted);
  EXPECT_EQ(sup.state(), DaemonState::kEnabling);
}

// Holding without a trusted estimate (nothing tells whether it is at rest): disable brakes.
TEST_F(SupervisorTest, DisableWhileHoldingWithoutATrustedEstimateBrakes) {
  bring_to_holding();
  in.platform_at_rest = false;
  in.estimate_trusted = false;
  EXPECT_TRUE(step(OperatorCommand::kDisable).command_accepted);
  EXPECT_EQ(sup.state(), DaemonState::kDisabled);
}

TEST_F(SupervisorTest, DisableWhileHoldingNeedsRest) {
  bring_to_holding();
  in.platform_at_rest = false;
  EXPECT_FALSE(step(OperatorCommand::kDisable).command_accepted);
  EXPECT_EQ(sup.state(), DaemonState::kHolding);
}

TEST_F(SupervisorTest, TrustedFaultStopsWithTheMpcThenFaults) {
  bring_to_holding();
  step(OperatorCommand::kStart);
  in.platform_at_rest = false;
  const SupervisorOutput out =
      step(OperatorCommand::kNone, Fault{FaultCause::kCableForceOutOfBounds, 3, 0, 0});
  EXPECT_EQ(out.state, DaemonState::kFaultStop);
  EXPECT_EQ(out.drives, DriveCommand::kEnable);
  EXPECT_EQ(out.control, ControlMode::kStop);
  EXPECT_EQ(sup.active_fault().cause, FaultCause::kCableForceOutOfBounds);
  EXPECT_EQ(sup.active_fault().source, 3);
  in.platform_at_rest = true;
  const SupervisorOutput done = step();
  EXPECT_EQ(done.state, DaemonState::kFault);
  EXPECT_EQ(done.drives, DriveCommand::kQuickStop);
}

TEST_F(SupervisorTest, UntrustedDrivesOrBusQuickStopAtOnce) {
  for (FaultCause cause : {FaultCause::kDriveFault, FaultCause::kPdoMissing, FaultCause::kBusOff,
                           FaultCause::kBusDown}) {
    Supervisor s(SupervisorSettings{10, 20});
    SupervisorInput i;
    ASSERT_TRUE(bring_to_running(s, i));
    i.fault = Fault{cause, 5, 0x2310, 5};
    const SupervisorOutput out = s.update(i, 5);
    EXPECT_EQ(out.state, DaemonState::kFault) << to_string(cause);
    EXPECT_EQ(out.drives, DriveCommand::kQuickStop) << to_string(cause);
    EXPECT_EQ(s.reaction(), FaultReaction::kQuickStop) << to_string(cause);
    EXPECT_EQ(s.active_fault().cause, cause);
    EXPECT_EQ(s.active_fault().code, 0x2310u);
  }
}

TEST_F(SupervisorTest, UntrustedEstimateOrControllerStopsUnderControlWhileDrivesAnswer) {
  for (FaultCause cause :
       {FaultCause::kDriveHeartbeatLost, FaultCause::kDriveEmergency,
        FaultCause::kEstimatorResidual, FaultCause::kSensorOutOfRange, FaultCause::kQpFailure}) {
    for (bool answering : {true, false}) {
      Supervisor s(SupervisorSettings{10, 20});
      SupervisorInput i;
      ASSERT_TRUE(bring_to_running(s, i));
      i.drives_answering = answering;
      i.fault = Fault{cause, 2, 0, 5};
      const SupervisorOutput out = s.update(i, 5);
      if (!answering) {
        EXPECT_EQ(out.state, DaemonState::kFault) << to_string(cause);
        EXPECT_EQ(out.drives, DriveCommand::kQuickStop) << to_string(cause);
        EXPECT_EQ(s.reaction(), FaultReaction::kQuickStop) << to_string(cause);
        continue;
      }
      EXPECT_EQ(out.state, DaemonState::kFaultStop) << to_string(cause);
      EXPECT_EQ(out.drives, DriveCommand::kEnable) << to_string(cause);
      EXPECT_EQ(out.control, ControlMode::kControlledStop) << to_string(cause);
      EXPECT_EQ(s.reaction(), FaultReaction::kControlledStop) << to_string(cause);
      // The fault persists (a lost heartbeat stays lost) and the estimate says "at rest": the
      // stop goes on until its ramp has ended.
      i.platform_at_rest = true;
      EXPECT_EQ(s.update(i, 6).state, DaemonState::kFaultStop) << to_string(cause);
      i.controlled_stop_done = true;
      const SupervisorOutput done = s.update(i, 7);
      EXPECT_EQ(done.state, DaemonState::kFault) << to_string(cause);
      EXPECT_EQ(done.drives, DriveCommand::kQuickStop) << to_string(cause);
      EXPECT_EQ(s.active_fault().cause, cause);
    }
  }
}

TEST_F(SupervisorTest, ControlledStopDisabledQuickStops) {
  SupervisorSettings settings{10, 20};
  settings.controlled_stop = false;
  sup = Supervisor(settings);
  bring_to_holding();
  in.platform_at_rest = false;
  const SupervisorOutput out =
      step(OperatorCommand::kNone, Fault{FaultCause::kEstimatorResidual, 1, 0, 0});
  EXPECT_EQ(out.state, DaemonState::kFault);
  EXPECT_EQ(sup.reaction(), FaultReaction::kQuickStop);
}

TEST_F(SupervisorTest, AFaultWhileNotMovingQuickStops) {
  in.drives_configured = true;
  step();
  in.estimate_trusted = true;
  step(OperatorCommand::kEnable);  // enabling: not yet holding the platform
  step(OperatorCommand::kNone, Fault{FaultCause::kQpFailure, -1, 0, 0});
  EXPECT_EQ(sup.state(), DaemonState::kFault);
  EXPECT_EQ(sup.reaction(), FaultReaction::kQuickStop);
}

TEST_F(SupervisorTest, ControlledStopTimesOutIntoQuickStop) {
  SupervisorSettings settings{10, 20};
  settings.controlled_stop_timeout_cycles = 5;
  sup = Supervisor(settings);
  bring_to_holding();
  in.platform_at_rest = false;
  const Fault f{FaultCause::kDriveHeartbeatLost, 3, 0, 0};
  step(OperatorCommand::kNone, f);
  ASSERT_EQ(sup.state(), DaemonState::kFaultStop);
  for (int i = 0; i < 5; ++i) step(OperatorCommand::kNone, f);  // the fault persists
  EXPECT_EQ(sup.state(), DaemonState::kFaultStop);
  step(OperatorCommand::kNone, f);
  EXPECT_EQ(sup.state(), DaemonState::kFault);
  EXPECT_EQ(sup.transition(sup.transition_count() - 1).cause, FaultCause::kStopTimeout);
  EXPECT_EQ(sup.active_fault().cause, FaultCause::kDriveHeartbeatLost);
}

TEST_F(SupervisorTest, StopsOnlyGetMoreSevere) {
  bring_to_holding();
  in.platform_at_rest = false;
  step(OperatorCommand::kNone, Fault{FaultCause::kWorkspace, -1, 0, 0});
  ASSERT_EQ(sup.state(), DaemonState::kFaultStop);
  ASSERT_EQ(sup.reaction(), FaultReaction::kMpcStop);
  // MPC stop → controlled stop, recorded with the new cause.
  const SupervisorOutput out =
      step(OperatorCommand::kNone, Fault{FaultCause::kEstimatorResidual, 4, 0, 0});
  EXPECT_EQ(out.state, DaemonState::kFaultStop);
  EXPECT_EQ(out.control, ControlMode::kControlledStop);
  EXPECT_EQ(sup.reaction(), FaultReaction::kControlledStop);
  EXPECT_EQ(sup.active_fault().cause, FaultCause::kWorkspace);  // the first cause stays named
  const Transition& t = sup.transition(sup.transition_count() - 1);
  EXPECT_EQ(t.from, DaemonState::kFaultStop);
  EXPECT_EQ(t.to, DaemonState::kFaultStop);
  EXPECT_EQ(t.cause, FaultCause::kEstimatorResidual);
  // A milder fault changes nothing; at rest by the estimate does not end a controlled stop.
  const std::uint64_t n = sup.transition_count();
  in.platform_at_rest = true;
  EXPECT_EQ(step(OperatorCommand::kNone, Fault{FaultCause::kWorkspace, -1, 0, 0}).control,
            ControlMode::kControlledStop);
  EXPECT_EQ(sup.transition_count(), n);
  // A quick-stop fault ends it at once.
  step(OperatorCommand::kNone, Fault{FaultCause::kPdoMissing, 5, 0, 0});
  EXPECT_EQ(sup.state(), DaemonState::kFault);
  EXPECT_EQ(sup.reaction(), FaultReaction::kQuickStop);
  EXPECT_EQ(sup.active_fault().cause, FaultCause::kWorkspace);
}

TEST_F(SupervisorTest, QuickStopFaultEscalatesAnMpcStop) {
  bring_to_holding();
  in.platform_at_rest = false;
  step(OperatorCommand::kNone, Fault{FaultCause::kWorkspace, -1, 0, 0});
  ASSERT_EQ(sup.state(), DaemonState::kFaultStop);
  step(OperatorCommand::kNone, Fault{FaultCause::kBusOff, -1, 0, 0});
  EXPECT_EQ(sup.state(), DaemonState::kFault);
  EXPECT_EQ(sup.active_fault().cause, FaultCause::kWorkspace);  // the first cause stays named
  const Transition& t = sup.transition(sup.transition_count() - 1);
  EXPECT_EQ(t.cause, FaultCause::kBusOff);
}

TEST_F(SupervisorTest, AMpcStopWithAPersistentFaultStillTimesOut) {
  bring_to_holding();
  in.platform_at_rest = false;
  const Fault f{FaultCause::kWorkspace, -1, 0, 0};
  for (int i = 0; i < 21; ++i) step(OperatorCommand::kNone, f);
  EXPECT_EQ(sup.state(), DaemonState::kFaultStop);
  step(OperatorCommand::kNone, f);
  EXPECT_EQ(sup.state(), DaemonState::kFault);
  EXPECT_EQ(sup.transition(sup.transition_count() - 1).cause, FaultCause::kStopTimeout);
}

TEST_F(SupervisorTest, FaultStopTimesOutIntoQuickStop) {
  bring_to_holding();
  in.platform_at_rest = false;
  step(OperatorCommand::kNone, Fault{FaultCause::kWorkspace, -1, 0, 0});
  for (int i = 0; i < 20; ++i) step();
  EXPECT_EQ(sup.state(), DaemonState::kFaultStop);
  step();
  EXPECT_EQ(sup.state(), DaemonState::kFault);
  EXPECT_EQ(sup.transition(sup.transition_count() - 1).cause, FaultCause::kStopTimeout);
}

TEST_F(SupervisorTest, EnableTimeout) {
  in.drives_configured = true;
  step();
  in.estimate_trusted = true;
  step(OperatorCommand::kEnable);
  for (int i = 0; i < 10; ++i) step();
  EXPECT_EQ(sup.state(), DaemonState::kEnabling);
  step();
  EXPECT_EQ(sup.state(), DaemonState::kFault);
  EXPECT_EQ(sup.active_fault().cause, FaultCause::kEnableTimeout);
}

TEST_F(SupervisorTest, FaultResetReturnsToDisabledAndClearsTheFault) {
  bring_to_holding();
  step(OperatorCommand::kNone, Fault{FaultCause::kBusOff, -1, 0, 0});
  ASSERT_EQ(sup.state(), DaemonState::kFault);
  step(OperatorCommand::kNone, Fault{FaultCause::kPdoMissing, 2, 0, 0});  // ignored in fault
  EXPECT_EQ(sup.active_fault().cause, FaultCause::kBusOff);
  EXPECT_TRUE(step(OperatorCommand::kFaultReset).command_accepted);
  EXPECT_EQ(sup.state(), DaemonState::kDisabled);
  EXPECT_EQ(sup.active_fault().cause, FaultCause::kNone);
}

TEST_F(SupervisorTest, ParkEndsDisabled) {
  bring_to_holding();
  EXPECT_EQ(step(OperatorCommand::kPark).control, ControlMode::kPark);
  in.platform_at_rest = true;
  in.at_park_pose = false;
  step();
  EXPECT_EQ(sup.state(), DaemonState::kParking);
  in.at_park_pose = true;
  const SupervisorOutput out = step();
  EXPECT_EQ(out.state, DaemonState::kDisabled);
  EXPECT_EQ(out.drives, DriveCommand::kDisable);
}

TEST_F(SupervisorTest, HistoryRingKeepsTheNewest) {
  bring_to_holding();
  for (int i = 0; i < 100; ++i) {
    step(OperatorCommand::kStart);
    step(OperatorCommand::kStop);
    in.platform_at_rest = true;
    step();
  }
  EXPECT_GT(sup.transition_count(), static_cast<std::uint64_t>(Supervisor::kHistory));
  const Transition& t = sup.transition(sup.transition_count() - 1);
  EXPECT_EQ(t.to, DaemonState::kHolding);
  EXPECT_EQ(t.cycle, cycle);
}

TEST(SilentDriveBrakeDelay, IsTheWatchdogsTimeLeftAfterTheFaultRoundedUp) {
  EXPECT_EQ(silent_drive_brake_delay(250, 3, 0.05), 2);   // the shipped can.yaml
  EXPECT_EQ(silent_drive_brake_delay(800, 10, 0.05), 6);  // the HIL tests under UML
  EXPECT_EQ(silent_drive_brake_delay(240, 3, 0.05), 2);   // never before the watchdog
  EXPECT_EQ(silent_drive_brake_delay(260, 3, 0.05), 3);
  EXPECT_EQ(silent_drive_brake_delay(100, 3, 0.05), 0);  // the watchdog fires first
  EXPECT_EQ(silent_drive_brake_delay(0, 3, 0.05), 0);    // no watchdog
  EXPECT_EQ(silent_drive_brake_delay(250, 3, 0.0), 0);
}

class SilentDriveTest : public SupervisorTest {
 protected:
  void SetUp() override {
    SupervisorSettings s{10, 20};
    s.silent_drive_brake_delay_cycles = 2;
    sup = Supervisor(s);
  }
  static Fault silent(int node = 3) { return Fault{FaultCause::kPdoMissing, node, 0, 0}; }
  /// Running, then node 3's TPDOs time out: the fault's first cycle.
  SupervisorOutput lose_node_3() {
    bring_to_holding();
    step(OperatorCommand::kStart);
    in.drives_answering = false;
    in.one_drive_silent = true;
    return step(OperatorCommand::kNone, silent());
  }
};

TEST_F(SilentDriveTest, TheOthersStopUnderControlUntilItsWatchdogThenQuickStop) {
  SupervisorOutput out = lose_node_3();
  EXPECT_EQ(sup.state(), DaemonState::kFault);
  EXPECT_EQ(sup.reaction(), FaultReaction::kQuickStop);
  EXPECT_EQ(sup.active_fault().cause, FaultCause::kPdoMissing);
  EXPECT_EQ(out.drives, DriveCommand::kEnable);
  EXPECT_EQ(out.control, ControlMode::kControlledStop);
  EXPECT_EQ(sup.brake_delay_left(), 2);
  // Its heartbeat times out too: still the same drive, the wait goes on; no reset meanwhile.
  out = step(OperatorCommand::kFaultReset, Fault{FaultCause::kDriveHeartbeatLost, 3, 0, 0});
  EXPECT_FALSE(out.command_accepted);
  EXPECT_EQ(out.drives, DriveCommand::kEnable);
  EXPECT_EQ(sup.brake_delay_left(), 1);
  out = step(OperatorCommand::kNone, silent());
  EXPECT_EQ(out.drives, DriveCommand::kQuickStop);
  EXPECT_EQ(out.control, ControlMode::kOff);
  EXPECT_EQ(sup.brake_delay_left(), 0);
  EXPECT_EQ(sup.state(), DaemonState::kFault);
  EXPECT_TRUE(step(OperatorCommand::kFaultReset).command_accepted);
}

TEST_F(SilentDriveTest, AnyOtherFaultOrASecondSilentDriveBrakesAtOnce) {
  for (int variant = 0; variant < 4; ++variant) {
    SetUp();
    in = SupervisorInput{};
    ASSERT_EQ(lose_node_3().drives, DriveCommand::kEnable);
    SupervisorOutput out;
    switch (variant) {
      case 0:
        out = step(OperatorCommand::kNone, Fault{FaultCause::kBusOff, -1, 0, 0});
        break;
      case 1:
        out = step(OperatorCommand::kNone, Fault{FaultCause::kDriveHeartbeatLost, 5, 0, 0});
        break;
      case 2:  // a second drive silent
        in.one_drive_silent = false;
        out = step(OperatorCommand::kNone, silent());
        break;
      case 3:  // the silent drive answers again (quick stop active): nothing to wait for
        in.one_drive_silent = false;
        out = step();
        break;
    }
    EXPECT_EQ(out.drives, DriveCommand::kQuickStop) << variant;
    EXPECT_EQ(sup.brake_delay_left(), 0) << variant;
    EXPECT_EQ(sup.active_fault().cause, FaultCause::kPdoMissing) << variant;  // the first cause
  }
}

TEST_F(SilentDriveTest, AtRestOrWithoutTheControlledStopItQuickStopsAtOnce) {
  // Enabling: nothing moves yet.
  in.drives_configured = true;
  step();
  in.estimate_trusted = true;
  step(OperatorCommand::kEnable);
  in.drives_answering = false;
  in.one_drive_silent = true;
  EXPECT_EQ(step(OperatorCommand::kNone, silent()).drives, DriveCommand::kQuickStop);
  // The controlled stop switched off (daemon.safety.controlled_stop.enabled: false).
  SupervisorSettings s{10, 20};
  s.silent_drive_brake_delay_cycles = 2;
  s.controlled_stop = false;
  sup = Supervisor(s);
  in = SupervisorInput{};
  bring_to_holding();
  in.drives_answering = false;
  in.one_drive_silent = true;
  EXPECT_EQ(step(OperatorCommand::kNone, silent()).drives, DriveCommand::kQuickStop);
  // Another cause with one drive silent: no wait.
  s.controlled_stop = true;
  sup = Supervisor(s);
  in = SupervisorInput{};
  bring_to_holding();
  in.one_drive_silent = true;
  EXPECT_EQ(step(OperatorCommand::kNone, Fault{FaultCause::kBusDown, -1, 0, 0}).drives,
            DriveCommand::kQuickStop);
}

// The operator's quick stop brakes now, from every state with powered drives: a fault with its
// own cause (reset like any fault). With the drives off, or braked in a fault, it changes nothing
// and is not refused: an emergency command must never answer "not allowed".
TEST_F(SupervisorTest, OperatorQuickStopBrakesFromEveryPoweredState) {
  bring_to_holding();
  step(OperatorCommand::kStart);
  ASSERT_EQ(sup.state(), DaemonState::kRunning);
  in.platform_at_rest = false;
  SupervisorOutput out = step(OperatorCommand::kQuickStop);
  EXPECT_TRUE(out.command_accepted);
  EXPECT_EQ(sup.state(), DaemonState::kFault);
  EXPECT_EQ(sup.reaction(), FaultReaction::kQuickStop);
  EXPECT_EQ(sup.active_fault().cause, FaultCause::kOperatorQuickStop);
  EXPECT_EQ(out.drives, DriveCommand::kQuickStop);
  EXPECT_TRUE(step(OperatorCommand::kQuickStop).command_accepted);  // braked already
  EXPECT_EQ(sup.state(), DaemonState::kFault);
  step(OperatorCommand::kFaultReset);
  EXPECT_EQ(sup.state(), DaemonState::kDisabled);
  EXPECT_TRUE(step(OperatorCommand::kQuickStop).command_accepted);  // nothing powered
  EXPECT_EQ(sup.state(), DaemonState::kDisabled);
  // During a fault's controlled stop it escalates to the quick stop; the first cause stays named.
  step(OperatorCommand::kEnable);
  step();
  ASSERT_EQ(sup.state(), DaemonState::kHolding);
  in.drives_answering = true;
  step(OperatorCommand::kNone, Fault{FaultCause::kEstimatorResidual, 2, 0, 0});
  ASSERT_EQ(sup.state(), DaemonState::kFaultStop);
  EXPECT_TRUE(step(OperatorCommand::kQuickStop).command_accepted);
  EXPECT_EQ(sup.state(), DaemonState::kFault);
  EXPECT_EQ(sup.reaction(), FaultReaction::kQuickStop);
  EXPECT_EQ(sup.active_fault().cause, FaultCause::kEstimatorResidual);
  EXPECT_EQ(sup.transition(sup.transition_count() - 1).cause, FaultCause::kOperatorQuickStop);
}

TEST(FaultNames, AreStableAndDistinct) {
  EXPECT_STREQ(to_string(FaultCause::kDriveHeartbeatLost), "drive_heartbeat_lost");
  EXPECT_STREQ(to_string(DaemonState::kFaultStop), "fault-stop");
  EXPECT_EQ(reaction_for(FaultCause::kWorkspace), FaultReaction::kMpcStop);
  EXPECT_EQ(reaction_for(FaultCause::kEstimatorResidual), FaultReaction::kControlledStop);
  EXPECT_EQ(reaction_for(FaultCause::kEstimatorResidual, false), FaultReaction::kQuickStop);
  EXPECT_EQ(reaction_for(FaultCause::kBusOff), FaultReaction::kQuickStop);
  EXPECT_STREQ(to_string(FaultReaction::kMpcStop), "mpc_stop");
  EXPECT_STREQ(to_string(FaultReaction::kControlledStop), "controlled_stop");
  EXPECT_STREQ(to_string(FaultReaction::kQuickStop), "quick_stop");
  EXPECT_STREQ(to_string(FaultCause::kCalibrationMismatch), "calibration_mismatch");
  EXPECT_EQ(static_cast<int>(FaultCause::kCalibrationMismatch), 21);  // docs/interfaces.md
  EXPECT_EQ(reaction_for(FaultCause::kCalibrationMismatch), FaultReaction::kQuickStop);
  EXPECT_STREQ(to_string(OperatorCommand::kHome), "home");
  EXPECT_STREQ(to_string(FaultCause::kOperatorQuickStop), "operator_quick_stop");
  EXPECT_EQ(static_cast<int>(FaultCause::kOperatorQuickStop), 22);  // docs/interfaces.md
  EXPECT_EQ(reaction_for(FaultCause::kOperatorQuickStop), FaultReaction::kQuickStop);
  EXPECT_STREQ(to_string(OperatorCommand::kQuickStop), "quick-stop");
}

// --- the fault monitor: drives, timing, controller, estimate → the first Fault ---

struct MonitorRig {
  SafetySettings safety;
  MachineParameters machine = default_machine();
  control::ControllerSettings controller;
  drivers::DrivesHealth health;
  estimator::StateEstimate estimate;
  Input force = Input::Constant(5000.0);
  FaultMonitor monitor{safety, machine, controller};

  MonitorRig() {
    health.drives = health.enabled = health.answering = 8;
    health.recent = kAllCables;
    estimate.status = estimator::EstimatorStatus::kOk;
    estimate.x = neutral_state();
  }
  FaultMonitorInput input() {
    FaultMonitorInput in;
    in.cycle = 7;
    in.drives_configured = true;
    in.drives = &health;
    in.torque_applied = true;
    in.calibrated = true;
    in.estimate = &estimate;
    in.measured_force = &force;
    in.fresh = kAllCables;
    return in;
  }
};

TEST(FaultMonitor, NamesTheDrivesFaultWithNodeAndCode) {
  MonitorRig rig;
  EXPECT_EQ(rig.monitor.check(rig.input()).cause, FaultCause::kNone);
  rig.health.fault = {drivers::DrivesFaultCause::kEmergency, 4, 5, 0x2310};
  const Fault f = rig.monitor.check(rig.input());
  EXPECT_EQ(f.cause, FaultCause::kDriveEmergency);
  EXPECT_EQ(f.source, 5);  // the node id
  EXPECT_EQ(f.code, 0x2310u);
  EXPECT_EQ(f.cycle, 7u);
  rig.health.fault = {drivers::DrivesFaultCause::kBusOff, -1, 0, 0};
  EXPECT_EQ(rig.monitor.check(rig.input()).cause, FaultCause::kBusOff);
  EXPECT_EQ(rig.monitor.check(rig.input()).source, -1);
}

TEST(FaultMonitor, AFailedStartUpComesFirstAndNothingElseBeforeConfiguration) {
  MonitorRig rig;
  rig.health.fault = {drivers::DrivesFaultCause::kPdoMissing, 2, 3, 0};
  FaultMonitorInput in = rig.input();
  in.drives_configured = false;
  EXPECT_EQ(rig.monitor.check(in).cause, FaultCause::kNone);
  in.start_up.status = drivers::StartUpStatus::kBootTimeout;
  in.start_up.node_id = 6;
  const Fault f = rig.monitor.check(in);
  EXPECT_EQ(f.cause, FaultCause::kStartUpFailed);
  EXPECT_EQ(f.source, 6);
}

TEST(FaultMonitor, OverrunsAndQpFailuresCountFromTheirThresholds) {
  MonitorRig rig;
  FaultMonitorInput in = rig.input();
  in.consecutive_overruns = static_cast<std::uint64_t>(rig.safety.overrun_cycles) - 1;
  EXPECT_EQ(rig.monitor.check(in).cause, FaultCause::kNone);
  in.consecutive_overruns += 1;
  EXPECT_EQ(rig.monitor.check(in).cause, FaultCause::kCycleOverrun);
  in.consecutive_overruns = 0;
  in.consecutive_qp_failures = rig.safety.qp_failure_cycles;
  EXPECT_EQ(rig.monitor.check(in).cause, FaultCause::kQpFailure);
}

// Cable redundancy: the estimate and the force check need recent readings (DrivesHealth::recent)
// of at least 6 cables, and of 7 but for daemon.safety.reduced_cables_cycles cycles; not while
// the drives hold no torque.
TEST(FaultMonitor, TooFewRecentCablesWhileHoldingAreAFault) {
  MonitorRig rig;
  FaultMonitorInput in = rig.input();
  rig.health.recent = static_cast<CableMask>(kAllCables & ~(1u << 5));  // 7 of 8: redundant, allowed
  for (int k = 0; k < 10; ++k) EXPECT_EQ(rig.monitor.check(in).cause, FaultCause::kNone) << k;
  for (int k = 1; k < rig.safety.reduced_cables_cycles; ++k) {  // 6 of 8, a different pair
    rig.health.recent = static_cast<CableMask>(kAllCables & ~(0b11u << (2 + k % 2)));
    EXPECT_EQ(rig.monitor.check(in).cause, FaultCause::kNone) << k;
  }
  rig.health.recent = static_cast<CableMask>(kAllCables & ~(0b11u << 2));
  const Fault f = rig.monitor.check(in);
  EXPECT_EQ(f.cause, FaultCause::kCableRedundancyLost);
  EXPECT_EQ(f.source, 2);
  EXPECT_EQ(f.code, 6u);

  MonitorRig two;
  FaultMonitorInput at_once = two.input();
  two.health.recent = static_cast<CableMask>(kAllCables & ~0b1001u);  // two missing: 6 left, allowed
  EXPECT_EQ(two.monitor.check(at_once).cause, FaultCause::kNone);
  two.health.recent = static_cast<CableMask>(kAllCables & ~0b1011u);  // three: at once
  EXPECT_EQ(two.monitor.check(at_once).cause, FaultCause::kCableRedundancyLost);
  EXPECT_EQ(two.monitor.check(at_once).source, 0);

  MonitorRig idle;
  FaultMonitorInput off = idle.input();
  off.torque_applied = false;
  idle.health.recent = 0;
  for (int k = 0; k < 10; ++k) EXPECT_EQ(idle.monitor.check(off).cause, FaultCause::kNone);
}

// A QP that ends at its iteration cap is applied, but not cycle after cycle.
TEST(FaultMonitor, ChronicIterationCapsAreAFault) {
  MonitorRig rig;
  FaultMonitorInput in = rig.input();
  in.consecutive_qp_iteration_caps = rig.safety.qp_iteration_cap_cycles - 1;
  EXPECT_EQ(rig.monitor.check(in).cause, FaultCause::kNone);
  in.consecutive_qp_iteration_caps = rig.safety.qp_iteration_cap_cycles;
  EXPECT_EQ(rig.monitor.check(in).cause, FaultCause::kQpIterationCap);
}

// The drives' new causes reach the supervisor by their own names, with the node.
TEST(FaultMonitor, RebootUnexpectedStateAndInvalidSetpointAreNamed) {
  const std::pair<drivers::DrivesFaultCause, FaultCause> pairs[] = {
      {drivers::DrivesFaultCause::kRebooted, FaultCause::kDriveRebooted},
      {drivers::DrivesFaultCause::kUnexpectedState, FaultCause::kDriveStateUnexpected},
      {drivers::DrivesFaultCause::kSetpointInvalid, FaultCause::kSetpointInvalid}};
  for (const auto& [drives, daemon] : pairs) {
    MonitorRig rig;
    rig.health.fault = {drives, 3, 4, 0};
    const Fault f = rig.monitor.check(rig.input());
    EXPECT_EQ(f.cause, daemon) << to_string(drives);
    EXPECT_EQ(f.source, 4);
  }
  EXPECT_EQ(reaction_for(FaultCause::kDriveRebooted), FaultReaction::kQuickStop);
  EXPECT_EQ(reaction_for(FaultCause::kDriveStateUnexpected), FaultReaction::kQuickStop);
  // The controller's output is bad, the drives follow: a controlled stop without the MPC.
  EXPECT_EQ(reaction_for(FaultCause::kSetpointInvalid), FaultReaction::kControlledStop);
  EXPECT_EQ(reaction_for(FaultCause::kQpIterationCap), FaultReaction::kControlledStop);
  EXPECT_EQ(reaction_for(FaultCause::kCableRedundancyLost), FaultReaction::kControlledStop);
  EXPECT_EQ(reaction_for(FaultCause::kSetpointInvalid, false), FaultReaction::kQuickStop);
}

TEST(FaultMonitor, CableForcesAreCheckedOnlyAfterTheDelayAndOnlyFreshOnes) {
  MonitorRig rig;
  rig.force(3) = rig.machine.cable_force_max + rig.safety.force_margin + 1.0;
  FaultMonitorInput in = rig.input();
  for (int k = 0; k < rig.safety.force_check_delay_cycles; ++k)
    EXPECT_EQ(rig.monitor.check(in).cause, FaultCause::kNone) << k;
  in.fresh = static_cast<CableMask>(kAllCables & ~(1u << 3));
  EXPECT_EQ(rig.monitor.check(in).cause, FaultCause::kNone);  // cable 3 not read this cycle
  in.fresh = kAllCables;
  const Fault f = rig.monitor.check(in);
  EXPECT_EQ(f.cause, FaultCause::kCableForceOutOfBounds);
  EXPECT_EQ(f.source, 3);
}

TEST(FaultMonitor, EstimatorWarningsAloneAreCountedNotRaised) {
  MonitorRig rig;
  rig.estimate.status = estimator::EstimatorStatus::kFault;
  rig.estimate.faults =
      static_cast<estimator::EstimatorFaults>(estimator::EstimatorFault::kTooFewCables);
  EXPECT_EQ(rig.monitor.check(rig.input()).cause, FaultCause::kNone);
  EXPECT_EQ(rig.monitor.estimator_warnings(), 1u);
  EXPECT_TRUE(estimate_healthy(rig.estimate));
  rig.estimate.x(idx::kPosition) =
      rig.controller.position_max(0) + rig.safety.workspace_margin + 0.1;
  const Fault f = rig.monitor.check(rig.input());
  EXPECT_EQ(f.cause, FaultCause::kWorkspace);
  EXPECT_EQ(f.source, 0);
}

}  // namespace
}  // namespace cablecue::daemon
