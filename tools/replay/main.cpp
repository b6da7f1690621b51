// cablecue-replay: the controller in closed loop with the CVODES plant over a reference file,
// faster than real time; writes the JSON summary of DESIGN §12.
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <cstdio>
#include <fstream>
#include <iostream>

#include "cablecue/config/config_path.hpp"
#include "cablecue/config/configuration.hpp"
#include "cablecue/core/reference_prediction.hpp"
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
  for (const auto& s : predictor_names()) strategies += (strategies.empty() ? "" : "|") + s;
  app.add_option("--strategy", options.strategy,
                 "Reference prediction: " + strategies + " (default: from the config)")
      ->check(CLI::IsMember(predictor_names()));
  app.add_option("--controller", options.controller, "Controller: mpc")
      ->check(CLI::IsMember({"mpc"}));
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

  const auto path = config::resolve_config_path(config_file);
  auto loaded = config::load_configuration(path);
  if (!loaded) {
    std::fprintf(stderr, "%s", loaded.error_text().c_str());
    return 1;
  }
  tools::ReferenceSignal reference;
  std::string error;
  if (!tools::read_reference_csv(reference_file, reference, error)) {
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
