// The winch-drive boundary against eight emulated drives on the fake bus: counts ↔ SI, ‰ of the
// rated torque the drive reports, the one torque limit, the aggregate health and its causes.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <memory>
#include <numbers>
#include <vector>

#include "cablecue/drivers/winch_drives.hpp"
#include "cablecue/emulation/drive_emulator.hpp"
#include "cablecue/emulation/fake_can_bus.hpp"

namespace cablecue::drivers {
namespace {

using emulation::DriveEvent;
using emulation::EmulatedDrive;
using emulation::FakeCanBus;
using emulation::FakeCanNetwork;

constexpr std::int64_t kMs = 1'000'000;
constexpr std::int64_t kCycle = 50 * kMs;

/// Eight emulated drives rated 120 N·m (0x6076) under a machine configured with 150 N·m.
struct Rig {
  explicit Rig(double drive_rated_Nm = 120.0)
      : master_bus(net.add_endpoint()),
        master(master_bus, settings),
        winch(make_winch()),
        drives(master_bus, master, winch) {
    net.set_delay_ns(100'000);
    WinchParameters drive = make_winch();
    drive.rated_torque = drive_rated_Nm;
    for (std::size_t i = 0; i < settings.node_ids.size(); ++i) {
      FakeCanBus& bus = net.add_endpoint();
      emulated.push_back(
          std::make_unique<EmulatedDrive>(bus, settings, settings.node_ids[i], drive));
      EmulatedDrive* d = emulated.back().get();
      const int cable = static_cast<int>(i);
      bus.set_handler([this, d, cable](const CanFrame& f) {
        if (d->handle(f, net.now_ns()) == DriveEvent::kSync) d->send_tpdos(measure(), cable);
      });
    }
    net.add_ticker([this](std::int64_t t) {
      for (auto& d : emulated) d->update(t);
    });
    for (auto& d : emulated) d->power_on(0);
  }
  static WinchParameters make_winch() {
    WinchParameters w;
    w.rated_torque = 150.0;
    w.max_torque = 150.0;
    w.encoder_counts_per_rev = 4096;
    return w;
  }
  /// What every winch measures: a quarter turn per node id (1024 counts of 4096), half a turn
  /// per second backwards, 60 N·m (500 ‰ of the drives' 120 N·m), 1 kN per node id.
  WinchMeasurements measure() const {
    WinchMeasurements m;
    for (int i = 0; i < kCables; ++i) {
      const double node = settings.node_ids[static_cast<std::size_t>(i)];
      m.motor_angle(i) = node * std::numbers::pi / 2.0;
      m.motor_velocity(i) = -std::numbers::pi;
      m.motor_torque(i) = 60.0;
      m.cable_force(i) = 1000.0 * node;
    }
    return m;
  }
  const DrivesReading& cycle(const Input& torque, DriveCommand command) {
    const std::int64_t t0 = net.now_ns();
    const DrivesReading& r = drives.read(t0 + settings.tpdo_window_us * 1000);
    drives.write(torque, command);
    net.advance_to(t0 + kCycle);
    return r;
  }
  void start_and_enable() {
    ASSERT_EQ(drives.start_up().status, StartUpStatus::kOk);
    for (int k = 0; k < 8; ++k) cycle(Input::Zero(), DriveCommand::kEnable);
    ASSERT_EQ(drives.read(net.now_ns() + settings.tpdo_window_us * 1000).health.enabled, 8);
  }

  CanSettings settings;
  FakeCanNetwork net{4096};
  FakeCanBus& master_bus;
  CanopenMaster master;
  WinchParameters winch;
  WinchDrives drives;
  std::vector<std::unique_ptr<EmulatedDrive>> emulated;
};

TEST(WinchDrives, ReadsMotorSideSiUnits) {
  Rig rig;
  rig.start_and_enable();
  const DrivesReading& r = rig.cycle(Input::Zero(), DriveCommand::kEnable);
  EXPECT_TRUE(r.complete);
  EXPECT_EQ(r.winches.fresh, kAllCables);
  EXPECT_TRUE(std::isfinite(r.winches.time));
  for (int i = 0; i < kCables; ++i) {
    const double node = rig.settings.node_ids[static_cast<std::size_t>(i)];
    EXPECT_NEAR(r.winches.motor_angle(i), node * std::numbers::pi / 2.0, 1e-12) << i;
    EXPECT_NEAR(r.winches.motor_velocity(i), -std::numbers::pi, 1e-12) << i;
    EXPECT_NEAR(r.winches.motor_torque(i), 0.5 * 120.0, 1e-12) << i;  // ‰ of the drive's rating
    EXPECT_NEAR(r.winches.cable_force(i), 1000.0 * node, 0.1) << i;
  }
  EXPECT_EQ(r.health.fault.cause, DrivesFaultCause::kNone);
  EXPECT_EQ(r.health.answering, 8);
  EXPECT_EQ(r.health.silent, 0);
}

TEST(WinchDrives, ScalesTorqueByTheReportedRatedTorque) {
  Rig rig;
  rig.start_and_enable();
  EXPECT_DOUBLE_EQ(rig.drives.rated_torque(0), 120.0);
  Input torque = Input::Constant(60.0);  // 500 ‰ of 120 N·m
  torque(1) = -150.0;                    // the limit itself: −1250 ‰
  for (int k = 0; k < 2; ++k) rig.cycle(torque, DriveCommand::kEnable);
  EXPECT_DOUBLE_EQ(rig.emulated[0]->torque_permille(), 500.0);
  EXPECT_DOUBLE_EQ(rig.emulated[1]->torque_permille(), -1250.0);
  EXPECT_EQ(rig.drives.read(rig.net.now_ns() + kMs).health.fault.cause, DrivesFaultCause::kNone);
}

// A set-point that is not finite or beyond the torque limit never reaches the drive: it keeps the
// last torque it was sent for that cycle, and the next reading names the fault and the drive.
TEST(WinchDrives, ANonFiniteOrOutOfRangeTorqueIsAFaultAndTheLastTorqueIsHeld) {
  for (const double bad : {std::nan(""), std::numeric_limits<double>::infinity(), -150.5}) {
    Rig rig;
    rig.start_and_enable();
    Input torque = Input::Constant(60.0);
    for (int k = 0; k < 2; ++k) rig.cycle(torque, DriveCommand::kEnable);
    torque(2) = bad;
    torque(0) = 30.0;
    rig.cycle(torque, DriveCommand::kEnable);
    rig.net.advance_to(rig.net.now_ns() + kMs);
    EXPECT_DOUBLE_EQ(rig.emulated[2]->torque_permille(), 500.0) << bad;  // held, not 0 or clipped
    EXPECT_DOUBLE_EQ(rig.emulated[0]->torque_permille(), 250.0) << bad;  // the others go on
    const DrivesReading& r = rig.cycle(Input::Constant(60.0), DriveCommand::kEnable);
    EXPECT_EQ(r.health.fault.cause, DrivesFaultCause::kSetpointInvalid) << bad;
    EXPECT_EQ(r.health.fault.drive, 2) << bad;
    EXPECT_EQ(r.health.fault.node_id, rig.settings.node_ids[2]) << bad;
  }
}

// A drive that leaves operation enabled on its own (STO, a local stop input) without EMCY or
// fault state is a fault, and the master does not step it back up behind the operator's back.
TEST(WinchDrives, ADriveThatLeavesOperationEnabledOnItsOwnIsAFaultAndIsNotSteppedBack) {
  Rig rig;
  rig.start_and_enable();
  rig.emulated[5]->local_stop();
  bool faulted = false;
  for (int k = 0; k < 10; ++k) {
    const DrivesReading& r = rig.cycle(Input::Constant(60.0), DriveCommand::kEnable);
    if (r.health.fault.cause != DrivesFaultCause::kNone && !faulted) {
      faulted = true;
      EXPECT_EQ(r.health.fault.cause, DrivesFaultCause::kUnexpectedState);
      EXPECT_EQ(r.health.fault.drive, 5);
      EXPECT_EQ(k, 0) << "named in the first reading after it";
    }
    EXPECT_NE(rig.emulated[5]->state(), cia402::State::kOperationEnabled) << "cycle " << k;
  }
  EXPECT_TRUE(faulted);
  // A new enable (after the operator's fault-reset and enable) steps it up again.
  for (int k = 0; k < 3; ++k) rig.cycle(Input::Zero(), DriveCommand::kDisable);
  for (int k = 0; k < 8; ++k) rig.cycle(Input::Zero(), DriveCommand::kEnable);
  EXPECT_EQ(rig.emulated[5]->state(), cia402::State::kOperationEnabled);
  EXPECT_EQ(rig.cycle(Input::Zero(), DriveCommand::kEnable).health.fault.cause,
            DrivesFaultCause::kNone);
}

// A drive still in operation enabled after a disable was commanded is not where it was told.
TEST(WinchDrives, ADriveThatStaysEnabledAfterADisableIsAFault) {
  Rig rig;
  rig.start_and_enable();
  rig.emulated[1]->set_rpdos_ignored(true);  // hears nothing of the master's set-points
  DrivesFaultCause cause = DrivesFaultCause::kNone;
  for (int k = 0; k < 5 && cause == DrivesFaultCause::kNone; ++k)
    cause = rig.cycle(Input::Zero(), DriveCommand::kDisable).health.fault.cause;
  EXPECT_EQ(cause, DrivesFaultCause::kUnexpectedState);
}

// A boot-up message from a configured drive: it rebooted and lost its configuration. A fault,
// and the drives need a start-up again before they may be enabled.
TEST(WinchDrives, ABootUpFromAConfiguredDriveIsAFaultUntilStartedAgain) {
  Rig rig;
  rig.start_and_enable();
  EXPECT_FALSE(rig.drives.needs_start_up());
  rig.emulated[6]->power_on(rig.net.now_ns());
  rig.cycle(Input::Zero(), DriveCommand::kEnable);
  const DrivesReading& r = rig.cycle(Input::Zero(), DriveCommand::kEnable);
  EXPECT_EQ(r.health.fault.cause, DrivesFaultCause::kRebooted);
  EXPECT_EQ(r.health.fault.drive, 6);
  EXPECT_TRUE(rig.drives.needs_start_up());
  for (int k = 0; k < 3; ++k) rig.cycle(Input::Zero(), DriveCommand::kDisable);
  ASSERT_EQ(rig.drives.start_up().status, StartUpStatus::kOk);
  EXPECT_FALSE(rig.drives.needs_start_up());
  EXPECT_EQ(rig.cycle(Input::Zero(), DriveCommand::kDisable).health.fault.cause,
            DrivesFaultCause::kNone);
}

// TPDO2 carries velocity and the load cell: without it the cable is out of the estimate and the
// force check, so it is supervised like TPDO1.
TEST(WinchDrives, AMissingTpdo2IsSupervisedLikeTpdo1) {
  Rig rig;
  rig.start_and_enable();
  rig.emulated[3]->set_tpdo2_muted(true);
  DrivesFaultCause cause = DrivesFaultCause::kNone;
  int cycles = 0;
  std::vector<bool> recent;
  for (; cycles < 10 && cause == DrivesFaultCause::kNone; ++cycles) {
    const DrivesReading& r = rig.cycle(Input::Zero(), DriveCommand::kEnable);
    cause = r.health.fault.cause;
    recent.push_back(((r.health.recent >> 3) & 1u) != 0);
    EXPECT_EQ(r.health.recent | (1u << 3), kAllCables);
  }
  // One window missed is still recent; the window before the timeout is not.
  EXPECT_EQ(recent, (std::vector<bool>{true, false, false}));
  EXPECT_EQ(cause, DrivesFaultCause::kPdoMissing);
  EXPECT_EQ(cycles, static_cast<int>(rig.settings.missing_pdo_fault_count));
  EXPECT_EQ(rig.drives.read(rig.net.now_ns() + kMs).health.fault.drive, 3);
}

// The RPDO that moves a drive into operation enabled already carries its torque: the winch is
// held while its brake opens instead of sagging at zero torque.
TEST(WinchDrives, TheRpdoThatEnablesADriveCarriesItsTorque) {
  Rig rig;
  ASSERT_EQ(rig.drives.start_up().status, StartUpStatus::kOk);
  for (int k = 0; k < 8; ++k) rig.cycle(Input::Constant(60.0), DriveCommand::kEnable);
  for (int i = 0; i < kCables; ++i) {
    ASSERT_EQ(rig.emulated[static_cast<std::size_t>(i)]->state(),
              cia402::State::kOperationEnabled);
    EXPECT_DOUBLE_EQ(rig.emulated[static_cast<std::size_t>(i)]->torque_at_enable_permille(),
                     500.0)
        << i;
  }
}

TEST(WinchDrives, FallsBackToTheConfiguredRatedTorque) {
  Rig rig(0.0);  // the drive reports no rated torque
  rig.start_and_enable();
  EXPECT_DOUBLE_EQ(rig.drives.rated_torque(3), 150.0);
  for (int k = 0; k < 2; ++k) rig.cycle(Input::Constant(75.0), DriveCommand::kEnable);
  EXPECT_DOUBLE_EQ(rig.emulated[3]->torque_permille(), 500.0);
}

TEST(WinchDrives, NamesTheFirstFaultWithItsCauseAndNode) {
  Rig rig;
  rig.start_and_enable();
  rig.emulated[4]->inject_fault(canopen::emcy_code::kOverCurrent, rig.net.now_ns());
  rig.cycle(Input::Zero(), DriveCommand::kEnable);
  const DrivesReading& r = rig.cycle(Input::Zero(), DriveCommand::kEnable);
  EXPECT_EQ(r.health.fault.cause, DrivesFaultCause::kEmergency);
  EXPECT_EQ(r.health.fault.drive, 4);
  EXPECT_EQ(r.health.fault.node_id, rig.settings.node_ids[4]);
  EXPECT_EQ(r.health.fault.emcy_code, 0x2310);
  EXPECT_EQ(r.health.enabled, 7);
  EXPECT_EQ(rig.drives.diagnostics(4).emcy_code, 0x2310);
}

TEST(WinchDrives, BusOffComesBeforeAnyDrive) {
  Rig rig;
  rig.start_and_enable();
  rig.master_bus.go_bus_off();
  const DrivesReading& r = rig.cycle(Input::Zero(), DriveCommand::kEnable);
  EXPECT_EQ(r.health.fault.cause, DrivesFaultCause::kBusOff);
  EXPECT_EQ(r.health.fault.drive, -1);
}

// The kernel accepts SYNC and RPDOs during bus-off (they wait in the interface's queue): a send
// that succeeded must not end the bus-off the health reports; only the restart report does.
TEST(WinchDrives, BusOffIsReportedThroughQueuedSendsUntilTheRestartReport) {
  Rig rig;
  rig.start_and_enable();
  rig.master_bus.go_bus_off();
  for (int k = 0; k < 5; ++k) {
    const DrivesReading& r = rig.cycle(Input::Constant(30.0), DriveCommand::kEnable);
    EXPECT_EQ(r.health.bus, BusState::kBusOff) << "cycle " << k;
    EXPECT_EQ(r.health.fault.cause, DrivesFaultCause::kBusOff) << "cycle " << k;
  }
  EXPECT_EQ(rig.master.statistics().sync_send_failures, 0u);  // SYNCs and RPDOs were queued
  EXPECT_EQ(rig.master.statistics().rpdo_send_failures, 0u);
  EXPECT_FALSE(rig.master_bus.held_frames().empty());
  for (const auto& d : rig.emulated) EXPECT_DOUBLE_EQ(d->torque_permille(), 0.0);  // none arrived

  rig.master_bus.restart();
  const DrivesReading& r = rig.cycle(Input::Zero(), DriveCommand::kEnable);
  EXPECT_EQ(r.health.bus, BusState::kActive);
  EXPECT_NE(r.health.fault.cause, DrivesFaultCause::kBusOff);
  EXPECT_EQ(rig.master_bus.statistics().bus_off, 1u);
  EXPECT_EQ(rig.master_bus.statistics().restarted, 1u);
}

TEST(WinchDrives, DisableBringsEveryDriveToPowerOff) {
  Rig rig;
  rig.start_and_enable();
  for (int k = 0; k < 6; ++k) rig.cycle(Input::Zero(), DriveCommand::kDisable);
  const DrivesReading& r = rig.cycle(Input::Zero(), DriveCommand::kDisable);
  EXPECT_EQ(r.health.disabled, 8);
  EXPECT_EQ(r.health.enabled, 0);
  EXPECT_EQ(rig.drives.command(), DriveCommand::kDisable);
}

TEST(WinchDrives, BeforeStartUpNothingIsFreshAndNothingIsSent) {
  Rig rig;
  const std::uint64_t cycles = rig.master.statistics().cycles;
  const DrivesReading& r = rig.drives.read(rig.net.now_ns() + kMs);
  EXPECT_FALSE(rig.drives.configured());
  EXPECT_EQ(r.winches.fresh, 0);
  EXPECT_FALSE(r.complete);
  EXPECT_EQ(rig.master.statistics().cycles, cycles);  // no SYNC
}

}  // namespace
}  // namespace cablecue::drivers
