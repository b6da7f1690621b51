#pragma once
/// @file
/// CiA 402 power state machine (docs/can-protocol.md): statusword decoding, the master's choice of
/// the next controlword (one transition per cycle) and the drive's reaction to a controlword.

#include <cstdint>

namespace cablecue::drivers::cia402 {

/// Power states of a CiA 402 drive.
enum class State : std::uint8_t {
  kNotReadyToSwitchOn,
  kSwitchOnDisabled,
  kReadyToSwitchOn,
  kSwitchedOn,
  kOperationEnabled,
  kQuickStopActive,
  kFaultReactionActive,
  kFault,
  kUnknown,  ///< statusword matches no row of the table
};
const char* to_string(State state);

/// Controlword commands (bits 0–3 and 7).
namespace controlword {
inline constexpr std::uint16_t kDisableVoltage = 0x00;
inline constexpr std::uint16_t kQuickStop = 0x02;
inline constexpr std::uint16_t kShutdown = 0x06;
inline constexpr std::uint16_t kSwitchOn = 0x07;  ///< also "disable operation"
inline constexpr std::uint16_t kEnableOperation = 0x0F;
inline constexpr std::uint16_t kFaultReset = 0x80;  ///< acts on the rising edge of bit 7
}  // namespace controlword

/// Statusword bits beyond the state pattern.
namespace statusword {
inline constexpr std::uint16_t kVoltageEnabled = 0x0010;
inline constexpr std::uint16_t kWarning = 0x0080;
inline constexpr std::uint16_t kRemote = 0x0200;
inline constexpr std::uint16_t kTargetReached = 0x0400;
}  // namespace statusword

/// State from a statusword (mask/value table of docs/can-protocol.md).
State decode_statusword(std::uint16_t statusword);
/// The drive's statusword pattern for `state` (with the remote bit, voltage-enabled where
/// powered).
std::uint16_t encode_statusword(State state);

/// What the master wants from a drive.
enum class Target : std::uint8_t {
  kDisabled,   ///< down to switch on disabled, one transition per cycle
  kEnabled,    ///< up to operation enabled, one transition per cycle
  kQuickStop,  ///< quick stop from operation enabled, hold there
};

/// The master's next controlword for a drive in `current` heading to `target`. In Fault with a
/// reset requested, bit 7 alternates so that every other cycle is a rising edge.
std::uint16_t next_controlword(State current, Target target, bool fault_reset_requested,
                               std::uint16_t previous_controlword);

/// The drive's next state after receiving `controlword` (previous one for the bit-7 edge).
/// States the drive leaves by itself (not ready, fault reaction) are returned unchanged.
State apply_controlword(State current, std::uint16_t controlword,
                        std::uint16_t previous_controlword);

}  // namespace cablecue::drivers::cia402
