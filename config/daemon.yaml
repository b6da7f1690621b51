# The daemon cablecued (DESIGN §7): its cycle thread, the supervisor, the safety thresholds and
# where its non-real-time threads listen and write. Every key is optional (the values below are
# the built-in defaults).
daemon:
  realtime:
    priority: 80               # SCHED_FIFO priority of the cycle thread, 1 … 99
    cpu: -1                    # CPU to pin the cycle thread to, -1: none
    allow_non_realtime: false  # run degraded (SCHED_OTHER) when SCHED_FIFO is refused
    lock_memory: true          # mlockall(MCL_CURRENT | MCL_FUTURE)
    stack_prefault_kib: 512    # stack touched before the loop starts
  supervisor:
    enable_timeout_cycles: 100  # drives must be enabled within (5 s at 50 ms)
    stop_timeout_cycles: 200    # the platform must come to rest within (10 s)
  safety:
    qp_failure_cycles: 3           # consecutive unusable QP results → qp_failure
    overrun_cycles: 3              # consecutive overruns → cycle_overrun
    rest_velocity: 0.005           # m/s: at rest below this …
    rest_angular_velocity: 0.005   # rad/s: … and this
    workspace_margin: 0.05         # m beyond the controller's position box → workspace fault
    force_margin: 200.0            # N beyond the machine's cable force limits → force fault
    park_position: [0.0, 0.0, 1.2] # m, where `park` brings the platform (inside the box)
    park_tolerance: 0.01           # m
  command_socket: /run/cablecue/cablecued.sock  # operator commands (unix socket)
  telemetry_directory: /var/log/cablecue
