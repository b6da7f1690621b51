#pragma once
/// @file
/// Dimensions and fixed-size linear-algebra types of the cable-robot problem (docs/conventions.md).

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <Eigen/LU>

namespace cablecue {

inline constexpr int kNx = 13;     ///< state [r, q, v, ω]
inline constexpr int kNu = 8;      ///< cable tensions
inline constexpr int kNy = 6;      ///< output [f, ω]
inline constexpr int kCables = 8;  ///< number of cables (= kNu)

using Vector3 = Eigen::Vector3d;
using Vector4 = Eigen::Vector4d;
using Vector6 = Eigen::Matrix<double, 6, 1>;
using Matrix3 = Eigen::Matrix3d;
using State = Eigen::Matrix<double, kNx, 1>;
using Input = Eigen::Matrix<double, kNu, 1>;
using Output = Eigen::Matrix<double, kNy, 1>;
using StateMatrix = Eigen::Matrix<double, kNx, kNx>;
using InputMatrix = Eigen::Matrix<double, kNx, kNu>;
using OutputStateMatrix = Eigen::Matrix<double, kNy, kNx>;
using OutputInputMatrix = Eigen::Matrix<double, kNy, kNu>;
using CablePoints = Eigen::Matrix<double, 3, kCables>;
using StructureMatrix = Eigen::Matrix<double, 6, kCables>;

/// Offsets of the state blocks in x = [r, q, v, ω].
namespace idx {
inline constexpr int kPosition = 0;
inline constexpr int kQuaternion = 3;
inline constexpr int kVelocity = 7;
inline constexpr int kAngularVelocity = 10;
}  // namespace idx

}  // namespace cablecue
