#include "cablecue/config/machine_section.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstdint>

namespace cablecue::config {

void read_machine_section(MapReader& r, MachineParameters& m) {
  r.required("mass", m.mass, RealRange::positive());
  r.required("inertia", m.inertia);  // symmetry and definiteness: validate_machine
  r.required("gravity", m.gravity);
  if (std::optional<ValueNode> cables =
          r.sequence("cables", Presence::kRequired, kCables, kCables)) {
    for (int i = 0; i < kCables; ++i) {
      MapReader cable(cables->element(static_cast<std::size_t>(i)));
      Vector3 outlet = m.outlets.col(i);
      Vector3 anchor = m.anchors.col(i);
      if (cable.required("outlet", outlet)) {
        m.outlets.col(i) = outlet;
      }
      if (cable.required("anchor", anchor)) {
        m.anchors.col(i) = anchor;
      }
    }
  }
  r.required("cable_force_min", m.cable_force_min, RealRange::non_negative());
  r.required("cable_force_max", m.cable_force_max, RealRange::positive());
  r.required("workspace_min", m.workspace_min);
  r.required("workspace_max", m.workspace_max);
  r.required("max_linear_velocity", m.max_linear_velocity, RealRange::positive());
  r.required("max_angular_velocity_deg_s", m.max_angular_velocity_deg_s, RealRange::positive());
  r.required("max_linear_acceleration", m.max_linear_acceleration, RealRange::positive());
  r.required("max_angular_acceleration_deg_s2", m.max_angular_acceleration_deg_s2,
             RealRange::positive());
  r.required("max_attitude_deg", m.max_attitude_deg, RealRange::left_open(0.0, 180.0));

  MapReader w = r.map("winch", Presence::kRequired);
  WinchParameters& winch = m.winch;
  w.required("drum_radius", winch.drum_radius, RealRange::positive());
  w.required("gear_ratio", winch.gear_ratio, RealRange::positive());
  w.required("rated_torque", winch.rated_torque, RealRange::positive());
  w.required("max_torque", winch.max_torque, RealRange::positive());
  w.required("motor_inertia", winch.motor_inertia, RealRange::non_negative());
  w.required("drum_inertia", winch.drum_inertia, RealRange::non_negative());
  w.required("viscous_friction", winch.viscous_friction, RealRange::non_negative());
  w.required("coulomb_friction", winch.coulomb_friction, RealRange::non_negative());
  // A count: read as an integer although the struct holds it as a real.
  auto counts = static_cast<std::uint32_t>(winch.encoder_counts_per_rev);
  if (w.required("encoder_counts_per_rev", counts, IntRange{1, std::uint64_t{1} << 31})) {
    winch.encoder_counts_per_rev = counts;
  }

  MapReader c = r.map("cable", Presence::kRequired);
  c.required("axial_stiffness", m.cable.axial_stiffness, RealRange::positive());
  c.required("damping_ratio", m.cable.damping_ratio, RealRange::non_negative());
}

namespace {

std::string vector_text(const Vector3& v) {
  return '[' + format_real(v.x()) + ", " + format_real(v.y()) + ", " + format_real(v.z()) + ']';
}

void validate_inertia(const Matrix3& inertia, Validator& v) {
  constexpr std::string_view kKey = "machine.inertia";
  const double scale = inertia.cwiseAbs().maxCoeff();
  for (int i = 0; i < 3; ++i) {
    for (int j = i + 1; j < 3; ++j) {
      if (std::abs(inertia(i, j) - inertia(j, i)) > 1e-9 * scale) {
        auto entry = [&](int row, int col) {
          return std::string(kKey) + '[' + std::to_string(row) + "][" + std::to_string(col) +
                 "] = " + format_real(inertia(row, col));
        };
        v.expected(kKey, "a symmetric matrix", entry(i, j) + " but " + entry(j, i));
        return;
      }
    }
  }
  const Vector3 moments = Eigen::SelfAdjointEigenSolver<Matrix3>(inertia).eigenvalues();
  if (!(moments.minCoeff() > 0.0)) {
    v.expected(kKey, "a positive-definite matrix", "principal moments " + vector_text(moments));
    return;
  }
  // A rigid body: each principal moment is at most the sum of the other two.
  if (moments(2) > (moments(0) + moments(1)) * (1.0 + 1e-9)) {
    v.expected(kKey, "principal moments of a rigid body (each at most the sum of the other two)",
               vector_text(moments));
  }
}

}  // namespace

void validate_machine(const MachineParameters& m, Validator& v) {
  validate_inertia(m.inertia, v);
  v.less("machine.cable_force_min", m.cable_force_min, "machine.cable_force_max",
         m.cable_force_max);
  for (int i = 0; i < 3; ++i) {
    const std::string index = '[' + std::to_string(i) + ']';
    v.less("machine.workspace_min" + index, m.workspace_min(i), "machine.workspace_max" + index,
           m.workspace_max(i));
  }
  const WinchParameters& w = m.winch;
  v.at_least("machine.winch.max_torque", w.max_torque,
             m.cable_force_max * w.drum_radius / w.gear_ratio,
             "machine.cable_force_max · drum_radius / gear_ratio, to hold the largest force");
  // CiA 402 target torque 0x6071 is an i16 in ‰ of the rated torque.
  v.at_most("machine.winch.max_torque", w.max_torque, 32.767 * w.rated_torque,
            "32767 ‰ of rated_torque, the CiA 402 target torque range");
}

}  // namespace cablecue::config
