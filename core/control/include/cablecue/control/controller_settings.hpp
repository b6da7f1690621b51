#pragma once
/// @file
/// Settings of the MPC motion-cueing controller (config key `controller`), paper Table 2 plus
/// the two changes of docs/controller.md. Forces in the OCP are in kN (names say so).

#include <string>

#include "cablecue/control/cost_weights.hpp"
#include "cablecue/control/vestibular_model.hpp"
#include "cablecue/model/types.hpp"
#include "cablecue/qp/qp_settings.hpp"

namespace cablecue::control {

/// Which û the cost tracks (docs/controller.md).
enum class InputReferenceMode {
  kStaticEquilibrium,  ///< static force distribution at the neutral pose nearest to the uniform
                       ///< value
  kUniform,            ///< the paper's û = uniform value on every cable
};

/// What the stage cost tracks (docs/controller.md, "Perceived objective").
enum class Objective {
  kPhysical,   ///< the paper's OCP: the physical output y against the reference ŷ
  kPerceived,  ///< the perceived output (vestibular models in the MPC's state) against the
               ///< reference's perceived output, plus a fraction of the physical term
};

/// The perceived objective (config key `controller.perception`). The vestibular models run in
/// either objective: with `physical` they only monitor (telemetry's perceived signals).
struct PerceptionSettings {
  PerceptionParameters parameters;  ///< canals and otoliths per axis (Telban & Cardullo 2005)
  /// W_p: diagonal weight on the perceived error (f̂, ω̂), the perceived twin of W_y.
  Vector6 weight = (Vector6() << 1, 1, 1, 100, 100, 100).finished();
  /// The physical term's weight as a fraction of W_y (0: perception only).
  double physical_weight = 0.1;
  /// Weight on the vestibular states' deviation from the reference's: regularises the states
  /// the perceived output does not see (the Riccati factor needs them positive definite).
  double state_weight = 1e-6;
};

struct ControllerSettings {
  double sample_time = 0.05;  ///< T, s
  int horizon = 40;           ///< N, 2 … 1000

  /// W_y, W_x, W_xN, W_u (config keys output_weight, state_weight, terminal_state_weight,
  /// input_weight).
  CostWeights weights;

  // Bounds at k = 1 … N−1 (Table 2).
  Vector3 position_min{-2.0, -2.0, 1.0};      ///< m
  Vector3 position_max{2.0, 2.0, 4.0};        ///< m
  double velocity_max = 5.0;                  ///< m/s, each component
  double angular_velocity_max_deg_s = 100.0;  ///< °/s, each component
  // Terminal bounds at k = N.
  double terminal_velocity_max = 0.01;          ///< m/s
  double terminal_angular_velocity_max = 0.01;  ///< rad/s
  // Inputs.
  double cable_force_min_kN = 1.0;
  double cable_force_max_kN = 9.0;

  /// Rotational workspace bounds on the quaternion vector part (docs/controller.md), k = 1 … N.
  bool rotational_workspace = true;
  Vector3 attitude_max_deg{40.0, 40.0, 5.0};  ///< roll, pitch, yaw; bound |q_i| ≤ sin(θ_i/2)

  InputReferenceMode input_reference = InputReferenceMode::kStaticEquilibrium;
  double uniform_input_reference_kN = 5.0;

  Vector3 neutral_position{0.0, 0.0, 2.5};  ///< x̂ position, m

  std::string prediction = "constant";  ///< reference prediction strategy

  Objective objective = Objective::kPhysical;
  PerceptionSettings perception;

  qp::QpSettings qp;
};

}  // namespace cablecue::control
