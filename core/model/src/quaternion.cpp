#include "cablecue/model/quaternion.hpp"

#include <algorithm>
#include <cmath>

namespace cablecue {

Matrix3 skew(const Vector3& w) {
  Matrix3 s;
  s << 0.0, -w.z(), w.y(), w.z(), 0.0, -w.x(), -w.y(), w.x(), 0.0;
  return s;
}

Matrix3 rotation_matrix(const Vector4& q) {
  const Vector3 qv = q.tail<3>();
  return (q(0) * q(0) - qv.squaredNorm()) * Matrix3::Identity() + 2.0 * qv * qv.transpose() +
         2.0 * q(0) * skew(qv);
}

Eigen::Matrix<double, 3, 4> rotate_jacobian(const Vector4& q, const Vector3& w) {
  const Vector3 qv = q.tail<3>();
  Eigen::Matrix<double, 3, 4> j;
  j.col(0) = 2.0 * q(0) * w + 2.0 * qv.cross(w);
  j.rightCols<3>() = -2.0 * w * qv.transpose() + 2.0 * qv.dot(w) * Matrix3::Identity() +
                     2.0 * qv * w.transpose() - 2.0 * q(0) * skew(w);
  return j;
}

Eigen::Matrix<double, 3, 4> rotate_transpose_jacobian(const Vector4& q, const Vector3& w) {
  const Vector3 qv = q.tail<3>();
  Eigen::Matrix<double, 3, 4> j;
  j.col(0) = 2.0 * q(0) * w - 2.0 * qv.cross(w);
  j.rightCols<3>() = -2.0 * w * qv.transpose() + 2.0 * qv.dot(w) * Matrix3::Identity() +
                     2.0 * qv * w.transpose() + 2.0 * q(0) * skew(w);
  return j;
}

Vector4 quaternion_product(const Vector4& p, const Vector4& q) {
  Vector4 r;
  r(0) = p(0) * q(0) - p.tail<3>().dot(q.tail<3>());
  r.tail<3>() = p(0) * q.tail<3>() + q(0) * p.tail<3>() + p.tail<3>().cross(q.tail<3>());
  return r;
}

Vector4 quaternion_from_euler(double roll, double pitch, double yaw) {
  const double cr = std::cos(0.5 * roll), sr = std::sin(0.5 * roll);
  const double cp = std::cos(0.5 * pitch), sp = std::sin(0.5 * pitch);
  const double cy = std::cos(0.5 * yaw), sy = std::sin(0.5 * yaw);
  return Vector4{cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                 cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy};
}

Vector3 euler_from_quaternion(const Vector4& q) {
  const double w = q(0), x = q(1), y = q(2), z = q(3);
  const double roll = std::atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y));
  const double pitch = std::asin(std::clamp(2.0 * (w * y - z * x), -1.0, 1.0));
  const double yaw = std::atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z));
  return Vector3{roll, pitch, yaw};
}

}  // namespace cablecue
