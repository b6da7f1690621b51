#pragma once
/// @file
/// The paper's Gauss–Newton QP (eq. 7–9, Table 2) of the cable robot, in delta form around a
/// moving trajectory, for the solver's tests and benchmarks: the platform is simulated from the
/// neutral pose under the static force distribution perturbed by sinusoids, each stage is
/// linearised with RK4 sensitivities, and the specific-force reference steps at one stage.
/// Forces are in kN in the QP. (The controller produces the real QPs; this stays simple.)

#include <vector>

#include "cablecue/control/controller_settings.hpp"
#include "cablecue/model/types.hpp"
#include "cablecue/qp/ocp_qp.hpp"

namespace cablecue::bench {

struct CableRobotQpOptions {
  int horizon = 40;
  control::ControllerSettings controller;  ///< weights and bounds (Table 2 defaults)
  double perturbation_kN = 0.4;            ///< amplitude of the sinusoidal force perturbation
  double perturbation_hz = 0.7;            ///< its frequency (phase shifted per cable)
  int reference_step_stage = 5;            ///< stage from which the reference f_x is stepped
  double reference_step_fx = 3.0;          ///< m/s²
  Vector3 initial_velocity_offset{0.05, -0.02, 0.0};  ///< x0 − x̄_0 in v, m/s
};

/// The QP and the trajectory it was linearised around (x̄_k, ū_k in N).
struct CableRobotQp {
  qp::OcpQp qp;
  std::vector<State> x_bar;
  std::vector<Input> u_bar;
};

/// Dimensions: nx = 13, nu = 8; 12 state bounds at k = 1 … N−1 (9 without the rotational
/// workspace), 9 at N (6 without), 8 input bounds at k < N.
qp::OcpQpDims cable_robot_dims(int horizon, bool rotational_workspace = true);

/// Builds the QP (throws std::invalid_argument for a horizon < 1 or an infeasible static
/// force distribution).
CableRobotQp make_cable_robot_qp(const CableRobotQpOptions& options = {});

}  // namespace cablecue::bench
