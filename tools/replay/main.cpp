// cablecue-replay: the controller in closed loop with the CVODES plant over a reference file,
// faster than real time; writes the JSON summary of docs/interfaces.md.
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <string>
#include <vector>

#include "cablecue/config/config_path.hpp"
#include "cablecue/config/configuration.hpp"
#include "cablecue/config/controller_section.hpp"
#include "cablecue/control/reference_prediction.hpp"
#include "cablecue/control/washout.hpp"
#include "replay.hpp"

int main(int argc, char** argv) {
  using namespace cablecue;
  CLI::App app{
      "cablecue-replay: run the motion-cueing controller against the high-accuracy "
      "plant over a reference signal file and report tracking, timing and violations."};
  std::string reference_file, config_file, json_file, log_file, dump_dir;
  tools::ReplayOptions options;
  app.add_option("--reference", reference_file,
                 "Reference CSV (t,f_x,f_y,f_z,omega_x,omega_y,omega_z)")
      ->required()
      ->check(CLI::ExistingFile);
  app.add_option(
      "--config", config_file,
      "Configuration entry file (default: " + config::default_config_path().string() + ")");
  app.add_option("--horizon", options.horizon, "Horizon length N (default: from the config)")
      ->check(CLI::Range(2, 1000));
  std::string strategies;
  for (const auto& s : control::predictor_names())
    strategies += (strategies.empty() ? "" : "|") + s;
  app.add_option("--strategy", options.strategy,
                 "Reference prediction: " + strategies + " (default: from the config)")
      ->check(CLI::IsMember(control::predictor_names()));
  app.add_option("--objective", options.objective,
                 "With --controller mpc: what the cost tracks, physical or perceived (default: "
                 "controller.objective from the config)")
      ->check(CLI::IsMember([] {
        std::vector<std::string> names;
        for (const auto& n : config::kObjectiveNames) names.emplace_back(n.name);
        return names;
      }()));
  app.add_option("--controller", options.controller,
                 "Controller: mpc (the RTI MPC) or washout (the classical washout baseline)")
      ->check(CLI::IsMember({"mpc", "washout"}));
  app.add_option("--qp-max-iterations", options.qp_max_iterations,
                 "QP iteration cap (default: controller.qp.max_iterations from the config)")
      ->check(CLI::Range(0, 1000));
  app.add_option("--sqp-iterations", options.sqp_iterations,
                 "With --controller mpc: Gauss-Newton iterations per sample (default 1, the "
                 "real-time iteration; more: the converged NMPC, for offline comparison)")
      ->check(CLI::Range(1, 100));
  std::vector<double> output_weight;
  app.add_option("--output-weight", output_weight,
                 "With --controller mpc: W_y of the MPC's cost, 6 weights f_x,f_y,f_z,omega_x,"
                 "omega_y,omega_z (default: controller.output_weight from the config). e_y stays "
                 "weighted with the configured W_y, so runs with other cost weights compare")
      ->delimiter(',');
  std::vector<std::string> washout_settings, predictor_settings;
  app.add_option(
      "--predictor-parameter", predictor_settings,
      "With --strategy decay|predict: NAME=VALUE overriding a parameter of the decay "
      "predictor (repeatable; see core/control/include/cablecue/control/reference_prediction.hpp)");
  app.add_option("--washout-parameter", washout_settings,
                 "With --controller washout: NAME=VALUE overriding a washout parameter "
                 "(repeatable; see core/control/include/cablecue/control/washout.hpp)");
  app.add_option("--plant", options.plant,
                 "Plant: ideal (paper model, commanded forces applied) or drives (winches, "
                 "elastic cables, torque path of the daemon)")
      ->check(CLI::IsMember({"ideal", "drives"}));
  app.add_option("--repeat", options.repeat,
                 "Repetitions; each timing is the minimum over them at each step")
      ->check(CLI::Range(1, 1000));
  app.add_option("--json", json_file, "Write the JSON summary to this file");
  app.add_option("--log", log_file, "Write a per-step CSV log to this file");
  app.add_option("--dump-qp", dump_dir, "Write each QP as solved in the feedback phase to DIR");
  app.add_option("--dump-every", options.dump_every, "With --dump-qp: every k-th QP only")
      ->check(CLI::Range(1, 1000000));
  CLI11_PARSE(app, argc, argv);

  // NAME=NUMBER settings through a setter; false (with a message) on a bad one.
  auto apply = [](const std::vector<std::string>& settings, const char* option,
                  const std::vector<std::string>& names, auto&& set) {
    for (const auto& setting : settings) {
      const auto eq = setting.find('=');
      double value = 0.0;
      bool ok = eq != std::string::npos;
      if (ok) {
        try {
          std::size_t used = 0;
          value = std::stod(setting.substr(eq + 1), &used);
          ok = used == setting.size() - eq - 1;
        } catch (const std::exception&) {
          ok = false;
        }
      }
      if (!ok || !set(std::string_view(setting).substr(0, eq), value)) {
        std::string list;
        for (const auto& n : names) list += " " + n;
        std::fprintf(stderr, "%s: expected NAME=NUMBER with NAME one of%s, got '%s'\n", option,
                     list.c_str(), setting.c_str());
        return false;
      }
    }
    return true;
  };
  if (!apply(washout_settings, "--washout-parameter", control::washout_parameter_names(),
             [&](std::string_view n, double v) {
               return control::set_washout_parameter(options.washout, n, v);
             }) ||
      !apply(predictor_settings, "--predictor-parameter",
             control::decay_predictor_parameter_names(), [&](std::string_view n, double v) {
               return control::set_decay_predictor_parameter(options.decay, n, v);
             })) {
    return 1;
  }

  if (!output_weight.empty()) {
    if (output_weight.size() != static_cast<std::size_t>(kNy)) {
      (void)std::fprintf(stderr, "--output-weight: expected 6 comma-separated weights, got %zu\n",
                         output_weight.size());
      return 1;
    }
    options.output_weight = Vector6(output_weight.data());
  }

  const auto path = config::resolve_config_path(config_file);
  auto loaded = config::load_configuration(path);
  if (!loaded) {
    std::fprintf(stderr, "%s", loaded.error_text().c_str());
    return 1;
  }
  formats::ReferenceSignal reference;
  std::string error;
  if (!formats::read_reference_csv(reference_file, reference, error)) {
    std::fprintf(stderr, "%s\n", error.c_str());
    return 1;
  }
  options.log_csv = log_file;
  options.dump_dir = dump_dir;
  if (!dump_dir.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(dump_dir, ec);
    if (ec) {
      std::fprintf(stderr, "%s: %s\n", dump_dir.c_str(), ec.message().c_str());
      return 1;
    }
  }
  if (isatty(STDERR_FILENO)) {
    options.progress = [](double f) {
      std::fprintf(stderr, "\rreplay: %5.1f %%", 100.0 * f);
      if (f >= 1.0) std::fprintf(stderr, "\n");
    };
  }
  nlohmann::json summary;
  if (!tools::run_replay(loaded.value(), reference, options, summary, error)) {
    std::fprintf(stderr, "cablecue-replay: %s\n", error.c_str());
    return 1;
  }
  if (!json_file.empty()) {
    std::ofstream out(json_file);
    out << summary.dump(2) << '\n';
    if (!out) {
      std::fprintf(stderr, "%s: cannot write\n", json_file.c_str());
      return 1;
    }
  }
  std::cout << summary.dump(2) << '\n';
  return 0;
}
