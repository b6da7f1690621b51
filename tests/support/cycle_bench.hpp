#pragma once
/// @file
/// What the control-cycle tests stand on, on simulated time: the shipped configuration, the
/// emulated machine (cablecue-sim's eight drives and CVODES plant on a fake CAN network with a
/// virtual clock) and the daemon's side of the cycle built from the configuration as cablecued
/// builds it (daemon.cpp), with a played-back maneuver as the reference. A test rig derives from
/// these in this order; a "restart" builds a new DaemonSide over the same SimulatedMachine.

#include <filesystem>
#include <memory>

#include "cablecue/config/configuration.hpp"
#include "cablecue/daemon/control_cycle.hpp"
#include "cablecue/daemon/cycle_stack.hpp"
#include "cablecue/emulation/fake_can_bus.hpp"
#include "drive_simulator.hpp"

namespace cablecue::testing {

/// config/cablecue.yaml of this source tree (fails the test when it does not load).
config::Configuration shipped_configuration();

/// The configuration a bench runs with (the shipped one unless a test changes it first).
struct BenchConfiguration {
  config::Configuration cfg = shipped_configuration();
};

/// The emulated drives and plant behind a fake CAN network; `bus` is the daemon's endpoint. The
/// emulator runs on the cycle's thread inside the bus's receive, uncounted by AllocationCounter
/// (it stands for other processes).
struct SimulatedMachine {
  SimulatedMachine(const config::Configuration& cfg, const sim::SimulatorOptions& options);
  emulation::FakeCanNetwork network{4096};
  emulation::FakeCanBus& bus;
  emulation::FakeCanBus& drives_bus;
  std::unique_ptr<sim::DriveSimulator> sim;
};

/// The daemon's side of the cycle over `bus`. `telemetry_directory` empty: no telemetry.
struct DaemonSide {
  DaemonSide(drivers::CanBus& bus, const config::Configuration& cfg,
             const config::DaemonSettings& settings,
             const std::filesystem::path& telemetry_directory = {});
  ~DaemonSide();
  DaemonSide(const DaemonSide&) = delete;
  DaemonSide& operator=(const DaemonSide&) = delete;

  /// Built as cablecued builds it (daemon/cycle_stack.hpp); the pointers below name its parts.
  daemon::CycleStack stack;
  drivers::CanopenMaster* master = nullptr;
  drivers::WinchDrives* drives = nullptr;
  estimator::StateEstimator* estimator = nullptr;
  control::RtiController* mpc = nullptr;
  control::ReferencePredictor* predictor = nullptr;
  daemon::ReferenceShaper* shaper = nullptr;
  daemon::ReferencePlayback playback;
  std::unique_ptr<daemon::TelemetryWriter> telemetry;
  std::unique_ptr<daemon::ControlCycle> cycle;
};

}  // namespace cablecue::testing
