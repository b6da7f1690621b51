#include "cablecue/daemon/cycle_stack.hpp"

#include <algorithm>

namespace cablecue::daemon {

bool build_cycle_stack(drivers::CanBus& bus, const config::Configuration& cfg,
                       double reference_fade_time, CycleStack& stack, std::string& error) {
  const double sample_time = cfg.controller.sample_time;
  stack.master = std::make_unique<drivers::CanopenMaster>(
      bus, drivers::with_torque_limit(cfg.can, cfg.machine.winch));
  stack.drives = std::make_unique<drivers::WinchDrives>(bus, *stack.master, cfg.machine.winch);
  stack.estimator = std::make_unique<estimator::StateEstimator>(cfg.machine, cfg.estimator);
  stack.controller = std::make_unique<control::RtiController>(cfg.machine, cfg.controller);
  stack.predictor = control::make_predictor(cfg.controller.prediction, sample_time,
                                            rest_output(cfg.machine.gravity));
  if (!stack.predictor) {
    error = "controller.prediction: unknown predictor " + cfg.controller.prediction;
    return false;
  }
  ReferenceShaperSettings shaping;
  shaping.sample_time = sample_time;
  shaping.fade_time = reference_fade_time;
  shaping.horizon_columns = stack.controller->horizon() + 1;
  shaping.history_columns = std::max(1, stack.predictor->history_length());
  shaping.neutral = rest_output(cfg.machine.gravity);
  if (const std::string e = validate(shaping); !e.empty()) {
    error = "daemon.reference: " + e;
    return false;
  }
  stack.shaper = std::make_unique<ReferenceShaper>(shaping);
  return true;
}

}  // namespace cablecue::daemon
