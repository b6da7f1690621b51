#include "cablecue/daemon/live_reload.hpp"

namespace cablecue::daemon {

bool reload_live_settings(const std::filesystem::path& path, config::Configuration& running,
                          std::mutex& serialise, const LiveHandOver& hand_over,
                          std::string& error) {
  const std::lock_guard lock(serialise);
  const auto loaded = config::load_live_settings(path, running);
  if (!loaded) {
    error = loaded.error_text();
    return false;
  }
  if (std::string refused = hand_over(loaded.value()); !refused.empty()) {
    error = std::move(refused);
    return false;
  }
  config::apply_live_settings(loaded.value(), running.controller);
  return true;
}

}  // namespace cablecue::daemon
