// cablecue-qpbench [--json | --csv [--no-header]] [--repeat K] [--stat median|min] DIR…
// (docs/interfaces.md): solves every dumped QP (*.json) in the directories with the project's
// solver, K times each, and reports per QP and in total: iterations, solve time (median or minimum
// over the repeats, thread CPU time) and time per iteration. --csv prints one row per QP,
//   solver,qp,N,status,iterations,solve_us,us_per_iter,residual,flops_per_iter,objective,u0
// (objective: the QP's cost at the solution; u0: the first input, ';'-joined), the format
// bench/hpipm's HPIPM driver prints too.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "cablecue/platform/clock.hpp"
#include "cablecue/qp/qp_solver.hpp"
#include "qp_dump.hpp"

namespace {

using namespace cablecue;
namespace fs = std::filesystem;

double thread_us() {
  return 1e-3 * static_cast<double>(platform::thread_cpu_ns());
}

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const std::size_t m = v.size() / 2;
  return v.size() % 2 ? v[m] : 0.5 * (v[m - 1] + v[m]);
}

struct QpResult {
  std::string file;
  int horizon = 0;
  qp::QpStatus status = qp::QpStatus::kInvalidInput;
  int iterations = 0;
  double solve_us = 0.0;   // median over the repeats
  double residual = 0.0;   // largest final residual
  double flops = 0.0;      // OcpQpSolver::flops_per_iteration
  double objective = 0.0;  // Σ ½[x;u]ᵀ[Q Sᵀ; S R][x;u] + qᵀx + rᵀu at the solution
  Eigen::VectorXd u0;
};

double objective(const qp::OcpQp& qp, const qp::OcpQpSolution& sol) {
  double j = 0.0;
  for (int k = 0; k <= qp.horizon(); ++k) {
    const auto ks = static_cast<std::size_t>(k);
    const qp::OcpQpStage& s = qp.stages[ks];
    const Eigen::VectorXd& x = sol.x[ks];
    j += 0.5 * x.dot(s.Q * x) + s.q.dot(x);
    if (k < qp.horizon()) {
      const Eigen::VectorXd& u = sol.u[ks];
      j += 0.5 * u.dot(s.R * u) + u.dot(s.S * x) + s.r.dot(u);
    }
  }
  return j;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Times the OCP-QP solver on QP dumps (docs/interfaces.md)", "cablecue-qpbench"};
  bool as_json = false, as_csv = false, no_header = false;
  int repeat = 20;
  std::string stat = "median";
  double tol = 0.0;
  std::vector<std::string> dirs;
  auto* json_flag = app.add_flag("--json", as_json, "print the summary as JSON");
  app.add_flag("--csv", as_csv,
               "print one CSV row per QP (solver,qp,N,status,iterations,solve_us,"
               "us_per_iter,residual,flops_per_iter,objective,u0)")
      ->excludes(json_flag);
  app.add_flag("--no-header", no_header, "with --csv: no header row");
  app.add_option("--stat", stat, "statistic over the repeats: median (default) or min")
      ->check(CLI::IsMember({"median", "min"}));
  app.add_option("--tol", tol,
                 "all four residual tolerances (default: the solver's, 1e-6); a tight one checks "
                 "that two solvers find the same solution")
      ->check(CLI::PositiveNumber);
  app.add_option("--repeat", repeat, "solves per QP (median taken)")->check(CLI::Range(1, 1000000));
  app.add_option("dirs", dirs, "directories with QP dumps (*.json)")->required();
  CLI11_PARSE(app, argc, argv);

  std::vector<fs::path> files;
  bool read_errors = false;
  if (std::string error; !cablecue::tools::list_qp_dumps(dirs, files, error)) {
    std::cerr << "cablecue-qpbench: " << error << "\n";
    return 2;
  }

  std::vector<QpResult> results;
  int failed = 0;
  for (const fs::path& f : files) {
    std::string error;
    const std::optional<qp::OcpQp> qp = tools::read_qp_dump(f, error);
    if (!qp) {
      std::cerr << "cablecue-qpbench: " << error << '\n';
      read_errors = true;
      ++failed;
      continue;
    }
    qp::QpSettings settings;
    if (tol > 0.0)
      settings.tol_stationarity = settings.tol_equality = settings.tol_inequality =
          settings.tol_complementarity = tol;
    qp::OcpQpSolver solver(qp->dims(), settings);
    qp::OcpQpSolution sol(qp->dims());
    std::vector<double> times;
    for (int r = 0; r < repeat; ++r) {
      const double t0 = thread_us();
      solver.solve(*qp, sol);
      times.push_back(thread_us() - t0);
    }
    QpResult res{f.string(),
                 qp->horizon(),
                 sol.status,
                 sol.iterations,
                 stat == "min" ? *std::min_element(times.begin(), times.end()) : median(times),
                 std::max({sol.residuals.stationarity, sol.residuals.equality,
                           sol.residuals.inequality, sol.residuals.complementarity}),
                 solver.flops_per_iteration(),
                 objective(*qp, sol),
                 sol.u.empty() ? Eigen::VectorXd() : sol.u[0]};
    if (res.status != qp::QpStatus::kSolved) ++failed;
    results.push_back(res);
  }
  if (files.empty()) {
    std::cerr << "cablecue-qpbench: no *.json QP dumps in the given directories\n";
    return 2;
  }

  std::vector<double> solve_us, per_iter_us;
  double it_sum = 0.0, solve_max = 0.0;
  int it_max = 0;
  for (const QpResult& r : results) {
    solve_us.push_back(r.solve_us);
    if (r.iterations > 0) per_iter_us.push_back(r.solve_us / r.iterations);
    it_sum += r.iterations;
    it_max = std::max(it_max, r.iterations);
    solve_max = std::max(solve_max, r.solve_us);
  }
  const double it_mean = results.empty() ? 0.0 : it_sum / static_cast<double>(results.size());

  if (as_csv) {
    if (!no_header)
      std::printf(
          "solver,qp,N,status,iterations,solve_us,us_per_iter,residual,flops_per_iter,objective,"
          "u0\n");
    for (const QpResult& r : results) {
      std::printf("cablecue,%s,%d,%s,%d,%.3f,%.4f,%.3e,%.0f,%.17g,",
                  fs::path(r.file).filename().string().c_str(), r.horizon, to_string(r.status),
                  r.iterations, r.solve_us, r.iterations > 0 ? r.solve_us / r.iterations : 0.0,
                  r.residual, r.flops, r.objective);
      for (Eigen::Index i = 0; i < r.u0.size(); ++i) std::printf(i ? ";%.17g" : "%.17g", r.u0(i));
      std::printf("\n");
    }
  } else if (as_json) {
    nlohmann::json out;
    out["qps"] = static_cast<int>(files.size());
    out["failed"] = failed;
    out["repeat"] = repeat;
    out["stat"] = stat;
    if (!results.empty()) out["flops_per_iteration"] = results.front().flops;
    out["iterations"] = {{"mean", it_mean}, {"max", it_max}};
    out["solve_us"] = {{"median", median(solve_us)}, {"max", solve_max}};
    out["per_iteration_us"] = {{"median", median(per_iter_us)}};
    nlohmann::json per = nlohmann::json::array();
    for (const QpResult& r : results)
      per.push_back({{"file", r.file},
                     {"N", r.horizon},
                     {"status", to_string(r.status)},
                     {"iterations", r.iterations},
                     {"solve_us", r.solve_us},
                     {"residual", r.residual}});
    out["per_qp"] = std::move(per);
    std::cout << out.dump(2) << '\n';
  } else {
    std::printf("%-40s %5s %-18s %6s %12s %12s %10s\n", "qp", "N", "status", "iters", "solve_us",
                "us/iter", "residual");
    for (const QpResult& r : results)
      std::printf("%-40s %5d %-18s %6d %12.1f %12.2f %10.2e\n",
                  fs::path(r.file).filename().string().c_str(), r.horizon, to_string(r.status),
                  r.iterations, r.solve_us, r.iterations > 0 ? r.solve_us / r.iterations : 0.0,
                  r.residual);
    std::printf(
        "total: %zu QPs, %d failed; iterations mean %.2f max %d; solve_us median %.1f max "
        "%.1f; per_iteration_us median %.2f (%s of %d repeats, thread CPU time)\n",
        files.size(), failed, it_mean, it_max, median(solve_us), solve_max, median(per_iter_us),
        stat.c_str(), repeat);
  }
  return read_errors ? 1 : 0;
}
