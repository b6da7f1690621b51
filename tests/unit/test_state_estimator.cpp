// State estimator: derivatives, forward kinematics, accuracy against the drives plant's true
// state, fault detection (encoder jump, stuck length, forces, non-finite input), no allocation.
#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <numbers>
#include <random>
#include <vector>

#include "../support/allocation_counter.hpp"
#include "cablecue/core/drives_plant.hpp"
#include "cablecue/core/force_distribution.hpp"
#include "cablecue/core/quaternion.hpp"
#include "cablecue/core/state_estimator.hpp"

namespace cablecue {
namespace {

constexpr double kT = 0.05;
constexpr double kRadToDeg = 180.0 / std::numbers::pi;

Input alternating_signs() {
  Input s;
  s << 1, -1, 1, -1, 1, -1, 1, -1;
  return s;
}

State moving_state() {
  State x = neutral_state(Vector3{0.3, -0.2, 2.8});
  x.segment<4>(idx::kQuaternion) = quaternion_from_euler(0.15, -0.1, 0.05);
  x.segment<3>(idx::kVelocity) << 0.5, -0.3, 0.2;
  x.segment<3>(idx::kAngularVelocity) << 0.2, -0.15, 0.1;
  return x;
}

EstimatorMeasurements from_drives(const DriveMeasurements& d) {
  EstimatorMeasurements m;
  m.position_counts = d.position_counts;
  m.velocity_counts_per_s = d.velocity_counts_per_s;
  m.cable_force = d.cable_force;
  return m;
}

/// Angle of the rotation between two unit quaternions, rad.
double attitude_error(const State& a, const State& b) {
  return state_difference(a, b).segment<3>(3).norm();
}

// ---------------------------------------------------------------------------------------------
// Building blocks
// ---------------------------------------------------------------------------------------------

TEST(EstimatorKinematics, RetractAndDifferenceAreInverse) {
  const State x = moving_state();
  StateIncrement d;
  d << 0.01, -0.02, 0.03, 0.2, -0.1, 0.3, 0.1, 0.2, -0.3, 0.05, 0.01, -0.02;
  const State y = retract(x, d);
  EXPECT_NEAR(y.segment<4>(idx::kQuaternion).norm(), 1.0, 1e-14);
  EXPECT_LT((state_difference(x, y) - d).cwiseAbs().maxCoeff(), 1e-12);
  // δθ is a platform-frame rotation: R(y) = R(x) exp([δθ]×), so R(x)ᵀ R(y) b − b ≈ δθ × b.
  StateIncrement small = StateIncrement::Zero();
  small.segment<3>(3) << 1e-6, -2e-6, 3e-6;
  const Matrix3 rel = rotation_matrix(x.segment<4>(idx::kQuaternion)).transpose() *
                      rotation_matrix(retract(x, small).segment<4>(idx::kQuaternion));
  const Vector3 b{0.3, -0.7, 1.1};
  EXPECT_LT(((rel * b - b) - small.segment<3>(3).cross(b)).norm(), 1e-11);
}

TEST(EstimatorKinematics, ResidualAndRateJacobiansMatchFiniteDifferences) {
  const RobotModel model{default_machine()};
  const State x = moving_state();
  const Input lengths = cable_lengths(model, x) + Input::LinSpaced(-0.02, 0.03);
  Input e;
  CableJacobian j;
  squared_length_residuals(model, x, lengths, e, j);
  const CableJacobian m = length_rate_matrix(model, x);
  CableJacobian fd_e;
  CableJacobian fd_l;
  const double h = 1e-6;
  for (int k = 0; k < 6; ++k) {
    StateIncrement d = StateIncrement::Zero();
    d(k) = h;
    Input ep;
    Input em;
    CableJacobian unused;
    squared_length_residuals(model, retract(x, d), lengths, ep, unused);
    squared_length_residuals(model, retract(x, -d), lengths, em, unused);
    fd_e.col(k) = (ep - em) / (2 * h);
    fd_l.col(k) =
        (cable_lengths(model, retract(x, d)) - cable_lengths(model, retract(x, -d))) / (2 * h);
  }
  EXPECT_LT((j - fd_e).cwiseAbs().maxCoeff(), 1e-8);
  EXPECT_LT((m - fd_l).cwiseAbs().maxCoeff(), 1e-8);  // ∂L/∂[δr, δθ] = −Wᵀ
  EXPECT_LT((m + structure_matrix(model, x).transpose()).cwiseAbs().maxCoeff(), 1e-14);
  // L̇ = M [v; ω]: compare with the length change along the motion over a short time.
  const double dt = 1e-6;
  StateIncrement motion = StateIncrement::Zero();
  motion.head<6>() = dt * x.tail<6>();  // [v dt, ω dt]
  const State ahead = retract(x, motion);
  const Input rate_fd = (cable_lengths(model, ahead) - cable_lengths(model, x)) / dt;
  EXPECT_LT((m * x.tail<6>() - rate_fd).cwiseAbs().maxCoeff(), 1e-5);
}

TEST(EstimatorKinematics, ForwardKinematicsConvergesFromFarAway) {
  const RobotModel model{default_machine()};
  const State truth = moving_state();
  const Input lengths = cable_lengths(model, truth);
  State x = neutral_state();  // 0.5 m and 10° away
  const ForwardKinematicsResult r =
      solve_forward_kinematics(model, lengths, kAllCables, 50, 1e-10, 1e-9, x);
  EXPECT_TRUE(r.converged);
  EXPECT_LE(r.iterations, 10);
  EXPECT_LT((x.head<3>() - truth.head<3>()).norm(), 1e-9);
  EXPECT_LT(attitude_error(x, truth), 1e-9);
  // Warm-started from a pose 5 mm / 0.3° off (a cycle's prediction error), ≤ 3 steps.
  StateIncrement off = StateIncrement::Zero();
  off.head<6>() << 0.003, -0.004, 0.002, 0.004, -0.002, 0.003;
  State warm = retract(truth, off);
  const ForwardKinematicsResult w =
      solve_forward_kinematics(model, lengths, kAllCables, 8, 1e-9, 1e-9, warm);
  EXPECT_TRUE(w.converged);
  EXPECT_LE(w.iterations, 3);
  EXPECT_LT((warm.head<3>() - truth.head<3>()).norm(), 1e-9);
  // Six cables still determine the pose; the iteration cap is honoured.
  State six = neutral_state();
  EXPECT_TRUE(solve_forward_kinematics(model, lengths, 0x3F, 50, 1e-10, 1e-9, six).converged);
  EXPECT_LT((six.head<3>() - truth.head<3>()).norm(), 1e-8);
  State capped = neutral_state();
  const ForwardKinematicsResult c =
      solve_forward_kinematics(model, lengths, kAllCables, 1, 1e-12, 1e-9, capped);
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
    ASSERT_TRUE(solve_forward_kinematics(model, lengths, kAllCables, 20, 1e-12, 1e-9, x).converged);
    const Input rho = cable_lengths(model, x) - lengths;
    Input normalized;
    Input redundancy;
    const double rms =
        analyze_residuals(length_rate_matrix(model, x), rho, kAllCables, normalized, redundancy);
    int largest = 0;
    normalized.cwiseAbs().maxCoeff(&largest);
    EXPECT_EQ(largest, j);
    // The residual shows (1 − h_jj) of the error; the likelihood test agrees without mismatches.
    EXPECT_NEAR(rho(j), -redundancy(j) * 3e-3, 1e-6);
    EXPECT_NEAR(redundancy.sum(), kCables - 6.0, 1e-9);  // trace(I − H) = 8 − 6
    EXPECT_EQ(most_likely_faulty_cable(rho, redundancy, kAllCables, Input::Zero(), 0, 1e-5, 1e-4),
              j);
    EXPECT_GT(rms, 1e-4);
    EXPECT_NEAR(rms, std::sqrt(rho.squaredNorm() / kCables), 1e-15);
  }
}

TEST(EstimatorKinematics, TwistFitRecoversRigidMotionAndUsesTheGyro) {
  const RobotModel model{default_machine()};
  const State x = moving_state();
  const CableJacobian m = length_rate_matrix(model, x);
  const Input rates = m * x.tail<6>();
  Input residual;
  const Vector6 twist =
      twist_from_length_rates(m, rates, kAllCables, Vector3::Zero(), 0.0, residual);
  EXPECT_LT((twist - x.tail<6>()).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT(residual.cwiseAbs().maxCoeff(), 1e-12);
  // A heavily weighted gyro pins ω.
  const Vector3 gyro{0.3, 0.0, -0.1};
  const Vector6 pinned = twist_from_length_rates(m, rates, kAllCables, gyro, 1e8, residual);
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
  using Error = Eigen::Matrix<double, EstimatorEkf::kNe, 1>;
  const auto perturb = [&](const Error& d, State& xs, Input& bs) {
    xs = retract(x, d.head<12>());
    bs = bias + d.tail<kCables>();
  };
  State x_next;
  EstimatorEkf::ErrorTransition f;
  EstimatorEkf::transition(model, x, bias, force, kT, x_next, f);
  EstimatorEkf::Measurement z;
  EstimatorEkf::MeasurementJacobian hz;
  EstimatorEkf::measurement(model, x, bias, force, z, hz);
  EstimatorEkf::ErrorTransition fd_f;
  EstimatorEkf::MeasurementJacobian fd_h;
  for (int k = 0; k < EstimatorEkf::kNe; ++k) {
    const double h = k < 12 ? 1e-6 : 1e-3;
    Error d = Error::Zero();
    d(k) = h;
    State xp, xm, np, nm;
    Input bp, bm;
    perturb(d, xp, bp);
    perturb(-d, xm, bm);
    EstimatorEkf::ErrorTransition unused_f;
    EstimatorEkf::transition(model, xp, bp, force, kT, np, unused_f);
    EstimatorEkf::transition(model, xm, bm, force, kT, nm, unused_f);
    fd_f.col(k).head<12>() =
        (state_difference(x_next, np) - state_difference(x_next, nm)) / (2 * h);
    fd_f.col(k).tail<kCables>() = (bp - bm) / (2 * h);
    EstimatorEkf::Measurement zp, zm;
    EstimatorEkf::MeasurementJacobian unused_h;
    EstimatorEkf::measurement(model, xp, bp, force, zp, unused_h);
    EstimatorEkf::measurement(model, xm, bm, force, zm, unused_h);
    fd_h.col(k) = (zp - zm) / (2 * h);
  }
  for (int r = 0; r < EstimatorEkf::kNe; ++r) {
    const double scale = std::max(1.0, fd_f.row(r).cwiseAbs().maxCoeff());
    EXPECT_LT((f.row(r) - fd_f.row(r)).cwiseAbs().maxCoeff() / scale, 1e-6) << "F row " << r;
  }
  for (int r = 0; r < EstimatorEkf::kNz; ++r) {
    const double scale = std::max(1.0, fd_h.row(r).cwiseAbs().maxCoeff());
    EXPECT_LT((hz.row(r) - fd_h.row(r)).cwiseAbs().maxCoeff() / scale, 1e-6) << "H row " << r;
  }
  // The predicted measurement is the model's: lengths, rates, ω and eq. (5) with u − β.
  EXPECT_LT((z.head<kCables>() - cable_lengths(model, x)).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT(
      (z.segment<kCables>(8) - length_rate_matrix(model, x) * x.tail<6>()).cwiseAbs().maxCoeff(),
      1e-12);
  EXPECT_LT((z.tail<3>() - output(model, x, force - bias).head<3>()).norm(), 1e-12);
}

// ---------------------------------------------------------------------------------------------
// Set-up
// ---------------------------------------------------------------------------------------------

TEST(StateEstimatorSetup, ValidatesSettingsAndCalibration) {
  EXPECT_EQ(find_invalid_setting(EstimatorSettings{}), nullptr);
  EstimatorSettings bad;
  bad.max_iterations = 0;
  EXPECT_STREQ(find_invalid_setting(bad), "max_iterations");
  bad = EstimatorSettings{};
  bad.force_max = bad.force_min;
  EXPECT_STREQ(find_invalid_setting(bad), "force_max");
  bad = EstimatorSettings{};
  bad.length_noise_std = std::nan("");
  EXPECT_STREQ(find_invalid_setting(bad), "length_noise_std");
  EXPECT_THROW((StateEstimator{default_machine(), bad}), std::invalid_argument);
  MachineParameters soft = default_machine();
  soft.cable.axial_stiffness = 0.0;
  EXPECT_THROW((StateEstimator{soft, EstimatorSettings{}}), std::invalid_argument);

  StateEstimator estimator{default_machine(), EstimatorSettings{}};
  EstimatorMeasurements m;
  m.cable_force.setConstant(5000.0);
  EXPECT_EQ(estimator.update(m).status, EstimatorStatus::kNotCalibrated);
  State pose = neutral_state();
  EXPECT_EQ(estimator.calibrate(pose, m, Input::Constant(0.5)), EstimatorStatus::kInputRejected);
  m.cable_force(3) = 0.0;  // implausible tension
  EXPECT_EQ(estimator.calibrate(pose, m), EstimatorStatus::kInputRejected);
  m.cable_force(3) = 5000.0;
  pose(idx::kQuaternion) = 2.0;
  EXPECT_EQ(estimator.calibrate(pose, m), EstimatorStatus::kInputRejected);
  EXPECT_FALSE(estimator.calibrated());
  EXPECT_EQ(estimator.calibrate(neutral_state(), m), EstimatorStatus::kOk);
  EXPECT_TRUE(estimator.calibrated());
  // Live settings: thresholds yes, a filter change no, invalid no.
  EstimatorSettings live = estimator.settings();
  live.residual_rms_max = 1e-3;
  EXPECT_TRUE(estimator.set_settings(live));
  EXPECT_DOUBLE_EQ(estimator.settings().residual_rms_max, 1e-3);
  live.filter = EstimatorFilter::kKinematic;
  EXPECT_FALSE(estimator.set_settings(live));
  live = estimator.settings();
  live.sample_time = -1.0;
  EXPECT_FALSE(estimator.set_settings(live));
}

// ---------------------------------------------------------------------------------------------
// Closed-loop run of the drives plant (the test harness controls with the TRUE state)
// ---------------------------------------------------------------------------------------------

/// A smooth 6-DOF motion around the neutral pose, starting at rest.
struct Motion {
  Vector3 amplitude{0.40, 0.30, 0.30};        // m, peak to peak
  Vector3 frequency{0.37, 0.29, 0.43};        // Hz
  Vector3 angle_amplitude{0.28, 0.24, 0.10};  // rad, peak to peak (16°, 14°, 6°)
  Vector3 angle_frequency{0.31, 0.41, 0.23};  // Hz

  /// (1 − cos) profiles: value, first and second derivative.
  static void profile(double a, double f, double t, double& p, double& d, double& dd) {
    const double w = 2.0 * std::numbers::pi * f;
    p = 0.5 * a * (1.0 - std::cos(w * t));
    d = 0.5 * a * w * std::sin(w * t);
    dd = 0.5 * a * w * w * std::cos(w * t);
  }
};

/// Forces for a PD law towards the motion, through the force distribution; winch feed-forward.
class MotionDriver {
 public:
  explicit MotionDriver(const RobotModel& model) : model_(model) {}

  Input torques(const DrivesPlant& plant, double t) {
    const State x = plant.platform_state();
    State ref = neutral_state();
    Vector3 acc;
    Vector3 euler, euler_rate, euler_acc;
    for (int i = 0; i < 3; ++i) {
      Motion::profile(motion_.amplitude(i), motion_.frequency(i), t, ref(i), ref(7 + i), acc(i));
      Motion::profile(motion_.angle_amplitude(i), motion_.angle_frequency(i), t, euler(i),
                      euler_rate(i), euler_acc(i));
    }
    ref.head<3>() += neutral_state().head<3>();
    ref.segment<4>(idx::kQuaternion) = quaternion_from_euler(euler(0), euler(1), euler(2));
    ref.segment<3>(idx::kAngularVelocity) = euler_rate;  // small-angle approximation
    // A soft loop (0.5 Hz): a stiffer one pumps the winch modes (~17 Hz, next to the 20 Hz
    // torque updates) until the platform's true ω carries ~0.3 °/s RMS of vibration.
    const double wn = 2.0 * std::numbers::pi * 0.5;
    const double kp = wn * wn;
    const double kd = 2.0 * 0.8 * wn;
    const StateIncrement err = state_difference(x, ref);
    const Vector3 a = acc + kp * err.head<3>() + kd * err.segment<3>(6);
    const Vector3 alpha = euler_acc + kp * err.segment<3>(3) + kd * err.segment<3>(9);
    const Vector3 omega = x.segment<3>(idx::kAngularVelocity);
    Vector6 wrench;
    wrench.head<3>() = model_.mass * (a - model_.gravity);
    wrench.tail<3>() = model_.inertia * alpha + omega.cross(model_.inertia * omega);
    const ForceDistribution fd = distribute_forces(structure_matrix(model_, x), wrench,
                                                   Input::Constant(5000.0), 1000.0, 9000.0);
    if (fd.status == ForceDistributionStatus::kFeasible) forces_ = fd.forces;
    const Input speeds = -structure_matrix(model_, x).transpose() * x.tail<6>();
    return plant.winch().torque_setpoints(forces_, speeds);
  }

 private:
  const RobotModel& model_;
  Motion motion_;
  Input forces_ = Input::Constant(5000.0);
};

/// One recorded cycle.
struct Sample {
  DriveMeasurements measured;
  State truth;
  Input tensions;
};

/// The drives plant with the default (noisy, biased, quantised) sensors, calibrated estimator.
class PlantRun {
 public:
  MachineParameters machine = default_machine();
  RobotModel model{machine};
  WinchCalibration plant_calibration = calibration_at_pose(
      model, neutral_state(), Input::LinSpaced(-40.0, 60.0), alternating_signs());
  DrivesPlant plant{machine, PlantSettings{}, plant_calibration};
  MotionDriver driver{model};

  /// Calibrates `estimator` at the start pose from the plant's readings.
  void calibrate(StateEstimator& estimator) {
    ASSERT_EQ(estimator.calibrate(plant.platform_state(), from_drives(plant.measurements()),
                                  alternating_signs()),
              EstimatorStatus::kOk);
  }
  void step() { ASSERT_EQ(plant.step(driver.torques(plant, plant.time()), kT), PlantStatus::kOk); }
  Sample sample() const {
    return {plant.measurements(), plant.platform_state(), plant.cable_tensions()};
  }
  double counts_per_metre() const {
    const WinchParameters& w = machine.winch;
    return w.gear_ratio / w.drum_radius * w.encoder_counts_per_rev / (2.0 * std::numbers::pi);
  }
};

constexpr int kRecordedCycles = 320;  // 16 s

/// RMS errors of a run against the true state.
struct ErrorStatistics {
  double position = 0, attitude = 0, velocity = 0, angular_velocity = 0;
  int n = 0;
  void add(const State& estimate, const State& truth) {
    const StateIncrement d = state_difference(truth, estimate);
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
  void expect_targets() const {  // DESIGN §5
    EXPECT_LE(rms(position), 1e-3);
    EXPECT_LE(kRadToDeg * rms(attitude), 0.05);
    EXPECT_LE(rms(velocity), 5e-3);
    EXPECT_LE(kRadToDeg * rms(angular_velocity), 0.2);
  }
};

class RecordedRun : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    run_ = new PlantRun;
    samples_ = new std::vector<Sample>;
    samples_->reserve(kRecordedCycles + 1);
    samples_->push_back(run_->sample());
    for (int k = 0; k < kRecordedCycles; ++k) {
      ASSERT_EQ(run_->plant.step(run_->driver.torques(run_->plant, run_->plant.time()), kT),
                PlantStatus::kOk);
      samples_->push_back(run_->sample());
    }
  }
  static void TearDownTestSuite() {
    delete samples_;
    delete run_;
  }
  static EstimatorMeasurements measured(std::size_t k) {
    return from_drives((*samples_)[k].measured);
  }
  static StateEstimator calibrated(const EstimatorSettings& settings = EstimatorSettings{}) {
    StateEstimator e{run_->machine, settings};
    EXPECT_EQ(e.calibrate((*samples_)[0].truth, measured(0), alternating_signs()),
              EstimatorStatus::kOk);
    return e;
  }
  static PlantRun* run_;
  static std::vector<Sample>* samples_;
};
PlantRun* RecordedRun::run_ = nullptr;
std::vector<Sample>* RecordedRun::samples_ = nullptr;

TEST_F(RecordedRun, MeetsTheAccuracyTargetsWithoutFalseAlarms) {
  double max_speed = 0, max_rate = 0, max_excursion = 0;
  for (const Sample& s : *samples_) {
    max_speed = std::max(max_speed, s.truth.segment<3>(idx::kVelocity).norm());
    max_rate = std::max(max_rate, s.truth.segment<3>(idx::kAngularVelocity).norm());
    max_excursion = std::max(max_excursion, (s.truth.head<3>() - neutral_state().head<3>()).norm());
  }
  std::printf(
      "[ figures  ] motion: max speed %.3f m/s, max rate %.1f deg/s, max excursion %.3f m\n",
      max_speed, kRadToDeg * max_rate, max_excursion);
  ASSERT_GT(max_speed, 0.3);  // it really moves
  ASSERT_GT(kRadToDeg * max_rate, 10.0);

  for (EstimatorFilter filter : {EstimatorFilter::kEkf, EstimatorFilter::kKinematic}) {
    EstimatorSettings settings;
    settings.filter = filter;
    StateEstimator estimator = calibrated(settings);
    ErrorStatistics delivered, kinematic;
    double worst_rms = 0, worst_normalized = 0, worst_mismatch = 0, worst_rate = 0;
    int max_iterations = 0;
    for (std::size_t k = 1; k < samples_->size(); ++k) {
      const StateEstimate& e = estimator.update(measured(k));
      ASSERT_EQ(e.status, EstimatorStatus::kOk) << "cycle " << k << " faults " << e.faults;
      ASSERT_TRUE(e.x.allFinite());
      delivered.add(e.x, (*samples_)[k].truth);
      kinematic.add(e.kinematic, (*samples_)[k].truth);
      worst_rms = std::max(worst_rms, e.residual_rms);
      worst_normalized = std::max(worst_normalized, e.normalized_residual.cwiseAbs().maxCoeff());
      worst_mismatch = std::max(worst_mismatch, e.position_rate_mismatch.cwiseAbs().maxCoeff());
      worst_rate = std::max(worst_rate, e.rate_residual_rms);
      if (k > 1) max_iterations = std::max(max_iterations, e.iterations);
    }
    const bool ekf = filter == EstimatorFilter::kEkf;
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
    const EstimatorSettings& s = estimator.settings();
    EXPECT_LT(3 * worst_rms, s.residual_rms_max);
    EXPECT_LT(3 * worst_normalized, s.normalized_residual_max);
    EXPECT_LT(3 * worst_mismatch, s.position_rate_mismatch_max);
    EXPECT_LT(3 * worst_rate, s.rate_residual_rms_max);
  }
}

TEST_F(RecordedRun, StretchCompensationIsWhatMakesTheKinematicsAccurate) {
  EstimatorSettings raw;
  raw.compensate_cable_stretch = false;
  raw.filter = EstimatorFilter::kKinematic;
  raw.residual_rms_max = raw.normalized_residual_max = 1.0;  // no alarms wanted here
  StateEstimator uncompensated = calibrated(raw);
  raw.compensate_cable_stretch = true;
  StateEstimator compensated = calibrated(raw);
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
    StateEstimator estimator = calibrated();
    for (std::size_t i = 1; i < k; ++i) estimator.update(measured(i));
    for (int cable = 0; cable < kCables; ++cable) {
      for (double jump_mm : {-3.0, 2.0, 3.0}) {
        StateEstimator copy = estimator;
        EstimatorMeasurements m = measured(k);
        m.position_counts(cable) += std::round(jump_mm * 1e-3 * run_->counts_per_metre());
        const StateEstimate& e = copy.update(m);
        EXPECT_EQ(e.status, EstimatorStatus::kFault);
        EXPECT_TRUE(has_fault(e.faults, EstimatorFault::kLengthResidual))
            << "cycle " << k << " cable " << cable << " jump " << jump_mm << " mm";
        if (std::abs(jump_mm) >= 3.0) {
          EXPECT_TRUE(has_fault(e.faults, EstimatorFault::kPositionRateMismatch));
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
  StateEstimator estimator = calibrated();
  for (std::size_t k = 1; k + 1 < samples_->size(); ++k) {
    estimator.update(measured(k));
    if (k % 10 != 0) continue;
    for (int cable = 0; cable < kCables; ++cable) {
      EstimatorMeasurements m = measured(k + 1);
      const double step_m =
          std::abs(m.position_counts(cable) - measured(k).position_counts(cable)) /
          run_->counts_per_metre();
      if (step_m < min_step) continue;
      ++eligible;
      m.position_counts(cable) = measured(k).position_counts(cable);
      StateEstimator copy = estimator;
      const StateEstimate& e = copy.update(m);
      EXPECT_EQ(e.status, EstimatorStatus::kFault);
      EXPECT_TRUE(has_fault(e.faults, EstimatorFault::kLengthResidual));
      EXPECT_EQ(e.suspect_cable, cable);
      EXPECT_EQ(e.isolated_cable, cable);
      if (has_fault(e.faults, EstimatorFault::kPositionRateMismatch)) ++also_mismatch;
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
  EstimatorSettings settings;
  settings.enable_imu = true;
  StateEstimator estimator = calibrated(settings);
  ErrorStatistics with_imu;
  for (std::size_t k = 1; k < samples_->size(); ++k) {
    const Sample& s = (*samples_)[k];
    EstimatorMeasurements m = measured(k);
    m.imu_valid = true;
    const Output y = output(run_->model, s.truth, s.tensions);
    for (int i = 0; i < 3; ++i) {
      m.imu_specific_force(i) = y(i) + accel_noise(rng);
      m.imu_angular_velocity(i) = y(3 + i) + gyro_noise(rng);
    }
    const StateEstimate& e = estimator.update(m);
    ASSERT_EQ(e.status, EstimatorStatus::kOk) << "cycle " << k << " faults " << e.faults;
    with_imu.add(e.x, s.truth);
  }
  with_imu.print("EKF with IMU");
  with_imu.expect_targets();
  EXPECT_EQ(estimator.estimate().filter_resets, 0u);
}

TEST_F(RecordedRun, BadInputIsRejectedAndTheLastEstimateKept) {
  StateEstimator estimator = calibrated();
  for (std::size_t k = 1; k < 60; ++k) estimator.update(measured(k));
  const State before = estimator.estimate().x;
  EstimatorMeasurements m = measured(60);
  m.cable_force(5) = std::numeric_limits<double>::quiet_NaN();
  const StateEstimate& e = estimator.update(m);
  EXPECT_EQ(e.status, EstimatorStatus::kInputRejected);
  EXPECT_TRUE(has_fault(e.faults, EstimatorFault::kNonFiniteInput));
  EXPECT_EQ(e.suspect_cables, 1u << 5);
  EXPECT_EQ(e.x, before);
  EXPECT_EQ(e.rejected_inputs, 1u);
  // Too few cables for redundancy: the EKF fuses the five or six there are, without health
  // checks (kTooFewCables); the kinematic filter rejects five.
  {
    EstimatorSettings kinematic_only;
    kinematic_only.filter = EstimatorFilter::kKinematic;
    StateEstimator kinematic = calibrated(kinematic_only);
    for (std::size_t k = 1; k < 60; ++k) kinematic.update(measured(k));
    EstimatorMeasurements five = measured(60);
    five.valid_cables = 0x1F;
    EXPECT_EQ(kinematic.update(five).status, EstimatorStatus::kInputRejected);
  }
  m = measured(61);
  m.valid_cables = 0x1F;
  const StateEstimate& five = estimator.update(m);
  EXPECT_EQ(five.status, EstimatorStatus::kFault);
  EXPECT_EQ(five.faults, static_cast<EstimatorFaults>(EstimatorFault::kTooFewCables));
  EXPECT_EQ(five.used_cables, 0x1F);
  // Two periods after the last update, on five cables (2.8 mm measured).
  EXPECT_LT((five.x.head<3>() - (*samples_)[61].truth.head<3>()).norm(), 5e-3);
  m = measured(62);
  m.valid_cables = 0x3F;
  const StateEstimate& six = estimator.update(m);
  EXPECT_EQ(six.status, EstimatorStatus::kFault);
  EXPECT_TRUE(has_fault(six.faults, EstimatorFault::kTooFewCables));
  EXPECT_LT((six.x.head<3>() - (*samples_)[62].truth.head<3>()).norm(), 1e-3);
  // Seven valid cables keep redundancy (the missing one's readings are ignored, even NaN);
  // then everything recovers.
  m = measured(63);
  m.valid_cables = 0x7F;
  m.position_counts(7) = m.velocity_counts_per_s(7) = m.cable_force(7) = std::nan("");
  const StateEstimate& seven = estimator.update(m);
  EXPECT_EQ(seven.status, EstimatorStatus::kOk);
  EXPECT_EQ(seven.used_cables, 0x7F);
  EXPECT_TRUE(seven.x.allFinite() && seven.cable_length.allFinite());
  EXPECT_LT((seven.x.head<3>() - (*samples_)[63].truth.head<3>()).norm(), 1e-3);
  for (std::size_t k = 64; k < 80; ++k)
    ASSERT_EQ(estimator.update(measured(k)).status, EstimatorStatus::kOk);
  EXPECT_LT((estimator.estimate().x.head<3>() - (*samples_)[79].truth.head<3>()).norm(), 1e-3);
  // An implausible force reading is flagged, named, and replaced by the last good one.
  m = measured(80);
  m.cable_force(2) = 0.0;
  const StateEstimate& f = estimator.update(m);
  EXPECT_TRUE(has_fault(f.faults, EstimatorFault::kForceOutOfRange));
  EXPECT_EQ(f.out_of_range_forces, 1u << 2);
  EXPECT_LT((f.x.head<3>() - (*samples_)[80].truth.head<3>()).norm(), 1e-3);
}

TEST_F(RecordedRun, UpdateAllocatesNothing) {
  StateEstimator estimator = calibrated();
  std::vector<EstimatorMeasurements> inputs;
  for (std::size_t k = 1; k < samples_->size(); ++k) inputs.push_back(measured(k));
  inputs[100].position_counts(3) += 5000.0;   // a fault path
  inputs[150].cable_force(1) = std::nan("");  // the rejection path
  testing::AllocationCounter counter;
  for (const EstimatorMeasurements& m : inputs) estimator.update(m);
  EXPECT_EQ(counter.count(), 0u);
  EXPECT_GT(estimator.estimate().updates, 300u);
}

// ---------------------------------------------------------------------------------------------
// Faults injected into the live plant
// ---------------------------------------------------------------------------------------------

TEST(StateEstimatorLive, PlantEncoderJumpAndStuckLengthAreNamedInTheSameCycle) {
  PlantRun run;
  StateEstimator estimator{run.machine, EstimatorSettings{}};
  run.calibrate(estimator);
  for (int k = 0; k < 60; ++k) {
    run.step();
    ASSERT_EQ(estimator.update(from_drives(run.plant.measurements())).status, EstimatorStatus::kOk);
  }
  // Encoder jump of 3 mm on cable 4 (0-based 3).
  ASSERT_EQ(run.plant.jump_encoder(3, 3e-3 * run.counts_per_metre()), PlantStatus::kOk);
  run.step();
  const StateEstimate& jump = estimator.update(from_drives(run.plant.measurements()));
  EXPECT_TRUE(has_fault(jump.faults, EstimatorFault::kLengthResidual));
  EXPECT_EQ(jump.suspect_cable, 3);
  EXPECT_LT((jump.x.head<3>() - run.plant.platform_state().head<3>()).norm(), 1e-3);
  run.plant.clear_faults();
  estimator.reset(estimator.estimate().x);
  for (int k = 0; k < 5; ++k) {
    run.step();
    estimator.update(from_drives(run.plant.measurements()));
  }
  ASSERT_EQ(estimator.estimate().status, EstimatorStatus::kOk);
  // Stuck length on the fastest cable, frozen at its current reading.
  const Input speeds = length_rate_matrix(run.model, run.plant.platform_state()) *
                       run.plant.platform_state().tail<6>();
  int fastest = 0;
  speeds.cwiseAbs().maxCoeff(&fastest);
  ASSERT_GT(std::abs(speeds(fastest)) * kT, 2e-3);
  ASSERT_EQ(run.plant.set_stuck(DriveSensor::kPosition, fastest,
                                run.plant.measurements().position_counts(fastest)),
            PlantStatus::kOk);
  run.step();
  const StateEstimate& stuck = estimator.update(from_drives(run.plant.measurements()));
  EXPECT_EQ(stuck.status, EstimatorStatus::kFault);
  EXPECT_TRUE(has_fault(stuck.faults, EstimatorFault::kLengthResidual));
  EXPECT_TRUE(has_fault(stuck.faults, EstimatorFault::kPositionRateMismatch));
  EXPECT_EQ(stuck.suspect_cable, fastest);
  EXPECT_EQ(stuck.isolated_cable, fastest);
  EXPECT_LT((stuck.x.head<3>() - run.plant.platform_state().head<3>()).norm(), 1e-3);
}

}  // namespace
}  // namespace cablecue

namespace cablecue {
namespace {

TEST_F(RecordedRun, ALateCycleWithTimestampsIsNoEncoderFault) {
  // A cycle that comes a whole period late delivers readings 2T after the previous ones. Told
  // when the readings were taken, the estimator integrates over the true interval; assuming T,
  // the encoders' position steps disagree with their velocities.
  std::size_t k_fast = 2;
  double fastest = 0.0;
  for (std::size_t k = 2; k + 2 < samples_->size(); ++k) {
    const double v = measured(k).velocity_counts_per_s.cwiseAbs().maxCoeff();
    if (v > fastest) fastest = v, k_fast = k;
  }
  auto run = [&](bool with_times) {
    StateEstimator estimator = calibrated();
    for (std::size_t k = 1; k <= k_fast; ++k) {
      EstimatorMeasurements m = measured(k);
      if (with_times) m.time = static_cast<double>(k) * kT;
      estimator.update(m);
    }
    EstimatorMeasurements late = measured(k_fast + 2);  // sample k_fast + 1 never taken
    if (with_times) late.time = static_cast<double>(k_fast + 2) * kT;
    return estimator.update(late).faults;
  };
  EXPECT_TRUE(has_fault(run(false), EstimatorFault::kPositionRateMismatch))
      << "the recorded motion is too slow to show the mismatch";
  EXPECT_FALSE(has_fault(run(true), EstimatorFault::kPositionRateMismatch));
}

}  // namespace
}  // namespace cablecue

namespace cablecue {
namespace {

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

LossFigures ride_with_frame_loss(double loss, int runs, const std::function<StateEstimator()>& make,
                                 const std::vector<Sample>& samples,
                                 const std::function<EstimatorMeasurements(std::size_t)>& at) {
  std::mt19937 rng(8);
  std::bernoulli_distribution lost(loss);
  LossFigures f;
  const auto warnings = static_cast<EstimatorFaults>(EstimatorFault::kTooFewCables) |
                        static_cast<EstimatorFaults>(EstimatorFault::kPositionRateMismatch);
  for (int run = 0; run < runs; ++run) {
    StateEstimator estimator = make();
    for (std::size_t k = 1; k < samples.size(); ++k) {
      EstimatorMeasurements m = at(k);
      CableMask valid = 0;
      for (int i = 0; i < kCables; ++i)
        if (!lost(rng) && !lost(rng)) valid |= static_cast<CableMask>(1u << i);
      m.valid_cables = valid;
      const StateEstimate& e = estimator.update(m);
      if (e.status == EstimatorStatus::kInputRejected) {
        ++f.rejected;
        continue;
      }
      if (std::popcount(valid) < 7) ++f.partial;
      if ((e.faults & ~warnings) != 0u) {
        ++f.faults;
        std::printf("  run %d cycle %zu: valid cables %02x, faults %u\n", run, k, valid, e.faults);
      }
      f.errors.add(e.x, samples[k].truth);
      const StateIncrement d = state_difference(samples[k].truth, e.x);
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
    const Input df = measured(k).cable_force - measured(k - 1).cable_force;
    df_rms += df.squaredNorm();
    df_max = std::max(df_max, df.cwiseAbs().maxCoeff());
  }
  std::printf("[ figures  ] load-cell change per cycle: RMS %.0f N, max %.0f N\n",
              std::sqrt(df_rms / (kCables * static_cast<double>(samples_->size() - 1))), df_max);
  const auto make = [] { return calibrated(); };
  const auto at = [](std::size_t k) {
    EstimatorMeasurements m = measured(k);
    m.time = static_cast<double>(k) * kT;
    return m;
  };
  const LossFigures five = ride_with_frame_loss(0.05, 20, make, *samples_, at);
  five.errors.print("EKF estimate at 5 % frame loss");
  EXPECT_EQ(five.faults, 0);
  EXPECT_EQ(five.filter_resets, 0u);
  EXPECT_LT(five.worst_position, 5e-3);
  EXPECT_LT(five.worst_velocity, 0.1);
  // DESIGN §5's RMS targets, but the angular velocity's 0.2 deg/s.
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
