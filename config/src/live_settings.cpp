#include "cablecue/config/live_settings.hpp"

#include <algorithm>
#include <array>

namespace cablecue::config {

namespace {

constexpr std::array<std::string_view, 7> kLiveKeys{
    "controller.output_weight",
    "controller.state_weight",
    "controller.terminal_state_weight",
    "controller.input_weight",
    "controller.neutral_position",
    "controller.input_reference",
    "controller.uniform_input_reference_kN",
};

}  // namespace

std::span<const std::string_view> live_keys() {
  return kLiveKeys;
}

bool is_live_key(std::string_view path) {
  return std::find(kLiveKeys.begin(), kLiveKeys.end(), path) != kLiveKeys.end();
}

LiveSettings live_settings(const control::ControllerSettings& s) {
  return {s.weights, s.neutral_position, s.input_reference, s.uniform_input_reference_kN};
}

void apply_live_settings(const LiveSettings& live, control::ControllerSettings& s) {
  s.weights = live.weights;
  s.neutral_position = live.neutral_position;
  s.input_reference = live.input_reference;
  s.uniform_input_reference_kN = live.uniform_input_reference_kN;
}

std::vector<Diagnostic> non_live_changes(const Configuration& running,
                                         const Configuration& reloaded) {
  std::vector<Diagnostic> changes;
  const auto& before = running.keys.records();
  const auto& after = reloaded.keys.records();
  const std::string restart = "cannot change while running (restart to apply): ";
  for (const auto& [path, record] : after) {
    if (is_live_key(path)) {
      continue;
    }
    const auto it = before.find(path);
    if (it == before.end()) {
      changes.push_back({Severity::kError, record.where, path, restart + "new key"});
    } else if (it->second.value != record.value) {
      changes.push_back({Severity::kError, record.where, path,
                         restart + "running " + it->second.value + ", file " + record.value});
    }
  }
  for (const auto& [path, record] : before) {
    if (!is_live_key(path) && !after.contains(path)) {
      changes.push_back(
          {Severity::kError, reloaded.keys.location(path), path, restart + "key removed"});
    }
  }
  return changes;
}

ConfigResult<LiveSettings> load_live_settings(const std::filesystem::path& path,
                                              const Configuration& running) {
  ConfigResult<Configuration> loaded = load_configuration(path);
  if (!loaded) {
    return ConfigResult<LiveSettings>::failure(loaded.errors());
  }
  Diagnostics changes;
  for (Diagnostic& d : non_live_changes(running, loaded.value())) {
    changes.error(std::move(d.where), std::move(d.key), std::move(d.message));
  }
  if (changes.has_errors()) {
    changes.sort(loaded.value().files);
    return ConfigResult<LiveSettings>::failure(changes.take_errors());
  }
  return ConfigResult<LiveSettings>::success(live_settings(loaded.value().controller));
}

}  // namespace cablecue::config
