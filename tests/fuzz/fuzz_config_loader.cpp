// Fuzz target: the YAML configuration loader (config/configuration.hpp). The input is written as
// the entry file fuzz.yaml of a directory made once per process, beside copies of the shipped
// configuration files, so that `include:` can pull in the real sections (or the entry itself,
// a cycle). Any file is either loaded into a configuration the components' own validate()
// functions accept, or refused with located errors; nothing throws, hangs or reads without end.
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <system_error>

#include "cablecue/config/configuration.hpp"
#include "fuzz_input.hpp"
#include "fuzz_targets.hpp"

namespace cablecue::fuzz {

namespace {

namespace fs = std::filesystem;

/// Inputs above this are skipped: real configuration files are a few kB, and yaml-cpp's run time
/// grows faster than linearly on some pathological inputs.
constexpr std::size_t kMaxInputBytes = 64 * 1024;

// The per-process directory, removed at exit.
class ConfigDirectory {
 public:
  ConfigDirectory() {
    std::error_code ec;
    dir_ = fs::temp_directory_path(ec) / ("cablecue-fuzz-config-" + std::to_string(::getpid()));
    fs::remove_all(dir_, ec);
    fs::create_directories(dir_, ec);
    FUZZ_CHECK(!ec);
    for (const auto& entry : fs::directory_iterator(fs::path(CABLECUE_SOURCE_DIR) / "config")) {
      if (entry.path().extension() != ".yaml") continue;
      fs::copy_file(entry.path(), dir_ / entry.path().filename(), ec);
      FUZZ_CHECK(!ec);
    }
    entry_ = dir_ / "fuzz.yaml";
  }
  ~ConfigDirectory() {
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }
  ConfigDirectory(const ConfigDirectory&) = delete;
  ConfigDirectory& operator=(const ConfigDirectory&) = delete;

  const fs::path& entry() const { return entry_; }

 private:
  fs::path dir_;
  fs::path entry_;
};

void check_loaded(const config::Configuration& c, const fs::path& entry) {
  FUZZ_CHECK(!c.files.empty());
  FUZZ_CHECK(c.files.front() == entry.lexically_normal().string());
  // The loader never accepts what the components refuse.
  FUZZ_CHECK(drivers::validate(c.can).empty());
  FUZZ_CHECK(config::validate(c.daemon.reference.input).empty());
  FUZZ_CHECK(config::validate(c.daemon.telemetry).empty());
  FUZZ_CHECK(config::validate(c.daemon.command).empty());
  FUZZ_CHECK(c.daemon.reference.input.bounds.is_valid());
  for (const auto& w : c.warnings) FUZZ_CHECK(!w.message.empty());
}

}  // namespace

int fuzz_config_loader(const std::uint8_t* data, std::size_t size) {
  if (size > kMaxInputBytes) return -1;
  static const ConfigDirectory directory;
  {
    std::ofstream out(directory.entry(), std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
    FUZZ_CHECK(out.good());
  }
  const auto result = config::load_configuration(directory.entry());
  if (result.ok()) {
    FUZZ_CHECK(result.errors().empty());
    check_loaded(result.value(), directory.entry());
  } else {
    FUZZ_CHECK(!result.errors().empty());
    for (const auto& e : result.errors()) FUZZ_CHECK(!e.message.empty());
    FUZZ_CHECK(!result.error_text().empty());
  }
  return 0;
}

}  // namespace cablecue::fuzz
