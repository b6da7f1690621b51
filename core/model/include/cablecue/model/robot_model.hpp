#pragma once
/// @file
/// The paper's rigid-body cable-robot model, eq. (2) and (5)–(6), with analytic derivatives.
/// Inputs are cable tensions in N; states and outputs in SI (docs/conventions.md).
/// All functions work on fixed-size types and never allocate.

#include "cablecue/model/machine.hpp"
#include "cablecue/model/types.hpp"

namespace cablecue {

/// Constant data of the model, derived once from the machine parameters.
struct RobotModel {
  double mass;
  double inverse_mass;
  Matrix3 inertia;
  Matrix3 inverse_inertia;
  Vector3 gravity;
  CablePoints outlets;  ///< a_i, world frame
  CablePoints anchors;  ///< b_i, platform frame

  explicit RobotModel(const MachineParameters& machine);
};

/// Cable vectors l_i = a_i − r − R(q) b_i (world frame), column i = cable i.
CablePoints cable_vectors(const RobotModel& model, const State& x);

/// Cable lengths ‖l_i‖.
Input cable_lengths(const RobotModel& model, const State& x);

/// Structure (wrench) matrix: column i is the wrench on the platform per unit tension of cable
/// i: [n_i ; b_i × (Rᵀ n_i)], force in world frame, torque about the centre of mass in P.
StructureMatrix structure_matrix(const RobotModel& model, const State& x);

/// Wrench [force (W); torque (P)] the cables must supply to hold the platform at rest at x.
Vector6 static_wrench(const RobotModel& model, const State& x);

/// ẋ = f(x, u), paper eq. (2).
State state_derivative(const RobotModel& model, const State& x, const Input& u);

/// ẋ and its Jacobians ∂f/∂x (13×13) and ∂f/∂u (13×8).
void state_derivative_jacobian(const RobotModel& model, const State& x, const Input& u, State& xdot,
                               StateMatrix& dfdx, InputMatrix& dfdu);

/// y = [f, ω] with the specific force f = Rᵀ(g − v̇), paper eq. (5)–(6).
Output output(const RobotModel& model, const State& x, const Input& u);

/// y and its Jacobians ∂y/∂x (6×13) and ∂y/∂u (6×8).
void output_jacobian(const RobotModel& model, const State& x, const Input& u, Output& y,
                     OutputStateMatrix& dydx, OutputInputMatrix& dydu);

/// The output at rest, upright: y = (Rᵀ g, 0) = (g, 0), the specific force an occupant feels when
/// nothing moves. Every rest reference (predictor, controller, reference shaper, replay's
/// still-platform baseline) is this one value, so a configured gravity reaches all of them.
Output rest_output(const Vector3& gravity);
inline Output rest_output(const RobotModel& model) {
  return rest_output(model.gravity);
}

/// The neutral pose: position (0, 0, 2.5) m by default, upright, at rest.
State neutral_state(const Vector3& position = Vector3{0.0, 0.0, 2.5});

}  // namespace cablecue
