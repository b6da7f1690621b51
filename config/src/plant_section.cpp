#include "cablecue/config/plant_section.hpp"

namespace cablecue::config {

void read_plant_section(MapReader& r, plant::PlantSettings& s) {
  r.optional("relative_tolerance", s.relative_tolerance, RealRange::left_open(0.0, 0.1));
  r.optional("absolute_tolerance", s.absolute_tolerance, RealRange::positive());
  r.optional("drives_relative_tolerance", s.drives_relative_tolerance,
             RealRange::left_open(0.0, 0.1));
  r.optional("drives_absolute_tolerance", s.drives_absolute_tolerance, RealRange::positive());
  r.optional("force_noise_std", s.force_noise_std, RealRange::non_negative());
  r.optional("force_bias_max", s.force_bias_max, RealRange::non_negative());
  r.optional("quantize_encoders", s.quantize_encoders);
  r.optional("quantize_torque", s.quantize_torque);
  r.optional("seed", s.seed);
}

}  // namespace cablecue::config
