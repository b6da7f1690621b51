// The daemon's reports as JSON: `status` for cablecuectl, and the summary printed at exit.
#include <cmath>

#include "cablecue/daemon/daemon.hpp"

namespace cablecue::daemon {
namespace {

using nlohmann::json;

json latency_json(const LatencySummary& s) {
  return {{"mean", s.mean}, {"p99", s.p99}, {"max", s.max}, {"count", s.count}};
}

json vector_json(const Eigen::Ref<const Eigen::VectorXd>& v) {
  json a = json::array();
  for (Eigen::Index i = 0; i < v.size(); ++i) a.push_back(v(i));
  return a;
}

json estimator_faults_json(estimator::EstimatorFaults faults) {
  json a = json::array();
  for (std::uint32_t bit = 1; bit != 0 && bit <= faults; bit <<= 1)
    if ((faults & bit) != 0u) a.push_back(to_string(static_cast<estimator::EstimatorFault>(bit)));
  return a;
}

json statistics_json(const CycleStatus& s) {
  return {{"cycles", s.cycle},
          {"overruns", s.overruns},
          {"missed_releases", s.missed_releases},
          {"realtime", s.realtime},
          {"wakeup_latency_us", latency_json(s.wakeup_latency)},
          {"period_jitter_us", latency_json(s.period_jitter)},
          {"execution_us", latency_json(s.execution)},
          {"feedback_latency_us", latency_json(s.feedback_latency)},
          {"preparation_cpu_us", latency_json(s.preparation_cpu)},
          {"feedback_cpu_us", latency_json(s.feedback_cpu)}};
}

json tracking_json(const control::TrackingErrors& t) {
  return {{"samples", t.samples}, {"e_f", t.e_f}, {"e_omega", t.e_omega}, {"e_y", t.e_y}};
}

}  // namespace

json Daemon::status_json() {
  CycleStatus s;
  {
    std::lock_guard lock(status_mutex_);
    s = cycle_->status();
  }
  json j;
  j["state"] = to_string(s.state);
  j["cycle"] = s.cycle;
  j["time_s"] = s.time_s;
  if (s.fault.cause != FaultCause::kNone) {
    j["fault"] = {{"cause", to_string(s.fault.cause)},
                  {"source", s.fault.source},
                  {"code", s.fault.code},
                  {"cycle", s.fault.cycle},
                  {"reaction", to_string(s.reaction)},
                  {"action", fault_action(s.fault.cause)}};
  } else {
    j["fault"] = nullptr;
  }
  json ref = {{"source", to_string(configuration_.daemon.reference.source)},
              {"phase", to_string(s.reference_phase)},
              {"gain", s.reference_gain},
              {"stale", s.reference_stale},
              {"sequence", s.reference_sequence},
              {"prediction", configuration_.controller.prediction}};
  if (std::isfinite(s.reference_age_s)) ref["age_s"] = s.reference_age_s;
  if (udp_) ref["input"] = udp_->counters();
  j["reference"] = ref;
  j["calibration"] = {
      {"source", to_string(s.calibration_source)},
      {"encoder", configuration_.daemon.calibration.encoder == config::EncoderKind::kIncremental
                      ? "incremental"
                      : "absolute_multiturn"},
      {"force_error_N", s.calibration_figures.force_error_N},
      {"moment_error_Nm", s.calibration_figures.moment_error_Nm},
      {"residual_m", s.calibration_figures.residual_m}};
  j["estimator"] = {{"calibrated", s.calibrated},
                    {"status", to_string(s.estimator_status)},
                    {"faults", estimator_faults_json(s.estimator_faults)},
                    {"residual_m", s.estimator_residual},
                    {"warnings", s.estimator_warnings},
                    {"state", vector_json(s.estimated_state)}};
  j["controller"] = {{"qp_status", to_string(s.qp_status)},
                     {"qp_iterations", s.qp_iterations},
                     {"qp_solved", s.qp_solved},
                     {"qp_max_iter", s.qp_max_iterations},
                     {"fallbacks", s.qp_fallbacks},
                     {"horizon", configuration_.controller.horizon},
                     {"neutral_position", vector_json(s.neutral_position)},
                     {"weights",
                      {{"output_weight", vector_json(s.weights.output)},
                       {"state_weight", vector_json(s.weights.state)},
                       {"terminal_state_weight", vector_json(s.weights.terminal_state)},
                       {"input_weight", vector_json(s.weights.input)}}}};
  j["tracking"] = tracking_json(s.tracking);
  json drives = json::array();
  for (int i = 0; i < s.drive_count; ++i) {
    const DriveStatus& d = s.drives[static_cast<std::size_t>(i)];
    drives.push_back(
        {{"node", d.node_id},
         {"nmt", drivers::canopen::to_string(static_cast<drivers::canopen::NmtState>(d.nmt))},
         {"power", drivers::cia402::to_string(static_cast<drivers::cia402::State>(d.power))},
         {"heartbeat_lost", d.heartbeat_lost},
         {"pdo_timeout", d.pdo_timeout},
         {"emcy_active", d.emcy_active},
         {"emcy_code", d.emcy_code},
         {"missing_tpdo1", d.missing_tpdo1},
         {"cable_force_N", d.cable_force_N},
         {"torque_setpoint_Nm", d.torque_setpoint_Nm}});
  }
  j["drives"] = drives;
  j["bus"] = {{"state", drivers::to_string(s.bus_state)},
              {"malformed_frames", s.master.malformed_frames},
              {"late_frames", s.master.late_frames},
              {"sync_send_failures", s.master.sync_send_failures},
              {"rpdo_send_failures", s.master.rpdo_send_failures},
              {"emcy_received", s.master.emcy_received},
              {"setpoints_clipped", s.master.setpoints_clipped}};
  j["statistics"] = statistics_json(s);
  if (telemetry_) j["telemetry"] = telemetry_->counters();
  if (server_) j["command"] = server_->counters();
  j["events_dropped"] = cycle_->events_dropped();
  return j;
}

json Daemon::summary_json() const {
  const CycleStatistics& st = cycle_->statistics();
  return {{"cycles", st.cycles},
          {"tracking", tracking_json(cycle_->tracking())},
          {"overruns", st.overruns},
          {"missed_releases", st.missed_releases},
          {"realtime", realtime_},
          {"wakeup_latency_us", latency_json(summarize(st.wakeup_latency))},
          {"period_jitter_us", latency_json(summarize(st.period_jitter))},
          {"execution_us", latency_json(summarize(st.execution))},
          {"feedback_latency_us", latency_json(summarize(st.feedback_latency))},
          {"preparation_cpu_us", latency_json(summarize(st.preparation_cpu))},
          {"feedback_cpu_us", latency_json(summarize(st.feedback_cpu))}};
}

}  // namespace cablecue::daemon
