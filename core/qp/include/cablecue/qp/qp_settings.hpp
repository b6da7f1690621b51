#pragma once
/// @file
/// Settings of the interior-point OCP-QP solver (config key `controller.qp`).

namespace cablecue::qp {

struct QpSettings {
  int max_iterations = 50;            ///< iteration cap (paper: 50), ≥ 0
  double tol_stationarity = 1e-6;     ///< ‖∇L‖∞
  double tol_equality = 1e-6;         ///< ‖dynamics residual‖∞
  double tol_inequality = 1e-6;       ///< ‖bound residual‖∞
  double tol_complementarity = 1e-6;  ///< mean complementarity μ
  double initial_barrier = 1.0;       ///< initial complementarity t·λ of every bound side, > 0
  double step_fraction = 0.995;       ///< fraction to the boundary, in (0, 1)
  double initial_slack_min = 1.0;     ///< smallest initial slack t, > 0
  /// A state pivot of the Riccati factorization at or below this fraction of its diagonal is
  /// taken as zero (positive semidefinite cost-to-go), in [0, 1).
  double pivot_tolerance = 1e-14;
  /// Infeasibility certificate: multipliers larger than this (∞-norm) are tested ...
  double infeasibility_min_multiplier = 1e6;
  /// ... and declared a certificate when ‖Cᵀπ − Eᵀλ_l + Eᵀλ_u‖∞ ≤ tol_infeasibility·‖y‖∞ ...
  double tol_infeasibility = 1e-6;
  /// ... and −πᵀd − λ_lᵀlb + λ_uᵀub < −tol_infeasibility_gap·‖y‖∞ (y = all multipliers).
  double tol_infeasibility_gap = 1e-6;
};

}  // namespace cablecue::qp
