#pragma once
/// @file
/// Linear vestibular models: what a person on the platform perceives of the output
/// y = (f, ω) (specific force in m/s², angular velocity in rad/s, head frame). Per axis, after
/// Telban & Cardullo, "Motion Cueing Algorithm Development: Human-Centered Linear and Nonlinear
/// Approaches", NASA/CR-2005-213747 (2005):
///
///   semicircular canals  ω̂/ω (s) = τ_a s/(1 + τ_a s) · τ_L s/(1 + τ_L s) · 1/(1 + τ_s s)
///                        τ_L = 5.73 s, τ_s = 0.005 s, τ_a = 80 s (adaptation)
///   otoliths             f̂/f (s) = K (1 + τ_a s)/((1 + τ_L s)(1 + τ_s s))
///                        K = 0.4, τ_a = 13.2 s, τ_L = 5.33 s, τ_s = 0.66 s
///
/// Each channel is realised as a cascade of first-order sections (a minimal realisation when the
/// time constants are distinct, as the defaults are) and discretised exactly for a
/// zero-order-hold input at the sample time: exp([[A, B], [0, 0]]·dt) = [[A_d, B_d], [0, I]].
/// The perceived error of docs/evaluation.md runs the platform's output and the reference through
/// two states of one model, so the otolith gain K scales both alike (pe_f is K times smaller than
/// an error that passed through a unit-gain otolith).
///
/// Math only: the model is built (and may allocate, and throws on invalid parameters) once;
/// step() is fixed-size, allocation-free and noexcept, for the control cycle.

#include <array>
#include <string>

#include <Eigen/Core>

#include "cablecue/model/types.hpp"

namespace cablecue::control {

/// One axis of the semicircular canals (Telban & Cardullo 2005), time constants in s.
struct CanalParameters {
  double tau_l = 5.73;   ///< long (cupula) time constant
  double tau_s = 0.005;  ///< short time constant
  double tau_a = 80.0;   ///< adaptation time constant
};

/// One axis of the otoliths (Telban & Cardullo 2005): gain K (dimensionless, the perceived
/// specific force per m/s² at DC) and time constants in s.
struct OtolithParameters {
  double gain = 0.4;    ///< K
  double tau_a = 13.2;  ///< lead (numerator) time constant
  double tau_l = 5.33;  ///< long lag time constant
  double tau_s = 0.66;  ///< short lag time constant
};

/// The vestibular models' parameters, per axis x, y, z of the head frame (the defaults are the
/// same on all three axes).
struct PerceptionParameters {
  std::array<CanalParameters, 3> canal{};
  std::array<OtolithParameters, 3> otolith{};

  /// Empty when valid; otherwise what is wrong, naming the parameter (e.g.
  /// "canal[1].tau_s: expected a finite number > 0, got -1"). Every time constant and the
  /// otolith gain must be finite and > 0.
  std::string validate() const;
};

/// A single-input single-output linear system x' = A x + B u, y = C x + D u (continuous), or
/// x_{k+1} = A x_k + B u_k, y_k = C x_k + D u_k (discrete).
template <int N>
struct LinearChannel {
  Eigen::Matrix<double, N, N> a = Eigen::Matrix<double, N, N>::Zero();
  Eigen::Matrix<double, N, 1> b = Eigen::Matrix<double, N, 1>::Zero();
  Eigen::Matrix<double, 1, N> c = Eigen::Matrix<double, 1, N>::Zero();
  double d = 0.0;
};
using CanalChannel = LinearChannel<3>;
using OtolithChannel = LinearChannel<2>;

/// The canal transfer function of one axis as a cascade: low-pass 1/(1 + τ_s s), then the
/// high-passes τ_L s/(1 + τ_L s) and τ_a s/(1 + τ_a s). Parameters are not checked.
CanalChannel canal_state_space(const CanalParameters& p);
/// The otolith transfer function of one axis as a cascade: low-pass 1/(1 + τ_s s), then the
/// lead-lag K (1 + τ_a s)/(1 + τ_L s). Parameters are not checked.
OtolithChannel otolith_state_space(const OtolithParameters& p);
/// Exact zero-order-hold discretisation at `dt` (matrix exponential of the augmented system).
CanalChannel discretise_zoh(const CanalChannel& continuous, double dt);
OtolithChannel discretise_zoh(const OtolithChannel& continuous, double dt);

/// The models' state: one column per axis (x, y, z).
struct VestibularState {
  Eigen::Matrix<double, 3, 3> canal = Eigen::Matrix<double, 3, 3>::Zero();
  Eigen::Matrix<double, 2, 3> otolith = Eigen::Matrix<double, 2, 3>::Zero();
};

/// The models' state as one vector, for an optimal control problem that carries it: the canal
/// states of axes x, y, z (3 each), then the otolith states of x, y, z (2 each).
inline constexpr int kVestibularStates = 15;
using VestibularVector = Eigen::Matrix<double, kVestibularStates, 1>;

/// The discretised models of the three axes as one block-diagonal system on the flat state:
/// w_{k+1} = a w_k + b y_k, ŷ_k = c w_k (both organs are strictly proper: no feed-through).
struct VestibularSystem {
  Eigen::Matrix<double, kVestibularStates, kVestibularStates> a =
      Eigen::Matrix<double, kVestibularStates, kVestibularStates>::Zero();
  Eigen::Matrix<double, kVestibularStates, kNy> b =
      Eigen::Matrix<double, kVestibularStates, kNy>::Zero();
  Eigen::Matrix<double, kNy, kVestibularStates> c =
      Eigen::Matrix<double, kNy, kVestibularStates>::Zero();
};

/// The state in the flat layout of `VestibularVector`, and back.
VestibularVector flatten(const VestibularState& state) noexcept;
VestibularState unflatten(const VestibularVector& w) noexcept;

/// Canals and otoliths of three axes, discretised once for a sample time.
class VestibularModel {
 public:
  /// Throws std::invalid_argument (with PerceptionParameters::validate()'s text) on invalid
  /// parameters or a sample time that is not finite and > 0.
  VestibularModel(const PerceptionParameters& parameters, double sample_time);

  const PerceptionParameters& parameters() const noexcept { return parameters_; }
  double sample_time() const noexcept { return sample_time_; }
  /// Axis i (0 … 2) of the canals / otoliths, continuous and discretised.
  const CanalChannel& canal_continuous(int axis) const noexcept { return canal_c_[axis]; }
  const CanalChannel& canal_discrete(int axis) const noexcept { return canal_d_[axis]; }
  const OtolithChannel& otolith_continuous(int axis) const noexcept { return otolith_c_[axis]; }
  const OtolithChannel& otolith_discrete(int axis) const noexcept { return otolith_d_[axis]; }

  /// The equilibrium for a constant output y (e.g. the platform at rest, f = −g): the state
  /// whose perceived output stays constant while y does (K f, ω̂ = 0 with the defaults).
  VestibularState rest_state(const Output& y) const noexcept;

  /// Perceived output at this sampling instant, ŷ_k = C x_k + D y_k; then advances `state` to
  /// the next instant with y held over the sample (zero-order hold).
  Output step(VestibularState& state, const Output& y) const noexcept;

  /// The discretised models as one system on the flat state (stepping it equals step()).
  const VestibularSystem& discrete_system() const noexcept { return system_; }

 private:
  PerceptionParameters parameters_;
  double sample_time_;
  std::array<CanalChannel, 3> canal_c_, canal_d_;
  std::array<OtolithChannel, 3> otolith_c_, otolith_d_;
  std::array<Eigen::Vector3d, 3> canal_rest_;    ///< −A⁻¹B: the equilibrium per unit input
  std::array<Eigen::Vector2d, 3> otolith_rest_;  ///< −A⁻¹B
  VestibularSystem system_;
};

}  // namespace cablecue::control
