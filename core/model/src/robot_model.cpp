#include "cablecue/model/robot_model.hpp"

#include "cablecue/model/quaternion.hpp"

namespace cablecue {

RobotModel::RobotModel(const MachineParameters& machine)
    : mass(machine.mass),
      inverse_mass(1.0 / machine.mass),
      inertia(machine.inertia),
      inverse_inertia(machine.inertia.inverse()),
      gravity(machine.gravity),
      outlets(machine.outlets),
      anchors(machine.anchors) {}

CablePoints cable_vectors(const RobotModel& model, const State& x) {
  const Matrix3 rot = rotation_matrix(x.segment<4>(idx::kQuaternion));
  CablePoints l = model.outlets - rot * model.anchors;
  l.colwise() -= x.segment<3>(idx::kPosition);
  return l;
}

Input cable_lengths(const RobotModel& model, const State& x) {
  return cable_vectors(model, x).colwise().norm().transpose();
}

StructureMatrix structure_matrix(const RobotModel& model, const State& x) {
  const Matrix3 rot = rotation_matrix(x.segment<4>(idx::kQuaternion));
  const CablePoints l = cable_vectors(model, x);
  StructureMatrix w;
  for (int i = 0; i < kCables; ++i) {
    const Vector3 n = l.col(i).normalized();
    w.col(i).head<3>() = n;
    w.col(i).tail<3>() = model.anchors.col(i).cross(rot.transpose() * n);
  }
  return w;
}

Vector6 static_wrench(const RobotModel& model, const State& /*x*/) {
  Vector6 w;
  w.head<3>() = -model.mass * model.gravity;
  w.tail<3>().setZero();
  return w;
}

State state_derivative(const RobotModel& model, const State& x, const Input& u) {
  const Vector4 q = x.segment<4>(idx::kQuaternion);
  const Vector3 omega = x.segment<3>(idx::kAngularVelocity);
  const Matrix3 rot = rotation_matrix(q);
  Vector3 force = Vector3::Zero();
  Vector3 torque = Vector3::Zero();
  for (int i = 0; i < kCables; ++i) {
    const Vector3 l =
        model.outlets.col(i) - x.segment<3>(idx::kPosition) - rot * model.anchors.col(i);
    const Vector3 f = l * (u(i) / l.norm());
    force += f;
    torque += model.anchors.col(i).cross(rot.transpose() * f);
  }
  State xdot;
  xdot.segment<3>(idx::kPosition) = x.segment<3>(idx::kVelocity);
  // q̇ = ½ Gᵀ ω = ½ q ⊗ (0, ω)
  xdot(3) = 0.5 * (-q(1) * omega(0) - q(2) * omega(1) - q(3) * omega(2));
  xdot(4) = 0.5 * (q(0) * omega(0) - q(3) * omega(1) + q(2) * omega(2));
  xdot(5) = 0.5 * (q(3) * omega(0) + q(0) * omega(1) - q(1) * omega(2));
  xdot(6) = 0.5 * (-q(2) * omega(0) + q(1) * omega(1) + q(0) * omega(2));
  xdot.segment<3>(idx::kVelocity) = model.inverse_mass * force + model.gravity;
  xdot.segment<3>(idx::kAngularVelocity) =
      model.inverse_inertia * (torque - omega.cross(model.inertia * omega));
  return xdot;
}

namespace {

/// Sum of cable forces and torques with their derivatives w.r.t. r, q and u.
struct WrenchDerivatives {
  Vector3 force;                            // Σ F_i (W)
  Vector3 torque;                           // Σ b_i × Rᵀ F_i (P)
  Matrix3 dforce_dr;                        // ∂force/∂r
  Eigen::Matrix<double, 3, 4> dforce_dq;    // ∂force/∂q
  Eigen::Matrix<double, 3, kNu> dforce_du;  // ∂force/∂u
  Matrix3 dtorque_dr;
  Eigen::Matrix<double, 3, 4> dtorque_dq;
  Eigen::Matrix<double, 3, kNu> dtorque_du;
};

void wrench_derivatives(const RobotModel& model, const State& x, const Input& u, const Matrix3& rot,
                        WrenchDerivatives& d) {
  const Vector4 q = x.segment<4>(idx::kQuaternion);
  d.force.setZero();
  d.torque.setZero();
  d.dforce_dr.setZero();
  d.dforce_dq.setZero();
  d.dtorque_dr.setZero();
  d.dtorque_dq.setZero();
  for (int i = 0; i < kCables; ++i) {
    const Vector3 b = model.anchors.col(i);
    const Vector3 l = model.outlets.col(i) - x.segment<3>(idx::kPosition) - rot * b;
    const double inv_len = 1.0 / l.norm();
    const Vector3 n = l * inv_len;
    // ∂n/∂l = (I − n nᵀ)/‖l‖;  ∂l/∂r = −I;  ∂l/∂q = −∂(R b)/∂q
    const Matrix3 dn_dl = (Matrix3::Identity() - n * n.transpose()) * inv_len;
    const Eigen::Matrix<double, 3, 4> dn_dq = -dn_dl * rotate_jacobian(q, b);
    const Vector3 rtn = rot.transpose() * n;
    const Matrix3 bx = skew(b);
    d.force += u(i) * n;
    d.torque += u(i) * b.cross(rtn);
    d.dforce_dr -= u(i) * dn_dl;
    d.dforce_dq += u(i) * dn_dq;
    d.dforce_du.col(i) = n;
    const Matrix3 bx_rt = bx * rot.transpose();
    d.dtorque_dr -= u(i) * bx_rt * dn_dl;
    d.dtorque_dq += u(i) * (bx * rotate_transpose_jacobian(q, n) + bx_rt * dn_dq);
    d.dtorque_du.col(i) = b.cross(rtn);
  }
}

}  // namespace

void state_derivative_jacobian(const RobotModel& model, const State& x, const Input& u, State& xdot,
                               StateMatrix& dfdx, InputMatrix& dfdu) {
  const Vector4 q = x.segment<4>(idx::kQuaternion);
  const Vector3 omega = x.segment<3>(idx::kAngularVelocity);
  const Matrix3 rot = rotation_matrix(q);
  WrenchDerivatives d;
  wrench_derivatives(model, x, u, rot, d);

  dfdx.setZero();
  dfdu.setZero();
  // ṙ = v
  xdot.segment<3>(idx::kPosition) = x.segment<3>(idx::kVelocity);
  dfdx.block<3, 3>(idx::kPosition, idx::kVelocity).setIdentity();
  // q̇ = ½ Ω(ω) q = ½ G(q)ᵀ ω
  Eigen::Matrix4d big_omega;
  big_omega << 0.0, -omega(0), -omega(1), -omega(2),  //
      omega(0), 0.0, omega(2), -omega(1),             //
      omega(1), -omega(2), 0.0, omega(0),             //
      omega(2), omega(1), -omega(0), 0.0;
  Eigen::Matrix<double, 4, 3> gt;
  gt << -q(1), -q(2), -q(3),  //
      q(0), -q(3), q(2),      //
      q(3), q(0), -q(1),      //
      -q(2), q(1), q(0);
  xdot.segment<4>(idx::kQuaternion) = 0.5 * gt * omega;
  dfdx.block<4, 4>(idx::kQuaternion, idx::kQuaternion) = 0.5 * big_omega;
  dfdx.block<4, 3>(idx::kQuaternion, idx::kAngularVelocity) = 0.5 * gt;
  // v̇ = Σ F / m + g
  xdot.segment<3>(idx::kVelocity) = model.inverse_mass * d.force + model.gravity;
  dfdx.block<3, 3>(idx::kVelocity, idx::kPosition) = model.inverse_mass * d.dforce_dr;
  dfdx.block<3, 4>(idx::kVelocity, idx::kQuaternion) = model.inverse_mass * d.dforce_dq;
  dfdu.block<3, kNu>(idx::kVelocity, 0) = model.inverse_mass * d.dforce_du;
  // ω̇ = I⁻¹ (τ − ω × I ω)
  const Vector3 i_omega = model.inertia * omega;
  xdot.segment<3>(idx::kAngularVelocity) =
      model.inverse_inertia * (d.torque - omega.cross(i_omega));
  dfdx.block<3, 3>(idx::kAngularVelocity, idx::kPosition) = model.inverse_inertia * d.dtorque_dr;
  dfdx.block<3, 4>(idx::kAngularVelocity, idx::kQuaternion) = model.inverse_inertia * d.dtorque_dq;
  dfdx.block<3, 3>(idx::kAngularVelocity, idx::kAngularVelocity) =
      -model.inverse_inertia * (skew(omega) * model.inertia - skew(i_omega));
  dfdu.block<3, kNu>(idx::kAngularVelocity, 0) = model.inverse_inertia * d.dtorque_du;
}

Output output(const RobotModel& model, const State& x, const Input& u) {
  const Matrix3 rot = rotation_matrix(x.segment<4>(idx::kQuaternion));
  Vector3 force = Vector3::Zero();
  for (int i = 0; i < kCables; ++i) {
    const Vector3 l =
        model.outlets.col(i) - x.segment<3>(idx::kPosition) - rot * model.anchors.col(i);
    force += l * (u(i) / l.norm());
  }
  Output y;
  // f = Rᵀ (g − v̇) = −Rᵀ Σ F / m
  y.head<3>() = -model.inverse_mass * (rot.transpose() * force);
  y.tail<3>() = x.segment<3>(idx::kAngularVelocity);
  return y;
}

void output_jacobian(const RobotModel& model, const State& x, const Input& u, Output& y,
                     OutputStateMatrix& dydx, OutputInputMatrix& dydu) {
  const Vector4 q = x.segment<4>(idx::kQuaternion);
  const Matrix3 rot = rotation_matrix(q);
  WrenchDerivatives d;
  wrench_derivatives(model, x, u, rot, d);
  const double s = -model.inverse_mass;
  y.head<3>() = s * (rot.transpose() * d.force);
  y.tail<3>() = x.segment<3>(idx::kAngularVelocity);
  dydx.setZero();
  dydx.block<3, 3>(0, idx::kPosition) = s * rot.transpose() * d.dforce_dr;
  dydx.block<3, 4>(0, idx::kQuaternion) =
      s * (rotate_transpose_jacobian(q, d.force) + rot.transpose() * d.dforce_dq);
  dydx.block<3, 3>(3, idx::kAngularVelocity).setIdentity();
  dydu.setZero();
  dydu.topRows<3>() = s * rot.transpose() * d.dforce_du;
}

Output rest_output(const Vector3& gravity) {
  Output y = Output::Zero();
  y.head<3>() = gravity;
  return y;
}

State neutral_state(const Vector3& position) {
  State x = State::Zero();
  x.segment<3>(idx::kPosition) = position;
  x(idx::kQuaternion) = 1.0;
  return x;
}

}  // namespace cablecue
