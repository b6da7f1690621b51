#pragma once
/// @file
/// Section `controller` → ControllerSettings (core/controller_settings.hpp), with `qp:` →
/// QpSettings. Every key is optional and defaults to the struct's value (paper Table 2,
/// docs/controller.md). Weights are lists of the diagonal entries. `prediction` is one of
/// cablecue::control::kPredictorNames (core/reference_prediction.hpp). `perception:` holds the
/// perceived objective's weights and the vestibular models' parameters, one list [x, y, z] of
/// the head frame per parameter (`canal_tau_l`, …, `otolith_tau_s`).

#include <array>
#include <string_view>

#include "cablecue/config/validation.hpp"
#include "cablecue/config/yaml_reader.hpp"
#include "cablecue/control/controller_settings.hpp"
#include "cablecue/control/reference_prediction.hpp"
#include "cablecue/model/machine.hpp"

namespace cablecue::config {

/// Names of `controller.input_reference`.
inline constexpr std::array<EnumName<control::InputReferenceMode>, 2> kInputReferenceNames{{
    {control::InputReferenceMode::kStaticEquilibrium, "static_equilibrium"},
    {control::InputReferenceMode::kUniform, "uniform"},
}};

/// Names of `controller.objective`.
inline constexpr std::array<EnumName<control::Objective>, 2> kObjectiveNames{{
    {control::Objective::kPhysical, "physical"},
    {control::Objective::kPerceived, "perceived"},
}};

/// Limit of the prediction time horizon · sample_time, s.
inline constexpr double kMaxPredictionTime = 60.0;

/// Reads the `controller` map into `settings`.
void read_controller_section(MapReader& reader, control::ControllerSettings& settings);

/// Checks of the controller against itself and the machine: min < max pairs, bounds inside the
/// machine's limits, the neutral position inside the position box, horizon · sample_time, and a
/// feasible static cable-force distribution at the neutral pose within the force bounds.
void validate_controller(const control::ControllerSettings& settings,
                         const MachineParameters& machine, Validator& validator);

}  // namespace cablecue::config
