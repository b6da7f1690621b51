// CANopen master against eight emulated drives on the fake bus: start-up, enable/run/disable,
// malformed frames, heartbeat loss, EMCY, SDO timeout and abort, frame loss, bus-off, full queues,
// late TPDOs, sensor range checks, and no allocation in the per-cycle calls.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <memory>
#include <new>
#include <string>
#include <vector>

#include "../support/allocation_counter.hpp"
#include "cablecue/model/winch.hpp"
#include "cablecue/drivers/canopen_master.hpp"
#include "cablecue/emulation/drive_emulator.hpp"
#include "cablecue/emulation/fake_can_bus.hpp"

namespace cablecue::drivers {
namespace {

using emulation::DriveEvent;
using emulation::EmulatedDrive;
using emulation::FakeCanBus;
using emulation::FakeCanNetwork;
using emulation::SafetyStop;

constexpr std::int64_t kMs = 1'000'000;
constexpr std::int64_t kCycle = 50 * kMs;

/// The master and eight emulated drives that start with their factory PDO layout (not the one
/// of can.yaml): every test proves that start_up() configures them.
class MasterRig {
 public:
  explicit MasterRig(const CanSettings& s = CanSettings{},
                     const emulation::DriveOptions& options = emulation::DriveOptions{})
      : settings(s),
        master_bus(net.add_endpoint()),
        injector(net.add_endpoint()),
        master(master_bus, settings) {
    net.set_delay_ns(100'000);
    for (std::uint8_t id : settings.node_ids) {
      FakeCanBus& bus = net.add_endpoint();
      drives.push_back(
          std::make_unique<EmulatedDrive>(bus, settings, id, WinchParameters{}, options));
      EmulatedDrive* d = drives.back().get();
      const int cable = static_cast<int>(drives.size()) - 1;
      bus.set_handler([this, d, cable](const CanFrame& f) {
        if (d->handle(f, net.now_ns()) == DriveEvent::kSync)
          d->send_tpdos(measure(*d, cable), cable);
      });
    }
    net.add_ticker([this](std::int64_t t) {
      for (auto& d : drives) d->update(t);
    });
    for (auto& d : drives) d->power_on(0);
  }

  /// What drive `d` (cable `cable`) measures, in SI: its node id and the cycle in counts and
  /// counts/s, its own torque, the rig's force plus the node id.
  const WinchMeasurements& measure(const EmulatedDrive& d, int c) {
    const double count = motor_angle_per_count(WinchParameters{});
    measured.motor_angle(c) =
        (1000.0 * d.node_id() + static_cast<double>(master.statistics().cycles)) * count;
    measured.motor_velocity(c) = -10.0 * d.node_id() * count;
    measured.motor_torque(c) = d.motor_torque();
    measured.cable_force(c) = force_N + d.node_id();
    return measured;
  }

  CollectResult cycle(const std::vector<double>& torques) {
    const std::int64_t t0 = net.now_ns();
    master.begin_cycle();
    const CollectResult r = master.collect(t0 + settings.tpdo_window_us * 1000);
    master.send_setpoints(torques);
    net.advance_to(t0 + kCycle);
    return r;
  }

  void start_and_enable() {
    ASSERT_EQ(master.start_up().status, StartUpStatus::kOk);
    master.request_enable();
    for (int k = 0; k < 6 && !master.all_in(cia402::State::kOperationEnabled); ++k) cycle(zeros);
    ASSERT_TRUE(master.all_in(cia402::State::kOperationEnabled));
  }

  CanSettings settings;
  FakeCanNetwork net{4096};
  FakeCanBus& master_bus;
  FakeCanBus& injector;  ///< sends hand-made frames
  CanopenMaster master;
  std::vector<std::unique_ptr<EmulatedDrive>> drives;
  std::vector<double> zeros = std::vector<double>(8, 0.0);
  double force_N = 5000.0;
  WinchMeasurements measured;
};

TEST(CanopenMaster, StartUpConfiguresEveryDrive) {
  MasterRig rig;
  const StartUpResult r = rig.master.start_up();
  ASSERT_EQ(r.status, StartUpStatus::kOk) << to_string(r.status) << " node " << int(r.node_id);
  for (std::size_t i = 0; i < 8; ++i) {
    EXPECT_EQ(rig.drives[i]->mode_of_operation(), 10);
    EXPECT_EQ(rig.drives[i]->nmt(), canopen::NmtState::kOperational);
    EXPECT_EQ(rig.master.node(i).rated_torque_mNm, 150000u);
    EXPECT_TRUE(rig.master.node(i).boot_up_seen);
    // Identity 4; device name 4 (20 bytes: initiate and 3 segments); TPDO1 (valid at the factory, 3
    // entries) 15; TPDO2 (not valid, 2 entries) 12; RPDO1 (valid, 2 entries) 13; TPDO3/4, RPDO2 … 4
    // read 5; heartbeats, mode, display and rated torque 8.
    EXPECT_EQ(rig.drives[i]->statistics().sdo_requests, 61u);
    EXPECT_EQ(rig.master.device_name(i), "cablecue winch drive");
    EXPECT_EQ(rig.drives[i]->statistics().sdo_aborts, 0u);
  }
}

TEST(CanopenMaster, FactoryLayoutDrivesAreConfiguredAndTheirTpdosCarryWhatCanYamlSays) {
  MasterRig rig;
  EXPECT_EQ(rig.drives[0]->tpdo(0).count, 2u);  // the factory layout
  EXPECT_FALSE(rig.drives[0]->tpdo(1).valid());
  ASSERT_EQ(rig.master.start_up().status, StartUpStatus::kOk);
  for (std::size_t i = 0; i < 8; ++i) {
    const EmulatedDrive& d = *rig.drives[i];
    const std::uint8_t id = d.node_id();
    EXPECT_EQ(d.tpdo(0).cob_id, rig.settings.tpdo1.cob_id(id));
    EXPECT_EQ(d.tpdo(0).count, rig.settings.tpdo1.fields.size());
    EXPECT_EQ(d.tpdo(1).cob_id, rig.settings.tpdo2.cob_id(id));
    EXPECT_EQ(d.tpdo(1).entries[1], canopen::od::mapping_entry(0x2000, 0, 32));
    EXPECT_EQ(d.rpdo(0).count, rig.settings.rpdo1.fields.size());
    EXPECT_EQ(d.rpdo(0).transmission_type, 255);
    EXPECT_EQ(d.tpdo(1).transmission_type, 1);
    EXPECT_EQ(d.heartbeat_producer_ms(), rig.settings.heartbeat_producer_ms);
    EXPECT_EQ(rig.master.node(i).identity[0], emulation::DriveIdentity{}.vendor_id);
    EXPECT_EQ(rig.master.node(i).identity[3], id);
  }
  rig.cycle(rig.zeros);
  const CollectResult r = rig.cycle(rig.zeros);
  EXPECT_TRUE(r.complete);
  for (std::size_t i = 0; i < 8; ++i) {
    const DriveFeedback& fb = rig.master.feedback(i);
    const double id = rig.drives[i]->node_id();
    EXPECT_TRUE(fb.tpdo1_fresh && fb.tpdo2_fresh);
    EXPECT_DOUBLE_EQ(fb.velocity_counts_s, -10.0 * id);     // TPDO2, not valid at the factory
    EXPECT_NEAR(fb.cable_force_N, rig.force_N + id, 0.05);  // load cell, 0.1 N
    EXPECT_EQ(fb.state, cia402::State::kSwitchOnDisabled);
  }
  EXPECT_EQ(rig.master.fault_mask(), 0u);
}

TEST(CanopenMaster, ADriveThatRefusesAMappingEntryFailsStartUpNamingNodeObjectAndAbort) {
  MasterRig rig;
  rig.drives[2]->set_not_mappable(0x2000, 0);
  const StartUpResult r = rig.master.start_up();
  EXPECT_EQ(r.status, StartUpStatus::kSdoFailed);
  EXPECT_EQ(r.node_id, 3);
  EXPECT_EQ(r.index, 0x1A01);
  EXPECT_EQ(r.subindex, 2);
  EXPECT_TRUE(r.write);
  EXPECT_EQ(r.sdo, SdoStatus::kAborted);
  EXPECT_EQ(r.abort_code, canopen::sdo_abort::kNotMappable);
  EXPECT_EQ(describe(r),
            "node 3: SDO write 0x1A01:02 aborted 0x06040041 (object cannot be mapped to the PDO)");
  EXPECT_NE(rig.drives[2]->nmt(), canopen::NmtState::kOperational);
}

TEST(CanopenMaster, IdentityMismatchFailsStartUpNamingNodeObjectExpectedAndGot) {
  const emulation::DriveIdentity factory;
  CanSettings s;
  s.identity.vendor_id = factory.vendor_id;
  s.identity.product_code = factory.product_code;
  s.identity.revision = factory.revision;
  {
    MasterRig rig(s);
    EXPECT_EQ(rig.master.start_up().status, StartUpStatus::kOk);
  }
  s.identity.revision = 0x00020000;
  MasterRig rig(s);
  const StartUpResult r = rig.master.start_up();
  EXPECT_EQ(r.status, StartUpStatus::kIdentityMismatch);
  EXPECT_EQ(r.node_id, 1);
  EXPECT_EQ(r.index, 0x1018);
  EXPECT_EQ(r.subindex, 3);
  EXPECT_EQ(r.expected, 0x00020000u);
  EXPECT_EQ(r.got, factory.revision);
  EXPECT_EQ(describe(r),
            "node 1: identity 0x1018:03 (revision) expected 0x00020000, got 0x00010000");
  // Nothing was configured on the wrong drive.
  EXPECT_EQ(rig.drives[0]->tpdo(0).count, 2u);
  EXPECT_EQ(rig.drives[0]->nmt(), canopen::NmtState::kPreOperational);
}

TEST(CanopenMaster, ReadBackMismatchFailsStartUpNamingNodeObjectExpectedAndGot) {
  MasterRig rig;
  rig.drives[4]->set_write_corruption(canopen::od::kProducerHeartbeatTime, 0, 99);
  StartUpResult r = rig.master.start_up();
  EXPECT_EQ(r.status, StartUpStatus::kVerifyFailed);
  EXPECT_EQ(r.node_id, 5);
  EXPECT_EQ(r.index, 0x1017);
  EXPECT_EQ(r.subindex, 0);
  EXPECT_EQ(r.expected, rig.settings.heartbeat_producer_ms);
  EXPECT_EQ(r.got, 99u);
  EXPECT_EQ(describe(r), "node 5: 0x1017:00 read back 0x00000063, written 0x00000064");
  // A mapping entry as well.
  MasterRig rig2;
  rig2.drives[7]->set_write_corruption(0x1A00, 3, canopen::od::mapping_entry(0x6077, 0, 8));
  r = rig2.master.start_up();
  EXPECT_EQ(r.status, StartUpStatus::kVerifyFailed);
  EXPECT_EQ(r.node_id, 8);
  EXPECT_EQ(r.index, 0x1A00);
  EXPECT_EQ(r.subindex, 3);
  EXPECT_EQ(r.expected, 0x60770010u);
  EXPECT_EQ(r.got, 0x60770008u);
}

// An answer lost on the wire after the drive carried the write out: the master's retry meets a
// drive that may refuse the repeat (a PDO's COB-ID written while the PDO is valid, abort
// 0x06090030). What the drive holds decides: it is read back, and it is what was written.
// (Seen in hil_loss under UML with 5 % of the drives' frames lost from power-on.)
TEST(CanopenMaster, ARetriedWriteRefusedBecauseTheFirstTookEffectIsNotAFailure) {
  MasterRig rig;
  rig.drives[7]->lose_write_answer_once(0x1800, 1);  // the first 0x1800:01 write: the disable
  rig.drives[5]->lose_write_answer_once(0x1801, 1);
  StartUpResult r = rig.master.start_up();
  ASSERT_EQ(r.status, StartUpStatus::kOk) << describe(r);
  // The enable write of TPDO1 (its second 0x1800:01 write), answered late by a refusal.
  MasterRig rig2;
  rig2.master.start_up();
  for (auto& d : rig2.drives) d->lose_write_answer_once(0x1800, 1);
  r = rig2.master.start_up();  // again: the drives reset to their factory layout
  ASSERT_EQ(r.status, StartUpStatus::kOk) << describe(r);
  for (const auto& d : rig2.drives) EXPECT_TRUE(d->tpdo(0).valid());
}

// An SDO answer that names another object (an abort of an earlier transfer arriving late, a
// foreign frame) is not the answer to the request in flight: it is counted and the master waits
// on for the real one.
TEST(CanopenMaster, AnAnswerForAnotherObjectIsNotTheAnswer) {
  MasterRig rig;
  rig.drives[7]->send_stale_abort_once(0x1800, 1);
  rig.drives[2]->send_stale_abort_once(0x6061, 0);
  const StartUpResult r = rig.master.start_up();
  ASSERT_EQ(r.status, StartUpStatus::kOk) << describe(r);
  EXPECT_EQ(rig.master.statistics().sdo_stale_answers, 2u);
  EXPECT_EQ(rig.master.statistics().sdo_aborts, 0u);
}

TEST(CanopenMaster, PdoTimingWhereGivenIsWrittenWhileDisabledAndReadBack) {
  CanSettings s;
  s.tpdo1.inhibit_time_100us = 10;
  s.tpdo2.event_timer_ms = 20;
  s.rpdo1.event_timer_ms = 300;
  {
    MasterRig rig(s);
    const StartUpResult r = rig.master.start_up();
    ASSERT_EQ(r.status, StartUpStatus::kOk) << describe(r);
    for (const auto& d : rig.drives) {
      EXPECT_EQ(d->tpdo(0).inhibit_time_100us, 10u);
      EXPECT_EQ(d->tpdo(0).event_timer_ms, 0u);  // absent: not written
      EXPECT_EQ(d->tpdo(1).inhibit_time_100us, 0u);
      EXPECT_EQ(d->tpdo(1).event_timer_ms, 20u);
      EXPECT_EQ(d->rpdo(0).event_timer_ms, 300u);
      EXPECT_TRUE(d->tpdo(0).valid() && d->tpdo(1).valid() && d->rpdo(0).valid());
      // 61 (the default) + 3 written + 3 read back.
      EXPECT_EQ(d->statistics().sdo_requests, 67u);
      EXPECT_EQ(d->statistics().sdo_aborts, 0u);
    }
  }
  MasterRig rig(s);
  rig.drives[1]->set_write_corruption(0x1800, 3, 11);
  const StartUpResult r = rig.master.start_up();
  EXPECT_EQ(r.status, StartUpStatus::kVerifyFailed);
  EXPECT_EQ(r.node_id, 2);
  EXPECT_EQ(r.index, 0x1800);
  EXPECT_EQ(r.subindex, 3);
  EXPECT_EQ(r.expected, 10u);
  EXPECT_EQ(r.got, 11u);
}

TEST(CanopenMaster, TheDrivesRpdoTimeoutIsWrittenToTheConfiguredObjectAndReadBack) {
  CanSettings s;
  s.drive_rpdo_timeout_ms = 300;
  s.drive_rpdo_timeout_object =
      DriveObjectAddress{EmulatedDrive::kRpdoTimeoutIndex, EmulatedDrive::kRpdoTimeoutSubindex, 2};
  {
    MasterRig rig(s);
    const StartUpResult r = rig.master.start_up();
    ASSERT_EQ(r.status, StartUpStatus::kOk) << describe(r);
    for (const auto& d : rig.drives) {
      EXPECT_EQ(d->rpdo_timeout_ms(), 300u);
      EXPECT_EQ(d->statistics().sdo_requests, 63u);  // written and read back
    }
  }
  {
    MasterRig rig(s);
    rig.drives[6]->set_write_corruption(EmulatedDrive::kRpdoTimeoutIndex,
                                        EmulatedDrive::kRpdoTimeoutSubindex, 1000);
    const StartUpResult r = rig.master.start_up();
    EXPECT_EQ(r.status, StartUpStatus::kVerifyFailed);
    EXPECT_EQ(r.node_id, 7);
    EXPECT_EQ(r.index, 0x2000);
    EXPECT_EQ(r.subindex, 1);
    EXPECT_EQ(r.expected, 300u);
    EXPECT_EQ(r.got, 1000u);
  }
  // A drive that has no such object: the abort names it.
  s.drive_rpdo_timeout_object = DriveObjectAddress{0x2300, 0, 2};
  MasterRig rig(s);
  const StartUpResult r = rig.master.start_up();
  EXPECT_EQ(r.status, StartUpStatus::kSdoFailed);
  EXPECT_EQ(r.abort_code, canopen::sdo_abort::kNoObject);
  EXPECT_EQ(describe(r).rfind("node 1: SDO write 0x2300:00 aborted 0x06020000", 0), 0u)
      << describe(r);
}

TEST(CanopenMaster, VendorObjectsAreWrittenInOrderToTheirNodesAndReadBack) {
  CanSettings s;
  s.drive_objects.push_back(DriveObject{{0x2100, 1, 4}, 0x12345678, {}});
  s.drive_objects.push_back(DriveObject{{0x2101, 0, 1}, 0xAB, {3, 5}});
  s.drive_objects.push_back(DriveObject{{0x2100, 1, 4}, 0x0000BEEF, {8}});  // later wins
  {
    MasterRig rig(s);
    const StartUpResult r = rig.master.start_up();
    ASSERT_EQ(r.status, StartUpStatus::kOk) << describe(r);
    for (const auto& d : rig.drives) {
      const std::uint8_t id = d->node_id();
      EXPECT_EQ(d->vendor_object(0x2100, 1), id == 8 ? 0xBEEFu : 0x12345678u);
      EXPECT_EQ(d->vendor_object(0x2101, 0), id == 3 || id == 5 ? 0xABu : 0u);
      const std::uint32_t objects = 1 + (id == 3 || id == 5) + (id == 8);
      EXPECT_EQ(d->statistics().sdo_requests, 61u + 2 * objects);
    }
  }
  {
    MasterRig rig(s);
    rig.drives[4]->set_write_corruption(0x2101, 0, 0xAC);
    const StartUpResult r = rig.master.start_up();
    EXPECT_EQ(r.status, StartUpStatus::kVerifyFailed);
    EXPECT_EQ(r.node_id, 5);
    EXPECT_EQ(r.index, 0x2101);
    EXPECT_EQ(r.subindex, 0);
    EXPECT_EQ(r.expected, 0xABu);
    EXPECT_EQ(r.got, 0xACu);
    EXPECT_EQ(describe(r), "node 5: 0x2101:00 read back 0x000000AC, written 0x000000AB");
  }
  // Outside the drive's manufacturer area: the drive aborts, the object is named.
  s.drive_objects.push_back(DriveObject{{0x2400, 2, 2}, 7, {}});
  MasterRig rig(s);
  const StartUpResult r = rig.master.start_up();
  EXPECT_EQ(r.status, StartUpStatus::kSdoFailed);
  EXPECT_EQ(r.node_id, 1);
  EXPECT_EQ(r.index, 0x2400);
  EXPECT_EQ(r.subindex, 2);
  EXPECT_TRUE(r.write);
  EXPECT_EQ(r.abort_code, canopen::sdo_abort::kNoObject);
}

TEST(CanopenMaster, ARebootedDriveNeedsTheConfigurationAgain) {
  MasterRig rig;
  rig.start_and_enable();
  rig.master.send_nmt(canopen::NmtCommand::kResetNode, 4);
  rig.net.advance_to(rig.net.now_ns() + 5 * kMs);
  EXPECT_FALSE(rig.drives[3]->tpdo(1).valid());  // factory layout again
  EXPECT_EQ(rig.drives[3]->tpdo(0).count, 2u);
  for (int k = 0; k < 4; ++k) rig.cycle(rig.zeros);
  EXPECT_TRUE(rig.master.node(3).rebooted);
  EXPECT_TRUE(rig.master.any_rebooted());
  EXPECT_NE(rig.master.fault_mask() & (1u << 3), 0u);
  EXPECT_FALSE(rig.master.feedback(3).tpdo2_fresh);
  // Restarted, it has reported no power state since: not its old "operation enabled".
  EXPECT_EQ(rig.master.feedback(3).state, cia402::State::kUnknown);
  rig.master.request_disable();
  for (int k = 0; k < 4; ++k) rig.cycle(rig.zeros);
  ASSERT_EQ(rig.master.start_up().status, StartUpStatus::kOk);
  EXPECT_TRUE(rig.drives[3]->tpdo(1).valid());
  EXPECT_EQ(rig.drives[3]->tpdo(0).count, 3u);
  EXPECT_FALSE(rig.master.any_rebooted());
  rig.cycle(rig.zeros);
  EXPECT_TRUE(rig.cycle(rig.zeros).complete);
  EXPECT_EQ(rig.master.fault_mask(), 0u);
}

TEST(CanopenMaster, StringObjectsAreReadExpeditedOrSegmented) {
  emulation::DriveOptions o;
  o.identity.device_name = "Winch drive WD-400 rev B, cable";  // 31 bytes: 5 segments
  MasterRig rig(CanSettings{}, o);
  rig.net.advance_to(10 * kMs);
  std::string name;
  ASSERT_EQ(rig.master.sdo_read_string(2, canopen::od::kDeviceName, 0, name), SdoStatus::kOk);
  EXPECT_EQ(name, o.identity.device_name);
  EXPECT_EQ(rig.drives[1]->statistics().sdo_requests, 6u);
  // Another object after it: the segmented transfer ended cleanly.
  std::uint32_t v = 0;
  EXPECT_EQ(rig.master.sdo_read(2, 0x6076, 0, v), SdoStatus::kOk);
  EXPECT_EQ(v, 150000u);
  // A string that fits an expedited transfer.
  emulation::DriveOptions shorter;
  shorter.identity.device_name = "WD4";
  MasterRig rig2(CanSettings{}, shorter);
  rig2.net.advance_to(10 * kMs);
  ASSERT_EQ(rig2.master.sdo_read_string(1, canopen::od::kDeviceName, 0, name), SdoStatus::kOk);
  EXPECT_EQ(name, "WD4");
  std::uint32_t abort = 0;
  EXPECT_EQ(rig2.master.sdo_read_string(1, 0x2222, 0, name, &abort), SdoStatus::kAborted);
  EXPECT_EQ(abort, canopen::sdo_abort::kNoObject);
}

TEST(CanopenMaster, StartUpDurationOfEightFactoryDrivesIsPrinted) {
  MasterRig rig;
  const std::int64_t t0 = rig.net.now_ns();
  ASSERT_EQ(rig.master.start_up().status, StartUpStatus::kOk);
  const double ms = static_cast<double>(rig.net.now_ns() - t0) * 1e-6;
  std::uint64_t sdos = 0;
  for (const auto& d : rig.drives) sdos += d->statistics().sdo_requests;
  std::printf(
      "start-up of 8 factory-layout drives on the fake bus (0.1 ms latency): %.1f ms "
      "simulated, %llu SDO transfers\n",
      ms, static_cast<unsigned long long>(sdos));
  RecordProperty("start_up_ms", std::to_string(ms));
  EXPECT_GT(ms, 0.0);
}

TEST(CanopenMaster, EnablesWithPreloadedZeroTorqueRunsAndDisables) {
  MasterRig rig;
  ASSERT_EQ(rig.master.start_up().status, StartUpStatus::kOk);
  rig.master.request_enable();
  const std::vector<double> torques{100, 200, 300, 400, 500, 600, 700, 800};
  int cycles = 0;
  while (!rig.master.all_in(cia402::State::kOperationEnabled) && cycles < 10) {
    // The daemon may already send non-zero setpoints: they must not reach a drive not enabled.
    rig.cycle(torques);
    ++cycles;
    for (auto& d : rig.drives) {
      if (d->state() != cia402::State::kOperationEnabled) {
        EXPECT_EQ(d->torque_permille(), 0.0);
      }
    }
  }
  // SYNC → statusword "switch on disabled" is seen in cycle 1; three transitions follow, and the
  // last one is visible in the TPDO of cycle 4.
  EXPECT_EQ(cycles, 4);
  for (auto& d : rig.drives) EXPECT_EQ(d->statistics().safety_stops, 0u);
  for (int k = 0; k < 20; ++k) {
    const CollectResult r = rig.cycle(torques);
    EXPECT_TRUE(r.complete);
    EXPECT_EQ(r.missing_tpdo1 | r.missing_tpdo2, 0u);
    EXPECT_EQ(r.received, 16u);
  }
  for (std::size_t i = 0; i < 8; ++i) {
    EXPECT_EQ(rig.drives[i]->torque_permille(), torques[i]);
    EXPECT_EQ(rig.master.node(i).last_target_torque, static_cast<std::int16_t>(torques[i]));
    EXPECT_EQ(rig.master.feedback(i).torque_actual_permille, torques[i]);
    EXPECT_EQ(rig.master.feedback(i).velocity_counts_s, -10.0 * static_cast<double>(i + 1));
    EXPECT_NEAR(rig.master.feedback(i).cable_force_N, 5000.0 + static_cast<double>(i + 1), 0.05);
  }
  rig.master.request_disable();
  for (int k = 0; k < 4; ++k) rig.cycle(torques);
  for (auto& d : rig.drives) {
    EXPECT_EQ(d->state(), cia402::State::kSwitchOnDisabled);
    EXPECT_EQ(d->torque_permille(), 0.0);
  }
  EXPECT_EQ(rig.master.fault_mask(), 0u);
}

TEST(CanopenMaster, MalformedAndUnknownFramesAreCountedAndIgnored) {
  MasterRig rig;
  rig.start_and_enable();
  rig.cycle(rig.zeros);
  const double position = rig.master.feedback(0).position_counts;
  const auto before = rig.master.statistics();
  CanFrame short_tpdo;
  short_tpdo.id = 0x181;
  short_tpdo.len = 6;
  CanFrame unknown;
  unknown.id = 0x123;
  unknown.len = 8;
  CanFrame long_heartbeat;
  long_heartbeat.id = 0x702;
  long_heartbeat.len = 2;
  CanFrame short_emcy;
  short_emcy.id = 0x083;
  short_emcy.len = 3;
  for (const CanFrame& f : {short_tpdo, unknown, long_heartbeat, short_emcy})
    ASSERT_EQ(rig.injector.send(f), SendResult::kSent);
  rig.net.advance_to(rig.net.now_ns() + kMs);
  rig.master.begin_cycle();
  const CollectResult r = rig.master.collect(rig.net.now_ns() + 5 * kMs);
  EXPECT_EQ(rig.master.statistics().malformed_frames - before.malformed_frames, 3u);
  EXPECT_EQ(rig.master.statistics().unknown_frames - before.unknown_frames, 1u);
  EXPECT_TRUE(r.complete);
  EXPECT_EQ(rig.master.node(2).emcy_count, 0u);
  EXPECT_NE(rig.master.feedback(0).position_counts, 0.0);
  EXPECT_GT(rig.master.feedback(0).position_counts, position);  // the real TPDO won
}

TEST(CanopenMaster, HeartbeatLossDetectedWithinTimeoutAndDriveQuickStops) {
  MasterRig rig;
  rig.start_and_enable();
  for (int k = 0; k < 5; ++k) rig.cycle(rig.zeros);
  EXPECT_FALSE(rig.master.node(2).heartbeat_lost);
  const std::int64_t silent_since = rig.net.now_ns();
  rig.drives[2]->set_silent(true);
  std::int64_t detected = 0;
  for (int k = 0; k < 20 && detected == 0; ++k) {
    const CollectResult r = rig.cycle(rig.zeros);
    EXPECT_EQ(r.missing_tpdo1, 1u << 2);
    if (rig.master.node(2).heartbeat_lost) detected = rig.net.now_ns();
  }
  ASSERT_NE(detected, 0);
  // Last heartbeat at most one producer period before silence; detection at a cycle boundary.
  EXPECT_LE(
      detected - silent_since,
      (rig.settings.heartbeat_consumer_ms + rig.settings.heartbeat_producer_ms) * kMs + kCycle);
  EXPECT_TRUE(rig.master.node(2).pdo_timeout);
  EXPECT_EQ(rig.master.fault_mask(), 1u << 2);
  EXPECT_EQ(rig.master.node(2).heartbeat_timeouts, 1u);
  // The unplugged drive hears neither RPDOs nor master heartbeats and stopped by itself.
  EXPECT_NE(rig.drives[2]->safety_stop(), SafetyStop::kNone);
  EXPECT_EQ(rig.drives[2]->state(), cia402::State::kQuickStopActive);
  EXPECT_TRUE(rig.drives[2]->brake_engaged());
  EXPECT_EQ(rig.drives[3]->safety_stop(), SafetyStop::kNone);
}

// Heartbeats of drive 2 made by hand: one at `first`, then every producer period, the ones in
// `lost` not sent, each sent `late` after its due time. Returns whether the master declared the
// heartbeat lost by the time the last one is due plus a cycle.
bool heartbeat_lost_with(MasterRig& rig, const std::vector<int>& lost, std::int64_t late) {
  rig.drives[2]->set_heartbeat_muted(true);
  const std::uint8_t node = rig.settings.node_ids[2];
  const std::int64_t period = rig.settings.heartbeat_producer_ms * kMs;
  // Off the cycle grid, so that a cycle's check falls between a due time and a late arrival.
  const std::int64_t first = rig.net.now_ns() + 10 * kMs;
  std::vector<std::int64_t> sends;
  for (int k = 0; k <= static_cast<int>(lost.size()) + 1; ++k)
    if (std::find(lost.begin(), lost.end(), k) == lost.end())
      sends.push_back(first + k * period + (k == 0 ? 0 : late));
  std::size_t next = 0;
  bool detected = false;
  while (next < sends.size() || rig.net.now_ns() < sends.back() + kCycle) {
    const std::int64_t t0 = rig.net.now_ns();
    rig.master.begin_cycle();
    rig.master.collect(t0 + rig.settings.tpdo_window_us * 1000);
    rig.master.send_setpoints(rig.zeros);
    detected = detected || rig.master.node(2).heartbeat_lost;
    for (; next < sends.size() && sends[next] < t0 + kCycle; ++next) {
      rig.net.advance_to(sends[next]);
      EXPECT_EQ(rig.injector.send(canopen::make_heartbeat(rig.settings.heartbeat_cob_id_base, node,
                                                          canopen::NmtState::kOperational)),
                SendResult::kSent);
    }
    rig.net.advance_to(t0 + kCycle);
  }
  return detected;
}

TEST(CanopenMaster, HeartbeatSupervisionToleratesAsManyLostFramesAsThePdoSupervision) {
  // A TPDO may be lost missing_pdo_fault_count − 1 = 2 windows in a row without a fault. The
  // heartbeat consumer time tolerates the same two heartbeats in a row, with up to half a
  // producer period of lateness on the next; the third lost in a row is a loss. (At 300 ms over
  // a 100 ms producer, two lost heartbeats were a fault whenever the next was a little late:
  // the emulated drives' 5 % frame loss tripped it in one ride in a few.)
  const CanSettings defaults;
  ASSERT_EQ(defaults.missing_pdo_fault_count, 3u);
  {
    MasterRig rig;
    rig.start_and_enable();
    EXPECT_FALSE(heartbeat_lost_with(rig, {1, 2}, 45 * kMs));
    EXPECT_EQ(rig.master.node(2).heartbeat_timeouts, 0u);
  }
  {
    MasterRig rig;
    rig.start_and_enable();
    EXPECT_TRUE(heartbeat_lost_with(rig, {1, 2, 3}, 0));
    EXPECT_EQ(rig.master.node(2).heartbeat_timeouts, 1u);
  }
}

TEST(CanopenMaster, QuickStopReachesADriveWhoseTpdosAreLost) {
  MasterRig rig;
  rig.start_and_enable();
  rig.cycle(rig.zeros);
  rig.drives[2]->set_tpdos_muted(true);  // hears everything, sends no statusword
  for (std::uint32_t k = 0; k < rig.settings.missing_pdo_fault_count; ++k) rig.cycle(rig.zeros);
  EXPECT_TRUE(rig.master.node(2).pdo_timeout);
  EXPECT_FALSE(rig.master.node(2).heartbeat_lost);
  rig.master.request_quick_stop();
  rig.cycle(rig.zeros);
  rig.cycle(rig.zeros);
  // Its state is unknown to the master, yet it is commanded to stop: brake closed, not left
  // enabled at zero torque (and by its own watchdog it would not stop: RPDOs keep coming).
  EXPECT_EQ(rig.drives[2]->state(), cia402::State::kQuickStopActive);
  EXPECT_TRUE(rig.drives[2]->brake_engaged());
  EXPECT_EQ(rig.drives[2]->safety_stop(), SafetyStop::kNone);
  EXPECT_EQ(rig.drives[3]->state(), cia402::State::kQuickStopActive);
  // Disabling works the same way.
  rig.master.request_disable();
  rig.cycle(rig.zeros);
  EXPECT_EQ(rig.drives[2]->state(), cia402::State::kSwitchOnDisabled);
}

TEST(CanopenMaster, DrivesQuickStopWhenMasterFallsSilent) {
  MasterRig rig;
  rig.start_and_enable();
  rig.cycle(rig.zeros);
  const std::int64_t last = rig.net.now_ns();
  rig.net.advance_to(last + 400 * kMs);  // the master sends nothing any more
  for (auto& d : rig.drives) {
    EXPECT_EQ(d->state(), cia402::State::kQuickStopActive);
    EXPECT_EQ(d->safety_stop(), SafetyStop::kRpdoTimeout);  // 250 ms < 350 ms heartbeat timeout
    EXPECT_LE(d->safety_stop_time_ns() - last, 300 * kMs);
  }
}

TEST(CanopenMaster, EmcyReportedWithCodeAndFaultResetRecovers) {
  MasterRig rig;
  rig.start_and_enable();
  rig.drives[4]->inject_fault(canopen::emcy_code::kOverCurrent, rig.net.now_ns());
  rig.cycle(rig.zeros);
  rig.cycle(rig.zeros);
  const NodeStatus& n = rig.master.node(4);
  EXPECT_TRUE(n.emcy_active);
  EXPECT_EQ(n.last_emcy.error_code, 0x2310);
  EXPECT_EQ(n.last_emcy.error_register, 0x01);
  EXPECT_EQ(rig.master.feedback(4).state, cia402::State::kFault);
  EXPECT_EQ(rig.master.fault_mask(), 1u << 4);
  rig.master.request_fault_reset();
  for (int k = 0; k < 8; ++k) rig.cycle(rig.zeros);
  // Reset, but not stepped back up under the old enable: that takes a new one.
  EXPECT_NE(rig.drives[4]->state(), cia402::State::kOperationEnabled);
  EXPECT_NE(rig.drives[4]->state(), cia402::State::kFault);
  rig.master.request_enable();
  for (int k = 0; k < 8; ++k) rig.cycle(rig.zeros);
  EXPECT_EQ(rig.drives[4]->state(), cia402::State::kOperationEnabled);
  EXPECT_EQ(n.last_emcy.error_code, 0x0000);  // error reset EMCY
  EXPECT_FALSE(n.emcy_active);
  EXPECT_EQ(rig.master.fault_mask(), 0u);
}

TEST(CanopenMaster, SdoTimeoutAndAbort) {
  MasterRig rig;
  rig.net.advance_to(10 * kMs);  // boot-ups of the power-on are queued at the master by now
  rig.drives[1]->set_silent(true);
  const StartUpResult r = rig.master.start_up();
  EXPECT_EQ(r.status, StartUpStatus::kBootTimeout);
  EXPECT_EQ(r.node_id, 2);
  std::uint32_t value = 0;
  const std::int64_t t0 = rig.net.now_ns();
  EXPECT_EQ(rig.master.sdo_read(2, 0x6076, 0, value), SdoStatus::kTimeout);
  EXPECT_EQ(rig.master.statistics().sdo_timeouts, rig.settings.sdo_retries + 1);
  EXPECT_GE(rig.net.now_ns() - t0, static_cast<std::int64_t>((rig.settings.sdo_retries + 1) *
                                                             rig.settings.sdo_timeout_ms) *
                                       kMs);
  std::uint32_t abort = 0;
  EXPECT_EQ(rig.master.sdo_read(1, 0x2222, 0, value, &abort), SdoStatus::kAborted);
  EXPECT_EQ(abort, canopen::sdo_abort::kNoObject);
  EXPECT_EQ(rig.master.sdo_write(1, 0x6076, 0, 5, 4, &abort), SdoStatus::kAborted);
  EXPECT_EQ(abort, canopen::sdo_abort::kReadOnly);
  EXPECT_EQ(rig.master.sdo_write(1, 0x6060, 0, 3, 1, &abort), SdoStatus::kAborted);
  EXPECT_EQ(abort, canopen::sdo_abort::kValueRange);
  EXPECT_EQ(rig.master.sdo_read(1, 0x6076, 0, value), SdoStatus::kOk);
  EXPECT_EQ(value, 150000u);
}

TEST(CanopenMaster, FrameLossMissingCountsMatchInjectedLoss) {
  MasterRig rig;
  rig.start_and_enable();
  std::vector<NodeStatus> before;
  for (std::size_t i = 0; i < 8; ++i) before.push_back(rig.master.node(i));
  rig.net.set_loss_probability(0.05, 7);
  rig.net.reset_loss_counts();
  constexpr int kCycles = 200;
  for (int k = 0; k < kCycles; ++k) rig.cycle(rig.zeros);
  rig.net.set_loss_probability(0.0);
  const std::uint32_t lost_syncs = rig.net.lost_frames_with_id(0x080);
  std::uint64_t total_missing = 0;
  for (std::size_t i = 0; i < 8; ++i) {
    const std::uint8_t id = rig.settings.node_ids[i];
    const NodeStatus& n = rig.master.node(i);
    EXPECT_EQ(n.missing_tpdo1 - before[i].missing_tpdo1,
              rig.net.lost_frames_with_id(0x180 + id) + lost_syncs);
    EXPECT_EQ(n.missing_tpdo2 - before[i].missing_tpdo2,
              rig.net.lost_frames_with_id(0x280 + id) + lost_syncs);
    total_missing +=
        n.missing_tpdo1 + n.missing_tpdo2 - before[i].missing_tpdo1 - before[i].missing_tpdo2;
    EXPECT_EQ(rig.drives[i]->state(), cia402::State::kOperationEnabled);
  }
  // A TPDO is missing when it or its SYNC is lost: 1 − 0.95² = 9.75 % of 3200, σ ≈ 17 + SYNCs.
  EXPECT_GT(total_missing, 240u);
  EXPECT_LT(total_missing, 390u);
}

TEST(CanopenMaster, BusOffHoldsThroughAcceptedSendsUntilTheRestartReport) {
  MasterRig rig;
  rig.start_and_enable();
  // What the injector hears of the master (SYNC, RPDO1) from now on.
  const auto master_frames_heard = [&rig] {
    std::array<CanFrame, 64> heard;
    std::size_t count = 0;
    for (std::size_t n; (n = rig.injector.receive(rig.net.now_ns(), heard)) > 0;)
      for (std::size_t i = 0; i < n; ++i)
        count += heard[i].id == rig.settings.sync_cob_id ||
                 (heard[i].id & 0x780u) == rig.settings.rpdo1.cob_id_base;
    return count;
  };
  (void)master_frames_heard();
  const std::uint64_t accepted_before = rig.master_bus.statistics().tx_frames;
  rig.master_bus.go_bus_off();
  for (int k = 0; k < 3; ++k) {
    const CollectResult r = rig.cycle(rig.zeros);
    EXPECT_EQ(r.received, 0u) << "cycle " << k;
    EXPECT_EQ(rig.master_bus.state(), BusState::kBusOff) << "cycle " << k;
  }
  // The kernel accepted every SYNC and RPDO (nothing failed), none reached the drives.
  EXPECT_EQ(rig.master.statistics().sync_send_failures, 0u);
  EXPECT_EQ(rig.master.statistics().rpdo_send_failures, 0u);
  EXPECT_EQ(master_frames_heard(), 0u);
  const std::uint64_t accepted = rig.master_bus.statistics().tx_frames - accepted_before;
  EXPECT_GE(accepted, 3u * 9u);  // 3 × (SYNC + 8 RPDOs), and the master's heartbeats
  ASSERT_EQ(rig.master_bus.held_frames().size(), FakeCanBus::kTxQueueLength);
  const auto held = rig.master_bus.held_frames();
  EXPECT_TRUE(std::any_of(held.begin(), held.end(), [&](const CanFrame& f) {
    return f.id == rig.settings.sync_cob_id;
  }));
  EXPECT_EQ(rig.master_bus.statistics().bus_off, 1u);
  EXPECT_EQ(rig.master_bus.statistics().restarted, 0u);

  rig.master_bus.restart();
  EXPECT_EQ(rig.master_bus.state(), BusState::kBusOff);  // until the report is received
  const CollectResult after = rig.cycle(rig.zeros);
  EXPECT_TRUE(after.complete);
  EXPECT_EQ(rig.master_bus.state(), BusState::kActive);
  EXPECT_EQ(rig.master_bus.statistics().restarted, 1u);
  EXPECT_TRUE(rig.master_bus.held_frames().empty());
  EXPECT_EQ(rig.master_bus.discarded_frames(), accepted);  // none went out after the restart
}

TEST(CanopenMaster, FullTransmitQueueCountedNeverBlocks) {
  MasterRig rig;
  rig.start_and_enable();
  rig.master_bus.fail_next_sends(3);
  rig.cycle(rig.zeros);
  EXPECT_EQ(rig.master_bus.statistics().tx_queue_full, 3u);
  EXPECT_EQ(rig.master.statistics().sync_send_failures +
                rig.master.statistics().rpdo_send_failures +
                rig.master.statistics().heartbeat_send_failures,
            3u);
  EXPECT_EQ(rig.master_bus.state(), BusState::kActive);
}

TEST(CanopenMaster, LateTpdosAreCountedNotUsed) {
  MasterRig rig;
  rig.start_and_enable();
  rig.net.set_delay_ns(8 * kMs);  // beyond the 5 ms window
  const CollectResult r = rig.cycle(rig.zeros);
  EXPECT_EQ(r.received, 0u);
  EXPECT_EQ(r.missing_tpdo1, 0xFFu);
  rig.master.begin_cycle();
  EXPECT_EQ(rig.master.statistics().late_frames, 16u);
  EXPECT_EQ(rig.master.node(0).late_tpdos, 2u);  // TPDO1 and TPDO2
}

TEST(CanopenMaster, SetpointsValidated) {
  MasterRig rig;
  rig.start_and_enable();
  std::vector<double> t(8, 100.0);
  t[0] = std::numeric_limits<double>::quiet_NaN();
  t[1] = 5000.0;
  t[2] = -1e9;
  rig.cycle(t);
  rig.cycle(t);
  EXPECT_EQ(rig.drives[0]->torque_permille(), 0.0);
  EXPECT_EQ(rig.drives[1]->torque_permille(), 1500.0);
  EXPECT_EQ(rig.drives[2]->torque_permille(), -1500.0);
  EXPECT_EQ(rig.drives[3]->torque_permille(), 100.0);
  EXPECT_EQ(rig.master.statistics().setpoints_rejected, 2u);
  EXPECT_EQ(rig.master.statistics().setpoints_clipped, 4u);
  // Wrong number of setpoints: all zero.
  rig.cycle(std::vector<double>(3, 100.0));
  EXPECT_EQ(rig.drives[3]->torque_permille(), 0.0);
}

TEST(CanopenMaster, ImuPdosDecodedWithRangeCheck) {
  CanSettings s;
  s.imu.enabled = true;
  MasterRig rig(s);
  double az = -9.81;
  FakeCanBus& imu_bus = rig.net.add_endpoint();
  imu_bus.set_handler([&](const CanFrame& f) {
    if (f.id != 0x080 || f.len != 0) return;
    canopen::PdoValues v{};
    canopen::value(v, PdoSignal::kImuAccelZ) = az;
    canopen::value(v, PdoSignal::kImuGyroX) = 0.5;
    CanFrame out;
    canopen::encode_pdo(rig.settings.imu.accel, 0, v, out);
    (void)imu_bus.send(out);
    canopen::encode_pdo(rig.settings.imu.gyro, 0, v, out);
    (void)imu_bus.send(out);
  });
  rig.start_and_enable();
  CollectResult r = rig.cycle(rig.zeros);
  EXPECT_EQ(r.expected, 18u);
  EXPECT_TRUE(r.complete);
  EXPECT_NEAR(rig.master.imu().specific_force[2], -9.81, 1e-3);
  EXPECT_NEAR(rig.master.imu().angular_velocity[0], 0.5, 1e-4);
  EXPECT_TRUE(rig.master.imu().in_range);
  az = -31.0;
  rig.cycle(rig.zeros);
  EXPECT_FALSE(rig.master.imu().in_range);
}

TEST(CanopenMaster, PerCycleCallsDoNotAllocate) {
  MasterRig rig;
  rig.start_and_enable();
  const std::vector<double> torques(8, 250.0);
  rig.cycle(torques);
  std::size_t allocations = 0;
  {
    const cablecue::testing::AllocationCounter counter;
    for (int k = 0; k < 50; ++k) {
      const std::int64_t t0 = rig.net.now_ns();
      rig.master.begin_cycle();
      (void)rig.master.collect(t0 + 5 * kMs);
      rig.master.send_setpoints(torques);
      rig.net.advance_to(t0 + kCycle);
    }
    allocations = counter.count();
  }
  EXPECT_EQ(allocations, 0u);
  EXPECT_EQ(rig.drives[7]->torque_permille(), 250.0);
}

TEST(FakeCanBus, FlushPendingDropsFramesInFlight) {
  FakeCanNetwork net;
  FakeCanBus& a = net.add_endpoint();
  FakeCanBus& b = net.add_endpoint();
  net.set_delay_ns(10 * kMs);
  CanFrame f;
  f.id = 0x201;
  f.len = 4;
  ASSERT_EQ(a.send(f), SendResult::kSent);
  ASSERT_EQ(a.send(f), SendResult::kSent);
  a.flush_pending();
  EXPECT_EQ(a.statistics().flushed, 2u);
  std::array<CanFrame, 4> out;
  EXPECT_EQ(b.receive(20 * kMs, out), 0u);
  ASSERT_EQ(a.send(f), SendResult::kSent);
  EXPECT_EQ(b.receive(100 * kMs, out), 1u);
  EXPECT_EQ(out[0].timestamp_ns, 30 * kMs);
}

}  // namespace
}  // namespace cablecue::drivers
