#pragma once
/// @file
/// Higher-fidelity verification plant (docs/machine.md): the platform rigid body (13 states) driven
/// by eight winches (motor angle and rate each: 16 states) through elastic, damped cables,
/// integrated by CVODES BDF with a dense Newton solver (the cable–winch modes make it stiff).
/// Input: motor torques (N m, positive pulls the cable in, see winch.hpp), limited and optionally
/// quantized. Output: what the drives and load cells would report (docs/can-protocol.md) as
/// WinchMeasurements in SI units, with encoder quantization (whole counts), torque quantization
/// (whole ‰ of rated torque), force-sensor noise and bias, and fault hooks for the drive emulator.
///
/// Model, cable i (L_i = ‖l_i‖ the geometric length, λ_i the unstretched length):
///   λ_i(θ_i)  = λ_i* + s_i r (θ_i − θ_i*) / G     (θ_i*, λ_i* set at reset)
///   k_i       = EA / λ_i,  c_i = 2 ζ √(k_i m / 8)  (ζ = damping ratio, m/8 the platform mass
///   share) T_i       = max(0, k_i (L_i − λ_i) + c_i (L̇_i − λ̇_i))          (a cable never pushes)
///   J_eq θ̈_in = τ_i + β_i − r T_i / G − b θ̇_in − c_C tanh(θ̇_in / ε)  (θ_in = −s_i θ_i)
///   β_i       = k_b (θ_lock,in − θ_in) − c_b θ̇_in while brake i is engaged, else 0
/// and the platform follows paper eq. (2) with the tensions T as input. The Coulomb friction is
/// smoothed by tanh with the velocity scale ε (DrivesPlantOptions) so the ODE stays smooth.
/// The motor torques τ are the input, held over a step (the drives' set-points are piecewise
/// constant); the brake torques β are functions of the state inside the right-hand side, so
/// CVODES controls their error like every other term: an engaged brake is a spring-damper from
/// the motor shaft to the frame (brake, gearbox and shaft compliance lumped), conservative but
/// for its damping: the brakes add no energy to the plant, whatever the step.

#include <array>
#include <memory>
#include <random>

#include "cablecue/model/machine.hpp"
#include "cablecue/model/robot_model.hpp"
#include "cablecue/model/types.hpp"
#include "cablecue/model/winch.hpp"
#include "cablecue/model/winch_measurements.hpp"
#include "cablecue/plant/plant_settings.hpp"
#include "cablecue/plant/rigid_body_plant.hpp"

namespace cablecue::plant {

inline constexpr int kDrivesNx = kNx + 2 * kCables;  ///< 29 states
using DrivesState = Eigen::Matrix<double, kDrivesNx, 1>;
using DrivesJacobian = Eigen::Matrix<double, kDrivesNx, kDrivesNx>;

/// Offsets in the drives-plant state [x (13), θ (8), θ̇ (8)].
namespace drives_idx {
inline constexpr int kPlatform = 0;
inline constexpr int kMotorAngle = kNx;
inline constexpr int kMotorRate = kNx + kCables;
}  // namespace drives_idx

/// Model details of the drives plant that the configuration does not carry (yet).
struct DrivesPlantOptions {
  double friction_velocity_scale = 0.01;  ///< ε, rad/s (motor side) of the tanh Coulomb friction
  /// k_b, N m/rad at the motor shaft, > 0: torsional stiffness of an engaged brake (what holds
  /// the drum: brake, gearbox and shaft). An engaged brake winds up by r T / (G k_b) under the
  /// cable's torque.
  double brake_stiffness = 1000.0;
  double brake_damping = 4.0;  ///< c_b, N m s/rad at the motor shaft, ≥ 0
};

/// One winch's holding brake as the plant models it.
struct WinchBrake {
  bool engaged = false;
  /// Motor angle θ (rad, the plant's convention) at which the engaged brake's spring is relaxed.
  double lock_angle = 0.0;
};

/// One sensor channel per cable (a field of WinchMeasurements).
enum class DriveSensor {
  kPosition,    ///< encoder angle, rad
  kVelocity,    ///< encoder velocity, rad/s
  kTorque,      ///< torque actual, N m
  kCableForce,  ///< pulley load cell, N
};

/// The eight winches, their cables and the platform. Not copyable (owns the CVODES memory).
class DrivesPlant {
 public:
  /// Creates the CVODES memory once and draws the load-cell biases from the seed. Throws
  /// std::invalid_argument (set-up only) for invalid winch parameters, calibration, options or
  /// tolerances; std::runtime_error if SUNDIALS cannot be set up. Starts at the neutral pose
  /// holding the static force distribution nearest to 5 kN.
  DrivesPlant(const MachineParameters& machine, const PlantSettings& settings,
              const WinchCalibration& calibration, const DrivesPlantOptions& options = {});
  ~DrivesPlant();
  DrivesPlant(const DrivesPlant&) = delete;
  DrivesPlant& operator=(const DrivesPlant&) = delete;

  /// Starts at the platform state x0 with cable tensions exactly `tensions` (N, > 0): motor
  /// angles from the calibration for the geometric lengths at x0, unstretched lengths chosen so
  /// that the stretch gives the tensions, motor rates matching the cable length rates (no stretch
  /// rate). A static equilibrium when x0 is at rest and W(x0) tensions = static wrench. The
  /// applied torques are set to the holding torques r T / G, every brake is released.
  /// Measurements are refreshed.
  PlantStatus reset(const State& x0, const Input& tensions, double t0 = 0.0);

  /// Integrates over [t, t + dt] with the motor torques held constant (N m, limited to
  /// ±max_torque and rounded to whole ‰ of rated torque when quantize_torque), then refreshes
  /// the measurements. kInvalidArgument for non-finite input or dt ≤ 0; on a CVODES failure the
  /// state is left as before the call.
  PlantStatus step(const Input& motor_torques, double dt);

  /// Engages winch `cable`'s brake at the drum's present angle, its spring already carrying
  /// `held_torque` (N m, in the sense of the motor torques: positive pulls the cable in). 0 for a
  /// brake closing as its drive lets go (the brake winds up as it takes the load); r T / G for a
  /// brake that has held the cable all along (a start at rest on the brakes). From the next step
  /// on the right-hand side carries its torque, on top of the motor torque (a drive enabled
  /// while its brake is still closed drives against it). Engaging an engaged brake moves its
  /// lock angle. kInvalidArgument for a bad cable index or a non-finite torque.
  PlantStatus engage_brake(int cable, double held_torque = 0.0);
  /// Releases winch `cable`'s brake (kInvalidArgument for a bad index).
  PlantStatus release_brake(int cable);
  /// Winch `cable`'s brake (cable in [0, kCables)).
  const WinchBrake& brake(int cable) const { return brakes_[static_cast<std::size_t>(cable)]; }
  /// Brake torques β at the current state (N m, motor-torque sense; 0 where released).
  Input brake_torques() const;

  /// The measurements taken at the end of the last step (or reset), time = time(), all fresh.
  /// With quantize_encoders the angle and velocity are whole counts (round(θ / Δ) · Δ, Δ =
  /// motor_angle_per_count), with quantize_torque the torque whole ‰ of rated torque.
  const WinchMeasurements& measurements() const { return measurements_; }

  // --- True state, for verification ----------------------------------------------------------
  const DrivesState& state() const { return z_; }
  State platform_state() const { return z_.segment<kNx>(drives_idx::kPlatform); }
  Input motor_angles() const { return z_.segment<kCables>(drives_idx::kMotorAngle); }
  Input motor_rates() const { return z_.segment<kCables>(drives_idx::kMotorRate); }
  /// True cable tensions T_i at the current state, N.
  Input cable_tensions() const;
  /// Unstretched cable lengths λ_i at the current motor angles, m.
  Input unstretched_lengths() const;
  /// Torques applied during the last step, after limiting and quantization, N m.
  const Input& applied_torques() const { return applied_torque_; }
  double time() const { return t_; }
  const RobotModel& model() const { return model_; }
  const WinchModel& winch() const { return winch_; }
  const WinchCalibration& calibration() const { return calibration_; }
  const DrivesPlantOptions& options() const { return options_; }
  /// The per-sensor load-cell bias drawn at construction, N.
  const Input& load_cell_bias() const { return load_cell_bias_; }
  int last_solver_flag() const { return last_flag_; }
  IntegratorStatistics statistics() const;

  // --- Fault hooks (take effect at the next measurement) -------------------------------------
  /// The sensor reports `value` (its SI unit, see DriveSensor) until cleared. kInvalidArgument for
  /// a bad cable index or a non-finite value.
  PlantStatus set_stuck(DriveSensor sensor, int cable, double value);
  PlantStatus clear_stuck(DriveSensor sensor, int cable);
  /// Adds `bias` (its SI unit) to the sensor's reading, on top of earlier extra biases.
  PlantStatus add_bias(DriveSensor sensor, int cable, double bias);
  /// Shifts the encoder's position reading by `counts` (whole or not) for good (an offset jump).
  PlantStatus jump_encoder(int cable, double counts);
  /// Removes every stuck value, extra bias and encoder jump.
  void clear_faults();
  /// Recomputes the measurements of the current state (draws new noise).
  void refresh_measurements();

  // --- The model's right-hand side, for verification -----------------------------------------
  /// ż at the state z with the motor torques τ (N m, used as given), with the unstretched
  /// lengths of the last reset and the brakes as they are now.
  DrivesState derivative(const DrivesState& z, const Input& torques) const;
  /// ż and its analytic Jacobian ∂ż/∂z (what CVODES's Newton iteration uses).
  void derivative_jacobian(const DrivesState& z, const Input& torques, DrivesState& zdot,
                           DrivesJacobian& jacobian) const;

 private:
  struct Solver;  // CVODES objects and what the right-hand side reads

  static constexpr int kSensors = 4;
  struct SensorFaults {
    std::array<bool, kCables> stuck{};
    Input stuck_value = Input::Zero();
    Input extra_bias = Input::Zero();
  };

  RobotModel model_;
  WinchModel winch_;
  WinchCalibration calibration_;
  PlantSettings settings_;
  DrivesPlantOptions options_;
  DrivesState z_ = DrivesState::Zero();
  double t_ = 0.0;
  int last_flag_ = 0;
  Input applied_torque_ = Input::Zero();
  Input load_cell_bias_ = Input::Zero();
  WinchMeasurements measurements_;
  std::array<SensorFaults, kSensors> faults_{};
  std::array<WinchBrake, kCables> brakes_{};
  std::mt19937_64 rng_;
  std::unique_ptr<Solver> solver_;
};

}  // namespace cablecue::plant
