# cablecue configuration: entry point (docs/interfaces.md). Programs read this file unless given
# --config FILE. Each included file (resolved relative to this one) provides its own sections:
#   machine     the robot: platform, cable geometry, winches, cables, physical limits
#   controller  the MPC motion-cueing controller (paper Table 2, docs/controller.md) and its QP solver
#   plant       the verification plants (CVODES)
#   estimator   the state estimator (forward kinematics, EKF, health checks)
#   can         the CAN link and the CANopen network: ids, PDO layouts, timing
#   daemon      the daemon: real-time thread, supervisor, safety thresholds, sockets
# Keys are documented in docs/configuration.md. Units are SI unless a key says otherwise
# (_kN, _deg, _deg_s).
include: [machine.yaml, controller.yaml, plant.yaml, estimator.yaml, can.yaml, daemon.yaml]
