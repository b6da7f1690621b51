#include "cablecue/drivers/canopen.hpp"

#include <cmath>
#include <limits>

namespace cablecue::drivers::canopen {

const char* to_string(NmtState state) {
  switch (state) {
    case NmtState::kBootUp:
      return "boot-up";
    case NmtState::kStopped:
      return "stopped";
    case NmtState::kOperational:
      return "operational";
    case NmtState::kPreOperational:
      return "pre-operational";
    case NmtState::kUnknown:
      return "unknown";
  }
  return "?";
}

namespace {

void put_le(std::array<std::uint8_t, 8>& d, std::size_t at, std::uint32_t v, std::size_t n) {
  for (std::size_t i = 0; i < n; ++i) d[at + i] = static_cast<std::uint8_t>(v >> (8 * i));
}

std::uint32_t get_le(const std::array<std::uint8_t, 8>& d, std::size_t at, std::size_t n) {
  std::uint32_t v = 0;
  for (std::size_t i = 0; i < n; ++i) v |= static_cast<std::uint32_t>(d[at + i]) << (8 * i);
  return v;
}

// An SDO frame that carries nothing but its command specifier and the toggle bit (bit 4): the
// upload segment request (0x60) and the download segment response (0x20).
CanFrame make_toggle_frame(std::uint32_t cob_id, std::uint8_t command, bool toggle) {
  CanFrame f;
  f.id = cob_id;
  f.len = 8;
  f.data[0] = static_cast<std::uint8_t>(command | (toggle ? 0x10 : 0x00));
  return f;
}

bool decode_toggle_frame(const CanFrame& frame, std::uint8_t command, bool& toggle) {
  if (frame.len != 8 || (frame.data[0] & 0xEF) != command) return false;
  toggle = (frame.data[0] & 0x10) != 0;
  return true;
}

}  // namespace

CanFrame make_nmt(std::uint16_t cob_id, NmtCommand command, std::uint8_t node) {
  CanFrame f;
  f.id = cob_id;
  f.len = 2;
  f.data[0] = static_cast<std::uint8_t>(command);
  f.data[1] = node;
  return f;
}

CanFrame make_sync(std::uint16_t cob_id) {
  CanFrame f;
  f.id = cob_id;
  f.len = 0;
  return f;
}

CanFrame make_heartbeat(std::uint16_t cob_id_base, std::uint8_t node, NmtState state) {
  CanFrame f;
  f.id = static_cast<std::uint32_t>(cob_id_base) + node;
  f.len = 1;
  f.data[0] = static_cast<std::uint8_t>(state);
  return f;
}

CanFrame make_sdo(std::uint32_t cob_id, const SdoMessage& msg) {
  CanFrame f;
  f.id = cob_id;
  f.len = 8;
  const std::uint8_t size = msg.size >= 1 && msg.size <= 4 ? msg.size : 0;
  // Expedited with size indicated: n = 4 − size in bits 2–3, e = bit 1, s = bit 0.
  const std::uint8_t expedited =
      size != 0 ? static_cast<std::uint8_t>(((4 - size) << 2) | 0x03) : std::uint8_t{0x02};
  switch (msg.command) {
    case SdoCommand::kDownloadRequest:
      f.data[0] = static_cast<std::uint8_t>(0x20 | expedited);
      break;
    case SdoCommand::kUploadResponse:
      f.data[0] = static_cast<std::uint8_t>(0x40 | expedited);
      break;
    case SdoCommand::kDownloadResponse:
      f.data[0] = 0x60;
      break;
    case SdoCommand::kUploadRequest:
      f.data[0] = 0x40;
      break;
    case SdoCommand::kAbort:
      f.data[0] = 0x80;
      break;
    case SdoCommand::kUnsupported:
      f.data[0] = 0xE0;
      break;
    case SdoCommand::kUploadSegmented:
      f.data[0] = 0x41;
      break;
  }
  put_le(f.data, 1, msg.index, 2);
  f.data[3] = msg.subindex;
  const bool carries_value =
      msg.command == SdoCommand::kDownloadRequest || msg.command == SdoCommand::kUploadResponse ||
      msg.command == SdoCommand::kAbort || msg.command == SdoCommand::kUploadSegmented;
  if (carries_value)
    put_le(f.data, 4, msg.value,
           msg.command == SdoCommand::kAbort || msg.command == SdoCommand::kUploadSegmented ||
                   size == 0
               ? 4
               : size);
  return f;
}

bool decode_sdo(const CanFrame& frame, SdoMessage& msg) {
  if (frame.len != 8) return false;
  const std::uint8_t cmd = frame.data[0];
  msg.index = static_cast<std::uint16_t>(get_le(frame.data, 1, 2));
  msg.subindex = frame.data[3];
  msg.size = 0;
  msg.value = 0;
  // Upload request (0x40) and expedited upload response (0x4x, e set) share cs = 2.
  const std::uint8_t cs = cmd >> 5;
  const bool expedited = (cmd & 0x02) != 0;
  const bool size_set = (cmd & 0x01) != 0;
  const std::uint8_t size = size_set ? static_cast<std::uint8_t>(4 - ((cmd >> 2) & 0x03)) : 0;
  switch (cs) {
    case 1:
      msg.command = expedited ? SdoCommand::kDownloadRequest : SdoCommand::kUnsupported;
      break;
    case 2:
      // 0x40: the request (and a segmented response without size, not used); 0x41: the
      // segmented initiate response with the size indicated.
      msg.command = expedited  ? SdoCommand::kUploadResponse
                    : size_set ? SdoCommand::kUploadSegmented
                               : SdoCommand::kUploadRequest;
      break;
    case 3:
      msg.command = SdoCommand::kDownloadResponse;
      break;
    case 4:
      msg.command = SdoCommand::kAbort;
      break;
    default:
      msg.command = SdoCommand::kUnsupported;
      break;
  }
  if (msg.command == SdoCommand::kDownloadRequest || msg.command == SdoCommand::kUploadResponse) {
    msg.size = size;
    msg.value = get_le(frame.data, 4, size != 0 ? size : 4);
  } else if (msg.command == SdoCommand::kAbort || msg.command == SdoCommand::kUploadSegmented) {
    msg.value = get_le(frame.data, 4, 4);
  }
  return true;
}

CanFrame make_sdo_upload_segment_request(std::uint32_t cob_id, bool toggle) {
  return make_toggle_frame(cob_id, 0x60, toggle);
}

CanFrame make_sdo_segment(std::uint32_t cob_id, bool toggle, const std::uint8_t* data,
                                 std::size_t n, bool last) {
  CanFrame f;
  f.id = cob_id;
  f.len = 8;
  if (n > 7) n = 7;
  f.data[0] = static_cast<std::uint8_t>((toggle ? 0x10 : 0x00) | ((7 - n) << 1) | (last ? 1 : 0));
  for (std::size_t k = 0; k < n; ++k) f.data[1 + k] = data[k];
  return f;
}

bool decode_sdo_segment(const CanFrame& frame, bool& toggle,
                               std::array<std::uint8_t, 7>& data, std::size_t& n, bool& last) {
  if (frame.len != 8 || (frame.data[0] >> 5) != 0) return false;
  toggle = (frame.data[0] & 0x10) != 0;
  n = 7 - ((frame.data[0] >> 1) & 0x07);
  last = (frame.data[0] & 0x01) != 0;
  for (std::size_t k = 0; k < 7; ++k) data[k] = frame.data[1 + k];
  return true;
}

bool decode_sdo_upload_segment_request(const CanFrame& frame, bool& toggle) {
  return decode_toggle_frame(frame, 0x60, toggle);
}

CanFrame make_sdo_download_initiate(std::uint32_t cob_id, std::uint16_t index,
                                    std::uint8_t subindex, std::uint32_t size) {
  CanFrame f;
  f.id = cob_id;
  f.len = 8;
  f.data[0] = 0x21;
  put_le(f.data, 1, index, 2);
  f.data[3] = subindex;
  put_le(f.data, 4, size, 4);
  return f;
}

bool decode_sdo_download_initiate(const CanFrame& frame, std::uint16_t& index,
                                  std::uint8_t& subindex, std::uint32_t& size) {
  if (frame.len != 8 || (frame.data[0] != 0x20 && frame.data[0] != 0x21)) return false;
  index = static_cast<std::uint16_t>(get_le(frame.data, 1, 2));
  subindex = frame.data[3];
  size = frame.data[0] == 0x21 ? static_cast<std::uint32_t>(get_le(frame.data, 4, 4)) : 0;
  return true;
}

CanFrame make_sdo_download_segment_response(std::uint32_t cob_id, bool toggle) {
  return make_toggle_frame(cob_id, 0x20, toggle);
}

bool decode_sdo_download_segment_response(const CanFrame& frame, bool& toggle) {
  return decode_toggle_frame(frame, 0x20, toggle);
}

CanFrame make_emcy(std::uint16_t cob_id_base, std::uint8_t node, const EmcyMessage& emcy) {
  CanFrame f;
  f.id = static_cast<std::uint32_t>(cob_id_base) + node;
  f.len = 8;
  put_le(f.data, 0, emcy.error_code, 2);
  f.data[2] = emcy.error_register;
  for (std::size_t i = 0; i < 5; ++i) f.data[3 + i] = emcy.vendor[i];
  return f;
}

bool decode_emcy(const CanFrame& frame, EmcyMessage& emcy) {
  if (frame.len != 8) return false;
  emcy.error_code = static_cast<std::uint16_t>(get_le(frame.data, 0, 2));
  emcy.error_register = frame.data[2];
  for (std::size_t i = 0; i < 5; ++i) emcy.vendor[i] = frame.data[3 + i];
  return true;
}

int encode_pdo(const PdoLayout& layout, std::uint8_t node, const PdoValues& values,
               CanFrame& frame) {
  frame = CanFrame{};
  frame.id = layout.cob_id(node);
  int clipped = 0;
  std::size_t at = 0;
  for (const PdoField& f : layout.fields) {
    if (at + f.size_bytes > 8) break;  // rejected by validate()
    std::uint32_t raw = 0;
    if (f.signal != PdoSignal::kPadding) {
      const double bits = 8.0 * f.size_bytes;
      const double lo = f.is_signed ? -std::exp2(bits - 1) : 0.0;
      const double hi = f.is_signed ? std::exp2(bits - 1) - 1 : std::exp2(bits) - 1;
      double r = std::round(value(values, f.signal) / f.scale);
      if (!std::isfinite(r)) {
        r = 0.0;
        ++clipped;
      } else if (r < lo || r > hi) {
        r = r < lo ? lo : hi;
        ++clipped;
      }
      raw = f.is_signed ? static_cast<std::uint32_t>(static_cast<std::int64_t>(r))
                        : static_cast<std::uint32_t>(r);
    }
    put_le(frame.data, at, raw, f.size_bytes);
    at += f.size_bytes;
  }
  frame.len = static_cast<std::uint8_t>(at);
  return clipped;
}

bool decode_pdo(const PdoLayout& layout, const CanFrame& frame, PdoValues& values) {
  if (frame.len != layout.payload_bytes() || frame.len > 8) return false;
  std::size_t at = 0;
  for (const PdoField& f : layout.fields) {
    const std::uint32_t raw = get_le(frame.data, at, f.size_bytes);
    at += f.size_bytes;
    if (f.signal == PdoSignal::kPadding) continue;
    double v;
    if (f.is_signed) {
      const unsigned shift = 32u - 8u * f.size_bytes;
      v = static_cast<double>(static_cast<std::int32_t>(raw << shift) >> shift);
    } else {
      v = static_cast<double>(raw);
    }
    value(values, f.signal) = v * f.scale;
  }
  return true;
}

const char* sdo_abort_text(std::uint32_t code) {
  switch (code) {
    case 0x05030000:
      return "toggle bit not alternated";
    case 0x05040000:
      return "SDO protocol timed out";
    case 0x05040001:
      return "client/server command specifier not valid or unknown";
    case 0x05040002:
      return "invalid block size";
    case 0x05040003:
      return "invalid sequence number";
    case 0x05040004:
      return "CRC error";
    case 0x05040005:
      return "out of memory";
    case 0x06010000:
      return "unsupported access to an object";
    case 0x06010001:
      return "attempt to read a write-only object";
    case 0x06010002:
      return "attempt to write a read-only object";
    case 0x06020000:
      return "object does not exist in the object dictionary";
    case 0x06040041:
      return "object cannot be mapped to the PDO";
    case 0x06040042:
      return "number and length of the objects to be mapped would exceed the PDO length";
    case 0x06040043:
      return "general parameter incompatibility";
    case 0x06040047:
      return "general internal incompatibility in the device";
    case 0x06060000:
      return "access failed due to a hardware error";
    case 0x06070010:
      return "data type does not match, length of service parameter does not match";
    case 0x06070012:
      return "data type does not match, length of service parameter too high";
    case 0x06070013:
      return "data type does not match, length of service parameter too low";
    case 0x06090011:
      return "sub-index does not exist";
    case 0x06090030:
      return "invalid value for parameter";
    case 0x06090031:
      return "value of parameter written too high";
    case 0x06090032:
      return "value of parameter written too low";
    case 0x06090036:
      return "maximum value is less than minimum value";
    case 0x060A0023:
      return "resource not available: SDO connection";
    case 0x08000000:
      return "general error";
    case 0x08000020:
      return "data cannot be transferred or stored to the application";
    case 0x08000021:
      return "data cannot be transferred or stored to the application because of local control";
    case 0x08000022:
      return "data cannot be transferred or stored to the application because of the present "
             "device state";
    case 0x08000023:
      return "object dictionary dynamic generation failed or no object dictionary present";
    case 0x08000024:
      return "no data available";
  }
  return "unknown abort code";
}

}  // namespace cablecue::drivers::canopen
