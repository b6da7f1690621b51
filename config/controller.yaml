# The MPC motion-cueing controller: paper eq. (7)-(9) with Table 2, plus docs/controller.md.
# Every key is optional (the values below are the built-in defaults). Forces in the OCP are in kN.
controller:
  sample_time: 0.05  # T, s
  horizon: 40        # N, 2 … 1000

  # Weights: diagonals of W_y (f, ω), W_x and W_xN (r, q, v, ω) and W_u (8 cables).
  # May change while running (reload).
  output_weight: [1, 1, 1, 100, 100, 100]
  state_weight: [0.001, 0.001, 0.001, 0.001, 0.001, 0.001, 0.001, 0.001, 0.001, 0.001, 0.001, 0.001, 0.001]
  terminal_state_weight: [0.001, 0.001, 0.001, 0.001, 0.001, 0.001, 0.001, 0.001, 0.001, 0.001, 0.001, 0.001, 0.001]
  input_weight: [0.01, 0.01, 0.01, 0.01, 0.01, 0.01, 0.01, 0.01]

  # State bounds at k = 1 … N-1.
  position_min: [-2.0, -2.0, 1.0]   # m
  position_max: [2.0, 2.0, 4.0]     # m
  velocity_max: 5.0                 # m/s, each component
  angular_velocity_max_deg_s: 100.0 # °/s, each component
  # Terminal bounds at k = N (the motion can be stopped at the end of the horizon).
  terminal_velocity_max: 0.01          # m/s
  terminal_angular_velocity_max: 0.01  # rad/s
  # Cable forces.
  cable_force_min_kN: 1.0
  cable_force_max_kN: 9.0

  # Rotational workspace (docs/controller.md): |q_i| <= sin(attitude_max_deg_i / 2) at k = 1 … N.
  rotational_workspace: true
  attitude_max_deg: [40.0, 40.0, 5.0]  # roll, pitch, yaw

  # Input reference û: static_equilibrium (the static force distribution at the neutral pose
  # nearest to the uniform value) or uniform (the paper's û on every cable). May change live.
  input_reference: static_equilibrium
  uniform_input_reference_kN: 5.0
  neutral_position: [0.0, 0.0, 2.5]  # x̂ position, m (upright, at rest). May change live.

  prediction: constant  # reference prediction: constant | oracle | decay | predict

  # Interior-point OCP-QP solver.
  qp:
    max_iterations: 50          # iteration cap (paper: 50), 0 … 1000
    tol_stationarity: 1.0e-6    # ‖∇L‖∞
    tol_equality: 1.0e-6        # ‖dynamics residual‖∞
    tol_inequality: 1.0e-6      # ‖bound residual‖∞
    tol_complementarity: 1.0e-6 # mean complementarity μ
    initial_barrier: 1.0        # initial complementarity target
    step_fraction: 0.995        # fraction to the boundary, in (0, 1)
    initial_slack_min: 1.0      # smallest initial slack
    pivot_tolerance: 1.0e-14    # Riccati pivots below this fraction of their diagonal are zero
    # Infeasibility certificate: multipliers above infeasibility_min_multiplier (∞-norm) are
    # tested against the relative tolerances tol_infeasibility (dual residual) and
    # tol_infeasibility_gap (duality gap).
    infeasibility_min_multiplier: 1.0e6
    tol_infeasibility: 1.0e-6
    tol_infeasibility_gap: 1.0e-6

  # What the stage cost tracks (docs/controller.md, "Perceived objective"): physical (the
  # paper's y against ŷ) or perceived (what the rider perceives of y against what they would
  # perceive of ŷ, through the vestibular models below, which then are part of the MPC's state).
  objective: physical
  perception:
    weight: [1, 1, 1, 100, 100, 100]  # diag W_p on the perceived (f, ω)
    physical_weight: 0.1              # the physical term's weight, as a fraction of W_y
    state_weight: 1.0e-6              # regularisation of the vestibular states
    # Vestibular models per axis [x, y, z] of the head frame (Telban & Cardullo 2005), s.
    canal_tau_l: [5.73, 5.73, 5.73]
    canal_tau_s: [0.005, 0.005, 0.005]
    canal_tau_a: [80.0, 80.0, 80.0]
    otolith_gain: [0.4, 0.4, 0.4]
    otolith_tau_a: [13.2, 13.2, 13.2]
    otolith_tau_l: [5.33, 5.33, 5.33]
    otolith_tau_s: [0.66, 0.66, 0.66]
