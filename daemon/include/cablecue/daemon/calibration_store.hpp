#pragma once
/// @file
/// The encoder calibration kept between runs of the daemon (docs/operating.md, homing): the
/// per-cable offsets the estimator's calibration produced (StateEstimator::calibrate), the
/// load-cell tensions it was taken at, and the pose the platform was believed to rest at when the
/// file was written, with a hash of the machine configuration it belongs to.
///
/// One JSON file, `calibration.json` in `daemon.state_directory` (docs/interfaces.md gives its
/// keys), written atomically: a temporary file in the same directory, fsync, rename over the old
/// one, fsync of the directory; a crash leaves the old file or the new one, never a mix. Reading
/// validates it like every external input: a file that cannot be read, is not the expected
/// object, has a value out of range or a machine hash of another configuration is not used, and
/// the result says why. Non-real-time only (file I/O, allocation).

#include <cstdint>
#include <filesystem>
#include <string>

#include "cablecue/config/daemon_settings.hpp"
#include "cablecue/model/machine.hpp"
#include "cablecue/model/robot_model.hpp"
#include "cablecue/model/types.hpp"
#include "cablecue/model/winch.hpp"

namespace cablecue::daemon {

/// The file's name inside the state directory.
inline constexpr const char* kCalibrationFileName = "calibration.json";
/// Files larger than this are not read (a calibration is well below 4 KiB).
inline constexpr std::uintmax_t kMaxCalibrationFileBytes = 65536;

/// What is stored (trivially copyable: the cycle hands it over through a triple buffer).
struct StoredCalibration {
  WinchCalibration calibration;     ///< l_i0, θ_i0, s_i as the estimator uses them
  Input tensions = Input::Zero();   ///< N, the load cells when the calibration was taken
  State pose = neutral_state();     ///< believed platform state when stored (velocities 0)
  std::uint64_t machine_hash = 0;   ///< machine_hash() of the configuration it belongs to
};

/// FNV-1a (64 bit) over the geometry (pulley outlets, platform anchors), every winch parameter
/// and the cables' axial stiffness, each printed with 17 significant digits: what the
/// offsets depend on. A different value of any of them gives (almost surely) another hash.
std::uint64_t machine_hash(const MachineParameters& machine);
/// 16 lower-case hex digits.
std::string machine_hash_text(std::uint64_t hash);

enum class CalibrationLoadStatus : std::uint8_t {
  kOk,
  kMissing,       ///< no file (first start, or never homed)
  kUnreadable,    ///< exists but cannot be read (permissions, too large, not a regular file)
  kMalformed,     ///< not JSON, a key missing or unknown, a value of the wrong type or range
  kOtherMachine,  ///< the machine hash differs from the configuration's
};
const char* to_string(CalibrationLoadStatus status);

struct CalibrationLoadResult {
  CalibrationLoadStatus status = CalibrationLoadStatus::kMissing;
  std::string message;  ///< why it is not used (empty when kOk)
  StoredCalibration value;
};

/// The file's path in `directory`.
std::filesystem::path calibration_file(const std::filesystem::path& directory);

/// Reads and validates the calibration in `directory` for `machine`.
CalibrationLoadResult load_calibration(const std::filesystem::path& directory,
                                       const MachineParameters& machine);

/// The file's text for `c` (what store_calibration writes).
std::string calibration_json(const StoredCalibration& c);
/// Parses and validates a file's text against the expected machine hash (load_calibration
/// without the file: for tests and tools).
CalibrationLoadResult parse_calibration(const std::string& text, std::uint64_t expected_hash);

/// Whether a calibration read at start may be used: only a valid file of this machine, and only
/// with multi-turn absolute encoders (incremental counts restart at power-up, so stored offsets
/// say nothing about the platform after a power cycle). False with the reason in `why`.
bool usable_at_start(const CalibrationLoadResult& loaded, config::EncoderKind encoder,
                     std::string& why);

/// Writes `c` atomically into `directory` (created 0750 if missing). False with `error` naming
/// the path and the system error.
bool store_calibration(const std::filesystem::path& directory, const StoredCalibration& c,
                       std::string& error);

}  // namespace cablecue::daemon
