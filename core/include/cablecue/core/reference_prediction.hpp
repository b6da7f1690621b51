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

#include "cablecue/core/types.hpp"

namespace cablecue {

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

/// Names of the reference prediction strategies, as `make_predictor` and the configuration
/// (`controller.prediction`) accept them: `constant` holds the latest sample, `oracle` uses the
/// true future of a predefined motion. Add a strategy here and in `make_predictor`.
inline constexpr std::array<std::string_view, 2> kPredictorNames{"constant", "oracle"};

/// kPredictorNames as strings (for command-line option checks).
const std::vector<std::string>& predictor_names();

/// Creates a predictor by name; nullptr for an unknown name.
std::unique_ptr<ReferencePredictor> make_predictor(std::string_view name);

}  // namespace cablecue
