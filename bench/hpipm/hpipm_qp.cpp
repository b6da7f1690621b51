// cablecue-hpipm-qp [--mode speed|speed_abs] [--repeat R] [--iter-max M] [--tol T] DIR…
//
// The HPIPM side of bench/hpipm/compare (docs/performance.md): reads the QP dumps of
// docs/interfaces.md section 7 (with the project's own reader, tools/qp_dump.hpp) and solves each
// with HPIPM's public d_ocp_qp API, in the mode's default settings (d_ocp_qp_ipm_arg_set_default)
// with the iteration cap raised to M (default 50, the project's cap); --tol T sets the four
// residual tolerances to T instead (to check the translation: both solvers at a tight T must
// find the same solution). Per QP it prints one CSV row
// in the format of `cablecue-qpbench --csv`:
//
//   solver,qp,N,status,iterations,solve_us,us_per_iter,residual,flops_per_iter,objective,u0
//
// solve_us is the minimum over R solves (default 30) of the thread CPU time of
// d_ocp_qp_ipm_solve alone (the QP is set up and the workspace created before the clock starts,
// as the project's solver has its workspace built at set-up); u0 is the first input, ';'-joined;
// flops_per_iter is left empty (HPIPM does not report one); objective is the dump's cost at
// HPIPM's solution (x_0 = x0), computed here with the same formula as cablecue-qpbench.
//
// Translation of the dump (exact): x0 is eliminated as the project's solver does: stage 0 gets
// nx = 0, b_0 ← A_0 x0 + b_0, r_0 ← r_0 + S_0 x0 (Q_0, q_0 and stage 0's state bounds only add a
// constant). Both cost conventions are ½[x;u]ᵀ[Q Sᵀ; S R][x;u] + qᵀx + rᵀu with S nu × nx
// (HPIPM writes it ½[u;x]ᵀ[R S; Sᵀ Q][u;x], the same number). A bound side at or beyond
// kInfiniteBound is masked out (d_ocp_qp_set_l?x_mask), a bound with both sides absent dropped.
//
// Built only when CMake is given CABLECUE_HPIPM_DIR (bench/hpipm/build-anchor's prefix).
#include <time.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <limits>
#include <string>
#include <vector>

#include <Eigen/Core>

extern "C" {
#include <hpipm_d_ocp_qp.h>
#include <hpipm_d_ocp_qp_dim.h>
#include <hpipm_d_ocp_qp_ipm.h>
#include <hpipm_d_ocp_qp_sol.h>
}

#include "qp_dump.hpp"

namespace {

namespace fs = std::filesystem;
using cablecue::qp::kInfiniteBound;

double thread_us() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return 1e6 * static_cast<double>(ts.tv_sec) + 1e-3 * static_cast<double>(ts.tv_nsec);
}

const char* status_name(int s) {
  switch (s) {
    case SUCCESS:
      return "solved";
    case MAX_ITER:
      return "max_iter";
    case MIN_STEP:
      return "min_step";
    case NAN_SOL:
      return "nan_sol";
    case INCONS_EQ:
      return "incons_eq";
    default:
      return "unknown";
  }
}

// One side of bounds as HPIPM wants them: kept indices, values (0 where masked) and masks.
struct Bounds {
  std::vector<int> idx;
  std::vector<double> lb, ub, lb_mask, ub_mask;
};

Bounds keep_finite(const Eigen::VectorXi& idx, const Eigen::VectorXd& lb,
                   const Eigen::VectorXd& ub) {
  Bounds b;
  for (Eigen::Index i = 0; i < idx.size(); ++i) {
    const bool has_lb = lb(i) > -kInfiniteBound, has_ub = ub(i) < kInfiniteBound;
    if (!has_lb && !has_ub) continue;
    b.idx.push_back(idx(i));
    b.lb.push_back(has_lb ? lb(i) : 0.0);
    b.ub.push_back(has_ub ? ub(i) : 0.0);
    b.lb_mask.push_back(has_lb ? 1.0 : 0.0);
    b.ub_mask.push_back(has_ub ? 1.0 : 0.0);
  }
  return b;
}

struct Hpipm {
  // Dimensions, arrays of N + 1.
  std::vector<int> nx, nu, nbx, nbu, ng, ns;
  std::vector<char> dim_mem, qp_mem, sol_mem, arg_mem, ws_mem;
  d_ocp_qp_dim dim{};
  d_ocp_qp qp{};
  d_ocp_qp_sol sol{};
  d_ocp_qp_ipm_arg arg{};
  d_ocp_qp_ipm_ws ws{};
};

void usage() {
  std::cerr << "usage: cablecue-hpipm-qp [--mode speed|speed_abs] [--repeat R] [--iter-max M] "
               "[--tol T] [--no-header] DIR…\n";
}

}  // namespace

int main(int argc, char** argv) {
  std::string mode_name = "speed";
  int repeat = 30, iter_max = 50;
  double tol = 0.0;
  bool header = true;
  std::vector<std::string> dirs;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&](const char* what) -> std::string {
      if (i + 1 >= argc) {
        std::cerr << "cablecue-hpipm-qp: " << what << " needs a value\n";
        std::exit(2);
      }
      return argv[++i];
    };
    if (a == "--mode") {
      mode_name = value("--mode");
    } else if (a == "--repeat") {
      repeat = std::atoi(value("--repeat").c_str());
    } else if (a == "--iter-max") {
      iter_max = std::atoi(value("--iter-max").c_str());
    } else if (a == "--tol") {
      tol = std::atof(value("--tol").c_str());
    } else if (a == "--no-header") {
      header = false;
    } else if (a == "-h" || a == "--help") {
      usage();
      return 0;
    } else if (!a.empty() && a[0] == '-') {
      usage();
      return 2;
    } else {
      dirs.push_back(a);
    }
  }
  hpipm_mode mode;
  if (mode_name == "speed") {
    mode = SPEED;
  } else if (mode_name == "speed_abs") {
    mode = SPEED_ABS;
  } else {
    std::cerr << "cablecue-hpipm-qp: --mode must be speed or speed_abs\n";
    return 2;
  }
  if (dirs.empty() || repeat < 1 || iter_max < 1) {
    usage();
    return 2;
  }

  std::vector<fs::path> files;
  if (std::string error; !cablecue::tools::list_qp_dumps(dirs, files, error)) {
    std::cerr << "cablecue-hpipm-qp: " << error << "\n";
    return 2;
  }
  if (files.empty()) {
    std::cerr << "cablecue-hpipm-qp: no *.json QP dumps in the given directories\n";
    return 2;
  }

  const std::string solver_name = "hpipm_" + mode_name;
  if (header)
    std::printf(
        "solver,qp,N,status,iterations,solve_us,us_per_iter,residual,flops_per_iter,objective,"
        "u0\n");
  bool read_errors = false;
  for (const fs::path& f : files) {
    std::string error;
    const auto dump = cablecue::tools::read_qp_dump(f, error);
    if (!dump) {
      std::cerr << "cablecue-hpipm-qp: " << error << '\n';
      read_errors = true;
      continue;
    }
    const auto& d = dump->dims();
    const int n = d.horizon;
    const auto& st = dump->stages;

    // Stage data after eliminating x0, and the bounds with absent sides masked.
    Eigen::VectorXd b0 = st[0].A * dump->x0 + st[0].b;
    Eigen::VectorXd r0 = st[0].r + st[0].S * dump->x0;
    std::vector<Bounds> bx(n + 1), bu(n + 1);
    for (int k = 0; k <= n; ++k) {
      if (k > 0) bx[k] = keep_finite(st[k].idxbx, st[k].lbx, st[k].ubx);
      if (k < n) bu[k] = keep_finite(st[k].idxbu, st[k].lbu, st[k].ubu);
    }

    Hpipm h;
    for (int k = 0; k <= n; ++k) {
      h.nx.push_back(k == 0 ? 0 : d.nx[k]);
      h.nu.push_back(d.nu[k]);
      h.nbx.push_back(static_cast<int>(bx[k].idx.size()));
      h.nbu.push_back(static_cast<int>(bu[k].idx.size()));
      h.ng.push_back(0);
      h.ns.push_back(0);
    }
    h.dim_mem.resize(d_ocp_qp_dim_memsize(n));
    d_ocp_qp_dim_create(n, &h.dim, h.dim_mem.data());
    d_ocp_qp_dim_set_all(h.nx.data(), h.nu.data(), h.nbx.data(), h.nbu.data(), h.ng.data(),
                         h.ns.data(), &h.dim);
    h.qp_mem.resize(d_ocp_qp_memsize(&h.dim));
    d_ocp_qp_create(&h.dim, &h.qp, h.qp_mem.data());
    d_ocp_qp_set_all_zero(&h.qp);
    for (int k = 0; k <= n; ++k) {
      // Eigen matrices are column-major, as d_ocp_qp_set_* expect. Copies: the API takes
      // non-const pointers.
      Eigen::MatrixXd Q = st[k].Q, S = st[k].S, R = st[k].R, A = st[k].A, B = st[k].B;
      Eigen::VectorXd q = st[k].q, r = st[k].r, b = st[k].b;
      if (k < n) {
        if (k > 0) d_ocp_qp_set_A(k, A.data(), &h.qp);
        d_ocp_qp_set_B(k, B.data(), &h.qp);
        d_ocp_qp_set_b(k, k == 0 ? b0.data() : b.data(), &h.qp);
        if (k > 0) d_ocp_qp_set_S(k, S.data(), &h.qp);
        d_ocp_qp_set_R(k, R.data(), &h.qp);
        d_ocp_qp_set_r(k, k == 0 ? r0.data() : r.data(), &h.qp);
        if (h.nbu[k] > 0) {
          d_ocp_qp_set_idxbu(k, bu[k].idx.data(), &h.qp);
          d_ocp_qp_set_lbu(k, bu[k].lb.data(), &h.qp);
          d_ocp_qp_set_ubu(k, bu[k].ub.data(), &h.qp);
          d_ocp_qp_set_lbu_mask(k, bu[k].lb_mask.data(), &h.qp);
          d_ocp_qp_set_ubu_mask(k, bu[k].ub_mask.data(), &h.qp);
        }
      }
      if (k > 0) {
        d_ocp_qp_set_Q(k, Q.data(), &h.qp);
        d_ocp_qp_set_q(k, q.data(), &h.qp);
        if (h.nbx[k] > 0) {
          d_ocp_qp_set_idxbx(k, bx[k].idx.data(), &h.qp);
          d_ocp_qp_set_lbx(k, bx[k].lb.data(), &h.qp);
          d_ocp_qp_set_ubx(k, bx[k].ub.data(), &h.qp);
          d_ocp_qp_set_lbx_mask(k, bx[k].lb_mask.data(), &h.qp);
          d_ocp_qp_set_ubx_mask(k, bx[k].ub_mask.data(), &h.qp);
        }
      }
    }
    h.sol_mem.resize(d_ocp_qp_sol_memsize(&h.dim));
    d_ocp_qp_sol_create(&h.dim, &h.sol, h.sol_mem.data());
    h.arg_mem.resize(std::max<hpipm_size_t>(1, d_ocp_qp_ipm_arg_memsize(&h.dim)));
    d_ocp_qp_ipm_arg_create(&h.dim, &h.arg, h.arg_mem.data());
    d_ocp_qp_ipm_arg_set_default(mode, &h.arg);
    d_ocp_qp_ipm_arg_set_iter_max(&iter_max, &h.arg);
    if (tol > 0.0) {
      d_ocp_qp_ipm_arg_set_tol_stat(&tol, &h.arg);
      d_ocp_qp_ipm_arg_set_tol_eq(&tol, &h.arg);
      d_ocp_qp_ipm_arg_set_tol_ineq(&tol, &h.arg);
      d_ocp_qp_ipm_arg_set_tol_comp(&tol, &h.arg);
    }
    h.ws_mem.resize(d_ocp_qp_ipm_ws_memsize(&h.dim, &h.arg));
    d_ocp_qp_ipm_ws_create(&h.dim, &h.arg, &h.ws, h.ws_mem.data());

    double best = std::numeric_limits<double>::infinity();
    for (int rep = 0; rep < repeat; ++rep) {
      const double t0 = thread_us();
      d_ocp_qp_ipm_solve(&h.qp, &h.sol, &h.arg, &h.ws);
      best = std::min(best, thread_us() - t0);
    }
    int status = 0, iters = 0;
    double res_stat = 0, res_eq = 0, res_ineq = 0, res_comp = 0;
    d_ocp_qp_ipm_get_status(&h.ws, &status);
    d_ocp_qp_ipm_get_iter(&h.ws, &iters);
    d_ocp_qp_ipm_get_max_res_stat(&h.ws, &res_stat);
    d_ocp_qp_ipm_get_max_res_eq(&h.ws, &res_eq);
    d_ocp_qp_ipm_get_max_res_ineq(&h.ws, &res_ineq);
    d_ocp_qp_ipm_get_max_res_comp(&h.ws, &res_comp);
    // The dump's objective at HPIPM's solution, in the dump's variables (x_0 = x0).
    double objective = 0.0;
    std::vector<double> u0;
    for (int k = 0; k <= n; ++k) {
      const auto ks = static_cast<std::size_t>(k);
      Eigen::VectorXd x = dump->x0;
      if (k > 0) {
        x.resize(d.nx[ks]);
        d_ocp_qp_sol_get_x(k, &h.sol, x.data());
      }
      objective += 0.5 * x.dot(st[ks].Q * x) + st[ks].q.dot(x);
      if (k < n) {
        Eigen::VectorXd u(d.nu[ks]);
        d_ocp_qp_sol_get_u(k, &h.sol, u.data());
        objective += 0.5 * u.dot(st[ks].R * u) + u.dot(st[ks].S * x) + st[ks].r.dot(u);
        if (k == 0) u0.assign(u.data(), u.data() + u.size());
      }
    }
    std::printf("%s,%s,%d,%s,%d,%.3f,%.4f,%.3e,,%.17g,", solver_name.c_str(), f.filename().c_str(),
                n, status_name(status), iters, best, iters > 0 ? best / iters : 0.0,
                std::max({res_stat, res_eq, res_ineq, res_comp}), objective);
    for (std::size_t i = 0; i < u0.size(); ++i) std::printf(i ? ";%.17g" : "%.17g", u0[i]);
    std::printf("\n");
  }
  return read_errors ? 1 : 0;
}
