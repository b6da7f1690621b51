#pragma once
/// @file
/// Nonlinear MPC by the real-time iteration (Diehl 2001; paper §3.3): one Gauss–Newton SQP step
/// per sample, split into
///  - `prepare()`: shift the trajectory, integrate and linearise every stage with RK4
///    sensitivities, build the QP's dynamics, Hessian and bounds — everything that needs neither
///    the new state nor the newest reference;
///  - `feedback(x0)`: initial-value embedding, the reference-dependent gradient, the QP solve,
///    and the update of the trajectory; returns u_0.
/// The OCP is the paper's eq. (7)–(9) with Table 2 defaults and the two changes of
/// docs/controller.md (rotational-workspace bounds on the quaternion's vector part, û at the static
/// equilibrium), both switchable in `ControllerSettings`. Forces are in kN inside the QP and in N
/// outside.
///
/// With `Objective::kPerceived` (docs/controller.md, "Perceived objective") the QP's state is
/// [x; w]: w (kVestibularStates) are the states of the vestibular models driven by the predicted
/// output, w_{k+1} = A_v w_k + B_v y(x_k, u_k), and the stage cost tracks the perceived output
/// C_v w_k against the reference's, C_v w̄_k, where w̄ runs the same models over ŷ_0 … ŷ_N; w_0 is
/// the rider's state, advanced each feedback with the output of the measured state and the
/// applied input. The bounds, the RTI split and the iteration cap are the physical objective's.
///
/// All memory is sized in the constructor; prepare(), feedback(), set_reference() and
/// set_weights() allocate nothing and throw nothing.

#include <vector>

#include "cablecue/control/controller_settings.hpp"
#include "cablecue/control/cost_weights.hpp"
#include "cablecue/control/reference_prediction.hpp"
#include "cablecue/control/vestibular_model.hpp"
#include "cablecue/model/machine.hpp"
#include "cablecue/model/robot_model.hpp"
#include "cablecue/qp/ocp_qp.hpp"
#include "cablecue/qp/qp_solver.hpp"

namespace cablecue::control {

/// What feedback() did.
struct FeedbackResult {
  qp::QpStatus qp_status = qp::QpStatus::kInvalidInput;
  int qp_iterations = 0;
  /// True when the QP result was not used and u0 is the shifted previous solution.
  bool used_fallback = false;
  Input u0 = Input::Zero();  ///< cable forces to apply, N (always finite, inside the bounds)
};

class RtiController {
 public:
  /// Builds the OCP for the machine and settings. Throws std::invalid_argument (set-up only)
  /// when the settings are inconsistent or no static force distribution exists.
  RtiController(const MachineParameters& machine, const ControllerSettings& settings);

  int horizon() const { return n_; }
  double sample_time() const { return settings_.sample_time; }
  const ControllerSettings& settings() const { return settings_; }
  const RobotModel& model() const { return model_; }

  /// Trajectory guess at x (velocities kept) with the input reference û on every stage.
  void initialize(const State& x);

  /// ŷ_0 … ŷ_N (6 × (N+1)); used by the next feedback(). Non-finite samples are rejected
  /// (returns false, the previous reference stays).
  bool set_reference(const Eigen::Ref<const ReferenceHorizon>& reference);
  /// New weights, used from the next feedback() on. Invalid weights are rejected (false).
  bool set_weights(const CostWeights& weights);
  const CostWeights& weights() const { return weights_; }
  /// Moves the neutral pose x̂ (upright, at rest, at `position`) and, with the static-equilibrium
  /// input reference, û with it; used from the next feedback() on. Rejected (false, nothing
  /// changed) when the position is not finite, outside the position box, or has no static force
  /// distribution. Allocation-free: `park` and live reloads call it on the cycle thread.
  bool set_neutral_position(const Vector3& position);
  /// How û is chosen (static equilibrium at x̂, or uniform `uniform_kN`), effective from the next
  /// feedback(). Rejected (false, nothing changed) when not finite, outside the force bounds or
  /// without a static force distribution. Allocation-free.
  bool set_input_reference(InputReferenceMode mode, double uniform_kN);

  /// Preparation phase.
  void prepare();
  /// Feedback phase for the measured (estimated) state x0.
  FeedbackResult feedback(const State& x0);
  /// One more Gauss–Newton step at the same sample, after feedback(): re-linearise at the
  /// trajectory it left (no shift) and solve again from x0. Calling it K − 1 times turns the
  /// RTI into an SQP with K iterations per sample — for offline studies of how far one
  /// iteration is from the converged NMPC; the real-time path does not call it.
  FeedbackResult iterate(const State& x0);

  /// Perceived output of the platform and of the reference at the sample of the last
  /// feedback() (the vestibular models run in either objective).
  Output perceived_output() const { return vs_.c * w_platform_previous_; }
  Output perceived_reference() const { return vs_.c * w_reference_previous_; }
  /// The rider's vestibular state (the platform's) and the reference's, for the next feedback().
  const VestibularVector& vestibular_state() const { return w_platform_; }
  const VestibularVector& reference_vestibular_state() const { return w_reference_; }

  /// Input reference û (N) and neutral state x̂ the cost tracks.
  Input input_reference() const { return 1000.0 * u_ref_kN_; }
  const State& state_reference() const { return x_ref_; }

  /// Predicted trajectory after the last feedback (inputs in N).
  const State& predicted_state(int k) const { return x_[static_cast<std::size_t>(k)]; }
  Input predicted_input(int k) const { return 1000.0 * u_[static_cast<std::size_t>(k)]; }

  /// The QP as the last feedback() solved it (for dumps), and its solution.
  const qp::OcpQp& qp() const { return qp_; }
  const qp::OcpQpSolution& qp_solution() const { return solution_; }
  qp::OcpQpSolver& qp_solver() { return solver_; }

 private:
  /// The feedback's update adds to the quaternions; back onto the unit sphere before linearising.
  void normalize_quaternions();
  /// W_y, or its fraction `perception.physical_weight` with the perceived objective.
  Output physical_output_weight() const;
  /// The perceived objective's constant QP blocks (A_v, the w block of Q), once at set-up.
  void set_perception_blocks();
  void build_cost_hessian();
  void build_cost_gradient();
  void build_bounds();
  /// The reference's vestibular states w̄_0 … w̄_N over ŷ (from w_reference_).
  void propagate_reference_perception();
  /// After feedback: the perceived outputs of this sample, both vestibular states one sample on.
  void advance_perception(const Output& y_platform);
  bool set_references(const Vector3& position, InputReferenceMode mode, double uniform_kN);

  MachineParameters machine_;
  ControllerSettings settings_;
  RobotModel model_;
  int n_;

  CostWeights weights_;
  bool hessian_stale_ = true;
  bool shift_pending_ = false;
  State x_ref_;
  Input u_ref_kN_;
  Input u_min_kN_, u_max_kN_;
  State x_min_, x_max_, x_min_terminal_, x_max_terminal_;
  std::vector<int> bounded_states_, bounded_states_terminal_;

  // Trajectory (linearisation point): x_k (k = 0 … N), u_k in kN (k < N).
  std::vector<State> x_;
  std::vector<Input> u_;
  // Linearisation per stage.
  std::vector<Output> y_;
  std::vector<OutputStateMatrix> dydx_;
  std::vector<OutputInputMatrix> dydu_;
  ReferenceHorizon reference_;

  // Vestibular models (both objectives) and, with the perceived objective, their QP states.
  bool perceived_;
  VestibularModel vestibular_;
  VestibularSystem vs_;
  Eigen::Matrix<double, kVestibularStates, kVestibularStates>
      perceived_hessian_;  ///< C_vᵀW_pC_v + εI
  /// The perceived error after the horizon of a deviation at N (discrete Lyapunov) + εI.
  Eigen::Matrix<double, kVestibularStates, kVestibularStates> perceived_terminal_hessian_;
  VestibularVector w_platform_, w_reference_;
  /// Before the last feedback: this sample's, which the perceived outputs are read from.
  VestibularVector w_platform_previous_, w_reference_previous_;
  std::vector<VestibularVector> w_;      ///< linearisation point w_0 … w_N
  std::vector<VestibularVector> w_bar_;  ///< the reference's w̄_0 … w̄_N

  qp::OcpQp qp_;
  qp::OcpQpSolver solver_;
  qp::OcpQpSolution solution_;
};

}  // namespace cablecue::control
