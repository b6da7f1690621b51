#pragma once
/// @file
/// Parameters of the machine: platform, cable geometry, winches, cables and limits.
/// Defaults are the MPI Cable Robot Simulator (docs/machine.md, paper Tables 1 and 2).

#include "cablecue/model/types.hpp"

namespace cablecue {

/// One winch drive train (all eight are alike). Motor-side quantities unless stated.
struct WinchParameters {
  double drum_radius = 0.1;                ///< m
  double gear_ratio = 10.0;                ///< motor revolutions per drum revolution
  double rated_torque = 150.0;             ///< N m, motor rated torque (CiA 402 0x6076)
  double max_torque = 225.0;               ///< N m, limit applied to every torque setpoint
  double motor_inertia = 0.008;            ///< kg m², rotor and gearbox input
  double drum_inertia = 0.15;              ///< kg m², drum (drum side)
  double viscous_friction = 0.02;          ///< N m s/rad
  double coulomb_friction = 1.0;           ///< N m
  double encoder_counts_per_rev = 131072;  ///< counts per motor revolution (17 bit)
};

/// Steel cable between pulley and platform anchor (elastic and damped in the plant).
struct CableParameters {
  double axial_stiffness = 1.0e7;  ///< EA, N (stiffness k = EA / unstretched length)
  double damping_ratio = 0.05;     ///< of the cable-mass oscillator, dimensionless
};

/// The whole machine.
struct MachineParameters {
  double mass = 190.0;  ///< kg, platform with payload
  Matrix3 inertia = (Matrix3() << 82.88, -6.42, 1.33, -6.42, 82.49, 2.20, 1.33, 2.20, 94.98)
                        .finished();  ///< kg m², about the centre of mass, platform frame
  Vector3 gravity{0.0, 0.0, -9.81};   ///< m/s², world frame
  CablePoints outlets;  ///< a_i, pulley outlet points, world frame, m (column i = cable i+1)
  CablePoints anchors;  ///< b_i, platform anchor points, platform frame, m

  // Physical limits (Table 1).
  double cable_force_min = 1000.0;         ///< N
  double cable_force_max = 14000.0;        ///< N
  Vector3 workspace_min{-2.0, -2.5, 0.0};  ///< m, safe translational workspace (4 × 5 × 5 m)
  Vector3 workspace_max{2.0, 2.5, 5.0};
  double max_linear_velocity = 5.0;                ///< m/s
  double max_angular_velocity_deg_s = 100.0;       ///< °/s
  double max_linear_acceleration = 14.0;           ///< m/s²
  double max_angular_acceleration_deg_s2 = 100.0;  ///< °/s²
  Vector3 max_attitude_deg{40.0, 40.0, 5.0};       ///< roll, pitch, yaw

  WinchParameters winch;
  CableParameters cable;

  MachineParameters();
};

/// The default machine (MPI Cable Robot Simulator, geometry of docs/machine.md).
MachineParameters default_machine();

}  // namespace cablecue
