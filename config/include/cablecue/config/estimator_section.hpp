#pragma once
/// @file
/// Section `estimator` → EstimatorSettings (core/state_estimator.hpp). Every key is optional and
/// defaults to the struct's value; keys are the field names, ranges those of
/// find_invalid_setting(), which runs as the final check.

#include <array>

#include "cablecue/config/validation.hpp"
#include "cablecue/config/yaml_reader.hpp"
#include "cablecue/control/controller_settings.hpp"
#include "cablecue/estimator/state_estimator.hpp"
#include "cablecue/drivers/can_settings.hpp"

namespace cablecue::config {

/// Names of `estimator.filter`.
inline constexpr std::array<EnumName<EstimatorFilter>, 2> kEstimatorFilterNames{{
    {EstimatorFilter::kKinematic, "kinematic"},
    {EstimatorFilter::kEkf, "ekf"},
}};

/// Reads the `estimator` map into `settings`.
void read_estimator_section(MapReader& reader, EstimatorSettings& settings);

/// Checks of the estimator on its own (force_min < force_max, find_invalid_setting()) and, when
/// given (sections that read cleanly), against the controller (one update per control cycle:
/// equal sample times) and the CAN settings (a warning when the IMU is fused but not received).
void validate_estimator(const EstimatorSettings& settings, const ControllerSettings* controller,
                        const drivers::CanSettings* can, Validator& validator);

}  // namespace cablecue::config
