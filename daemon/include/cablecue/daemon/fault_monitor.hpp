#pragma once
/// @file
/// The fault monitor of the control cycle: the drives' health, the timing, the controller and
/// the state estimate, checked in that order each cycle, reduced to the one `Fault` the
/// supervisor reacts to (the first found). Pure bookkeeping: no I/O, no allocation.

#include <cstdint>

#include "cablecue/config/daemon_settings.hpp"
#include "cablecue/control/rti_controller.hpp"
#include "cablecue/daemon/supervisor.hpp"
#include "cablecue/drivers/winch_drives.hpp"
#include "cablecue/estimator/state_estimator.hpp"

namespace cablecue::daemon {

using config::SafetySettings;

/// Estimator faults that are warnings only. Fewer than 7 cables this cycle (TPDOs missing)
/// leaves no redundancy to judge the estimate by; missing TPDOs are the drives' fault to raise.
/// An encoder whose position step disagrees with its velocity while the lengths stay consistent
/// is the winch–cable mode the trapezoidal rule cannot follow during hard manoeuvres: it names a
/// cable when the length residual fires, alone it is a warning.
inline constexpr auto kEstimatorWarningsOnly =
    static_cast<estimator::EstimatorFaults>(estimator::EstimatorFault::kTooFewCables) |
    static_cast<estimator::EstimatorFaults>(estimator::EstimatorFault::kPositionRateMismatch);

/// Updated from usable readings, no health check failed but the warnings.
bool estimate_healthy(const estimator::StateEstimate& estimate);

/// What one cycle observed, for the monitor.
struct FaultMonitorInput {
  std::uint64_t cycle = 0;
  bool drives_configured = false;
  drivers::StartUpResult start_up{};  ///< the last start-up's outcome
  const drivers::DrivesHealth* drives = nullptr;
  bool torque_applied = false;  ///< the drives hold the platform with torque this cycle
  std::uint64_t consecutive_overruns = 0;
  int consecutive_qp_failures = 0;
  int consecutive_qp_iteration_caps = 0;  ///< QPs in a row that ended at the iteration cap
  qp::QpStatus qp_status = qp::QpStatus::kSolved;
  bool calibrated = false;
  const estimator::StateEstimate* estimate = nullptr;
  const Input* measured_force = nullptr;  ///< N, the latest fresh reading of each cable
  CableMask fresh = 0;                    ///< cables read this cycle
};

class FaultMonitor {
 public:
  FaultMonitor(const SafetySettings& safety, const MachineParameters& machine,
               const control::ControllerSettings& controller);

  /// The first fault of this cycle (cause kNone: none).
  Fault check(const FaultMonitorInput& in) noexcept;
  /// Cycles whose estimate carried warnings only (status).
  std::uint64_t estimator_warnings() const { return estimator_warnings_; }

 private:
  SafetySettings safety_;
  double force_low_, force_high_;  // N, the machine's cable force limits with the margin
  const control::ControllerSettings& controller_;  // the workspace box
  int reduced_cycles_ = 0;  // consecutive cycles, torque applied, with fewer than 7 recent cables
  int torque_cycles_ = 0;  // consecutive cycles with torque applied (the force check's delay)
  std::uint64_t estimator_warnings_ = 0;
};

}  // namespace cablecue::daemon
