#pragma once
/// @file
/// State estimation (docs/controller.md): the platform state [r, q, v, ω] from the eight winch
/// encoders (positions and velocities), the eight pulley load cells and, optionally, an IMU.
///
/// Each cycle `StateEstimator::update()`
///  1. converts the motor angles and velocities to cable lengths and length rates with the
///     winch model and the calibration taken at a known pose, and corrects them for the elastic
///     stretch of the cables from the measured tensions (EA of the machine's cables): the encoders
///     measure the drum side, the kinematics need the geometric length;
///  2. solves the forward kinematics — warm-started Levenberg–Marquardt on the squared-length
///     residuals, with a minimal (small-angle, platform-frame) rotation update of q;
///  3. fits the twist [v; ω] to the eight length rates by least squares (L̇ = −Wᵀ [v; ω]);
///  4. optionally runs an error-state EKF on [r, q, v, ω] and the eight load-cell biases that
///     predicts with the paper's eq. (2) driven by the measured forces and fuses the lengths,
///     the length rates and the IMU;
///  5. reports the health figures the safety layer watches: the RMS length residual of the
///     forward kinematics (8 cables, 6 DOF: 2 redundant measurements), per-cable normalised
///     residuals that name a faulty cable, a position/velocity consistency check per encoder,
///     the rate residual, load-cell readings outside a plausible range and non-finite input.
///
/// Cycles with fewer than seven valid cables (frames lost) have no redundancy: with the EKF
/// running they skip steps 2–3 and the EKF fuses the cables there are (kTooFewCables, a
/// warning); without it, six cables are solved and fewer rejected.
///
/// Model/data split as in Pinocchio: the constant robot and winch models live in the estimator,
/// every per-cycle quantity is a fixed-size member. update() allocates nothing, throws nothing
/// and never returns a non-finite estimate.
///
/// Configuration (section `estimator`, keys = the EstimatorSettings field names):
/// `sample_time`, `max_iterations`, `cold_start_iterations`, `step_tolerance`,
/// `initial_damping`, `compensate_cable_stretch`, `compensate_stretch_rate`, `force_min`,
/// `force_max`, `residual_rms_max`, `normalized_residual_max`, `position_rate_mismatch_max`,
/// `position_rate_mismatch_std`, `rate_residual_rms_max`, `isolate_faulty_cable`, `filter`
/// (`kinematic` | `ekf`), `enable_imu`, `length_noise_std`, `length_rate_noise_std`,
/// `force_noise_std`, `force_bias_std`, `force_bias_random_walk`, `missing_force_std`,
/// `acceleration_noise_std`,
/// `angular_acceleration_noise_std`, `gyro_noise_std`, `accelerometer_noise_std`,
/// `innovation_gate`. Units and defaults below.

#include <cstdint>
#include <limits>

#include "cablecue/model/imu_measurement.hpp"
#include "cablecue/model/machine.hpp"
#include "cablecue/model/robot_model.hpp"
#include "cablecue/model/types.hpp"
#include "cablecue/model/winch.hpp"
#include "cablecue/model/winch_measurements.hpp"

namespace cablecue::estimator {

// ---------------------------------------------------------------------------------------------
// Settings, inputs and outputs
// ---------------------------------------------------------------------------------------------

/// Which state the estimator delivers.
enum class EstimatorFilter {
  kKinematic,  ///< forward-kinematics pose and least-squares twist of the current cycle
  kEkf,        ///< error-state EKF fusing lengths, rates, measured forces (eq. 2) and the IMU
};

/// Parameters of the estimator (config section `estimator`). Everything but `filter` may change
/// while running (StateEstimator::set_settings), effective from the next update.
struct EstimatorSettings {
  double sample_time = 0.05;  ///< s, nominal time between two updates (> 0)

  // Forward kinematics (Levenberg–Marquardt).
  int max_iterations = 8;          ///< iteration cap per cycle when warm-started, 1 … 100
  int cold_start_iterations = 50;  ///< cap after calibrate()/reset(), 1 … 1000
  double step_tolerance = 1e-9;    ///< m and rad: converged when ‖step‖∞ falls below
  double initial_damping = 1e-9;   ///< LM damping μ relative to diag(JᵀJ), ≥ 0

  // Cable model.
  bool compensate_cable_stretch = true;  ///< geometric length = drum-side length + T λ / EA
  bool compensate_stretch_rate = true;   ///< add λ Ṫ / EA to the rates (Ṫ from the forces)

  // Health checks (what StateEstimate::faults reports).
  double force_min = 100.0;                 ///< N, lowest plausible load-cell reading
  double force_max = 20000.0;               ///< N, highest plausible load-cell reading
  double residual_rms_max = 0.2e-3;         ///< m, RMS length residual of the kinematics
  double normalized_residual_max = 0.3e-3;  ///< m, per cable |ρ_i| / √(1 − h_ii)
  /// m, |Δl − T (l̇_k + l̇_{k−1}) / 2| per encoder. The trapezoidal rule cannot follow the
  /// winch–cable modes (next to the sampling rate), so a clean run already shows a fraction of a
  /// millimetre: the threshold keeps a margin of 3 over it (test_state_estimator checks it).
  double position_rate_mismatch_max = 2e-3;
  double position_rate_mismatch_std = 2.5e-4;  ///< m, its noise, used to name a faulty cable
  /// m/s, RMS residual of the twist fit. The winch–cable modes move the drums against the
  /// platform during hard manoeuvres, so the threshold sits far above what a gentle motion gives.
  double rate_residual_rms_max = 0.1;
  /// When the checks name a faulty cable, solve again without it (7 cables remain) so that the
  /// estimate used for the controlled stop is not bent by the fault. Faults stay set.
  bool isolate_faulty_cable = true;

  // Filter.
  EstimatorFilter filter = EstimatorFilter::kEkf;
  /// Fuse the IMU when a measurement carries one (gyro in the twist fit; gyro and accelerometer
  /// in the EKF). The IMU sits at the centre of mass, axes along the platform frame.
  bool enable_imu = false;

  // EKF noise model (standard deviations).
  double length_noise_std = 2e-5;       ///< m, compensated cable length (also names faulty cables)
  double length_rate_noise_std = 1e-3;  ///< m/s, compensated length rate
  double force_noise_std = 5.0;         ///< N, load-cell white noise
  double force_bias_std = 30.0;         ///< N, prior of each load-cell bias
  double force_bias_random_walk = 0.1;  ///< N/√s, drift of the load-cell biases
  /// N per sample time, uncertainty of a load-cell reading held while its cable's readings are
  /// missing (lost frames): the held force drives the prediction with this much doubt per cycle
  /// of age. The default covers the largest load-cell change per cycle of the estimator's
  /// recorded test run at 2σ.
  double missing_force_std = 100.0;
  double acceleration_noise_std = 0.05;          ///< m/s², unmodelled linear acceleration
  double angular_acceleration_noise_std = 0.02;  ///< rad/s², unmodelled angular acceleration
  double gyro_noise_std = 2e-3;                  ///< rad/s
  double accelerometer_noise_std = 0.05;         ///< m/s²
  /// Normalised innovation squared above which the filter restarts from the kinematic estimate.
  double innovation_gate = 1e4;
};

/// nullptr when every setting is in range, otherwise the name of the first offending key.
const char* find_invalid_setting(const EstimatorSettings& settings);

/// What the estimator reads in one cycle: the winches (docs/can-protocol.md TPDO contents, in SI
/// units) and the optional IMU. Cables whose bit is clear in `winches.fresh` are not used (their
/// frames were lost). `winches.time` is when the readings were taken (the SYNC time); NaN: the
/// estimator assumes sample_time per cycle. With it, a late cycle does not look like an
/// encoder fault.
struct EstimatorMeasurements {
  WinchMeasurements winches;
  ImuMeasurement imu;
};

enum class EstimatorStatus {
  kOk,             ///< updated; every health check passed
  kFault,          ///< updated, but a health check failed (see faults): sensors not trusted
  kInputRejected,  ///< unusable readings (non-finite, < 6 cables): last good estimate kept
  kNotCalibrated,  ///< no calibration yet: nothing estimated
};

/// Fault bits of StateEstimate::faults.
enum class EstimatorFault : std::uint32_t {
  kNonFiniteInput = 1u << 0,        ///< a reading was NaN or infinite (the cycle was rejected)
  kTooFewCables = 1u << 1,          ///< fewer than 7 valid cables: no redundancy, health unknown
  kForceOutOfRange = 1u << 2,       ///< a load cell read outside [force_min, force_max]
  kLengthResidual = 1u << 3,        ///< kinematic residual above threshold (jump, stuck length)
  kPositionRateMismatch = 1u << 4,  ///< an encoder's position step disagrees with its velocity
  kRateResidual = 1u << 5,          ///< the length rates fit no rigid-body twist
  kNotConverged = 1u << 6,          ///< the forward kinematics hit its iteration cap
};
using EstimatorFaults = std::uint32_t;

constexpr bool has_fault(EstimatorFaults faults, EstimatorFault fault) {
  return (faults & static_cast<std::uint32_t>(fault)) != 0u;
}
const char* to_string(EstimatorStatus status);
const char* to_string(EstimatorFault fault);

/// The result of one update.
struct StateEstimate {
  EstimatorStatus status = EstimatorStatus::kNotCalibrated;
  EstimatorFaults faults = 0;
  State x = neutral_state();          ///< delivered state (EKF or kinematic, see settings), finite
  State kinematic = neutral_state();  ///< forward-kinematics pose and least-squares twist

  // Health.
  double residual_rms = 0.0;              ///< m, RMS length residual over the cables used
  Input length_residual = Input::Zero();  ///< ρ_i = ‖l_i(x)‖ − L_i, m (0 for unused cables)
  Input normalized_residual = Input::Zero();  ///< ρ_i / √(1 − h_ii), m
  /// 1 − h_ii: the share of a length error on cable i that shows in the residual (detectability).
  Input residual_redundancy = Input::Zero();
  double rate_residual_rms = 0.0;                ///< m/s, of the twist fit
  Input rate_residual = Input::Zero();           ///< m/s
  Input position_rate_mismatch = Input::Zero();  ///< m, per encoder
  /// Cable the checks name when the length residual or an encoder mismatch is flagged, −1 none:
  /// the most likely single faulty cable given both (a generalised likelihood-ratio test over
  /// the residual, 2 redundant dimensions, and the 8 mismatches), or — while the residual
  /// persists without a new mismatch — the cable isolated before.
  int suspect_cable = -1;
  CableMask suspect_cables = 0;  ///< every cable a per-cable check flagged this cycle
  CableMask out_of_range_forces = 0;
  /// Cable left out of the delivered estimate by isolate_faulty_cable, −1 none. It stays left
  /// out while the length residual with all cables remains above threshold (until reset()).
  int isolated_cable = -1;
  double isolated_residual_rms = 0.0;  ///< m, residual of the 7-cable solve (when isolated)

  // Measurements as used (geometric cable lengths and their rates).
  Input cable_length = Input::Zero();  ///< m
  Input cable_speed = Input::Zero();   ///< m/s
  CableMask used_cables = 0;

  // Solver figures.
  int iterations = 0;
  bool converged = false;
  double innovation_nis = 0.0;        ///< EKF normalised innovation squared (0 without EKF)
  std::uint64_t updates = 0;          ///< completed updates since calibration
  std::uint64_t rejected_inputs = 0;  ///< cycles rejected since calibration
  std::uint64_t filter_resets = 0;    ///< EKF restarts from the kinematic estimate
};

// ---------------------------------------------------------------------------------------------
// Building blocks (exposed for tests and tools)
// ---------------------------------------------------------------------------------------------

/// Derivative of eight per-cable quantities w.r.t. the pose increment [δr (W), δθ (P)].
using CableJacobian = Eigen::Matrix<double, kCables, 6>;
/// Error-state vector [δr, δθ, δv, δω] of the platform state.
using StateIncrement = Eigen::Matrix<double, 12, 1>;

/// x ⊞ δ: r + δr, q ⊗ exp(δθ / 2) (platform-frame rotation, renormalised), v + δv, ω + δω.
State retract(const State& x, const StateIncrement& delta);
/// The δ with from ⊞ δ = to (rotation part 2 asin‖(from⁻¹ ⊗ to)_vec‖ about its axis).
StateIncrement state_difference(const State& from, const State& to);

/// Squared-length residuals e_i = (‖l_i(x)‖² − L_i²) / (2 L_i) (metres to first order; the
/// squared form is quadratic in r, which makes Gauss–Newton converge from far away) and their
/// Jacobian w.r.t. [δr, δθ]: row i = [−l_iᵀ, l_iᵀ R [b_i]×] / L_i.
void squared_length_residuals(const RobotModel& model, const State& x, const Input& lengths,
                              Input& residual, CableJacobian& jacobian);

/// M(x) = −Wᵀ: L̇ = M [v; ω], and also ∂L/∂[δr, δθ] (the same matrix).
CableJacobian length_rate_matrix(const RobotModel& model, const State& x);

/// Outcome of solve_forward_kinematics.
struct ForwardKinematicsResult {
  int iterations = 0;
  bool converged = false;
  double step_norm = 0.0;  ///< ‖last step‖∞
};

/// Levenberg–Marquardt on squared_length_residuals over the cables in `mask` (≥ 6), starting
/// from and overwriting the pose of x (v, ω untouched).
ForwardKinematicsResult solve_forward_kinematics(const RobotModel& model, const Input& lengths,
                                                 CableMask mask, int max_iterations,
                                                 double step_tolerance, double initial_damping,
                                                 State& x);

/// Residual analysis of an over-determined fit with design matrix `design` (rows of the cables in
/// `mask`): redundancy numbers 1 − h_ii (h = the hat matrix D (DᵀD)⁻¹ Dᵀ) and normalised
/// residuals ρ_i / √(1 − h_ii). Cables without redundancy (1 − h_ii ≈ 0) and unused cables get
/// 0. Returns the RMS of ρ.
double analyze_residuals(const CableJacobian& design, const Input& residual, CableMask mask,
                         Input& normalized, Input& redundancy);

/// The single faulty cable that best explains the length residual ρ (= model − measured, with
/// its redundancy numbers) and the encoder mismatches (cables in `mismatch_mask`): maximises
/// g_j = (−ρ_j/σ_ρ² + m_j/σ_m²)² / ((1 − h_jj)/σ_ρ² + 1/σ_m²) over the cables in `mask`; −1 if
/// none. Without mismatches this is the largest normalised residual (Baarda's w-test).
int most_likely_faulty_cable(const Input& residual, const Input& redundancy, CableMask mask,
                             const Input& mismatch, CableMask mismatch_mask, double residual_std,
                             double mismatch_std);

/// Least-squares twist from length rates over `mask`: min Σ (M_i ξ − L̇_i)² + w ‖ω − ω_gyro‖²
/// (w = 0 without gyro). Writes the rate residuals M ξ − L̇ (0 for unused cables).
Vector6 twist_from_length_rates(const CableJacobian& m, const Input& rates, CableMask mask,
                                const Vector3& gyro, double gyro_weight, Input& residual);

// ---------------------------------------------------------------------------------------------
// Extended Kalman filter
// ---------------------------------------------------------------------------------------------

/// Error-state EKF on the platform state and the eight load-cell biases β.
/// Error state δ = [δr, δθ, δv, δω, δβ] (20). Prediction: one RK4 step of eq. (2) with the
/// tensions (u_k + u_{k+1}) / 2 − β (exact RK4 sensitivities); measurements: cable lengths and
/// length rates of the used cables, gyro (ω) and accelerometer (eq. 5 with the measured forces).
class EstimatorEkf {
 public:
  static constexpr int kNe = 20;  ///< error-state dimension
  static constexpr int kNz = 22;  ///< measurement rows: 8 lengths, 8 rates, 3 gyro, 3 accel
  using Covariance = Eigen::Matrix<double, kNe, kNe>;
  using ErrorTransition = Eigen::Matrix<double, kNe, kNe>;
  using Measurement = Eigen::Matrix<double, kNz, 1>;
  using MeasurementJacobian = Eigen::Matrix<double, kNz, kNe>;

  /// Throws std::invalid_argument (set-up only) for invalid settings.
  EstimatorEkf(const RobotModel& model, const EstimatorSettings& settings);

  /// New noise parameters, used from the next predict/update (settings assumed valid).
  void set_settings(const EstimatorSettings& settings);

  /// Starts at x (q renormalised) with zero biases; σ 1 mm, 1 mrad, 0.05 m/s, 0.02 rad/s and
  /// force_bias_std.
  void initialize(const State& x) noexcept;
  bool initialized() const { return initialized_; }

  /// Propagates over h with the measured forces at the start and the end of the interval;
  /// `force_variance` is the variance of their mean per cable (N²: force_noise_std² / 2 for two
  /// fresh readings, more for a reading held while its cable's frames were lost).
  void predict(const Input& force_start, const Input& force_end, const Input& force_variance,
               double h) noexcept;

  /// Fuses lengths and rates of the cables in `mask`, and the IMU if `imu` (specific force
  /// with the measured `force`). Returns the normalised innovation squared (NIS); above
  /// `innovation_gate` the update is not applied (the caller restarts the filter). Negative
  /// when the innovation covariance was not positive definite (state unchanged).
  double update(const Input& lengths, const Input& rates, CableMask mask, bool imu,
                const Vector3& specific_force, const Vector3& angular_velocity,
                const Input& force) noexcept;

  const State& state() const { return x_; }
  const Input& force_bias() const { return bias_; }
  const Covariance& covariance() const { return p_; }

  /// x⁺ = RK4(x, u − β, h) and the error-state transition ∂δ⁺/∂δ (20 × 20).
  static void transition(const RobotModel& model, const State& x, const Input& bias,
                         const Input& force, double h, State& x_next, ErrorTransition& f);
  /// Predicted measurement h(x, β) and its Jacobian ∂h/∂δ (all 22 rows, no masking).
  static void measurement(const RobotModel& model, const State& x, const Input& bias,
                          const Input& force, Measurement& z, MeasurementJacobian& jacobian);

 private:
  RobotModel model_;
  EstimatorSettings settings_;
  bool initialized_ = false;
  State x_ = neutral_state();
  Input bias_ = Input::Zero();
  Covariance p_ = Covariance::Identity();
  // Workspace.
  ErrorTransition f_;
  Measurement z_;
  MeasurementJacobian h_;
  Eigen::Matrix<double, kNz, kNz> s_;
  Eigen::Matrix<double, kNe, kNz> k_;
};

// ---------------------------------------------------------------------------------------------
// The estimator
// ---------------------------------------------------------------------------------------------

class StateEstimator {
 public:
  /// Throws std::invalid_argument (set-up only) for invalid settings, winch or cable parameters.
  StateEstimator(const MachineParameters& machine, const EstimatorSettings& settings);

  const EstimatorSettings& settings() const { return settings_; }
  /// New settings, effective from the next update. Rejected (false, nothing changed) when
  /// invalid or when `filter` changes.
  bool set_settings(const EstimatorSettings& settings);

  /// Calibrates at a known pose from the readings taken there: l_i0 = ‖l_i(pose)‖,
  /// θ_i0 = the motor angles, calibration tensions = the load-cell readings. The next update
  /// starts from `pose`. kInputRejected (nothing changed) for unusable readings (not all fresh,
  /// non-finite).
  EstimatorStatus calibrate(const State& pose, const WinchMeasurements& measurements,
                            const Input& winding_signs = Input::Ones());
  /// A stored calibration and the tensions at which it was taken (N). False if invalid.
  bool set_calibration(const WinchCalibration& calibration, const Input& tensions);
  bool calibrated() const { return calibrated_; }
  /// Drops the calibration (the encoders restarted from zero): nothing is estimated until the
  /// next calibrate() or set_calibration().
  void forget_calibration() { calibrated_ = false; }
  const WinchCalibration& calibration() const { return calibration_; }
  const Input& calibration_tensions() const { return calibration_tension_; }

  /// The next update solves from `guess` with the cold-start iteration cap (velocities kept).
  void reset(const State& guess);

  /// One estimation cycle. No allocation, no exceptions; the returned estimate is always finite.
  const StateEstimate& update(const EstimatorMeasurements& measurements) noexcept;
  const StateEstimate& estimate() const { return estimate_; }

  const RobotModel& model() const { return model_; }
  const WinchModel& winch() const { return winch_; }
  const EstimatorEkf& filter() const { return ekf_; }

  /// Geometric cable lengths and rates from the readings (winch model, calibration and, when
  /// enabled, stretch compensation; the rate correction uses `previous_force` over `dt`).
  void cable_lengths_and_rates(const WinchMeasurements& measurements, const Input& previous_force,
                               double dt, Input& lengths, Input& rates) const;

 private:
  void drum_lengths_and_rates(const WinchMeasurements& m, Input& lengths, Input& rates) const;
  void geometric_lengths_and_rates(const Input& drum_lengths, const Input& drum_rates,
                                   const Input& force, const Input& previous_force, double dt,
                                   Input& lengths, Input& rates) const;
  void reject(EstimatorFault fault, CableMask cables);
  /// In-range readings of the valid cables into `force` (the held ones elsewhere) and their age
  /// into force_age_; `cycles` sample times since the previous update.
  void check_forces(const WinchMeasurements& m, double cycles, Input& force);
  CableMask check_position_rates(const Input& drum_lengths, const Input& drum_rates,
                                 CableMask valid, double dt);
  CableMask solve_pose(const Input& lengths, CableMask valid, CableMask compared,
                       CableMask mismatched, double dt, State& pose);
  void solve_twist(const Input& rates, CableMask used, bool use_imu, const Vector3& gyro, State& x);
  /// EKF predict and update; a restart (innovation beyond the gate) only from redundant
  /// kinematics, else the prediction goes on.
  void run_filter(const Input& lengths, const Input& rates, CableMask used,
                  const EstimatorMeasurements& m, bool use_imu, const Input& force, double dt,
                  bool kinematic_redundant);

  RobotModel model_;
  WinchModel winch_;
  EstimatorSettings settings_;
  double axial_stiffness_;  // EA, N
  WinchCalibration calibration_;
  Input calibration_tension_ = Input::Zero();
  Input calibration_unstretched_ = Input::Zero();  // λ at the calibration pose
  bool calibrated_ = false;

  // Memory between cycles.
  bool cold_start_ = true;
  bool have_previous_ = false;
  int cycles_since_previous_ = 1;
  State guess_ = neutral_state();
  Input previous_drum_length_ = Input::Zero();
  Input previous_drum_rate_ = Input::Zero();
  Input previous_force_ = Input::Zero();      // last in-range reading per cable
  Input previous_force_age_ = Input::Zero();  // sample times since that reading was fresh
  Input force_age_ = Input::Zero();           // the same, of this update's forces
  double previous_time_ = std::numeric_limits<double>::quiet_NaN();  // of the last update
  CableMask previous_valid_ = 0;
  int isolated_cable_ = -1;

  EstimatorEkf ekf_;
  StateEstimate estimate_;
};

}  // namespace cablecue::estimator
