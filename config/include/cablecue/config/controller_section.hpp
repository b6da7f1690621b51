#pragma once
/// @file
/// Section `controller` → ControllerSettings (core/controller_settings.hpp), with `qp:` →
/// QpSettings. Every key is optional and defaults to the struct's value (paper Table 2,
/// DESIGN §4). Weights are lists of the diagonal entries.

#include <array>
#include <string_view>

#include "cablecue/config/validation.hpp"
#include "cablecue/config/yaml_reader.hpp"
#include "cablecue/core/controller_settings.hpp"
#include "cablecue/core/machine.hpp"

namespace cablecue::config {

/// Names of `controller.input_reference`.
inline constexpr std::array<EnumName<InputReferenceMode>, 2> kInputReferenceNames{{
    {InputReferenceMode::kStaticEquilibrium, "static_equilibrium"},
    {InputReferenceMode::kUniform, "uniform"},
}};

/// Accepted values of `controller.prediction` (reference prediction strategies, paper §4.1):
/// `constant` holds the latest sample, `oracle` uses the true future of a predefined motion.
/// Keep equal to cablecue::predictor_names() (core/reference_prediction.hpp, library
/// cablecue_control) when strategies are added there.
inline constexpr std::array<std::string_view, 2> kPredictionStrategies{"constant", "oracle"};

/// Limit of the prediction time horizon · sample_time, s.
inline constexpr double kMaxPredictionTime = 60.0;

/// Reads the `controller` map into `settings`.
void read_controller_section(MapReader& reader, ControllerSettings& settings);

/// Checks of the controller against itself and the machine: min < max pairs, bounds inside the
/// machine's limits, the neutral position inside the position box, horizon · sample_time, and a
/// feasible static cable-force distribution at the neutral pose within the force bounds.
void validate_controller(const ControllerSettings& settings, const MachineParameters& machine,
                         Validator& validator);

}  // namespace cablecue::config
