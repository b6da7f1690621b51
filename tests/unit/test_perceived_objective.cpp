// The perceived objective of the RTI controller (docs/controller.md, "Perceived objective"): the
// QP's augmented dynamics against finite differences, the vestibular states against the models,
// the physical objective as its limit, one sample's states not advanced twice by iterate(), and
// no allocation after set-up.
#include <gtest/gtest.h>

#include <cmath>

#include "../support/allocation_counter.hpp"
#include "cablecue/control/rti_controller.hpp"
#include "cablecue/model/rk4.hpp"
#include "cablecue/plant/rigid_body_plant.hpp"

namespace cablecue {
namespace {

constexpr int kNw = control::kVestibularStates;
using control::VestibularVector;

control::ControllerSettings perceived_settings(int n = 20) {
  control::ControllerSettings s;
  s.horizon = n;
  s.objective = control::Objective::kPerceived;
  return s;
}

Output at_rest() {
  Output y = Output::Zero();
  y(2) = -9.81;
  return y;
}

/// A reference that asks for something on every channel, varying over the horizon.
control::ReferenceHorizon moving_reference(int n, double t0) {
  control::ReferenceHorizon ref(kNy, n + 1);
  for (int k = 0; k <= n; ++k) {
    const double t = t0 + 0.05 * k;
    Output y = at_rest();
    y(0) += 2.0 * std::sin(1.3 * t);
    y(1) += 1.5 * std::sin(0.7 * t + 0.4);
    y(3) = 0.2 * std::sin(1.1 * t);
    y(5) = 0.15 * std::cos(0.9 * t);
    ref.col(k) = y;
  }
  return ref;
}

/// A pose off the neutral one, moving and rotating.
State moving_state() {
  State x = neutral_state();
  x.head<3>() += Vector3(0.2, -0.1, 0.15);
  Eigen::Vector4d q(std::cos(0.05), std::sin(0.05) * 0.6, std::sin(0.05) * 0.8, 0.0);
  x.segment<4>(idx::kQuaternion) = q.normalized();
  x.segment<3>(idx::kVelocity) = Vector3(0.3, -0.2, 0.1);
  x.segment<3>(idx::kAngularVelocity) = Vector3(0.1, 0.05, -0.08);
  return x;
}

TEST(PerceivedObjective, TheQpHasTheVestibularStatesAndTheSecondCompileTimeSize) {
  const control::RtiController mpc(default_machine(), perceived_settings());
  EXPECT_EQ(mpc.qp().dims().nx[0], kNx + kNw);
  EXPECT_EQ(mpc.qp().dims().nx[20], qp::kPerceptionNx);
  const control::RtiController physical(default_machine(), control::ControllerSettings{});
  EXPECT_EQ(physical.qp().dims().nx[0], kNx);
}

// Stage k of the QP linearises z_{k+1} = F(z_k, u_k), z = [x; w]:
//   x⁺ = RK4(x, u),  w⁺ = A_v w + B_v y(x, u).
// Its A, B and b (b = F(z̄, ū) − z̄_{k+1}) are checked against central differences of F.
TEST(PerceivedObjective, AugmentedDynamicsMatchFiniteDifferences) {
  const MachineParameters machine = default_machine();
  const control::ControllerSettings s = perceived_settings();
  control::RtiController mpc(machine, s);
  const State x = moving_state();
  mpc.initialize(x);
  mpc.prepare();  // stage 0 linearised at (x, û, w_rest)
  const control::VestibularModel vm(s.perception.parameters, s.sample_time);
  const control::VestibularSystem& vs = vm.discrete_system();
  const VestibularVector w = mpc.vestibular_state();
  const Input u = mpc.input_reference();  // N
  const RobotModel& model = mpc.model();
  auto f = [&](const State& xs, const VestibularVector& ws, const Input& us) {
    Eigen::Matrix<double, kNx + kNw, 1> z;
    z.head<kNx>() = rk4_step(model, xs, us, s.sample_time);
    z.tail<kNw>() = vs.a * ws + vs.b * output(model, xs, us);
    return z;
  };
  const qp::OcpQpStage& st = mpc.qp().stages[0];
  ASSERT_EQ(st.A.rows(), kNx + kNw);
  ASSERT_EQ(st.A.cols(), kNx + kNw);
  double worst_a = 0.0, worst_b = 0.0;
  const double h = 1e-6;
  for (int j = 0; j < kNx; ++j) {
    State xp = x, xm = x;
    xp(j) += h;
    xm(j) -= h;
    const Eigen::Matrix<double, kNx + kNw, 1> col = (f(xp, w, u) - f(xm, w, u)) / (2 * h);
    worst_a = std::max(worst_a, (st.A.col(j) - col).cwiseAbs().maxCoeff() /
                                    std::max(1.0, col.cwiseAbs().maxCoeff()));
  }
  for (int j = 0; j < kNw; ++j) {
    VestibularVector wp = w, wm = w;
    wp(j) += h;
    wm(j) -= h;
    const Eigen::Matrix<double, kNx + kNw, 1> col = (f(x, wp, u) - f(x, wm, u)) / (2 * h);
    worst_a = std::max(worst_a, (st.A.col(kNx + j) - col).cwiseAbs().maxCoeff());
  }
  for (int j = 0; j < kNu; ++j) {  // the QP's inputs are in kN
    const double hu = 1e-3;
    Input up = u, um = u;
    up(j) += hu;
    um(j) -= hu;
    const Eigen::Matrix<double, kNx + kNw, 1> col = (f(x, w, up) - f(x, w, um)) / (2 * hu) * 1000.0;
    worst_b = std::max(worst_b, (st.B.col(j) - col).cwiseAbs().maxCoeff() /
                                    std::max(1.0, col.cwiseAbs().maxCoeff()));
  }
  EXPECT_LT(worst_a, 1e-6);
  EXPECT_LT(worst_b, 1e-6);
  // The trajectory's w is rolled forward through the models: no defect in the w rows.
  for (int k = 0; k < mpc.horizon(); ++k)
    EXPECT_EQ(mpc.qp().stages[static_cast<std::size_t>(k)].b.tail<kNw>().cwiseAbs().maxCoeff(), 0.0)
        << "stage " << k;
}

// The rider's state is the models run over y(x0, u0) of each feedback, the reference's over ŷ_0:
// the same as VestibularModel::step on the same signals, in either objective.
TEST(PerceivedObjective, VestibularStatesAreTheModelsOverTheAppliedOutputAndTheReference) {
  for (const control::Objective objective :
       {control::Objective::kPerceived, control::Objective::kPhysical}) {
    const MachineParameters machine = default_machine();
    control::ControllerSettings s = perceived_settings();
    s.objective = objective;
    control::RtiController mpc(machine, s);
    plant::RigidBodyPlant plant(machine, plant::PlantSettings{});
    ASSERT_EQ(plant.reset(neutral_state()), plant::PlantStatus::kOk);
    mpc.initialize(neutral_state());
    const control::VestibularModel vm(s.perception.parameters, s.sample_time);
    control::VestibularState rider = vm.rest_state(rest_output(mpc.model()));
    control::VestibularState seen = rider;
    mpc.prepare();
    double worst = 0.0;
    for (int k = 0; k < 60; ++k) {
      const control::ReferenceHorizon ref = moving_reference(mpc.horizon(), 0.05 * k);
      ASSERT_TRUE(mpc.set_reference(ref));
      const State x = plant.state();
      const control::FeedbackResult fb = mpc.feedback(x);
      ASSERT_FALSE(fb.used_fallback) << k;
      const Output p_rider = vm.step(rider, output(mpc.model(), x, fb.u0));
      const Output p_seen = vm.step(seen, ref.col(0));
      worst = std::max({worst, (mpc.perceived_output() - p_rider).cwiseAbs().maxCoeff(),
                        (mpc.perceived_reference() - p_seen).cwiseAbs().maxCoeff(),
                        (mpc.vestibular_state() - control::flatten(rider)).cwiseAbs().maxCoeff()});
      ASSERT_EQ(plant.step(fb.u0, s.sample_time), plant::PlantStatus::kOk);
      mpc.prepare();
    }
    EXPECT_LT(worst, 1e-9);
  }
}

// With W_p = 0 and the physical term at full weight, the perceived objective is the physical
// one (up to the vestibular states' regularisation, which no longer couples to anything).
TEST(PerceivedObjective, WithoutPerceivedWeightItIsThePhysicalObjective) {
  const MachineParameters machine = default_machine();
  control::ControllerSettings sp = perceived_settings();
  sp.perception.weight.setZero();
  sp.perception.physical_weight = 1.0;
  control::ControllerSettings sy = sp;
  sy.objective = control::Objective::kPhysical;
  control::RtiController perceived(machine, sp), physical(machine, sy);
  plant::RigidBodyPlant plant(machine, plant::PlantSettings{});
  ASSERT_EQ(plant.reset(neutral_state()), plant::PlantStatus::kOk);
  perceived.prepare();
  physical.prepare();
  double worst = 0.0, largest = 0.0;
  for (int k = 0; k < 80; ++k) {
    const control::ReferenceHorizon ref = moving_reference(sp.horizon, 0.05 * k);
    perceived.set_reference(ref);
    physical.set_reference(ref);
    const control::FeedbackResult a = perceived.feedback(plant.state());
    const control::FeedbackResult b = physical.feedback(plant.state());
    worst = std::max(worst, (a.u0 - b.u0).cwiseAbs().maxCoeff());
    largest = std::max(largest, (b.u0 - physical.input_reference()).cwiseAbs().maxCoeff());
    ASSERT_EQ(plant.step(b.u0, sp.sample_time), plant::PlantStatus::kOk);
    perceived.prepare();
    physical.prepare();
  }
  EXPECT_GT(largest, 100.0);  // the reference moves the platform: the forces differ from û
  EXPECT_LT(worst, 1e-3) << "N, of forces that move by " << largest << " N";
}

// The same objective weights the perceived error it tracks: with W_p > 0 the forces differ.
TEST(PerceivedObjective, PerceivedWeightChangesTheForces) {
  const MachineParameters machine = default_machine();
  control::ControllerSettings sp = perceived_settings();
  control::ControllerSettings sy = sp;
  sy.objective = control::Objective::kPhysical;
  control::RtiController perceived(machine, sp), physical(machine, sy);
  perceived.prepare();
  physical.prepare();
  const control::ReferenceHorizon ref = moving_reference(sp.horizon, 1.0);
  perceived.set_reference(ref);
  physical.set_reference(ref);
  const State x = neutral_state();
  const Input a = perceived.feedback(x).u0, b = physical.feedback(x).u0;
  EXPECT_GT((a - b).cwiseAbs().maxCoeff(), 1.0);
}

TEST(PerceivedObjective, IterateDoesNotAdvanceTheVestibularStatesTwice) {
  const MachineParameters machine = default_machine();
  control::RtiController once(machine, perceived_settings()), twice(machine, perceived_settings());
  once.prepare();
  twice.prepare();
  const control::ReferenceHorizon ref = moving_reference(once.horizon(), 0.0);
  once.set_reference(ref);
  twice.set_reference(ref);
  const State x = moving_state();
  const control::FeedbackResult a = once.feedback(x);
  twice.feedback(x);
  const control::FeedbackResult b = twice.iterate(x);
  // iterate() re-solves the same sample: the states advance from the same start, once, by the
  // output of its own (slightly different) forces.
  const control::VestibularModel vm(perceived_settings().perception.parameters, 0.05);
  const VestibularVector start = control::flatten(vm.rest_state(rest_output(once.model())));
  const control::VestibularSystem& vs = vm.discrete_system();
  const VestibularVector expected = vs.a * start + vs.b * output(twice.model(), x, b.u0);
  EXPECT_LT((twice.vestibular_state() - expected).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT((once.vestibular_state() - (vs.a * start + vs.b * output(once.model(), x, a.u0)))
                .cwiseAbs()
                .maxCoeff(),
            1e-12);
  EXPECT_LT((twice.reference_vestibular_state() - once.reference_vestibular_state())
                .cwiseAbs()
                .maxCoeff(),
            1e-15);
}

TEST(PerceivedObjective, NoAllocationAfterSetUp) {
  const MachineParameters machine = default_machine();
  control::RtiController mpc(machine, perceived_settings(40));
  EXPECT_TRUE(mpc.qp_solver().uses_fixed_size_kernels());
  State x = neutral_state();
  control::CostWeights w = mpc.weights();
  mpc.prepare();
  control::ReferenceHorizon ref = moving_reference(40, 0.0);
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
  State bad = x;
  bad(0) = std::nan("");
  mpc.feedback(bad);  // the fallback advances the vestibular states too
  EXPECT_EQ(counter.count(), 0u);
}

}  // namespace
}  // namespace cablecue
