// Forward kinematics, twist fit and residual analysis of the state estimator.
#include <Eigen/Cholesky>
#include <cmath>

#include "cablecue/estimator/state_estimator.hpp"
#include "cablecue/model/quaternion.hpp"

namespace cablecue::estimator {

namespace {

constexpr double kMinLength = 1e-3;      // m, guards 1/L against nonsense lengths
constexpr double kMinRedundancy = 1e-9;  // 1 − h_ii below this: the cable has no redundancy

bool in_mask(CableMask mask, int i) {
  return ((mask >> i) & 1u) != 0u;
}

using Matrix6 = Eigen::Matrix<double, 6, 6>;

}  // namespace

State retract(const State& x, const StateIncrement& delta) {
  State out = x;
  out.segment<3>(idx::kPosition) += delta.segment<3>(0);
  const Vector3 dtheta = delta.segment<3>(3);
  const double angle = dtheta.norm();
  Vector4 dq;
  if (angle < 1e-8) {
    dq << 1.0, 0.5 * dtheta;  // second-order terms below rounding
  } else {
    dq(0) = std::cos(0.5 * angle);
    dq.tail<3>() = (std::sin(0.5 * angle) / angle) * dtheta;
  }
  Vector4 q = quaternion_product(x.segment<4>(idx::kQuaternion), dq);
  out.segment<4>(idx::kQuaternion) = q / q.norm();
  out.segment<3>(idx::kVelocity) += delta.segment<3>(6);
  out.segment<3>(idx::kAngularVelocity) += delta.segment<3>(9);
  return out;
}

StateIncrement state_difference(const State& from, const State& to) {
  StateIncrement d;
  d.segment<3>(0) = to.segment<3>(idx::kPosition) - from.segment<3>(idx::kPosition);
  Vector4 inverse = from.segment<4>(idx::kQuaternion);
  inverse.tail<3>() = -inverse.tail<3>();
  Vector4 dq = quaternion_product(inverse, to.segment<4>(idx::kQuaternion));
  if (dq(0) < 0.0) dq = -dq;  // shortest rotation
  const double s = dq.tail<3>().norm();
  const double angle = 2.0 * std::atan2(s, dq(0));
  d.segment<3>(3) = (s < 1e-12) ? Vector3(2.0 * dq.tail<3>()) : Vector3((angle / s) * dq.tail<3>());
  d.segment<3>(6) = to.segment<3>(idx::kVelocity) - from.segment<3>(idx::kVelocity);
  d.segment<3>(9) = to.segment<3>(idx::kAngularVelocity) - from.segment<3>(idx::kAngularVelocity);
  return d;
}

void squared_length_residuals(const RobotModel& model, const State& x, const Input& lengths,
                              Input& residual, CableJacobian& jacobian) {
  const Matrix3 rot = rotation_matrix(x.segment<4>(idx::kQuaternion));
  const Vector3 r = x.segment<3>(idx::kPosition);
  for (int i = 0; i < kCables; ++i) {
    const Vector3 b = model.anchors.col(i);
    const Vector3 l = model.outlets.col(i) - r - rot * b;
    const double length = std::max(lengths(i), kMinLength);
    const double inv = 1.0 / length;
    residual(i) = 0.5 * (l.squaredNorm() - lengths(i) * lengths(i)) * inv;
    // ∂l/∂δr = −I, ∂l/∂δθ = R [b]×  ⇒  lᵀ R [b]× = ((Rᵀ l) × b)ᵀ
    jacobian.block<1, 3>(i, 0) = -inv * l.transpose();
    jacobian.block<1, 3>(i, 3) = inv * (rot.transpose() * l).cross(b).transpose();
  }
}

CableJacobian length_rate_matrix(const RobotModel& model, const State& x) {
  return -structure_matrix(model, x).transpose();
}

ForwardKinematicsResult solve_forward_kinematics(const RobotModel& model, const Input& lengths,
                                                 CableMask mask, int max_iterations,
                                                 double step_tolerance, double initial_damping,
                                                 State& x) {
  ForwardKinematicsResult result;
  // Unused cables get zero rows (assigned, not multiplied: their lengths may be anything).
  const auto evaluate = [&](const State& at, Input& e, CableJacobian& j) {
    squared_length_residuals(model, at, lengths, e, j);
    for (int i = 0; i < kCables; ++i) {
      if (in_mask(mask, i)) continue;
      e(i) = 0.0;
      j.row(i).setZero();
    }
    return 0.5 * e.squaredNorm();
  };
  Input e;
  CableJacobian j;
  double cost = evaluate(x, e, j);
  double damping = initial_damping;
  Eigen::LDLT<Matrix6> ldlt;
  State candidate;
  Input e_new;
  CableJacobian j_new;

  while (result.iterations < max_iterations) {
    ++result.iterations;
    const Matrix6 normal = j.transpose() * j;
    const Vector6 gradient = j.transpose() * e;
    Matrix6 damped = normal;
    damped.diagonal() += damping * normal.diagonal();
    ldlt.compute(damped);
    if (ldlt.info() != Eigen::Success) break;
    const Vector6 step = -ldlt.solve(gradient);
    if (!step.allFinite()) break;
    result.step_norm = step.cwiseAbs().maxCoeff();
    StateIncrement delta = StateIncrement::Zero();
    delta.head<6>() = step;
    candidate = retract(x, delta);
    if (result.step_norm < step_tolerance) {
      x = candidate;
      result.converged = true;
      break;
    }
    const double cost_new = evaluate(candidate, e_new, j_new);
    if (cost_new <= cost) {
      x = candidate;
      e = e_new;
      j = j_new;
      cost = cost_new;
      damping = std::max(0.1 * damping, initial_damping);
    } else {
      damping = std::max(10.0 * damping, 1e-6);  // towards gradient descent
    }
  }
  return result;
}

double analyze_residuals(const CableJacobian& design, const Input& residual, CableMask mask,
                         Input& normalized, Input& redundancy) {
  Matrix6 normal = Matrix6::Zero();
  int used = 0;
  double sum = 0.0;
  for (int i = 0; i < kCables; ++i) {
    if (!in_mask(mask, i)) continue;
    normal.noalias() += design.row(i).transpose() * design.row(i);
    sum += residual(i) * residual(i);
    ++used;
  }
  normalized.setZero();
  redundancy.setZero();
  if (used == 0) return 0.0;
  const Eigen::LDLT<Matrix6> ldlt(normal);
  if (ldlt.info() == Eigen::Success && ldlt.isPositive()) {
    for (int i = 0; i < kCables; ++i) {
      if (!in_mask(mask, i)) continue;
      const Vector6 d = design.row(i).transpose();
      const double share = 1.0 - d.dot(ldlt.solve(d));
      if (share > kMinRedundancy) {
        redundancy(i) = share;
        normalized(i) = residual(i) / std::sqrt(share);
      }
    }
  }
  return std::sqrt(sum / used);
}

int most_likely_faulty_cable(const Input& residual, const Input& redundancy, CableMask mask,
                             const Input& mismatch, CableMask mismatch_mask, double residual_std,
                             double mismatch_std) {
  const double wr = 1.0 / (residual_std * residual_std);
  const double wm = 1.0 / (mismatch_std * mismatch_std);
  int best = -1;
  double best_gain = 0.0;
  for (int j = 0; j < kCables; ++j) {
    if (!in_mask(mask, j)) continue;
    const bool with_mismatch = in_mask(mismatch_mask, j);
    // A length error δ on cable j: residual −(I − H) e_j δ, mismatch +δ on encoder j.
    const double num = -residual(j) * wr + (with_mismatch ? mismatch(j) * wm : 0.0);
    const double den = redundancy(j) * wr + (with_mismatch ? wm : 0.0);
    if (!(den > 0.0)) continue;
    const double gain = num * num / den;
    if (gain > best_gain) {
      best_gain = gain;
      best = j;
    }
  }
  return best;
}

Vector6 twist_from_length_rates(const CableJacobian& m, const Input& rates, CableMask mask,
                                const Vector3& gyro, double gyro_weight, Input& residual) {
  Matrix6 normal = Matrix6::Zero();
  Vector6 rhs = Vector6::Zero();
  for (int i = 0; i < kCables; ++i) {
    if (!in_mask(mask, i)) continue;
    normal.noalias() += m.row(i).transpose() * m.row(i);
    rhs += m.row(i).transpose() * rates(i);
  }
  normal.diagonal().tail<3>().array() += gyro_weight;
  rhs.tail<3>() += gyro_weight * gyro;
  const Eigen::LDLT<Matrix6> ldlt(normal);
  Vector6 twist = Vector6::Zero();
  if (ldlt.info() == Eigen::Success && ldlt.isPositive()) twist = ldlt.solve(rhs);
  if (!twist.allFinite()) twist.setZero();
  for (int i = 0; i < kCables; ++i)
    residual(i) = in_mask(mask, i) ? m.row(i).dot(twist) - rates(i) : 0.0;
  return twist;
}

}  // namespace cablecue::estimator
