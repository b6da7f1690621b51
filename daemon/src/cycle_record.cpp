#include "cablecue/daemon/cycle_record.hpp"

#include <cmath>

namespace cablecue::daemon {

void fill_telemetry(const CycleRecord& c, double cycle_time_us, TelemetryRecord& r) {
  r = TelemetryRecord{};
  r.cycle = c.cycle;
  r.time_s = c.time_s;
  r.daemon_state = static_cast<std::int32_t>(c.state);
  r.fault_code = static_cast<std::int32_t>(c.fault.cause);
  r.period_us = c.period_us;
  r.wakeup_latency_us = c.wakeup_latency_us;
  r.feedback_latency_us = c.feedback_latency_us;
  r.cycle_time_us = cycle_time_us;
  r.overruns = c.overruns;
  r.bus_us = c.bus_us;
  r.estimate_us = c.estimate_us;
  r.feedback_us = c.feedback_us;
  r.send_us = c.send_us;
  r.preparation_us = c.preparation_us;
  r.reference_source = static_cast<std::int32_t>(c.view.source);
  r.reference_phase = static_cast<std::int32_t>(c.phase);
  r.reference_sequence = c.view.sequence;
  r.reference_age_s = std::isfinite(c.view.age_s) ? c.view.age_s : -1.0;
  r.reference_gain = c.gain;
  for (int i = 0; i < kNy; ++i) {
    r.reference[static_cast<std::size_t>(i)] = c.reference(i);
    r.output[static_cast<std::size_t>(i)] = c.output(i);
    r.perceived_reference[static_cast<std::size_t>(i)] = c.perceived_reference(i);
    r.perceived_output[static_cast<std::size_t>(i)] = c.perceived_output(i);
  }
  const estimator::StateEstimate& e = *c.estimate;
  for (int i = 0; i < kNx; ++i) r.estimated_state[static_cast<std::size_t>(i)] = e.x(i);
  r.estimator_residual = e.residual_rms;
  r.estimator_rate_residual = e.rate_residual_rms;
  r.estimator_mismatch_max = e.position_rate_mismatch.cwiseAbs().maxCoeff();
  r.estimator_faults = e.faults;
  for (int i = 0; i < kNu; ++i) {
    const auto j = static_cast<std::size_t>(i);
    r.force_commanded_N[j] = c.force_commanded(i);
    r.force_measured_N[j] = c.force_measured(i);
    r.torque_setpoint_Nm[j] = c.torque(i);
  }
  r.qp_status = static_cast<std::int32_t>(c.qp_status);
  r.qp_iterations = c.qp_iterations;
  r.qp_fallback = c.qp_fallback ? 1 : 0;
}

}  // namespace cablecue::daemon
