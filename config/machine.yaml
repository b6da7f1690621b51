# The MPI Cable Robot Simulator (docs/machine.md; paper Tables 1 and 2). Every key is required.
machine:
  mass: 190.0                  # kg, platform with payload
  inertia:                     # kg m², about the centre of mass, platform frame
    - [82.88, -6.42, 1.33]
    - [-6.42, 82.49, 2.20]
    - [1.33, 2.20, 94.98]
  gravity: [0.0, 0.0, -9.81]   # m/s², world frame (z up)

  # Cable i: pulley outlet a_i (world frame, m) and platform anchor b_i (platform frame, m).
  # Geometry from Katliar's tmpc project (commit 8c052b2). Upper pulleys go to lower anchors.
  cables:
    - {outlet: [-5.247, 7.865, 6.262], anchor: [-1.383, 0.528, -0.747]}
    - {outlet: [-5.246, 7.853, -1.035], anchor: [-0.799, 1.2448, 0.7457]}
    - {outlet: [5.263, 7.581, 6.309], anchor: [1.4535, 0.3697, -0.7482]}
    - {outlet: [5.267, 7.568, -0.486], anchor: [0.9539, 1.1471, 0.745]}
    - {outlet: [5.140, -6.415, 6.338], anchor: [0.8187, -1.2676, -0.7465]}
    - {outlet: [5.148, -6.430, -0.458], anchor: [1.4027, -0.5507, 0.7464]}
    - {outlet: [-5.638, -6.503, 6.326], anchor: [-0.9346, -1.1698, -0.7458]}
    - {outlet: [-5.636, -6.517, -0.969], anchor: [-1.4342, -0.3925, 0.7475]}

  # Physical limits (Table 1).
  cable_force_min: 1000.0                 # N
  cable_force_max: 14000.0                # N
  workspace_min: [-2.0, -2.5, 0.0]        # m, safe translational workspace 4 × 5 × 5 m
  workspace_max: [2.0, 2.5, 5.0]          # m
  max_linear_velocity: 5.0                # m/s
  max_angular_velocity_deg_s: 100.0       # °/s
  max_linear_acceleration: 14.0           # m/s²
  max_angular_acceleration_deg_s2: 100.0  # °/s²
  max_attitude_deg: [40.0, 40.0, 5.0]     # roll, pitch, yaw

  # One winch drive train (all eight alike; not published: plausible values able to hold 14 kN).
  winch:
    drum_radius: 0.1                # m
    gear_ratio: 10.0                # motor revolutions per drum revolution
    rated_torque: 150.0             # N m, motor rated torque (CiA 402 0x6076)
    max_torque: 225.0               # N m, the one torque limit (the drives' ‰ clamp derives from it)
    motor_inertia: 0.008            # kg m², rotor and gearbox input
    drum_inertia: 0.15              # kg m², drum side
    viscous_friction: 0.02          # N m s/rad
    coulomb_friction: 1.0           # N m
    encoder_counts_per_rev: 131072  # counts per motor revolution (17 bit), an integer

  # Steel cables (elastic and damped in the high-fidelity plant).
  cable:
    axial_stiffness: 1.0e7  # EA, N
    damping_ratio: 0.05     # of the cable-mass oscillator
