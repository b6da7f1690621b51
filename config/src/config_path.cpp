#include "cablecue/config/config_path.hpp"

#include <algorithm>
#include <string>

#ifndef CABLECUE_SOURCE_DIR
#error "CABLECUE_SOURCE_DIR must be defined by the build"
#endif

namespace cablecue::config {

namespace fs = std::filesystem;

fs::path source_tree_config_path() {
  return fs::path(CABLECUE_SOURCE_DIR) / "config" / "cablecue.yaml";
}

namespace {

bool is_inside(const fs::path& file, const fs::path& dir) {
  const fs::path f = file.lexically_normal();
  const fs::path d = dir.lexically_normal();
  auto fi = f.begin();
  for (auto di = d.begin(); di != d.end(); ++di, ++fi) {
    if (di->empty()) {
      continue;  // trailing separator
    }
    if (fi == f.end() || *fi != *di) {
      return false;
    }
  }
  return true;
}

}  // namespace

fs::path choose_default_config_path(const fs::path& executable, const fs::path& source_dir,
                                    bool installed_exists, bool source_exists) {
  fs::path source_config = source_dir / "config" / "cablecue.yaml";
  fs::path installed(kInstalledConfigPath);
  if (!executable.empty() && is_inside(executable, source_dir)) {
    return source_config;
  }
  if (installed_exists) {
    return installed;
  }
  if (source_exists) {
    return source_config;
  }
  return installed;
}

fs::path default_config_path() {
  std::error_code ec;
  fs::path executable = fs::read_symlink("/proc/self/exe", ec);
  if (ec) {
    executable.clear();
  }
  fs::path source_dir = fs::weakly_canonical(fs::path(CABLECUE_SOURCE_DIR), ec);
  if (ec) {
    source_dir = fs::path(CABLECUE_SOURCE_DIR);
  }
  const bool installed_exists = fs::is_regular_file(fs::path(kInstalledConfigPath), ec);
  const bool source_exists = fs::is_regular_file(source_tree_config_path(), ec);
  return choose_default_config_path(executable, source_dir, installed_exists, source_exists);
}

fs::path resolve_config_path(std::string_view cli_value) {
  if (!cli_value.empty()) {
    return fs::path(cli_value);
  }
  return default_config_path();
}

std::string config_option_help() {
  return "configuration entry file (default: " + default_config_path().string() + ")";
}

}  // namespace cablecue::config
