#pragma once
// Conversion between our CanFrame and the kernel's struct can_frame (also the unix-link wire
// format, 16 bytes).

#include <linux/can.h>

#include <cstring>

#include "cablecue/drivers/can_bus.hpp"

namespace cablecue::drivers::detail {

inline bool to_linux(const CanFrame& in, can_frame& out) {
  const std::uint32_t max_id = (in.flags & CanFrame::kExtended) ? CAN_EFF_MASK : CAN_SFF_MASK;
  if (in.len > 8 || in.id > max_id) return false;
  std::memset(&out, 0, sizeof out);
  out.can_id = in.id;
  if (in.flags & CanFrame::kExtended) out.can_id |= CAN_EFF_FLAG;
  if (in.flags & CanFrame::kRemote) out.can_id |= CAN_RTR_FLAG;
  out.len = in.len;
  std::memcpy(out.data, in.data.data(), 8);
  return true;
}

inline CanFrame from_linux(const can_frame& in) {
  CanFrame out;
  if (in.can_id & CAN_EFF_FLAG) {
    out.flags |= CanFrame::kExtended;
    out.id = in.can_id & CAN_EFF_MASK;
  } else {
    out.id = in.can_id & CAN_SFF_MASK;
  }
  if (in.can_id & CAN_RTR_FLAG) out.flags |= CanFrame::kRemote;
  out.len = in.len > 8 ? 8 : in.len;
  std::memcpy(out.data.data(), in.data, 8);
  return out;
}

}  // namespace cablecue::drivers::detail
