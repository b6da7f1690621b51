// Winch model, CVODES rigid-body plant and high-fidelity drives plant.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstddef>
#include <cstdio>
#include <ctime>
#include <limits>
#include <numbers>
#include <random>
#include <vector>

#include "cablecue/model/force_distribution.hpp"
#include "cablecue/model/quaternion.hpp"
#include "cablecue/model/rk4.hpp"
#include "cablecue/model/winch.hpp"
#include "cablecue/plant/drives_plant.hpp"
#include "cablecue/plant/rigid_body_plant.hpp"

// Allocation counter: malloc, calloc and realloc (operator new goes through malloc) are
// interposed for this executable and the shared SUNDIALS libraries. Sanitizers interpose them
// themselves, so the count (and its test) exists only in builds without ASan/TSan.
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
#define CABLECUE_COUNT_ALLOCATIONS 0
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer)
#define CABLECUE_COUNT_ALLOCATIONS 0
#endif
#endif
#ifndef CABLECUE_COUNT_ALLOCATIONS
#define CABLECUE_COUNT_ALLOCATIONS 1
#endif

#if CABLECUE_COUNT_ALLOCATIONS
namespace {
std::atomic<long> g_allocations{0};
}  // namespace
extern "C" {
void* __libc_malloc(std::size_t size);
void* __libc_calloc(std::size_t count, std::size_t size);
void* __libc_realloc(void* pointer, std::size_t size);
void* malloc(std::size_t size) noexcept {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  return __libc_malloc(size);
}
void* calloc(std::size_t count, std::size_t size) noexcept {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  return __libc_calloc(count, size);
}
void* realloc(void* pointer, std::size_t size) noexcept {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  return __libc_realloc(pointer, size);
}
}
#endif

namespace cablecue {
namespace {

constexpr double kT = 0.05;  // controller sample time, s

double thread_cpu_seconds() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

Input alternating_signs() {
  Input s;
  s << 1, -1, 1, -1, 1, -1, 1, -1;
  return s;
}

Input distribution(const RobotModel& model, const State& x, const Vector6& wrench,
                   double preferred) {
  const ForceDistribution fd = distribute_forces(structure_matrix(model, x), wrench,
                                                 Input::Constant(preferred), 1000.0, 9000.0);
  EXPECT_EQ(fd.status, ForceDistributionStatus::kFeasible);
  return fd.forces;
}

// ---------------------------------------------------------------------------------------------
// Winch model
// ---------------------------------------------------------------------------------------------

class WinchTest : public ::testing::Test {
 protected:
  MachineParameters machine = default_machine();
  RobotModel model{machine};
  WinchModel winch{machine.winch};
  WinchCalibration calibration =
      calibration_at_pose(model, neutral_state(), Input::LinSpaced(-3.0, 4.0), alternating_signs());
};

TEST_F(WinchTest, CountsAngleLengthRoundTrip) {
  ASSERT_TRUE(is_valid(calibration));
  const double cpr = machine.winch.encoder_counts_per_rev;
  EXPECT_DOUBLE_EQ(winch.counts_from_angle(2.0 * std::numbers::pi), cpr);
  EXPECT_EQ(winch.angle_per_count(), motor_angle_per_count(machine.winch));
  EXPECT_DOUBLE_EQ(motor_angle_per_count(machine.winch) * cpr, 2.0 * std::numbers::pi);
  // Quantised angles are whole counts, at most half a count from the exact angle.
  for (double angle : {-250.0, -1.0, 0.0, 0.3, 17.0, 420.0}) {
    const double q = winch.counts_from_angle(winch.quantize_angle(angle));
    EXPECT_NEAR(q, std::round(q), 1e-6);
    EXPECT_LE(std::abs(winch.quantize_angle(angle) - angle), 0.5 * winch.angle_per_count());
    EXPECT_EQ(std::llround(q), winch.encoder_counts(angle));
  }
  for (double angle : {-250.0, -1.0, 0.0, 0.3, 17.0, 420.0}) {
    EXPECT_NEAR(winch.angle_from_counts(winch.counts_from_angle(angle)), angle, 1e-12 * 420.0);
    // A reported (integer) count is within half a count of the exact angle.
    const std::int32_t counts = winch.encoder_counts(angle);
    EXPECT_LE(std::abs(static_cast<double>(counts) - winch.counts_from_angle(angle)), 0.5);
    for (int i = 0; i < kCables; ++i) {
      const double l = winch.cable_length(angle, i, calibration);
      EXPECT_NEAR(winch.motor_angle(l, i, calibration), angle, 1e-9);
    }
  }
  // One drum revolution (G motor revolutions) moves the cable by 2π r, in the winding direction.
  const double turn = 2.0 * std::numbers::pi * machine.winch.gear_ratio;
  for (int i = 0; i < kCables; ++i) {
    const double theta0 = calibration.angle_offset(i);
    EXPECT_DOUBLE_EQ(winch.cable_length(theta0, i, calibration), calibration.length_offset(i));
    const double dl = winch.cable_length(theta0 + turn, i, calibration) -
                      winch.cable_length(theta0, i, calibration);
    EXPECT_NEAR(dl, calibration.winding_sign(i) * 2.0 * std::numbers::pi * 0.1, 1e-12);
    // Speeds convert like lengths.
    EXPECT_NEAR(winch.cable_speed(winch.motor_rate(0.7, i, calibration), i, calibration), 0.7,
                1e-15);
  }
  // Vector forms and the calibration pose.
  const Input lengths = cable_lengths(model, neutral_state());
  const Input angles = winch.motor_angles(lengths, calibration);
  EXPECT_LT((angles - calibration.angle_offset).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT((winch.cable_lengths(angles + Input::Constant(5.0), calibration) - lengths)
                .cwiseAbs()
                .maxCoeff(),
            5.0 * 0.01 + 1e-12);
  // Saturation of the int32 counts.
  EXPECT_EQ(winch.encoder_counts(1e12), std::numeric_limits<std::int32_t>::max());
  EXPECT_EQ(winch.encoder_counts(-1e12), std::numeric_limits<std::int32_t>::min());
  EXPECT_EQ(winch.encoder_counts(std::nan("")), 0);
}

TEST_F(WinchTest, PermilleRoundsAndSaturates) {
  const double rated = machine.winch.rated_torque;
  EXPECT_EQ(winch.torque_to_permille(rated), 1000);
  EXPECT_EQ(winch.torque_to_permille(-rated), -1000);
  EXPECT_EQ(winch.torque_to_permille(0.0124 * rated), 12);
  EXPECT_EQ(winch.torque_to_permille(0.0126 * rated), 13);
  EXPECT_EQ(winch.torque_to_permille(-0.0126 * rated), -13);
  EXPECT_EQ(winch.torque_to_permille(40.0 * rated), 32767);
  EXPECT_EQ(winch.torque_to_permille(-40.0 * rated), -32768);
  EXPECT_EQ(winch.torque_to_permille(std::nan("")), 0);
  EXPECT_DOUBLE_EQ(winch.permille_to_torque(1000), rated);
  EXPECT_DOUBLE_EQ(winch.permille_to_torque(-250), -0.25 * rated);
  // Round trip within half a ‰.
  for (double tau : {-201.3, -3.3, 0.07, 55.55, 149.9})
    EXPECT_LE(std::abs(winch.permille_to_torque(winch.torque_to_permille(tau)) - tau),
              0.5e-3 * rated + 1e-12);
}

TEST_F(WinchTest, FeedforwardTermsHaveTheDocumentedSigns) {
  const WinchParameters& p = machine.winch;
  const double r_over_g = p.drum_radius / p.gear_ratio;
  const double force = 5000.0;
  const double hold = winch.torque_setpoint(force);
  EXPECT_DOUBLE_EQ(hold, r_over_g * force);  // pure holding torque, positive pulls in
  EXPECT_GT(hold, 0.0);
  EXPECT_DOUBLE_EQ(winch.equivalent_inertia(),
                   p.motor_inertia + p.drum_inertia / (p.gear_ratio * p.gear_ratio));

  // Reeling in (l̇ < 0): friction opposes the motion, so it needs more torque; paying out less.
  const double speed = 0.5;  // m/s
  const double rate_in = speed * p.gear_ratio / p.drum_radius;
  const double reel_in = winch.torque_setpoint(force, -speed);
  const double pay_out = winch.torque_setpoint(force, speed);
  EXPECT_NEAR(reel_in - hold, p.viscous_friction * rate_in + p.coulomb_friction, 1e-12);
  EXPECT_NEAR(hold - pay_out, p.viscous_friction * rate_in + p.coulomb_friction, 1e-12);

  // Accelerating the cable inwards (l̈ < 0) needs more torque.
  const double acc = 2.0;  // m/s²
  const double acc_in = acc * p.gear_ratio / p.drum_radius;
  EXPECT_NEAR(winch.torque_setpoint(force, 0.0, -acc) - hold, winch.equivalent_inertia() * acc_in,
              1e-12);
  EXPECT_NEAR(hold - winch.torque_setpoint(force, 0.0, acc), winch.equivalent_inertia() * acc_in,
              1e-12);

  // Limited to ±max_torque.
  EXPECT_DOUBLE_EQ(winch.torque_setpoint(1e6), p.max_torque);
  EXPECT_DOUBLE_EQ(winch.torque_setpoint(-1e6), -p.max_torque);

  // The steady-state inverse recovers the force, at rest and moving.
  EXPECT_NEAR(winch.force_from_torque(hold), force, 1e-9);
  EXPECT_NEAR(winch.force_from_torque(reel_in, rate_in), force, 1e-9);
  EXPECT_NEAR(winch.force_from_torque(pay_out, -rate_in), force, 1e-9);
}

TEST_F(WinchTest, RejectsUnphysicalParameters) {
  WinchParameters bad = machine.winch;
  bad.drum_radius = 0.0;
  EXPECT_FALSE(WinchModel::is_valid(bad));
  EXPECT_THROW(WinchModel{bad}, std::invalid_argument);
  bad = machine.winch;
  bad.coulomb_friction = -1.0;
  EXPECT_FALSE(WinchModel::is_valid(bad));
  EXPECT_TRUE(WinchModel::is_valid(machine.winch));
  WinchCalibration c = calibration;
  c.winding_sign(3) = 0.5;
  EXPECT_FALSE(is_valid(c));
}

// ---------------------------------------------------------------------------------------------
// Rigid-body plant (paper model, CVODES Adams)
// ---------------------------------------------------------------------------------------------

struct Invariants {
  Vector3 linear_momentum;   // m v (W)
  Vector3 angular_momentum;  // R I ω (W)
  double kinetic_energy;
};

Invariants invariants(const RobotModel& model, const State& x) {
  const Vector4 q = x.segment<4>(idx::kQuaternion).normalized();
  const Vector3 v = x.segment<3>(idx::kVelocity);
  const Vector3 omega = x.segment<3>(idx::kAngularVelocity);
  return {model.mass * v, rotation_matrix(q) * (model.inertia * omega),
          0.5 * model.mass * v.squaredNorm() + 0.5 * omega.dot(model.inertia * omega)};
}

TEST(RigidBodyPlant, ConservesMomentumAndEnergyWithoutForces) {
  MachineParameters machine = default_machine();
  machine.gravity.setZero();
  plant::RigidBodyPlant plant{machine, plant::PlantSettings{}};
  State x = neutral_state();
  x.segment<4>(idx::kQuaternion) = quaternion_from_euler(0.3, -0.2, 0.5);
  x.segment<3>(idx::kVelocity) << 0.3, -0.2, 0.1;
  x.segment<3>(idx::kAngularVelocity) << 0.8, -1.5, 0.6;  // tumbling about no principal axis
  ASSERT_EQ(plant.reset(x), plant::PlantStatus::kOk);
  const Invariants start = invariants(plant.model(), x);
  double p_err = 0.0, h_err = 0.0, e_err = 0.0, q_err = 0.0;
  for (int k = 0; k < 200; ++k) {  // 10 s in control steps (a ReInit each)
    ASSERT_EQ(plant.step(Input::Zero(), kT), plant::PlantStatus::kOk);
    const Invariants now = invariants(plant.model(), plant.state());
    p_err = std::max(
        p_err, (now.linear_momentum - start.linear_momentum).norm() / start.linear_momentum.norm());
    h_err = std::max(h_err, (now.angular_momentum - start.angular_momentum).norm() /
                                start.angular_momentum.norm());
    e_err =
        std::max(e_err, std::abs(now.kinetic_energy - start.kinetic_energy) / start.kinetic_energy);
    q_err = std::max(q_err, std::abs(plant.quaternion_norm() - 1.0));
  }
  EXPECT_NEAR(plant.time(), 10.0, 1e-12);
  std::printf(
      "[ figures  ] 10 s tumbling: rel. error |p| %.2e, |R I w| %.2e, E %.2e, | |q|-1 | %.2e\n",
      p_err, h_err, e_err, q_err);
  EXPECT_LT(p_err, 1e-9);
  EXPECT_LT(h_err, 1e-9);
  EXPECT_LT(e_err, 1e-9);
  EXPECT_LT(q_err, 2e-8);  // the norm is not controlled, only integrated: ~1e-8 at rtol 1e-10
  // The body really tumbled: ω in P changed direction.
  EXPECT_GT((plant.state().segment<3>(idx::kAngularVelocity) - x.segment<3>(idx::kAngularVelocity))
                .norm(),
            0.1);
}

TEST(RigidBodyPlant, Rk4ConvergesWithOrderFour) {
  const MachineParameters machine = default_machine();
  plant::PlantSettings tight;
  tight.relative_tolerance = 1e-13;
  tight.absolute_tolerance = 1e-14;
  plant::RigidBodyPlant plant{machine, tight};
  const RobotModel& model = plant.model();
  State x0 = neutral_state(Vector3{0.3, -0.2, 2.2});
  x0.segment<4>(idx::kQuaternion) = quaternion_from_euler(0.1, 0.05, -0.03);
  x0.segment<3>(idx::kVelocity) << 0.5, -0.4, 0.3;
  x0.segment<3>(idx::kAngularVelocity) << 0.3, -0.2, 0.4;
  // Not an equilibrium: the static distribution plus a pattern of ±300 N.
  Input pattern;
  pattern << 1.0, -1.0, 0.5, -0.5, 0.8, -0.2, -1.0, 0.4;
  const Input u = distribution(model, x0, static_wrench(model, x0), 5000.0) + 300.0 * pattern;
  const double horizon = 0.5;
  ASSERT_EQ(plant.reset(x0), plant::PlantStatus::kOk);
  ASSERT_EQ(plant.step(u, horizon), plant::PlantStatus::kOk);
  const State reference = plant.state();
  ASSERT_GT((reference.head<3>() - x0.head<3>()).norm(), 0.1);  // it moved

  // With constant tensions the platform oscillates at up to ~23 rad/s at this pose (eigenvalues
  // of ∂f/∂x), so RK4 is in its asymptotic regime only for h ≲ 1/50 s.
  double previous = 0.0;
  for (int n = 32; n <= 256; n *= 2) {
    State x = x0;
    for (int k = 0; k < n; ++k) x = rk4_step(model, x, u, horizon / n);
    const double error = (x - reference).cwiseAbs().maxCoeff();
    if (n > 32) {
      const double order = std::log2(previous / error);
      std::printf("[ figures  ] RK4 h = %.5f s: error %.3e, observed order %.3f\n", horizon / n,
                  error, order);
      EXPECT_GE(order, 3.7);
      EXPECT_LE(order, 4.3);
    }
    previous = error;
  }
}

TEST(RigidBodyPlant, StaticForceDistributionHoldsThePlatform) {
  plant::RigidBodyPlant plant{default_machine(), plant::PlantSettings{}};
  const State x0 = neutral_state();
  const Input u = distribution(plant.model(), x0, static_wrench(plant.model(), x0), 5000.0);
  EXPECT_GE(u.minCoeff(), 1000.0);
  EXPECT_LE(u.maxCoeff(), 9000.0);
  ASSERT_EQ(plant.reset(x0), plant::PlantStatus::kOk);
  double drift = 0.0;
  for (int k = 0; k < 20; ++k) {
    ASSERT_EQ(plant.step(u, kT), plant::PlantStatus::kOk);
    drift = std::max(drift, (plant.state().head<3>() - x0.head<3>()).norm());
  }
  std::printf("[ figures  ] static hold 1 s: drift %.2e m\n", drift);
  EXPECT_LT(drift, 1e-6);
  EXPECT_LT((plant.state() - x0).cwiseAbs().maxCoeff(), 1e-6);
}

TEST(RigidBodyPlant, ReportsBadArgumentsAndSolverFailures) {
  plant::RigidBodyPlant plant{default_machine(), plant::PlantSettings{}};
  State x0 = neutral_state();
  x0.segment<3>(idx::kAngularVelocity) << 1.0, -2.0, 0.5;
  ASSERT_EQ(plant.reset(x0), plant::PlantStatus::kOk);
  Input u = Input::Constant(5000.0);
  u(2) = std::nan("");
  EXPECT_EQ(plant.step(u, kT), plant::PlantStatus::kInvalidArgument);
  EXPECT_EQ(plant.step(Input::Constant(5000.0), 0.0), plant::PlantStatus::kInvalidArgument);
  EXPECT_EQ(plant.step(Input::Constant(5000.0), -kT), plant::PlantStatus::kInvalidArgument);
  State bad = x0;
  bad(0) = std::numeric_limits<double>::infinity();
  EXPECT_EQ(plant.reset(bad), plant::PlantStatus::kInvalidArgument);
  EXPECT_EQ(plant.state(), x0);
  // Tensions that overflow the wrench: the right-hand side is not finite and CVODES gives up;
  // state and time stay as they were.
  ASSERT_EQ(plant.reset(x0, 1.0), plant::PlantStatus::kOk);
  EXPECT_EQ(plant.step(Input::Constant(std::numeric_limits<double>::max()), kT),
            plant::PlantStatus::kSolverFailure);
  EXPECT_LT(plant.last_solver_flag(), 0);
  EXPECT_EQ(plant.state(), x0);
  EXPECT_EQ(plant.time(), 1.0);
  // And it recovers after a reset.
  ASSERT_EQ(plant.reset(x0), plant::PlantStatus::kOk);
  EXPECT_EQ(plant.step(Input::Zero(), kT), plant::PlantStatus::kOk);
  EXPECT_NEAR(plant.time(), kT, 1e-15);
  EXPECT_THROW(
      (plant::RigidBodyPlant{default_machine(), plant::PlantSettings{.relative_tolerance = 0.0}}),
      std::invalid_argument);
}

// ---------------------------------------------------------------------------------------------
// High-fidelity drives plant (CVODES BDF)
// ---------------------------------------------------------------------------------------------

class DrivesPlantTest : public ::testing::Test {
 protected:
  MachineParameters machine = default_machine();
  RobotModel model{machine};
  State pose = neutral_state();
  WinchCalibration calibration =
      calibration_at_pose(model, pose, Input::LinSpaced(-50.0, 50.0), alternating_signs());
  Input hold = distribution(model, pose, static_wrench(model, pose), 5000.0);

  static plant::PlantSettings noise_free() {
    plant::PlantSettings s;
    s.force_noise_std = 0.0;
    s.force_bias_max = 0.0;
    s.quantize_torque = false;
    return s;
  }
};

TEST_F(DrivesPlantTest, StartsInStaticEquilibriumWithExactTensions) {
  plant::DrivesPlant plant{machine, noise_free(), calibration};
  ASSERT_EQ(plant.reset(pose, hold), plant::PlantStatus::kOk);
  EXPECT_LT((plant.cable_tensions() - hold).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_LT((plant.measurements().cable_force - hold).cwiseAbs().maxCoeff(), 1e-6);
  // Encoders read the calibration's angles for the geometric lengths (whole counts).
  const Input angles = plant.measurements().motor_angle;
  for (int i = 0; i < kCables; ++i) {
    const double counts = plant.winch().counts_from_angle(angles(i));
    EXPECT_NEAR(counts, std::round(counts), 1e-6);
    EXPECT_NEAR(plant.winch().cable_length(angles(i), i, calibration),
                cable_lengths(model, pose)(i), 0.5 * plant.winch().angle_per_count() * 0.01);
  }
  EXPECT_EQ(plant.measurements().fresh, kAllCables);
  EXPECT_EQ(plant.measurements().time, plant.time());
  // The cables are stretched by T λ / EA (a few mm).
  const Input stretch = cable_lengths(model, pose) - plant.unstretched_lengths();
  std::printf("[ figures  ] cable stretch at the neutral hold: %.2f ... %.2f mm\n",
              1e3 * stretch.minCoeff(), 1e3 * stretch.maxCoeff());
  EXPECT_GT(stretch.minCoeff(), 0.0);
  EXPECT_LT(stretch.maxCoeff(), 0.01);
  // Holding torques keep it there exactly.
  for (int k = 0; k < 10; ++k)
    ASSERT_EQ(plant.step(plant.winch().torque_setpoints(hold), kT), plant::PlantStatus::kOk);
  EXPECT_LT((plant.platform_state() - pose).cwiseAbs().maxCoeff(), 1e-8);
  EXPECT_LT((plant.cable_tensions() - hold).cwiseAbs().maxCoeff(), 1e-3);
}

TEST_F(DrivesPlantTest, AnalyticJacobianMatchesFiniteDifferences) {
  plant::DrivesPlant plant{machine, noise_free(), calibration};
  // A moving, rotated state with every cable stretched (the no-push clamp inactive), then winch
  // angles and rates off their consistent values (±0.5 mm of cable, ±0.2 m/s), one motor turning
  // inside the friction's tanh zone.
  State x = neutral_state(Vector3{0.2, -0.1, 2.4});
  x.segment<4>(idx::kQuaternion) = quaternion_from_euler(0.05, -0.04, 0.02);
  x.segment<3>(idx::kVelocity) << 0.4, -0.3, 0.2;
  x.segment<3>(idx::kAngularVelocity) << 0.2, -0.1, 0.3;
  ASSERT_EQ(plant.reset(x, hold), plant::PlantStatus::kOk);
  plant::DrivesState z = plant.state();
  std::mt19937 rng{7};
  std::uniform_real_distribution<double> d(-1.0, 1.0);
  for (int i = 0; i < kCables; ++i) {
    z(plant::drives_idx::kMotorAngle + i) += 0.05 * d(rng);
    z(plant::drives_idx::kMotorRate + i) += 20.0 * d(rng);
  }
  z(plant::drives_idx::kMotorRate + 3) = 0.004;  // ε = 0.01 rad/s
  const Input torque = plant.winch().torque_setpoints(hold) + Input::Constant(3.0);
  // Released brakes, then three engaged (their spring and damper in the right-hand side).
  plant::DrivesJacobian released;
  for (const bool braked : {false, true}) {
    SCOPED_TRACE(braked ? "brakes 1, 4, 6 engaged" : "brakes released");
    if (braked) {
      for (const int i : {0, 3, 5}) ASSERT_EQ(plant.engage_brake(i, 20.0), plant::PlantStatus::kOk);
    }
    plant::DrivesState zdot;
    plant::DrivesJacobian jac;
    plant.derivative_jacobian(z, torque, zdot, jac);
    EXPECT_LT((zdot - plant.derivative(z, torque)).cwiseAbs().maxCoeff(), 1e-9);
    plant::DrivesJacobian fd;
    for (int j = 0; j < plant::kDrivesNx; ++j) {
      const double h = 1e-6 * std::max(1.0, std::abs(z(j)));
      plant::DrivesState zp = z;
      plant::DrivesState zm = z;
      zp(j) += h;
      zm(j) -= h;
      fd.col(j) = (plant.derivative(zp, torque) - plant.derivative(zm, torque)) / (2.0 * h);
    }
    // Entry-wise, relative to the size of each row.
    for (int r = 0; r < plant::kDrivesNx; ++r) {
      const double scale = std::max(1.0, fd.row(r).cwiseAbs().maxCoeff());
      EXPECT_LT((jac.row(r) - fd.row(r)).cwiseAbs().maxCoeff() / scale, 1e-6) << "row " << r;
    }
    // Engaging brake 4 adds −k_b / J and −c_b / J to its motor's row, nothing elsewhere.
    if (!braked) {
      released = jac;
      continue;
    }
    const int angle3 = plant::drives_idx::kMotorAngle + 3;
    const int rate3 = plant::drives_idx::kMotorRate + 3;
    const double j_eq = plant.winch().equivalent_inertia();
    const plant::DrivesPlantOptions& o = plant.options();
    EXPECT_NEAR(jac(rate3, angle3) - released(rate3, angle3), -o.brake_stiffness / j_eq, 1e-6);
    EXPECT_NEAR(jac(rate3, rate3) - released(rate3, rate3), -o.brake_damping / j_eq, 1e-9);
    EXPECT_EQ(jac.row(rate3 - 2), released.row(rate3 - 2));  // cable 2: released
  }
}

// An engaged brake is a spring-damper from the motor shaft to the frame, in the right-hand side.
// Closing as its drive lets go (no torque held), it winds up by r T / (G k_b) under the cable and
// the platform settles a little lower; closing with the cable's torque held, it keeps the
// platform where it is. A released brake adds nothing.
TEST_F(DrivesPlantTest, AnEngagedBrakeHoldsTheDrumOnItsSpring) {
  const WinchParameters& w = machine.winch;
  const double rho = w.drum_radius / w.gear_ratio;
  const Input zero = Input::Zero();
  // Holding the cables' torques from the start: a static equilibrium without any motor torque.
  plant::DrivesPlant held{machine, noise_free(), calibration};
  ASSERT_EQ(held.reset(pose, hold), plant::PlantStatus::kOk);
  const Input angles = held.motor_angles();
  for (int i = 0; i < kCables; ++i) {
    ASSERT_EQ(held.engage_brake(i, rho * hold(i)), plant::PlantStatus::kOk);
    EXPECT_TRUE(held.brake(i).engaged);
  }
  EXPECT_LT((held.brake_torques() - rho * hold).cwiseAbs().maxCoeff(), 1e-9);
  for (int k = 0; k < 20; ++k) ASSERT_EQ(held.step(zero, kT), plant::PlantStatus::kOk);
  EXPECT_LT((held.platform_state() - pose).cwiseAbs().maxCoeff(), 1e-8);
  EXPECT_LT((held.motor_angles() - angles).cwiseAbs().maxCoeff(), 1e-8);
  EXPECT_LT((held.cable_tensions() - hold).cwiseAbs().maxCoeff(), 1e-3);
  EXPECT_EQ(held.applied_torques(), zero);  // what the drives apply, not the brakes

  // Closing with nothing held: each brake winds up until it carries its cable's torque.
  plant::DrivesPlant closing{machine, noise_free(), calibration};
  ASSERT_EQ(closing.reset(pose, hold), plant::PlantStatus::kOk);
  for (int i = 0; i < kCables; ++i) ASSERT_EQ(closing.engage_brake(i), plant::PlantStatus::kOk);
  EXPECT_LT(closing.brake_torques().cwiseAbs().maxCoeff(), 1e-9);
  for (int k = 0; k < 60; ++k) ASSERT_EQ(closing.step(zero, kT), plant::PlantStatus::kOk);
  const double k_b = closing.options().brake_stiffness;
  const Input tension = closing.cable_tensions();
  double wind_up_error = 0.0;
  for (int i = 0; i < kCables; ++i) {
    // β = s k_b (θ − θ_lock) = r T / G at rest
    const double wind_up = closing.motor_angles()(i) - closing.brake(i).lock_angle;
    wind_up_error = std::max(
        wind_up_error, std::abs(calibration.winding_sign(i) * wind_up - rho * tension(i) / k_b));
  }
  const double sag = pose(2) - closing.platform_state()(2);
  std::printf(
      "[ figures  ] brakes closing under 5 kN with no torque held: the platform settles "
      "%.3f mm lower (k_b %.0f N m/rad), |v| %.2e m/s after 3 s\n",
      1e3 * sag, k_b, closing.platform_state().segment<3>(idx::kVelocity).norm());
  EXPECT_LT(wind_up_error, 1e-6);
  EXPECT_GT(sag, 1e-5);
  EXPECT_LT(sag, 2e-3);
  EXPECT_LT(closing.platform_state().segment<3>(idx::kVelocity).norm(), 1e-4);
  EXPECT_LT((closing.brake_torques() - rho * tension).cwiseAbs().maxCoeff(), 1e-3);

  // Released, the drum is free again: with no motor torque the cables pull it out.
  for (int i = 0; i < kCables; ++i) ASSERT_EQ(closing.release_brake(i), plant::PlantStatus::kOk);
  EXPECT_EQ(closing.brake_torques(), zero);
  const double z_released = closing.platform_state()(2);
  ASSERT_EQ(closing.step(zero, 0.1), plant::PlantStatus::kOk);
  EXPECT_LT(closing.platform_state()(2), z_released - 0.01);

  // Bad arguments change nothing.
  EXPECT_EQ(closing.engage_brake(-1), plant::PlantStatus::kInvalidArgument);
  EXPECT_EQ(closing.engage_brake(kCables), plant::PlantStatus::kInvalidArgument);
  EXPECT_EQ(closing.engage_brake(0, std::nan("")), plant::PlantStatus::kInvalidArgument);
  EXPECT_EQ(closing.release_brake(kCables), plant::PlantStatus::kInvalidArgument);
  for (int i = 0; i < kCables; ++i) EXPECT_FALSE(closing.brake(i).engaged);
  // A reset releases every brake.
  ASSERT_EQ(held.reset(pose, hold), plant::PlantStatus::kOk);
  for (int i = 0; i < kCables; ++i) EXPECT_FALSE(held.brake(i).engaged);
}

TEST_F(DrivesPlantTest, FeedforwardReproducesCommandedForcesAtSteadyState) {
  // Start holding one static distribution and command another one at the same pose (both hold
  // the platform): the winches reel in until the tensions match the commanded forces.
  const Input start = distribution(model, pose, static_wrench(model, pose), 4000.0);
  const Input target = distribution(model, pose, static_wrench(model, pose), 6000.0);
  ASSERT_GT((target - start).cwiseAbs().maxCoeff(), 500.0);
  plant::DrivesPlant plant{machine, noise_free(), calibration};
  ASSERT_EQ(plant.reset(pose, start), plant::PlantStatus::kOk);
  const Input torque = plant.winch().torque_setpoints(target);
  double max_position = 0.0;
  for (int k = 1; k <= 60; ++k) {  // 3 s
    ASSERT_EQ(plant.step(torque, kT), plant::PlantStatus::kOk);
    max_position =
        std::max(max_position, (plant.platform_state().head<3>() - pose.head<3>()).norm());
    if (k % 20 == 0)
      std::printf("[ figures  ] t = %.0f s: max |F_meas - F_cmd| %.3f N\n", plant.time(),
                  (plant.measurements().cable_force - target).cwiseAbs().maxCoeff());
  }
  // What remains is the winch friction while the platform creeps to rest: at rate θ̇_in the
  // motor balance gives F = G/r (τ − b θ̇_in − c tanh(θ̇_in/ε)) (inertia negligible by now).
  const WinchParameters& p = machine.winch;
  const plant::DrivesPlantOptions options;
  Input explained;
  for (int i = 0; i < kCables; ++i) {
    const double rate_in = -calibration.winding_sign(i) * plant.motor_rates()(i);
    const double friction =
        p.viscous_friction * rate_in +
        p.coulomb_friction * std::tanh(rate_in / options.friction_velocity_scale);
    explained(i) = target(i) - friction * p.gear_ratio / p.drum_radius;
  }
  const double force_error = (plant.measurements().cable_force - target).cwiseAbs().maxCoeff();
  const double residual = (plant.measurements().cable_force - explained).cwiseAbs().maxCoeff();
  const double attitude = 2.0 * std::asin(plant.platform_state().segment<3>(4).norm());
  std::printf(
      "[ figures  ] feed-forward after 3 s: max |F_meas - F_cmd| %.3f N (%.4f %%), after friction "
      "%.2e N; max position excursion %.3e m, attitude %.3e rad, max motor rate %.2e rad/s\n",
      force_error, 100.0 * force_error / target.minCoeff(), residual, max_position, attitude,
      plant.motor_rates().cwiseAbs().maxCoeff());
  EXPECT_LT(force_error, 5.0);  // ≤ 0.2 % of the smallest commanded force
  EXPECT_LT(residual, 0.05);
  EXPECT_LT(max_position, 1e-3);
  EXPECT_LT(attitude, 1e-3);
}

TEST_F(DrivesPlantTest, IntegratesFasterThanRealTime) {
  plant::DrivesPlant plant{machine, plant::PlantSettings{}, calibration};
  ASSERT_EQ(plant.reset(pose, hold), plant::PlantStatus::kOk);
  const double duration = 4.0;
  const int steps = static_cast<int>(std::lround(duration / kT));
  double max_excursion = 0.0;
  const double cpu_begin = thread_cpu_seconds();
  const auto begin = std::chrono::steady_clock::now();
  for (int k = 0; k < steps; ++k) {
    // Heave and roll commands of 0.5 Hz, sent through the winch feed-forward.
    const double t = k * kT;
    const State x = plant.platform_state();
    Vector6 wrench = static_wrench(model, x);
    wrench(2) += 0.2 * model.mass * 9.81 * std::sin(std::numbers::pi * t);
    wrench(3) += 500.0 * std::sin(std::numbers::pi * t);
    const Input forces = distribution(model, x, wrench, 5000.0);
    // Cable speeds l̇ = −Wᵀ [v; ω] for the friction feed-forward.
    const Input speeds = -structure_matrix(model, x).transpose() * x.tail<6>();
    ASSERT_EQ(plant.step(plant.winch().torque_setpoints(forces, speeds), kT),
              plant::PlantStatus::kOk);
    max_excursion =
        std::max(max_excursion, (plant.platform_state().head<3>() - pose.head<3>()).norm());
  }
  const double wall =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - begin).count();
  const double cpu = thread_cpu_seconds() - cpu_begin;
  const double factor = duration / wall;
  const plant::IntegratorStatistics s = plant.statistics();
  std::printf(
      "[ figures  ] drives plant: %.1f s simulated in %.3f s wall (%.3f s CPU): %.1fx real time "
      "(%ld CVODES steps, %ld rhs, %ld Jacobians), max excursion %.3f m\n",
      duration, wall, cpu, factor, s.steps, s.rhs_evaluations, s.jacobian_evaluations,
      max_excursion);
  EXPECT_GT(factor, 1.0);
  EXPECT_GT(max_excursion, 0.05);  // it moved
}

TEST_F(DrivesPlantTest, TorqueLimitAndQuantization) {
  plant::DrivesPlant plant{machine, plant::PlantSettings{}, calibration};
  ASSERT_EQ(plant.reset(pose, hold), plant::PlantStatus::kOk);
  Input torque = plant.winch().torque_setpoints(hold) + Input::Constant(0.0123);
  torque(0) = 1e4;
  torque(1) = -1e4;
  ASSERT_EQ(plant.step(torque, 0.001), plant::PlantStatus::kOk);
  const WinchParameters& p = machine.winch;
  EXPECT_DOUBLE_EQ(plant.applied_torques()(0), p.max_torque);
  EXPECT_DOUBLE_EQ(plant.applied_torques()(1), -p.max_torque);
  // Torque actual: whole ‰ of rated torque, in N m.
  const Input permille = plant.measurements().motor_torque * (1e3 / p.rated_torque);
  for (int i = 0; i < kCables; ++i) EXPECT_NEAR(permille(i), std::round(permille(i)), 1e-9);
  EXPECT_NEAR(permille(0), 1e3 * p.max_torque / p.rated_torque, 1e-9);
  EXPECT_EQ(plant.measurements().motor_torque, plant.applied_torques());
  for (int i = 2; i < kCables; ++i)
    EXPECT_LE(std::abs(plant.applied_torques()(i) - torque(i)), 0.5e-3 * p.rated_torque + 1e-12);
  Input nan_torque = torque;
  nan_torque(4) = std::nan("");
  EXPECT_EQ(plant.step(nan_torque, kT), plant::PlantStatus::kInvalidArgument);
}

TEST_F(DrivesPlantTest, SensorNoiseAndBiasAreSeededAndBounded) {
  plant::PlantSettings settings;
  settings.force_noise_std = 5.0;
  settings.force_bias_max = 20.0;
  plant::DrivesPlant a{machine, settings, calibration};
  plant::DrivesPlant b{machine, settings, calibration};
  settings.seed = 2;
  plant::DrivesPlant c{machine, settings, calibration};
  EXPECT_EQ(a.load_cell_bias(), b.load_cell_bias());
  EXPECT_NE(a.load_cell_bias(), c.load_cell_bias());
  EXPECT_LE(a.load_cell_bias().cwiseAbs().maxCoeff(), 20.0);
  ASSERT_EQ(a.reset(pose, hold), plant::PlantStatus::kOk);
  ASSERT_EQ(b.reset(pose, hold), plant::PlantStatus::kOk);
  EXPECT_EQ(a.measurements().cable_force, b.measurements().cable_force);
  // Sample mean and deviation of the load-cell error, per sensor.
  const int n = 4000;
  Input sum = Input::Zero();
  Input sum_sq = Input::Zero();
  for (int k = 0; k < n; ++k) {
    a.refresh_measurements();
    const Input e = a.measurements().cable_force - hold - a.load_cell_bias();
    sum += e;
    sum_sq += e.cwiseProduct(e);
  }
  const Input mean = sum / n;
  const Input sd = (sum_sq / n - mean.cwiseProduct(mean)).cwiseSqrt();
  EXPECT_LT(mean.cwiseAbs().maxCoeff(), 4.0 * 5.0 / std::sqrt(n));
  EXPECT_LT((sd - Input::Constant(5.0)).cwiseAbs().maxCoeff(), 0.5);
}

TEST_F(DrivesPlantTest, FaultHooksAlterOnlyTheChosenSensor) {
  plant::DrivesPlant plant{machine, noise_free(), calibration};
  ASSERT_EQ(plant.reset(pose, hold), plant::PlantStatus::kOk);
  const WinchMeasurements clean = plant.measurements();
  const double count = plant.winch().angle_per_count();
  ASSERT_EQ(plant.set_stuck(plant::DriveSensor::kCableForce, 2, 1234.5), plant::PlantStatus::kOk);
  ASSERT_EQ(plant.add_bias(plant::DriveSensor::kVelocity, 5, 77.0 * count),
            plant::PlantStatus::kOk);
  ASSERT_EQ(plant.jump_encoder(7, 4096.0), plant::PlantStatus::kOk);
  ASSERT_EQ(plant.add_bias(plant::DriveSensor::kTorque, 1, -0.45), plant::PlantStatus::kOk);
  EXPECT_EQ(plant.set_stuck(plant::DriveSensor::kPosition, 8, 0.0),
            plant::PlantStatus::kInvalidArgument);
  EXPECT_EQ(plant.add_bias(plant::DriveSensor::kPosition, -1, 1.0),
            plant::PlantStatus::kInvalidArgument);
  plant.refresh_measurements();
  const WinchMeasurements& m = plant.measurements();
  EXPECT_EQ(m.cable_force(2), 1234.5);
  EXPECT_NEAR((m.motor_velocity(5) - clean.motor_velocity(5)) / count, 77.0, 1e-6);
  EXPECT_NEAR((m.motor_angle(7) - clean.motor_angle(7)) / count, 4096.0, 1e-6);
  EXPECT_DOUBLE_EQ(m.motor_torque(1), clean.motor_torque(1) - 0.45);
  for (int i = 0; i < kCables; ++i) {
    if (i != 2) {
      EXPECT_EQ(m.cable_force(i), clean.cable_force(i));
    }
    if (i != 7) {
      EXPECT_EQ(m.motor_angle(i), clean.motor_angle(i));
    }
  }
  // A stuck sensor stays stuck while the plant moves; clearing restores the true readings.
  ASSERT_EQ(plant.step(plant.winch().torque_setpoints(hold * 1.05), kT), plant::PlantStatus::kOk);
  EXPECT_EQ(plant.measurements().cable_force(2), 1234.5);
  EXPECT_NE(plant.measurements().cable_force(3), clean.cable_force(3));
  plant.clear_faults();
  plant.refresh_measurements();
  EXPECT_NEAR(plant.measurements().cable_force(2), plant.cable_tensions()(2), 1e-9);
}

TEST_F(DrivesPlantTest, RejectsInvalidSetUp) {
  WinchCalibration bad = calibration;
  bad.winding_sign(0) = 0.0;
  EXPECT_THROW((plant::DrivesPlant{machine, plant::PlantSettings{}, bad}), std::invalid_argument);
  EXPECT_THROW((plant::DrivesPlant{machine, plant::PlantSettings{}, calibration,
                                   plant::DrivesPlantOptions{0.0}}),
               std::invalid_argument);
  for (const plant::DrivesPlantOptions bad_brake :
       {plant::DrivesPlantOptions{.brake_stiffness = 0.0},
        plant::DrivesPlantOptions{.brake_damping = -1.0},
        plant::DrivesPlantOptions{.brake_stiffness = std::nan("")}})
    EXPECT_THROW((plant::DrivesPlant{machine, plant::PlantSettings{}, calibration, bad_brake}),
                 std::invalid_argument);
  plant::DrivesPlant plant{machine, plant::PlantSettings{}, calibration};
  Input slack = hold;
  slack(3) = 0.0;
  EXPECT_EQ(plant.reset(pose, slack), plant::PlantStatus::kInvalidArgument);
  State not_finite = pose;
  not_finite(idx::kQuaternion + 1) = std::nan("");
  EXPECT_EQ(plant.reset(not_finite, hold), plant::PlantStatus::kInvalidArgument);
  EXPECT_EQ(plant.platform_state(), pose);
}

#if CABLECUE_COUNT_ALLOCATIONS
TEST_F(DrivesPlantTest, StepsAndResetsDoNotAllocate) {
  plant::RigidBodyPlant rigid{machine, plant::PlantSettings{}};
  plant::DrivesPlant drives{machine, plant::PlantSettings{}, calibration};
  const Input torque = drives.winch().torque_setpoints(hold);
  const long before = g_allocations.load();
  bool ok = rigid.reset(pose) == plant::PlantStatus::kOk &&
            drives.reset(pose, hold) == plant::PlantStatus::kOk;
  for (int k = 0; k < 10; ++k) {
    const Input delta = Input::Constant(20.0 * k);
    ok = ok && rigid.step(hold + delta, kT) == plant::PlantStatus::kOk;
    // Brakes closing and opening (their torques are in the right-hand side).
    ok = ok && (k % 2 == 0 ? drives.engage_brake(k % kCables, 1.0)
                           : drives.release_brake((k - 1) % kCables)) == plant::PlantStatus::kOk;
    ok = ok && drives.step(torque + 0.01 * delta, kT) == plant::PlantStatus::kOk;
  }
  const long allocations = g_allocations.load() - before;
  ASSERT_TRUE(ok);
  EXPECT_EQ(allocations, 0);
  // The counter works: a std::vector allocates.
  const long probe = g_allocations.load();
  std::vector<double> v(100);
  v[1] = 1.0;
  EXPECT_GT(g_allocations.load(), probe);
}
#endif

}  // namespace
}  // namespace cablecue
