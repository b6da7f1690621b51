#pragma once
/// @file
/// Cable-force distribution: tensions u with W u = w and u_min ≤ u ≤ u_max, nearest to a
/// preferred u_ref in the Euclidean norm. Exact for 8 cables and 6 DOF (a 2-D null space):
/// the problem reduces to the minimum-norm point of a polygon, found by enumerating its faces.

#include "cablecue/model/types.hpp"

namespace cablecue {

enum class ForceDistributionStatus {
  kFeasible,    ///< forces found
  kInfeasible,  ///< no tension distribution within the bounds produces the wrench
  kSingular,    ///< the structure matrix has rank < 6 (singular pose)
};

struct ForceDistribution {
  ForceDistributionStatus status = ForceDistributionStatus::kInfeasible;
  Input forces = Input::Zero();  ///< valid when status == kFeasible
};

/// Solves min ‖u − u_ref‖² s.t. W u = wrench, u_min ≤ u_i ≤ u_max.
ForceDistribution distribute_forces(const StructureMatrix& w, const Vector6& wrench,
                                    const Input& u_ref, double u_min, double u_max);

const char* to_string(ForceDistributionStatus status);

/// How `distribute_wrench` met the wrench.
enum class WrenchDistributionStatus {
  kExact,      ///< the whole wrench
  kScaled,     ///< only a scaled-back dynamic part of it (`wrench_scale` < 1)
  kSaturated,  ///< not even the static wrench: least-squares forces clamped to the bounds
};

struct WrenchDistribution {
  WrenchDistributionStatus status = WrenchDistributionStatus::kSaturated;
  Input forces = Input::Zero();  ///< always within [u_min, u_max]
  double wrench_scale = 0.0;     ///< fraction of the dynamic wrench the forces produce
};

/// Forces for `wrench` (= `wrench_static` + a dynamic part); when no distribution within the
/// bounds exists, for the largest fraction s of the dynamic part, wrench_static + s (wrench −
/// wrench_static), found by bisection (8 steps); when not even the static wrench has one, the
/// least-squares forces nearest to `u_ref`, clamped. Allocates nothing.
WrenchDistribution distribute_wrench(const StructureMatrix& w, const Vector6& wrench,
                                     const Vector6& wrench_static, const Input& u_ref, double u_min,
                                     double u_max);

}  // namespace cablecue
