// Interior-point OCP-QP solver on the cable-robot QP (paper Table 2, a moving trajectory with a
// step in the specific-force reference) at N = 10 … 200: time per solve and per iteration, and
// a check that the time per iteration grows linearly in N.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <vector>

#include "cable_robot_qp.hpp"
#include "cablecue/qp/qp_solver.hpp"

namespace {

using namespace cablecue;

constexpr int kHorizons[] = {10, 20, 40, 60, 100, 200};

void BM_SolveCableRobotQp(benchmark::State& st) {
  bench::CableRobotQpOptions o;
  o.horizon = static_cast<int>(st.range(0));
  const bench::CableRobotQp cr = bench::make_cable_robot_qp(o);
  qp::OcpQpSolver solver(cr.qp.dims());
  qp::OcpQpSolution sol(cr.qp.dims());
  for (auto _ : st) {
    solver.solve(cr.qp, sol);
    benchmark::DoNotOptimize(sol.x.back().data());
    benchmark::ClobberMemory();
  }
  if (sol.status != qp::QpStatus::kSolved) st.SkipWithError(to_string(sol.status));
  st.counters["iterations"] = sol.iterations;
  st.counters["solve_time"] =
      benchmark::Counter(static_cast<double>(st.iterations()),
                         benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  st.counters["iter_time"] =
      benchmark::Counter(static_cast<double>(st.iterations()) * sol.iterations,
                         benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  st.counters["residual_max"] = std::max({sol.residuals.stationarity, sol.residuals.equality,
                                          sol.residuals.inequality, sol.residuals.complementarity});
}
BENCHMARK(BM_SolveCableRobotQp)
    ->Arg(10)
    ->Arg(20)
    ->Arg(40)
    ->Arg(60)
    ->Arg(100)
    ->Arg(200)
    ->Unit(benchmark::kMicrosecond);

double thread_seconds() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

// Minimum thread CPU time per iteration over repeated solves, per stage: constant when the
// solver is linear in N. Printed after the benchmarks; returns false when it is not linear.
bool check_linear_growth() {
  std::printf("\nLinear growth in N (thread CPU time, best of 7 batches):\n");
  std::printf("%6s %6s %12s %12s %14s\n", "N", "iters", "us/solve", "us/iter", "ns/iter/stage");
  std::vector<double> per_stage;
  for (int n : kHorizons) {
    bench::CableRobotQpOptions o;
    o.horizon = n;
    const bench::CableRobotQp cr = bench::make_cable_robot_qp(o);
    qp::OcpQpSolver solver(cr.qp.dims());
    qp::OcpQpSolution sol(cr.qp.dims());
    const int repeats = std::max(5, 4000 / n);
    double best = 1e300;
    for (int batch = 0; batch < 7; ++batch) {
      const double t0 = thread_seconds();
      for (int r = 0; r < repeats; ++r) solver.solve(cr.qp, sol);
      best = std::min(best, (thread_seconds() - t0) / repeats);
    }
    const double per_iter = best / sol.iterations;
    per_stage.push_back(per_iter / n);
    std::printf("%6d %6d %12.1f %12.2f %14.1f\n", n, sol.iterations, 1e6 * best, 1e6 * per_iter,
                1e9 * per_iter / n);
  }
  const auto [lo, hi] = std::minmax_element(per_stage.begin(), per_stage.end());
  const double ratio = *hi / *lo;
  const bool linear = ratio < 1.5;
  std::printf("time per iteration per stage: max/min = %.2f -> %s\n", ratio,
              linear ? "linear in N" : "NOT linear in N");
  return linear;
}

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return check_linear_growth() ? 0 : 1;
}
