#pragma once
/// @file
/// High-accuracy verification plant: the paper's rigid-body model, eq. (2), integrated by SUNDIALS
/// CVODES (Adams–Moulton, fixed-point iteration) with piecewise-constant cable tensions over each
/// step (docs/machine.md). The CVODES memory is created once and re-initialised at every step,
/// because the input jumps there. The quaternion is left as integrated (no normalisation); its norm
/// is reported so that callers can check the integration.

#include <memory>

#include "cablecue/model/machine.hpp"
#include "cablecue/model/robot_model.hpp"
#include "cablecue/model/types.hpp"
#include "cablecue/plant/plant_settings.hpp"

namespace cablecue::plant {

/// Result of a plant operation.
enum class PlantStatus {
  kOk,               ///< done
  kInvalidArgument,  ///< non-finite or out-of-range argument: nothing was changed
  kSolverFailure,    ///< CVODES returned an error (see last_solver_flag()): state unchanged
};

const char* to_string(PlantStatus status);

/// Cumulative CVODES counters since construction.
struct IntegratorStatistics {
  long steps = 0;                 ///< internal integration steps
  long rhs_evaluations = 0;       ///< right-hand-side calls
  long jacobian_evaluations = 0;  ///< Jacobian evaluations (Newton solvers only)
  long error_test_failures = 0;   ///< rejected steps
  long nonlinear_failures = 0;    ///< nonlinear-solver convergence failures
};

/// The paper's model integrated to tight tolerances. Not copyable (owns the CVODES memory).
class RigidBodyPlant {
 public:
  /// Creates the CVODES memory once. Throws std::invalid_argument (set-up only) if a tolerance
  /// is not positive, std::runtime_error if SUNDIALS cannot be set up.
  RigidBodyPlant(const MachineParameters& machine, const PlantSettings& settings);
  ~RigidBodyPlant();
  RigidBodyPlant(const RigidBodyPlant&) = delete;
  RigidBodyPlant& operator=(const RigidBodyPlant&) = delete;

  /// Sets the state and the time (kInvalidArgument if not finite).
  PlantStatus reset(const State& x0, double t0 = 0.0);

  /// Integrates over [t, t + dt] with the constant tensions u (N). dt must be positive and
  /// everything finite (else kInvalidArgument). On a CVODES failure the state and time are left
  /// as they were before the call and kSolverFailure is returned.
  PlantStatus step(const Input& u, double dt);

  const State& state() const { return x_; }
  double time() const { return t_; }
  /// ‖q‖ of the integrated quaternion (1 up to the integration error).
  double quaternion_norm() const;
  const RobotModel& model() const { return model_; }
  /// The CVODES return flag of the last step (CV_SUCCESS = 0, negative on failure).
  int last_solver_flag() const { return last_flag_; }
  IntegratorStatistics statistics() const;

 private:
  struct Solver;  // CVODES objects and the input seen by the right-hand side

  RobotModel model_;
  State x_;
  double t_ = 0.0;
  int last_flag_ = 0;
  std::unique_ptr<Solver> solver_;
};

}  // namespace cablecue::plant
