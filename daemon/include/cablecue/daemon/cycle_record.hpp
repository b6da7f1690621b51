#pragma once
/// @file
/// The one record of a control cycle: filled once, at the end of the cycle's write, and
/// consumed by the telemetry record and the status snapshot (neither reads the parts again).

#include <cstdint>

#include "cablecue/control/rti_controller.hpp"
#include "cablecue/daemon/reference_input.hpp"
#include "cablecue/daemon/supervisor.hpp"
#include "cablecue/daemon/telemetry.hpp"
#include "cablecue/estimator/state_estimator.hpp"

namespace cablecue::daemon {

struct CycleRecord {
  std::uint64_t cycle = 0;
  double time_s = 0.0;  ///< since the first release
  DaemonState state = DaemonState::kConnecting;
  Fault fault;
  // Timing, µs.
  double period_us = 0.0, wakeup_latency_us = 0.0, feedback_latency_us = 0.0;
  double bus_us = 0.0, estimate_us = 0.0, feedback_us = 0.0, send_us = 0.0, preparation_us = 0.0;
  std::uint64_t overruns = 0;
  // Reference.
  ReferenceView view{};
  ShaperPhase phase = ShaperPhase::kNeutral;
  double gain = 0.0;
  Output reference = Output::Zero();  ///< the shaped ŷ_0
  // Estimate and outputs.
  const estimator::StateEstimate* estimate = nullptr;
  Output output = Output::Zero();  ///< y(x̂, measured forces)
  /// The MPC's vestibular models at this cycle (zero when the MPC did not run): over ŷ_0, and
  /// over y(x̂, commanded forces) (control/rti_controller.hpp, perceived_*()).
  Output perceived_reference = Output::Zero();
  Output perceived_output = Output::Zero();
  // Controller and drives.
  Input force_commanded = Input::Zero();  ///< N
  Input force_measured = Input::Zero();   ///< N, the latest fresh reading
  Input torque = Input::Zero();           ///< N·m, the set-points sent
  qp::QpStatus qp_status = qp::QpStatus::kSolved;
  int qp_iterations = 0;
  bool qp_fallback = false;
};

/// The telemetry record of a cycle; `cycle_time_us` is the time spent until the record.
void fill_telemetry(const CycleRecord& record, double cycle_time_us, TelemetryRecord& out);

}  // namespace cablecue::daemon
