// State estimator building blocks: retraction, residual and rate Jacobians, forward kinematics,
// residual analysis, twist fit, EKF Jacobians, and the set-up checks.
#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>

#include "cablecue/estimator/state_estimator.hpp"
#include "cablecue/model/quaternion.hpp"
#include "estimator_test_support.hpp"

namespace cablecue {
namespace {

using namespace cablecue::harness;

State moving_state() {
  State x = neutral_state(Vector3{0.3, -0.2, 2.8});
  x.segment<4>(idx::kQuaternion) = quaternion_from_euler(0.15, -0.1, 0.05);
  x.segment<3>(idx::kVelocity) << 0.5, -0.3, 0.2;
  x.segment<3>(idx::kAngularVelocity) << 0.2, -0.15, 0.1;
  return x;
}

// ---------------------------------------------------------------------------------------------
// Building blocks
// ---------------------------------------------------------------------------------------------

// ---------------------------------------------------------------------------------------------
// Building blocks
// ---------------------------------------------------------------------------------------------

TEST(EstimatorKinematics, RetractAndDifferenceAreInverse) {
  const State x = moving_state();
  estimator::StateIncrement d;
  d << 0.01, -0.02, 0.03, 0.2, -0.1, 0.3, 0.1, 0.2, -0.3, 0.05, 0.01, -0.02;
  const State y = estimator::retract(x, d);
  EXPECT_NEAR(y.segment<4>(idx::kQuaternion).norm(), 1.0, 1e-14);
  EXPECT_LT((estimator::state_difference(x, y) - d).cwiseAbs().maxCoeff(), 1e-12);
  // δθ is a platform-frame rotation: R(y) = R(x) exp([δθ]×), so R(x)ᵀ R(y) b − b ≈ δθ × b.
  estimator::StateIncrement small = estimator::StateIncrement::Zero();
  small.segment<3>(3) << 1e-6, -2e-6, 3e-6;
  const Matrix3 rel = rotation_matrix(x.segment<4>(idx::kQuaternion)).transpose() *
                      rotation_matrix(estimator::retract(x, small).segment<4>(idx::kQuaternion));
  const Vector3 b{0.3, -0.7, 1.1};
  EXPECT_LT(((rel * b - b) - small.segment<3>(3).cross(b)).norm(), 1e-11);
}

TEST(EstimatorKinematics, ResidualAndRateJacobiansMatchFiniteDifferences) {
  const RobotModel model{default_machine()};
  const State x = moving_state();
  const Input lengths = cable_lengths(model, x) + Input::LinSpaced(-0.02, 0.03);
  Input e;
  estimator::CableJacobian j;
  estimator::squared_length_residuals(model, x, lengths, e, j);
  const estimator::CableJacobian m = estimator::length_rate_matrix(model, x);
  estimator::CableJacobian fd_e;
  estimator::CableJacobian fd_l;
  const double h = 1e-6;
  for (int k = 0; k < 6; ++k) {
    estimator::StateIncrement d = estimator::StateIncrement::Zero();
    d(k) = h;
    Input ep;
    Input em;
    estimator::CableJacobian unused;
    estimator::squared_length_residuals(model, estimator::retract(x, d), lengths, ep, unused);
    estimator::squared_length_residuals(model, estimator::retract(x, -d), lengths, em, unused);
    fd_e.col(k) = (ep - em) / (2 * h);
    fd_l.col(k) = (cable_lengths(model, estimator::retract(x, d)) -
                   cable_lengths(model, estimator::retract(x, -d))) /
                  (2 * h);
  }
  EXPECT_LT((j - fd_e).cwiseAbs().maxCoeff(), 1e-8);
  EXPECT_LT((m - fd_l).cwiseAbs().maxCoeff(), 1e-8);  // ∂L/∂[δr, δθ] = −Wᵀ
  EXPECT_LT((m + structure_matrix(model, x).transpose()).cwiseAbs().maxCoeff(), 1e-14);
  // L̇ = M [v; ω]: compare with the length change along the motion over a short time.
  const double dt = 1e-6;
  estimator::StateIncrement motion = estimator::StateIncrement::Zero();
  motion.head<6>() = dt * x.tail<6>();  // [v dt, ω dt]
  const State ahead = estimator::retract(x, motion);
  const Input rate_fd = (cable_lengths(model, ahead) - cable_lengths(model, x)) / dt;
  EXPECT_LT((m * x.tail<6>() - rate_fd).cwiseAbs().maxCoeff(), 1e-5);
}

TEST(EstimatorKinematics, ForwardKinematicsConvergesFromFarAway) {
  const RobotModel model{default_machine()};
  const State truth = moving_state();
  const Input lengths = cable_lengths(model, truth);
  State x = neutral_state();  // 0.5 m and 10° away
  const estimator::ForwardKinematicsResult r =
      estimator::solve_forward_kinematics(model, lengths, kAllCables, 50, 1e-10, 1e-9, x);
  EXPECT_TRUE(r.converged);
  EXPECT_LE(r.iterations, 10);
  EXPECT_LT((x.head<3>() - truth.head<3>()).norm(), 1e-9);
  EXPECT_LT(attitude_error(x, truth), 1e-9);
  // Warm-started from a pose 5 mm / 0.3° off (a cycle's prediction error), ≤ 3 steps.
  estimator::StateIncrement off = estimator::StateIncrement::Zero();
  off.head<6>() << 0.003, -0.004, 0.002, 0.004, -0.002, 0.003;
  State warm = estimator::retract(truth, off);
  const estimator::ForwardKinematicsResult w =
      estimator::solve_forward_kinematics(model, lengths, kAllCables, 8, 1e-9, 1e-9, warm);
  EXPECT_TRUE(w.converged);
  EXPECT_LE(w.iterations, 3);
  EXPECT_LT((warm.head<3>() - truth.head<3>()).norm(), 1e-9);
  // Six cables still determine the pose; the iteration cap is honoured.
  State six = neutral_state();
  EXPECT_TRUE(
      estimator::solve_forward_kinematics(model, lengths, 0x3F, 50, 1e-10, 1e-9, six).converged);
  EXPECT_LT((six.head<3>() - truth.head<3>()).norm(), 1e-8);
  State capped = neutral_state();
  const estimator::ForwardKinematicsResult c =
      estimator::solve_forward_kinematics(model, lengths, kAllCables, 1, 1e-12, 1e-9, capped);
  EXPECT_FALSE(c.converged);
  EXPECT_EQ(c.iterations, 1);
}

TEST(EstimatorKinematics, NormalisedResidualNamesASingleOutlier) {
  // With 8 cables and 6 DOF the residual of one bad length δ on cable j is (I − H) e_j δ; its
  // normalised form is largest on cable j (Baarda's w-test).
  const RobotModel model{default_machine()};
  const State truth = moving_state();
  for (int j = 0; j < kCables; ++j) {
    Input lengths = cable_lengths(model, truth);
    lengths(j) += 3e-3;
    State x = truth;
    ASSERT_TRUE(estimator::solve_forward_kinematics(model, lengths, kAllCables, 20, 1e-12, 1e-9, x)
                    .converged);
    const Input rho = cable_lengths(model, x) - lengths;
    Input normalized;
    Input redundancy;
    const double rms = estimator::analyze_residuals(estimator::length_rate_matrix(model, x), rho,
                                                    kAllCables, normalized, redundancy);
    int largest = 0;
    normalized.cwiseAbs().maxCoeff(&largest);
    EXPECT_EQ(largest, j);
    // The residual shows (1 − h_jj) of the error; the likelihood test agrees without mismatches.
    EXPECT_NEAR(rho(j), -redundancy(j) * 3e-3, 1e-6);
    EXPECT_NEAR(redundancy.sum(), kCables - 6.0, 1e-9);  // trace(I − H) = 8 − 6
    EXPECT_EQ(estimator::most_likely_faulty_cable(rho, redundancy, kAllCables, Input::Zero(), 0,
                                                  1e-5, 1e-4),
              j);
    EXPECT_GT(rms, 1e-4);
    EXPECT_NEAR(rms, std::sqrt(rho.squaredNorm() / kCables), 1e-15);
  }
}

TEST(EstimatorKinematics, TwistFitRecoversRigidMotionAndUsesTheGyro) {
  const RobotModel model{default_machine()};
  const State x = moving_state();
  const estimator::CableJacobian m = estimator::length_rate_matrix(model, x);
  const Input rates = m * x.tail<6>();
  Input residual;
  const Vector6 twist =
      estimator::twist_from_length_rates(m, rates, kAllCables, Vector3::Zero(), 0.0, residual);
  EXPECT_LT((twist - x.tail<6>()).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT(residual.cwiseAbs().maxCoeff(), 1e-12);
  // A heavily weighted gyro pins ω.
  const Vector3 gyro{0.3, 0.0, -0.1};
  const Vector6 pinned =
      estimator::twist_from_length_rates(m, rates, kAllCables, gyro, 1e8, residual);
  EXPECT_LT((pinned.tail<3>() - gyro).norm(), 1e-6);
}

// ---------------------------------------------------------------------------------------------
// EKF derivatives
// ---------------------------------------------------------------------------------------------

TEST(EstimatorEkfTest, TransitionAndMeasurementJacobiansMatchFiniteDifferences) {
  const RobotModel model{default_machine()};
  const State x = moving_state();
  Input bias;
  bias << 12, -8, 5, 20, -15, 3, -6, 9;
  const Input force = Input::LinSpaced(3000.0, 7000.0);
  using Error = Eigen::Matrix<double, estimator::EstimatorEkf::kNe, 1>;
  const auto perturb = [&](const Error& d, State& xs, Input& bs) {
    xs = estimator::retract(x, d.head<12>());
    bs = bias + d.tail<kCables>();
  };
  State x_next;
  estimator::EstimatorEkf::ErrorTransition f;
  estimator::EstimatorEkf::transition(model, x, bias, force, kT, x_next, f);
  estimator::EstimatorEkf::Measurement z;
  estimator::EstimatorEkf::MeasurementJacobian hz;
  estimator::EstimatorEkf::measurement(model, x, bias, force, z, hz);
  estimator::EstimatorEkf::ErrorTransition fd_f;
  estimator::EstimatorEkf::MeasurementJacobian fd_h;
  for (int k = 0; k < estimator::EstimatorEkf::kNe; ++k) {
    const double h = k < 12 ? 1e-6 : 1e-3;
    Error d = Error::Zero();
    d(k) = h;
    State xp, xm, np, nm;
    Input bp, bm;
    perturb(d, xp, bp);
    perturb(-d, xm, bm);
    estimator::EstimatorEkf::ErrorTransition unused_f;
    estimator::EstimatorEkf::transition(model, xp, bp, force, kT, np, unused_f);
    estimator::EstimatorEkf::transition(model, xm, bm, force, kT, nm, unused_f);
    fd_f.col(k).head<12>() =
        (estimator::state_difference(x_next, np) - estimator::state_difference(x_next, nm)) /
        (2 * h);
    fd_f.col(k).tail<kCables>() = (bp - bm) / (2 * h);
    estimator::EstimatorEkf::Measurement zp, zm;
    estimator::EstimatorEkf::MeasurementJacobian unused_h;
    estimator::EstimatorEkf::measurement(model, xp, bp, force, zp, unused_h);
    estimator::EstimatorEkf::measurement(model, xm, bm, force, zm, unused_h);
    fd_h.col(k) = (zp - zm) / (2 * h);
  }
  for (int r = 0; r < estimator::EstimatorEkf::kNe; ++r) {
    const double scale = std::max(1.0, fd_f.row(r).cwiseAbs().maxCoeff());
    EXPECT_LT((f.row(r) - fd_f.row(r)).cwiseAbs().maxCoeff() / scale, 1e-6) << "F row " << r;
  }
  for (int r = 0; r < estimator::EstimatorEkf::kNz; ++r) {
    const double scale = std::max(1.0, fd_h.row(r).cwiseAbs().maxCoeff());
    EXPECT_LT((hz.row(r) - fd_h.row(r)).cwiseAbs().maxCoeff() / scale, 1e-6) << "H row " << r;
  }
  // The predicted measurement is the model's: lengths, rates, ω and eq. (5) with u − β.
  EXPECT_LT((z.head<kCables>() - cable_lengths(model, x)).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT((z.segment<kCables>(8) - estimator::length_rate_matrix(model, x) * x.tail<6>())
                .cwiseAbs()
                .maxCoeff(),
            1e-12);
  EXPECT_LT((z.tail<3>() - output(model, x, force - bias).head<3>()).norm(), 1e-12);
}

// ---------------------------------------------------------------------------------------------
// Set-up
// ---------------------------------------------------------------------------------------------

TEST(StateEstimatorSetup, ValidatesSettingsAndCalibration) {
  EXPECT_EQ(estimator::find_invalid_setting(estimator::EstimatorSettings{}), nullptr);
  estimator::EstimatorSettings bad;
  bad.max_iterations = 0;
  EXPECT_STREQ(estimator::find_invalid_setting(bad), "max_iterations");
  bad = estimator::EstimatorSettings{};
  bad.force_max = bad.force_min;
  EXPECT_STREQ(estimator::find_invalid_setting(bad), "force_max");
  bad = estimator::EstimatorSettings{};
  bad.length_noise_std = std::nan("");
  EXPECT_STREQ(estimator::find_invalid_setting(bad), "length_noise_std");
  EXPECT_THROW((estimator::StateEstimator{default_machine(), bad}), std::invalid_argument);
  MachineParameters soft = default_machine();
  soft.cable.axial_stiffness = 0.0;
  EXPECT_THROW((estimator::StateEstimator{soft, estimator::EstimatorSettings{}}),
               std::invalid_argument);

  estimator::StateEstimator estimator{default_machine(), estimator::EstimatorSettings{}};
  WinchMeasurements m;
  m.cable_force.setConstant(5000.0);
  EXPECT_EQ(estimator.update(estimator_input(m)).status,
            estimator::EstimatorStatus::kNotCalibrated);
  State pose = neutral_state();
  EXPECT_EQ(estimator.calibrate(pose, m, Input::Constant(0.5)),
            estimator::EstimatorStatus::kInputRejected);
  m.cable_force(3) = 0.0;  // implausible tension
  EXPECT_EQ(estimator.calibrate(pose, m), estimator::EstimatorStatus::kInputRejected);
  m.cable_force(3) = 5000.0;
  pose(idx::kQuaternion) = 2.0;
  EXPECT_EQ(estimator.calibrate(pose, m), estimator::EstimatorStatus::kInputRejected);
  EXPECT_FALSE(estimator.calibrated());
  EXPECT_EQ(estimator.calibrate(neutral_state(), m), estimator::EstimatorStatus::kOk);
  EXPECT_TRUE(estimator.calibrated());
  // Live settings: thresholds yes, a filter change no, invalid no.
  estimator::EstimatorSettings live = estimator.settings();
  live.residual_rms_max = 1e-3;
  EXPECT_TRUE(estimator.set_settings(live));
  EXPECT_DOUBLE_EQ(estimator.settings().residual_rms_max, 1e-3);
  live.filter = estimator::EstimatorFilter::kKinematic;
  EXPECT_FALSE(estimator.set_settings(live));
  live = estimator.settings();
  live.sample_time = -1.0;
  EXPECT_FALSE(estimator.set_settings(live));
}
}  // namespace
}  // namespace cablecue
