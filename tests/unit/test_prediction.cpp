// Reference predictors: the strategy names, the decay predictor's extrapolation (exact at t0,
// rest stays rest — at the configured gravity —, a sustained cue held for its longest time
// constant, an oscillation decays fast, a damped trend), its parameter checks, no allocation in
// predict(), and its purpose in closed loop: better than `constant` on a maneuver it was not fitted
// on.
#include "cablecue/control/reference_prediction.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <stdexcept>

#include "../support/allocation_counter.hpp"
#include "cablecue/config/configuration.hpp"
#include "cablecue/model/robot_model.hpp"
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
control::ReferenceHorizon history(int n, F&& f) {
  control::ReferenceHorizon h(kNy, n);
  for (int j = 0; j < n; ++j) h.col(j) = f((j - n + 1) * kT);
  return h;
}

/// The shipped parameters without the oscillator (AR) term: the decaying extrapolation alone.
control::DecayPredictorParameters decay_only() {
  control::DecayPredictorParameters params;
  params.ar_gain.setZero();
  return params;
}

/// Only the oscillator term on every channel: no envelope, no clipping, no ridge.
control::DecayPredictorParameters ar_only(int order) {
  control::DecayPredictorParameters params;
  params.ar_order = order;
  params.ar_window = 2.0;
  params.ar_ridge = 0.0;
  params.ar_clip = 1e6;
  params.ar_gain.setOnes();
  params.ar_time_constant.setConstant(1e12);
  return params;
}

control::ReferenceHorizon predict(control::ReferencePredictor& p,
                                  const control::ReferenceHorizon& past, int n) {
  control::ReferenceHorizon out(kNy, n + 1);
  const control::ReferenceKnowledge known(past.data(), past.cols());
  p.predict(known, out);
  return out;
}

TEST(Prediction, EveryNamedStrategyExists) {
  for (const auto name : control::kPredictorNames) {
    auto p = control::make_predictor(name, kT, at_rest());
    ASSERT_TRUE(p) << name;
    EXPECT_EQ(p->needs_future(), name == "oracle") << name;
  }
  EXPECT_EQ(control::predictor_names().size(), control::kPredictorNames.size());
  EXPECT_EQ(control::make_predictor("predict")->name(), "decay");  // the best causal predictor
  EXPECT_FALSE(control::make_predictor("crystal-ball"));
  EXPECT_FALSE(control::make_predictor("decay", 0.0, at_rest()));
}

TEST(Prediction, DecayIsExactAtTheCurrentSampleAndKeepsRest) {
  control::DecayPredictor p(kT, at_rest());
  const control::ReferenceHorizon rest = history(100, [](double) { return at_rest(); });
  const control::ReferenceHorizon r = predict(p, rest, 40);
  for (int k = 0; k <= 40; ++k) EXPECT_LT((r.col(k) - at_rest()).norm(), 1e-12) << k;

  const control::ReferenceHorizon moving = history(100, [](double t) {
    Output y = at_rest();
    y(0) = 1.0 + std::sin(2.0 * t);
    y(1) = -0.5 + 0.3 * t;
    y(5) = 0.2 * std::cos(3.0 * t);
    return y;
  });
  const control::ReferenceHorizon m = predict(p, moving, 40);
  EXPECT_LT((m.col(0) - moving.col(99)).norm(), 1e-12);
  EXPECT_TRUE(m.allFinite());
}

TEST(Prediction, DecayHoldsASustainedCueForItsLongestTimeConstant) {
  control::DecayPredictorParameters params = decay_only();
  params.trend_gain.setZero();
  control::DecayPredictor p(kT, at_rest(), params);
  const control::ReferenceHorizon past = history(100, [](double) {
    Output y = at_rest();
    y(0) = 2.0;
    return y;
  });
  const control::ReferenceHorizon r = predict(p, past, 60);
  const double tau = params.time_constant_max(0);
  EXPECT_NEAR(p.last_time_constant()(0), tau, 1e-9);
  for (int k = 0; k <= 60; ++k) EXPECT_NEAR(r(0, k), 2.0 * std::exp(-k * kT / tau), 1e-9) << k;
  EXPECT_NEAR(r(2, 60), -9.81, 1e-12);  // the other channels stay at rest
}

TEST(Prediction, DecayLetsAnOscillationDieOutFast) {
  control::DecayPredictorParameters params = decay_only();
  params.trend_gain.setZero();
  control::DecayPredictor p(kT, at_rest(), params);
  const control::ReferenceHorizon past = history(100, [](double t) {
    Output y = at_rest();
    y(1) = 3.0 * std::sin(2.0 * kPi * t / 1.2 + 0.5);  // a slalom, period 1.2 s
    return y;
  });
  const control::ReferenceHorizon r = predict(p, past, 40);
  EXPECT_NEAR(p.last_time_constant()(1), params.time_constant_min(1), 1e-9);
  // Much closer to the mean after one period than a constant hold would be.
  EXPECT_LT(std::abs(r(1, 24)), 0.5 * std::abs(past(1, 99)));
  // A sustained cue on the same channel is held much longer (beyond the prior τ₀).
  const double tau_oscillation = p.last_time_constant()(1);
  const control::ReferenceHorizon held = history(100, [](double) {
    Output y = at_rest();
    y(1) = -3.0;
    return y;
  });
  predict(p, held, 40);
  EXPECT_GT(p.last_time_constant()(1), params.time_constant(1));
  EXPECT_GT(p.last_time_constant()(1), 5.0 * tau_oscillation);
}

TEST(Prediction, DecayExtrapolatesADampedTrend) {
  control::DecayPredictorParameters params = decay_only();
  params.time_constant_min(0) = params.time_constant_max(0) = 100.0;  // no decay
  params.time_constant(0) = 100.0;
  control::DecayPredictor p(kT, at_rest(), params);
  const control::ReferenceHorizon past = history(100, [](double t) {
    Output y = at_rest();
    y(0) = 0.5 * t;  // rising at 0.5 m/s³
    return y;
  });
  const control::ReferenceHorizon r = predict(p, past, 40);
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
  control::DecayPredictor p(kT, at_rest(), decay_only());
  control::ReferenceHorizon one(kNy, 1);
  one.col(0) = at_rest();
  one(3, 0) = 0.1;
  const control::ReferenceHorizon r = predict(p, one, 10);
  EXPECT_NEAR(r(3, 0), 0.1, 1e-12);
  EXPECT_NEAR(r(3, 10), 0.1 * std::exp(-0.5 / p.parameters().time_constant(3)), 1e-12);
}

TEST(Prediction, ArExtrapolatesARampExactly) {
  control::DecayPredictor p(kT, at_rest(), ar_only(2));
  auto ramp = [](double t) {
    Output y = at_rest();
    y(0) = 1.0 + 0.5 * t;
    y(4) = -0.2 * t;
    return y;
  };
  const control::ReferenceHorizon past = history(p.history_length(), ramp);
  const control::ReferenceHorizon r = predict(p, past, 60);
  for (int k = 0; k <= 60; ++k) EXPECT_LT((r.col(k) - ramp(k * kT)).norm(), 1e-6) << k;
  EXPECT_NEAR(p.last_ar_coefficients()(0, 0), 2.0, 1e-6);
  EXPECT_NEAR(p.last_ar_coefficients()(1, 0), -1.0, 1e-6);
}

TEST(Prediction, ArExtrapolatesADecayingSineExactly) {
  control::DecayPredictor p(kT, at_rest(), ar_only(2));
  const double sigma = 0.3, omega = 2.0 * kPi / 1.5;
  auto sine = [&](double t) {
    Output y = at_rest();
    y(1) = 2.0 * std::exp(-sigma * t) * std::sin(omega * t + 0.4);
    return y;
  };
  const control::ReferenceHorizon past = history(p.history_length(), sine);
  const control::ReferenceHorizon r = predict(p, past, 40);
  for (int k = 0; k <= 40; ++k) EXPECT_NEAR(r(1, k), sine(k * kT)(1), 1e-6) << k;
  // The characteristic roots are e^{(−σ ± iω) T}.
  EXPECT_NEAR(p.last_ar_coefficients()(0, 1), 2.0 * std::exp(-sigma * kT) * std::cos(omega * kT),
              1e-8);
  EXPECT_NEAR(p.last_ar_coefficients()(1, 1), -std::exp(-2.0 * sigma * kT), 1e-8);
  // A channel at rest stays at rest.
  for (int k = 0; k <= 40; ++k) EXPECT_EQ(r(0, k), 0.0) << k;
}

TEST(Prediction, ArOfOrderThreeFollowsAVibrationAboutAnOffset) {
  control::DecayPredictor p(kT, at_rest(), ar_only(3));
  auto vibration = [](double t) {  // 7 Hz about a trim of 0.8 rad/s
    Output y = at_rest();
    y(3) = 0.8 + 0.1 * std::sin(2.0 * kPi * 7.0 * t + 1.0);
    return y;
  };
  const control::ReferenceHorizon past = history(p.history_length(), vibration);
  const control::ReferenceHorizon r = predict(p, past, 40);
  for (int k = 0; k <= 40; ++k) EXPECT_NEAR(r(3, k), vibration(k * kT)(3), 1e-6) << k;
  // Order 2 cannot represent it: the same signal is not followed.
  control::DecayPredictor p2(kT, at_rest(), ar_only(2));
  const control::ReferenceHorizon r2 = predict(p2, past, 40);
  EXPECT_GT((r2.row(3) - r.row(3)).cwiseAbs().maxCoeff(), 0.01);
}

TEST(Prediction, ArTermIsDampedClippedAndHoldsWithoutData) {
  control::DecayPredictorParameters params = ar_only(2);
  params.ar_time_constant(0) = 0.5;
  params.ar_clip = 1.5;
  control::DecayPredictor p(kT, at_rest(), params);
  auto ramp = [](double t) {
    Output y = at_rest();
    y(0) = 1.0 + 0.5 * t;  // 0 … 1 over the 2 s window
    y(1) = 1.0 + 0.5 * t;
    return y;
  };
  const control::ReferenceHorizon r = predict(p, history(p.history_length(), ramp), 40);
  for (int k = 0; k <= 40; ++k) {
    const double free = std::min(1.0 + 0.5 * k * kT, 1.5);  // the ramp, clipped at 1.5 max|d|
    EXPECT_NEAR(r(1, k), free, 1e-6) << k;
    EXPECT_NEAR(r(0, k), std::exp(-k * kT / 0.5) * free, 1e-6) << k;
  }
  // Too few samples to fit: the AR term holds the current deviation.
  control::ReferenceHorizon one(kNy, 3);
  one.colwise() = at_rest();
  one(1, 2) = 0.7;
  const control::ReferenceHorizon h = predict(p, one, 10);
  for (int k = 0; k <= 10; ++k) EXPECT_NEAR(h(1, k), 0.7, 1e-12) << k;
}

TEST(Prediction, DecayPredictsRestForAnEmptyHistory) {
  control::DecayPredictor p(kT, at_rest());
  control::ReferenceHorizon out = control::ReferenceHorizon::Constant(kNy, 11, 7.0);
  control::ReferenceHorizon none(kNy, 0);
  p.predict(control::ReferenceKnowledge(none.data(), 0), out);
  for (int k = 0; k <= 10; ++k) EXPECT_EQ(out.col(k), at_rest()) << k;
}

TEST(Prediction, DecayRestIsTheConfiguredGravity) {
  // A machine with standard gravity or on Mars: at rest the decay predictor holds (0, 0, −g),
  // and an empty history predicts that rest, not the default machine's.
  for (const double g : {9.80665, 3.71}) {
    MachineParameters machine;
    machine.gravity = Vector3(0.0, 0.0, -g);
    const Output rest = rest_output(RobotModel(machine));
    EXPECT_EQ(rest, (Output() << 0.0, 0.0, -g, 0.0, 0.0, 0.0).finished()) << g;
    auto p = control::make_predictor("decay", kT, rest);
    ASSERT_TRUE(p);
    const control::ReferenceHorizon still =
        history(p->history_length(), [&](double) { return rest; });
    const control::ReferenceHorizon r = predict(*p, still, 40);
    for (int k = 0; k <= 40; ++k) EXPECT_LT((r.col(k) - rest).norm(), 1e-12) << g << " k " << k;
    control::ReferenceHorizon out = control::ReferenceHorizon::Constant(kNy, 11, 7.0);
    control::ReferenceHorizon none(kNy, 0);
    p->predict(control::ReferenceKnowledge(none.data(), 0), out);
    for (int k = 0; k <= 10; ++k) EXPECT_EQ(out.col(k), rest) << g << " k " << k;
  }
}

TEST(Prediction, PredictIsCausal) {
  // The output depends on the window of past samples only: not on the known future, not on
  // samples older than history_length(); and it does depend on the current sample.
  auto p = control::make_predictor("predict", kT, at_rest());
  const int n_hist = p->history_length();
  auto signal = [](double t) {
    Output y = at_rest();
    y(0) = 1.5 * std::sin(1.3 * t) + 0.2 * t;
    y(1) = 3.0 * std::sin(2.0 * kPi * t / 1.2);
    y(2) += 0.5 * std::cos(0.7 * t);
    y(3) = 0.1 * std::sin(2.0 * kPi * 7.0 * t);
    y(4) = 0.05 * t;
    y(5) = 0.2 * std::sin(0.9 * t);
    return y;
  };
  control::ReferenceHorizon long_past = history(n_hist + 50, signal);
  const control::ReferenceHorizon future = history(41, [&](double t) { return signal(t + 99.0); });
  control::ReferenceHorizon a(kNy, 41), b(kNy, 41), c(kNy, 41);
  p->predict(control::ReferenceKnowledge(long_past.data(), long_past.cols()), a);
  p->predict(control::ReferenceKnowledge(long_past.data(), long_past.cols(), future.data(), 41), b);
  EXPECT_EQ(a, b);                            // bit for bit: the future is not read
  long_past.leftCols(50).setConstant(123.0);  // older than the window
  p->predict(control::ReferenceKnowledge(long_past.data(), long_past.cols()), c);
  EXPECT_EQ(a, c);
  long_past(1, long_past.cols() - 1) += 0.5;  // the current sample
  p->predict(control::ReferenceKnowledge(long_past.data(), long_past.cols()), c);
  EXPECT_GT((c - a).cwiseAbs().maxCoeff(), 0.1);
  // Repeating a call gives the same result (no hidden state between calls).
  p->predict(control::ReferenceKnowledge(long_past.data(), long_past.cols()), b);
  EXPECT_EQ(b, c);
}

TEST(Prediction, DecayRejectsInvalidParametersAndSetsThemByName) {
  control::DecayPredictorParameters params;
  params.time_constant_min(2) = 20.0;  // above the maximum
  EXPECT_THROW(control::DecayPredictor(kT, at_rest(), params), std::invalid_argument);
  params = {};
  params.shape(0) = 0.5;
  EXPECT_THROW(control::DecayPredictor(kT, at_rest(), params), std::invalid_argument);
  params = {};
  params.window = 0.1;  // shorter than the lag
  EXPECT_THROW(control::DecayPredictor(kT, at_rest(), params), std::invalid_argument);
  EXPECT_THROW(control::DecayPredictor(-kT, at_rest()), std::invalid_argument);
  for (double order : {-1.0, 1.5, 5.0}) {
    params = {};
    params.ar_order = order;
    EXPECT_THROW(control::DecayPredictor(kT, at_rest(), params), std::invalid_argument) << order;
  }
  params = {};
  params.ar_window = 0.0;
  EXPECT_THROW(control::DecayPredictor(kT, at_rest(), params), std::invalid_argument);
  params = {};
  params.ar_clip = 0.5;
  EXPECT_THROW(control::DecayPredictor(kT, at_rest(), params), std::invalid_argument);
  params = {};
  params.ar_ridge = -1.0;
  EXPECT_THROW(control::DecayPredictor(kT, at_rest(), params), std::invalid_argument);
  params = {};
  params.ar_time_constant(4) = 0.0;
  EXPECT_THROW(control::DecayPredictor(kT, at_rest(), params), std::invalid_argument);

  params = {};
  EXPECT_TRUE(control::set_decay_predictor_parameter(params, "lag", 0.5));
  EXPECT_EQ(params.lag, 0.5);
  EXPECT_TRUE(control::set_decay_predictor_parameter(params, "shape_f_z", 1.0));
  EXPECT_EQ(params.shape(2), 1.0);
  EXPECT_TRUE(control::set_decay_predictor_parameter(params, "trend_gain", 0.0));
  EXPECT_EQ(params.trend_gain, Vector6::Zero());
  EXPECT_FALSE(control::set_decay_predictor_parameter(params, "shape_f_w", 1.0));
  EXPECT_FALSE(control::set_decay_predictor_parameter(params, "lags", 1.0));
  EXPECT_TRUE(control::set_decay_predictor_parameter(params, "ar_order", 3.0));
  EXPECT_EQ(params.ar_order, 3.0);
  EXPECT_TRUE(control::set_decay_predictor_parameter(params, "ar_gain_omega_y", 0.25));
  EXPECT_EQ(params.ar_gain(4), 0.25);
  for (const auto& name : control::decay_predictor_parameter_names())
    EXPECT_TRUE(control::set_decay_predictor_parameter(params, name, 1.0)) << name;
}

TEST(Prediction, PredictAllocatesNothing) {
  // The shipped predictor, and the AR term at its largest order, on every channel.
  control::DecayPredictorParameters largest;
  largest.ar_order = control::kMaxArOrder;
  largest.ar_gain.setConstant(0.5);
  std::unique_ptr<control::ReferencePredictor> predictors[] = {
      control::make_predictor("predict", kT, at_rest()),
      std::make_unique<control::DecayPredictor>(kT, at_rest(), largest)};
  for (auto& p : predictors) {
    const control::ReferenceHorizon past = history(p->history_length(), [](double t) {
      Output y = at_rest();
      y(0) = std::sin(t);
      y(1) = 2.0 * std::sin(5.0 * t);
      y(4) = 0.1 * t;
      return y;
    });
    control::ReferenceHorizon out(kNy, 201);
    testing::AllocationCounter counter;
    for (int m = 1; m <= past.cols(); m += 7) {
      const control::ReferenceKnowledge known(past.data() + kNy * (past.cols() - m), m);
      p->predict(known, out);
    }
    EXPECT_EQ(counter.count(), 0u);
    EXPECT_TRUE(out.allFinite());
  }
}

TEST(Prediction, DecayBeatsConstantInClosedLoopOnAHeldOutManeuver) {
  // car_slalom is not among the maneuvers the decay predictor was fitted on.
  const fs::path source = CABLECUE_SOURCE_DIR;
  auto loaded = config::load_configuration(source / "config" / "cablecue.yaml");
  ASSERT_TRUE(loaded.ok()) << loaded.error_text();
  formats::ReferenceSignal reference;
  std::string error;
  ASSERT_TRUE(formats::read_reference_csv(source / "data" / "maneuvers" / "car_slalom.csv",
                                          reference, error))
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
