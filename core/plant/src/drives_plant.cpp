#include "cablecue/plant/drives_plant.hpp"

#include <cvodes/cvodes.h>
#include <cvodes/cvodes_ls.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>

#include <cmath>
#include <stdexcept>

#include "cablecue/model/force_distribution.hpp"
#include "cablecue/model/quaternion.hpp"

namespace cablecue::plant {

namespace {

constexpr long kMaxStepsPerCall = 200000;

void silent_error_handler(int /*code*/, const char* /*module*/, const char* /*function*/,
                          char* /*message*/, void* /*data*/) {}

/// Constant data of the cable and winch equations, motor side.
struct DriveTrain {
  double motor_to_cable = 0.0;  // r / G
  double inertia = 0.0;         // J_eq
  double viscous = 0.0;
  double coulomb = 0.0;
  double inverse_velocity_scale = 0.0;  // 1 / ε
  double axial_stiffness = 0.0;         // EA
  double damping_ratio = 0.0;
  double mass_share = 0.0;       // m / 8
  double brake_stiffness = 0.0;  // k_b
  double brake_damping = 0.0;    // c_b
  Input sign = Input::Ones();
};

/// Geometric length L_i and rate L̇_i of one cable, with what their derivatives need.
struct CableGeometry {
  Vector3 direction;  // n = l / L
  Vector3 motion;     // m = l̇ = −v − R (ω × b)
  double length;
  double rate;  // L̇ = n · m
};

CableGeometry cable_geometry(const RobotModel& model, const State& x, const Matrix3& rot, int i) {
  const Vector3 b = model.anchors.col(i);
  const Vector3 l = model.outlets.col(i) - x.segment<3>(idx::kPosition) - rot * b;
  CableGeometry g;
  g.length = l.norm();
  g.direction = l / g.length;
  g.motion = -x.segment<3>(idx::kVelocity) - rot * x.segment<3>(idx::kAngularVelocity).cross(b);
  g.rate = g.direction.dot(g.motion);
  return g;
}

/// Spring-damper force of one cable before the no-push clamp, and its partial derivatives.
struct CableForce {
  double force;          // k (L − λ) + c (L̇ − λ̇)
  double d_length;       // ∂/∂L = k
  double d_rate;         // ∂/∂L̇ = c
  double d_unstretched;  // ∂/∂λ
};

CableForce cable_force(const DriveTrain& d, double length, double rate, double unstretched,
                       double unstretched_rate) {
  const double k = d.axial_stiffness / unstretched;
  const double sqrt_km = std::sqrt(k * d.mass_share);
  const double c = 2.0 * d.damping_ratio * sqrt_km;
  const double stretch = length - unstretched;
  const double stretch_rate = rate - unstretched_rate;
  // k' = −k / λ,  c' = ζ √(m / k) k'
  const double dk = -k / unstretched;
  const double dc = (sqrt_km > 0.0) ? d.damping_ratio * d.mass_share / sqrt_km * dk : 0.0;
  return {k * stretch + c * stretch_rate, k, c, dk * stretch - k + dc * stretch_rate};
}

}  // namespace

// CVODES integrates w = [x, θ − θ*, θ̇]: angles relative to their value at reset keep the
// unstretched lengths (mm of stretch on metres of cable) accurate at a relative tolerance.
struct DrivesPlant::Solver {
  SUNContext context = nullptr;
  N_Vector y = nullptr;
  SUNMatrix jacobian = nullptr;
  SUNLinearSolver linear_solver = nullptr;
  void* cvode = nullptr;
  const RobotModel* model = nullptr;
  DriveTrain train;
  Input angle_at_reset = Input::Zero();        // θ*
  Input unstretched_at_reset = Input::Ones();  // λ*
  Input torque = Input::Zero();                // applied, N m
  Input braked = Input::Zero();                // 1 where the brake is engaged, else 0
  Input lock_relative = Input::Zero();         // θ_lock − θ*
  IntegratorStatistics totals;

  Solver() = default;
  Solver(const Solver&) = delete;
  Solver& operator=(const Solver&) = delete;
  ~Solver() {
    CVodeFree(&cvode);
    if (linear_solver != nullptr) SUNLinSolFree(linear_solver);
    if (jacobian != nullptr) SUNMatDestroy(jacobian);
    if (y != nullptr) N_VDestroy(y);
    if (context != nullptr) SUNContext_Free(&context);
  }

  double unstretched(const DrivesState& w, int i) const {
    return unstretched_at_reset(i) +
           train.sign(i) * train.motor_to_cable * w(drives_idx::kMotorAngle + i);
  }
  double unstretched_rate(const DrivesState& w, int i) const {
    return train.sign(i) * train.motor_to_cable * w(drives_idx::kMotorRate + i);
  }

  Input cable_tensions(const DrivesState& w) const {
    const State x = w.head<kNx>();
    const Matrix3 rot = rotation_matrix(x.segment<4>(idx::kQuaternion));
    Input t;
    for (int i = 0; i < kCables; ++i) {
      const CableGeometry g = cable_geometry(*model, x, rot, i);
      const double f =
          cable_force(train, g.length, g.rate, unstretched(w, i), unstretched_rate(w, i)).force;
      t(i) = f > 0.0 ? f : 0.0;
    }
    return t;
  }

  /// Friction torque opposing the wind-in rate, and its derivative.
  void friction(double rate_in, double& torque_out, double& derivative_out) const {
    const double th = std::tanh(rate_in * train.inverse_velocity_scale);
    torque_out = train.viscous * rate_in + train.coulomb * th;
    derivative_out = train.viscous + train.coulomb * train.inverse_velocity_scale * (1.0 - th * th);
  }

  /// Brake torque β (motor-torque sense): s (k_b (θ − θ_lock) + c_b θ̇) while engaged, else 0.
  double brake_torque(const DrivesState& w, int i) const {
    const double spring = w(drives_idx::kMotorAngle + i) - lock_relative(i);
    return braked(i) * train.sign(i) *
           (train.brake_stiffness * spring + train.brake_damping * w(drives_idx::kMotorRate + i));
  }

  void winch_rows(const DrivesState& w, const Input& tau, const Input& t, DrivesState& wdot) const {
    for (int i = 0; i < kCables; ++i) {
      const double rate = w(drives_idx::kMotorRate + i);
      double fr = 0.0;
      double dfr = 0.0;
      friction(-train.sign(i) * rate, fr, dfr);
      const double acc_in =
          (tau(i) + brake_torque(w, i) - train.motor_to_cable * t(i) - fr) / train.inertia;
      wdot(drives_idx::kMotorAngle + i) = rate;
      wdot(drives_idx::kMotorRate + i) = -train.sign(i) * acc_in;
    }
  }

  void derivative(const DrivesState& w, const Input& tau, DrivesState& wdot) const {
    const Input t = cable_tensions(w);
    wdot.head<kNx>() = state_derivative(*model, w.head<kNx>(), t);
    winch_rows(w, tau, t, wdot);
  }

  void derivative_jacobian(const DrivesState& w, const Input& tau, DrivesState& wdot,
                           DrivesJacobian& jac) const {
    const State x = w.head<kNx>();
    const Vector4 q = x.segment<4>(idx::kQuaternion);
    const Vector3 omega = x.segment<3>(idx::kAngularVelocity);
    const Matrix3 rot = rotation_matrix(q);
    // dT: ∂T/∂w (8 × 29), from the cable geometry and the spring-damper law.
    Eigen::Matrix<double, kCables, kDrivesNx> dt =
        Eigen::Matrix<double, kCables, kDrivesNx>::Zero();
    Input t;
    for (int i = 0; i < kCables; ++i) {
      const CableGeometry g = cable_geometry(*model, x, rot, i);
      const CableForce f =
          cable_force(train, g.length, g.rate, unstretched(w, i), unstretched_rate(w, i));
      t(i) = f.force > 0.0 ? f.force : 0.0;
      if (!(f.force > 0.0)) continue;
      const Vector3 b = model->anchors.col(i);
      const Eigen::Matrix<double, 3, 4> jb = rotate_jacobian(q, b);
      const Eigen::Matrix<double, 3, 4> jwb = rotate_jacobian(q, omega.cross(b));
      // ∂L/∂r = −nᵀ, ∂L/∂q = −nᵀ J_b;  ∂L̇/∂r = −mᵀ P / L, ∂L̇/∂q = −mᵀ P J_b / L − nᵀ J_ωb,
      // ∂L̇/∂v = −nᵀ, ∂L̇/∂ω = nᵀ R [b]×  (P = I − n nᵀ)
      const Vector3& n = g.direction;
      const Vector3 mp = (g.motion - n * n.dot(g.motion)) / g.length;  // P m / L
      dt.block<1, 3>(i, idx::kPosition) = -f.d_length * n.transpose() - f.d_rate * mp.transpose();
      dt.block<1, 4>(i, idx::kQuaternion) =
          -f.d_length * n.transpose() * jb - f.d_rate * (mp.transpose() * jb + n.transpose() * jwb);
      dt.block<1, 3>(i, idx::kVelocity) = -f.d_rate * n.transpose();
      dt.block<1, 3>(i, idx::kAngularVelocity) = f.d_rate * (n.transpose() * rot * skew(b));
      const double dl = train.sign(i) * train.motor_to_cable;  // ∂λ/∂θ = ∂λ̇/∂θ̇
      dt(i, drives_idx::kMotorAngle + i) = f.d_unstretched * dl;
      dt(i, drives_idx::kMotorRate + i) = -f.d_rate * dl;
    }
    State xdot;
    StateMatrix fx;
    InputMatrix fu;
    state_derivative_jacobian(*model, x, t, xdot, fx, fu);
    wdot.head<kNx>() = xdot;
    winch_rows(w, tau, t, wdot);
    jac.setZero();
    jac.topRows<kNx>().noalias() = fu * dt;
    jac.topLeftCorner<kNx, kNx>() += fx;
    for (int i = 0; i < kCables; ++i) {
      const int ri = drives_idx::kMotorRate + i;
      jac(drives_idx::kMotorAngle + i, ri) = 1.0;
      // θ̈ = −s (τ + β − ρ T − fr(−s θ̇)) / J,  β = s (k_b (θ − θ_lock) + c_b θ̇) when engaged
      jac.row(ri) = (train.sign(i) * train.motor_to_cable / train.inertia) * dt.row(i);
      double fr = 0.0;
      double dfr = 0.0;
      friction(-train.sign(i) * w(ri), fr, dfr);
      jac(ri, ri) -= (dfr + braked(i) * train.brake_damping) / train.inertia;
      jac(ri, drives_idx::kMotorAngle + i) -= braked(i) * train.brake_stiffness / train.inertia;
    }
  }

  static int rhs(sunrealtype /*t*/, N_Vector y, N_Vector ydot, void* user_data) {
    const auto* s = static_cast<const Solver*>(user_data);
    const Eigen::Map<const DrivesState> w(N_VGetArrayPointer(y));
    DrivesState out;
    s->derivative(w, s->torque, out);
    Eigen::Map<DrivesState>(N_VGetArrayPointer(ydot)) = out;
    return out.allFinite() ? 0 : 1;  // positive: recoverable, CVODES retries a smaller step
  }

  static int jacobian_fn(sunrealtype /*t*/, N_Vector y, N_Vector /*fy*/, SUNMatrix jac,
                         void* user_data, N_Vector /*tmp1*/, N_Vector /*tmp2*/, N_Vector /*tmp3*/) {
    const auto* s = static_cast<const Solver*>(user_data);
    const Eigen::Map<const DrivesState> w(N_VGetArrayPointer(y));
    DrivesState wdot;
    DrivesJacobian j;
    s->derivative_jacobian(w, s->torque, wdot, j);
    Eigen::Map<DrivesJacobian>(SUNDenseMatrix_Data(jac)) = j;  // both column-major, lda = 29
    return j.allFinite() ? 0 : 1;
  }

  /// Integrates from z (absolute angles) at t0 to t1 with the current torques; the result (relative
  /// angles) is left in y. Returns the CVODES flag.
  int integrate(const DrivesState& z, double t0, double t1) {
    Eigen::Map<DrivesState> w(N_VGetArrayPointer(y));
    w = z;
    w.segment<kCables>(drives_idx::kMotorAngle) -= angle_at_reset;
    int flag = CVodeReInit(cvode, t0, y);
    if (flag == CV_SUCCESS) flag = CVodeSetStopTime(cvode, t1);
    sunrealtype t_reached = t0;
    if (flag == CV_SUCCESS) flag = CVode(cvode, t1, y, &t_reached, CV_NORMAL);
    accumulate_statistics();
    return flag;
  }

  void accumulate_statistics() {
    long v = 0;
    if (CVodeGetNumSteps(cvode, &v) == CV_SUCCESS) totals.steps += v;
    if (CVodeGetNumRhsEvals(cvode, &v) == CV_SUCCESS) totals.rhs_evaluations += v;
    if (CVodeGetNumJacEvals(cvode, &v) == CV_SUCCESS) totals.jacobian_evaluations += v;
    if (CVodeGetNumErrTestFails(cvode, &v) == CV_SUCCESS) totals.error_test_failures += v;
    if (CVodeGetNumNonlinSolvConvFails(cvode, &v) == CV_SUCCESS) totals.nonlinear_failures += v;
  }
};

DrivesPlant::DrivesPlant(const MachineParameters& machine, const PlantSettings& settings,
                         const WinchCalibration& calibration, const DrivesPlantOptions& options)
    : model_(machine),
      winch_(machine.winch),
      calibration_(calibration),
      settings_(settings),
      options_(options),
      rng_(settings.seed),
      solver_(std::make_unique<Solver>()) {
  const double rtol = settings.drives_relative_tolerance;
  const double atol = settings.drives_absolute_tolerance;
  if (!(std::isfinite(rtol) && rtol > 0.0 && std::isfinite(atol) && atol > 0.0))
    throw std::invalid_argument("DrivesPlant: tolerances must be positive");
  if (!is_valid(calibration)) throw std::invalid_argument("DrivesPlant: invalid calibration");
  if (!(std::isfinite(options.friction_velocity_scale) && options.friction_velocity_scale > 0.0))
    throw std::invalid_argument("DrivesPlant: friction velocity scale must be positive");
  if (!(std::isfinite(options.brake_stiffness) && options.brake_stiffness > 0.0 &&
        std::isfinite(options.brake_damping) && options.brake_damping >= 0.0))
    throw std::invalid_argument(
        "DrivesPlant: brake stiffness must be positive and brake damping non-negative");
  if (!(machine.cable.axial_stiffness > 0.0 && machine.cable.damping_ratio >= 0.0))
    throw std::invalid_argument("DrivesPlant: invalid cable parameters");
  if (!(settings.force_noise_std >= 0.0 && settings.force_bias_max >= 0.0))
    throw std::invalid_argument("DrivesPlant: noise and bias must be non-negative");

  Solver& s = *solver_;
  s.model = &model_;
  const WinchParameters& wp = machine.winch;
  s.train.motor_to_cable = wp.drum_radius / wp.gear_ratio;
  s.train.inertia = winch_.equivalent_inertia();
  s.train.viscous = wp.viscous_friction;
  s.train.coulomb = wp.coulomb_friction;
  s.train.inverse_velocity_scale = 1.0 / options.friction_velocity_scale;
  s.train.axial_stiffness = machine.cable.axial_stiffness;
  s.train.damping_ratio = machine.cable.damping_ratio;
  s.train.mass_share = machine.mass / kCables;
  s.train.brake_stiffness = options.brake_stiffness;
  s.train.brake_damping = options.brake_damping;
  s.train.sign = calibration.winding_sign;
  if (!(s.train.inertia > 0.0)) throw std::invalid_argument("DrivesPlant: winch inertia is zero");

  if (settings.force_bias_max > 0.0) {
    std::uniform_real_distribution<double> bias(-settings.force_bias_max, settings.force_bias_max);
    for (int i = 0; i < kCables; ++i) load_cell_bias_(i) = bias(rng_);
  }

  const auto check = [](bool ok, const char* what) {
    if (!ok) throw std::runtime_error(what);
  };
  check(SUNContext_Create(nullptr, &s.context) == 0, "DrivesPlant: SUNContext_Create failed");
  s.y = N_VNew_Serial(kDrivesNx, s.context);
  check(s.y != nullptr, "DrivesPlant: N_VNew_Serial failed");
  N_VConst(0.0, s.y);
  s.cvode = CVodeCreate(CV_BDF, s.context);
  check(s.cvode != nullptr, "DrivesPlant: CVodeCreate failed");
  check(CVodeSetErrHandlerFn(s.cvode, silent_error_handler, nullptr) == CV_SUCCESS,
        "DrivesPlant: CVodeSetErrHandlerFn failed");
  check(CVodeInit(s.cvode, Solver::rhs, 0.0, s.y) == CV_SUCCESS, "DrivesPlant: CVodeInit failed");
  check(CVodeSStolerances(s.cvode, rtol, atol) == CV_SUCCESS,
        "DrivesPlant: CVodeSStolerances failed");
  check(CVodeSetUserData(s.cvode, &s) == CV_SUCCESS, "DrivesPlant: CVodeSetUserData failed");
  check(CVodeSetMaxNumSteps(s.cvode, kMaxStepsPerCall) == CV_SUCCESS,
        "DrivesPlant: CVodeSetMaxNumSteps failed");
  // Newton iteration (the CVODES default), dense LU with the analytic Jacobian (CVODES's
  // difference-quotient Jacobian allocates a vector per evaluation).
  s.jacobian = SUNDenseMatrix(kDrivesNx, kDrivesNx, s.context);
  check(s.jacobian != nullptr, "DrivesPlant: SUNDenseMatrix failed");
  s.linear_solver = SUNLinSol_Dense(s.y, s.jacobian, s.context);
  check(s.linear_solver != nullptr, "DrivesPlant: SUNLinSol_Dense failed");
  check(CVodeSetLinearSolver(s.cvode, s.linear_solver, s.jacobian) == CV_SUCCESS,
        "DrivesPlant: CVodeSetLinearSolver failed");
  check(CVodeSetJacFn(s.cvode, Solver::jacobian_fn) == CV_SUCCESS,
        "DrivesPlant: CVodeSetJacFn failed");

  // Neutral pose, holding the static distribution nearest to 5 kN (uniform if none exists).
  const State x0 = neutral_state();
  const ForceDistribution fd =
      distribute_forces(structure_matrix(model_, x0), static_wrench(model_, x0),
                        Input::Constant(5000.0), machine.cable_force_min, machine.cable_force_max);
  const Input t0 =
      fd.status == ForceDistributionStatus::kFeasible ? fd.forces : Input::Constant(5000.0);
  if (reset(x0, t0) != PlantStatus::kOk)
    throw std::invalid_argument("DrivesPlant: cannot start at the neutral pose");
  // CVODES allocates its saved Jacobian on the first solve: do it here, not in the first step.
  check(s.integrate(z_, 0.0, 1e-9) >= 0, "DrivesPlant: first CVODES solve failed");
  s.totals = IntegratorStatistics{};
}

DrivesPlant::~DrivesPlant() = default;

PlantStatus DrivesPlant::reset(const State& x0, const Input& tension, double t0) {
  if (!x0.allFinite() || !tension.allFinite() || !std::isfinite(t0) || !(tension.minCoeff() > 0.0))
    return PlantStatus::kInvalidArgument;
  Solver& s = *solver_;
  const Matrix3 rot = rotation_matrix(x0.segment<4>(idx::kQuaternion));
  Input length;
  Input length_rate;
  for (int i = 0; i < kCables; ++i) {
    const CableGeometry g = cable_geometry(model_, x0, rot, i);
    length(i) = g.length;
    length_rate(i) = g.rate;
  }
  if (!(length.allFinite() && length_rate.allFinite() && length.minCoeff() > 0.0))
    return PlantStatus::kInvalidArgument;
  const double ea = s.train.axial_stiffness;
  s.angle_at_reset = winch_.motor_angles(length, calibration_);
  // T = (EA / λ)(L − λ)  ⇔  λ = L / (1 + T / EA)
  s.unstretched_at_reset = length.cwiseQuotient((Input::Ones() + tension / ea));
  z_.segment<kNx>(drives_idx::kPlatform) = x0;
  z_.segment<kCables>(drives_idx::kMotorAngle) = s.angle_at_reset;
  for (int i = 0; i < kCables; ++i)
    z_(drives_idx::kMotorRate + i) = winch_.motor_rate(length_rate(i), i, calibration_);
  t_ = t0;
  applied_torque_ = tension * s.train.motor_to_cable;
  s.torque = applied_torque_;
  brakes_ = {};
  s.braked.setZero();
  s.lock_relative.setZero();
  refresh_measurements();
  return PlantStatus::kOk;
}

PlantStatus DrivesPlant::engage_brake(int cable, double held_torque) {
  if (cable < 0 || cable >= kCables || !std::isfinite(held_torque))
    return PlantStatus::kInvalidArgument;
  Solver& s = *solver_;
  // β = s k_b (θ − θ_lock) = held at the present angle (no rate term: the lock is a position).
  const double lock_relative = z_(drives_idx::kMotorAngle + cable) - s.angle_at_reset(cable) -
                               s.train.sign(cable) * held_torque / s.train.brake_stiffness;
  WinchBrake& b = brakes_[static_cast<std::size_t>(cable)];
  b.engaged = true;
  b.lock_angle = lock_relative + s.angle_at_reset(cable);
  s.braked(cable) = 1.0;
  s.lock_relative(cable) = lock_relative;
  return PlantStatus::kOk;
}

PlantStatus DrivesPlant::release_brake(int cable) {
  if (cable < 0 || cable >= kCables) return PlantStatus::kInvalidArgument;
  brakes_[static_cast<std::size_t>(cable)] = WinchBrake{};
  solver_->braked(cable) = 0.0;
  solver_->lock_relative(cable) = 0.0;
  return PlantStatus::kOk;
}

Input DrivesPlant::brake_torques() const {
  const Solver& s = *solver_;
  DrivesState w = z_;
  w.segment<kCables>(drives_idx::kMotorAngle) -= s.angle_at_reset;
  Input beta;
  for (int i = 0; i < kCables; ++i) beta(i) = s.brake_torque(w, i);
  return beta;
}

PlantStatus DrivesPlant::step(const Input& motor_torques, double dt) {
  if (!motor_torques.allFinite() || !std::isfinite(dt) || !(dt > 0.0))
    return PlantStatus::kInvalidArgument;
  Solver& s = *solver_;
  for (int i = 0; i < kCables; ++i) {
    const double limited = winch_.limit_torque(motor_torques(i));
    s.torque(i) = settings_.quantize_torque
                      ? winch_.permille_to_torque(winch_.torque_to_permille(limited))
                      : limited;
  }
  const double t_end = t_ + dt;
  last_flag_ = s.integrate(z_, t_, t_end);
  const Eigen::Map<const DrivesState> w(N_VGetArrayPointer(s.y));
  if (last_flag_ < 0 || !w.allFinite()) {
    s.torque = applied_torque_;
    return PlantStatus::kSolverFailure;
  }
  z_ = w;
  z_.segment<kCables>(drives_idx::kMotorAngle) += s.angle_at_reset;
  t_ = t_end;
  applied_torque_ = s.torque;
  refresh_measurements();
  return PlantStatus::kOk;
}

namespace {

DrivesState relative_angles(DrivesState z, const Input& angle_at_reset) {
  z.segment<kCables>(drives_idx::kMotorAngle) -= angle_at_reset;
  return z;
}

}  // namespace

Input DrivesPlant::cable_tensions() const {
  return solver_->cable_tensions(relative_angles(z_, solver_->angle_at_reset));
}

Input DrivesPlant::unstretched_lengths() const {
  const DrivesState w = relative_angles(z_, solver_->angle_at_reset);
  Input lambda;
  for (int i = 0; i < kCables; ++i) lambda(i) = solver_->unstretched(w, i);
  return lambda;
}

DrivesState DrivesPlant::derivative(const DrivesState& z, const Input& torques) const {
  DrivesState zdot;
  solver_->derivative(relative_angles(z, solver_->angle_at_reset), torques, zdot);
  return zdot;
}

void DrivesPlant::derivative_jacobian(const DrivesState& z, const Input& torques, DrivesState& zdot,
                                      DrivesJacobian& jacobian) const {
  solver_->derivative_jacobian(relative_angles(z, solver_->angle_at_reset), torques, zdot,
                               jacobian);
}

IntegratorStatistics DrivesPlant::statistics() const {
  return solver_->totals;
}

void DrivesPlant::refresh_measurements() {
  const Input tension = cable_tensions();
  Input force = tension + load_cell_bias_;
  if (settings_.force_noise_std > 0.0) {
    std::normal_distribution<double> noise(0.0, settings_.force_noise_std);
    for (int i = 0; i < kCables; ++i) force(i) += noise(rng_);
  }
  const Input position = z_.segment<kCables>(drives_idx::kMotorAngle);
  const Input velocity = z_.segment<kCables>(drives_idx::kMotorRate);

  const auto finish = [this](DriveSensor sensor, Input value, auto quantize) {
    const SensorFaults& f = faults_[static_cast<std::size_t>(sensor)];
    value += f.extra_bias;
    value = value.unaryExpr(quantize);
    for (int i = 0; i < kCables; ++i)
      if (f.stuck[static_cast<std::size_t>(i)]) value(i) = f.stuck_value(i);
    return value;
  };
  const bool counts = settings_.quantize_encoders;
  const auto encoder = [this, counts](double v) { return counts ? winch_.quantize_angle(v) : v; };
  const bool permille = settings_.quantize_torque;
  const auto torque = [this, permille](double v) {
    return permille ? winch_.quantize_torque(v) : v;
  };
  measurements_.motor_angle = finish(DriveSensor::kPosition, position, encoder);
  measurements_.motor_velocity = finish(DriveSensor::kVelocity, velocity, encoder);
  measurements_.motor_torque = finish(DriveSensor::kTorque, applied_torque_, torque);
  measurements_.cable_force = finish(DriveSensor::kCableForce, force, [](double v) { return v; });
  measurements_.fresh = kAllCables;
  measurements_.time = t_;
}

PlantStatus DrivesPlant::set_stuck(DriveSensor sensor, int cable, double value) {
  if (cable < 0 || cable >= kCables || !std::isfinite(value)) return PlantStatus::kInvalidArgument;
  SensorFaults& f = faults_[static_cast<std::size_t>(sensor)];
  f.stuck[static_cast<std::size_t>(cable)] = true;
  f.stuck_value(cable) = value;
  return PlantStatus::kOk;
}

PlantStatus DrivesPlant::clear_stuck(DriveSensor sensor, int cable) {
  if (cable < 0 || cable >= kCables) return PlantStatus::kInvalidArgument;
  faults_[static_cast<std::size_t>(sensor)].stuck[static_cast<std::size_t>(cable)] = false;
  return PlantStatus::kOk;
}

PlantStatus DrivesPlant::add_bias(DriveSensor sensor, int cable, double bias) {
  if (cable < 0 || cable >= kCables || !std::isfinite(bias)) return PlantStatus::kInvalidArgument;
  faults_[static_cast<std::size_t>(sensor)].extra_bias(cable) += bias;
  return PlantStatus::kOk;
}

PlantStatus DrivesPlant::jump_encoder(int cable, double counts) {
  return add_bias(DriveSensor::kPosition, cable, winch_.angle_from_counts(counts));
}

void DrivesPlant::clear_faults() {
  faults_ = {};
}

}  // namespace cablecue::plant
