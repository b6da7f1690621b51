#pragma once
/// @file
/// GoogleTest side of the estimator harness: error statistics against the true state with the
/// docs/controller.md accuracy targets, and the `RecordedRun` fixture (one closed-loop run of the
/// drives plant, recorded once per test program and shared by every test of the suite).

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <memory>
#include <numbers>
#include <vector>

#include "estimator_harness.hpp"

namespace cablecue::harness {

inline constexpr double kT = kSampleTime;
inline constexpr double kRadToDeg = 180.0 / std::numbers::pi;

/// Angle of the rotation between the attitudes of two states, rad.
inline double attitude_error(const State& a, const State& b) {
  return estimator::state_difference(a, b).segment<3>(3).norm();
}

/// RMS errors of a run against the true state.
struct ErrorStatistics {
  double position = 0, attitude = 0, velocity = 0, angular_velocity = 0;
  int n = 0;
  void add(const State& estimate, const State& truth) {
    const estimator::StateIncrement d = estimator::state_difference(truth, estimate);
    position += d.head<3>().squaredNorm();
    attitude += d.segment<3>(3).squaredNorm();
    velocity += d.segment<3>(6).squaredNorm();
    angular_velocity += d.segment<3>(9).squaredNorm();
    ++n;
  }
  double rms(double sum) const { return std::sqrt(sum / n); }
  void print(const char* name) const {
    std::printf(
        "[ figures  ] %s: RMS position %.4f mm, attitude %.5f deg, velocity %.3f mm/s, angular "
        "velocity %.4f deg/s (%d cycles)\n",
        name, 1e3 * rms(position), kRadToDeg * rms(attitude), 1e3 * rms(velocity),
        kRadToDeg * rms(angular_velocity), n);
  }
  void expect_targets() const {  // docs/controller.md
    EXPECT_LE(rms(position), 1e-3);
    EXPECT_LE(kRadToDeg * rms(attitude), 0.05);
    EXPECT_LE(rms(velocity), 5e-3);
    EXPECT_LE(kRadToDeg * rms(angular_velocity), 0.2);
  }
};

inline constexpr int kRecordedCycles = 320;  // 16 s

/// The recorded closed-loop run: samples_[0] at rest, then one per cycle.
class RecordedRun : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    if (run_) return;
    run_ = std::make_unique<PlantRun>();
    samples_ = std::make_unique<std::vector<PlantSample>>(run_->record(kRecordedCycles));
    ASSERT_EQ(samples_->size(), static_cast<std::size_t>(kRecordedCycles) + 1);
  }
  static estimator::EstimatorMeasurements measured(std::size_t k) {
    return estimator_input((*samples_)[k].measured);
  }
  static estimator::StateEstimator calibrated(
      const estimator::EstimatorSettings& settings = estimator::EstimatorSettings{}) {
    estimator::StateEstimator e{run_->machine, settings};
    EXPECT_EQ(e.calibrate((*samples_)[0].truth, (*samples_)[0].measured, alternating_signs()),
              estimator::EstimatorStatus::kOk);
    return e;
  }
  static inline std::unique_ptr<PlantRun> run_;                      ///< the plant after the run
  static inline std::unique_ptr<std::vector<PlantSample>> samples_;  ///< one per cycle
};

}  // namespace cablecue::harness
