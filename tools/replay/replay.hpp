#pragma once
/// @file
/// Offline closed-loop replay (docs/interfaces.md): the controller against a CVODES plant over a
/// whole reference file, with the paper's evaluation (RMS of eq. 10 at the sampling instants,
/// thread CPU time of the RTI phases, minimum over repetitions) and the plant-side violation
/// counts.

#include <filesystem>
#include <functional>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "cablecue/config/configuration.hpp"
#include "cablecue/control/reference_prediction.hpp"
#include "cablecue/control/washout.hpp"
#include "cablecue/formats/reference_csv.hpp"

namespace cablecue::tools {

/// The columns of the per-step log (`--log`): the telemetry's names for the same quantities
/// (docs/interfaces.md, section 2), the plant's state in the x_ columns, and
/// `controller_status` (the QP status name, or the washout's status) where the telemetry has
/// a QP status code; then the perceived reference and the perceived y (the vestibular models of
/// cablecue/control/vestibular_model.hpp, docs/evaluation.md), at the end so that the earlier
/// columns keep their places.
inline constexpr const char* kReplayLogHeader =
    "cycle,time_s,ref_f_x,ref_f_y,ref_f_z,ref_omega_x,ref_omega_y,ref_omega_z,"
    "y_f_x,y_f_y,y_f_z,y_omega_x,y_omega_y,y_omega_z,x_r_x,x_r_y,x_r_z,"
    "x_q_w,x_q_x,x_q_y,x_q_z,x_v_x,x_v_y,x_v_z,x_omega_x,x_omega_y,x_omega_z,"
    "u_cmd_1,u_cmd_2,u_cmd_3,u_cmd_4,u_cmd_5,u_cmd_6,u_cmd_7,u_cmd_8,"
    "controller_status,qp_iterations,preparation_us,feedback_us,"
    "perceived_ref_f_x,perceived_ref_f_y,perceived_ref_f_z,"
    "perceived_ref_omega_x,perceived_ref_omega_y,perceived_ref_omega_z,"
    "perceived_y_f_x,perceived_y_f_y,perceived_y_f_z,"
    "perceived_y_omega_x,perceived_y_omega_y,perceived_y_omega_z";

struct ReplayOptions {
  std::string controller = "mpc";  ///< mpc | washout
  std::string strategy;            ///< empty: the configured prediction (mpc only)
  std::string objective;           ///< empty: the configured controller.objective (mpc only)
  int horizon = 0;                 ///< 0: the configured horizon (mpc only)
  int qp_max_iterations = -1;      ///< QP iteration cap, -1: the configured one (mpc only)
  /// W_y of the MPC's cost (mpc only), empty: the configured one. e_y is weighted with the
  /// configured W_y in either case, so that runs with other cost weights share one scale.
  std::optional<Vector6> output_weight;
  /// Gauss–Newton iterations per sample (mpc only): 1 is the RTI; K > 1 re-linearises and
  /// solves K − 1 more times at each sample (RtiController::iterate), the converged NMPC the RTI
  /// approximates. Its feedback time and QP iterations are the sums over the K.
  int sqp_iterations = 1;
  control::WashoutParameters washout;       ///< tuning of the washout baseline (washout only)
  control::DecayPredictorParameters decay;  ///< tuning of the `decay` / `predict` strategies
  std::string plant = "ideal";              ///< ideal | drives
  int repeat = 1;                           ///< timing: minimum over this many runs, per step
  std::filesystem::path log_csv;            ///< per-step log, empty: none
  std::filesystem::path dump_dir;           ///< QP dumps, empty: none
  int dump_every = 1;                       ///< dump every k-th QP
  /// Called now and then with the fraction done (0 … 1); may be empty.
  std::function<void(double)> progress;
};

/// Runs the replay; returns the JSON summary of docs/interfaces.md (plus extra keys), or sets
/// `error`. `rms` also holds `pe_f`, `pe_omega`, `pe_y`: the same RMS measure (same accumulator,
/// same W_y as e_y) on the perceived outputs, y and the reference each run through its own state
/// of the default vestibular model (control::PerceptionParameters), both from rest. Extra keys:
/// `repeat`, `sqp_iterations` (0 for the washout), `output_weight` (the W_y of the MPC's cost;
/// absent for the washout), `e_y_weight` (the W_y that weights e_y: always the configured one),
/// `still_platform_rms` (a platform that does not move), `qp_iteration_ms` (feedback time per QP
/// iteration: `overhead` and `mean` of a least-squares fit feedback = overhead + mean · iterations
/// over the steps, `max` of (feedback − overhead) / iterations), `qp_max_iterations`, `peak`
/// (largest |position − neutral| per axis in m, attitude 2·asin|q_i| per axis in °, |v| and |ω| per
/// component in m/s and °/s) and, for the washout, `washout_status` (steps tracked / with a scaled
/// wrench / saturated). The washout reports strategy "none", horizon 0, no preparation time and no
/// QP.
bool run_replay(const config::Configuration& configuration,
                const formats::ReferenceSignal& reference, const ReplayOptions& options,
                nlohmann::json& summary, std::string& error);

}  // namespace cablecue::tools
