#pragma once
/// @file
/// Classical washout motion cueing (the classical algorithm of Nahon & Reid 1990, cited by the
/// paper), the baseline the MPC is compared with. Three channels turn the reference y = [f, ω]
/// (platform frame) into a platform trajectory:
///  - translational: a = g − R f (the acceleration that f asks for, in the world frame, with the
///    platform's commanded attitude R), scaled and high-passed (third order: a sustained
///    acceleration washes out and the position returns to neutral), integrated twice, then
///    passed through the position limiter (below);
///  - tilt coordination: f_x, f_y scaled and low-passed (second order), turned into pitch and
///    roll angles that let gravity supply the sustained specific force, rate- and angle-limited;
///  - rotational: ω scaled and high-passed (second order, so the angle returns to zero),
///    turned into Euler-angle rates and integrated; the tilt angles are added.
/// A tracking law turns the trajectory into cable forces for the same plant the MPC drives:
/// feed-forward of the trajectory's acceleration plus PD feedback on the position and velocity
/// (world frame), a one-step rate feedback plus proportional attitude feedback (platform
/// frame), inverse dynamics to the wrench, and the force distribution within the cable-force
/// bounds. When no distribution exists the dynamic part of the wrench is scaled back.
///
/// Position limiter: the filters alone keep to the position box only on the signals they were
/// tuned on (a harder braking than the shipped one drove the platform 6 cm past x = −2 m). So
/// the commanded position is the filters' position p passed, per world axis, through a smooth
/// saturation: the identity between two knees, a width w inside the box shrunk by a margin m on
/// each side, and beyond a knee k the curve k ± w·tanh(|p − k|/w), which approaches the shrunk
/// box (bound ∓ m) and never reaches it. Its velocity and acceleration are the exact time
/// derivatives (s′(p)·v and s′(p)·a + s″(p)·v²), continuous because s is twice continuously
/// differentiable at the knees, so the tracking law's feed-forward brakes the platform smoothly
/// before the bound instead of stopping it there. The saturation has no state: once the filters'
/// position comes back inside the knees the command is the filters' again, and a sustained cue
/// still washes out to neutral. Within the knees the washout is unchanged. The margin covers the
/// tracking error of the platform about the command.
///
/// The filters are discretised by the bilinear transform (prewarped at their natural
/// frequency) at the controller's sample time T; they see the reference once per sample.
///
/// Tuning: the defaults below minimise the pooled RMS e_y (paper eq. 10) of the closed-loop
/// replay over the shipped car and helicopter maneuvers, by coordinate search over the gains,
/// filter frequencies, tilt limits and tracking gains (`tools/sweep --tune-washout`; the search
/// and its results are in docs/evaluation.md), subject to zero workspace, velocity and
/// cable-force violations on every maneuver and peaks inside 95 % of the workspace, so that the
/// baseline is as good as it can be made within the limits the MPC has. One set for both vehicle
/// types, as an operator would run it.
///
/// Constant data (`WashoutModel`, built once, validated there) and preallocated state
/// (`WashoutData`) are separate; `washout_reset` and `washout_step` allocate nothing and throw
/// nothing.

#include <string>
#include <string_view>
#include <vector>

#include "cablecue/control/controller_settings.hpp"
#include "cablecue/model/machine.hpp"
#include "cablecue/model/robot_model.hpp"
#include "cablecue/model/types.hpp"

namespace cablecue::control {

/// Tuning of the washout filters and the tracking law. Frequencies in rad/s, angles in degrees
/// where the name says so. Per-axis vectors are (x, y, z) of the platform frame for the
/// reference channels and of the world frame for the translational channel.
struct WashoutParameters {
  // Translational channel: a_hp = K_t · HP3(a), HP3 = s²/(s² + 2ζω_n s + ω_n²) · s/(s + ω_b).
  Vector3 translation_gain{0.6, 0.8, 0.7};
  Vector3 translation_frequency{1.2, 1.2, 0.8};  ///< ω_n
  double translation_damping = 1.0;              ///< ζ
  Vector3 translation_break{0.05, 0.05, 0.05};   ///< ω_b of the first-order part

  // Position limiter (world frame, see the file comment): knees at position_min + m + w and
  // position_max − m − w of the controller settings; the command approaches the box shrunk by m.
  Vector3 position_limit_margin{0.1, 0.1, 0.1};  ///< m, m ≥ 0 kept free inside the box
  Vector3 position_limit_width{0.5, 0.5, 0.5};   ///< m, w > 0 of the soft zone before it

  // Tilt coordination: pitch = asin(K_tilt LP2(f_x)/g), roll = −asin(K_tilt LP2(f_y)/g).
  double tilt_gain = 0.6;
  double tilt_frequency = 20.0;      ///< ω of the second-order low-pass
  double tilt_damping = 1.0;         ///< ζ of the low-pass
  double tilt_rate_max_deg_s = 9.0;  ///< tilt-rate limit
  double tilt_max_deg = 25.0;        ///< tilt-angle limit

  // Rotational channel: ω_hp = K_r · HP2(ω), HP2 = s²/(s² + 2ζω_r s + ω_r²).
  Vector3 rotation_gain{0.8, 0.6, 0.3};
  Vector3 rotation_frequency{1.0, 0.5, 1.0};  ///< ω_r
  double rotation_damping = 1.0;              ///< ζ_r

  // Tracking law.
  double position_bandwidth = 4.0;  ///< ω_c of the critically damped position loop, rad/s
  double attitude_bandwidth = 6.0;  ///< proportional attitude gain = ω_a², rad/s
  /// Angular-rate loop time constant as a multiple of T (1: deadbeat over one sample).
  double rate_time_constant_samples = 1.0;
};

/// Names accepted by `set_washout_parameter` (vector parameters take a suffix `_x`, `_y`, `_z`
/// or none for all three axes).
const std::vector<std::string>& washout_parameter_names();

/// Sets one parameter by name (set-up only, e.g. from a command line); false for an unknown
/// name. Validation happens in `WashoutModel`.
bool set_washout_parameter(WashoutParameters& parameters, std::string_view name, double value);

/// One section of a cascade of second-order IIR filters (direct form II transposed):
/// y = b0 x + s1; s1 = b1 x − a1 y + s2; s2 = b2 x − a2 y.
struct BiquadCoefficients {
  double b0 = 1.0, b1 = 0.0, b2 = 0.0, a1 = 0.0, a2 = 0.0;
};

/// Constant data of the washout: filter coefficients, gains, limits and the robot model.
class WashoutModel {
 public:
  /// Throws std::invalid_argument (set-up only) when a parameter is not finite, a frequency,
  /// damping or time constant is not positive, a limit is out of range, or the position
  /// limiter's margins and soft zones do not fit into the position box (position_max −
  /// position_min > 2 (margin + width) on every axis).
  WashoutModel(const MachineParameters& machine, const ControllerSettings& settings,
               const WashoutParameters& parameters = {});

  const WashoutParameters& parameters() const { return parameters_; }
  const RobotModel& robot() const { return robot_; }
  double sample_time() const { return sample_time_; }
  const State& neutral() const { return neutral_; }
  double force_min() const { return force_min_; }  ///< N
  double force_max() const { return force_max_; }  ///< N

  // Discretised filters (per axis).
  BiquadCoefficients translation_hp2[3];  ///< second-order high-pass section
  BiquadCoefficients translation_hp1[3];  ///< first-order high-pass section
  BiquadCoefficients tilt_lp2;            ///< tilt low-pass
  BiquadCoefficients rotation_hp2[3];     ///< rotational high-pass

  // Position limiter (world frame): the knees, and the widths of the soft zones beyond them.
  Vector3 position_knee_min;  ///< position_min + margin + width, m
  Vector3 position_knee_max;  ///< position_max − margin − width, m
  Vector3 position_soft_width;

 private:
  WashoutParameters parameters_;
  RobotModel robot_;
  double sample_time_;
  State neutral_;
  double force_min_, force_max_;
};

/// How a command came about.
enum class WashoutStatus {
  kTracked,       ///< the requested wrench was distributed within the force bounds
  kWrenchScaled,  ///< only a scaled-back dynamic wrench was feasible
  kSaturated,     ///< no feasible distribution: least-squares forces clamped to the bounds
};

const char* to_string(WashoutStatus status);

/// What one step produced.
struct WashoutCommand {
  WashoutStatus status = WashoutStatus::kTracked;
  Input forces = Input::Zero();  ///< cable forces to apply, N (finite, within the bounds)
  double wrench_scale = 1.0;     ///< fraction of the dynamic wrench that was distributed
};

/// Filter states and the platform trajectory (preallocated; fixed size).
struct WashoutData {
  double translation_hp2_state[3][2] = {};
  double translation_hp1_state[3][2] = {};
  double tilt_lp2_state[2][2] = {};
  double rotation_hp2_state[3][2] = {};

  /// The translational filters' trajectory before the position limiter, world.
  Vector3 filter_position = Vector3::Zero();
  Vector3 filter_velocity = Vector3::Zero();
  Vector3 position = Vector3::Zero();      ///< r_d (after the limiter), world
  Vector3 velocity = Vector3::Zero();      ///< v_d (after the limiter), world
  Vector3 acceleration = Vector3::Zero();  ///< a_d (after the limiter) over the current sample
  /// Roll, pitch, yaw integrated from the rotational channel (the tilt is added to them), rad.
  Vector3 rotation_angles = Vector3::Zero();
  Eigen::Vector2d tilt = Eigen::Vector2d::Zero();  ///< rate-limited tilt (roll, pitch), rad
  Vector3 euler = Vector3::Zero();                 ///< roll, pitch, yaw of the trajectory, rad
  Vector3 euler_rate = Vector3::Zero();            ///< their rates over the current sample
  Vector4 quaternion = Vector4(1, 0, 0, 0);        ///< q_d
  Vector3 angular_velocity = Vector3::Zero();      ///< ω_d over the current sample, platform
  /// Platform state expected at the next sample if the command acts as planned (for drives
  /// feed-forward).
  State predicted_next = State::Zero();
  int steps = 0;
};

/// Starts the trajectory at the neutral pose with all filters at rest; the platform is
/// assumed to be at rest at `x0` (normally the neutral pose; a position in a soft zone of the
/// limiter is commanded at its limited value).
void washout_reset(const WashoutModel& model, WashoutData& data, const State& x0) noexcept;

/// One sample: advances the filters with the reference y (f in m/s², ω in rad/s, platform
/// frame), and returns the cable forces that track the trajectory from the measured state x.
/// A non-finite reference is treated as the rest reference.
WashoutCommand washout_step(const WashoutModel& model, WashoutData& data, const Output& reference,
                            const State& x) noexcept;

}  // namespace cablecue::control
