# State estimation (docs/controller.md): forward kinematics from the winch encoders, twist from the length
# rates, optional EKF with the load cells and the IMU, and the health checks the safety layer
# watches. Every key is optional (the values below are the built-in defaults).
estimator:
  sample_time: 0.05  # s, time between two updates (= controller.sample_time)

  # Forward kinematics (Levenberg–Marquardt, warm-started).
  max_iterations: 8           # per cycle, 1 … 100
  cold_start_iterations: 50   # after calibration or reset, 1 … 1000
  step_tolerance: 1.0e-9      # m and rad: converged when ‖step‖∞ falls below
  initial_damping: 1.0e-9     # LM damping relative to diag(JᵀJ)

  # Cable model: geometric length = drum-side length + elastic stretch T λ / EA.
  compensate_cable_stretch: true
  compensate_stretch_rate: true

  # Health checks.
  force_min: 100.0                     # N, lowest plausible load-cell reading
  force_max: 20000.0                   # N, highest plausible load-cell reading
  residual_rms_max: 0.2e-3             # m, RMS length residual of the kinematics
  normalized_residual_max: 0.3e-3      # m, per cable
  position_rate_mismatch_max: 2.0e-3   # m, encoder position step vs. its velocity
  position_rate_mismatch_std: 2.5e-4   # m, its noise (names a faulty cable)
  rate_residual_rms_max: 0.1           # m/s, RMS residual of the twist fit (HIL max 0.053)
  isolate_faulty_cable: true           # solve again without a cable the checks name

  filter: ekf        # kinematic | ekf (cannot change while running)
  enable_imu: false  # fuse the IMU when a measurement carries one (needs can.imu.enabled)

  # EKF noise model (standard deviations).
  length_noise_std: 2.0e-5              # m
  length_rate_noise_std: 1.0e-3         # m/s
  force_noise_std: 5.0                  # N
  force_bias_std: 30.0                  # N, prior of each load-cell bias
  force_bias_random_walk: 0.1           # N/√s
  missing_force_std: 100.0              # N per cycle a reading is held (its frames lost)
  acceleration_noise_std: 0.05          # m/s²
  angular_acceleration_noise_std: 0.02  # rad/s²
  gyro_noise_std: 2.0e-3                # rad/s
  accelerometer_noise_std: 0.05         # m/s²
  innovation_gate: 1.0e4                # NIS above which the filter restarts
