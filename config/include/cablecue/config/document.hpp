#pragma once
/// @file
/// The configuration as files: an entry file and the files it includes, split into top-level
/// sections (`machine:`, `controller:`, ...).
///
/// Include mechanism: the top level of any file may have the key `include`, a file name or a list
/// of file names, each resolved relative to the directory of the including file (absolute names
/// stay as they are). Included files are read depth first in the order listed, after the
/// including file's own sections. Every other top-level key is a section; a section may be
/// defined in one file only:
///
/// ```yaml
/// # config/cablecue.yaml
/// include: [machine.yaml, controller.yaml, plant.yaml]
/// ```

#include <yaml-cpp/yaml.h>

#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "cablecue/config/diagnostics.hpp"
#include "cablecue/config/yaml_reader.hpp"

namespace cablecue::config {

/// The name of the include key.
inline constexpr std::string_view kIncludeKey = "include";

/// One top-level section and where it is defined.
struct Section {
  std::string name;
  std::string file;     ///< as shown in messages: the entry's name as given, includes joined to it
  YAML::Mark key_mark;  ///< position of the section's key
  YAML::Node value;
};

/// The entry file and everything it includes.
struct Document {
  std::vector<std::string> files;  ///< entry first, then included files in the order read
  std::vector<Section> sections;   ///< in the order read; names are unique
  /// False when a file could not be opened or parsed (its sections are missing, so "missing
  /// section" errors would be noise).
  bool complete = true;

  [[nodiscard]] const Section* find(std::string_view name) const;
};

/// Reads `entry` and its includes. Reported into `diagnostics` (nothing thrown): files that
/// cannot be opened (at the include that names them), YAML syntax errors, a file with more than
/// one YAML document, a top level that is not a map, a file included twice or in a cycle, and a
/// section defined twice. An empty file is an empty map.
Document load_document(const std::filesystem::path& entry, Diagnostics& diagnostics);

}  // namespace cablecue::config
