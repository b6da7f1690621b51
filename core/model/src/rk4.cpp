#include "cablecue/model/rk4.hpp"

namespace cablecue {

State rk4_step(const RobotModel& model, const State& x, const Input& u, double h) {
  const State k1 = state_derivative(model, x, u);
  const State k2 = state_derivative(model, x + 0.5 * h * k1, u);
  const State k3 = state_derivative(model, x + 0.5 * h * k2, u);
  const State k4 = state_derivative(model, x + h * k3, u);
  return x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
}

void rk4_step(const RobotModel& model, const State& x, const Input& u, double h, State& x_next,
              StateMatrix& a, InputMatrix& b) {
  // Stage j: X_j = x + c_j h k_{j-1};  dX_j = [I 0] + c_j h dk_{j-1};
  //          dk_j = f_x(X_j) dX_j + [0 f_u(X_j)].
  State k;
  StateMatrix fx;
  InputMatrix fu;
  StateMatrix dkx;
  InputMatrix dku;

  state_derivative_jacobian(model, x, u, k, fx, fu);
  State sum = k;
  dkx = fx;
  dku = fu;
  StateMatrix sum_x = dkx;
  InputMatrix sum_u = dku;

  constexpr double kStageCoefficient[3] = {0.5, 0.5, 1.0};
  constexpr double kWeight[3] = {2.0, 2.0, 1.0};
  for (int j = 0; j < 3; ++j) {
    const double c = kStageCoefficient[j] * h;
    const State xs = x + c * k;
    StateMatrix dxs_x = c * dkx;
    dxs_x.diagonal().array() += 1.0;
    const InputMatrix dxs_u = c * dku;
    state_derivative_jacobian(model, xs, u, k, fx, fu);
    dkx.noalias() = fx * dxs_x;
    dku.noalias() = fx * dxs_u;
    dku += fu;
    sum += kWeight[j] * k;
    sum_x += kWeight[j] * dkx;
    sum_u += kWeight[j] * dku;
  }
  x_next = x + (h / 6.0) * sum;
  a = (h / 6.0) * sum_x;
  a.diagonal().array() += 1.0;
  b = (h / 6.0) * sum_u;
}

}  // namespace cablecue
