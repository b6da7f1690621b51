// One state-estimator update (docs/controller.md; target well under 100 µs), replaying drives-plant
// readings of a moving platform (tests/support/estimator_harness) recorded once before timing.
#include <benchmark/benchmark.h>

#include <vector>

#include "cablecue/estimator/state_estimator.hpp"
#include "estimator_harness.hpp"

namespace {

using namespace cablecue;

constexpr int kCycles = 100;

struct Recording {
  MachineParameters machine = default_machine();
  State start = neutral_state();
  WinchMeasurements at_start;  ///< the calibration readings
  std::vector<estimator::EstimatorMeasurements> cycles;
};

/// kCycles of the harness's closed-loop motion (noise, bias and quantisation of PlantSettings{}).
const Recording& recording() {
  static const Recording r = [] {
    Recording rec;
    harness::PlantRun run;
    rec.machine = run.machine;
    const std::vector<harness::PlantSample> samples = run.record(kCycles);
    rec.start = samples.front().truth;
    rec.at_start = samples.front().measured;
    for (const harness::PlantSample& s : samples)
      rec.cycles.push_back(harness::estimator_input(s.measured));
    return rec;
  }();
  return r;
}

void run_updates(benchmark::State& st, estimator::EstimatorSettings settings, bool with_imu) {
  const Recording& rec = recording();
  estimator::StateEstimator estimator{rec.machine, settings};
  std::vector<estimator::EstimatorMeasurements> cycles = rec.cycles;
  for (estimator::EstimatorMeasurements& m : cycles) {
    m.imu.valid = with_imu;
    m.imu.specific_force << 0.0, 0.0, -9.81;
  }
  std::size_t k = 0;
  std::size_t faults = 0;
  for (auto _ : st) {
    if (k == 0) {
      st.PauseTiming();
      estimator.calibrate(rec.start, rec.at_start, harness::alternating_signs());
      k = 1;
      st.ResumeTiming();
    }
    const estimator::StateEstimate& e = estimator.update(cycles[k]);
    benchmark::DoNotOptimize(e.x.data());
    if (e.status != estimator::EstimatorStatus::kOk) ++faults;
    k = (k + 1) % cycles.size();
  }
  st.counters["fault_cycles"] = static_cast<double>(faults);
  st.counters["fk_iterations"] = estimator.estimate().iterations;
}

void BM_EstimatorUpdateEkf(benchmark::State& st) {
  run_updates(st, estimator::EstimatorSettings{}, false);
}
BENCHMARK(BM_EstimatorUpdateEkf)->Unit(benchmark::kMicrosecond);

void BM_EstimatorUpdateEkfWithImu(benchmark::State& st) {
  estimator::EstimatorSettings s;
  s.enable_imu = true;
  s.innovation_gate = 1e12;  // the synthetic IMU here reads "at rest": keep the filter going
  run_updates(st, s, true);
}
BENCHMARK(BM_EstimatorUpdateEkfWithImu)->Unit(benchmark::kMicrosecond);

void BM_EstimatorUpdateKinematic(benchmark::State& st) {
  estimator::EstimatorSettings s;
  s.filter = estimator::EstimatorFilter::kKinematic;
  run_updates(st, s, false);
}
BENCHMARK(BM_EstimatorUpdateKinematic)->Unit(benchmark::kMicrosecond);

/// The fault path: an encoder jump every cycle (residual, naming, second 7-cable solve).
void BM_EstimatorUpdateWithEncoderFault(benchmark::State& st) {
  const Recording& rec = recording();
  estimator::StateEstimator estimator{rec.machine, estimator::EstimatorSettings{}};
  estimator.calibrate(rec.start, rec.at_start, harness::alternating_signs());
  // Up to the cycle before the last; the last one, with the jump, is the timed update.
  for (std::size_t k = 1; k + 1 < rec.cycles.size(); ++k) estimator.update(rec.cycles[k]);
  const estimator::StateEstimator warm = estimator;
  estimator::EstimatorMeasurements faulty = rec.cycles.back();
  faulty.winches.motor_angle(2) += 6000.0 * motor_angle_per_count(rec.machine.winch);  // ≈ 3 mm
  int isolated = 0;
  for (auto _ : st) {
    st.PauseTiming();
    estimator = warm;
    st.ResumeTiming();
    const estimator::StateEstimate& e = estimator.update(faulty);
    benchmark::DoNotOptimize(e.x.data());
    isolated = e.isolated_cable;
  }
  st.counters["isolated_cable"] = isolated;
}
BENCHMARK(BM_EstimatorUpdateWithEncoderFault)->Unit(benchmark::kMicrosecond);

void BM_ForwardKinematicsWarm(benchmark::State& st) {
  const RobotModel model{default_machine()};
  State truth = neutral_state(Vector3{0.3, -0.2, 2.8});
  const Input lengths = cable_lengths(model, truth);
  estimator::StateIncrement off = estimator::StateIncrement::Zero();
  off.head<6>() << 0.003, -0.004, 0.002, 0.004, -0.002, 0.003;
  const State start = estimator::retract(truth, off);
  for (auto _ : st) {
    State x = start;
    benchmark::DoNotOptimize(
        estimator::solve_forward_kinematics(model, lengths, kAllCables, 8, 1e-9, 1e-9, x));
    benchmark::DoNotOptimize(x.data());
  }
}
BENCHMARK(BM_ForwardKinematicsWarm)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
