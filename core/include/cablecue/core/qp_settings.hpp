#pragma once
/// @file
/// Settings of the interior-point OCP-QP solver (config key `controller.qp`).

namespace cablecue {

struct QpSettings {
  int max_iterations = 50;             ///< iteration cap (paper: 50)
  double tol_stationarity = 1e-6;      ///< ‖∇L‖∞
  double tol_equality = 1e-6;          ///< ‖dynamics residual‖∞
  double tol_inequality = 1e-6;        ///< ‖bound residual‖∞
  double tol_complementarity = 1e-6;   ///< mean complementarity μ
  double initial_barrier = 1.0;        ///< initial complementarity target for slacks/multipliers
  double step_fraction = 0.995;        ///< fraction to the boundary
};

}  // namespace cablecue
