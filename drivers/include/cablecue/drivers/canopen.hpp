#pragma once
/// @file
/// CANopen CiA 301 messages used by cablecue (docs/can-protocol.md): NMT, SYNC, heartbeat,
/// expedited SDO, EMCY, and PDOs encoded from a configured mapping. Pure functions on frames; no
/// allocation.

#include <array>
#include <cstdint>

#include "cablecue/drivers/can_bus.hpp"
#include "cablecue/drivers/can_settings.hpp"

namespace cablecue::drivers::canopen {

/// NMT commands (payload byte 0).
enum class NmtCommand : std::uint8_t {
  kStart = 0x01,
  kStop = 0x02,
  kEnterPreOperational = 0x80,
  kResetNode = 0x81,
  kResetCommunication = 0x82,
};

/// NMT states as reported in heartbeats.
enum class NmtState : std::uint8_t {
  kBootUp = 0,
  kStopped = 4,
  kOperational = 5,
  kPreOperational = 127,
  kUnknown = 255,  ///< nothing heard yet (never on the wire)
};
const char* to_string(NmtState state);

/// Objects of the drive's dictionary the master uses.
namespace od {
inline constexpr std::uint16_t kDeviceType = 0x1000;
inline constexpr std::uint16_t kDeviceName = 0x1008;  ///< visible string
inline constexpr std::uint16_t kIdentity =
    0x1018;  ///< sub 1 vendor, 2 product, 3 revision, 4 serial
inline constexpr std::uint16_t kRpdoCommunication = 0x1400;  ///< + n: sub 1 COB-ID, sub 2 type
inline constexpr std::uint16_t kRpdoMapping = 0x1600;        ///< + n: sub 0 count, sub 1 … 8
inline constexpr std::uint16_t kTpdoCommunication = 0x1800;
inline constexpr std::uint16_t kTpdoMapping = 0x1A00;
inline constexpr std::uint32_t kCobIdNotValid = 0x80000000;  ///< PDO COB-ID bit 31
/// A mapping entry: index << 16 | subindex << 8 | bit length.
constexpr std::uint32_t mapping_entry(std::uint16_t index, std::uint8_t sub, std::uint8_t bits) {
  return (static_cast<std::uint32_t>(index) << 16) | (static_cast<std::uint32_t>(sub) << 8) | bits;
}
inline constexpr std::uint16_t kConsumerHeartbeatTime = 0x1016;  ///< sub 1: (node << 16) | ms
inline constexpr std::uint16_t kProducerHeartbeatTime = 0x1017;  ///< u16 ms
inline constexpr std::uint16_t kControlword = 0x6040;
inline constexpr std::uint16_t kStatusword = 0x6041;
inline constexpr std::uint16_t kModesOfOperation = 0x6060;         ///< i8
inline constexpr std::uint16_t kModesOfOperationDisplay = 0x6061;  ///< i8
inline constexpr std::uint16_t kPositionActual = 0x6064;
inline constexpr std::uint16_t kVelocityActual = 0x606C;
inline constexpr std::uint16_t kTargetTorque = 0x6071;
inline constexpr std::uint16_t kMotorRatedTorque = 0x6076;  ///< u32, mN·m
inline constexpr std::uint16_t kTorqueActual = 0x6077;
}  // namespace od

/// EMCY error codes the emulator raises and the master names.
namespace emcy_code {
inline constexpr std::uint16_t kNoError = 0x0000;
inline constexpr std::uint16_t kGeneric = 0x1000;
inline constexpr std::uint16_t kOverCurrent = 0x2310;
inline constexpr std::uint16_t kEncoder = 0x7305;
inline constexpr std::uint16_t kHeartbeat = 0x8130;  ///< life guard / heartbeat error
inline constexpr std::uint16_t kRpdoTimeout = 0x8250;
}  // namespace emcy_code

/// SDO abort codes used here (the whole CiA 301 table: sdo_abort_text).
namespace sdo_abort {
inline constexpr std::uint32_t kToggleBit = 0x05030000;
inline constexpr std::uint32_t kTimeout = 0x05040000;
inline constexpr std::uint32_t kUnknownCommand = 0x05040001;
inline constexpr std::uint32_t kUnsupportedAccess = 0x06010000;
inline constexpr std::uint32_t kNotMappable = 0x06040041;
inline constexpr std::uint32_t kMappingTooLong = 0x06040042;
inline constexpr std::uint32_t kParameterIncompatible = 0x06040043;
inline constexpr std::uint32_t kGeneral = 0x08000000;
inline constexpr std::uint32_t kDeviceState = 0x08000022;
inline constexpr std::uint32_t kReadOnly = 0x06010002;
inline constexpr std::uint32_t kWriteOnly = 0x06010001;
inline constexpr std::uint32_t kNoObject = 0x06020000;
inline constexpr std::uint32_t kLengthMismatch = 0x06070010;
inline constexpr std::uint32_t kLengthTooHigh = 0x06070012;
inline constexpr std::uint32_t kValueRange = 0x06090030;
inline constexpr std::uint32_t kNoSubindex = 0x06090011;
}  // namespace sdo_abort

/// The CiA 301 meaning of an SDO abort code ("unknown abort code" for others). Static text.
const char* sdo_abort_text(std::uint32_t code);

CanFrame make_nmt(std::uint16_t cob_id, NmtCommand command, std::uint8_t node /* 0 = all */);
CanFrame make_sync(std::uint16_t cob_id);
CanFrame make_heartbeat(std::uint16_t cob_id_base, std::uint8_t node, NmtState state);

/// Kinds of expedited SDO messages.
enum class SdoCommand : std::uint8_t {
  kDownloadRequest,   ///< client writes (ccs 1)
  kDownloadResponse,  ///< server confirms (scs 3)
  kUploadRequest,     ///< client reads (ccs 2)
  kUploadResponse,    ///< server answers (scs 2)
  kAbort,             ///< either side (cs 4)
  kUnsupported,       ///< block transfers, segmented download, and the segments themselves
                      ///< (make/decode_sdo_segment, make/decode_sdo_download_*)
  /// Server's initiate upload response of a segmented upload (scs 2, e = 0, s = 1): `value` is
  /// the size in bytes; the data follow in segments (make/decode_sdo_segment).
  kUploadSegmented,
};

/// One expedited SDO message.
struct SdoMessage {
  SdoCommand command = SdoCommand::kUnsupported;
  std::uint16_t index = 0;
  std::uint8_t subindex = 0;
  std::uint8_t size = 0;    ///< 1 … 4 data bytes, 0 = not indicated
  std::uint32_t value = 0;  ///< little-endian data (or abort code)
};

/// Builds the 8-byte frame of `msg` on `cob_id` (request or response id incl. node).
CanFrame make_sdo(std::uint32_t cob_id, const SdoMessage& msg);
/// Parses an expedited SDO frame; false when the length is not 8.
bool decode_sdo(const CanFrame& frame, SdoMessage& msg);

/// Segmented upload, client side: upload segment request (ccs 3, toggle bit 4). Its command
/// byte is that of a download response (0x60/0x70): only the server, expecting it, decodes it so.
CanFrame make_sdo_upload_segment_request(std::uint32_t cob_id, bool toggle);
/// Parses an upload segment request (ccs 3, only the toggle bit set); false when not one.
bool decode_sdo_upload_segment_request(const CanFrame& frame, bool& toggle);
/// One segment of 1 … 7 bytes: the server's in a segmented upload (scs 0), the client's in a
/// segmented download (ccs 0); both have the same layout (toggle, unused bytes, last).
CanFrame make_sdo_segment(std::uint32_t cob_id, bool toggle, const std::uint8_t* data,
                          std::size_t n, bool last);
/// Parses a segment (command specifier 0); false when the frame is not one. `data` gets 7 bytes.
bool decode_sdo_segment(const CanFrame& frame, bool& toggle, std::array<std::uint8_t, 7>& data,
                        std::size_t& n, bool& last);
/// Segmented download, client side: initiate download (ccs 1, e = 0, s = 1) of `size` bytes
/// into index:subindex; the server answers with an initiate download response (0x60).
CanFrame make_sdo_download_initiate(std::uint32_t cob_id, std::uint16_t index,
                                    std::uint8_t subindex, std::uint32_t size);
/// Parses an initiate segmented download (0x21, or 0x20 with the size not indicated: 0); false
/// when the frame is not one.
bool decode_sdo_download_initiate(const CanFrame& frame, std::uint16_t& index,
                                  std::uint8_t& subindex, std::uint32_t& size);
/// Segmented download, server side: the confirmation of one segment (scs 1, toggle bit 4).
CanFrame make_sdo_download_segment_response(std::uint32_t cob_id, bool toggle);
/// Parses a download segment response; false when the frame is not one.
bool decode_sdo_download_segment_response(const CanFrame& frame, bool& toggle);

/// Emergency message (0x080 + node).
struct EmcyMessage {
  std::uint16_t error_code = 0;
  std::uint8_t error_register = 0;
  std::array<std::uint8_t, 5> vendor{};
};
CanFrame make_emcy(std::uint16_t cob_id_base, std::uint8_t node, const EmcyMessage& emcy);
/// false when the length is not 8.
bool decode_emcy(const CanFrame& frame, EmcyMessage& emcy);

/// Values of every PDO signal (units of PdoSignal).
using PdoValues = std::array<double, kPdoSignalCount>;
inline double& value(PdoValues& v, PdoSignal s) {
  return v[static_cast<std::size_t>(s)];
}
inline double value(const PdoValues& v, PdoSignal s) {
  return v[static_cast<std::size_t>(s)];
}

/// Encodes the mapped signals of `values` (raw = round(value / scale), saturated to the field's
/// range; NaN → 0). Returns the number of fields that were saturated or not finite.
int encode_pdo(const PdoLayout& layout, std::uint8_t node, const PdoValues& values,
               CanFrame& frame);
/// Decodes a PDO into the mapped entries of `values`; false (values untouched) when the frame's
/// length differs from the layout's payload.
bool decode_pdo(const PdoLayout& layout, const CanFrame& frame, PdoValues& values);

}  // namespace cablecue::drivers::canopen
