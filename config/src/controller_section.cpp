#include "cablecue/config/controller_section.hpp"

#include <cmath>
#include <numbers>

#include "cablecue/model/force_distribution.hpp"
#include "cablecue/model/robot_model.hpp"

namespace cablecue::config {

namespace {

/// One list [x, y, z] per parameter into the per-axis structs (every time constant and the gain
/// finite and > 0, as PerceptionParameters::validate() requires).
template <class Axis>
void read_axes(MapReader& r, const char* key, std::array<Axis, 3>& axes, double Axis::*field) {
  Vector3 v(axes[0].*field, axes[1].*field, axes[2].*field);
  if (r.optional(key, v, RealRange::positive())) {
    for (std::size_t i = 0; i < 3; ++i) axes[i].*field = v(static_cast<Eigen::Index>(i));
  }
}

void read_perception(MapReader r, control::PerceptionSettings& p) {
  r.optional("weight", p.weight, RealRange::non_negative());
  r.optional("physical_weight", p.physical_weight, RealRange::non_negative());
  r.optional("state_weight", p.state_weight, RealRange::positive());
  control::PerceptionParameters& m = p.parameters;
  read_axes(r, "canal_tau_l", m.canal, &control::CanalParameters::tau_l);
  read_axes(r, "canal_tau_s", m.canal, &control::CanalParameters::tau_s);
  read_axes(r, "canal_tau_a", m.canal, &control::CanalParameters::tau_a);
  read_axes(r, "otolith_gain", m.otolith, &control::OtolithParameters::gain);
  read_axes(r, "otolith_tau_a", m.otolith, &control::OtolithParameters::tau_a);
  read_axes(r, "otolith_tau_l", m.otolith, &control::OtolithParameters::tau_l);
  read_axes(r, "otolith_tau_s", m.otolith, &control::OtolithParameters::tau_s);
}

}  // namespace

void read_controller_section(MapReader& r, control::ControllerSettings& s) {
  r.optional("sample_time", s.sample_time, RealRange::closed(0.001, 1.0));
  r.optional("horizon", s.horizon, IntRange{2, 1000});
  r.optional("output_weight", s.weights.output, RealRange::non_negative());
  r.optional("state_weight", s.weights.state, RealRange::non_negative());
  r.optional("terminal_state_weight", s.weights.terminal_state, RealRange::non_negative());
  // W_u > 0 keeps the overactuated problem locally convex (paper §3.2).
  r.optional("input_weight", s.weights.input, RealRange::positive());
  r.optional("position_min", s.position_min);
  r.optional("position_max", s.position_max);
  r.optional("velocity_max", s.velocity_max, RealRange::positive());
  r.optional("angular_velocity_max_deg_s", s.angular_velocity_max_deg_s, RealRange::positive());
  r.optional("terminal_velocity_max", s.terminal_velocity_max, RealRange::non_negative());
  r.optional("terminal_angular_velocity_max", s.terminal_angular_velocity_max,
             RealRange::non_negative());
  r.optional("cable_force_min_kN", s.cable_force_min_kN, RealRange::non_negative());
  r.optional("cable_force_max_kN", s.cable_force_max_kN, RealRange::positive());
  r.optional("rotational_workspace", s.rotational_workspace);
  r.optional("attitude_max_deg", s.attitude_max_deg, RealRange::left_open(0.0, 180.0));
  r.optional("input_reference", s.input_reference, kInputReferenceNames);
  r.optional("uniform_input_reference_kN", s.uniform_input_reference_kN, RealRange::positive());
  r.optional("neutral_position", s.neutral_position);
  r.optional("prediction", s.prediction, OneOf{control::kPredictorNames});
  r.optional("objective", s.objective, kObjectiveNames);
  read_perception(r.map("perception", Presence::kOptional), s.perception);

  MapReader q = r.map("qp", Presence::kOptional);
  qp::QpSettings& qp = s.qp;
  q.optional("max_iterations", qp.max_iterations, IntRange{0, 1000});
  q.optional("tol_stationarity", qp.tol_stationarity, RealRange::open(0.0, 1.0));
  q.optional("tol_equality", qp.tol_equality, RealRange::open(0.0, 1.0));
  q.optional("tol_inequality", qp.tol_inequality, RealRange::open(0.0, 1.0));
  q.optional("tol_complementarity", qp.tol_complementarity, RealRange::open(0.0, 1.0));
  q.optional("initial_barrier", qp.initial_barrier, RealRange::positive());
  q.optional("step_fraction", qp.step_fraction, RealRange::open(0.0, 1.0));
  q.optional("initial_slack_min", qp.initial_slack_min, RealRange::positive());
  q.optional("pivot_tolerance", qp.pivot_tolerance, RealRange::right_open(0.0, 1.0));
  q.optional("infeasibility_min_multiplier", qp.infeasibility_min_multiplier,
             RealRange::positive());
  q.optional("tol_infeasibility", qp.tol_infeasibility, RealRange::open(0.0, 1.0));
  q.optional("tol_infeasibility_gap", qp.tol_infeasibility_gap, RealRange::open(0.0, 1.0));
}

namespace {

std::string idx(int i) {
  return '[' + std::to_string(i) + ']';
}

std::string vector_text(const Vector3& v) {
  return '[' + format_real(v.x()) + ", " + format_real(v.y()) + ", " + format_real(v.z()) + ']';
}

/// The platform held at rest at the neutral pose within the force bounds (docs/controller.md).
void validate_static_equilibrium(const control::ControllerSettings& s,
                                 const MachineParameters& machine, Validator& v) {
  const RobotModel model(machine);
  const State x = neutral_state(s.neutral_position);
  const Input lengths = cable_lengths(model, x);
  for (int i = 0; i < kCables; ++i) {
    if (!(lengths(i) > 1e-6)) {
      v.error({"machine.cables" + idx(i), "controller.neutral_position"},
              "cable " + std::to_string(i + 1) + " has zero length at the neutral pose");
      return;
    }
  }
  const ForceDistribution d =
      distribute_forces(structure_matrix(model, x), static_wrench(model, x),
                        Input::Constant(1000.0 * s.uniform_input_reference_kN),
                        1000.0 * s.cable_force_min_kN, 1000.0 * s.cable_force_max_kN);
  if (d.status == ForceDistributionStatus::kSingular) {
    v.error({"machine.cables", "controller.neutral_position"},
            "the cables cannot hold the platform at the neutral pose " +
                vector_text(s.neutral_position) + " m: the structure matrix is singular there");
  } else if (d.status == ForceDistributionStatus::kInfeasible) {
    v.error({"controller.cable_force_min_kN", "controller.cable_force_max_kN"},
            "no static cable-force distribution within [" + format_real(s.cable_force_min_kN) +
                ", " + format_real(s.cable_force_max_kN) +
                "] kN holds the platform at controller.neutral_position " +
                vector_text(s.neutral_position) +
                " m (load: machine.mass, machine.gravity; geometry: machine.cables)");
  }
}

}  // namespace

void validate_controller(const control::ControllerSettings& s, const MachineParameters& m,
                         Validator& v) {
  bool box_ok = true;
  for (int i = 0; i < 3; ++i) {
    const std::string pmin = "controller.position_min" + idx(i);
    const std::string pmax = "controller.position_max" + idx(i);
    const std::string np = "controller.neutral_position" + idx(i);
    box_ok &= v.less(pmin, s.position_min(i), pmax, s.position_max(i));
    box_ok &=
        v.at_least(pmin, s.position_min(i), m.workspace_min(i), "machine.workspace_min" + idx(i));
    box_ok &=
        v.at_most(pmax, s.position_max(i), m.workspace_max(i), "machine.workspace_max" + idx(i));
    box_ok &= v.at_least(np, s.neutral_position(i), s.position_min(i), pmin);
    box_ok &= v.at_most(np, s.neutral_position(i), s.position_max(i), pmax);
  }
  v.at_most("controller.velocity_max", s.velocity_max, m.max_linear_velocity,
            "machine.max_linear_velocity");
  v.at_most("controller.angular_velocity_max_deg_s", s.angular_velocity_max_deg_s,
            m.max_angular_velocity_deg_s, "machine.max_angular_velocity_deg_s");
  v.at_most("controller.terminal_velocity_max", s.terminal_velocity_max, s.velocity_max,
            "controller.velocity_max");
  v.at_most("controller.terminal_angular_velocity_max", s.terminal_angular_velocity_max,
            s.angular_velocity_max_deg_s * std::numbers::pi / 180.0,
            "controller.angular_velocity_max_deg_s in rad/s");

  bool forces_ok = v.less("controller.cable_force_min_kN", s.cable_force_min_kN,
                          "controller.cable_force_max_kN", s.cable_force_max_kN);
  forces_ok &= v.at_least("controller.cable_force_min_kN", s.cable_force_min_kN,
                          m.cable_force_min / 1000.0, "machine.cable_force_min in kN");
  forces_ok &= v.at_most("controller.cable_force_max_kN", s.cable_force_max_kN,
                         m.cable_force_max / 1000.0, "machine.cable_force_max in kN");
  forces_ok &= v.at_least("controller.uniform_input_reference_kN", s.uniform_input_reference_kN,
                          s.cable_force_min_kN, "controller.cable_force_min_kN");
  forces_ok &= v.at_most("controller.uniform_input_reference_kN", s.uniform_input_reference_kN,
                         s.cable_force_max_kN, "controller.cable_force_max_kN");

  if (s.rotational_workspace) {
    for (int i = 0; i < 3; ++i) {
      v.at_most("controller.attitude_max_deg" + idx(i), s.attitude_max_deg(i),
                m.max_attitude_deg(i), "machine.max_attitude_deg" + idx(i));
    }
  }

  const double prediction_time = s.horizon * s.sample_time;
  if (prediction_time > kMaxPredictionTime) {
    v.expected("controller.horizon",
               "horizon · sample_time at most " + format_real(kMaxPredictionTime) + " s",
               std::to_string(s.horizon) + " · " + format_real(s.sample_time) + " = " +
                   format_real(prediction_time) + " s");
  }
  // The terminal constraints ask the platform to stop within the horizon.
  const double stop_time =
      std::max(s.velocity_max / m.max_linear_acceleration,
               s.angular_velocity_max_deg_s / m.max_angular_acceleration_deg_s2);
  if (prediction_time < stop_time) {
    v.warning("controller.horizon",
              "horizon · sample_time = " + format_real(prediction_time) +
                  " s is shorter than the " + format_real(stop_time) +
                  " s the platform needs to stop from its velocity bounds at the machine's "
                  "acceleration limits; the terminal constraints can make the QP infeasible");
  }

  if (box_ok && forces_ok) {
    validate_static_equilibrium(s, m, v);
  }
}

}  // namespace cablecue::config
