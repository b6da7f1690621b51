// The control cycle's status snapshot and its summaries, from the cycle record.
#include <cmath>

#include "cablecue/daemon/control_cycle.hpp"

namespace cablecue::daemon {

LatencySummary summarize(const LatencyHistogram& h) {
  LatencySummary s;
  s.count = h.count();
  if (s.count == 0) return s;
  s.mean = h.mean_us();
  s.p99 = h.percentile_us(0.99);
  s.max = h.max_us();
  return s;
}

control::TrackingErrors ControlCycle::tracking() const {
  return tracking_.result();
}

void ControlCycle::publish_status() noexcept {
  if (cycle_ % 20 == 0) {
    summaries_[0] = summarize(stats_.wakeup_latency);
    summaries_[1] = summarize(stats_.period_jitter);
    summaries_[2] = summarize(stats_.execution);
    summaries_[3] = summarize(stats_.feedback_latency);
    summaries_[4] = summarize(stats_.preparation_cpu);
    summaries_[5] = summarize(stats_.feedback_cpu);
  }
  CycleStatus& s = status_buffer_.write_buffer();
  const CycleRecord& r = record_;
  const estimator::StateEstimate& e = *r.estimate;
  s.cycle = r.cycle;
  s.time_s = r.time_s;
  s.state = supervisor_.state();
  s.fault = supervisor_.active_fault();
  s.reaction = supervisor_.reaction();
  s.transitions = supervisor_.transition_count();
  s.reference_source = r.view.source;
  s.reference_phase = r.phase;
  s.reference_gain = r.gain;
  s.reference_age_s = r.view.age_s;
  s.reference_stale = r.view.stale;
  s.reference_sequence = r.view.sequence;
  s.calibrated = parts_.estimator.calibrated();
  s.calibration_source = calibration_source_;
  s.calibration_figures = calibration_figures_;
  s.estimator_status = e.status;
  s.estimator_faults = e.faults;
  s.estimator_residual = e.residual_rms;
  s.estimator_warnings = monitor_.estimator_warnings();
  s.estimated_state = e.x;
  s.qp_status = r.qp_status;
  s.qp_iterations = r.qp_iterations;
  s.qp_fallbacks = mpc_.fallbacks();
  s.qp_solved = mpc_.solved();
  s.qp_max_iterations = mpc_.max_iterations();
  s.weights = cueing_weights_;
  s.neutral_position = cueing_neutral_;
  s.tracking = tracking();
  s.drive_count = drives_;
  for (int i = 0; i < drives_; ++i) {
    DriveStatus& d = s.drives[static_cast<std::size_t>(i)];
    static_cast<drivers::DriveDiagnostics&>(d) = parts_.drives.diagnostics(i);
    d.cable_force_N = r.force_measured(i);
    d.torque_setpoint_Nm = r.torque(i);
  }
  s.bus_state = parts_.drives.bus_state();
  s.master = parts_.drives.statistics();
  s.overruns = stats_.overruns;
  s.missed_releases = stats_.missed_releases;
  s.wakeup_latency = summaries_[0];
  s.period_jitter = summaries_[1];
  s.execution = summaries_[2];
  s.feedback_latency = summaries_[3];
  s.preparation_cpu = summaries_[4];
  s.feedback_cpu = summaries_[5];
  s.realtime = realtime_;
  s.shutdown_done = shutdown_done_;
  status_buffer_.publish();
}

}  // namespace cablecue::daemon
