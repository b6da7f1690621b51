#pragma once
/// @file
/// The configuration entry point (docs/interfaces.md): `load_configuration("config/cablecue.yaml")`
/// reads the entry file and its includes (document.hpp), every known section with the strict
/// reader (yaml_reader.hpp), and validates across fields and sections. Nothing is thrown: the
/// result holds either the Configuration or every error found, each naming
/// file:line:column, the key, what was expected and what was found.
///
/// ```cpp
/// const auto result = cablecue::config::load_configuration(path);
/// if (!result) { std::cerr << result.error_text(); return 1; }
/// const cablecue::config::Configuration& cfg = result.value();
/// ```
///
/// Sections: `machine` (required), `controller`, `plant`, `estimator`, `can` and `daemon`
/// (optional: their keys default to the built-in values). Adding a section: give Configuration a
/// member, write
/// `read_<name>_section(MapReader&, Settings&)` (and checks with a Validator if needed) in its own
/// file, and add one row to the section table in configuration.cpp.

#include <filesystem>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "cablecue/config/daemon_settings.hpp"
#include "cablecue/config/diagnostics.hpp"
#include "cablecue/control/controller_settings.hpp"
#include "cablecue/drivers/can_settings.hpp"
#include "cablecue/estimator/state_estimator.hpp"
#include "cablecue/model/machine.hpp"
#include "cablecue/plant/plant_settings.hpp"

namespace cablecue::config {

/// Everything the programs are configured with.
struct Configuration {
  MachineParameters machine;
  control::ControllerSettings controller;
  plant::PlantSettings plant;
  estimator::EstimatorSettings estimator;
  drivers::CanSettings can;
  DaemonSettings daemon;

  std::vector<std::string> files;    ///< entry file first, then included files in reading order
  KeyIndex keys;                     ///< every key read: location, default or not, value
  std::vector<Diagnostic> warnings;  ///< valid but questionable settings
};

/// A value or the errors that prevented it (an `expected`-like result; never throws).
template <class T>
class [[nodiscard]] ConfigResult {
 public:
  static ConfigResult success(T value) { return ConfigResult(std::move(value), {}); }
  static ConfigResult failure(std::vector<Diagnostic> errors) {
    return ConfigResult(std::nullopt, std::move(errors));
  }

  [[nodiscard]] bool ok() const { return value_.has_value(); }
  explicit operator bool() const { return ok(); }

  /// Precondition: ok().
  [[nodiscard]] const T& value() const& { return *value_; }
  [[nodiscard]] T& value() & { return *value_; }
  [[nodiscard]] T&& value() && { return std::move(*value_); }

  /// Sorted by file, line and column; empty when ok().
  [[nodiscard]] const std::vector<Diagnostic>& errors() const { return errors_; }
  /// The errors formatted, one per line.
  [[nodiscard]] std::string error_text() const { return format_errors(errors_); }

 private:
  ConfigResult(std::optional<T> value, std::vector<Diagnostic> errors)
      : value_(std::move(value)), errors_(std::move(errors)) {}

  std::optional<T> value_;
  std::vector<Diagnostic> errors_;
};

/// Loads and validates the configuration whose entry file is `path`.
ConfigResult<Configuration> load_configuration(const std::filesystem::path& path);

/// Names of the known top-level sections.
std::span<const std::string_view> section_names();

}  // namespace cablecue::config
