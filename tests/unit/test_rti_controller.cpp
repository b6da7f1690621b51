// RTI controller: holding still, the û drift of the paper's problem, live weight changes,
// oracle vs constant, fallback on QP failure, no allocation after set-up.
#include <gtest/gtest.h>

#include <cmath>

#include "../support/allocation_counter.hpp"
#include "cablecue/control/rti_controller.hpp"
#include "cablecue/model/rk4.hpp"
#include "cablecue/plant/rigid_body_plant.hpp"

namespace cablecue {
namespace {

control::ControllerSettings short_horizon(int n = 20) {
  control::ControllerSettings s;
  s.horizon = n;
  return s;
}

Output at_rest() {
  Output y = Output::Zero();
  y(2) = -9.81;
  return y;
}

/// Closed loop on the rigid-body plant with a constant reference; returns the final state.
State hold(control::RtiController& mpc, plant::RigidBodyPlant& plant, const Output& y_ref,
           int steps, int* failures = nullptr) {
  control::ReferenceHorizon ref(kNy, mpc.horizon() + 1);
  ref.colwise() = y_ref;
  mpc.set_reference(ref);
  mpc.prepare();
  for (int k = 0; k < steps; ++k) {
    const control::FeedbackResult fb = mpc.feedback(plant.state());
    if (failures && fb.used_fallback) ++*failures;
    EXPECT_EQ(plant.step(fb.u0, mpc.sample_time()), plant::PlantStatus::kOk);
    mpc.set_reference(ref);
    mpc.prepare();
  }
  return plant.state();
}

TEST(RtiController, StillReferenceHoldsNeutralPose) {
  const MachineParameters machine = default_machine();
  control::RtiController mpc(machine, short_horizon());
  plant::RigidBodyPlant plant(machine, plant::PlantSettings{});
  const State x0 = neutral_state();
  ASSERT_EQ(plant.reset(x0), plant::PlantStatus::kOk);
  int failures = 0;
  const State x = hold(mpc, plant, at_rest(), 1200, &failures);  // 60 s
  EXPECT_EQ(failures, 0);
  const double drift = (x.head<3>() - x0.head<3>()).norm();
  EXPECT_LT(drift, 1e-3) << "drift over 60 s: " << drift << " m";
}

TEST(RtiController, NewNeutralPositionIsReachedAndBadOnesRejected) {
  const MachineParameters machine = default_machine();
  control::RtiController mpc(machine, short_horizon());
  plant::RigidBodyPlant plant(machine, plant::PlantSettings{});
  ASSERT_EQ(plant.reset(neutral_state()), plant::PlantStatus::kOk);
  const Vector3 target = neutral_state().head<3>() + Vector3(0.1, -0.05, 0.08);
  ASSERT_TRUE(mpc.set_neutral_position(target));
  EXPECT_TRUE(mpc.state_reference().head<3>().isApprox(target));
  // The cueing weights pull back to neutral weakly (a washout over minutes); a positioning move
  // (the daemon's park) weighs the pose and the velocities more.
  control::CostWeights positioning = mpc.weights();
  positioning.state.head<7>().setConstant(10.0);
  positioning.state.tail<6>().setConstant(1.0);
  positioning.terminal_state = positioning.state;
  ASSERT_TRUE(mpc.set_weights(positioning));
  const State x = hold(mpc, plant, at_rest(), 200);  // 10 s
  EXPECT_LT((x.head<3>() - target).norm(), 2e-3) << x.head<3>().transpose();
  EXPECT_LT(x.segment<3>(idx::kVelocity).norm(), 1e-3);
  // Outside the box, or not finite: rejected, nothing changed.
  const Input u_ref = mpc.input_reference();
  EXPECT_FALSE(mpc.set_neutral_position(Vector3(0.0, 0.0, 100.0)));
  EXPECT_FALSE(mpc.set_neutral_position(Vector3(std::nan(""), 0.0, 1.0)));
  EXPECT_TRUE(mpc.state_reference().head<3>().isApprox(target));
  EXPECT_TRUE(mpc.input_reference().isApprox(u_ref));
}

TEST(RtiController, PaperUniformInputReferenceDrifts) {
  // The paper's û = 5 kN is not a static equilibrium (docs/controller.md): the cost optimum is off
  // the neutral pose. This documents by how much the platform drifts in 60 s.
  const MachineParameters machine = default_machine();
  control::ControllerSettings s = short_horizon();
  s.input_reference = control::InputReferenceMode::kUniform;
  control::RtiController mpc(machine, s);
  plant::RigidBodyPlant plant(machine, plant::PlantSettings{});
  ASSERT_EQ(plant.reset(neutral_state()), plant::PlantStatus::kOk);
  const State x = hold(mpc, plant, at_rest(), 1200);
  const double drift = (x.head<3>() - neutral_state().head<3>()).norm();
  std::printf("paper u_hat = 5 kN: drift after 60 s = %.3f m\n", drift);
  EXPECT_GT(drift, 0.05);  // clearly off the neutral pose, unlike the default
}

TEST(RtiController, WeightChangeTakesEffectAtNextFeedback) {
  const MachineParameters machine = default_machine();
  control::RtiController a(machine, short_horizon());
  control::RtiController b(machine, short_horizon());
  Output y = at_rest();
  y(0) = 2.0;  // ask for a surge cue
  control::ReferenceHorizon ref(kNy, a.horizon() + 1);
  ref.colwise() = y;
  for (control::RtiController* c : {&a, &b}) {
    c->set_reference(ref);
    c->prepare();
  }
  control::CostWeights w = b.weights();
  w.output.head<3>() *= 0.0;  // after prepare(): no specific-force tracking any more
  ASSERT_TRUE(b.set_weights(w));
  const State x0 = neutral_state();
  const control::FeedbackResult fa = a.feedback(x0);
  const control::FeedbackResult fb = b.feedback(x0);
  ASSERT_FALSE(fa.used_fallback);
  ASSERT_FALSE(fb.used_fallback);
  const RobotModel& m = a.model();
  const double fx_a = output(m, x0, fa.u0)(0);
  const double fx_b = output(m, x0, fb.u0)(0);
  EXPECT_GT(fx_a, 0.5);             // tracking the surge cue
  EXPECT_LT(std::abs(fx_b), 0.05);  // weight set to zero: no cue
  control::CostWeights bad = w;
  bad.input(0) = std::nan("");
  EXPECT_FALSE(b.set_weights(bad));
}

/// Mean squared total error e_y over a step maneuver for a strategy.
double step_error(const std::string& strategy) {
  const MachineParameters machine = default_machine();
  control::ControllerSettings s = short_horizon(30);
  control::RtiController mpc(machine, s);
  plant::RigidBodyPlant plant(machine, plant::PlantSettings{});
  EXPECT_EQ(plant.reset(neutral_state()), plant::PlantStatus::kOk);
  auto predictor = control::make_predictor(strategy);
  const int steps = 80;
  const int total = steps + s.horizon + 1;
  control::ReferenceHorizon signal(kNy, total);
  for (int k = 0; k < total; ++k) {
    signal.col(k) = at_rest();
    if (k >= 30 && k < 50) signal(0, k) = 3.0;  // 1 s surge step
  }
  control::ReferenceHorizon horizon(kNy, s.horizon + 1);
  double sum = 0.0;
  for (int k = 0; k < steps; ++k) {
    const double* now = signal.data() + kNy * k;
    const control::ReferenceKnowledge known(now, 1, now, s.horizon + 1);
    predictor->predict(known, horizon);
    mpc.set_reference(horizon);
    if (k == 0) mpc.prepare();
    const control::FeedbackResult fb = mpc.feedback(plant.state());
    const Output e = output(mpc.model(), plant.state(), fb.u0) - signal.col(k);
    sum += e.cwiseAbs2().dot(s.weights.output);
    EXPECT_EQ(plant.step(fb.u0, s.sample_time), plant::PlantStatus::kOk);
    mpc.prepare();
  }
  return sum / steps;
}

TEST(RtiController, OracleBeatsConstantOnAStep) {
  const double constant = step_error("constant");
  const double oracle = step_error("oracle");
  EXPECT_LT(oracle, 0.9 * constant) << "constant " << constant << " oracle " << oracle;
}

TEST(RtiController, IteratingAtOneSampleConvergesToTheNmpcSolution) {
  const MachineParameters machine = default_machine();
  control::RtiController mpc(machine, short_horizon());
  control::ReferenceHorizon ref(kNy, mpc.horizon() + 1);
  ref.colwise() = at_rest();
  ref.row(1).setConstant(3.0);  // a lateral cue the platform must tilt and move for
  ref.row(3).setConstant(0.2);
  mpc.set_reference(ref);
  mpc.prepare();
  const State x = neutral_state();
  Input u_prev = mpc.feedback(x).u0;
  double first = 0.0, last = 0.0;
  for (int it = 2; it <= 8; ++it) {
    const control::FeedbackResult fb = mpc.iterate(x);
    ASSERT_EQ(fb.qp_status, qp::QpStatus::kSolved) << "iteration " << it;
    last = (fb.u0 - u_prev).norm();
    if (it == 2) first = last;
    u_prev = fb.u0;
  }
  // Gauss–Newton steps shrink; the first re-linearisation still moves u0.
  EXPECT_GT(first, 1.0) << "N";
  EXPECT_LT(last, 1e-4 * first) << "first step " << first << " N, last " << last << " N";
  // The predicted trajectory is the solution: its dynamics defects are gone.
  mpc.iterate(x);
  double defect = 0.0;
  for (int k = 0; k < mpc.horizon(); ++k)
    defect = std::max(defect, mpc.qp().stages[static_cast<std::size_t>(k)].b.cwiseAbs().maxCoeff());
  EXPECT_LT(defect, 1e-6);
}

TEST(RtiController, NonFiniteStateFallsBackToShiftedSolution) {
  const MachineParameters machine = default_machine();
  control::RtiController mpc(machine, short_horizon());
  mpc.prepare();
  State x = neutral_state();
  x(0) = std::nan("");
  const control::FeedbackResult fb = mpc.feedback(x);
  EXPECT_TRUE(fb.used_fallback);
  EXPECT_TRUE(fb.u0.allFinite());
  EXPECT_LT((fb.u0 - mpc.input_reference()).norm(), 1e-9);
}

TEST(RtiController, InfeasibleQpFallsBackWithFiniteBoundedInput) {
  // Start far outside the position box: the QP cannot meet the bounds at k = 1.
  const MachineParameters machine = default_machine();
  control::RtiController mpc(machine, short_horizon());
  mpc.prepare();
  State x = neutral_state();
  x(0) = 3.5;
  x(7) = 4.9;  // and moving outward fast
  const control::FeedbackResult fb = mpc.feedback(x);
  EXPECT_TRUE(fb.u0.allFinite());
  EXPECT_GE(fb.u0.minCoeff(), 1000.0 - 1e-9);
  EXPECT_LE(fb.u0.maxCoeff(), 9000.0 + 1e-9);
  if (fb.qp_status != qp::QpStatus::kSolved && fb.qp_status != qp::QpStatus::kMaxIterations) {
    EXPECT_TRUE(fb.used_fallback);
  }
}

TEST(RtiController, NoAllocationAfterSetUp) {
  const MachineParameters machine = default_machine();
  control::RtiController mpc(machine, short_horizon(40));
  control::ReferenceHorizon ref(kNy, 41);
  ref.colwise() = at_rest();
  ref.row(0).setConstant(1.5);
  State x = neutral_state();
  control::CostWeights w = mpc.weights();
  mpc.prepare();
  testing::AllocationCounter counter;
  for (int k = 0; k < 5; ++k) {
    mpc.set_reference(ref);
    control::FeedbackResult fb = mpc.feedback(x);
    if (k == 2) fb = mpc.iterate(x);
    x = rk4_step(mpc.model(), x, fb.u0, 0.05);
    w.output(0) *= 1.01;
    mpc.set_weights(w);
    mpc.prepare();
  }
  EXPECT_EQ(counter.count(), 0u);
}

}  // namespace
}  // namespace cablecue
