// One state-estimator update (DESIGN §5; target well under 100 µs), replaying drives-plant
// readings of a moving platform recorded once before timing.
#include <benchmark/benchmark.h>

#include <cmath>
#include <numbers>
#include <vector>

#include "cablecue/core/drives_plant.hpp"
#include "cablecue/core/force_distribution.hpp"
#include "cablecue/core/state_estimator.hpp"

namespace {

using namespace cablecue;

constexpr double kStep = 0.05;
constexpr int kCycles = 100;

Input winding_signs() {
  Input s;
  s << 1, -1, 1, -1, 1, -1, 1, -1;
  return s;
}

struct Recording {
  MachineParameters machine = default_machine();
  State start = neutral_state();
  std::vector<EstimatorMeasurements> cycles;
};

/// Heave, roll and sway wrenches of 0.5–0.7 Hz on top of the static distribution at the current
/// pose, through the winch feed-forward (noise, bias and quantisation of PlantSettings{}).
const Recording& recording() {
  static const Recording r = [] {
    Recording rec;
    const RobotModel model{rec.machine};
    DrivesPlant plant{rec.machine, PlantSettings{},
                      calibration_at_pose(model, rec.start, Input::Zero(), winding_signs())};
    Input forces = Input::Constant(5000.0);
    const auto record = [&] {
      EstimatorMeasurements m;
      m.position_counts = plant.measurements().position_counts;
      m.velocity_counts_per_s = plant.measurements().velocity_counts_per_s;
      m.cable_force = plant.measurements().cable_force;
      rec.cycles.push_back(m);
    };
    record();
    for (int k = 0; k < kCycles; ++k) {
      const double t = k * kStep;
      const State x = plant.platform_state();
      Vector6 wrench = static_wrench(model, x);
      wrench(1) += 0.1 * model.mass * 9.81 * std::sin(1.4 * std::numbers::pi * t);
      wrench(2) += 0.2 * model.mass * 9.81 * std::sin(std::numbers::pi * t);
      wrench(3) += 400.0 * std::sin(1.2 * std::numbers::pi * t);
      // Position feedback keeps the platform near the neutral pose.
      wrench.head<3>() -= model.mass * (4.0 * (x.head<3>() - rec.start.head<3>()) +
                                        2.0 * x.segment<3>(idx::kVelocity));
      const ForceDistribution fd = distribute_forces(structure_matrix(model, x), wrench,
                                                     Input::Constant(5000.0), 1000.0, 9000.0);
      if (fd.status == ForceDistributionStatus::kFeasible) forces = fd.forces;
      const Input speeds = -structure_matrix(model, x).transpose() * x.tail<6>();
      plant.step(plant.winch().torque_setpoints(forces, speeds), kStep);
      record();
    }
    return rec;
  }();
  return r;
}

void run_updates(benchmark::State& st, EstimatorSettings settings, bool with_imu) {
  const Recording& rec = recording();
  StateEstimator estimator{rec.machine, settings};
  std::vector<EstimatorMeasurements> cycles = rec.cycles;
  for (EstimatorMeasurements& m : cycles) {
    m.imu_valid = with_imu;
    m.imu_specific_force << 0.0, 0.0, -9.81;
  }
  std::size_t k = 0;
  std::size_t faults = 0;
  for (auto _ : st) {
    if (k == 0) {
      st.PauseTiming();
      estimator.calibrate(rec.start, cycles[0], winding_signs());
      k = 1;
      st.ResumeTiming();
    }
    const StateEstimate& e = estimator.update(cycles[k]);
    benchmark::DoNotOptimize(e.x.data());
    if (e.status != EstimatorStatus::kOk) ++faults;
    k = (k + 1) % cycles.size();
  }
  st.counters["fault_cycles"] = static_cast<double>(faults);
  st.counters["fk_iterations"] = estimator.estimate().iterations;
}

void BM_EstimatorUpdateEkf(benchmark::State& st) {
  run_updates(st, EstimatorSettings{}, false);
}
BENCHMARK(BM_EstimatorUpdateEkf)->Unit(benchmark::kMicrosecond);

void BM_EstimatorUpdateEkfWithImu(benchmark::State& st) {
  EstimatorSettings s;
  s.enable_imu = true;
  s.innovation_gate = 1e12;  // the synthetic IMU here reads "at rest": keep the filter going
  run_updates(st, s, true);
}
BENCHMARK(BM_EstimatorUpdateEkfWithImu)->Unit(benchmark::kMicrosecond);

void BM_EstimatorUpdateKinematic(benchmark::State& st) {
  EstimatorSettings s;
  s.filter = EstimatorFilter::kKinematic;
  run_updates(st, s, false);
}
BENCHMARK(BM_EstimatorUpdateKinematic)->Unit(benchmark::kMicrosecond);

/// The fault path: an encoder jump every cycle (residual, naming, second 7-cable solve).
void BM_EstimatorUpdateWithEncoderFault(benchmark::State& st) {
  const Recording& rec = recording();
  StateEstimator estimator{rec.machine, EstimatorSettings{}};
  estimator.calibrate(rec.start, rec.cycles[0], winding_signs());
  for (std::size_t k = 1; k < rec.cycles.size(); ++k) estimator.update(rec.cycles[k]);
  const StateEstimator warm = estimator;
  EstimatorMeasurements faulty = rec.cycles.back();
  faulty.position_counts(2) += 6000.0;  // ≈ 3 mm of cable
  int isolated = 0;
  for (auto _ : st) {
    st.PauseTiming();
    estimator = warm;
    st.ResumeTiming();
    const StateEstimate& e = estimator.update(faulty);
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
  StateIncrement off = StateIncrement::Zero();
  off.head<6>() << 0.003, -0.004, 0.002, 0.004, -0.002, 0.003;
  const State start = retract(truth, off);
  for (auto _ : st) {
    State x = start;
    benchmark::DoNotOptimize(
        solve_forward_kinematics(model, lengths, kAllCables, 8, 1e-9, 1e-9, x));
    benchmark::DoNotOptimize(x.data());
  }
}
BENCHMARK(BM_ForwardKinematicsWarm)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
