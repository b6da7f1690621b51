#pragma once
/// @file
/// Which configuration file a program reads (docs/interfaces.md: every program takes `--config
/// FILE`).
///
/// Rule, in order:
/// 1. `--config FILE` when given.
/// 2. A program run from inside the source tree (its executable lies under CABLECUE_SOURCE_DIR,
///    as build/bin/ does): the source tree's `config/cablecue.yaml`. So a development build never
///    picks up a stale installed configuration.
/// 3. Any other (installed) program: `/etc/cablecue/cablecue.yaml` if it exists, else the source
///    tree's file if that exists, else `/etc/cablecue/cablecue.yaml` (so the error names it).

#include <filesystem>
#include <string>
#include <string_view>

namespace cablecue::config {

/// The installed configuration's entry file.
inline constexpr std::string_view kInstalledConfigPath = "/etc/cablecue/cablecue.yaml";

/// `<CABLECUE_SOURCE_DIR>/config/cablecue.yaml`.
std::filesystem::path source_tree_config_path();

/// The rule above without touching the system (for tests): `executable` is the running program,
/// `source_dir` the source tree, `*_exists` whether those files exist.
std::filesystem::path choose_default_config_path(const std::filesystem::path& executable,
                                                 const std::filesystem::path& source_dir,
                                                 bool installed_exists, bool source_exists);

/// The default for this process (reads /proc/self/exe and checks the candidate files).
std::filesystem::path default_config_path();

/// `cli_value` if not empty, else default_config_path().
std::filesystem::path resolve_config_path(std::string_view cli_value);

/// Help text for the `--config` option, naming the default this process would use.
std::string config_option_help();

}  // namespace cablecue::config
