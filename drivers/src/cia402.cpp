#include "cablecue/drivers/cia402.hpp"

namespace cablecue::drivers::cia402 {

const char* to_string(State state) {
  switch (state) {
    case State::kNotReadyToSwitchOn:
      return "not ready to switch on";
    case State::kSwitchOnDisabled:
      return "switch on disabled";
    case State::kReadyToSwitchOn:
      return "ready to switch on";
    case State::kSwitchedOn:
      return "switched on";
    case State::kOperationEnabled:
      return "operation enabled";
    case State::kQuickStopActive:
      return "quick stop active";
    case State::kFaultReactionActive:
      return "fault reaction active";
    case State::kFault:
      return "fault";
    case State::kUnknown:
      return "unknown";
  }
  return "?";
}

State decode_statusword(std::uint16_t sw) {
  switch (sw & 0x4F) {
    case 0x00:
      return State::kNotReadyToSwitchOn;
    case 0x40:
      return State::kSwitchOnDisabled;
    case 0x0F:
      return State::kFaultReactionActive;
    case 0x08:
      return State::kFault;
    default:
      break;
  }
  switch (sw & 0x6F) {
    case 0x21:
      return State::kReadyToSwitchOn;
    case 0x23:
      return State::kSwitchedOn;
    case 0x27:
      return State::kOperationEnabled;
    case 0x07:
      return State::kQuickStopActive;
    default:
      return State::kUnknown;
  }
}

std::uint16_t encode_statusword(State state) {
  using statusword::kRemote;
  using statusword::kVoltageEnabled;
  switch (state) {
    case State::kNotReadyToSwitchOn:
      return 0x0000;
    case State::kSwitchOnDisabled:
      return 0x0040 | kRemote;
    case State::kReadyToSwitchOn:
      return 0x0021 | kVoltageEnabled | kRemote;
    case State::kSwitchedOn:
      return 0x0023 | kVoltageEnabled | kRemote;
    case State::kOperationEnabled:
      return 0x0027 | kVoltageEnabled | kRemote;
    case State::kQuickStopActive:
      return 0x0007 | kVoltageEnabled | kRemote;
    case State::kFaultReactionActive:
      return 0x000F | kVoltageEnabled | kRemote;
    case State::kFault:
      return 0x0008 | kRemote;
    case State::kUnknown:
      return 0x0000;
  }
  return 0;
}

std::uint16_t next_controlword(State current, Target target, bool fault_reset_requested,
                               std::uint16_t previous) {
  using namespace controlword;
  if (current == State::kFault) {
    if (!fault_reset_requested) return kDisableVoltage;
    return (previous & kFaultReset) ? kDisableVoltage : kFaultReset;
  }
  switch (target) {
    case Target::kEnabled:
      switch (current) {
        case State::kSwitchOnDisabled:
          return kShutdown;
        case State::kReadyToSwitchOn:
          return kSwitchOn;
        case State::kSwitchedOn:
        case State::kOperationEnabled:
          return kEnableOperation;
        default:
          return kDisableVoltage;  // quick stop active → switch on disabled, then up
      }
    case Target::kDisabled:
      switch (current) {
        case State::kOperationEnabled:
          return kSwitchOn;  // disable operation
        case State::kSwitchedOn:
          return kShutdown;
        default:
          return kDisableVoltage;
      }
    case Target::kQuickStop:
      return (current == State::kOperationEnabled || current == State::kQuickStopActive)
                 ? kQuickStop
                 : kDisableVoltage;
  }
  return kDisableVoltage;
}

State apply_controlword(State s, std::uint16_t cw, std::uint16_t previous) {
  if (s == State::kFault) {
    const bool rising = (cw & controlword::kFaultReset) && !(previous & controlword::kFaultReset);
    return rising ? State::kSwitchOnDisabled : State::kFault;
  }
  if (s == State::kFaultReactionActive || s == State::kNotReadyToSwitchOn || s == State::kUnknown)
    return s;
  if (cw & controlword::kFaultReset) return s;  // fault reset outside fault: no command
  const bool switch_on = (cw & 0x1) != 0;
  const bool enable_voltage = (cw & 0x2) != 0;
  const bool no_quick_stop = (cw & 0x4) != 0;
  const bool enable_operation = (cw & 0x8) != 0;
  if (!enable_voltage) return State::kSwitchOnDisabled;  // transitions 7, 9, 10, 12
  if (!no_quick_stop) {                                  // quick stop: 7, 10, 11
    if (s == State::kOperationEnabled || s == State::kQuickStopActive)
      return State::kQuickStopActive;
    return State::kSwitchOnDisabled;
  }
  if (s == State::kQuickStopActive)  // only disable voltage or enable operation (16) leave it
    return (switch_on && enable_operation) ? State::kOperationEnabled : s;
  if (!switch_on)  // shutdown: 2, 6, 8
    return State::kReadyToSwitchOn;
  if (!enable_operation) {  // switch on (3) / disable operation (5)
    return (s == State::kReadyToSwitchOn || s == State::kOperationEnabled) ? State::kSwitchedOn : s;
  }
  // enable operation (4); from ready to switch on it acts as switch on (3)
  if (s == State::kSwitchedOn || s == State::kOperationEnabled) return State::kOperationEnabled;
  if (s == State::kReadyToSwitchOn) return State::kSwitchedOn;
  return s;
}

}  // namespace cablecue::drivers::cia402
