#include "cablecue/plant/rigid_body_plant.hpp"

#include <cvodes/cvodes.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sunnonlinsol/sunnonlinsol_fixedpoint.h>

#include <cmath>
#include <stdexcept>

namespace cablecue::plant {

namespace {

constexpr long kMaxStepsPerCall = 200000;

// CVODES reports through return flags; its default handler would print to stderr.
void silent_error_handler(int /*code*/, const char* /*module*/, const char* /*function*/,
                          char* /*message*/, void* /*data*/) {}

}  // namespace

const char* to_string(PlantStatus status) {
  switch (status) {
    case PlantStatus::kOk:
      return "ok";
    case PlantStatus::kInvalidArgument:
      return "invalid argument";
    case PlantStatus::kSolverFailure:
      return "solver failure";
  }
  return "unknown";
}

struct RigidBodyPlant::Solver {
  SUNContext context = nullptr;
  N_Vector y = nullptr;
  SUNNonlinearSolver nonlinear_solver = nullptr;
  void* cvode = nullptr;
  const RobotModel* model = nullptr;
  Input u = Input::Zero();
  IntegratorStatistics totals;

  Solver() = default;
  Solver(const Solver&) = delete;
  Solver& operator=(const Solver&) = delete;
  ~Solver() {
    CVodeFree(&cvode);
    if (nonlinear_solver != nullptr) SUNNonlinSolFree(nonlinear_solver);
    if (y != nullptr) N_VDestroy(y);
    if (context != nullptr) SUNContext_Free(&context);
  }

  static int rhs(sunrealtype /*t*/, N_Vector y, N_Vector ydot, void* user_data) {
    const auto* s = static_cast<const Solver*>(user_data);
    const Eigen::Map<const State> x(N_VGetArrayPointer(y));
    Eigen::Map<State> xdot(N_VGetArrayPointer(ydot));
    xdot = state_derivative(*s->model, x, s->u);
    return xdot.allFinite() ? 0 : 1;  // positive: recoverable, CVODES retries a smaller step
  }

  void accumulate_statistics() {
    long v = 0;
    if (CVodeGetNumSteps(cvode, &v) == CV_SUCCESS) totals.steps += v;
    if (CVodeGetNumRhsEvals(cvode, &v) == CV_SUCCESS) totals.rhs_evaluations += v;
    if (CVodeGetNumErrTestFails(cvode, &v) == CV_SUCCESS) totals.error_test_failures += v;
    if (CVodeGetNumNonlinSolvConvFails(cvode, &v) == CV_SUCCESS) totals.nonlinear_failures += v;
  }
};

RigidBodyPlant::RigidBodyPlant(const MachineParameters& machine, const PlantSettings& settings)
    : model_(machine), x_(neutral_state()), solver_(std::make_unique<Solver>()) {
  const double rtol = settings.relative_tolerance;
  const double atol = settings.absolute_tolerance;
  if (!(std::isfinite(rtol) && rtol > 0.0 && std::isfinite(atol) && atol > 0.0))
    throw std::invalid_argument("RigidBodyPlant: tolerances must be positive");
  Solver& s = *solver_;
  s.model = &model_;
  const auto check = [](bool ok, const char* what) {
    if (!ok) throw std::runtime_error(what);
  };
  check(SUNContext_Create(nullptr, &s.context) == 0, "RigidBodyPlant: SUNContext_Create failed");
  s.y = N_VNew_Serial(kNx, s.context);
  check(s.y != nullptr, "RigidBodyPlant: N_VNew_Serial failed");
  Eigen::Map<State>(N_VGetArrayPointer(s.y)) = x_;
  // Non-stiff: Adams–Moulton with fixed-point iteration needs no Jacobian.
  s.cvode = CVodeCreate(CV_ADAMS, s.context);
  check(s.cvode != nullptr, "RigidBodyPlant: CVodeCreate failed");
  check(CVodeSetErrHandlerFn(s.cvode, silent_error_handler, nullptr) == CV_SUCCESS,
        "RigidBodyPlant: CVodeSetErrHandlerFn failed");
  check(CVodeInit(s.cvode, Solver::rhs, 0.0, s.y) == CV_SUCCESS,
        "RigidBodyPlant: CVodeInit failed");
  check(CVodeSStolerances(s.cvode, rtol, atol) == CV_SUCCESS,
        "RigidBodyPlant: CVodeSStolerances failed");
  check(CVodeSetUserData(s.cvode, &s) == CV_SUCCESS, "RigidBodyPlant: CVodeSetUserData failed");
  check(CVodeSetMaxNumSteps(s.cvode, kMaxStepsPerCall) == CV_SUCCESS,
        "RigidBodyPlant: CVodeSetMaxNumSteps failed");
  s.nonlinear_solver = SUNNonlinSol_FixedPoint(s.y, 0, s.context);
  check(s.nonlinear_solver != nullptr, "RigidBodyPlant: SUNNonlinSol_FixedPoint failed");
  check(CVodeSetNonlinearSolver(s.cvode, s.nonlinear_solver) == CV_SUCCESS,
        "RigidBodyPlant: CVodeSetNonlinearSolver failed");
}

RigidBodyPlant::~RigidBodyPlant() = default;

PlantStatus RigidBodyPlant::reset(const State& x0, double t0) {
  if (!x0.allFinite() || !std::isfinite(t0)) return PlantStatus::kInvalidArgument;
  x_ = x0;
  t_ = t0;
  return PlantStatus::kOk;
}

PlantStatus RigidBodyPlant::step(const Input& u, double dt) {
  if (!u.allFinite() || !std::isfinite(dt) || !(dt > 0.0)) return PlantStatus::kInvalidArgument;
  Solver& s = *solver_;
  s.u = u;
  Eigen::Map<State> y(N_VGetArrayPointer(s.y));
  y = x_;
  const double t_end = t_ + dt;
  last_flag_ = CVodeReInit(s.cvode, t_, s.y);
  if (last_flag_ == CV_SUCCESS) last_flag_ = CVodeSetStopTime(s.cvode, t_end);
  sunrealtype t_reached = t_;
  if (last_flag_ == CV_SUCCESS) last_flag_ = CVode(s.cvode, t_end, s.y, &t_reached, CV_NORMAL);
  s.accumulate_statistics();
  if (last_flag_ < 0 || !y.allFinite()) return PlantStatus::kSolverFailure;
  x_ = y;
  t_ = t_end;
  return PlantStatus::kOk;
}

double RigidBodyPlant::quaternion_norm() const {
  return x_.segment<4>(idx::kQuaternion).norm();
}

IntegratorStatistics RigidBodyPlant::statistics() const {
  return solver_->totals;
}

}  // namespace cablecue::plant
