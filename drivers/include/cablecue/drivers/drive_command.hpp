#pragma once
/// @file
/// What the winch drives should do: the one drive-command type of the supervisor's output and
/// the winch-drive boundary's input.

#include <cstdint>

namespace cablecue::drivers {

/// What the drives should do.
enum class DriveCommand : std::uint8_t {
  kDisable,    ///< power stage off, brakes hold
  kEnable,     ///< CiA 402 power-up to operation enabled, then the torque set-points
  kQuickStop,  ///< quick stop and brake at once
};

}  // namespace cablecue::drivers
