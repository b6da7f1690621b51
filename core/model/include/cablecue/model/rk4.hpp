#pragma once
/// @file
/// Discretization: one explicit RK4 step over a sampling interval with piecewise-constant input
/// (paper §3.1, 3.3), with the exact sensitivities of the discrete map. No allocation.

#include "cablecue/model/robot_model.hpp"

namespace cablecue {

/// x⁺ = F(x, u, h) by one RK4 step.
State rk4_step(const RobotModel& model, const State& x, const Input& u, double h);

/// x⁺ = F(x, u, h) and its exact derivatives A = ∂x⁺/∂x and B = ∂x⁺/∂u.
void rk4_step(const RobotModel& model, const State& x, const Input& u, double h, State& x_next,
              StateMatrix& a, InputMatrix& b);

}  // namespace cablecue
