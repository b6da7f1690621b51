"""The HIL scripts' command-line options and their daemon session (tools/cablecue_session.py's
Session, with the limits these tests need under User-Mode Linux)."""
import os

from cablecue_session import Session

# Inside a busy UML the emulator answers SYNCs late enough that one window can hold TPDOs of two
# SYNCs (no SYNC counter on the wire): lengths from two instants, a residual of a few mm. Not what
# a real bus does: the HIL tests widen these estimator limits there only.
UML_ESTIMATOR_OVERRIDES = {"residual_rms_max": 5.0e-3, "normalized_residual_max": 8.0e-3,
                           "rate_residual_rms_max": 0.5}


def add_hil_arguments(ap):
    """The command-line options the HIL scripts share (tests/hil/daemon-test, fault-test)."""
    ap.add_argument("--bindir", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--config-dir", required=True, help="the repository's config/")
    ap.add_argument("--maneuver", required=True)
    ap.add_argument("--iface", help="SocketCAN interface (else the unix link)")
    ap.add_argument("--iface-from-env", action="store_true",
                    help="the interface run-on-vcan created ($CAN_IFACE)")
    ap.add_argument("--window-us", type=int, default=20000)
    ap.add_argument("--heartbeat-ms", type=int,
                    help="can.heartbeat_consumer_ms (default: the shipped config/can.yaml)")
    ap.add_argument("--rpdo-timeout-ms", type=int, default=250)
    ap.add_argument("--overrun-cycles", type=int, help="daemon.safety.overrun_cycles")
    ap.add_argument("--missing-pdo-cycles", type=int, help="can.missing_pdo_fault_count")
    ap.add_argument("--port", type=int, default=47811)
    ap.add_argument("--uml", action="store_true",
                    help="inside User-Mode Linux: slow system calls and sleeps, stalls")


def hil_session(a, **options):
    """A Session from add_hil_arguments' options (paths made absolute, $CAN_IFACE resolved),
    with the UML estimator limits under --uml."""
    if a.iface_from_env:
        a.iface = os.environ.get("CAN_IFACE", "vcan0")
    a.bindir, a.maneuver = os.path.abspath(a.bindir), os.path.abspath(a.maneuver)
    a.config_dir = os.path.abspath(a.config_dir)
    return Session(a.bindir, a.out, a.config_dir, iface=a.iface, window_us=a.window_us,
                   heartbeat_ms=a.heartbeat_ms, rpdo_timeout_ms=a.rpdo_timeout_ms, port=a.port,
                   overrun_cycles=a.overrun_cycles,
                   missing_pdo_fault_count=a.missing_pdo_cycles,
                   # UML stalls every process for 100 ms and more (docs/safety.md): with the
                   # shipped 200 ms an SDO answer delayed by one stall timed out on each retry and
                   # the start-up failed (hil_fault_uml_drive-unplugged, seen in a full run). A real
                   # drive answers within milliseconds; 1 s outlasts a stall, the retries stay.
                   sdo_timeout_ms=1000 if a.uml else None,
                   estimator_overrides=UML_ESTIMATOR_OVERRIDES if a.uml else None, **options)
