#pragma once
/// @file
/// The parts of the control cycle that a configuration determines, built one way for cablecued
/// and for the test benches that stand in for it: the CANopen master over a bus, the winch
/// drives, the state estimator, the RTI controller, the reference predictor and the reference
/// shaper. The bus, the reference source (UDP or playback) and telemetry are the caller's: they
/// differ between the daemon and a bench.

#include <memory>
#include <string>

#include "cablecue/config/configuration.hpp"
#include "cablecue/control/reference_prediction.hpp"
#include "cablecue/control/rti_controller.hpp"
#include "cablecue/daemon/reference_input.hpp"
#include "cablecue/drivers/can_bus.hpp"
#include "cablecue/drivers/canopen_master.hpp"
#include "cablecue/drivers/winch_drives.hpp"
#include "cablecue/estimator/state_estimator.hpp"

namespace cablecue::daemon {

struct CycleStack {
  std::unique_ptr<drivers::CanopenMaster> master;
  std::unique_ptr<drivers::WinchDrives> drives;
  std::unique_ptr<estimator::StateEstimator> estimator;
  std::unique_ptr<control::RtiController> controller;
  std::unique_ptr<control::ReferencePredictor> predictor;
  std::unique_ptr<ReferenceShaper> shaper;
};

/// Builds `stack` over `bus` from `cfg` (the torque limit from machine.winch, the shaper's fade
/// from `reference_fade_time`). False with `error` naming the key when the configuration cannot
/// be built; exceptions of the parts' constructors propagate (start-up only).
bool build_cycle_stack(drivers::CanBus& bus, const config::Configuration& cfg,
                       double reference_fade_time, CycleStack& stack, std::string& error);

}  // namespace cablecue::daemon
