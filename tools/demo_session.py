#!/usr/bin/python3
"""The demo's session (tools/demo): cablecue-sim's emulated drives and cablecued on a CAN
interface (or the unix link), a shipped maneuver sent over the UDP reference input by
cablecue-send, stop, SIGTERM. Leaves the daemon's summary.json and telemetry in --out."""
import argparse
import os
import sys

from cablecue_session import Session  # beside this script: on sys.path when it runs


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bindir", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--config-dir", required=True)
    ap.add_argument("--maneuver", required=True)
    ap.add_argument("--iface", default=os.environ.get("CAN_IFACE"))
    ap.add_argument("--window-us", type=int, default=20000)
    ap.add_argument("--heartbeat-ms", type=int,
                    help="can.heartbeat_consumer_ms (default: the shipped config/can.yaml)")
    ap.add_argument("--rpdo-timeout-ms", type=int, default=250)
    ap.add_argument("--overrun-cycles", type=int, help="daemon.safety.overrun_cycles (UML)")
    a = ap.parse_args()
    s = Session(a.bindir, a.out, a.config_dir, iface=a.iface, window_us=a.window_us,
                heartbeat_ms=a.heartbeat_ms, rpdo_timeout_ms=a.rpdo_timeout_ms,
                overrun_cycles=a.overrun_cycles)
    where = "CAN interface %s" % a.iface if a.iface else "the unix link"
    try:
        if not s.start_simulator():
            print("demo: cablecue-sim did not start:\n" + open(s.path("sim.out")).read())
            return 1
        s.start_daemon()
        st = s.wait_state({"holding", "fault"}, 30)
        print("demo: cablecued on %s: %s" % (where, st.get("state")), flush=True)
        if st.get("state") != "holding":
            print(s.log())
            return 1
        r = s.ctl("start")
        print("demo: start: %s; sending %s over UDP in real time ..."
              % (r.get("state", r.get("error")), os.path.basename(a.maneuver)), flush=True)
        sent = s.send(a.maneuver)
        print("demo: " + sent.stderr.strip(), flush=True)
        s.ctl("stop")
        st = s.wait_state({"holding", "fault"}, 30)
        print("demo: stop: %s" % st.get("state"), flush=True)
        rc = s.terminate_daemon(60)
        print("demo: SIGTERM: cablecued exited with %s" % rc, flush=True)
        return 0 if rc == 0 and st.get("state") == "holding" else 1
    finally:
        s.close()


if __name__ == "__main__":
    sys.exit(main())
