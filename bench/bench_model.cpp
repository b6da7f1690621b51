// RK4 step with exact sensitivities: the per-stage cost of the RTI preparation phase.
#include <benchmark/benchmark.h>

#include "cablecue/model/force_distribution.hpp"
#include "cablecue/model/quaternion.hpp"
#include "cablecue/model/rk4.hpp"

namespace {

using namespace cablecue;

void BM_Rk4StepWithSensitivities(benchmark::State& st) {
  const RobotModel model{default_machine()};
  State x = neutral_state();
  x.segment<4>(3) = quaternion_from_euler(0.1, -0.05, 0.02);
  x.segment<3>(7) << 0.5, -0.3, 0.2;
  x.segment<3>(10) << 0.1, 0.2, -0.1;
  const Input u = Input::Constant(5000.0);
  State xn;
  StateMatrix a;
  InputMatrix b;
  for (auto _ : st) {
    rk4_step(model, x, u, 0.05, xn, a, b);
    benchmark::DoNotOptimize(xn);
    benchmark::DoNotOptimize(a);
    benchmark::DoNotOptimize(b);
    benchmark::ClobberMemory();
  }
}
BENCHMARK(BM_Rk4StepWithSensitivities);

void BM_Rk4Step(benchmark::State& st) {
  const RobotModel model{default_machine()};
  const State x = neutral_state();
  const Input u = Input::Constant(5000.0);
  for (auto _ : st) benchmark::DoNotOptimize(rk4_step(model, x, u, 0.05));
}
BENCHMARK(BM_Rk4Step);

void BM_ForceDistribution(benchmark::State& st) {
  const RobotModel model{default_machine()};
  const State x = neutral_state();
  const StructureMatrix w = structure_matrix(model, x);
  for (auto _ : st)
    benchmark::DoNotOptimize(
        distribute_forces(w, static_wrench(model, x), Input::Constant(5000.0), 1000.0, 9000.0));
}
BENCHMARK(BM_ForceDistribution);

}  // namespace

BENCHMARK_MAIN();
