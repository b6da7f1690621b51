#include "cablecue/daemon/cable_controller.hpp"

#include <cmath>

#include "cablecue/daemon/fault_monitor.hpp"  // estimate_healthy

namespace cablecue::daemon {
namespace {

// The largest disagreement, m/s, between the mean of two updates' velocities and their position
// difference that an estimate the controlled stop plans from may show (5 m/s² over 0.1 s is
// 0.25 m/s of change; under frame loss an estimate 2 m/s off is possible).
constexpr double kStopVelocityConsistency = 0.3;
// Updates further apart than this are not compared (s).
constexpr double kStopConsistencyWindow = 0.25;

}  // namespace

// --- MPC ---------------------------------------------------------------------------------------

MpcControl::MpcControl(control::RtiController& mpc, control::ReferencePredictor& predictor,
                       const ReferenceShaper& shaper)
    : mpc_(mpc), predictor_(predictor), shaper_(shaper), horizon_(kNy, mpc.horizon() + 1) {
  horizon_.colwise() = shaper.settings().neutral;
}

void MpcControl::restart() noexcept {
  consecutive_failures_ = 0;
  consecutive_iteration_caps_ = 0;
  feedback_valid_ = false;
}

CableCommand MpcControl::step(const State& x, const Output& /*reference: the shaper's*/) noexcept {
  predictor_.predict(shaper_.knowledge(), horizon_);
  (void)mpc_.set_reference(horizon_);
  const std::int64_t c0 = thread_cpu_ns();
  const std::int64_t t0 = monotonic_ns();
  State x0 = x;
  if (injected_failures_ > 0) {  // test hook: an unusable QP, through the real fallback
    x0.setConstant(std::nan(""));
    --injected_failures_;
  }
  feedback_ = mpc_.feedback(x0);
  feedback_valid_ = true;
  if (injected_caps_ > 0 && !feedback_.used_fallback) {  // test hook: a chronic iteration cap
    feedback_.qp_status = qp::QpStatus::kMaxIterations;
    --injected_caps_;
  }
  cpu_ns_ = thread_cpu_ns() - c0;
  wall_ns_ = monotonic_ns() - t0;
  if (feedback_.used_fallback) {
    ++consecutive_failures_;
    ++fallbacks_;
  } else {
    consecutive_failures_ = 0;
  }
  if (feedback_.qp_status == qp::QpStatus::kSolved) ++solved_;
  if (feedback_.qp_status == qp::QpStatus::kMaxIterations) ++max_iterations_;
  consecutive_iteration_caps_ =
      feedback_.qp_status == qp::QpStatus::kMaxIterations ? consecutive_iteration_caps_ + 1 : 0;
  return CableCommand{feedback_.u0, x, mpc_.predicted_state(1)};
}

// --- controlled stop ---------------------------------------------------------------------------

StopControl::StopControl(const control::RtiController& mpc, const MachineParameters& machine,
                         const control::ControlledStopSettings& settings)
    : mpc_(mpc), settings_(settings),
      limits_(control::controlled_stop_limits(mpc.settings(), machine)) {}

bool StopControl::trusted_for_stop(const estimator::StateEstimate& e) const noexcept {
  if (!estimate_healthy(e)) return false;
  if (!estimator::has_fault(e.faults, estimator::EstimatorFault::kPositionRateMismatch))
    return true;
  // An encoder's step disagreed with its velocity: trusted only when the platform's velocity
  // agrees with how far the estimate moved since the previous update.
  const double dt = static_cast<double>(cycle_ - previous_update_cycle_) * mpc_.sample_time();
  if (previous_update_cycle_ == 0 || dt <= 0.0 || dt > kStopConsistencyWindow) return false;
  const Vector3 moved = (e.x.head<3>() - previous_update_.head<3>()) / dt;
  const Vector3 mean_velocity =
      0.5 * (e.x.segment<3>(idx::kVelocity) + previous_update_.segment<3>(idx::kVelocity));
  return (moved - mean_velocity).norm() < kStopVelocityConsistency;
}

void StopControl::observe(const estimator::StateEstimate& e, bool calibrated,
                          std::uint64_t cycle) noexcept {
  cycle_ = cycle;
  trusted_ = calibrated && trusted_for_stop(e);
  if (estimate_healthy(e)) {
    previous_update_ = e.x;
    previous_update_cycle_ = cycle;
  }
  if (trusted_) {
    trusted_state_ = e.x;
    trusted_cycle_ = cycle;
  }
}

void StopControl::start(const Input* forces) noexcept {
  const control::ControllerSettings& cs = mpc_.settings();
  // From the last trusted estimate (this cycle's when it is trusted), at its own time.
  open_loop_ = !trusted_;
  plan_cycle_ = trusted_cycle_;
  plan_ = control::plan_controlled_stop(trusted_state_, settings_, limits_);
  const double f_min = cs.cable_force_min_kN * 1e3, f_max = cs.cable_force_max_kN * 1e3;
  forces_ = forces != nullptr && forces->allFinite()
                ? Input(forces->cwiseMax(f_min).cwiseMin(f_max))
                : Input::Constant(0.5 * (f_min + f_max));
}

CableCommand StopControl::step(const State& x, const Output& /*reference*/) noexcept {
  const control::ControllerSettings& cs = mpc_.settings();
  const double T = mpc_.sample_time();
  // Open loop once the estimate has not been trusted: it may not be again after an encoder jump.
  if (!trusted_) open_loop_ = true;
  const double t = static_cast<double>(cycle_ - plan_cycle_) * T;
  const control::ControlledStopCommand cmd = control::controlled_stop_forces(
      mpc_.model(), settings_, plan_, t, T, open_loop_ ? nullptr : &x, forces_,
      cs.cable_force_min_kN * 1e3, cs.cable_force_max_kN * 1e3);
  forces_ = cmd.forces;
  return CableCommand{cmd.forces, open_loop_ ? cmd.planned : x, cmd.planned_next};
}

bool StopControl::done(std::uint64_t cycle) const noexcept {
  // The forces of the sample the ramp ends in have been applied.
  return static_cast<double>(cycle - plan_cycle_) * mpc_.sample_time() >= plan_.duration;
}

// --- washout -----------------------------------------------------------------------------------

CableCommand WashoutControl::step(const State& x, const Output& reference) noexcept {
  const control::WashoutCommand cmd = control::washout_step(model_, data_, reference, x);
  return CableCommand{cmd.forces, x, data_.predicted_next};
}

}  // namespace cablecue::daemon
