# CAN link and CANopen network (docs/can-protocol.md: CiA 301 / CiA 402 over classical CAN, 1 Mbit/s).
# Every key is optional (the values below are the built-in defaults).
can:
  backend: socketcan                      # socketcan | unix_link (the emulator's hub)
  interface: can0                         # SocketCAN interface, 1 … 15 characters
  unix_link_path: /run/cablecue/can.sock  # unix_link: the hub's socket (@name = abstract)
  bitrate: 1000000                        # bit/s, informational (set with `ip link`)

  node_ids: [1, 2, 3, 4, 5, 6, 7, 8]      # winch drives of cables 1 … 8, each in 1 … 127
  master_node_id: 0x7F                    # the daemon's own heartbeat id

  # COB-IDs (11 bit); a *_base gets the node id added.
  nmt_cob_id: 0x000
  sync_cob_id: 0x080
  emcy_cob_id_base: 0x080
  heartbeat_cob_id_base: 0x700
  sdo_request_cob_id_base: 0x600   # master → drive
  sdo_response_cob_id_base: 0x580  # drive → master

  # PDOs: COB-ID = cob_id_base + node id when per_node. Mapped objects, little-endian in order,
  # at most 8 bytes in all: signal, type (u8 i8 u16 i16 u32 i32), object index and subindex,
  # scale (value = raw · scale; units: counts, counts/s, ‰ of rated torque, N, m/s², rad/s).
  # Optional PDO timing (null = not written, the drive keeps its own): inhibit_time_100us
  # (TPDOs, communication sub 3, 100 µs) and event_timer_ms (sub 5); written while the PDO is
  # disabled and read back.
  tpdo1:  # drive → master, synchronous
    cob_id_base: 0x180
    per_node: true
    inhibit_time_100us: null
    event_timer_ms: null
    fields:
      - {signal: statusword, type: u16, index: 0x6041, subindex: 0, scale: 1.0}
      - {signal: position_actual, type: i32, index: 0x6064, subindex: 0, scale: 1.0}
      - {signal: torque_actual, type: i16, index: 0x6077, subindex: 0, scale: 1.0}
  tpdo2:  # drive → master, synchronous
    cob_id_base: 0x280
    per_node: true
    inhibit_time_100us: null
    event_timer_ms: null
    fields:
      - {signal: velocity_actual, type: i32, index: 0x606C, subindex: 0, scale: 1.0}
      - {signal: cable_force, type: i32, index: 0x2000, subindex: 0, scale: 0.1}
  rpdo1:  # master → drive, event-driven (takes effect on reception)
    cob_id_base: 0x200
    per_node: true
    event_timer_ms: null
    fields:
      - {signal: controlword, type: u16, index: 0x6040, subindex: 0, scale: 1.0}
      - {signal: target_torque, type: i16, index: 0x6071, subindex: 0, scale: 1.0}

  # Optional IMU on the platform (docs/controller.md): specific force and angular velocity, platform frame.
  imu:
    enabled: false
    accel:
      cob_id_base: 0x18A
      per_node: false
      fields:
        - {signal: imu_accel_x, type: i16, index: 0x2100, subindex: 1, scale: 0.001}
        - {signal: imu_accel_y, type: i16, index: 0x2100, subindex: 2, scale: 0.001}
        - {signal: imu_accel_z, type: i16, index: 0x2100, subindex: 3, scale: 0.001}
    gyro:
      cob_id_base: 0x28A
      per_node: false
      fields:
        - {signal: imu_gyro_x, type: i16, index: 0x2101, subindex: 1, scale: 0.0001}
        - {signal: imu_gyro_y, type: i16, index: 0x2101, subindex: 2, scale: 0.0001}
        - {signal: imu_gyro_z, type: i16, index: 0x2101, subindex: 3, scale: 0.0001}
    accel_range: 30.0  # m/s², a larger |component| is out of range
    gyro_range: 3.0    # rad/s

  # Expected identity (0x1018:1 … 3) every drive must report; 0 = not checked. A mismatch fails
  # start-up naming node, object, expected and got.
  identity: {vendor_id: 0, product_code: 0, revision: 0}

  operation_mode: 10             # 0x6060: cyclic synchronous torque
  heartbeat_producer_ms: 100     # 0x1017 of the drives, and the master's period
  heartbeat_consumer_ms: 350     # timeout: master watching drives, drives the master (2 lost + 50 ms)
  drive_rpdo_timeout_ms: 250     # drives quick-stop after this long without RPDOs (set real drives alike)
  # Where the drive holds its own RPDO timeout (vendor-specific), e.g. {index: 0x2000, subindex: 1,
  # size: 2}: drive_rpdo_timeout_ms is written there at start-up and read back. null = not written.
  drive_rpdo_timeout_object: null
  # Vendor objects written in order after the PDOs and read back: {index (0x2000 … 0x9FFF),
  # subindex, size (1, 2, 4 bytes), value, nodes (optional, default every drive)}.
  drive_objects: []
  # The drives' EDS or DCF (CiA 306), relative to this file: at every start, what this file maps
  # and writes is checked against it (docs/commissioning.md, section 6). "" = not checked.
  eds_file: ""
  sdo_timeout_ms: 200
  sdo_retries: 2
  boot_timeout_ms: 5000          # start-up: boot-up / operational wait
  reset_nodes_on_start: true     # NMT reset node before configuring
  tpdo_window_us: 5000           # collect the TPDOs this long after SYNC
  missing_pdo_fault_count: 3     # consecutive cycles without a TPDO → fault
  send_failures_down: 20         # consecutive failing sends → bus down
  # The torque limit is machine.winch.max_torque; the load-cell range is estimator.force_min/max.
