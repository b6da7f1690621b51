#pragma once
/// @file
/// Section `plant` → PlantSettings (core/plant_settings.hpp). Every key is optional and defaults
/// to the struct's value.

#include "cablecue/config/validation.hpp"
#include "cablecue/config/yaml_reader.hpp"
#include "cablecue/plant/plant_settings.hpp"

namespace cablecue::config {

/// Reads the `plant` map into `settings`.
void read_plant_section(MapReader& reader, plant::PlantSettings& settings);

}  // namespace cablecue::config
