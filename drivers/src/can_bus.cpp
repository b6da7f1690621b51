#include "cablecue/drivers/can_bus.hpp"

#include "cablecue/platform/clock.hpp"

#include <linux/can/error.h>
#include <time.h>

namespace cablecue::drivers {

const char* to_string(BusState state) {
  switch (state) {
    case BusState::kActive:
      return "active";
    case BusState::kErrorWarning:
      return "error-warning";
    case BusState::kErrorPassive:
      return "error-passive";
    case BusState::kBusOff:
      return "bus-off";
    case BusState::kDown:
      return "down";
  }
  return "?";
}

const char* to_string(SendResult result) {
  switch (result) {
    case SendResult::kSent:
      return "sent";
    case SendResult::kQueueFull:
      return "queue-full";
    case SendResult::kBusDown:
      return "bus-down";
    case SendResult::kInvalidFrame:
      return "invalid-frame";
  }
  return "?";
}

BusErrorInfo decode_error_frame(std::uint32_t error_class,
                                const std::array<std::uint8_t, 8>& data) {
  BusErrorInfo info;
  info.tx_timeout = (error_class & CAN_ERR_TX_TIMEOUT) != 0;
  info.lost_arbitration = (error_class & CAN_ERR_LOSTARB) != 0;
  info.controller = (error_class & CAN_ERR_CRTL) != 0;
  info.protocol = (error_class & CAN_ERR_PROT) != 0;
  info.transceiver = (error_class & CAN_ERR_TRX) != 0;
  info.no_ack = (error_class & CAN_ERR_ACK) != 0;
  info.bus_off = (error_class & CAN_ERR_BUSOFF) != 0;
  info.bus_error = (error_class & CAN_ERR_BUSERROR) != 0;
  info.restarted = (error_class & CAN_ERR_RESTARTED) != 0;
  if (info.controller) {
    const std::uint8_t c = data[1];
    info.rx_overflow = (c & (CAN_ERR_CRTL_RX_OVERFLOW | CAN_ERR_CRTL_TX_OVERFLOW)) != 0;
    info.error_warning = (c & (CAN_ERR_CRTL_RX_WARNING | CAN_ERR_CRTL_TX_WARNING)) != 0;
    info.error_passive = (c & (CAN_ERR_CRTL_RX_PASSIVE | CAN_ERR_CRTL_TX_PASSIVE)) != 0;
    info.back_to_active = (c & CAN_ERR_CRTL_ACTIVE) != 0;
  }
  return info;
}

void account_send(BusStatistics& stats, BusState& state, SendResult result,
                  std::uint32_t down_after) {
  switch (result) {
    case SendResult::kSent:
      ++stats.tx_frames;
      stats.consecutive_send_failures = 0;
      if (state == BusState::kDown) {  // bus-off waits for the restart report
        state = BusState::kActive;
        ++stats.restarted;
      }
      return;
    case SendResult::kQueueFull:
      ++stats.tx_queue_full;
      break;
    case SendResult::kBusDown:
    case SendResult::kInvalidFrame:
      ++stats.tx_failed;
      break;
  }
  if (result == SendResult::kInvalidFrame) return;  // the caller's fault, not the bus's
  ++stats.consecutive_send_failures;
  const bool down_now =
      result == SendResult::kBusDown || stats.consecutive_send_failures >= down_after;
  if (down_now && state != BusState::kDown && state != BusState::kBusOff) {
    state = BusState::kDown;
    ++stats.bus_down;
  }
}

BusState next_bus_state(BusState state, const BusErrorInfo& info) {
  if (info.bus_off) return BusState::kBusOff;
  if (info.restarted) state = BusState::kActive;
  if (state == BusState::kBusOff || state == BusState::kDown) return state;
  if (info.error_passive) return BusState::kErrorPassive;
  if (info.error_warning) return BusState::kErrorWarning;
  if (info.back_to_active) return BusState::kActive;
  return state;
}

void account_error(BusStatistics& stats, BusState& state, const BusErrorInfo& info) {
  ++stats.rx_error_frames;
  if (info.lost_arbitration) ++stats.lost_arbitration;
  if (info.no_ack) ++stats.no_ack;
  if (info.tx_timeout || info.protocol || info.transceiver || info.bus_error || info.rx_overflow)
    ++stats.controller_problems;
  const BusState next = next_bus_state(state, info);
  if (next != state) {
    switch (next) {
      case BusState::kBusOff:
        ++stats.bus_off;
        break;
      case BusState::kErrorPassive:
        ++stats.error_passive;
        break;
      case BusState::kErrorWarning:
        ++stats.error_warning;
        break;
      case BusState::kActive:
        ++stats.restarted;
        if (info.restarted) stats.consecutive_send_failures = 0;  // a fresh controller
        break;
      case BusState::kDown:
        break;
    }
  }
  state = next;
}

}  // namespace cablecue::drivers
