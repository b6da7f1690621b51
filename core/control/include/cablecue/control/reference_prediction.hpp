#pragma once
/// @file
/// Reference prediction (paper §4.1): turns what is known of the reference signal at a control
/// instant into the N+1 samples ŷ_0 … ŷ_N the OCP tracks. Predictors are created at set-up and
/// never allocate in `predict`.

#include <array>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "cablecue/model/types.hpp"

namespace cablecue::control {

using ReferenceHorizon = Eigen::Matrix<double, kNy, Eigen::Dynamic>;

/// What is known of the reference at the current control instant, on the controller's grid
/// (spacing T). Both views point into storage owned by the caller.
struct ReferenceKnowledge {
  /// `history_columns` ≥ 1 samples ending at the current one; `future_columns` ≥ 0 samples
  /// starting at the current one (column-major, 6 values per sample).
  ReferenceKnowledge(const double* history_data, Eigen::Index history_columns,
                     const double* future_data = nullptr, Eigen::Index future_columns = 0)
      : history(history_data, kNy, history_columns), future(future_data, kNy, future_columns) {}

  /// Past and current samples, oldest first; the last column is the current sample (t0).
  Eigen::Map<const ReferenceHorizon> history;
  /// Known future samples, column 0 = t0 (an oracle, or a horizon sent by the vehicle
  /// simulation); may be empty.
  Eigen::Map<const ReferenceHorizon> future;
};

/// A reference prediction strategy.
class ReferencePredictor {
 public:
  virtual ~ReferencePredictor() = default;
  /// Fills `horizon` (6 × (N+1)) with ŷ_k for t0 + kT. `known.history` has at least one column.
  virtual void predict(const ReferenceKnowledge& known, Eigen::Ref<ReferenceHorizon> horizon) = 0;
  /// Number of past samples (including the current one) the predictor looks at.
  virtual int history_length() const { return 1; }
  /// Whether the predictor uses `known.future`.
  virtual bool needs_future() const { return false; }
  virtual std::string_view name() const = 0;
};

/// ŷ_k = ŷ(t0) for all k: nothing is known about the future.
class ConstantPredictor final : public ReferencePredictor {
 public:
  void predict(const ReferenceKnowledge& known, Eigen::Ref<ReferenceHorizon> horizon) override;
  std::string_view name() const override { return "constant"; }
};

/// ŷ_k = ŷ_true(t0 + kT): the future is known (played-back motion). Where the known future is
/// shorter than the horizon, its last sample is held.
class OraclePredictor final : public ReferencePredictor {
 public:
  void predict(const ReferenceKnowledge& known, Eigen::Ref<ReferenceHorizon> horizon) override;
  bool needs_future() const override { return true; }
  std::string_view name() const override { return "oracle"; }
};

/// Tuning of `DecayPredictor`, per output channel (f_x, f_y, f_z, ω_x, ω_y, ω_z). Times in s.
struct DecayPredictorParameters {
  /// Prior decay time constant τ₀ of the deviation from rest.
  Vector6 time_constant = (Vector6() << 3.0, 3.0, 3.0, 0.3, 0.3, 0.3).finished();
  /// Bounds of the time constant estimated online (equal bounds: a fixed time constant).
  Vector6 time_constant_min = (Vector6() << 1.0, 1.0, 0.2, 0.15, 0.15, 0.3).finished();
  Vector6 time_constant_max = (Vector6() << 3.0, 30.0, 10.0, 0.3, 1.0, 0.3).finished();
  /// Shape of the envelope exp(−(t/τ)^shape): 1 exponential, 2 Gaussian (flat start).
  Vector6 shape = (Vector6() << 1.0, 1.0, 2.0, 1.0, 1.0, 1.0).finished();
  /// Damped trend: gain β on the smoothed slope, extrapolated as β ṡ τ_b (1 − e^{−t/τ_b}).
  Vector6 trend_gain = (Vector6() << 0.5, 1.0, 0.0, 0.0, 0.0, 0.0).finished();
  Vector6 trend_smoothing = Vector6::Constant(0.1);  ///< τ_s of the slope's low-pass
  Vector6 trend_horizon = Vector6::Constant(0.3);    ///< τ_b
  double lag = 0.25;                                 ///< lag of the online autocorrelation estimate
  double window = 5.0;        ///< span of past samples it uses (the current one included)
  double prior_weight = 1.0;  ///< λ: ρ = (ρ̂ + λ ρ₀) / (1 + λ)
  /// Oscillator term: an autoregressive model d_j = Σ_{i=1..p} a_i d_{j−i} of order p =
  /// `ar_order` (0 = off, at most kMaxArOrder) fitted online per channel by ridge-regularised
  /// least squares over the past `ar_window` seconds (ridge weight `ar_ridge` relative to the
  /// window's energy, towards the hold a = (1, 0, …)) and iterated over the horizon. Exact for
  /// constants, ramps and (decaying) sinusoids about rest once the window has seen them.
  double ar_order = 4.0;
  double ar_window = 2.0;
  double ar_ridge = 0.01;
  /// Iterates are clipped to `ar_clip` times the largest |d| of the AR window (a bad fit on an
  /// onset cannot run away).
  double ar_clip = 2.0;
  /// Blend w: ŷ = y_rest + (1 − w)·(decay prediction − y_rest) + w·e^{−t/τ_ar}·d̂_AR.
  Vector6 ar_gain = (Vector6() << 0.0, 0.25, 0.25, 0.5, 1.0, 1.0).finished();
  /// τ_ar of the AR term's envelope e^{−t/τ_ar} (the same as scaling its roots).
  Vector6 ar_time_constant = (Vector6() << 2.0, 2.0, 2.0, 0.5, 2.0, 2.0).finished();
};

/// Largest `ar_order` DecayPredictor accepts.
inline constexpr int kMaxArOrder = 4;

/// Names accepted by `set_decay_predictor_parameter`: the per-channel vectors with a suffix
/// `_f_x`, `_f_y`, `_f_z`, `_omega_x`, `_omega_y`, `_omega_z` (or none: all six), and `lag`,
/// `window`, `prior_weight`, `ar_order`, `ar_window`, `ar_ridge`, `ar_clip`.
const std::vector<std::string>& decay_predictor_parameter_names();

/// Sets one parameter by name (set-up only, e.g. from a command line); false for an unknown
/// name. Validation happens in the `DecayPredictor` constructor.
bool set_decay_predictor_parameter(DecayPredictorParameters& parameters, std::string_view name,
                                   double value);

/// Decaying extrapolation with online time constants (our causal predictor, `decay`):
/// every channel's deviation d = y − y_rest from rest (f = (0, 0, −g), ω = 0) is extrapolated
/// with a damped trend and decays to zero,
///   ŷ_k = y_rest + exp(−(t_k/τ)^shape) · (d_0 + β ṡ τ_b (1 − e^{−t_k/τ_b})),  t_k = kT,
/// where τ follows the signal's own persistence: the lag-L autocorrelation ρ̂ of d over the
/// past `window` seconds, shrunk towards the prior ρ₀ = e^{−L/τ₀}, clamped to the bounds and
/// converted back, τ = −L / ln ρ. A sustained turn (ρ̂ ≈ 1) is held; an oscillating slalom or
/// vibration (ρ̂ small) is predicted to return to its mean. On top of that, an oscillator
/// term: a low-order AR model of d fitted online over the last `ar_window` seconds and
/// iterated ahead, damped with e^{−t/τ_ar} and clipped, is blended in with weight `ar_gain`,
/// so that a slalom or a vibration is predicted to reverse rather than only to fade. All sizes
/// are fixed at construction; predict() allocates nothing. The defaults were fitted on the
/// closed-loop replay (N = 40, paper Table 2) of a subset of the shipped maneuvers and are
/// evaluated on the others (docs/evaluation.md).
class DecayPredictor final : public ReferencePredictor {
 public:
  /// Throws std::invalid_argument (set-up only) for a non-positive sample time or time
  /// constant, inverted bounds, a shape outside [1, 4], a lag or window outside
  /// 0 < lag <= window <= 600 s, an AR order that is not an integer in [0, kMaxArOrder], an AR
  /// window outside (0, 600] s, a negative ridge weight or a clip factor below 1.
  /// `rest` is the output at rest the deviations are taken from and decay to: the model's
  /// `rest_output`, so that the configured gravity is the one predicted.
  DecayPredictor(double sample_time, const Output& rest,
                 const DecayPredictorParameters& parameters = {});
  void predict(const ReferenceKnowledge& known, Eigen::Ref<ReferenceHorizon> horizon) override;
  int history_length() const override { return history_samples_; }
  std::string_view name() const override { return "decay"; }
  const DecayPredictorParameters& parameters() const { return parameters_; }
  /// Time constant per channel used by the last predict() (s).
  const Vector6& last_time_constant() const { return last_tau_; }
  /// AR coefficients a_1 … a_p per channel (column) of the last predict(); zero where the
  /// term is off or the window was too short.
  const Eigen::Matrix<double, kMaxArOrder, kNy>& last_ar_coefficients() const { return last_ar_; }
  const Output& rest() const { return rest_; }

 private:
  DecayPredictorParameters parameters_;
  Output rest_;
  double sample_time_;
  int lag_samples_;
  int window_samples_;
  int ar_order_;
  int ar_window_samples_;
  int history_samples_;
  Vector6 last_tau_;
  Eigen::Matrix<double, kMaxArOrder, kNy> last_ar_;
};

/// Names of the reference prediction strategies, as `make_predictor` and the configuration
/// (`controller.prediction`) accept them: `constant` holds the latest sample, `oracle` uses the
/// true future of a predefined motion, `decay` is `DecayPredictor`, and `predict` names the
/// best causal predictor we have (now `decay`). Add a strategy here and in `make_predictor`.
inline constexpr std::array<std::string_view, 4> kPredictorNames{"constant", "oracle", "decay",
                                                                 "predict"};

/// kPredictorNames as strings (for command-line option checks).
const std::vector<std::string>& predictor_names();

/// Sample time the predictors assume when `make_predictor` is not told (s): the paper's T.
inline constexpr double kDefaultPredictorSampleTime = 0.05;

/// Creates a predictor by name for the controller's sample time T and the output at rest (the
/// model's `rest_output`); nullptr for an unknown name or an invalid T.
std::unique_ptr<ReferencePredictor> make_predictor(std::string_view name, double sample_time,
                                                   const Output& rest);

/// As above with T = kDefaultPredictorSampleTime and the rest output of the default machine
/// (`MachineParameters{}`), for tests and studies that use the paper's machine.
std::unique_ptr<ReferencePredictor> make_predictor(std::string_view name);

}  // namespace cablecue::control
