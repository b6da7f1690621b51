// The control cycle's controller modes: the weights and neutral of each, what a change of
// mode sets up.
#include "cablecue/daemon/control_cycle.hpp"

namespace cablecue::daemon {
namespace {

/// Controlled by the MPC (the controlled stop runs without it).
bool mpc_mode(ControlMode m) {
  return m != ControlMode::kOff && m != ControlMode::kControlledStop;
}

}  // namespace

control::CostWeights positioning_weights(const control::CostWeights& cueing) {
  control::CostWeights w = cueing;
  // From 1.9 m away (rigid-body plant, N = 40): at rest at neutral in 8.5 s with the specific
  // force at most 0.62 m/s² off gravity, forces 2.1 … 7.5 kN (the cueing weights take 57 s;
  // pose 10 / velocity 1 takes 4.5 s but 5.9 m/s² and forces on their 1 kN bound).
  w.state.head<7>() = w.state.head<7>().cwiseMax(0.1);  // pose
  w.state.tail<6>() = w.state.tail<6>().cwiseMax(0.1);  // velocities
  w.terminal_state = w.terminal_state.cwiseMax(w.state);
  return w;
}

/// A fault's MPC stop: the velocities weighted to come to rest, the position barely (it need
/// not go back to where the fault struck), the attitude levelled as when positioning.
control::CostWeights stopping_weights(const control::CostWeights& cueing) {
  control::CostWeights w = positioning_weights(cueing);
  w.state.head<3>() = w.state.head<3>().cwiseMin(0.01);
  w.state.tail<6>() = w.state.tail<6>().cwiseMax(10.0);
  w.terminal_state = w.terminal_state.cwiseMax(w.state);
  return w;
}

void ControlCycle::on_mode_change(ControlMode from, ControlMode to) noexcept {
  control::RtiController& mpc = parts_.controller;
  if (from == ControlMode::kPark) {
    (void)mpc.set_neutral_position(cueing_neutral_);
    (void)mpc.set_weights(cueing_weights_);
  }
  if (to == ControlMode::kPark) {
    (void)mpc.set_neutral_position(settings_.safety.park_position);
    (void)mpc.set_weights(positioning_weights(cueing_weights_));
  }
  // A fault's MPC stop comes to rest where it is, with the positioning weights (seconds; the
  // cueing weights wash out over tens, and the way back to neutral can take longer than
  // stop_timeout); an operator's stop keeps the cueing feel and returns to neutral.
  if (to == ControlMode::kStop && supervisor_.state() == DaemonState::kFaultStop) {
    const control::ControllerSettings& cs = mpc.settings();
    const Vector3 here = parts_.estimator.estimate().x.head<3>();
    (void)mpc.set_neutral_position(here.cwiseMax(cs.position_min).cwiseMin(cs.position_max));
    (void)mpc.set_weights(stopping_weights(cueing_weights_));
  }
  if (from == ControlMode::kStop && to != ControlMode::kStop) {
    (void)mpc.set_neutral_position(cueing_neutral_);
    (void)mpc.set_weights(cueing_weights_);
  }
  // Every enable starts with the cueing weights and neutral (a disable after a stop, or a fault
  // stop ended by a quick stop, may have left others).
  if (from == ControlMode::kOff && to == ControlMode::kHold) {
    (void)mpc.set_neutral_position(cueing_neutral_);
    (void)mpc.set_weights(cueing_weights_);
  }
  if (!mpc_mode(from) && mpc_mode(to)) {
    mpc.initialize(parts_.estimator.estimate().x);
    mpc.prepare();  // the first feedback needs a prepared QP
    parts_.shaper.reset();
    mpc_.restart();
  }
  if (to == ControlMode::kControlledStop)
    stop_.start(mpc_.feedback_valid() ? &mpc_.feedback().u0 : nullptr);
  if (to == ControlMode::kTrack && from != ControlMode::kTrack) {
    playback_step_ = 0;
    playback_ended_ = false;
  }
  // A fault stop wants the zero-motion reference now, not after a fade.
  if (supervisor_.state() == DaemonState::kFaultStop) parts_.shaper.reset();
}

}  // namespace cablecue::daemon
