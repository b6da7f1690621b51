// The emulated drive's CiA 301 object dictionary: its factory PDO layout (not can.yaml's), the
// mapping procedure it accepts and the aborts it gives for everything else, identity, and the
// factory layout restored by an NMT reset. The master serves as the SDO client.
#include <gtest/gtest.h>

#include <array>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "cablecue/drivers/canopen_master.hpp"
#include "cablecue/emulation/drive_emulator.hpp"
#include "cablecue/emulation/fake_can_bus.hpp"
#include "cablecue/model/winch.hpp"

namespace cablecue::emulation {
namespace {

using drivers::CanFrame;
using drivers::CanopenMaster;
using drivers::CanSettings;
using drivers::SdoStatus;
namespace od = drivers::canopen::od;
namespace sdo_abort = drivers::canopen::sdo_abort;
using od::mapping_entry;

constexpr std::uint8_t kNode = 1;

class DriveRig {
 public:
  explicit DriveRig(const DriveOptions& options = DriveOptions{}) : master(master_bus, settings()) {
    FakeCanBus& bus = net.add_endpoint();
    drive = std::make_unique<EmulatedDrive>(bus, settings(), kNode, WinchParameters{}, options);
    bus.set_handler([this](const CanFrame& f) { drive->handle(f, net.now_ns()); });
    net.add_ticker([this](std::int64_t t) { drive->update(t); });
    drive->power_on(0);
  }
  static const CanSettings& settings() {
    static const CanSettings s = [] {
      CanSettings c;
      c.node_ids = {kNode};
      return c;
    }();
    return s;
  }
  /// Writes and returns the abort code (0: accepted).
  std::uint32_t write(std::uint16_t index, std::uint8_t sub, std::uint32_t value,
                      std::uint8_t size) {
    std::uint32_t abort = 0;
    const SdoStatus s = master.sdo_write(kNode, index, sub, value, size, &abort);
    EXPECT_TRUE(s == SdoStatus::kOk || s == SdoStatus::kAborted) << drivers::to_string(s);
    return s == SdoStatus::kOk ? 0u : abort;
  }
  std::uint32_t read(std::uint16_t index, std::uint8_t sub) {
    std::uint32_t value = 0;
    EXPECT_EQ(master.sdo_read(kNode, index, sub, value), SdoStatus::kOk)
        << std::hex << index << ":" << int(sub);
    return value;
  }

  FakeCanNetwork net{256};
  FakeCanBus& master_bus = net.add_endpoint();
  CanopenMaster master;
  std::unique_ptr<EmulatedDrive> drive;
};

// An abort from the client ends the transfer and is not answered (CiA 301: abort is
// unconfirmed). Answering it with an abort of its own, as the emulator did, put a frame on the
// wire that the master took for the answer to its next request (hil_loss, 5 % loss in UML).
TEST(EmulatedDriveOd, AnAbortFromTheClientIsNotAnswered) {
  DriveRig rig;
  FakeCanBus& probe = rig.net.add_endpoint();
  std::array<CanFrame, 16> heard{};
  while (probe.receive(rig.net.now_ns(), heard) > 0) {
  }
  ASSERT_EQ(probe.send(drivers::canopen::make_sdo(
                0x601, drivers::canopen::SdoMessage{drivers::canopen::SdoCommand::kAbort,
                                                    0x1008, 0, 0, sdo_abort::kTimeout})),
            drivers::SendResult::kSent);
  rig.net.advance_to(rig.net.now_ns() + 10'000'000);
  std::size_t answers = 0;
  for (std::size_t n; (n = probe.receive(rig.net.now_ns(), heard)) > 0;)
    for (std::size_t k = 0; k < n; ++k) answers += heard[k].id == 0x581;
  EXPECT_EQ(answers, 0u);
}

TEST(EmulatedDriveOd, FactoryLayoutDiffersFromCanYaml) {
  DriveRig rig;
  const CanSettings& s = DriveRig::settings();
  // TPDO1: statusword and position only, valid.
  EXPECT_EQ(rig.read(od::kTpdoCommunication, 1), 0x181u);
  EXPECT_EQ(rig.read(od::kTpdoCommunication, 2), 1u);
  EXPECT_EQ(rig.read(od::kTpdoMapping, 0), 2u);
  EXPECT_NE(rig.read(od::kTpdoMapping, 0), s.tpdo1.fields.size());
  EXPECT_EQ(rig.read(od::kTpdoMapping, 1), mapping_entry(od::kStatusword, 0, 16));
  EXPECT_EQ(rig.read(od::kTpdoMapping, 2), mapping_entry(od::kPositionActual, 0, 32));
  // TPDO2 not valid; RPDO1 controlword only.
  EXPECT_EQ(rig.read(od::kTpdoCommunication + 1, 1), od::kCobIdNotValid | 0x281u);
  EXPECT_EQ(rig.read(od::kRpdoCommunication, 1), 0x201u);
  EXPECT_EQ(rig.read(od::kRpdoCommunication, 2), 255u);
  EXPECT_EQ(rig.read(od::kRpdoMapping, 0), 1u);
  EXPECT_NE(rig.read(od::kRpdoMapping, 0), s.rpdo1.fields.size());
  EXPECT_EQ(rig.read(od::kRpdoMapping, 1), mapping_entry(od::kControlword, 0, 16));
  EXPECT_TRUE(rig.read(od::kTpdoCommunication + 2, 1) & od::kCobIdNotValid);
  EXPECT_TRUE(rig.read(od::kRpdoCommunication + 3, 1) & od::kCobIdNotValid);
}

TEST(EmulatedDriveOd, CompatibleConstructorRestoresTheStoredCanYamlLayout) {
  FakeCanNetwork net{16};
  const CanSettings& s = DriveRig::settings();
  EmulatedDrive d(net.add_endpoint(), s, kNode, WinchParameters{});
  d.power_on(0);
  EXPECT_EQ(d.tpdo(0).count, s.tpdo1.fields.size());
  EXPECT_EQ(d.tpdo(1).count, s.tpdo2.fields.size());
  EXPECT_TRUE(d.tpdo(1).valid());
  EXPECT_EQ(d.rpdo(0).count, s.rpdo1.fields.size());
  EXPECT_EQ(d.tpdo(1).entries[1], mapping_entry(0x2000, 0, 32));
}

TEST(EmulatedDriveOd, MappingWrittenWhileThePdoIsValidIsRefused) {
  DriveRig rig;
  EXPECT_EQ(rig.write(od::kTpdoMapping, 0, 0, 1), sdo_abort::kUnsupportedAccess);
  EXPECT_EQ(rig.write(od::kTpdoMapping, 3, mapping_entry(od::kTorqueActual, 0, 16), 4),
            sdo_abort::kUnsupportedAccess);
  EXPECT_EQ(rig.write(od::kRpdoMapping, 0, 0, 1), sdo_abort::kUnsupportedAccess);
  EXPECT_EQ(rig.read(od::kTpdoMapping, 0), 2u);  // unchanged
  // An entry while sub 0 is not 0, even with the PDO not valid.
  EXPECT_EQ(rig.write(od::kTpdoCommunication, 1, od::kCobIdNotValid | 0x181, 4), 0u);
  EXPECT_EQ(rig.write(od::kTpdoMapping, 3, mapping_entry(od::kTorqueActual, 0, 16), 4),
            sdo_abort::kUnsupportedAccess);
  EXPECT_EQ(rig.write(od::kTpdoMapping, 0, 0, 1), 0u);
  EXPECT_EQ(rig.write(od::kTpdoMapping, 3, mapping_entry(od::kTorqueActual, 0, 16), 4), 0u);
}

TEST(EmulatedDriveOd, ObjectsThatDoNotExistOrAreNotMappableAreRefused) {
  DriveRig rig;
  ASSERT_EQ(rig.write(od::kTpdoCommunication, 1, od::kCobIdNotValid | 0x181, 4), 0u);
  ASSERT_EQ(rig.write(od::kTpdoMapping, 0, 0, 1), 0u);
  // Not mappable, does not exist, the wrong length, the wrong direction.
  EXPECT_EQ(rig.write(od::kTpdoMapping, 1, mapping_entry(od::kModesOfOperation, 0, 8), 4),
            sdo_abort::kNotMappable);
  EXPECT_EQ(rig.write(od::kTpdoMapping, 1, mapping_entry(0x5555, 0, 16), 4),
            sdo_abort::kNotMappable);
  EXPECT_EQ(rig.write(od::kTpdoMapping, 1, mapping_entry(od::kStatusword, 0, 32), 4),
            sdo_abort::kNotMappable);
  ASSERT_EQ(rig.write(od::kRpdoCommunication, 1, od::kCobIdNotValid | 0x201, 4), 0u);
  ASSERT_EQ(rig.write(od::kRpdoMapping, 0, 0, 1), 0u);
  EXPECT_EQ(rig.write(od::kRpdoMapping, 1, mapping_entry(od::kStatusword, 0, 16), 4),
            sdo_abort::kNotMappable);
  EXPECT_EQ(rig.write(od::kRpdoMapping, 2, mapping_entry(od::kTargetTorque, 0, 16), 4), 0u);
  // A drive whose load cell cannot be mapped (the hook of the master tests).
  rig.drive->set_not_mappable(0x2000, 0);
  EXPECT_EQ(rig.write(od::kTpdoMapping, 1, mapping_entry(0x2000, 0, 32), 4),
            sdo_abort::kNotMappable);
}

TEST(EmulatedDriveOd, MoreThan64BitsOrACountOverTheEntriesWrittenIsRefused) {
  DriveRig rig;
  ASSERT_EQ(rig.write(od::kTpdoCommunication, 1, od::kCobIdNotValid | 0x181, 4), 0u);
  ASSERT_EQ(rig.write(od::kTpdoMapping, 0, 0, 1), 0u);
  for (std::uint8_t k = 1; k <= 3; ++k)
    ASSERT_EQ(rig.write(od::kTpdoMapping, k, mapping_entry(od::kPositionActual, 0, 32), 4), 0u);
  EXPECT_EQ(rig.write(od::kTpdoMapping, 0, 3, 1), sdo_abort::kMappingTooLong);
  EXPECT_EQ(rig.write(od::kTpdoMapping, 0, 9, 1), sdo_abort::kMappingTooLong);
  EXPECT_EQ(rig.write(od::kTpdoMapping, 0, 2, 1), 0u);
  // TPDO3 has no entries: a count of 2 after writing one is refused.
  ASSERT_EQ(rig.write(od::kTpdoMapping + 2, 1, mapping_entry(od::kStatusword, 0, 16), 4), 0u);
  EXPECT_EQ(rig.write(od::kTpdoMapping + 2, 0, 2, 1), sdo_abort::kParameterIncompatible);
  EXPECT_EQ(rig.write(od::kTpdoMapping + 2, 0, 1, 1), 0u);
}

TEST(EmulatedDriveOd, CobIdChangedWhileValidIsRefused) {
  DriveRig rig;
  EXPECT_EQ(rig.write(od::kTpdoCommunication, 1, 0x185, 4), sdo_abort::kValueRange);
  EXPECT_EQ(rig.read(od::kTpdoCommunication, 1), 0x181u);
  EXPECT_EQ(rig.write(od::kTpdoCommunication, 1, od::kCobIdNotValid | 0x181, 4), 0u);
  EXPECT_EQ(rig.write(od::kTpdoCommunication, 1, od::kCobIdNotValid | 0x185, 4), 0u);
  EXPECT_EQ(rig.write(od::kTpdoCommunication, 1, 0x185, 4), 0u);
  EXPECT_EQ(rig.read(od::kTpdoCommunication, 1), 0x185u);
  EXPECT_EQ(rig.write(od::kTpdoCommunication, 2, 0, 1), sdo_abort::kValueRange);  // acyclic TPDO
}

TEST(EmulatedDriveOd, NmtResetRestoresTheFactoryLayout) {
  DriveRig rig;
  ASSERT_EQ(rig.write(od::kTpdoCommunication + 1, 2, 1, 1), 0u);
  ASSERT_EQ(rig.write(od::kTpdoMapping + 1, 0, 0, 1), 0u);
  ASSERT_EQ(rig.write(od::kTpdoMapping + 1, 1, mapping_entry(od::kTorqueActual, 0, 16), 4), 0u);
  ASSERT_EQ(rig.write(od::kTpdoMapping + 1, 0, 1, 1), 0u);
  ASSERT_EQ(rig.write(od::kTpdoCommunication + 1, 1, 0x281, 4), 0u);
  ASSERT_EQ(rig.write(od::kProducerHeartbeatTime, 0, 20, 2), 0u);
  EXPECT_TRUE(rig.drive->tpdo(1).valid());
  rig.master.send_nmt(drivers::canopen::NmtCommand::kResetNode, kNode);
  rig.net.advance_to(rig.net.now_ns() + 5'000'000);
  EXPECT_FALSE(rig.drive->tpdo(1).valid());
  EXPECT_EQ(rig.read(od::kTpdoMapping + 1, 1), mapping_entry(od::kVelocityActual, 0, 32));
  EXPECT_EQ(rig.read(od::kTpdoMapping, 0), 2u);
  EXPECT_EQ(rig.read(od::kProducerHeartbeatTime, 0), EmulatedDrive::kDefaultHeartbeatMs);
}

TEST(EmulatedDriveOd, IdentityIsSetByTheConstructor) {
  DriveOptions o;
  o.identity.vendor_id = 0x12345678;
  o.identity.product_code = 42;
  o.identity.revision = 0x00020003;
  o.identity.device_name = "W1";
  DriveRig rig(o);
  EXPECT_EQ(rig.read(od::kIdentity, 0), 4u);
  EXPECT_EQ(rig.read(od::kIdentity, 1), 0x12345678u);
  EXPECT_EQ(rig.read(od::kIdentity, 2), 42u);
  EXPECT_EQ(rig.read(od::kIdentity, 3), 0x00020003u);
  EXPECT_EQ(rig.read(od::kIdentity, 4), kNode);      // serial 0: the node id
  EXPECT_EQ(rig.read(od::kDeviceName, 0), 0x3157u);  // "W1"
  EXPECT_EQ(rig.read(od::kDeviceType, 0), 0x00020192u);
  EXPECT_EQ(rig.write(od::kIdentity, 1, 1, 4), sdo_abort::kReadOnly);
}

TEST(EmulatedDriveOd, ReadBackCorruptionHookReportsAnotherValueAfterTheWrite) {
  DriveRig rig;
  rig.drive->set_write_corruption(od::kProducerHeartbeatTime, 0, 99);
  EXPECT_EQ(rig.read(od::kProducerHeartbeatTime, 0), EmulatedDrive::kDefaultHeartbeatMs);
  ASSERT_EQ(rig.write(od::kProducerHeartbeatTime, 0, 100, 2), 0u);
  EXPECT_EQ(rig.read(od::kProducerHeartbeatTime, 0), 99u);
}

TEST(EmulatedDriveOd, PdoTimingIsHeldAndChangedOnlyWhileThePdoIsNotValid) {
  DriveRig rig;
  EXPECT_EQ(rig.read(od::kTpdoCommunication, 0), 5u);
  EXPECT_EQ(rig.read(od::kTpdoCommunication, 3), 0u);
  EXPECT_EQ(rig.read(od::kTpdoCommunication, 5), 0u);
  // TPDO1 is valid at the factory: refused as for the COB-ID.
  EXPECT_EQ(rig.write(od::kTpdoCommunication, 3, 10, 2), sdo_abort::kValueRange);
  EXPECT_EQ(rig.write(od::kTpdoCommunication, 5, 10, 2), sdo_abort::kValueRange);
  // TPDO2 is not valid.
  EXPECT_EQ(rig.write(od::kTpdoCommunication + 1, 3, 10, 2), 0u);
  EXPECT_EQ(rig.write(od::kTpdoCommunication + 1, 5, 25, 2), 0u);
  EXPECT_EQ(rig.read(od::kTpdoCommunication + 1, 3), 10u);
  EXPECT_EQ(rig.read(od::kTpdoCommunication + 1, 5), 25u);
  // An RPDO has an event timer, no inhibit time.
  EXPECT_EQ(rig.write(od::kRpdoCommunication + 1, 5, 40, 2), 0u);
  EXPECT_EQ(rig.write(od::kRpdoCommunication + 1, 3, 40, 2), sdo_abort::kNoSubindex);
}

TEST(EmulatedDriveOd, RpdoTimeoutObjectSetsTheWatchdog) {
  DriveRig rig;
  EXPECT_EQ(rig.read(EmulatedDrive::kRpdoTimeoutIndex, EmulatedDrive::kRpdoTimeoutSubindex),
            DriveRig::settings().drive_rpdo_timeout_ms);
  EXPECT_EQ(rig.write(EmulatedDrive::kRpdoTimeoutIndex, EmulatedDrive::kRpdoTimeoutSubindex, 40, 4),
            sdo_abort::kLengthMismatch);
  EXPECT_EQ(rig.write(EmulatedDrive::kRpdoTimeoutIndex, EmulatedDrive::kRpdoTimeoutSubindex, 40, 2),
            0u);
  EXPECT_EQ(rig.drive->rpdo_timeout_ms(), 40u);
  EXPECT_EQ(rig.read(EmulatedDrive::kRpdoTimeoutIndex, EmulatedDrive::kRpdoTimeoutSubindex), 40u);
  // The load cell at 0x2000:0 is still there.
  std::uint32_t value = 0;
  EXPECT_EQ(rig.master.sdo_read(kNode, 0x2000, 0, value), SdoStatus::kOk);
}

TEST(EmulatedDriveOd, ManufacturerAreaIsWritableAndNothingElse) {
  DriveRig rig;
  EXPECT_EQ(rig.read(0x2100, 0), 0u);
  EXPECT_EQ(rig.write(0x2100, 8, 0xCAFE, 2), 0u);
  EXPECT_EQ(rig.read(0x2100, 8), 0xCAFEu);
  EXPECT_EQ(rig.drive->vendor_object(0x2100, 8), 0xCAFEu);
  EXPECT_EQ(rig.write(0x21FF, 0, 1, 1), 0u);
  EXPECT_EQ(rig.write(0x21FF, 9, 1, 1), sdo_abort::kNoSubindex);
  EXPECT_EQ(rig.write(0x2201, 0, 1, 1), sdo_abort::kNoObject);  // 0x2200 is the label
  EXPECT_EQ(rig.write(0x5FFF, 0, 1, 1), sdo_abort::kNoObject);
  EXPECT_EQ(sdo_abort::kNoObject, 0x06020000u);
}

TEST(EmulatedDriveOd, SegmentedUploadChecksTheToggleBit) {
  DriveRig rig;  // device name "cablecue winch drive", 20 bytes
  std::vector<CanFrame> answers;
  FakeCanBus& client = rig.net.add_endpoint();
  client.set_handler([&](const CanFrame& f) {
    if (f.id == 0x580u + kNode) answers.push_back(f);
  });
  drivers::canopen::SdoMessage req{drivers::canopen::SdoCommand::kUploadRequest, od::kDeviceName, 0,
                                   0, 0};
  (void)client.send(drivers::canopen::make_sdo(0x600 + kNode, req));
  rig.net.advance_to(rig.net.now_ns() + 1'000'000);
  ASSERT_EQ(answers.size(), 1u);
  drivers::canopen::SdoMessage m;
  ASSERT_TRUE(drivers::canopen::decode_sdo(answers[0], m));
  EXPECT_EQ(m.command, drivers::canopen::SdoCommand::kUploadSegmented);
  EXPECT_EQ(m.value, 20u);
  (void)client.send(drivers::canopen::make_sdo_upload_segment_request(0x600 + kNode, false));
  rig.net.advance_to(rig.net.now_ns() + 1'000'000);
  ASSERT_EQ(answers.size(), 2u);
  bool toggle = true;
  bool last = true;
  std::size_t n = 0;
  std::array<std::uint8_t, 7> data{};
  ASSERT_TRUE(drivers::canopen::decode_sdo_segment(answers[1], toggle, data, n, last));
  EXPECT_FALSE(toggle);
  EXPECT_FALSE(last);
  EXPECT_EQ(n, 7u);
  EXPECT_EQ(std::string(data.begin(), data.end()), "cablecu");
  // The same toggle again: aborted.
  (void)client.send(drivers::canopen::make_sdo_upload_segment_request(0x600 + kNode, false));
  rig.net.advance_to(rig.net.now_ns() + 1'000'000);
  ASSERT_EQ(answers.size(), 3u);
  ASSERT_TRUE(drivers::canopen::decode_sdo(answers[2], m));
  EXPECT_EQ(m.command, drivers::canopen::SdoCommand::kAbort);
  EXPECT_EQ(m.value, sdo_abort::kToggleBit);
}

// Segmented download (CiA 301): the master writes a text longer than 4 bytes in segments of 7;
// the drive confirms each with the toggle bit, and an upload reads the text back.
TEST(EmulatedDriveOd, ASegmentedDownloadWritesTheLabelAndAnUploadReadsItBack) {
  DriveRig rig;
  const std::string label = "winch 3, left rear, serviced 2026-12";  // 36 bytes: too long
  const std::string fits = "winch 3, left rear (ok)";                 // 23 bytes: 4 segments
  const auto bytes = [](const std::string& t) {
    return std::span<const std::uint8_t>(reinterpret_cast<const std::uint8_t*>(t.data()),
                                         t.size());
  };
  std::uint32_t abort = 0;
  EXPECT_EQ(rig.master.sdo_write_bytes(kNode, EmulatedDrive::kLabelIndex, 0, bytes(fits), &abort),
            SdoStatus::kOk);
  EXPECT_EQ(rig.drive->label(), fits);
  std::string back;
  EXPECT_EQ(rig.master.sdo_read_string(kNode, EmulatedDrive::kLabelIndex, 0, back),
            SdoStatus::kOk);
  EXPECT_EQ(back, fits);
  // Longer than the object: the drive refuses at the initiation; the label stays.
  EXPECT_EQ(rig.master.sdo_write_bytes(kNode, EmulatedDrive::kLabelIndex, 0, bytes(label), &abort),
            SdoStatus::kAborted);
  EXPECT_EQ(abort, sdo_abort::kLengthTooHigh);
  EXPECT_EQ(rig.drive->label(), fits);
  // Up to 4 bytes the write is expedited.
  EXPECT_EQ(rig.master.sdo_write_bytes(kNode, EmulatedDrive::kLabelIndex, 0, bytes("w3")),
            SdoStatus::kOk);
  EXPECT_EQ(rig.drive->label(), "w3");
  // The device name is read-only; a 4-byte object takes no segmented download.
  EXPECT_EQ(rig.master.sdo_write_bytes(kNode, od::kDeviceName, 0, bytes(fits), &abort),
            SdoStatus::kAborted);
  EXPECT_EQ(abort, sdo_abort::kReadOnly);
  EXPECT_EQ(rig.master.sdo_write_bytes(kNode, od::kProducerHeartbeatTime, 0, bytes(fits), &abort),
            SdoStatus::kAborted);
  EXPECT_EQ(abort, sdo_abort::kLengthMismatch);
}

TEST(EmulatedDriveOd, SegmentedDownloadChecksTheToggleBitAndTheSize) {
  DriveRig rig;
  std::vector<CanFrame> answers;
  FakeCanBus& client = rig.net.add_endpoint();
  client.set_handler([&](const CanFrame& f) {
    if (f.id == 0x580u + kNode) answers.push_back(f);
  });
  const auto exchange = [&](const CanFrame& request) {
    answers.clear();
    (void)client.send(request);
    rig.net.advance_to(rig.net.now_ns() + 1'000'000);
    return answers.size() == 1 ? answers[0] : CanFrame{};
  };
  const auto abort_code = [](const CanFrame& f) {
    drivers::canopen::SdoMessage m;
    return drivers::canopen::decode_sdo(f, m) && m.command == drivers::canopen::SdoCommand::kAbort
               ? m.value
               : 0u;
  };
  namespace canopen = drivers::canopen;
  const std::uint8_t text[7] = {'a', 'b', 'c', 'd', 'e', 'f', 'g'};
  // Initiation answered with 0x60; the first segment must carry toggle 0.
  CanFrame a = exchange(canopen::make_sdo_download_initiate(0x600 + kNode, 0x2200, 0, 10));
  EXPECT_EQ(a.data[0], 0x60);
  a = exchange(canopen::make_sdo_segment(0x600 + kNode, true, text, 7, false));
  EXPECT_EQ(abort_code(a), sdo_abort::kToggleBit);
  // Again, and this time the segments bring 12 bytes where 10 were announced.
  (void)exchange(canopen::make_sdo_download_initiate(0x600 + kNode, 0x2200, 0, 10));
  a = exchange(canopen::make_sdo_segment(0x600 + kNode, false, text, 7, false));
  bool toggle = true;
  ASSERT_TRUE(canopen::decode_sdo_download_segment_response(a, toggle));
  EXPECT_FALSE(toggle);
  a = exchange(canopen::make_sdo_segment(0x600 + kNode, true, text, 5, true));
  EXPECT_EQ(abort_code(a), sdo_abort::kLengthMismatch);
  EXPECT_EQ(rig.drive->label(), "");
  // Announced and brought alike: stored.
  (void)exchange(canopen::make_sdo_download_initiate(0x600 + kNode, 0x2200, 0, 10));
  (void)exchange(canopen::make_sdo_segment(0x600 + kNode, false, text, 7, false));
  a = exchange(canopen::make_sdo_segment(0x600 + kNode, true, text, 3, true));
  ASSERT_TRUE(canopen::decode_sdo_download_segment_response(a, toggle));
  EXPECT_TRUE(toggle);
  EXPECT_EQ(rig.drive->label(), "abcdefgabc");
}

}  // namespace
}  // namespace cablecue::emulation
