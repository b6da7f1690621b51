#pragma once
/// @file
/// The controller of the cycle behind one small interface: from the state estimate and this
/// cycle's reference sample to the cable forces and the motion they are expected to produce
/// (which the winch feed-forward turns into motor torques). The MPC (RtiController), the
/// controlled stop and the classical washout each sit behind it; the daemon runs the MPC and the
/// controlled stop. `step` is real-time: no allocation, no exceptions, no logging.

#include <cstdint>

#include "cablecue/control/controlled_stop.hpp"
#include "cablecue/control/reference_prediction.hpp"
#include "cablecue/control/rti_controller.hpp"
#include "cablecue/control/washout.hpp"
#include "cablecue/daemon/realtime.hpp"
#include "cablecue/daemon/reference_input.hpp"
#include "cablecue/estimator/state_estimator.hpp"

namespace cablecue::daemon {

/// One sample's command: cable forces and the motion along which they act.
struct CableCommand {
  Input forces = Input::Zero();  ///< N
  State from = State::Zero();    ///< the state the feed-forward starts from
  State next = State::Zero();    ///< the state expected one sample later
};

class CableController {
 public:
  virtual ~CableController() = default;
  /// One sample from the estimate `x` and this cycle's reference output `reference`.
  virtual CableCommand step(const State& x, const Output& reference) noexcept = 0;
};

/// The MPC: the shaper's knowledge predicted over the horizon, one RTI feedback, the predicted
/// next state. Counts its QP outcomes; `inject_failures` makes the next QPs unusable (test hook,
/// through the real fallback).
class MpcControl final : public CableController {
 public:
  MpcControl(control::RtiController& mpc, control::ReferencePredictor& predictor,
             const ReferenceShaper& shaper);
  CableCommand step(const State& x, const Output& reference) noexcept override;

  const control::FeedbackResult& feedback() const { return feedback_; }
  bool feedback_valid() const { return feedback_valid_; }
  /// After the MPC (re)starts: no feedback yet, no failures.
  void restart() noexcept;
  void inject_failures(std::uint32_t count) noexcept { injected_failures_ = count; }
  /// Test hook: the next `count` QPs count as ended at the iteration cap (solution applied).
  void inject_iteration_caps(std::uint32_t count) noexcept { injected_caps_ = count; }
  /// The MPC is not running this cycle: an injection ends.
  void idle() noexcept { injected_failures_ = injected_caps_ = 0; }
  void clear_failures() noexcept { consecutive_failures_ = consecutive_iteration_caps_ = 0; }
  int consecutive_failures() const { return consecutive_failures_; }
  /// QPs in a row that ended at the iteration cap (their solution was applied).
  int consecutive_iteration_caps() const { return consecutive_iteration_caps_; }
  std::uint64_t fallbacks() const { return fallbacks_; }
  std::uint64_t solved() const { return solved_; }
  std::uint64_t max_iterations() const { return max_iterations_; }
  /// The feedback's own time: thread CPU and wall, ns (the prediction excluded).
  std::int64_t cpu_ns() const { return cpu_ns_; }
  std::int64_t wall_ns() const { return wall_ns_; }

 private:
  control::RtiController& mpc_;
  control::ReferencePredictor& predictor_;
  const ReferenceShaper& shaper_;
  control::ReferenceHorizon horizon_;
  control::FeedbackResult feedback_{};
  bool feedback_valid_ = false;
  int consecutive_failures_ = 0;
  int consecutive_iteration_caps_ = 0;
  std::uint32_t injected_caps_ = 0;
  std::uint32_t injected_failures_ = 0;
  std::uint64_t fallbacks_ = 0, solved_ = 0, max_iterations_ = 0;
  std::int64_t cpu_ns_ = 0, wall_ns_ = 0;
};

/// The controlled stop: remembers the last estimate it may plan from (trusted: healthy, and when
/// an encoder's step disagreed with its velocity, the velocity consistent with the position
/// change since the previous healthy update), plans from it when started, then ramps the motion
/// down in closed loop while the estimate stays trusted, open loop from then on.
class StopControl final : public CableController {
 public:
  /// The stop keeps to the controller's boxes and the machine's limits (controlled_stop_limits).
  StopControl(const control::RtiController& mpc, const MachineParameters& machine,
              const control::ControlledStopSettings& settings);
  /// Every cycle, before the supervisor: whether this cycle's estimate is trusted.
  void observe(const estimator::StateEstimate& estimate, bool calibrated,
               std::uint64_t cycle) noexcept;
  bool trusted() const { return trusted_; }
  /// Plans from the last trusted estimate, starting from `forces` (N) when given.
  void start(const Input* forces) noexcept;
  CableCommand step(const State& x, const Output& reference) noexcept override;
  /// The ramp ends in or before this cycle.
  bool done(std::uint64_t cycle) const noexcept;
  const Input& forces() const { return forces_; }

 private:
  bool trusted_for_stop(const estimator::StateEstimate& e) const noexcept;

  const control::RtiController& mpc_;
  control::ControlledStopSettings settings_;
  control::ControlledStopLimits limits_;
  std::uint64_t cycle_ = 0;
  bool trusted_ = false;
  State trusted_state_ = State::Zero();
  std::uint64_t trusted_cycle_ = 0;
  State previous_update_ = State::Zero();
  std::uint64_t previous_update_cycle_ = 0;
  control::ControlledStopPlan plan_{};
  std::uint64_t plan_cycle_ = 0;
  bool open_loop_ = false;
  Input forces_ = Input::Zero();
};

/// The classical washout (core/washout.hpp) behind the same interface.
class WashoutControl final : public CableController {
 public:
  explicit WashoutControl(const control::WashoutModel& model) : model_(model) {}
  void reset(const State& x0) noexcept { control::washout_reset(model_, data_, x0); }
  CableCommand step(const State& x, const Output& reference) noexcept override;

 private:
  const control::WashoutModel& model_;
  control::WashoutData data_;
};

}  // namespace cablecue::daemon
