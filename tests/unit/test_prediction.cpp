// Reference predictors: the strategy names, the decay predictor's extrapolation (exact at t0,
// rest stays rest, a sustained cue held for its longest time constant, an oscillation decays
// fast, a damped trend), its parameter checks, no allocation in predict(), and its purpose in
// closed loop: better than `constant` on a maneuver it was not fitted on.
#include "cablecue/core/reference_prediction.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <stdexcept>

#include "../support/allocation_counter.hpp"
#include "cablecue/config/configuration.hpp"
#include "replay.hpp"

namespace cablecue {
namespace {

namespace fs = std::filesystem;
constexpr double kT = 0.05;
constexpr double kPi = 3.14159265358979323846;

Output at_rest() {
  Output y = Output::Zero();
  y(2) = -9.81;
  return y;
}

/// History of `n` samples, column j at t = (j − n + 1) T, from a function of t.
template <class F>
ReferenceHorizon history(int n, F&& f) {
  ReferenceHorizon h(kNy, n);
  for (int j = 0; j < n; ++j) h.col(j) = f((j - n + 1) * kT);
  return h;
}

ReferenceHorizon predict(ReferencePredictor& p, const ReferenceHorizon& past, int n) {
  ReferenceHorizon out(kNy, n + 1);
  const ReferenceKnowledge known(past.data(), past.cols());
  p.predict(known, out);
  return out;
}

TEST(Prediction, EveryNamedStrategyExists) {
  for (const auto name : kPredictorNames) {
    auto p = make_predictor(name, kT);
    ASSERT_TRUE(p) << name;
    EXPECT_EQ(p->needs_future(), name == "oracle") << name;
  }
  EXPECT_EQ(predictor_names().size(), kPredictorNames.size());
  EXPECT_EQ(make_predictor("predict")->name(), "decay");  // the best causal predictor
  EXPECT_FALSE(make_predictor("crystal-ball"));
  EXPECT_FALSE(make_predictor("decay", 0.0));
}

TEST(Prediction, DecayIsExactAtTheCurrentSampleAndKeepsRest) {
  DecayPredictor p(kT);
  const ReferenceHorizon rest = history(100, [](double) { return at_rest(); });
  const ReferenceHorizon r = predict(p, rest, 40);
  for (int k = 0; k <= 40; ++k) EXPECT_LT((r.col(k) - at_rest()).norm(), 1e-12) << k;

  const ReferenceHorizon moving = history(100, [](double t) {
    Output y = at_rest();
    y(0) = 1.0 + std::sin(2.0 * t);
    y(1) = -0.5 + 0.3 * t;
    y(5) = 0.2 * std::cos(3.0 * t);
    return y;
  });
  const ReferenceHorizon m = predict(p, moving, 40);
  EXPECT_LT((m.col(0) - moving.col(99)).norm(), 1e-12);
  EXPECT_TRUE(m.allFinite());
}

TEST(Prediction, DecayHoldsASustainedCueForItsLongestTimeConstant) {
  DecayPredictorParameters params;
  params.trend_gain.setZero();
  DecayPredictor p(kT, params);
  const ReferenceHorizon past = history(100, [](double) {
    Output y = at_rest();
    y(0) = 2.0;
    return y;
  });
  const ReferenceHorizon r = predict(p, past, 60);
  const double tau = params.time_constant_max(0);
  EXPECT_NEAR(p.last_time_constant()(0), tau, 1e-9);
  for (int k = 0; k <= 60; ++k) EXPECT_NEAR(r(0, k), 2.0 * std::exp(-k * kT / tau), 1e-9) << k;
  EXPECT_NEAR(r(2, 60), -9.81, 1e-12);  // the other channels stay at rest
}

TEST(Prediction, DecayLetsAnOscillationDieOutFast) {
  DecayPredictorParameters params;
  params.trend_gain.setZero();
  DecayPredictor p(kT, params);
  const ReferenceHorizon past = history(100, [](double t) {
    Output y = at_rest();
    y(1) = 3.0 * std::sin(2.0 * kPi * t / 1.2 + 0.5);  // a slalom, period 1.2 s
    return y;
  });
  const ReferenceHorizon r = predict(p, past, 40);
  EXPECT_NEAR(p.last_time_constant()(1), params.time_constant_min(1), 1e-9);
  // Much closer to the mean after one period than a constant hold would be.
  EXPECT_LT(std::abs(r(1, 24)), 0.5 * std::abs(past(1, 99)));
  // A sustained cue on the same channel is held much longer (beyond the prior τ₀).
  const double tau_oscillation = p.last_time_constant()(1);
  const ReferenceHorizon held = history(100, [](double) {
    Output y = at_rest();
    y(1) = -3.0;
    return y;
  });
  predict(p, held, 40);
  EXPECT_GT(p.last_time_constant()(1), params.time_constant(1));
  EXPECT_GT(p.last_time_constant()(1), 5.0 * tau_oscillation);
}

TEST(Prediction, DecayExtrapolatesADampedTrend) {
  DecayPredictorParameters params;
  params.time_constant_min(0) = params.time_constant_max(0) = 100.0;  // no decay
  params.time_constant(0) = 100.0;
  DecayPredictor p(kT, params);
  const ReferenceHorizon past = history(100, [](double t) {
    Output y = at_rest();
    y(0) = 0.5 * t;  // rising at 0.5 m/s³
    return y;
  });
  const ReferenceHorizon r = predict(p, past, 40);
  // d_0 = 0 now; the trend adds β ṡ τ_b (1 − e^{−t/τ_b}) with ṡ the slope of the low-passed
  // ramp (the ramp's own slope), under the (here negligible) envelope e^{−t/τ}.
  EXPECT_NEAR(r(0, 0), 0.0, 1e-12);
  const double expected = std::exp(-2.0 / 100.0) * params.trend_gain(0) * 0.5 *
                          params.trend_horizon(0) *
                          (1.0 - std::exp(-2.0 / params.trend_horizon(0)));
  EXPECT_NEAR(r(0, 40), expected, 1e-3 * expected);
  EXPECT_GT(r(0, 5), r(0, 0));
}

TEST(Prediction, DecayWorksFromASingleSample) {
  DecayPredictor p(kT);
  ReferenceHorizon one(kNy, 1);
  one.col(0) = at_rest();
  one(3, 0) = 0.1;
  const ReferenceHorizon r = predict(p, one, 10);
  EXPECT_NEAR(r(3, 0), 0.1, 1e-12);
  EXPECT_NEAR(r(3, 10), 0.1 * std::exp(-0.5 / p.parameters().time_constant(3)), 1e-12);
}

TEST(Prediction, DecayRejectsInvalidParametersAndSetsThemByName) {
  DecayPredictorParameters params;
  params.time_constant_min(2) = 20.0;  // above the maximum
  EXPECT_THROW(DecayPredictor(kT, params), std::invalid_argument);
  params = {};
  params.shape(0) = 0.5;
  EXPECT_THROW(DecayPredictor(kT, params), std::invalid_argument);
  params = {};
  params.window = 0.1;  // shorter than the lag
  EXPECT_THROW(DecayPredictor(kT, params), std::invalid_argument);
  EXPECT_THROW(DecayPredictor(-kT), std::invalid_argument);

  params = {};
  EXPECT_TRUE(set_decay_predictor_parameter(params, "lag", 0.5));
  EXPECT_EQ(params.lag, 0.5);
  EXPECT_TRUE(set_decay_predictor_parameter(params, "shape_f_z", 1.0));
  EXPECT_EQ(params.shape(2), 1.0);
  EXPECT_TRUE(set_decay_predictor_parameter(params, "trend_gain", 0.0));
  EXPECT_EQ(params.trend_gain, Vector6::Zero());
  EXPECT_FALSE(set_decay_predictor_parameter(params, "shape_f_w", 1.0));
  EXPECT_FALSE(set_decay_predictor_parameter(params, "lags", 1.0));
  for (const auto& name : decay_predictor_parameter_names())
    EXPECT_TRUE(set_decay_predictor_parameter(params, name, 1.0)) << name;
}

TEST(Prediction, PredictAllocatesNothing) {
  auto p = make_predictor("predict", kT);
  const ReferenceHorizon past = history(p->history_length(), [](double t) {
    Output y = at_rest();
    y(0) = std::sin(t);
    y(4) = 0.1 * t;
    return y;
  });
  ReferenceHorizon out(kNy, 201);
  testing::AllocationCounter counter;
  for (int m = 1; m <= past.cols(); m += 7) {
    const ReferenceKnowledge known(past.data() + kNy * (past.cols() - m), m);
    p->predict(known, out);
  }
  EXPECT_EQ(counter.count(), 0u);
  EXPECT_TRUE(out.allFinite());
}

TEST(Prediction, DecayBeatsConstantInClosedLoopOnAHeldOutManeuver) {
  // car_slalom is not among the maneuvers the decay predictor was fitted on.
  const fs::path source = CABLECUE_SOURCE_DIR;
  auto loaded = config::load_configuration(source / "config" / "cablecue.yaml");
  ASSERT_TRUE(loaded.ok()) << loaded.error_text();
  tools::ReferenceSignal reference;
  std::string error;
  ASSERT_TRUE(
      tools::read_reference_csv(source / "data" / "maneuvers" / "car_slalom.csv", reference, error))
      << error;
  double e_y[2];
  const char* strategies[2] = {"constant", "predict"};
  for (int i = 0; i < 2; ++i) {
    tools::ReplayOptions options;
    options.strategy = strategies[i];
    options.horizon = 40;
    nlohmann::json summary;
    ASSERT_TRUE(tools::run_replay(loaded.value(), reference, options, summary, error)) << error;
    EXPECT_EQ(summary["violations"]["workspace"], 0);
    e_y[i] = summary["rms"]["e_y"].get<double>();
  }
  EXPECT_LT(e_y[1], 0.8 * e_y[0]);
}

}  // namespace
}  // namespace cablecue
