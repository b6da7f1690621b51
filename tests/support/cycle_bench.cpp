#include "cycle_bench.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <string>

#include "allocation_counter.hpp"

namespace cablecue::testing {

config::Configuration shipped_configuration() {
  const auto result = config::load_configuration(std::filesystem::path(CABLECUE_SOURCE_DIR) /
                                                 "config/cablecue.yaml");
  EXPECT_TRUE(result.ok()) << result.error_text();
  return result.value();
}

SimulatedMachine::SimulatedMachine(const config::Configuration& cfg,
                                   const sim::SimulatorOptions& options)
    : bus(network.add_endpoint()), drives_bus(network.add_endpoint()) {
  sim = std::make_unique<sim::DriveSimulator>(drives_bus, cfg.can, cfg.machine, cfg.plant, options);
  drives_bus.set_handler([this](const drivers::CanFrame& f) {
    AllocationPause pause;
    sim->handle(f, network.now_ns());
  });
  network.add_ticker([this](std::int64_t now) {
    AllocationPause pause;
    sim->tick(now);
  });
  sim->start(network.now_ns());
}

DaemonSide::DaemonSide(drivers::CanBus& bus, const config::Configuration& cfg,
                       const config::DaemonSettings& settings,
                       const std::filesystem::path& telemetry_directory) {
  const control::ControllerSettings& controller = cfg.controller;
  std::string error;
  EXPECT_TRUE(daemon::build_cycle_stack(bus, cfg, settings.reference.fade_time, stack, error))
      << error;
  master = stack.master.get();
  drives = stack.drives.get();
  estimator = stack.estimator.get();
  mpc = stack.controller.get();
  predictor = stack.predictor.get();
  shaper = stack.shaper.get();
  EXPECT_TRUE(playback.load(
      std::filesystem::path(CABLECUE_SOURCE_DIR) / "data/maneuvers/car_double-lane-change.csv",
      controller.sample_time, settings.reference.input.bounds, false, mpc->horizon() + 1, error))
      << error;
  if (!telemetry_directory.empty()) {
    daemon::TelemetrySettings ts = settings.telemetry;
    ts.directory = telemetry_directory;
    telemetry = std::make_unique<daemon::TelemetryWriter>(ts);
    EXPECT_TRUE(telemetry->start(error)) << error;
  }
  daemon::CycleParts parts{*drives, *estimator, *mpc,      *predictor,
                           *shaper, nullptr,    &playback, telemetry.get()};
  cycle = std::make_unique<daemon::ControlCycle>(parts, cfg.machine, settings);
}

DaemonSide::~DaemonSide() {
  cycle.reset();
  if (telemetry) {
    telemetry->stop();
    std::filesystem::remove_all(telemetry->settings().directory);
  }
}

}  // namespace cablecue::testing
