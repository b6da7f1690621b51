// State estimator against the drives plant's true state (tests/support/estimator_harness): the
// accuracy targets, stretch compensation, fault detection (encoder jump, stuck length, forces,
// non-finite input), IMU fusion, no allocation, and faults injected into the live plant.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <limits>
#include <random>
#include <vector>

#include "../support/allocation_counter.hpp"
#include "cablecue/estimator/state_estimator.hpp"
#include "estimator_test_support.hpp"

namespace cablecue {
namespace {

using namespace cablecue::harness;

TEST_F(RecordedRun, MeetsTheAccuracyTargetsWithoutFalseAlarms) {
  double max_speed = 0, max_rate = 0, max_excursion = 0;
  for (const PlantSample& s : *samples_) {
    max_speed = std::max(max_speed, s.truth.segment<3>(idx::kVelocity).norm());
    max_rate = std::max(max_rate, s.truth.segment<3>(idx::kAngularVelocity).norm());
    max_excursion = std::max(max_excursion, (s.truth.head<3>() - neutral_state().head<3>()).norm());
  }
  std::printf(
      "[ figures  ] motion: max speed %.3f m/s, max rate %.1f deg/s, max excursion %.3f m\n",
      max_speed, kRadToDeg * max_rate, max_excursion);
  ASSERT_GT(max_speed, 0.3);  // it really moves
  ASSERT_GT(kRadToDeg * max_rate, 10.0);

  for (estimator::EstimatorFilter filter :
       {estimator::EstimatorFilter::kEkf, estimator::EstimatorFilter::kKinematic}) {
    estimator::EstimatorSettings settings;
    settings.filter = filter;
    estimator::StateEstimator estimator = calibrated(settings);
    ErrorStatistics delivered, kinematic;
    double worst_rms = 0, worst_normalized = 0, worst_mismatch = 0, worst_rate = 0;
    int max_iterations = 0;
    for (std::size_t k = 1; k < samples_->size(); ++k) {
      const estimator::StateEstimate& e = estimator.update(measured(k));
      ASSERT_EQ(e.status, estimator::EstimatorStatus::kOk)
          << "cycle " << k << " faults " << e.faults;
      ASSERT_TRUE(e.x.allFinite());
      delivered.add(e.x, (*samples_)[k].truth);
      kinematic.add(e.kinematic, (*samples_)[k].truth);
      worst_rms = std::max(worst_rms, e.residual_rms);
      worst_normalized = std::max(worst_normalized, e.normalized_residual.cwiseAbs().maxCoeff());
      worst_mismatch = std::max(worst_mismatch, e.position_rate_mismatch.cwiseAbs().maxCoeff());
      worst_rate = std::max(worst_rate, e.rate_residual_rms);
      if (k > 1) max_iterations = std::max(max_iterations, e.iterations);
    }
    const bool ekf = filter == estimator::EstimatorFilter::kEkf;
    delivered.print(ekf ? "EKF estimate" : "kinematic estimate");
    if (ekf) kinematic.print("kinematic part (same run)");
    std::printf(
        "[ figures  ] clean run: max residual RMS %.2f um, max normalised %.2f um, max "
        "position/rate mismatch %.2f um, max rate residual %.3f mm/s, max FK iterations %d, "
        "filter resets %llu\n",
        1e6 * worst_rms, 1e6 * worst_normalized, 1e6 * worst_mismatch, 1e3 * worst_rate,
        max_iterations, static_cast<unsigned long long>(estimator.estimate().filter_resets));
    delivered.expect_targets();
    kinematic.expect_targets();
    EXPECT_LE(max_iterations, 4);
    EXPECT_EQ(estimator.estimate().filter_resets, 0u);
    // The thresholds leave a margin of at least 3 over the clean run.
    const estimator::EstimatorSettings& s = estimator.settings();
    EXPECT_LT(3 * worst_rms, s.residual_rms_max);
    EXPECT_LT(3 * worst_normalized, s.normalized_residual_max);
    EXPECT_LT(3 * worst_mismatch, s.position_rate_mismatch_max);
    EXPECT_LT(3 * worst_rate, s.rate_residual_rms_max);
  }
}

TEST_F(RecordedRun, StretchCompensationIsWhatMakesTheKinematicsAccurate) {
  estimator::EstimatorSettings raw;
  raw.compensate_cable_stretch = false;
  raw.filter = estimator::EstimatorFilter::kKinematic;
  raw.residual_rms_max = raw.normalized_residual_max = 1.0;  // no alarms wanted here
  estimator::StateEstimator uncompensated = calibrated(raw);
  raw.compensate_cable_stretch = true;
  estimator::StateEstimator compensated = calibrated(raw);
  ErrorStatistics with, without;
  for (std::size_t k = 1; k < samples_->size(); ++k) {
    with.add(compensated.update(measured(k)).x, (*samples_)[k].truth);
    without.add(uncompensated.update(measured(k)).x, (*samples_)[k].truth);
  }
  without.print("kinematic, no stretch compensation");
  EXPECT_GT(without.rms(without.position), 5.0 * with.rms(with.position));
}

TEST_F(RecordedRun, EncoderJumpIsFlaggedInTheSameCycleAndNamesTheCable) {
  int checked = 0;
  int instants = 0;
  int named_by_residual_alone = 0;
  for (std::size_t k = 40; k < samples_->size(); k += 40) {
    ++instants;
    estimator::StateEstimator estimator = calibrated();
    for (std::size_t i = 1; i < k; ++i) estimator.update(measured(i));
    for (int cable = 0; cable < kCables; ++cable) {
      for (double jump_mm : {-3.0, 2.0, 3.0}) {
        estimator::StateEstimator copy = estimator;
        estimator::EstimatorMeasurements m = measured(k);
        m.winches.motor_angle(cable) += std::round(jump_mm * 1e-3 * run_->counts_per_metre()) *
                                        run_->plant.winch().angle_per_count();
        const estimator::StateEstimate& e = copy.update(m);
        EXPECT_EQ(e.status, estimator::EstimatorStatus::kFault);
        EXPECT_TRUE(estimator::has_fault(e.faults, estimator::EstimatorFault::kLengthResidual))
            << "cycle " << k << " cable " << cable << " jump " << jump_mm << " mm";
        if (std::abs(jump_mm) >= 3.0) {
          EXPECT_TRUE(
              estimator::has_fault(e.faults, estimator::EstimatorFault::kPositionRateMismatch));
        }
        EXPECT_EQ(e.suspect_cable, cable) << "cycle " << k << " jump " << jump_mm << " mm";
        int largest = 0;
        e.normalized_residual.cwiseAbs().maxCoeff(&largest);
        if (largest == cable) ++named_by_residual_alone;
        // The delivered estimate leaves the bad cable out and stays accurate.
        EXPECT_EQ(e.isolated_cable, cable);
        EXPECT_LT(e.isolated_residual_rms, 3e-5);
        EXPECT_LT((e.x.head<3>() - (*samples_)[k].truth.head<3>()).norm(), 1e-3);
        ++checked;
      }
    }
  }
  EXPECT_EQ(checked, instants * kCables * 3);
  std::printf(
      "[ figures  ] encoder jumps of -3, 2, 3 mm: %d cases, all flagged and named; the largest "
      "normalised residual alone would name %d\n",
      checked, named_by_residual_alone);
}

TEST_F(RecordedRun, StuckLengthIsFlaggedInTheSameCycle) {
  // A position reading frozen at the previous cycle's value, on every cable at many instants;
  // every case where the cable moved by more than 2 mm in the cycle must be flagged and named.
  const double min_step = 2e-3;
  int eligible = 0;
  int also_mismatch = 0;
  estimator::StateEstimator estimator = calibrated();
  for (std::size_t k = 1; k + 1 < samples_->size(); ++k) {
    estimator.update(measured(k));
    if (k % 10 != 0) continue;
    for (int cable = 0; cable < kCables; ++cable) {
      estimator::EstimatorMeasurements m = measured(k + 1);
      const double step_m =
          run_->plant.winch().counts_from_angle(
              std::abs(m.winches.motor_angle(cable) - measured(k).winches.motor_angle(cable))) /
          run_->counts_per_metre();
      if (step_m < min_step) continue;
      ++eligible;
      m.winches.motor_angle(cable) = measured(k).winches.motor_angle(cable);
      estimator::StateEstimator copy = estimator;
      const estimator::StateEstimate& e = copy.update(m);
      EXPECT_EQ(e.status, estimator::EstimatorStatus::kFault);
      EXPECT_TRUE(estimator::has_fault(e.faults, estimator::EstimatorFault::kLengthResidual));
      EXPECT_EQ(e.suspect_cable, cable);
      EXPECT_EQ(e.isolated_cable, cable);
      if (estimator::has_fault(e.faults, estimator::EstimatorFault::kPositionRateMismatch))
        ++also_mismatch;
    }
  }
  std::printf(
      "[ figures  ] stuck length (> 2 mm per cycle): %d cases flagged by the residual and named, "
      "%d also by the encoder mismatch\n",
      eligible, also_mismatch);
  EXPECT_GT(eligible, 50);
}

TEST_F(RecordedRun, ImuFusionKeepsTheTargets) {
  // Synthetic IMU at the centre of mass from the true state and tensions (the plant has none).
  std::mt19937_64 rng{3};
  std::normal_distribution<double> gyro_noise(0.0, 2e-3), accel_noise(0.0, 0.05);
  estimator::EstimatorSettings settings;
  settings.enable_imu = true;
  estimator::StateEstimator estimator = calibrated(settings);
  ErrorStatistics with_imu;
  for (std::size_t k = 1; k < samples_->size(); ++k) {
    const PlantSample& s = (*samples_)[k];
    estimator::EstimatorMeasurements m = measured(k);
    m.imu.valid = true;
    const Output y = output(run_->model, s.truth, s.tensions);
    for (int i = 0; i < 3; ++i) {
      m.imu.specific_force(i) = y(i) + accel_noise(rng);
      m.imu.angular_velocity(i) = y(3 + i) + gyro_noise(rng);
    }
    const estimator::StateEstimate& e = estimator.update(m);
    ASSERT_EQ(e.status, estimator::EstimatorStatus::kOk) << "cycle " << k << " faults " << e.faults;
    with_imu.add(e.x, s.truth);
  }
  with_imu.print("EKF with IMU");
  with_imu.expect_targets();
  EXPECT_EQ(estimator.estimate().filter_resets, 0u);
}

TEST_F(RecordedRun, BadInputIsRejectedAndTheLastEstimateKept) {
  estimator::StateEstimator estimator = calibrated();
  for (std::size_t k = 1; k < 60; ++k) estimator.update(measured(k));
  const State before = estimator.estimate().x;
  estimator::EstimatorMeasurements m = measured(60);
  m.winches.cable_force(5) = std::numeric_limits<double>::quiet_NaN();
  const estimator::StateEstimate& e = estimator.update(m);
  EXPECT_EQ(e.status, estimator::EstimatorStatus::kInputRejected);
  EXPECT_TRUE(estimator::has_fault(e.faults, estimator::EstimatorFault::kNonFiniteInput));
  EXPECT_EQ(e.suspect_cables, 1u << 5);
  EXPECT_EQ(e.x, before);
  EXPECT_EQ(e.rejected_inputs, 1u);
  // Too few cables for redundancy: the EKF fuses the five or six there are, without health
  // checks (kTooFewCables); the kinematic filter rejects five.
  {
    estimator::EstimatorSettings kinematic_only;
    kinematic_only.filter = estimator::EstimatorFilter::kKinematic;
    estimator::StateEstimator kinematic = calibrated(kinematic_only);
    for (std::size_t k = 1; k < 60; ++k) kinematic.update(measured(k));
    estimator::EstimatorMeasurements five = measured(60);
    five.winches.fresh = 0x1F;
    EXPECT_EQ(kinematic.update(five).status, estimator::EstimatorStatus::kInputRejected);
  }
  m = measured(61);
  m.winches.fresh = 0x1F;
  const estimator::StateEstimate& five = estimator.update(m);
  EXPECT_EQ(five.status, estimator::EstimatorStatus::kFault);
  EXPECT_EQ(five.faults,
            static_cast<estimator::EstimatorFaults>(estimator::EstimatorFault::kTooFewCables));
  EXPECT_EQ(five.used_cables, 0x1F);
  // Two periods after the last update, on five cables (2.8 mm measured).
  EXPECT_LT((five.x.head<3>() - (*samples_)[61].truth.head<3>()).norm(), 5e-3);
  m = measured(62);
  m.winches.fresh = 0x3F;
  const estimator::StateEstimate& six = estimator.update(m);
  EXPECT_EQ(six.status, estimator::EstimatorStatus::kFault);
  EXPECT_TRUE(estimator::has_fault(six.faults, estimator::EstimatorFault::kTooFewCables));
  EXPECT_LT((six.x.head<3>() - (*samples_)[62].truth.head<3>()).norm(), 1e-3);
  // Seven valid cables keep redundancy (the missing one's readings are ignored, even NaN);
  // then everything recovers.
  m = measured(63);
  m.winches.fresh = 0x7F;
  m.winches.motor_angle(7) = m.winches.motor_velocity(7) = m.winches.cable_force(7) = std::nan("");
  const estimator::StateEstimate& seven = estimator.update(m);
  EXPECT_EQ(seven.status, estimator::EstimatorStatus::kOk);
  EXPECT_EQ(seven.used_cables, 0x7F);
  EXPECT_TRUE(seven.x.allFinite() && seven.cable_length.allFinite());
  EXPECT_LT((seven.x.head<3>() - (*samples_)[63].truth.head<3>()).norm(), 1e-3);
  for (std::size_t k = 64; k < 80; ++k)
    ASSERT_EQ(estimator.update(measured(k)).status, estimator::EstimatorStatus::kOk);
  EXPECT_LT((estimator.estimate().x.head<3>() - (*samples_)[79].truth.head<3>()).norm(), 1e-3);
  // An implausible force reading is flagged, named, and replaced by the last good one.
  m = measured(80);
  m.winches.cable_force(2) = 0.0;
  const estimator::StateEstimate& f = estimator.update(m);
  EXPECT_TRUE(estimator::has_fault(f.faults, estimator::EstimatorFault::kForceOutOfRange));
  EXPECT_EQ(f.out_of_range_forces, 1u << 2);
  EXPECT_LT((f.x.head<3>() - (*samples_)[80].truth.head<3>()).norm(), 1e-3);
}

TEST_F(RecordedRun, UpdateAllocatesNothing) {
  estimator::StateEstimator estimator = calibrated();
  std::vector<estimator::EstimatorMeasurements> inputs;
  for (std::size_t k = 1; k < samples_->size(); ++k) inputs.push_back(measured(k));
  inputs[100].winches.motor_angle(3) += 5000.0 * run_->plant.winch().angle_per_count();  // fault
  inputs[150].winches.cable_force(1) = std::nan("");  // the rejection path
  testing::AllocationCounter counter;
  for (const estimator::EstimatorMeasurements& m : inputs) estimator.update(m);
  EXPECT_EQ(counter.count(), 0u);
  EXPECT_GT(estimator.estimate().updates, 300u);
}

// ---------------------------------------------------------------------------------------------
// Faults injected into the live plant
// ---------------------------------------------------------------------------------------------

TEST(StateEstimatorLive, PlantEncoderJumpAndStuckLengthAreNamedInTheSameCycle) {
  PlantRun run;
  estimator::StateEstimator estimator{run.machine, estimator::EstimatorSettings{}};
  ASSERT_EQ(run.calibrate(estimator), estimator::EstimatorStatus::kOk);
  for (int k = 0; k < 60; ++k) {
    ASSERT_EQ(run.step(), plant::PlantStatus::kOk);
    ASSERT_EQ(estimator.update(estimator_input(run.plant.measurements())).status,
              estimator::EstimatorStatus::kOk);
  }
  // Encoder jump of 3 mm on cable 4 (0-based 3).
  ASSERT_EQ(run.plant.jump_encoder(3, 3e-3 * run.counts_per_metre()), plant::PlantStatus::kOk);
  run.step();
  const estimator::StateEstimate& jump =
      estimator.update(estimator_input(run.plant.measurements()));
  EXPECT_TRUE(estimator::has_fault(jump.faults, estimator::EstimatorFault::kLengthResidual));
  EXPECT_EQ(jump.suspect_cable, 3);
  EXPECT_LT((jump.x.head<3>() - run.plant.platform_state().head<3>()).norm(), 1e-3);
  run.plant.clear_faults();
  estimator.reset(estimator.estimate().x);
  for (int k = 0; k < 5; ++k) {
    run.step();
    estimator.update(estimator_input(run.plant.measurements()));
  }
  ASSERT_EQ(estimator.estimate().status, estimator::EstimatorStatus::kOk);
  // Stuck length on the fastest cable, frozen at its current reading.
  const Input speeds = estimator::length_rate_matrix(run.model, run.plant.platform_state()) *
                       run.plant.platform_state().tail<6>();
  int fastest = 0;
  speeds.cwiseAbs().maxCoeff(&fastest);
  ASSERT_GT(std::abs(speeds(fastest)) * kT, 2e-3);
  ASSERT_EQ(run.plant.set_stuck(plant::DriveSensor::kPosition, fastest,
                                run.plant.measurements().motor_angle(fastest)),
            plant::PlantStatus::kOk);
  run.step();
  const estimator::StateEstimate& stuck =
      estimator.update(estimator_input(run.plant.measurements()));
  EXPECT_EQ(stuck.status, estimator::EstimatorStatus::kFault);
  EXPECT_TRUE(estimator::has_fault(stuck.faults, estimator::EstimatorFault::kLengthResidual));
  EXPECT_TRUE(estimator::has_fault(stuck.faults, estimator::EstimatorFault::kPositionRateMismatch));
  EXPECT_EQ(stuck.suspect_cable, fastest);
  EXPECT_EQ(stuck.isolated_cable, fastest);
  EXPECT_LT((stuck.x.head<3>() - run.plant.platform_state().head<3>()).norm(), 1e-3);
}

}  // namespace
}  // namespace cablecue
