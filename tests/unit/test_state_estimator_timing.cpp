// State estimator with real-time imperfections on the recorded drives-plant run: a late cycle
// with and without timestamps, and frame loss.
#include <gtest/gtest.h>

#include <bit>
#include <cstdio>
#include <functional>
#include <random>
#include <vector>

#include "cablecue/estimator/state_estimator.hpp"
#include "estimator_test_support.hpp"

namespace cablecue {
namespace {

using namespace cablecue::harness;

TEST_F(RecordedRun, ALateCycleWithTimestampsIsNoEncoderFault) {
  // A cycle that comes a whole period late delivers readings 2T after the previous ones. Told
  // when the readings were taken, the estimator integrates over the true interval; assuming T,
  // the encoders' position steps disagree with their velocities.
  std::size_t k_fast = 2;
  double fastest = 0.0;
  for (std::size_t k = 2; k + 2 < samples_->size(); ++k) {
    const double v = measured(k).winches.motor_velocity.cwiseAbs().maxCoeff();
    if (v > fastest) fastest = v, k_fast = k;
  }
  auto run = [&](bool with_times) {
    estimator::StateEstimator estimator = calibrated();
    for (std::size_t k = 1; k <= k_fast; ++k) {
      estimator::EstimatorMeasurements m = measured(k);
      if (with_times) m.winches.time = static_cast<double>(k) * kT;
      estimator.update(m);
    }
    estimator::EstimatorMeasurements late = measured(k_fast + 2);  // sample k_fast + 1 never taken
    if (with_times) late.winches.time = static_cast<double>(k_fast + 2) * kT;
    return estimator.update(late).faults;
  };
  EXPECT_TRUE(estimator::has_fault(run(false), estimator::EstimatorFault::kPositionRateMismatch))
      << "the recorded motion is too slow to show the mismatch";
  EXPECT_FALSE(estimator::has_fault(run(true), estimator::EstimatorFault::kPositionRateMismatch));
}

// Frame loss (issue 8, the loss rides): each drive's two TPDOs are lost independently. At 5 % a
// cable's readings are missing in ~10 % of the cycles and two or more at once in ~19 % (no
// redundancy; some six-cable sets determine the pose poorly); at 20 % in 36 %, and fewer than six
// cables arrive in ~60 % of the cycles. The estimator must ride through both: no health fault, no
// restart of the filter, the estimate fit to control with. Before the EKF fused partial cycles on
// its own, 5 % raised kNotConverged in 6 of these 20 runs, and at 20 % the estimate was off by a
// metre.
struct LossFigures {
  ErrorStatistics errors;
  double worst_position = 0.0, worst_velocity = 0.0;
  int partial = 0, rejected = 0, faults = 0;
  std::uint64_t filter_resets = 0;
};

LossFigures ride_with_frame_loss(
    double loss, int runs, const std::function<estimator::StateEstimator()>& make,
    const std::vector<PlantSample>& samples,
    const std::function<estimator::EstimatorMeasurements(std::size_t)>& at) {
  std::mt19937 rng(8);
  std::bernoulli_distribution lost(loss);
  LossFigures f;
  const auto warnings =
      static_cast<estimator::EstimatorFaults>(estimator::EstimatorFault::kTooFewCables) |
      static_cast<estimator::EstimatorFaults>(estimator::EstimatorFault::kPositionRateMismatch);
  for (int run = 0; run < runs; ++run) {
    estimator::StateEstimator estimator = make();
    for (std::size_t k = 1; k < samples.size(); ++k) {
      estimator::EstimatorMeasurements m = at(k);
      CableMask valid = 0;
      for (int i = 0; i < kCables; ++i)
        if (!lost(rng) && !lost(rng)) valid |= static_cast<CableMask>(1u << i);
      m.winches.fresh = valid;
      const estimator::StateEstimate& e = estimator.update(m);
      if (e.status == estimator::EstimatorStatus::kInputRejected) {
        ++f.rejected;
        continue;
      }
      if (std::popcount(valid) < 7) ++f.partial;
      if ((e.faults & ~warnings) != 0u) {
        ++f.faults;
        std::printf("  run %d cycle %zu: valid cables %02x, faults %u\n", run, k, valid, e.faults);
      }
      f.errors.add(e.x, samples[k].truth);
      const estimator::StateIncrement d = estimator::state_difference(samples[k].truth, e.x);
      f.worst_position = std::max(f.worst_position, d.head<3>().norm());
      f.worst_velocity = std::max(f.worst_velocity, d.segment<3>(6).norm());
    }
    f.filter_resets += estimator.estimate().filter_resets;
  }
  std::printf(
      "[ figures  ] %d runs at %.0f %% frame loss: %d updates without redundancy, %d "
      "rejected, %d health faults, %llu filter restarts; worst position %.2f mm, velocity "
      "%.1f mm/s\n",
      runs, 100 * loss, f.partial, f.rejected, f.faults,
      static_cast<unsigned long long>(f.filter_resets), 1e3 * f.worst_position,
      1e3 * f.worst_velocity);
  return f;
}

TEST_F(RecordedRun, RidesThroughFrameLoss) {
  double df_rms = 0.0, df_max = 0.0;
  for (std::size_t k = 1; k < samples_->size(); ++k) {
    const Input df = measured(k).winches.cable_force - measured(k - 1).winches.cable_force;
    df_rms += df.squaredNorm();
    df_max = std::max(df_max, df.cwiseAbs().maxCoeff());
  }
  std::printf("[ figures  ] load-cell change per cycle: RMS %.0f N, max %.0f N\n",
              std::sqrt(df_rms / (kCables * static_cast<double>(samples_->size() - 1))), df_max);
  const auto make = [] { return calibrated(); };
  const auto at = [](std::size_t k) {
    estimator::EstimatorMeasurements m = measured(k);
    m.winches.time = static_cast<double>(k) * kT;
    return m;
  };
  const LossFigures five = ride_with_frame_loss(0.05, 20, make, *samples_, at);
  five.errors.print("EKF estimate at 5 % frame loss");
  EXPECT_EQ(five.faults, 0);
  EXPECT_EQ(five.filter_resets, 0u);
  EXPECT_LT(five.worst_position, 5e-3);
  EXPECT_LT(five.worst_velocity, 0.1);
  // docs/controller.md's RMS targets, but the angular velocity's 0.2 deg/s.
  EXPECT_LE(five.errors.rms(five.errors.position), 1e-3);
  EXPECT_LE(kRadToDeg * five.errors.rms(five.errors.attitude), 0.05);
  EXPECT_LE(five.errors.rms(five.errors.velocity), 5e-3);
  EXPECT_LE(kRadToDeg * five.errors.rms(five.errors.angular_velocity), 0.3);

  const LossFigures twenty = ride_with_frame_loss(0.2, 20, make, *samples_, at);
  twenty.errors.print("EKF estimate at 20 % frame loss");
  EXPECT_EQ(twenty.faults, 0);
  EXPECT_EQ(twenty.filter_resets, 0u);
  EXPECT_LT(twenty.worst_position, 25e-3);
  EXPECT_LT(twenty.worst_velocity, 0.5);
  EXPECT_LE(twenty.errors.rms(twenty.errors.position), 2e-3);
  EXPECT_LE(twenty.errors.rms(twenty.errors.velocity), 40e-3);
}

}  // namespace
}  // namespace cablecue
