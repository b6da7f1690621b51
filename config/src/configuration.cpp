#include "cablecue/config/configuration.hpp"

#include <array>

#include "cablecue/config/can_section.hpp"
#include "cablecue/config/controller_section.hpp"
#include "cablecue/config/daemon_section.hpp"
#include "cablecue/config/document.hpp"
#include "cablecue/config/estimator_section.hpp"
#include "cablecue/config/machine_section.hpp"
#include "cablecue/config/plant_section.hpp"
#include "cablecue/config/validation.hpp"
#include "cablecue/config/yaml_reader.hpp"

namespace cablecue::config {

namespace {

/// One known top-level section: its name, whether a configuration must have it, and its reader.
struct SectionSpec {
  std::string_view name;
  Presence presence;
  void (*read)(MapReader& reader, Configuration& configuration);
};

// The section table: add new sections here (and a member to Configuration).
constexpr std::array kSections{
    SectionSpec{"machine", Presence::kRequired,
                [](MapReader& r, Configuration& c) { read_machine_section(r, c.machine); }},
    SectionSpec{"controller", Presence::kOptional,
                [](MapReader& r, Configuration& c) { read_controller_section(r, c.controller); }},
    SectionSpec{"plant", Presence::kOptional,
                [](MapReader& r, Configuration& c) { read_plant_section(r, c.plant); }},
    SectionSpec{"estimator", Presence::kOptional,
                [](MapReader& r, Configuration& c) { read_estimator_section(r, c.estimator); }},
    SectionSpec{"can", Presence::kOptional,
                [](MapReader& r, Configuration& c) { read_can_section(r, c.can); }},
    SectionSpec{"daemon", Presence::kOptional,
                [](MapReader& r, Configuration& c) { read_daemon_section(r, c.daemon); }},
};
constexpr std::size_t kSectionCount = kSections.size();

constexpr std::array<std::string_view, kSectionCount> kSectionNames = [] {
  std::array<std::string_view, kSectionCount> names{};
  for (std::size_t i = 0; i < kSectionCount; ++i) {
    names[i] = kSections[i].name;
  }
  return names;
}();

std::size_t section_index(std::string_view name) {
  for (std::size_t i = 0; i < kSectionCount; ++i) {
    if (kSections[i].name == name) {
      return i;
    }
  }
  return kSectionCount;
}

ConfigResult<Configuration> load(const std::filesystem::path& path) {
  Diagnostics diagnostics;
  Configuration cfg;
  const Document document = load_document(path, diagnostics);
  cfg.files = document.files;
  ReadContext context{diagnostics, cfg.keys};
  const SourceLocation entry{path.lexically_normal().string(), 0, 0};

  for (const Section& s : document.sections) {
    if (section_index(s.name) < kSectionCount) {
      continue;
    }
    std::string message = "unknown section";
    const std::string_view guess = closest_match(s.name, kSectionNames);
    if (!guess.empty()) {
      message += " (did you mean " + std::string(guess) + "?)";
    }
    diagnostics.error(to_location(s.file, s.key_mark), s.name, std::move(message));
  }

  std::array<bool, kSectionCount> clean{};
  for (std::size_t i = 0; i < kSectionCount; ++i) {
    const SectionSpec& spec = kSections[i];
    const std::size_t errors_before = diagnostics.error_count();
    if (const Section* s = document.find(spec.name)) {
      MapReader reader(ValueNode(s->value, std::string(spec.name), s->file, s->key_mark, context));
      spec.read(reader, cfg);
      reader.finish();
    } else {
      const bool required = spec.presence == Presence::kRequired;
      if (required && document.complete) {
        diagnostics.error(entry, std::string(spec.name), "missing required section");
      }
      MapReader reader = MapReader::absent(std::string(spec.name), entry, context, required);
      spec.read(reader, cfg);
      reader.finish();
    }
    clean[i] = diagnostics.error_count() == errors_before && document.complete;
  }

  // Cross-field checks only on sections that read cleanly (no follow-up noise from defaults).
  Validator validator(cfg.keys, diagnostics);
  const bool machine_clean = clean[section_index("machine")];
  std::size_t errors_before = diagnostics.error_count();
  if (machine_clean) {
    validate_machine(cfg.machine, validator);
  }
  const bool machine_valid = machine_clean && diagnostics.error_count() == errors_before;
  const bool controller_clean = clean[section_index("controller")];
  if (machine_valid && controller_clean) {
    validate_controller(cfg.controller, cfg.machine, validator);
  }
  // Checks against other sections run when those read cleanly (null otherwise).
  const MachineParameters* machine = machine_valid ? &cfg.machine : nullptr;
  const control::ControllerSettings* controller = controller_clean ? &cfg.controller : nullptr;
  const bool can_clean = clean[section_index("can")];
  const drivers::CanSettings* can = can_clean ? &cfg.can : nullptr;
  if (clean[section_index("estimator")]) {
    validate_estimator(cfg.estimator, controller, can, validator);
  }
  if (can_clean) {
    validate_can(cfg.can, machine, controller, validator);
  }
  if (clean[section_index("daemon")]) {
    validate_daemon(cfg.daemon, machine, controller, validator);
  }

  diagnostics.sort(cfg.files);
  if (diagnostics.has_errors()) {
    return ConfigResult<Configuration>::failure(diagnostics.take_errors());
  }
  cfg.warnings = diagnostics.take_warnings();
  return ConfigResult<Configuration>::success(std::move(cfg));
}

}  // namespace

ConfigResult<Configuration> load_configuration(const std::filesystem::path& path) {
  try {
    return load(path);
  } catch (const std::exception& e) {  // yaml-cpp on malformed trees, allocation failure
    return ConfigResult<Configuration>::failure(
        {Diagnostic{Severity::kError,
                    {path.string(), 0, 0},
                    "",
                    std::string("cannot load the configuration: ") + e.what()}});
  }
}

std::span<const std::string_view> section_names() {
  return kSectionNames;
}

}  // namespace cablecue::config
