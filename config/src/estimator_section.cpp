#include "cablecue/config/estimator_section.hpp"

#include <string>

namespace cablecue::config {

void read_estimator_section(MapReader& r, estimator::EstimatorSettings& s) {
  r.optional("sample_time", s.sample_time, RealRange::positive());

  r.optional("max_iterations", s.max_iterations, IntRange{1, 100});
  r.optional("cold_start_iterations", s.cold_start_iterations, IntRange{1, 1000});
  r.optional("step_tolerance", s.step_tolerance, RealRange::positive());
  r.optional("initial_damping", s.initial_damping, RealRange::non_negative());

  r.optional("compensate_cable_stretch", s.compensate_cable_stretch);
  r.optional("compensate_stretch_rate", s.compensate_stretch_rate);

  r.optional("force_min", s.force_min, RealRange::non_negative());
  r.optional("force_max", s.force_max, RealRange::positive());
  r.optional("residual_rms_max", s.residual_rms_max, RealRange::positive());
  r.optional("normalized_residual_max", s.normalized_residual_max, RealRange::positive());
  r.optional("position_rate_mismatch_max", s.position_rate_mismatch_max, RealRange::positive());
  r.optional("position_rate_mismatch_std", s.position_rate_mismatch_std, RealRange::positive());
  r.optional("rate_residual_rms_max", s.rate_residual_rms_max, RealRange::positive());
  r.optional("isolate_faulty_cable", s.isolate_faulty_cable);

  r.optional("filter", s.filter, kEstimatorFilterNames);
  r.optional("enable_imu", s.enable_imu);

  r.optional("length_noise_std", s.length_noise_std, RealRange::positive());
  r.optional("length_rate_noise_std", s.length_rate_noise_std, RealRange::positive());
  r.optional("force_noise_std", s.force_noise_std, RealRange::non_negative());
  r.optional("force_bias_std", s.force_bias_std, RealRange::positive());
  r.optional("force_bias_random_walk", s.force_bias_random_walk, RealRange::non_negative());
  r.optional("missing_force_std", s.missing_force_std, RealRange::non_negative());
  r.optional("acceleration_noise_std", s.acceleration_noise_std, RealRange::non_negative());
  r.optional("angular_acceleration_noise_std", s.angular_acceleration_noise_std,
             RealRange::non_negative());
  r.optional("gyro_noise_std", s.gyro_noise_std, RealRange::positive());
  r.optional("accelerometer_noise_std", s.accelerometer_noise_std, RealRange::positive());
  r.optional("innovation_gate", s.innovation_gate, RealRange::positive());
}

void validate_estimator(const estimator::EstimatorSettings& s,
                        const control::ControllerSettings* controller,
                        const drivers::CanSettings* can, Validator& v) {
  const bool forces_ok =
      v.less("estimator.force_min", s.force_min, "estimator.force_max", s.force_max);
  // The estimator's own check, for anything the ranges above do not cover.
  if (const char* key = estimator::find_invalid_setting(s); key != nullptr && forces_ok) {
    v.error("estimator." + std::string(key), "rejected by the state estimator");
  }
  if (controller != nullptr && s.sample_time != controller->sample_time) {
    v.expected("estimator.sample_time",
               "equal to controller.sample_time (" + format_real(controller->sample_time) +
                   " s, one update per control cycle)",
               format_real(s.sample_time));
  }
  if (can != nullptr && s.enable_imu && !can->imu.enabled) {
    v.warning("estimator.enable_imu",
              "the IMU is fused but can.imu.enabled is false: no IMU data will arrive");
  }
}

}  // namespace cablecue::config
