# Verification plants (docs/machine.md). Every key is optional (the values below are the defaults).
plant:
  # Rigid-body plant (paper model), CVODES Adams.
  relative_tolerance: 1.0e-10
  absolute_tolerance: 1.0e-12
  # High-fidelity plant (winches, elastic cables), CVODES BDF.
  drives_relative_tolerance: 1.0e-8
  drives_absolute_tolerance: 1.0e-10
  force_noise_std: 5.0     # N, white noise on each load cell
  force_bias_max: 20.0     # N, per-sensor bias drawn uniformly in ±max
  quantize_encoders: true  # encoder counts are integers
  quantize_torque: true    # torque setpoints in whole ‰ of rated torque
  seed: 1                  # noise and bias generator seed
