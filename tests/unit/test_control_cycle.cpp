// The daemon's control cycle against the emulated drives (cablecue-sim's DriveSimulator on a
// unix link, in a thread of its own), in real time at 50 ms: the life cycle connecting →
// disabled → enabling → holding → running (played-back maneuver) → stopping → holding →
// disabled, acknowledgements of requests, and no heap allocation on the cycle's thread once
// holding is reached.
#include <gtest/gtest.h>

#include <unistd.h>

#include <atomic>
#include <condition_variable>
#include <filesystem>
#include <mutex>
#include <optional>
#include <thread>

#include "../support/allocation_counter.hpp"
#include "cablecue/daemon/control_cycle.hpp"
#include "cablecue/drivers/unix_link_bus.hpp"
#include "cablecue/model/machine.hpp"
#include "cablecue/plant/plant_settings.hpp"
#include "drive_simulator.hpp"

namespace cablecue::daemon {
namespace {

constexpr std::int64_t kPeriodNs = 50'000'000;

/// The emulated drives on the hub side of a unix link, served by their own thread.
class SimulatorThread {
 public:
  SimulatorThread(const std::string& path, const drivers::CanSettings& can,
                  const MachineParameters& machine) {
    EXPECT_EQ(hub_.open(path), drivers::OpenStatus::kOk);
    sim_ = std::make_unique<sim::DriveSimulator>(hub_, can, machine, plant::PlantSettings{},
                                                 sim::SimulatorOptions{});
    sim_->start(hub_.now_ns());
    thread_ = std::thread([this] {
      std::array<drivers::CanFrame, 64> frames;
      while (!stop_.load()) {
        const std::int64_t deadline = std::min(sim_->next_wakeup(), hub_.now_ns() + 5'000'000);
        const std::size_t n = hub_.receive(deadline, frames);
        const std::int64_t now = hub_.now_ns();
        for (std::size_t i = 0; i < n; ++i) sim_->handle(frames[i], now);
        sim_->tick(now);
        std::lock_guard<std::mutex> lock(mutex_);
        if (command_ && !reply_) {
          reply_ = sim_->command(*command_, now);
          replied_.notify_all();
        }
      }
    });
  }
  /// One of cablecue-sim's control commands, executed in the simulator's thread; its reply.
  std::string command(const std::string& line) {
    std::unique_lock<std::mutex> lock(mutex_);
    command_ = line;
    reply_.reset();
    replied_.wait(lock, [this] { return reply_.has_value(); });
    std::string r = *reply_;
    command_.reset();
    return r;
  }
  ~SimulatorThread() {
    stop_ = true;
    thread_.join();
  }
  const plant::DrivesPlant& plant() const { return sim_->plant(); }

 private:
  drivers::UnixLinkHub hub_;
  std::unique_ptr<sim::DriveSimulator> sim_;
  std::atomic<bool> stop_{false};
  std::mutex mutex_;
  std::condition_variable replied_;
  std::optional<std::string> command_, reply_;
  std::thread thread_;
};

struct CycleRig {
  MachineParameters machine = default_machine();
  drivers::CanSettings can;
  control::ControllerSettings controller;
  estimator::EstimatorSettings estimator_settings;
  DaemonSettings settings;
  std::string link = "@cablecue-test-cycle-" + std::to_string(getpid());
  std::unique_ptr<SimulatorThread> sim;
  drivers::UnixLinkBus bus;
  std::unique_ptr<drivers::CanopenMaster> master;
  std::unique_ptr<drivers::WinchDrives> drives;
  std::unique_ptr<estimator::StateEstimator> estimator;
  std::unique_ptr<control::RtiController> mpc;
  std::unique_ptr<control::ReferencePredictor> predictor = control::make_predictor("oracle");
  std::unique_ptr<ReferenceShaper> shaper;
  ReferencePlayback playback;
  std::unique_ptr<TelemetryWriter> telemetry;
  std::unique_ptr<ControlCycle> cycle;
  std::int64_t release = 0;

  CycleRig() {
    can.tpdo_window_us = 20000;  // the test machine may be busy: the emulator is not real time
#ifdef CABLECUE_SANITIZED
    // Sanitizers make the cycle several times slower than its 50 ms period on a shared machine:
    // overruns are then the instrumentation's, not the code's; they must not stop the test.
    settings.safety.overrun_cycles = 1000000;
#endif
    sim = std::make_unique<SimulatorThread>(link, can, machine);
    EXPECT_EQ(bus.open(link), drivers::OpenStatus::kOk);
    master = std::make_unique<drivers::CanopenMaster>(
        bus, drivers::with_torque_limit(can, machine.winch));
    drives = std::make_unique<drivers::WinchDrives>(bus, *master, machine.winch);
    estimator = std::make_unique<estimator::StateEstimator>(machine, estimator_settings);
    mpc = std::make_unique<control::RtiController>(machine, controller);
    ReferenceShaperSettings shaping;
    shaping.fade_time = 0.5;
    shaping.horizon_columns = controller.horizon + 1;
    shaper = std::make_unique<ReferenceShaper>(shaping);
    std::string error;
    EXPECT_TRUE(playback.load(
        std::filesystem::path(CABLECUE_SOURCE_DIR) / "data/maneuvers/car_double-lane-change.csv",
        controller.sample_time, ReferenceBounds{}, false, controller.horizon + 1, error))
        << error;
    TelemetrySettings ts;
    ts.directory = std::filesystem::temp_directory_path() /
                   ("cablecue-test-cycle-" + std::to_string(getpid()));
    telemetry = std::make_unique<TelemetryWriter>(ts);
    EXPECT_TRUE(telemetry->start(error)) << error;
    CycleParts parts{*drives, *estimator, *mpc,      *predictor,
                     *shaper, nullptr,    &playback, telemetry.get()};
    cycle = std::make_unique<ControlCycle>(parts, machine, settings);
    release = monotonic_ns() + kPeriodNs;
  }
  ~CycleRig() {
    telemetry->stop();
    std::filesystem::remove_all(telemetry->settings().directory);
  }

  /// One period in real time, as the daemon's cycle thread runs it.
  bool step() {
    sleep_until_ns(release);
    const bool more = cycle->run(release, monotonic_ns());
    release = cycle->next_release(release, monotonic_ns(), kPeriodNs);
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
    for (int i = 0; i < 30; ++i) rig.step();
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

TEST(ControlCycle, AnOverrunIsCountedAndRepeatedQpFailuresAreAFault) {
  CycleRig rig;
  ASSERT_TRUE(rig.run_until(DaemonState::kDisabled, 100));
  rig.post(OperatorCommand::kEnable, 1);
  ASSERT_TRUE(rig.run_until(DaemonState::kHolding, 100));
  // One stalled cycle (120 ms of work in a 50 ms period): an overrun, the periods it covered
  // skipped, counted; one is no fault (daemon.safety.overrun_cycles in a row are).
  CycleRequest stall;
  stall.kind = CycleRequest::Kind::kInjectStall;
  stall.count = 120'000;
  ASSERT_TRUE(rig.cycle->post(stall));
  for (int i = 0; i < 3; ++i) rig.step();
#ifdef CABLECUE_SANITIZED
  EXPECT_GE(rig.cycle->statistics().overruns, 1u);
  EXPECT_GE(rig.cycle->statistics().missed_releases, 2u);
#else
  EXPECT_EQ(rig.cycle->statistics().overruns, 1u);
  EXPECT_EQ(rig.cycle->statistics().missed_releases, 2u);
  EXPECT_EQ(rig.cycle->statistics().consecutive_overruns, 0u);
#endif
  EXPECT_EQ(rig.cycle->supervisor().state(), DaemonState::kHolding);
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
  for (int i = 0; i < 60; ++i) rig.step();  // 3 s into the double lane change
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
#ifdef CABLECUE_SANITIZED
  // Sanitized cycles overrun their period: the ramp is sampled more coarsely than planned.
  EXPECT_LT(speed_at_brake, 0.5 * speed_at_fault) << "at the fault " << speed_at_fault << " m/s";
#else
  EXPECT_LT(speed_at_brake, 0.05) << "at the fault " << speed_at_fault << " m/s";
#endif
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
  for (int i = 0; i < 60; ++i) rig.step();
  ASSERT_EQ(rig.cycle->supervisor().state(), DaemonState::kRunning);

  // The cycle each node left operation enabled in, as the emulated drives report it.
  std::array<int, kCables> braked{};
  braked.fill(-1);
  int fault_cycle = -1;
  ASSERT_EQ(rig.sim->command("silent 3").rfind("ok", 0), 0u);
  for (int c = 0; c < 20; ++c) {
    rig.step();
    if (fault_cycle < 0 && rig.cycle->supervisor().state() == DaemonState::kFault) fault_cycle = c;
    const std::string status = rig.sim->command("status");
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
#ifdef CABLECUE_SANITIZED
  // Sanitized cycles overrun their 50 ms and skip releases, while the drive's watchdog runs on
  // the clock: the wait in cycles lasts longer, never shorter.
  constexpr int kMaxLag = kCables;
#else
  constexpr int kMaxLag = 2;
#endif
  for (int i = 0; i < kCables; ++i) {
    if (i == 2) continue;
    const int lag = braked[static_cast<std::size_t>(i)] - braked[2];
    EXPECT_TRUE(braked[static_cast<std::size_t>(i)] >= 0 && lag >= 0 && lag <= kMaxLag)
        << "node " << i + 1 << " braked in cycle " << braked[static_cast<std::size_t>(i)]
        << ", the silent node 3 in " << braked[2];
  }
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
