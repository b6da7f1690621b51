// The daemon's control cycle against the emulated drives (cablecue-sim's DriveSimulator with
// its CVODES plant) on a fake CAN network with a simulated clock: the cycle's 50 ms periods, the
// TPDO window and the drives' watchdogs all run on that clock, so the tests are deterministic and
// pass alike on a slow or loaded machine and under sanitizers (real time is the HIL suite's). The
// rig uses the shipped configuration (config/cablecue.yaml: predictor, TPDO window, safety
// settings), with a played-back maneuver as the reference. Covered: the life cycle connecting →
// disabled → enabling → holding → running → stopping → holding → disabled, acknowledgements of
// requests, overruns, faults and their reactions, and no heap allocation on the cycle's thread in
// any state once holding is reached.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include "../support/allocation_counter.hpp"
#include "../support/cycle_bench.hpp"
#include "cablecue/config/configuration.hpp"
#include "cablecue/daemon/control_cycle.hpp"
#include "cablecue/emulation/fake_can_bus.hpp"
#include "cablecue/model/machine.hpp"
#include "drive_simulator.hpp"

namespace cablecue::daemon {
namespace {

constexpr std::int64_t kPeriodNs = 50'000'000;

/// The emulated platform starts at the homing pose: the bench setting that homes there. The rig
/// plays car_double-lane-change through the torque path; it states the `constant` strategy (the
/// default) it was written for: with `predict` the cycle faults on a cable force below the
/// monitor's 800 N (`cablecue-replay --plant drives` on that maneuver: 670 N, 912 N with
/// `constant`; docs/evaluation.md, the shipped default strategy).
struct HomingBench : testing::BenchConfiguration {
  explicit HomingBench(control::Objective objective = control::Objective::kPhysical) {
    cfg.daemon.calibration.home_at_start = true;
    cfg.controller.prediction = "constant";
    cfg.controller.objective = objective;
  }
};

struct CycleRig : HomingBench, testing::SimulatedMachine, testing::DaemonSide {
  MachineParameters& machine = cfg.machine;
  drivers::CanSettings& can = cfg.can;
  control::ControllerSettings& controller = cfg.controller;
  DaemonSettings& settings = cfg.daemon;
  std::int64_t release = network.now_ns() + kPeriodNs;

  explicit CycleRig(const sim::SimulatorOptions& sim_options = {},
                    control::Objective objective = control::Objective::kPhysical)
      : HomingBench(objective),
        SimulatedMachine(cfg, sim_options),
        DaemonSide(bus, cfg, cfg.daemon,
                   std::filesystem::temp_directory_path() /
                       ("cablecue-test-cycle-" + std::to_string(getpid()))) {}

  /// One period on the simulated clock, as the daemon's cycle thread runs it; `work_ns` is how
  /// long the cycle's work takes on that clock (0: none; more than a period: an overrun).
  bool step(std::int64_t work_ns = 0) {
    if (network.now_ns() < release) network.advance_to(release);
    const bool more = cycle->run(release, network.now_ns());
    if (work_ns > 0) network.advance_to(network.now_ns() + work_ns);
    release = cycle->next_release(release, network.now_ns(), kPeriodNs);
    return more;
  }
  /// Steps until `state` (true) or `max_cycles` pass (false).
  bool run_until(DaemonState state, int max_cycles) {
    for (int i = 0; i < max_cycles; ++i) {
      if (cycle->supervisor().state() == state) return true;
      step();
    }
    return cycle->supervisor().state() == state;
  }
  void post(OperatorCommand command, std::uint64_t id) {
    CycleRequest r;
    r.kind = CycleRequest::Kind::kOperator;
    r.command = command;
    r.id = id;
    ASSERT_TRUE(cycle->post(r));
  }
  /// Cycles in `seconds`.
  int cycles(double seconds) const {
    return static_cast<int>(std::lround(seconds / controller.sample_time));
  }
  /// One of cablecue-sim's control commands, at the simulated time; its reply.
  std::string command(const std::string& line) { return sim->command(line, network.now_ns()); }
};

TEST(ControlCycle, LifeCycleWithoutAllocationAfterHolding) {
  CycleRig rig;
  ASSERT_TRUE(rig.run_until(DaemonState::kDisabled, 100)) << "drives not configured";
  rig.post(OperatorCommand::kEnable, 1);
  ASSERT_TRUE(rig.run_until(DaemonState::kHolding, 100))
      << to_string(rig.cycle->supervisor().state());
  for (int i = 0; i < 10; ++i) rig.step();  // warm: every code path of holding has run once

  std::size_t allocations = 0;
  std::uint64_t tracked = 0;
  {
    testing::AllocationCounter counter;
    rig.post(OperatorCommand::kStart, 2);
    for (int i = 0; i < 100; ++i) rig.step();  // 5 s of the maneuver
    tracked = rig.cycle->tracking().samples;
    CycleRequest weights;
    weights.kind = CycleRequest::Kind::kWeights;
    weights.id = 3;
    Vector6 output = rig.mpc->weights().output;
    output(0) = 2.0;
    weights.weights.set_output(output);
    ASSERT_TRUE(rig.cycle->post(weights));
    rig.step();
    rig.post(OperatorCommand::kStop, 4);
    // The reference fades out over daemon.reference.fade_time, then the platform comes to rest.
    EXPECT_TRUE(
        rig.run_until(DaemonState::kHolding, rig.cycles(rig.settings.reference.fade_time + 3.0)));
    allocations = counter.count();
  }
  EXPECT_EQ(allocations, 0u) << "heap allocations on the cycle's thread after holding";
  EXPECT_GT(tracked, 50u);
  EXPECT_EQ(rig.mpc->weights().output(0), 2.0);
  EXPECT_EQ(rig.cycle->supervisor().state(), DaemonState::kHolding);
  EXPECT_EQ(rig.cycle->supervisor().active_fault().cause, FaultCause::kNone);

  // Every request was acknowledged; the transitions came in order.
  CycleEvent ev;
  std::vector<DaemonState> states;
  std::vector<std::uint64_t> acks;
  while (rig.cycle->next_event(ev)) {
    if (ev.kind == CycleEvent::Kind::kTransition) states.push_back(ev.to);
    if (ev.kind == CycleEvent::Kind::kAcknowledge && ev.accepted) acks.push_back(ev.id);
  }
  EXPECT_EQ(acks, (std::vector<std::uint64_t>{1, 2, 3, 4}));
  EXPECT_EQ(states, (std::vector<DaemonState>{DaemonState::kDisabled, DaemonState::kEnabling,
                                              DaemonState::kHolding, DaemonState::kRunning,
                                              DaemonState::kStopping, DaemonState::kHolding}));
  const CycleStatus& status = rig.cycle->status();
  EXPECT_EQ(status.state, DaemonState::kHolding);
  EXPECT_GT(status.qp_solved, 100u);
  EXPECT_EQ(status.qp_fallbacks, 0u);
  EXPECT_GE(rig.telemetry->counters().pushed, 141u);  // one record per cycle run

  // A command the state machine does not allow now is refused, and says why.
  rig.post(OperatorCommand::kFaultReset, 5);
  rig.step();
  bool refused = false;
  while (rig.cycle->next_event(ev))
    if (ev.kind == CycleEvent::Kind::kAcknowledge && ev.id == 5)
      refused = !ev.accepted && ev.detail == CycleEvent::Detail::kNotAllowedNow;
  EXPECT_TRUE(refused);

  // Shutdown: disabled drives, the loop ends.
  CycleRequest shutdown;
  shutdown.kind = CycleRequest::Kind::kShutdown;
  ASSERT_TRUE(rig.cycle->post(shutdown));
  bool ended = false;
  for (int i = 0; i < 600 && !ended; ++i) ended = !rig.step();
  EXPECT_TRUE(ended);
  EXPECT_EQ(rig.cycle->supervisor().state(), DaemonState::kDisabled)
      << to_string(rig.cycle->supervisor().active_fault().cause) << " at cycle "
      << rig.cycle->supervisor().active_fault().cycle;
  for (std::size_t i = 0; i < rig.master->drives(); ++i)
    EXPECT_NE(rig.master->feedback(i).state, drivers::cia402::State::kOperationEnabled);
}

void perceived_signals_in_telemetry(control::Objective objective);

// Telemetry carries what the rider perceives: the MPC's vestibular models over the reference and
// over the platform's output, zero while the MPC does not run. Sitting still, the otoliths see
// K·g on the vertical (K = 0.4) and the canals nothing. In either objective: the daemon runs
// the perceived one as it runs the paper's (restart to switch).
TEST(ControlCycle, TelemetryCarriesThePerceivedSignalsWhileTheMpcRuns) {
  for (const control::Objective objective :
       {control::Objective::kPhysical, control::Objective::kPerceived}) {
    SCOPED_TRACE(objective == control::Objective::kPerceived ? "perceived" : "physical");
    perceived_signals_in_telemetry(objective);
  }
}

void perceived_signals_in_telemetry(control::Objective objective) {
  CycleRig rig({}, objective);
  ASSERT_EQ(rig.mpc->qp().dims().nx[1], objective == control::Objective::kPerceived ? 28 : 13);
  ASSERT_TRUE(rig.run_until(DaemonState::kDisabled, 100)) << "drives not configured";
  rig.post(OperatorCommand::kEnable, 1);
  ASSERT_TRUE(rig.run_until(DaemonState::kHolding, 100));
  for (int i = 0; i < 40; ++i) rig.step();
  rig.post(OperatorCommand::kStart, 2);
  for (int i = 0; i < 100; ++i) rig.step();
  rig.telemetry->stop();
  // The shipped format is CSV: columns by name.
  std::vector<std::map<std::string, double>> rows;
  for (const auto& file : rig.telemetry->files()) {
    std::ifstream in(file);
    std::string line;
    std::getline(in, line);
    ASSERT_EQ(line, telemetry_csv_header());
    const std::vector<std::string>& names = telemetry_field_names();
    while (std::getline(in, line)) {
      std::map<std::string, double> row;
      std::istringstream fields(line);
      std::string field;
      for (std::size_t i = 0; std::getline(fields, field, ','); ++i)
        if (i < names.size()) row[names[i]] = std::stod(field);
      rows.push_back(std::move(row));
    }
  }
  ASSERT_GT(rows.size(), 140u);  // 40 + 100 cycles after holding, and the way there
  const char* axes[] = {"f_x", "f_y", "f_z", "omega_x", "omega_y", "omega_z"};
  int disabled = 0, holding = 0, running = 0;
  double largest_difference = 0.0;
  for (auto& r : rows) {
    const auto state = static_cast<DaemonState>(static_cast<int>(r["daemon_state"]));
    const auto cycle = static_cast<std::uint64_t>(r["cycle"]);
    if (state == DaemonState::kDisabled) {
      ++disabled;
      for (const char* a : axes) {
        EXPECT_EQ(r[std::string("perceived_y_") + a], 0.0) << cycle;
        EXPECT_EQ(r[std::string("perceived_ref_") + a], 0.0) << cycle;
      }
    }
    if (state == DaemonState::kHolding && r["qp_iterations"] > 0) {
      ++holding;  // still: the vertical otolith at K·g, no rotation perceived
      EXPECT_NEAR(r["perceived_y_f_z"], -0.4 * 9.81, 0.05) << cycle;
      EXPECT_NEAR(r["perceived_ref_f_z"], -0.4 * 9.81, 0.05) << cycle;
      EXPECT_LT(std::abs(r["perceived_y_omega_x"]), 0.01) << cycle;
    }
    if (state == DaemonState::kRunning) {
      ++running;
      for (const char* a : axes) {
        const double py = r[std::string("perceived_y_") + a];
        ASSERT_TRUE(std::isfinite(py)) << cycle;
        largest_difference =
            std::max(largest_difference, std::abs(py - r[std::string("perceived_ref_") + a]));
      }
    }
  }
  EXPECT_GT(disabled, 0);
  EXPECT_GT(holding, 10);
  EXPECT_GT(running, 90);
  EXPECT_EQ(rig.cycle->status().qp_fallbacks, 0u);
  EXPECT_EQ(rig.cycle->supervisor().state(), DaemonState::kRunning)
      << to_string(rig.cycle->supervisor().active_fault().cause);
  EXPECT_GT(largest_difference, 1e-3);  // the maneuver moves both, not identically
}

// Every state the cycle passes through after start-up, with the shipped configuration: enabling,
// holding, a live-settings reload, running, set-weights, the MPC stop, park, the controlled stop
// of a controller fault, fault-reset, the quick stop of a silent drive, disable and shutdown. The
// counter sees malloc, calloc, realloc and the aligned variants as well as operator new
// (tests/support/allocation_counter.hpp); the emulated drives run paused from it.
TEST(ControlCycle, NoStateAfterStartUpAllocatesOnTheCyclesThread) {
  CycleRig rig;
  ASSERT_TRUE(rig.run_until(DaemonState::kDisabled, 100)) << "drives not configured";
  for (int i = 0; i < 5; ++i) rig.step();
  std::vector<DaemonState> states;
  std::vector<std::pair<std::uint64_t, bool>> acks;
  std::array<std::size_t, 14> allocations{};
  std::size_t phase = 0;
  const auto drain = [&] {
    testing::AllocationPause pause;  // the logger's side
    CycleEvent ev;
    while (rig.cycle->next_event(ev)) {
      if (ev.kind == CycleEvent::Kind::kTransition) states.push_back(ev.to);
      if (ev.kind == CycleEvent::Kind::kAcknowledge) acks.emplace_back(ev.id, ev.accepted);
    }
  };
  const auto phase_until = [&](DaemonState state, int max_cycles) {
    testing::AllocationCounter counter;
    const bool reached = rig.run_until(state, max_cycles);
    allocations.at(phase++) = counter.count();
    drain();
    return reached;
  };
  const auto phase_steps = [&](int n) {
    testing::AllocationCounter counter;
    for (int i = 0; i < n; ++i) rig.step();
    allocations.at(phase++) = counter.count();
    drain();
  };
  const int fade = rig.cycles(rig.settings.reference.fade_time);
  drain();
  states.clear();

  rig.post(OperatorCommand::kEnable, 1);
  ASSERT_TRUE(phase_until(DaemonState::kHolding, 100));  // 0: enabling
  CycleRequest reload;
  reload.kind = CycleRequest::Kind::kLiveSettings;
  reload.id = 2;
  reload.weights = control::CostWeightsUpdate::all(rig.mpc->weights());
  reload.neutral_position = rig.mpc->state_reference().head<3>();
  ASSERT_TRUE(rig.cycle->post(reload));
  phase_steps(5);  // 1: holding, reload
  rig.post(OperatorCommand::kStart, 3);
  phase_steps(fade + 40);  // 2: running
  CycleRequest weights;
  weights.kind = CycleRequest::Kind::kWeights;
  weights.id = 4;
  Vector6 output = rig.mpc->weights().output;
  output(0) *= 2.0;
  weights.weights.set_output(output);
  ASSERT_TRUE(rig.cycle->post(weights));
  phase_steps(5);  // 3: set-weights while running
  rig.post(OperatorCommand::kStop, 5);
  ASSERT_TRUE(phase_until(DaemonState::kHolding, fade + 100));  // 4: MPC stop
  rig.post(OperatorCommand::kPark, 6);
  ASSERT_TRUE(phase_until(DaemonState::kDisabled, 600));  // 5: park
  for (int i = 0; i < 3; ++i) rig.step();  // the drives report their power stages off
  CycleRequest sdo;
  sdo.kind = CycleRequest::Kind::kObjectAccess;
  sdo.id = 20;
  sdo.access = drivers::ObjectAccess{1, 0x1008, 0, false, 4, 0, true};
  ASSERT_TRUE(rig.cycle->post(sdo));
  phase_steps(8);  // 6: an engineer's SDO read of a string (segmented upload)
  sdo.id = 21;
  sdo.access = drivers::ObjectAccess{2, 0x2100, 1, true, 4, 0xCAFE, false};
  ASSERT_TRUE(rig.cycle->post(sdo));
  phase_steps(3);  // 7: an engineer's SDO write
  rig.post(OperatorCommand::kEnable, 7);
  ASSERT_TRUE(phase_until(DaemonState::kHolding, 100));  // 8: enabling again, from park
  rig.post(OperatorCommand::kStart, 8);
  phase_steps(fade + 40);  // 9: running
  CycleRequest inject;
  inject.kind = CycleRequest::Kind::kInjectQpFailures;
  inject.id = 9;
  inject.count = 1000;
  ASSERT_TRUE(rig.cycle->post(inject));
  ASSERT_TRUE(phase_until(DaemonState::kFault, 100));  // 10: controlled stop
  EXPECT_EQ(rig.cycle->supervisor().active_fault().cause, FaultCause::kQpFailure);
  rig.post(OperatorCommand::kFaultReset, 10);
  phase_steps(5);  // 11: fault-reset
  rig.post(OperatorCommand::kEnable, 11);
  ASSERT_TRUE(rig.run_until(DaemonState::kHolding, 100));
  rig.post(OperatorCommand::kStart, 12);
  for (int i = 0; i < fade + 40; ++i) rig.step();
  drain();
  {
    testing::AllocationPause pause;
    ASSERT_EQ(rig.command("silent 3").rfind("ok", 0), 0u);
  }
  ASSERT_TRUE(phase_until(DaemonState::kFault, 20));  // 12: quick stop
  EXPECT_EQ(rig.cycle->supervisor().active_fault().cause, FaultCause::kPdoMissing);
  EXPECT_EQ(rig.cycle->supervisor().reaction(), FaultReaction::kQuickStop);
  CycleRequest shutdown;
  shutdown.kind = CycleRequest::Kind::kShutdown;
  shutdown.id = 13;
  ASSERT_TRUE(rig.cycle->post(shutdown));
  {
    testing::AllocationCounter counter;  // 13: shutdown from a fault
    bool ended = false;
    for (int i = 0; i < 600 && !ended; ++i) ended = !rig.step();
    allocations.at(phase++) = counter.count();
    EXPECT_TRUE(ended);
  }
  drain();
  EXPECT_EQ(allocations, (std::array<std::size_t, 14>{}))
      << "heap allocations on the cycle's thread, per phase: enabling, reload, running, "
         "set-weights, MPC stop, park, SDO read, SDO write, enabling, running, controlled stop, "
         "fault-reset, quick stop, shutdown";
  EXPECT_EQ(states, (std::vector<DaemonState>{
                        DaemonState::kEnabling, DaemonState::kHolding, DaemonState::kRunning,
                        DaemonState::kStopping, DaemonState::kHolding, DaemonState::kParking,
                        DaemonState::kDisabled, DaemonState::kEnabling, DaemonState::kHolding,
                        DaemonState::kRunning, DaemonState::kFaultStop, DaemonState::kFault,
                        DaemonState::kDisabled, DaemonState::kEnabling, DaemonState::kHolding,
                        DaemonState::kRunning, DaemonState::kFault}));
  for (const auto& [id, accepted] : acks) EXPECT_TRUE(accepted) << "request " << id;
  EXPECT_EQ(acks.size(), 15u);
}

// Weights and live settings change only in holding and running: in disabled, in a fault stop
// and in a fault they are refused with the reason, and the stop keeps its own weights and neutral.
TEST(ControlCycle, WeightsAndReloadAreRefusedOutsideHoldingAndRunning) {
  CycleRig rig;
  ASSERT_TRUE(rig.run_until(DaemonState::kDisabled, 100));
  std::vector<std::pair<std::uint64_t, CycleEvent::Detail>> refused;
  const auto drain = [&] {
    CycleEvent ev;
    while (rig.cycle->next_event(ev))
      if (ev.kind == CycleEvent::Kind::kAcknowledge && !ev.accepted)
        refused.emplace_back(ev.id, ev.detail);
  };
  const auto post_weights = [&](std::uint64_t id) {
    CycleRequest w;
    w.kind = CycleRequest::Kind::kWeights;
    w.id = id;
    Vector6 output = rig.mpc->weights().output;
    output(0) *= 3.0;
    w.weights.set_output(output);
    ASSERT_TRUE(rig.cycle->post(w));
  };
  const auto post_reload = [&](std::uint64_t id) {
    CycleRequest r;
    r.kind = CycleRequest::Kind::kLiveSettings;
    r.id = id;
    r.weights = control::CostWeightsUpdate::all(rig.mpc->weights());
    r.neutral_position = rig.mpc->state_reference().head<3>() + Vector3(0.0, 0.0, 0.1);
    ASSERT_TRUE(rig.cycle->post(r));
  };
  post_weights(1);
  rig.step();
  drain();
  rig.post(OperatorCommand::kEnable, 2);
  ASSERT_TRUE(rig.run_until(DaemonState::kHolding, 100));
  rig.post(OperatorCommand::kStart, 3);
  for (int i = 0; i < rig.cycles(rig.settings.reference.fade_time + 2.0); ++i) rig.step();
  drain();
  CycleRequest inject;
  inject.kind = CycleRequest::Kind::kInjectQpFailures;
  inject.count = 1000;
  ASSERT_TRUE(rig.cycle->post(inject));
  ASSERT_TRUE(rig.run_until(DaemonState::kFaultStop, 20));
  const control::CostWeights stop_weights = rig.mpc->weights();
  const Vector3 stop_neutral = rig.mpc->state_reference().head<3>();
  post_weights(4);
  post_reload(5);
  rig.step();
  drain();
  EXPECT_EQ(rig.mpc->weights().output, stop_weights.output);
  EXPECT_EQ(rig.mpc->state_reference().head<3>(), stop_neutral);
  ASSERT_TRUE(rig.run_until(DaemonState::kFault, 100));
  post_reload(6);
  rig.step();
  drain();
  EXPECT_EQ(rig.mpc->state_reference().head<3>(), stop_neutral);
  using D = CycleEvent::Detail;
  EXPECT_EQ(refused, (std::vector<std::pair<std::uint64_t, D>>{{1, D::kNotWhileCueing},
                                                               {4, D::kNotWhileCueing},
                                                               {5, D::kNotWhileCueing},
                                                               {6, D::kNotWhileCueing}}));
}

// Drives whose brakes open the moment they enable: the RPDO that enables each one carries the
// holding torque, so the platform does not sag and no cable goes slack while they power up.
TEST(ControlCycle, TheEnablingRpdoHoldsThePlatformWhenTheBrakesOpenAtOnce) {
  sim::SimulatorOptions options;
  options.brake_release_s = 0.0;
  CycleRig rig(options);
  ASSERT_TRUE(rig.run_until(DaemonState::kDisabled, 100));
  for (int i = 0; i < 5; ++i) rig.step();
  const double z0 = rig.sim->plant().platform_state()(2);
  double z_min = z0, force_min = 1e9;
  rig.post(OperatorCommand::kEnable, 1);
  for (int i = 0; i < 30; ++i) {
    rig.step();
    z_min = std::min(z_min, rig.sim->plant().platform_state()(2));
    const CycleStatus& st = rig.cycle->status();
    if (st.state == DaemonState::kEnabling || st.state == DaemonState::kHolding)
      for (int d = 0; d < st.drive_count; ++d)
        force_min = std::min(force_min, st.drives[static_cast<std::size_t>(d)].cable_force_N);
  }
  ASSERT_EQ(rig.cycle->supervisor().state(), DaemonState::kHolding);
  const double sag = z0 - z_min;
  std::printf("sag at enable %.3f mm, lowest load cell %.0f N\n", sag * 1e3, force_min);
  EXPECT_LT(sag, 1e-3) << "m";
  EXPECT_GT(force_min, 0.5 * rig.controller.cable_force_min_kN * 1e3);
}

TEST(ControlCycle, AnOverrunIsCountedAndRepeatedQpFailuresAreAFault) {
  CycleRig rig;
  ASSERT_TRUE(rig.run_until(DaemonState::kDisabled, 100));
  rig.post(OperatorCommand::kEnable, 1);
  ASSERT_TRUE(rig.run_until(DaemonState::kHolding, 100));
  // One stalled cycle (120 ms of work in a 50 ms period): an overrun, the periods it covered
  // skipped, counted; one is no fault (daemon.safety.overrun_cycles in a row are).
  rig.step();
  rig.step(120'000'000);
  for (int i = 0; i < 2; ++i) rig.step();
  EXPECT_EQ(rig.cycle->statistics().overruns, 1u);
  EXPECT_EQ(rig.cycle->statistics().missed_releases, 2u);
  EXPECT_EQ(rig.cycle->statistics().consecutive_overruns, 0u);
  EXPECT_EQ(rig.cycle->supervisor().state(), DaemonState::kHolding)
      << to_string(rig.cycle->supervisor().active_fault().cause) << " node "
      << rig.cycle->supervisor().active_fault().source << " code 0x" << std::hex
      << rig.cycle->supervisor().active_fault().code << std::dec
      << "; stall statistics: " << rig.cycle->statistics().overruns << " overruns, "
      << rig.cycle->statistics().missed_releases << " missed releases";
  CycleRequest inject;
  inject.kind = CycleRequest::Kind::kInjectQpFailures;
  inject.count = 10;
  ASSERT_TRUE(rig.cycle->post(inject));
  ASSERT_TRUE(rig.run_until(DaemonState::kFault, 20));
  EXPECT_EQ(rig.cycle->supervisor().active_fault().cause, FaultCause::kQpFailure);
  for (int i = 0; i < 10; ++i) rig.step();
  for (std::size_t i = 0; i < rig.master->drives(); ++i)
    EXPECT_EQ(rig.master->feedback(i).state, drivers::cia402::State::kQuickStopActive) << i;
}

// A controller fault mid-maneuver: the controlled stop ramps the moving platform down without
// the MPC, on the cycle's thread without allocation, and the drives brake it at rest.
TEST(ControlCycle, AControllerFaultMidManeuverStopsUnderControlWithoutAllocation) {
  CycleRig rig;
  ASSERT_TRUE(rig.run_until(DaemonState::kDisabled, 100));
  rig.post(OperatorCommand::kEnable, 1);
  ASSERT_TRUE(rig.run_until(DaemonState::kHolding, 100));
  for (int i = 0; i < 10; ++i) rig.step();
  rig.post(OperatorCommand::kStart, 2);
  // 2 s into the double lane change after the fade-in: the platform moves (0.3 m/s).
  for (int i = 0; i < rig.cycles(rig.settings.reference.fade_time + 2.0); ++i) rig.step();
  ASSERT_EQ(rig.cycle->supervisor().state(), DaemonState::kRunning);
  const double speed_at_fault = rig.cycle->status().estimated_state.segment<3>(6).norm();

  const double f_min = rig.controller.cable_force_min_kN * 1e3;
  const double f_max = rig.controller.cable_force_max_kN * 1e3;
  double force_lo = f_max, force_hi = f_min, speed_at_brake = -1.0;
  std::size_t allocations = 0;
  bool stopped_under_control = false;
  {
    testing::AllocationCounter counter;
    CycleRequest inject;
    inject.kind = CycleRequest::Kind::kInjectQpFailures;
    inject.count = 1000;  // the controller stays broken: the stop must not need it
    ASSERT_TRUE(rig.cycle->post(inject));
    for (int i = 0; i < 80 && rig.cycle->supervisor().state() != DaemonState::kFault; ++i) {
      rig.step();
      const CycleStatus& s = rig.cycle->status();
      // The estimate of the cycle that commands the brakes.
      if (s.state == DaemonState::kFault) speed_at_brake = s.estimated_state.segment<3>(6).norm();
      if (s.state != DaemonState::kFaultStop) continue;
      stopped_under_control = stopped_under_control || s.reaction == FaultReaction::kControlledStop;
      for (int d = 0; d < s.drive_count; ++d) {
        force_lo = std::min(force_lo, s.drives[static_cast<std::size_t>(d)].cable_force_N);
        force_hi = std::max(force_hi, s.drives[static_cast<std::size_t>(d)].cable_force_N);
      }
    }
    allocations = counter.count();
  }
  EXPECT_EQ(allocations, 0u) << "heap allocations on the cycle's thread in the controlled stop";
  ASSERT_EQ(rig.cycle->supervisor().state(), DaemonState::kFault);
  EXPECT_EQ(rig.cycle->supervisor().active_fault().cause, FaultCause::kQpFailure);
  EXPECT_EQ(rig.cycle->supervisor().reaction(), FaultReaction::kControlledStop);
  EXPECT_TRUE(stopped_under_control);
  // Braked at rest, not at the maneuver's speed; the measured forces stayed within bounds
  // (10 % for the load cells' noise and the winch-cable mode).
  EXPECT_GT(speed_at_fault, 0.1);
  EXPECT_LT(speed_at_brake, 0.05) << "at the fault " << speed_at_fault << " m/s";
  EXPECT_GT(force_lo, 0.9 * f_min);
  EXPECT_LT(force_hi, 1.1 * f_max);
  for (int i = 0; i < 10; ++i) rig.step();
  for (std::size_t i = 0; i < rig.master->drives(); ++i)
    EXPECT_EQ(rig.master->feedback(i).state, drivers::cia402::State::kQuickStopActive) << i;
}

// An unplugged drive hears no quick stop: its own RPDO watchdog brakes it. The answering drives
// go on under the controlled stop until then, so that every brake closes in the same cycle
// (brakes closing 0.1 s apart lock the drums at lengths that can leave a cable slack at rest).
TEST(ControlCycle, AnUnpluggedDriveBrakesInTheSameCycleAsTheOthers) {
  CycleRig rig;
  ASSERT_EQ(rig.can.drive_rpdo_timeout_ms, 250);
  ASSERT_EQ(rig.can.missing_pdo_fault_count, 3u);
  ASSERT_TRUE(rig.run_until(DaemonState::kDisabled, 100));
  rig.post(OperatorCommand::kEnable, 1);
  ASSERT_TRUE(rig.run_until(DaemonState::kHolding, 100));
  for (int i = 0; i < 10; ++i) rig.step();
  rig.post(OperatorCommand::kStart, 2);
  for (int i = 0; i < rig.cycles(rig.settings.reference.fade_time + 2.0); ++i) rig.step();
  ASSERT_EQ(rig.cycle->supervisor().state(), DaemonState::kRunning);

  // The cycle each node left operation enabled in, as the emulated drives report it.
  std::array<int, kCables> braked{};
  braked.fill(-1);
  int fault_cycle = -1;
  ASSERT_EQ(rig.command("silent 3").rfind("ok", 0), 0u);
  for (int c = 0; c < 20; ++c) {
    rig.step();
    if (fault_cycle < 0 && rig.cycle->supervisor().state() == DaemonState::kFault) fault_cycle = c;
    const std::string status = rig.command("status");
    for (int n = 1; n <= kCables; ++n) {
      const std::string key = " node" + std::to_string(n) + "=";
      const std::size_t at = status.find(key);
      ASSERT_NE(at, std::string::npos) << status;
      const bool enabled = status.compare(at + key.size(), 17, "operation enabled") == 0;
      if (!enabled && braked[static_cast<std::size_t>(n - 1)] < 0)
        braked[static_cast<std::size_t>(n - 1)] = c;
    }
  }
  ASSERT_GE(fault_cycle, 0);
  EXPECT_EQ(rig.cycle->supervisor().active_fault().cause, FaultCause::kPdoMissing);
  EXPECT_EQ(rig.cycle->supervisor().active_fault().source, 3);
  EXPECT_EQ(rig.cycle->supervisor().reaction(), FaultReaction::kQuickStop);
  EXPECT_EQ(rig.cycle->supervisor().brake_delay_left(), 0);
  ASSERT_GE(braked[2], 0) << "the silent drive's watchdog did not brake it";
  // 250 ms watchdog − 3 cycles to pdo_missing: the others wait 2 cycles. The silent drive last
  // heard the RPDO of the cycle of its last TPDO, or the one before (the unplug fell between
  // them): its watchdog fires 1 … 2 cycles after the fault, the others brake with it or after.
  constexpr int kMaxLag = 2;
  for (int i = 0; i < kCables; ++i) {
    if (i == 2) continue;
    const int lag = braked[static_cast<std::size_t>(i)] - braked[2];
    EXPECT_TRUE(braked[static_cast<std::size_t>(i)] >= 0 && lag >= 0 && lag <= kMaxLag)
        << "node " << i + 1 << " braked in cycle " << braked[static_cast<std::size_t>(i)]
        << ", the silent node 3 in " << braked[2];
  }
}

// `disable` (the brakes) is never refused while the drives hold the platform: at rest it brakes
// at once; while the platform moves it is carried out as the shutdown does it, without ending
// the daemon: a stop (the reference fades out), back to rest at neutral with the positioning
// weights, then disabled. The next enable starts with the cueing weights again.
TEST(ControlCycle, DisableWhileRunningStopsThenBrakesAtRest) {
  CycleRig rig;
  ASSERT_TRUE(rig.run_until(DaemonState::kDisabled, 100));
  const control::CostWeights cueing = rig.mpc->weights();
  rig.post(OperatorCommand::kEnable, 1);
  ASSERT_TRUE(rig.run_until(DaemonState::kHolding, 100));
  rig.post(OperatorCommand::kStart, 2);
  for (int i = 0; i < rig.cycles(rig.settings.reference.fade_time + 3.0); ++i) rig.step();
  ASSERT_EQ(rig.cycle->supervisor().state(), DaemonState::kRunning);
  bool accepted = false;
  std::vector<DaemonState> states;
  CycleEvent ev;
  const auto drain = [&] {
    while (rig.cycle->next_event(ev)) {
      if (ev.kind == CycleEvent::Kind::kAcknowledge && ev.id == 3) accepted = ev.accepted;
      if (ev.kind == CycleEvent::Kind::kTransition) states.push_back(ev.to);
    }
  };
  drain();
  states.clear();
  rig.post(OperatorCommand::kDisable, 3);
  rig.step();
  drain();
  EXPECT_TRUE(accepted) << "disable refused while running";
  const int limit = 2 * rig.settings.supervisor.stop_timeout_cycles +
                    rig.cycles(rig.settings.reference.fade_time) + 10;
  EXPECT_TRUE(rig.run_until(DaemonState::kDisabled, limit))
      << to_string(rig.cycle->supervisor().state()) << ", fault "
      << to_string(rig.cycle->supervisor().active_fault().cause);
  drain();
  EXPECT_EQ(rig.cycle->supervisor().active_fault().cause, FaultCause::kNone);
  EXPECT_EQ(states, (std::vector<DaemonState>{DaemonState::kStopping, DaemonState::kHolding,
                                              DaemonState::kDisabled}));
  for (int i = 0; i < 3; ++i) rig.step();
  for (std::size_t i = 0; i < rig.master->drives(); ++i)
    EXPECT_NE(rig.master->feedback(i).state, drivers::cia402::State::kOperationEnabled);
  // Enabled again: cueing weights, and a start is accepted.
  rig.post(OperatorCommand::kEnable, 4);
  ASSERT_TRUE(rig.run_until(DaemonState::kHolding, 100));
  EXPECT_TRUE(rig.mpc->weights().state.isApprox(cueing.state));
  EXPECT_TRUE(rig.mpc->weights().terminal_state.isApprox(cueing.terminal_state));
}

// The operator's quick stop brakes now and is never refused, not even behind a command not yet
// carried out (that one is answered busy instead).
TEST(ControlCycle, AnOperatorQuickStopBrakesNowAndIsNeverBusy) {
  CycleRig rig;
  ASSERT_TRUE(rig.run_until(DaemonState::kDisabled, 100));
  rig.post(OperatorCommand::kEnable, 1);
  ASSERT_TRUE(rig.run_until(DaemonState::kHolding, 100));
  rig.post(OperatorCommand::kStart, 2);
  for (int i = 0; i < rig.cycles(rig.settings.reference.fade_time + 2.0); ++i) rig.step();
  ASSERT_EQ(rig.cycle->supervisor().state(), DaemonState::kRunning);
  CycleEvent ev;
  while (rig.cycle->next_event(ev)) {
  }
  rig.post(OperatorCommand::kPark, 3);       // pending when the quick stop arrives
  rig.post(OperatorCommand::kQuickStop, 4);  // in the same cycle
  rig.step();
  std::map<std::uint64_t, bool> acks;
  while (rig.cycle->next_event(ev))
    if (ev.kind == CycleEvent::Kind::kAcknowledge) acks[ev.id] = ev.accepted;
  EXPECT_EQ(acks, (std::map<std::uint64_t, bool>{{3, false}, {4, true}}));
  EXPECT_EQ(rig.cycle->supervisor().state(), DaemonState::kFault);
  EXPECT_EQ(rig.cycle->supervisor().active_fault().cause, FaultCause::kOperatorQuickStop);
  rig.step();
  rig.step();
  for (std::size_t i = 0; i < rig.master->drives(); ++i)
    EXPECT_EQ(rig.master->feedback(i).state, drivers::cia402::State::kQuickStopActive) << i;
}

// An engineer's SDO access (cablecuectl sdo) is carried out by the cycle a step each period,
// while the drives are disabled, and is refused while they hold the platform. An NMT reset
// reboots the drive: a drive_rebooted fault, and fault-reset configures it again.
TEST(ControlCycle, AnEngineersObjectAccessRunsAlongTheCycleWhileTheDrivesAreDisabled) {
  CycleRig rig;
  ASSERT_TRUE(rig.run_until(DaemonState::kDisabled, 100));
  std::map<std::uint64_t, CycleEvent> acks;
  const auto access = [&](std::uint64_t id, std::uint8_t node, std::uint16_t index,
                          std::uint8_t sub, bool write = false, std::uint32_t value = 0,
                          bool text = false) {
    CycleRequest r;
    r.kind = CycleRequest::Kind::kObjectAccess;
    r.id = id;
    r.access = drivers::ObjectAccess{node, index, sub, write, 4, value, text};
    EXPECT_TRUE(rig.cycle->post(r));
    const std::uint64_t before = rig.cycle->progress();
    for (int i = 0; i < 20 && !acks.count(id); ++i) {
      rig.step();
      CycleEvent ev;
      while (rig.cycle->next_event(ev))
        if (ev.kind == CycleEvent::Kind::kAcknowledge) acks[ev.id] = ev;
    }
    EXPECT_TRUE(acks.count(id)) << id;
    return rig.cycle->progress() - before;  // cycles it took: the cycle went on meanwhile
  };
  EXPECT_LE(access(1, 3, 0x1018, 2), 2u);
  EXPECT_TRUE(acks[1].accepted);
  EXPECT_EQ(acks[1].access.status, drivers::SdoStatus::kOk);
  EXPECT_EQ(acks[1].access.value, 0x00001802u);  // the emulated drive's product code
  access(2, 2, 0x2100, 1, true, 0xCAFE);
  EXPECT_EQ(acks[2].access.status, drivers::SdoStatus::kOk);
  access(3, 2, 0x2100, 1);
  EXPECT_EQ(acks[3].access.value, 0xCAFEu);
  EXPECT_LE(access(4, 1, 0x1008, 0, false, 0, true), 6u);  // a segmented upload: 3 segments
  EXPECT_EQ(std::string(acks[4].access.text.data(), acks[4].access.text_size),
            "cablecue winch drive");
  access(5, 1, 0x6078, 0);
  EXPECT_EQ(acks[5].access.status, drivers::SdoStatus::kAborted);
  EXPECT_EQ(acks[5].access.abort_code, 0x06020000u);
  access(6, 9, 0x1018, 1);
  EXPECT_FALSE(acks[6].accepted);
  EXPECT_EQ(acks[6].detail, CycleEvent::Detail::kUnknownNode);
  EXPECT_EQ(rig.cycle->supervisor().state(), DaemonState::kDisabled);  // nothing else changed
  // Holding: refused.
  rig.post(OperatorCommand::kEnable, 7);
  ASSERT_TRUE(rig.run_until(DaemonState::kHolding, 100));
  access(8, 3, 0x1018, 2);
  EXPECT_FALSE(acks[8].accepted);
  EXPECT_EQ(acks[8].detail, CycleEvent::Detail::kDrivesNotDisabled);
  // Disabled again, an NMT reset of node 4: it reboots, which is a fault until fault-reset,
  // and fault-reset starts the drives up again.
  rig.post(OperatorCommand::kDisable, 9);
  ASSERT_TRUE(rig.run_until(DaemonState::kDisabled, 200));
  // Disabled, but until the drives report their power stages off, still refused.
  access(12, 3, 0x1018, 2);
  EXPECT_FALSE(acks[12].accepted);
  for (int i = 0; i < 3; ++i) rig.step();
  CycleRequest nmt;
  nmt.kind = CycleRequest::Kind::kNmt;
  nmt.id = 10;
  nmt.nmt = drivers::canopen::NmtCommand::kResetNode;
  nmt.nmt_node = 4;
  ASSERT_TRUE(rig.cycle->post(nmt));
  ASSERT_TRUE(rig.run_until(DaemonState::kFault, 20));
  EXPECT_EQ(rig.cycle->supervisor().active_fault().cause, FaultCause::kDriveRebooted);
  EXPECT_EQ(rig.cycle->supervisor().active_fault().source, 4);
  for (int i = 0; i < 10; ++i) rig.step();  // the brakes' delay
  rig.post(OperatorCommand::kFaultReset, 11);
  ASSERT_TRUE(rig.run_until(DaemonState::kDisabled, 100));
}

// A start while that disable waits cancels it: the ride goes on with the cueing weights.
TEST(ControlCycle, AStartCancelsADisableThatWaitsForRest) {
  CycleRig rig;
  ASSERT_TRUE(rig.run_until(DaemonState::kDisabled, 100));
  const control::CostWeights cueing = rig.mpc->weights();
  rig.post(OperatorCommand::kEnable, 1);
  ASSERT_TRUE(rig.run_until(DaemonState::kHolding, 100));
  rig.post(OperatorCommand::kStart, 2);
  for (int i = 0; i < rig.cycles(rig.settings.reference.fade_time + 3.0); ++i) rig.step();
  rig.post(OperatorCommand::kDisable, 3);
  ASSERT_TRUE(
      rig.run_until(DaemonState::kHolding, rig.cycles(rig.settings.reference.fade_time) + 20));
  rig.post(OperatorCommand::kStart, 4);
  for (int i = 0; i < rig.cycles(2.0); ++i) rig.step();
  EXPECT_EQ(rig.cycle->supervisor().state(), DaemonState::kRunning);
  EXPECT_TRUE(rig.mpc->weights().state.isApprox(cueing.state));
}

// Frames lost below the thresholds are ridden through: 5 % of the drives' frames, never more
// than missing_pdo_fault_count − 1 = 2 of one COB-ID in a row (TPDO1, TPDO2, heartbeat), for
// 10 s of the maneuver. The lost readings are held and the ride goes on without a fault.
TEST(ControlCycle, FrameLossBelowTheThresholdsIsRiddenThrough) {
  CycleRig rig;
  ASSERT_EQ(rig.can.missing_pdo_fault_count, 3u);
  ASSERT_TRUE(rig.run_until(DaemonState::kDisabled, 100));
  rig.post(OperatorCommand::kEnable, 1);
  ASSERT_TRUE(rig.run_until(DaemonState::kHolding, 100));
  rig.post(OperatorCommand::kStart, 2);
  for (int i = 0; i < rig.cycles(rig.settings.reference.fade_time); ++i) rig.step();
  ASSERT_EQ(rig.cycle->supervisor().state(), DaemonState::kRunning);
  ASSERT_EQ(rig.command("loss 0.05 max-run 2"), "ok");
  const std::uint64_t dropped_before = rig.sim->impaired().dropped_total();
  const int ride = rig.cycles(10.0);
  for (int i = 0; i < ride; ++i) rig.step();
  const std::uint64_t dropped = rig.sim->impaired().dropped_total() - dropped_before;
  EXPECT_EQ(rig.cycle->supervisor().state(), DaemonState::kRunning)
      << to_string(rig.cycle->supervisor().active_fault().cause) << " from "
      << rig.cycle->supervisor().active_fault().source;
  // 16 TPDOs a cycle and 8 heartbeats in 100 ms: about 5 % of them lost.
  const double frames = ride * 16.0 + ride * 0.5 * 8.0;
  EXPECT_GT(static_cast<double>(dropped), 0.03 * frames);
  EXPECT_LT(static_cast<double>(dropped), 0.07 * frames);
}

}  // namespace
}  // namespace cablecue::daemon

namespace cablecue::daemon {
namespace {

// The classical washout sits behind the cycle's controller interface: through it, the same
// forces as washout_step itself, and the motion its feed-forward follows.
TEST(CableController, TheWashoutSitsBehindTheCyclesInterface) {
  const MachineParameters machine = default_machine();
  const control::ControllerSettings settings;
  const control::WashoutModel model(machine, settings);
  WashoutControl washout(model);
  control::WashoutData reference_data;
  const State x0 = model.neutral();
  washout.reset(x0);
  control::washout_reset(model, reference_data, x0);
  CableController& controller = washout;
  Output y = Output::Zero();
  y(2) = -9.81;
  for (int k = 0; k < 20; ++k) {
    y(0) = k < 10 ? 2.0 : 0.0;  // a surge step, then release
    const CableCommand c = controller.step(x0, y);
    const control::WashoutCommand expected = control::washout_step(model, reference_data, y, x0);
    ASSERT_EQ(c.forces, expected.forces) << k;
    EXPECT_EQ(c.next, reference_data.predicted_next) << k;
    EXPECT_EQ(c.from, x0);
  }
}

}  // namespace
}  // namespace cablecue::daemon
