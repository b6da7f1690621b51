#pragma once
/// @file
/// Live reload (SIGHUP, docs/architecture.md): the settings that may change while the controller
/// runs — weights and references (paper §3.2). A reload parses and validates the whole
/// configuration with the same loader as start-up, then requires every other key to be unchanged: a
/// file that changes e.g. `controller.horizon` is rejected whole, each change reported at its key
/// ("cannot change while running (restart to apply): running 40, file 60").
///
/// Parse off the real-time thread; hand the LiveSettings to the cycle at a cycle boundary.

#include <filesystem>
#include <span>
#include <string_view>
#include <vector>

#include "cablecue/config/configuration.hpp"

namespace cablecue::config {

/// The live-reloadable subset of ControllerSettings.
struct LiveSettings {
  control::CostWeights weights;                 ///< W_y, W_x, W_xN, W_u
  Vector3 neutral_position;                     ///< x̂ position, m
  control::InputReferenceMode input_reference;  ///< how û is chosen
  double uniform_input_reference_kN;            ///< û (or the value û is nearest to)
};

/// Key paths that may differ between the running configuration and a reloaded one.
std::span<const std::string_view> live_keys();

/// Whether `path` (e.g. "controller.input_weight") may change live.
bool is_live_key(std::string_view path);

LiveSettings live_settings(const control::ControllerSettings& settings);
void apply_live_settings(const LiveSettings& live, control::ControllerSettings& settings);

/// One error per non-live key whose value differs between `running` and `reloaded` (or that
/// only one of them has), located in `reloaded`.
std::vector<Diagnostic> non_live_changes(const Configuration& running,
                                         const Configuration& reloaded);

/// Loads `path` as load_configuration does and returns its live settings, or the errors
/// (including changes of non-live keys with respect to `running`).
ConfigResult<LiveSettings> load_live_settings(const std::filesystem::path& path,
                                              const Configuration& running);

}  // namespace cablecue::config
