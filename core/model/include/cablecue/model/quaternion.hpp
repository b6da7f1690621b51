#pragma once
/// @file
/// Unit quaternions, scalar first: q = (q0, q1, q2, q3) rotates platform frame P to world W.

#include "cablecue/model/types.hpp"

namespace cablecue {

/// R(q) = (q0² − |q_v|²) I + 2 q_v q_vᵀ + 2 q0 [q_v]×. Exact rotation for unit q; the same
/// quadratic form is used by the model so that its derivatives are consistent.
Matrix3 rotation_matrix(const Vector4& q);

/// d(R(q) w)/dq for a fixed vector w (3×4).
Eigen::Matrix<double, 3, 4> rotate_jacobian(const Vector4& q, const Vector3& w);

/// d(R(q)ᵀ w)/dq for a fixed vector w (3×4).
Eigen::Matrix<double, 3, 4> rotate_transpose_jacobian(const Vector4& q, const Vector3& w);

/// Hamilton product p ⊗ q.
Vector4 quaternion_product(const Vector4& p, const Vector4& q);

/// Quaternion of intrinsic z-y'-x'' Euler angles (yaw ψ, pitch θ, roll φ), radians.
Vector4 quaternion_from_euler(double roll, double pitch, double yaw);

/// Roll, pitch, yaw (z-y'-x'') of a unit quaternion, radians.
Vector3 euler_from_quaternion(const Vector4& q);

/// [w]× such that [w]× v = w × v.
Matrix3 skew(const Vector3& w);

}  // namespace cablecue
