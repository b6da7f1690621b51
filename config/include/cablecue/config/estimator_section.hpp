#pragma once
/// @file
/// Section `estimator` → EstimatorSettings (core/state_estimator.hpp). Every key is optional and
/// defaults to the struct's value; keys are the field names, ranges those of
/// find_invalid_setting(), which runs as the final check.

#include <array>

#include "cablecue/config/validation.hpp"
#include "cablecue/config/yaml_reader.hpp"
#include "cablecue/control/controller_settings.hpp"
#include "cablecue/drivers/can_settings.hpp"
#include "cablecue/estimator/state_estimator.hpp"

namespace cablecue::config {

/// Names of `estimator.filter`.
inline constexpr std::array<EnumName<estimator::EstimatorFilter>, 2> kEstimatorFilterNames{{
    {estimator::EstimatorFilter::kKinematic, "kinematic"},
    {estimator::EstimatorFilter::kEkf, "ekf"},
}};

/// Reads the `estimator` map into `settings`.
void read_estimator_section(MapReader& reader, estimator::EstimatorSettings& settings);

/// Checks of the estimator on its own (force_min < force_max, find_invalid_setting()) and, when
/// given (sections that read cleanly), against the controller (one update per control cycle:
/// equal sample times) and the CAN settings (a warning when the IMU is fused but not received).
void validate_estimator(const estimator::EstimatorSettings& settings,
                        const control::ControllerSettings* controller,
                        const drivers::CanSettings* can, Validator& validator);

}  // namespace cablecue::config
