#pragma once
/// @file
/// Offline closed-loop replay (DESIGN §12): the controller against a CVODES plant over a whole
/// reference file, with the paper's evaluation (RMS of eq. 10 at the sampling instants, thread
/// CPU time of the RTI phases, minimum over repetitions) and the plant-side violation counts.

#include <filesystem>
#include <functional>
#include <string>

#include <nlohmann/json.hpp>

#include "cablecue/config/configuration.hpp"
#include "reference_csv.hpp"

namespace cablecue::tools {

struct ReplayOptions {
  std::string controller = "mpc";  ///< mpc
  std::string strategy;            ///< empty: the configured prediction
  int horizon = 0;                 ///< 0: the configured horizon
  std::string plant = "ideal";     ///< ideal | drives
  int repeat = 1;                  ///< timing: minimum over this many runs, per step
  std::filesystem::path log_csv;   ///< per-step log, empty: none
  std::filesystem::path dump_dir;  ///< QP dumps, empty: none
  int dump_every = 1;              ///< dump every k-th QP
  /// Called now and then with the fraction done (0 … 1); may be empty.
  std::function<void(double)> progress;
};

/// Runs the replay; returns the JSON summary of DESIGN §12 (plus extra keys), or sets `error`.
bool run_replay(const config::Configuration& configuration, const ReferenceSignal& reference,
                const ReplayOptions& options, nlohmann::json& summary, std::string& error);

}  // namespace cablecue::tools
