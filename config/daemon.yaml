# The daemon cablecued (docs/architecture.md): its cycle thread, the supervisor, the safety thresholds, the
# reference input, telemetry and the operator command socket. Every key is optional (the values
# below are the built-in defaults). No key of this section may change on a reload (SIGHUP):
# restart the daemon to apply a change. Reference: docs/configuration.md.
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
    controlled_stop_timeout_cycles: 60  # a controlled stop not done within (3 s): quick stop
  safety:
    qp_failure_cycles: 3           # consecutive unusable QP results → qp_failure
    overrun_cycles: 3              # consecutive overruns → cycle_overrun
    qp_iteration_cap_cycles: 20    # consecutive QPs ended at the iteration cap → qp_iteration_cap
    reduced_cables_cycles: 3       # consecutive cycles with fewer than 7 cables with recent readings → fault
    rest_velocity: 0.005           # m/s: at rest below this …
    rest_angular_velocity: 0.005   # rad/s: … and this
    workspace_margin: 0.05         # m beyond the controller's position box → workspace fault
    force_margin: 200.0            # N beyond the machine's cable force limits → force fault
    force_check_delay_cycles: 5    # after enabling, force bounds checked from this cycle on
    # Faults that leave every drive answering (estimate, load cell, QP, a drive's heartbeat or
    # EMCY) ramp the motion down along its path before the brakes close (docs/safety.md).
    controlled_stop:
      enabled: true                # false: those faults quick-stop (brake at speed) at once
      deceleration: 2.5            # m/s² of the translation
      deceleration_max: 5.0        # m/s²: raised up to this to stop inside the position box
      angular_deceleration: 1.5    # rad/s²: raised up to machine.max_angular_acceleration_deg_s2
                                   # to stay inside the rotational workspace
    park_position: [0.0, 0.0, 1.2] # m, where `park` brings the platform (inside the box)
    park_tolerance: 0.03           # m: parked when at rest this near (the MPC has no integral action)
  # m: the homing pose: where the platform rests (brakes closed, level attitude) when the
  # operator homes (`cablecuectl home`); the encoders are calibrated there. Inside the box.
  calibration_position: [0.0, 0.0, 2.5]
  calibration:                     # the encoder calibration (docs/operating.md, homing)
    encoder: absolute_multiturn    # absolute_multiturn: the stored calibration is reused at start;
                                   # incremental: every start needs `cablecuectl home`
    home_at_start: false           # home at start when nothing stored is usable (test benches
                                   # whose platform always starts at calibration_position)
    force_tolerance: 300.0         # N: load cells off the static equilibrium at the believed
                                   # pose (force) → calibration_mismatch, no enable
    moment_tolerance: 150.0        # N m: the same for the moment
    residual_max: 0.0002           # m: forward-kinematics RMS residual allowed at an enable
  state_directory: /var/lib/cablecue  # the stored calibration (systemd StateDirectory=cablecue)
  # Enable the drives as soon as they are configured: the service is READY once the platform is
  # held at the neutral pose. false: READY once configured (disabled); `cablecuectl enable`.
  enable_at_start: true
  log_level: info                  # trace, debug, info, warning, error, critical
  reference:                       # what the controller tracks (docs/interfaces.md)
    source: udp                    # udp: datagrams from a vehicle simulation; playback: a file
    address: 127.0.0.1             # IPv4 address the UDP input binds
    port: 47800                    # UDP port, 0 … 65535 (0: any free port)
    allowed_senders: [127.0.0.1]   # addresses or networks (a.b.c.d/prefix) allowed to send
    rate_limit_hz: 200.0           # datagrams/s accepted on average, per sender (token bucket)
    rate_burst: 20.0               # datagrams accepted at once above the average, >= 1
    stale_timeout: 0.2             # s: an older reference is stale (fade to neutral)
    sequence_forget_after: 1.0     # s: a sender silent this long may restart its sequence
    session_sender: ""             # "": a run's first valid sender owns it; or a.b.c.d:port
    session_timeout: 1.0           # s, >= stale_timeout: a run's sender silent this long loses it
    receive_buffer_bytes: 1048576  # SO_RCVBUF, 4096 … 64 MiB
    specific_force_max: 50.0       # m/s²: datagrams with a larger |f_i| are rejected
    angular_velocity_max: 10.0     # rad/s: datagrams with a larger |ω_i| are rejected
    sample_spacing_min: 0.001      # s: smallest dt of a horizon datagram
    sample_spacing_max: 1.0        # s: largest dt of a horizon datagram
    fade_time: 2.0                 # s: fade in when running starts, out on stop or stale input
    playback_file: ""              # reference CSV (required with source: playback), relative
                                   # to this file's directory
    playback_loop: false           # start the file again at its end (else hold the last sample)
    authentication:                # signed datagrams (version 2, HMAC-SHA-256; docs/interfaces.md)
      enabled: false               # true: accept only datagrams signed with the key (restart)
      key_file: ""                 # 64 hex digits, mode 0600 (openssl rand -hex 32), relative to
                                   # this file's directory; e.g. /etc/cablecue/reference.key
      key_id: 0                    # the key id the senders put in their datagrams
      time_window_s: 1.0           # s: |daemon's CLOCK_REALTIME - sent time| allowed, 0.05 … 10
  telemetry:                       # one record per cycle (docs/architecture.md)
    log_enabled: true              # write log files
    directory: /var/log/cablecue   # where (created 0750 if missing)
    file_prefix: telemetry         # file names: PREFIX-STAMP-N.csv / .bin (no '/')
    format: csv                    # csv or binary
    max_file_bytes: 67108864       # rotate before a file exceeds this (64 MiB), >= 4096
    max_files: 10                  # files of one run kept (oldest deleted), 0: all
    flush_interval_s: 1.0          # s: buffered rows written at least this often
    poll_interval_s: 0.01          # s: writer's sleep when the ring is empty, (0, 1]
    ring_capacity: 4096            # records between the cycle and the writer, 16 … 1048576
    stream_enabled: false          # UDP JSON stream (PlotJuggler "UDP server / JSON")
    stream_address: 127.0.0.1      # its destination
    stream_port: 9870
    stream_every: 1                # stream every k-th record
  command:                         # operator commands (cablecuectl, unix socket)
    socket_path: /run/cablecue/cablecued.sock  # 1 … 107 bytes
    socket_mode: "0660"            # octal; never world-accessible (mode & 0007 = 0)
    socket_group: ""               # group name or gid of the socket, "": unchanged
    allow_root: true               # uid 0 may always connect
    allowed_users: []              # user names or uids that may connect
    allowed_groups: []             # group names or gids whose members may connect
    # roles: what each admitted peer may do (docs/operating.md, "Command roles"). Every admitted
    # peer observes (status, quick-stop); root holds every role; the others hold what is granted
    # here. Roles do not admit: list the users and groups above too. Without this map (older
    # files) every admitted peer holds every role. E.g. operator: {groups: [cablecue]}.
    roles:
      observer: {users: [], groups: []}    # status, quick-stop: every admitted peer anyway
      operator: {users: [], groups: []}    # enable start stop park disable fault-reset home
      engineer: {users: [], groups: []}    # reload set-weights sdo nmt
      test_bench: {users: [], groups: []}  # inject (and allow_fault_injection: true)
    max_clients: 8                 # further connections are refused, 1 … 64
    client_idle_timeout_s: 60.0    # s: idle clients are disconnected
    max_request_bytes: 8192        # longest request line, 256 … 1 MiB
    allow_fault_injection: false   # cablecuectl inject (forced QP failures, stalls): test benches only
