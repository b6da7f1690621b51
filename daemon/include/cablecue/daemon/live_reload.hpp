#pragma once
/// @file
/// One live-settings reload at a time (config/live_settings.hpp). cablecued reloads from two
/// threads — SIGHUP on the main thread (main.cpp) and `cablecuectl reload` on the command
/// server's — and each reads the configuration file, hands the live settings to the cycle and
/// then writes them into the running configuration. Two at once would write the running
/// configuration together (a data race), and the older could be written last while the cycle
/// runs the newer. `reload_live_settings` holds `serialise` for the whole reload; only
/// non-real-time threads take it (the cycle answers the hand-over through its lock-free rings
/// and never sees the mutex).

#include <filesystem>
#include <functional>
#include <mutex>
#include <string>

#include "cablecue/config/configuration.hpp"
#include "cablecue/config/live_settings.hpp"

namespace cablecue::daemon {

/// Hands the live settings to the cycle and waits for its answer: "" when the cycle took them,
/// else why not.
using LiveHandOver = std::function<std::string(const config::LiveSettings& live)>;

/// Under `serialise`: loads `path` (config::load_live_settings against `running`), hands the
/// live settings over and, when the cycle took them, applies them to `running.controller`.
/// False with `error` (the file's errors, or the hand-over's answer) otherwise; `running` is
/// then unchanged.
bool reload_live_settings(const std::filesystem::path& path, config::Configuration& running,
                          std::mutex& serialise, const LiveHandOver& hand_over, std::string& error);

}  // namespace cablecue::daemon
