// CANopen frame codecs against hand-computed bytes; settings validation; bus-load figures.
#include <gtest/gtest.h>
#include <linux/can/error.h>

#include <cmath>
#include <limits>

#include "cablecue/drivers/can_bus.hpp"
#include "cablecue/drivers/can_settings.hpp"
#include "cablecue/drivers/canopen.hpp"

namespace cablecue::drivers {
namespace {

using Bytes = std::array<std::uint8_t, 8>;

void expect_frame(const CanFrame& f, std::uint32_t id, std::uint8_t len, const Bytes& bytes) {
  EXPECT_EQ(f.id, id);
  ASSERT_EQ(f.len, len);
  for (std::size_t i = 0; i < len; ++i) EXPECT_EQ(f.data[i], bytes[i]) << "byte " << i;
}

CanFrame frame_of(std::uint32_t id, std::uint8_t len, const Bytes& bytes) {
  CanFrame f;
  f.id = id;
  f.len = len;
  f.data = bytes;
  return f;
}

TEST(CanCodec, NmtSyncHeartbeat) {
  expect_frame(canopen::make_nmt(0x000, canopen::NmtCommand::kStart, 0), 0x000, 2, {0x01, 0x00});
  expect_frame(canopen::make_nmt(0x000, canopen::NmtCommand::kResetNode, 3), 0x000, 2,
               {0x81, 0x03});
  expect_frame(canopen::make_nmt(0x000, canopen::NmtCommand::kEnterPreOperational, 8), 0x000, 2,
               {0x80, 0x08});
  expect_frame(canopen::make_sync(0x080), 0x080, 0, {});
  expect_frame(canopen::make_heartbeat(0x700, 5, canopen::NmtState::kOperational), 0x705, 1,
               {0x05});
  expect_frame(canopen::make_heartbeat(0x700, 0x7F, canopen::NmtState::kPreOperational), 0x77F, 1,
               {0x7F});
}

TEST(CanCodec, SdoDownloadRequests) {
  using canopen::SdoCommand;
  expect_frame(canopen::make_sdo(0x603, {SdoCommand::kDownloadRequest, 0x6060, 0, 1, 10}), 0x603, 8,
               {0x2F, 0x60, 0x60, 0x00, 0x0A, 0, 0, 0});
  expect_frame(canopen::make_sdo(0x601, {SdoCommand::kDownloadRequest, 0x1017, 0, 2, 100}), 0x601,
               8, {0x2B, 0x17, 0x10, 0x00, 0x64, 0x00, 0, 0});
  expect_frame(canopen::make_sdo(0x608, {SdoCommand::kDownloadRequest, 0x1016, 1, 4, 0x007F012C}),
               0x608, 8, {0x23, 0x16, 0x10, 0x01, 0x2C, 0x01, 0x7F, 0x00});
}

TEST(CanCodec, SdoUploadAbortAndResponses) {
  using canopen::SdoCommand;
  expect_frame(canopen::make_sdo(0x602, {SdoCommand::kUploadRequest, 0x6076, 0, 0, 0}), 0x602, 8,
               {0x40, 0x76, 0x60, 0x00, 0, 0, 0, 0});
  expect_frame(canopen::make_sdo(0x582, {SdoCommand::kUploadResponse, 0x6076, 0, 4, 150000}), 0x582,
               8, {0x43, 0x76, 0x60, 0x00, 0xF0, 0x49, 0x02, 0x00});
  expect_frame(canopen::make_sdo(0x582, {SdoCommand::kUploadResponse, 0x6061, 0, 1, 10}), 0x582, 8,
               {0x4F, 0x61, 0x60, 0x00, 0x0A, 0, 0, 0});
  expect_frame(canopen::make_sdo(0x581, {SdoCommand::kDownloadResponse, 0x6060, 0, 0, 0}), 0x581, 8,
               {0x60, 0x60, 0x60, 0x00, 0, 0, 0, 0});
  expect_frame(canopen::make_sdo(0x581, {SdoCommand::kAbort, 0x1234, 5, 0, 0x06020000}), 0x581, 8,
               {0x80, 0x34, 0x12, 0x05, 0x00, 0x00, 0x02, 0x06});
}

TEST(CanCodec, SdoDecode) {
  canopen::SdoMessage m;
  ASSERT_TRUE(canopen::decode_sdo(frame_of(0x583, 8, {0x4B, 0x17, 0x10, 0, 0x2C, 0x01, 0, 0}), m));
  EXPECT_EQ(m.command, canopen::SdoCommand::kUploadResponse);
  EXPECT_EQ(m.index, 0x1017);
  EXPECT_EQ(m.size, 2);
  EXPECT_EQ(m.value, 300u);
  ASSERT_TRUE(canopen::decode_sdo(frame_of(0x603, 8, {0x2F, 0x60, 0x60, 0, 0x0A, 0xAA, 0, 0}), m));
  EXPECT_EQ(m.command, canopen::SdoCommand::kDownloadRequest);
  EXPECT_EQ(m.size, 1);
  EXPECT_EQ(m.value, 10u);  // bytes beyond the indicated size are ignored
  ASSERT_TRUE(canopen::decode_sdo(frame_of(0x603, 8, {0x40, 0x76, 0x60, 0, 0, 0, 0, 0}), m));
  EXPECT_EQ(m.command, canopen::SdoCommand::kUploadRequest);
  ASSERT_TRUE(
      canopen::decode_sdo(frame_of(0x583, 8, {0x80, 0x00, 0x10, 0, 0x11, 0, 0x09, 0x06}), m));
  EXPECT_EQ(m.command, canopen::SdoCommand::kAbort);
  EXPECT_EQ(m.value, 0x06090011u);
  EXPECT_FALSE(canopen::decode_sdo(frame_of(0x583, 7, {0x60, 0x60, 0x60, 0, 0, 0, 0, 0}), m));
}

TEST(CanCodec, Emcy) {
  canopen::EmcyMessage e;
  e.error_code = 0x2310;
  e.error_register = 0x01;
  e.vendor = {1, 2, 3, 4, 5};
  const CanFrame f = canopen::make_emcy(0x080, 2, e);
  expect_frame(f, 0x082, 8, {0x10, 0x23, 0x01, 0x01, 0x02, 0x03, 0x04, 0x05});
  canopen::EmcyMessage d;
  ASSERT_TRUE(canopen::decode_emcy(frame_of(0x085, 8, {0x30, 0x81, 0x11, 9, 8, 7, 6, 5}), d));
  EXPECT_EQ(d.error_code, 0x8130);
  EXPECT_EQ(d.error_register, 0x11);
  EXPECT_EQ(d.vendor[4], 5);
  EXPECT_FALSE(canopen::decode_emcy(frame_of(0x085, 2, {0x30, 0x81}), d));
}

TEST(CanCodec, DefaultTpdosEncodeAndDecode) {
  const CanSettings s;
  canopen::PdoValues v{};
  canopen::value(v, PdoSignal::kStatusword) = 0x0637;
  canopen::value(v, PdoSignal::kPositionActual) = -100000;
  canopen::value(v, PdoSignal::kTorqueActual) = -250;
  canopen::value(v, PdoSignal::kVelocityActual) = 123456;
  canopen::value(v, PdoSignal::kCableForce) = 5432.1;
  CanFrame f;
  EXPECT_EQ(canopen::encode_pdo(s.tpdo1, 1, v, f), 0);
  expect_frame(f, 0x181, 8, {0x37, 0x06, 0x60, 0x79, 0xFE, 0xFF, 0x06, 0xFF});
  EXPECT_EQ(canopen::encode_pdo(s.tpdo2, 8, v, f), 0);
  expect_frame(f, 0x288, 8, {0x40, 0xE2, 0x01, 0x00, 0x31, 0xD4, 0x00, 0x00});

  canopen::PdoValues d{};
  ASSERT_TRUE(canopen::decode_pdo(
      s.tpdo1, frame_of(0x183, 8, {0x27, 0x02, 0x00, 0x00, 0x00, 0x80, 0xE8, 0x03}), d));
  EXPECT_EQ(canopen::value(d, PdoSignal::kStatusword), 0x0227);
  EXPECT_EQ(canopen::value(d, PdoSignal::kPositionActual), -2147483648.0);
  EXPECT_EQ(canopen::value(d, PdoSignal::kTorqueActual), 1000.0);
  ASSERT_TRUE(canopen::decode_pdo(
      s.tpdo2, frame_of(0x283, 8, {0xFF, 0xFF, 0xFF, 0xFF, 0x10, 0x27, 0x00, 0x00}), d));
  EXPECT_EQ(canopen::value(d, PdoSignal::kVelocityActual), -1.0);
  EXPECT_NEAR(canopen::value(d, PdoSignal::kCableForce), 1000.0, 1e-9);  // 10000 × 0.1 N
  // Wrong length: rejected, values untouched.
  EXPECT_FALSE(canopen::decode_pdo(s.tpdo2, frame_of(0x283, 6, {}), d));
  EXPECT_EQ(canopen::value(d, PdoSignal::kVelocityActual), -1.0);
}

TEST(CanCodec, RpdoEncodeSaturatesAndRejectsNan) {
  const CanSettings s;
  canopen::PdoValues v{};
  canopen::value(v, PdoSignal::kControlword) = 0x0F;
  canopen::value(v, PdoSignal::kTargetTorque) = 333.4;
  CanFrame f;
  EXPECT_EQ(canopen::encode_pdo(s.rpdo1, 4, v, f), 0);
  expect_frame(f, 0x204, 4, {0x0F, 0x00, 0x4D, 0x01});
  canopen::value(v, PdoSignal::kTargetTorque) = -40000.0;
  EXPECT_EQ(canopen::encode_pdo(s.rpdo1, 4, v, f), 1);
  expect_frame(f, 0x204, 4, {0x0F, 0x00, 0x00, 0x80});
  canopen::value(v, PdoSignal::kTargetTorque) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(canopen::encode_pdo(s.rpdo1, 4, v, f), 1);
  expect_frame(f, 0x204, 4, {0x0F, 0x00, 0x00, 0x00});
  canopen::PdoValues d{};
  ASSERT_TRUE(canopen::decode_pdo(s.rpdo1, frame_of(0x204, 4, {0x07, 0x00, 0x9C, 0xFF}), d));
  EXPECT_EQ(canopen::value(d, PdoSignal::kControlword), 7.0);
  EXPECT_EQ(canopen::value(d, PdoSignal::kTargetTorque), -100.0);
}

TEST(CanCodec, ImuPdos) {
  const CanSettings s;
  canopen::PdoValues d{};
  ASSERT_TRUE(canopen::decode_pdo(s.imu.accel,
                                  frame_of(0x18A, 6, {0x10, 0x27, 0xF0, 0xD8, 0xAA, 0xD9}), d));
  EXPECT_NEAR(canopen::value(d, PdoSignal::kImuAccelX), 10.0, 1e-12);    // 10000 × 0.001
  EXPECT_NEAR(canopen::value(d, PdoSignal::kImuAccelY), -10.0, 1e-12);   // −10000
  EXPECT_NEAR(canopen::value(d, PdoSignal::kImuAccelZ), -9.814, 1e-12);  // −9814
}

TEST(CanSettingsValidate, DefaultsAreValid) {
  const CanSettings s;
  EXPECT_TRUE(validate(s).empty());
  EXPECT_EQ(s.tpdo1.payload_bytes(), 8u);
  EXPECT_EQ(s.tpdo2.payload_bytes(), 8u);
  EXPECT_EQ(s.rpdo1.payload_bytes(), 4u);
  EXPECT_EQ(master_receive_ids(s).size(), 40u);
}

TEST(CanSettingsValidate, RejectsOversizedPdoDuplicatesAndBadTiming) {
  CanSettings s;
  s.tpdo1.fields.push_back({PdoSignal::kPadding, 0, 0, 1, false, 1.0});  // 9 bytes
  auto errors = validate(s);
  ASSERT_EQ(errors.size(), 1u);
  EXPECT_NE(errors[0].find("tpdo1"), std::string::npos);
  EXPECT_NE(errors[0].find("8"), std::string::npos);

  s = CanSettings{};
  s.node_ids = {1, 2, 2};
  EXPECT_FALSE(validate(s).empty());
  s = CanSettings{};
  s.tpdo2.cob_id_base = 0x180;  // collides with TPDO1
  EXPECT_FALSE(validate(s).empty());
  s = CanSettings{};
  s.heartbeat_consumer_ms = s.heartbeat_producer_ms;
  EXPECT_FALSE(validate(s).empty());
  s = CanSettings{};
  s.rpdo1.fields.pop_back();  // target torque not mapped
  EXPECT_FALSE(validate(s).empty());
}

TEST(CanBusLoad, FrameAndCycleBits) {
  // 47 + 8n nominal; stuff bits ⌊(34 + 8n − 1)/4⌋ worst case.
  EXPECT_EQ(can_frame_bits(0, false), 47u);
  EXPECT_EQ(can_frame_bits(0, true), 55u);
  EXPECT_EQ(can_frame_bits(8, false), 111u);
  EXPECT_EQ(can_frame_bits(8, true), 135u);
  EXPECT_EQ(can_frame_bits(4, true), 95u);
  const CanSettings s;
  EXPECT_EQ(cycle_bus_bits(s, false), 47u + 8u * (111u + 111u + 79u));
  EXPECT_EQ(cycle_bus_bits(s, true), 55u + 8u * (135u + 135u + 95u));
}

TEST(CanBusErrors, DecodesErrorFramesAndTracksState) {
  std::array<std::uint8_t, 8> data{};
  data[1] = CAN_ERR_CRTL_TX_PASSIVE;
  BusErrorInfo info = decode_error_frame(CAN_ERR_CRTL, data);
  EXPECT_TRUE(info.controller);
  EXPECT_TRUE(info.error_passive);
  EXPECT_FALSE(info.bus_off);
  BusStatistics stats;
  BusState state = BusState::kActive;
  account_error(stats, state, info);
  EXPECT_EQ(state, BusState::kErrorPassive);
  account_error(stats, state, decode_error_frame(CAN_ERR_BUSOFF, {}));
  EXPECT_EQ(state, BusState::kBusOff);
  EXPECT_EQ(stats.bus_off, 1u);
  account_error(stats, state, decode_error_frame(CAN_ERR_RESTARTED, {}));
  EXPECT_EQ(state, BusState::kActive);
  EXPECT_EQ(stats.restarted, 1u);
  EXPECT_EQ(stats.rx_error_frames, 3u);
}

// The kernel accepts frames during bus-off (queued while the carrier is down), so a send that
// succeeded says nothing about the controller: bus-off ends with the restart report only.
TEST(CanBusErrors, ASuccessfulSendDoesNotEndBusOff) {
  BusStatistics stats;
  BusState state = BusState::kActive;
  account_error(stats, state, decode_error_frame(CAN_ERR_BUSOFF, {}));
  ASSERT_EQ(state, BusState::kBusOff);
  for (int i = 0; i < 30; ++i) account_send(stats, state, SendResult::kSent, 5);
  EXPECT_EQ(state, BusState::kBusOff);
  EXPECT_EQ(stats.tx_frames, 30u);
  for (int i = 0; i < 10; ++i) account_send(stats, state, SendResult::kQueueFull, 5);
  EXPECT_EQ(state, BusState::kBusOff);  // not turned into "down" either
  EXPECT_EQ(stats.restarted, 0u);
  account_error(stats, state, decode_error_frame(CAN_ERR_RESTARTED, {}));
  EXPECT_EQ(state, BusState::kActive);
  EXPECT_EQ(stats.restarted, 1u);
  // The restarted controller starts afresh: one full queue is not yet "down".
  account_send(stats, state, SendResult::kQueueFull, 5);
  EXPECT_EQ(state, BusState::kActive);
}

// While bus-off, reports of the error level (passive, warning, back to active) do not end it.
TEST(CanBusErrors, OnlyTheRestartReportEndsBusOff) {
  BusStatistics stats;
  BusState state = BusState::kBusOff;
  std::array<std::uint8_t, 8> data{};
  for (std::uint8_t level : {std::uint8_t{CAN_ERR_CRTL_TX_PASSIVE},
                             std::uint8_t{CAN_ERR_CRTL_RX_WARNING},
                             std::uint8_t{CAN_ERR_CRTL_ACTIVE}}) {
    data[1] = level;
    account_error(stats, state, decode_error_frame(CAN_ERR_CRTL, data));
    EXPECT_EQ(state, BusState::kBusOff) << int{level};
  }
  account_error(stats, state, decode_error_frame(CAN_ERR_PROT | CAN_ERR_ACK, {}));
  EXPECT_EQ(state, BusState::kBusOff);
  EXPECT_EQ(stats.restarted, 0u);
  account_error(stats, state, decode_error_frame(CAN_ERR_RESTARTED, {}));
  EXPECT_EQ(state, BusState::kActive);
}

// Out of bus-off the state is the level the controller reports, down as well as up.
TEST(CanBusErrors, TheStateFollowsTheReportedErrorLevel) {
  BusStatistics stats;
  BusState state = BusState::kActive;
  std::array<std::uint8_t, 8> data{};
  data[1] = CAN_ERR_CRTL_TX_WARNING;
  account_error(stats, state, decode_error_frame(CAN_ERR_CRTL, data));
  EXPECT_EQ(state, BusState::kErrorWarning);
  data[1] = CAN_ERR_CRTL_RX_PASSIVE;
  account_error(stats, state, decode_error_frame(CAN_ERR_CRTL, data));
  EXPECT_EQ(state, BusState::kErrorPassive);
  data[1] = CAN_ERR_CRTL_RX_WARNING;  // the counter fell below 128 again
  account_error(stats, state, decode_error_frame(CAN_ERR_CRTL, data));
  EXPECT_EQ(state, BusState::kErrorWarning);
  data[1] = CAN_ERR_CRTL_ACTIVE;
  account_error(stats, state, decode_error_frame(CAN_ERR_CRTL, data));
  EXPECT_EQ(state, BusState::kActive);
  EXPECT_EQ(stats.error_warning, 2u);
  EXPECT_EQ(stats.error_passive, 1u);
}

TEST(CanBusErrors, PersistentSendFailuresMeanDown) {
  BusStatistics stats;
  BusState state = BusState::kActive;
  for (int i = 0; i < 4; ++i) account_send(stats, state, SendResult::kQueueFull, 5);
  EXPECT_EQ(state, BusState::kActive);
  account_send(stats, state, SendResult::kQueueFull, 5);
  EXPECT_EQ(state, BusState::kDown);
  EXPECT_EQ(stats.tx_queue_full, 5u);
  account_send(stats, state, SendResult::kSent, 5);
  EXPECT_EQ(state, BusState::kActive);
  EXPECT_EQ(stats.restarted, 1u);
  EXPECT_EQ(stats.consecutive_send_failures, 0u);
}

TEST(CanCodec, SdoAbortCodesAreNamedByTheirCiA301Meaning) {
  EXPECT_STREQ(canopen::sdo_abort_text(0x06040041), "object cannot be mapped to the PDO");
  EXPECT_STREQ(canopen::sdo_abort_text(0x06020000),
               "object does not exist in the object dictionary");
  EXPECT_STREQ(canopen::sdo_abort_text(0x06010002), "attempt to write a read-only object");
  EXPECT_STREQ(canopen::sdo_abort_text(0x05040000), "SDO protocol timed out");
  EXPECT_STREQ(canopen::sdo_abort_text(0x08000022),
               "data cannot be transferred or stored to the application because of the present "
               "device state");
  EXPECT_STREQ(canopen::sdo_abort_text(0x12345678), "unknown abort code");
}

TEST(CanCodec, SegmentedUploadFrames) {
  canopen::SdoMessage init{canopen::SdoCommand::kUploadSegmented, 0x1008, 0, 0, 20};
  const CanFrame f = canopen::make_sdo(0x583, init);
  EXPECT_EQ(f.data[0], 0x41);
  canopen::SdoMessage m;
  ASSERT_TRUE(canopen::decode_sdo(f, m));
  EXPECT_EQ(m.command, canopen::SdoCommand::kUploadSegmented);
  EXPECT_EQ(m.index, 0x1008);
  EXPECT_EQ(m.value, 20u);
  // The request 0x40 stays a request.
  ASSERT_TRUE(canopen::decode_sdo(
      canopen::make_sdo(0x603, {canopen::SdoCommand::kUploadRequest, 0x1008, 0, 0, 0}), m));
  EXPECT_EQ(m.command, canopen::SdoCommand::kUploadRequest);

  const CanFrame req = canopen::make_sdo_upload_segment_request(0x603, true);
  EXPECT_EQ(req.data[0], 0x70);
  bool toggle = false;
  ASSERT_TRUE(canopen::decode_sdo_upload_segment_request(req, toggle));
  EXPECT_TRUE(toggle);
  EXPECT_FALSE(canopen::decode_sdo_upload_segment_request(f, toggle));

  const std::uint8_t text[] = {'d', 'r', 'i', 'v', 'e', 'X'};
  const CanFrame seg = canopen::make_sdo_segment(0x583, true, text, 5, true);
  EXPECT_EQ(seg.data[0], 0x10 | (2 << 1) | 1);
  std::array<std::uint8_t, 7> data{};
  std::size_t n = 0;
  bool last = false;
  ASSERT_TRUE(canopen::decode_sdo_segment(seg, toggle, data, n, last));
  EXPECT_TRUE(toggle);
  EXPECT_TRUE(last);
  ASSERT_EQ(n, 5u);
  EXPECT_EQ(data[4], 'e');
  EXPECT_EQ(data[5], 0);
  EXPECT_FALSE(canopen::decode_sdo_segment(f, toggle, data, n, last));
}

}  // namespace
}  // namespace cablecue::drivers
