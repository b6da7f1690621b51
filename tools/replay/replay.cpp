#include "replay.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <memory>
#include <vector>

#include "cablecue/config/controller_section.hpp"
#include "cablecue/config/yaml_reader.hpp"
#include "cablecue/control/rti_controller.hpp"
#include "cablecue/control/tracking_error.hpp"
#include "cablecue/control/vestibular_model.hpp"
#include "cablecue/control/washout.hpp"
#include "cablecue/model/force_distribution.hpp"
#include "cablecue/model/quaternion.hpp"
#include "cablecue/model/winch.hpp"
#include "cablecue/plant/drives_plant.hpp"
#include "cablecue/plant/rigid_body_plant.hpp"
#include "cablecue/platform/clock.hpp"
#include "qp_dump.hpp"

namespace cablecue::tools {

namespace {

constexpr double kPi = 3.14159265358979323846;

double thread_cpu_ms() {
  return 1e-6 * static_cast<double>(platform::thread_cpu_ns());
}

nlohmann::json stats(std::vector<double> v) {
  if (v.empty()) return {{"mean", 0.0}, {"p99", 0.0}, {"max", 0.0}};
  double sum = 0.0;
  for (double x : v) sum += x;
  std::sort(v.begin(), v.end());
  const auto i99 = static_cast<std::size_t>(std::ceil(0.99 * static_cast<double>(v.size()))) - 1;
  return {{"mean", sum / static_cast<double>(v.size())}, {"p99", v[i99]}, {"max", v.back()}};
}

nlohmann::json rms_json(const control::TrackingErrors& t) {
  return {{"e_f", t.e_f}, {"e_omega", t.e_omega}, {"e_y", t.e_y}};
}

/// `rms`: eq. (10) on y, and the same measure on the perceived outputs as pe_f, pe_omega, pe_y.
nlohmann::json rms_json(const control::TrackingErrors& t, const control::TrackingErrors& p) {
  nlohmann::json j = rms_json(t);
  j["pe_f"] = p.e_f;
  j["pe_omega"] = p.e_omega;
  j["pe_y"] = p.e_y;
  return j;
}

/// Everything measured in one run, per step.
struct RunRecord {
  std::vector<double> preparation_ms, feedback_ms;
  std::vector<int> iterations;
  int solved = 0, max_iter = 0, failed = 0;
  double force_min = 1e300, force_max = -1e300;
  int violations_force = 0, violations_workspace = 0, violations_velocity = 0;
  control::TrackingErrorAccumulator tracking;  ///< y against the reference
  control::TrackingErrorAccumulator still;  ///< a platform that never moves, against the reference
  /// The perceived y against the perceived reference: each through its own state of one
  /// vestibular model, both starting at rest.
  control::TrackingErrorAccumulator perceived;
};

}  // namespace

namespace {

/// feedback_ms = overhead + per_iteration · iterations, least squares over the steps.
nlohmann::json iteration_timing(const std::vector<double>& feedback_ms,
                                const std::vector<int>& iterations) {
  double n = 0, sx = 0, sy = 0, sxx = 0, sxy = 0;
  for (std::size_t k = 0; k < feedback_ms.size() && k < iterations.size(); ++k) {
    const double it = iterations[k];
    n += 1;
    sx += it;
    sy += feedback_ms[k];
    sxx += it * it;
    sxy += it * feedback_ms[k];
  }
  double slope = 0.0, overhead = n > 0 ? sy / n : 0.0;
  const double det = n * sxx - sx * sx;
  if (n > 1 && det > 1e-12 * std::max(1.0, n * sxx)) {
    slope = (n * sxy - sx * sy) / det;
    overhead = (sy - slope * sx) / n;
  }
  overhead = std::max(0.0, overhead);
  double worst = 0.0;
  for (std::size_t k = 0; k < feedback_ms.size() && k < iterations.size(); ++k) {
    if (iterations[k] > 0) worst = std::max(worst, (feedback_ms[k] - overhead) / iterations[k]);
  }
  return {{"overhead", overhead}, {"mean", slope}, {"max", worst}};
}

}  // namespace

bool run_replay(const config::Configuration& configuration,
                const formats::ReferenceSignal& reference, const ReplayOptions& options,
                nlohmann::json& summary, std::string& error) {
  control::ControllerSettings settings = configuration.controller;
  const bool use_washout = options.controller == "washout";
  if (options.horizon != 0) settings.horizon = options.horizon;
  if (!options.strategy.empty()) settings.prediction = options.strategy;
  if (!options.objective.empty()) {
    if (use_washout) {
      error = "--objective: applies to --controller mpc only";
      return false;
    }
    const auto named = std::find_if(config::kObjectiveNames.begin(), config::kObjectiveNames.end(),
                                    [&](const auto& n) { return n.name == options.objective; });
    if (named == config::kObjectiveNames.end()) {
      error = "--objective: expected physical or perceived, got " + options.objective;
      return false;
    }
    settings.objective = named->value;
  }
  if (options.qp_max_iterations >= 0) settings.qp.max_iterations = options.qp_max_iterations;
  if (options.sqp_iterations < 1 || options.sqp_iterations > 100 ||
      (use_washout && options.sqp_iterations != 1)) {
    error = use_washout ? "--sqp-iterations: applies to --controller mpc only"
                        : "--sqp-iterations: expected an integer in [1, 100], got " +
                              std::to_string(options.sqp_iterations);
    return false;
  }
  // e_y keeps the configured W_y (paper eq. 10) whatever weights the MPC's cost is given.
  const Vector6 wy = settings.weights.output;
  if (options.output_weight) {
    if (use_washout) {
      error = "--output-weight: applies to --controller mpc only (the washout has no cost)";
      return false;
    }
    settings.weights.output = *options.output_weight;
    if (!settings.weights.is_valid()) {
      error = "--output-weight: expected 6 finite weights >= 0, got " +
              config::format_real_array(kNy, 1, options.output_weight->data());
      return false;
    }
  }
  if (options.controller != "mpc" && !use_washout) {
    error = "--controller: expected mpc or washout, got '" + options.controller + "'";
    return false;
  }
  if (options.plant != "ideal" && options.plant != "drives") {
    error = "--plant: expected ideal or drives, got '" + options.plant + "'";
    return false;
  }
  if (settings.horizon < 2 || settings.horizon > 1000) {
    error = "--horizon: expected an integer in [2, 1000], got " + std::to_string(settings.horizon);
    return false;
  }
  if (settings.qp.max_iterations > 1000) {
    error = "--qp-max-iterations: expected an integer in [0, 1000], got " +
            std::to_string(settings.qp.max_iterations);
    return false;
  }
  // The decay predictor (and `predict`, its alias) takes the options' tuning.
  const bool decay = settings.prediction == "decay" || settings.prediction == "predict";
  auto new_predictor = [&]() -> std::unique_ptr<control::ReferencePredictor> {
    const Output rest = rest_output(configuration.machine.gravity);
    if (decay)
      return std::make_unique<control::DecayPredictor>(settings.sample_time, rest, options.decay);
    return control::make_predictor(settings.prediction, settings.sample_time, rest);
  };
  try {
    if (!new_predictor()) {
      error = "--strategy: unknown prediction strategy '" + settings.prediction + "'";
      return false;
    }
  } catch (const std::exception& e) {
    error = e.what();
    return false;
  }
  const MachineParameters& machine = configuration.machine;
  const double T = settings.sample_time;
  const int n = use_washout ? 0 : settings.horizon;
  const int steps = grid_points(reference, T);
  const control::ReferenceHorizon grid = resample(reference, reference.t.front(), T, steps + n + 1);

  const double omega_max = settings.angular_velocity_max_deg_s * kPi / 180.0;
  Vector3 attitude_max;
  for (int i = 0; i < 3; ++i) attitude_max(i) = settings.attitude_max_deg(i) * kPi / 180.0;
  const double f_lo = settings.cable_force_min_kN * 1000.0 - 1.0;
  const double f_hi = settings.cable_force_max_kN * 1000.0 + 1.0;

  std::unique_ptr<control::WashoutModel> washout_model;
  if (use_washout) {
    try {
      washout_model = std::make_unique<control::WashoutModel>(machine, settings, options.washout);
    } catch (const std::exception& e) {
      error = e.what();
      return false;
    }
  }

  std::vector<double> best_prep(static_cast<std::size_t>(steps), 1e300);
  std::vector<double> best_fb(static_cast<std::size_t>(steps), 1e300);
  RunRecord rec;
  // Sized and touched here: a long run's memory stays constant while it steps.
  rec.iterations.assign(static_cast<std::size_t>(steps), 0);
  int washout_counts[3] = {0, 0, 0};
  Vector3 peak_position = Vector3::Zero(), peak_attitude = Vector3::Zero();
  Vector3 peak_velocity = Vector3::Zero(), peak_rate = Vector3::Zero();
  std::unique_ptr<std::ofstream> log;
  // Perceived error (docs/evaluation.md): Telban & Cardullo's canals and otoliths at the sample
  // time; platform and reference start in the equilibrium of the rest output.
  std::unique_ptr<control::VestibularModel> vestibular;
  try {
    vestibular = std::make_unique<control::VestibularModel>(settings.perception.parameters, T);
  } catch (const std::exception& e) {
    error = e.what();
    return false;
  }
  const control::VestibularState vestibular_rest =
      vestibular->rest_state(rest_output(machine.gravity));
  control::VestibularState perceived_platform = vestibular_rest;
  control::VestibularState perceived_reference = vestibular_rest;

  for (int rep = 0; rep < std::max(1, options.repeat); ++rep) {
    const bool first = rep == 0;
    std::unique_ptr<control::RtiController> mpc;
    try {
      mpc = std::make_unique<control::RtiController>(machine, settings);
    } catch (const std::exception& e) {
      error = e.what();
      return false;
    }
    auto predictor = new_predictor();
    const Eigen::Index history_needed = std::max(1, predictor->history_length());
    const State x_start = mpc->state_reference();
    const Input u_start = mpc->input_reference();
    const RobotModel& model = mpc->model();
    control::WashoutData washout;
    if (washout_model) control::washout_reset(*washout_model, washout, x_start);
    std::unique_ptr<plant::RigidBodyPlant> ideal;
    std::unique_ptr<plant::DrivesPlant> drives;
    std::unique_ptr<WinchModel> winch;
    if (options.plant == "ideal") {
      ideal = std::make_unique<plant::RigidBodyPlant>(machine, configuration.plant);
      if (ideal->reset(x_start) != plant::PlantStatus::kOk) {
        error = "plant: reset failed";
        return false;
      }
    } else {
      drives = std::make_unique<plant::DrivesPlant>(machine, configuration.plant,
                                                    calibration_at_pose(model, x_start));
      if (drives->reset(x_start, u_start) != plant::PlantStatus::kOk) {
        error = "plant: reset failed";
        return false;
      }
      winch = std::make_unique<WinchModel>(machine.winch);
    }
    mpc->initialize(x_start);
    if (first && !options.log_csv.empty()) {
      log = std::make_unique<std::ofstream>(options.log_csv);
      if (!*log) {
        error = options.log_csv.string() + ": cannot write";
        return false;
      }
      *log << kReplayLogHeader << '\n';
    }
    control::ReferenceHorizon horizon(kNy, n + 1);
    double prep = 0.0;
    if (!washout_model) {
      const double p0 = thread_cpu_ms();
      mpc->prepare();
      prep = thread_cpu_ms() - p0;
    }
    for (int k = 0; k < steps; ++k) {
      const State x = ideal ? ideal->state() : drives->platform_state();
      const double* now = grid.data() + static_cast<Eigen::Index>(kNy) * k;

      const double f0 = thread_cpu_ms();
      control::FeedbackResult fb;
      State x_next_expected;
      const char* status_text;
      if (washout_model) {
        const control::WashoutCommand cmd =
            control::washout_step(*washout_model, washout, grid.col(k), x);
        fb.u0 = cmd.forces;
        fb.qp_status = qp::QpStatus::kSolved;
        x_next_expected = washout.predicted_next;
        status_text = to_string(cmd.status);
        if (first) ++washout_counts[static_cast<int>(cmd.status)];
      } else {
        const Eigen::Index hist = std::min<Eigen::Index>(k + 1, history_needed);
        const control::ReferenceKnowledge known(now - kNy * (hist - 1), hist, now, n + 1);
        predictor->predict(known, horizon);
        mpc->set_reference(horizon);
        fb = mpc->feedback(x);
        for (int it = 1; it < options.sqp_iterations; ++it) {
          const int qp_iterations = fb.qp_iterations;
          fb = mpc->iterate(x);
          fb.qp_iterations += qp_iterations;
        }
        x_next_expected = mpc->predicted_state(1);
        status_text = to_string(fb.qp_status);
      }
      const double fbt = thread_cpu_ms() - f0;

      // Apply, through the chosen plant; u_applied is what acts on the platform now.
      Input u_applied = fb.u0;
      plant::PlantStatus ps;
      if (ideal) {
        ps = ideal->step(fb.u0, T);
      } else {
        u_applied = drives->cable_tensions();
        const Input torques = winch->torque_setpoints_along(model, fb.u0, x, x_next_expected, T);
        ps = drives->step(torques, T);
      }
      if (ps != plant::PlantStatus::kOk) {
        error =
            "plant: integration failed at step " + std::to_string(k) + " (" + to_string(ps) + ")";
        return false;
      }

      best_prep[static_cast<std::size_t>(k)] =
          std::min(best_prep[static_cast<std::size_t>(k)], prep);
      best_fb[static_cast<std::size_t>(k)] = std::min(best_fb[static_cast<std::size_t>(k)], fbt);

      if (first) {
        const Output y = output(model, x, u_applied);
        const Output y_ref = grid.col(k);
        rec.tracking.add(y, y_ref, wy);
        rec.still.add(rest_output(machine.gravity), y_ref, wy);
        const Output py = vestibular->step(perceived_platform, y);
        const Output pr = vestibular->step(perceived_reference, y_ref);
        rec.perceived.add(py, pr, wy);
        rec.iterations[static_cast<std::size_t>(k)] = fb.qp_iterations;
        if (!washout_model) {
          switch (fb.qp_status) {
            case qp::QpStatus::kSolved:
              ++rec.solved;
              break;
            case qp::QpStatus::kMaxIterations:
              ++rec.max_iter;
              break;
            default:
              ++rec.failed;
              break;
          }
        }
        rec.force_min = std::min(rec.force_min, u_applied.minCoeff());
        rec.force_max = std::max(rec.force_max, u_applied.maxCoeff());
        if (u_applied.minCoeff() < f_lo || u_applied.maxCoeff() > f_hi) ++rec.violations_force;
        const Vector3 r = x.segment<3>(idx::kPosition);
        bool outside = ((r - settings.position_min).array() < -0.005).any() ||
                       ((r - settings.position_max).array() > 0.005).any();
        Vector3 attitude;
        for (int i = 0; i < 3; ++i) {
          attitude(i) = 2.0 * std::asin(std::min(1.0, std::abs(x(idx::kQuaternion + 1 + i))));
          if (settings.rotational_workspace && attitude(i) > attitude_max(i) + 0.5 * kPi / 180.0)
            outside = true;
        }
        if (outside) ++rec.violations_workspace;
        if ((x.segment<3>(idx::kVelocity).array().abs() > 1.01 * settings.velocity_max).any() ||
            (x.segment<3>(idx::kAngularVelocity).array().abs() > 1.01 * omega_max).any())
          ++rec.violations_velocity;
        peak_position = peak_position.cwiseMax((r - settings.neutral_position).cwiseAbs());
        peak_attitude = peak_attitude.cwiseMax(attitude * (180.0 / kPi));
        peak_velocity = peak_velocity.cwiseMax(x.segment<3>(idx::kVelocity).cwiseAbs());
        peak_rate =
            peak_rate.cwiseMax(x.segment<3>(idx::kAngularVelocity).cwiseAbs() * (180.0 / kPi));
        if (log) {
          char buf[64];
          *log << k << ',' << k * T;
          for (int i = 0; i < kNy; ++i) *log << ',' << grid(i, k);
          for (int i = 0; i < kNy; ++i) *log << ',' << y(i);
          for (int i = 0; i < kNx; ++i) *log << ',' << x(i);
          for (int i = 0; i < kNu; ++i) *log << ',' << u_applied(i);
          std::snprintf(buf, sizeof buf, ",%s,%d,%.1f", status_text, fb.qp_iterations, prep * 1e3);
          *log << buf;
          std::snprintf(buf, sizeof buf, ",%.1f", fbt * 1e3);
          *log << buf;
          for (int i = 0; i < kNy; ++i) *log << ',' << pr(i);
          for (int i = 0; i < kNy; ++i) *log << ',' << py(i);
          *log << '\n';
        }
        if (!washout_model && !options.dump_dir.empty() &&
            k % std::max(1, options.dump_every) == 0) {
          char name[32];
          std::snprintf(name, sizeof name, "qp_%06d.json", k);
          std::string dump_error;
          if (!write_qp_dump(options.dump_dir / name, mpc->qp(), dump_error)) {
            error = dump_error;
            return false;
          }
        }
      }
      if (!washout_model) {
        const double p0 = thread_cpu_ms();
        mpc->prepare();
        prep = thread_cpu_ms() - p0;
      }
      if (options.progress && k % 200 == 0)
        options.progress((rep + static_cast<double>(k) / steps) / std::max(1, options.repeat));
    }
  }
  if (options.progress) options.progress(1.0);

  std::vector<double> total(best_prep.size());
  for (std::size_t i = 0; i < total.size(); ++i) total[i] = best_prep[i] + best_fb[i];
  double it_sum = 0.0;
  int it_max = 0;
  for (int it : rec.iterations) {
    it_sum += it;
    it_max = std::max(it_max, it);
  }
  const double ns = std::max(1, steps);
  auto vec = [](const auto& v) { return std::vector<double>(v.data(), v.data() + v.size()); };
  summary = {
      {"reference", reference.source},
      {"controller", options.controller},
      {"strategy", use_washout ? std::string("none") : settings.prediction},
      {"objective", use_washout
                        ? std::string("none")
                        : config::format_value(settings.objective, config::kObjectiveNames)},
      {"horizon", n},
      {"plant", options.plant},
      {"steps", steps},
      {"repeat", std::max(1, options.repeat)},
      {"sqp_iterations", use_washout ? 0 : options.sqp_iterations},
      {"e_y_weight", vec(wy)},
      {"rms", rms_json(rec.tracking.result(), rec.perceived.result())},
      {"still_platform_rms", rms_json(rec.still.result())},
      {"timing_ms",
       {{"preparation", stats(best_prep)}, {"feedback", stats(best_fb)}, {"total", stats(total)}}},
      {"qp_iterations", {{"mean", it_sum / ns}, {"max", it_max}}},
      {"qp_iteration_ms", iteration_timing(best_fb, rec.iterations)},
      {"qp_max_iterations", use_washout ? 0 : settings.qp.max_iterations},
      {"qp_status", {{"solved", rec.solved}, {"max_iter", rec.max_iter}, {"failed", rec.failed}}},
      {"cable_force_N", {{"min", rec.force_min}, {"max", rec.force_max}}},
      {"violations",
       {{"cable_force", rec.violations_force},
        {"workspace", rec.violations_workspace},
        {"velocity", rec.violations_velocity}}},
      {"peak",
       {{"position_m", vec(peak_position)},
        {"attitude_deg", vec(peak_attitude)},
        {"velocity_m_s", vec(peak_velocity)},
        {"angular_velocity_deg_s", vec(peak_rate)}}},
  };
  if (use_washout) {
    summary["washout_status"] = {{"tracked", washout_counts[0]},
                                 {"wrench_scaled", washout_counts[1]},
                                 {"saturated", washout_counts[2]}};
  } else {
    summary["output_weight"] = vec(settings.weights.output);
  }
  return true;
}

}  // namespace cablecue::tools
