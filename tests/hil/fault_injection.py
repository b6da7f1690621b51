#!/usr/bin/python3
"""Fault-injection HIL test of cablecued (issue 8, docs/safety.md): one fault per run.

The real daemon runs a maneuver streamed over UDP against cablecue-sim's emulated drives (on a
vcan, natively or under UML, or on the unix link). A few seconds into the ride the fault named on
the command line is injected — through the emulator's control socket (drive silent, PDOs muted,
EMCY, frame loss, encoder jump, load cell stuck), the network (ip link down), the reference stream
(stopped, NaN, out of range, replayed sequence numbers), the daemon's own test hooks (cablecuectl
inject: QP failures, stalls) or a signal. The test asserts the named fault (or that there is
none, for the disturbances the daemon must ride through), the reaction and the end state, and —
from the emulator's record of the true plant — that from the injection on no cable force left the
machine's limits, the platform stayed inside the workspace and it came to rest. Where a fault is
cleared, fault-reset must bring the platform back to holding.

Writes OUT/fault-check.json with the figures docs/safety.md tabulates (detection time, reaction,
peak and lowest cable force, position excursion); exits 1 when a check failed."""
import argparse
import json
import math
import os
import signal
import socket
import subprocess
import sys
import time

import yaml

from cablecue_test.checks import Checks
from cablecue_test.datagram import REST, datagram
from cablecue_test.session import add_hil_arguments, hil_session

check = Checks()
failures = check.failures
figures = {}
SLACK_N = 100  # N: a cable below this is slack
SETTLE_S = 6.0  # s after the end state before the rest check
# ms a drive's heartbeat may come late and still count: three heartbeats after two lost came at
# most 5.7 ms late from cablecue-sim in 22 loss-5 rides with both cores busy (2026-12-21).
JITTER_MS = 25




# Under User-Mode Linux the emulated plant, the drives and the daemon share one slow CPU that
# stalls for hundreds of ms (docs/safety.md, "Under UML"): what the platform does there is not
# what it does on a machine. The physical outcome (forces, rest) is asserted on the host (the
# unix-link runs of every scenario) and on a native vcan; under UML it is measured and reported,
# and the test asserts the function: the fault named, the reaction, the recovery, the workspace.
uml_reported = []


def check_physics(ok, what, uml):
    if not uml:
        return check(ok, what)
    print(("  ok   " if ok else "  uml  ") + what + ("" if ok else " (reported, not asserted)"),
          flush=True)
    if not ok:
        uml_reported.append(what)
    return ok


class Ride:
    """A session with a maneuver streamed at real time by cablecue-send in the background."""

    def __init__(self, d, a):
        self.d, self.a = d, a
        self.sender = None

    def start(self):
        s = self.d.wait_state({"holding", "fault"}, 30)
        if not check(s.get("state") == "holding", "daemon reaches holding (%s)" % s.get("state")):
            raise RuntimeError("no holding")
        check(self.d.ctl("start").get("ok"), "start accepted")
        self.sender = subprocess.Popen(
            [os.path.join(self.a.bindir, "cablecue-send"), "--port", str(self.d.port),
             self.a.maneuver], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(self.a.ride_before)
        s = self.d.status()
        check(s.get("state") == "running" and s["reference"]["phase"] == "tracking",
              "running before the injection (%s, reference %s)"
              % (s.get("state"), s.get("reference", {}).get("phase")))

    def stop_sender(self):
        if self.sender is not None and self.sender.poll() is None:
            self.sender.terminate()
            self.sender.wait(5)


def sim_time(d):
    """The emulator's clock (s since it started: the record's t)."""
    r = d.sim_command("status")
    for part in r.split():
        if part.startswith("t="):
            return float(part[2:])
    raise RuntimeError("cablecue-sim status: " + r)


def inject_sim(command):
    def run(d, ride):
        r = d.sim_command(command)
        check(r.startswith("ok"), "cablecue-sim %s: %s" % (command, r))
    return run


def inject_ctl(*args):
    def run(d, ride):
        r = d.ctl("inject", *args)
        check(r.get("ok"), "cablecuectl inject %s: %s" % (" ".join(args), r))
    return run


def operator_command(*args):
    def run(d, ride):
        r = d.ctl(*args)
        check(r.get("ok"), "cablecuectl %s: %s" % (" ".join(args), r))
    return run


def heartbeats_outlast_lost(lost):
    """The premise of a ride through `lost` heartbeats lost in a row: the daemon's consumer time
    outlasts lost + 1 producer periods with room for the drives' jitter. A consumer time of
    exactly three periods (the sessions' former 300 ms) made loss-5 fail one ride in six with
    both cores busy: the third heartbeat came 2 … 5 ms late and the drive was declared lost."""
    def premise(d):
        consumer = d.can.get("heartbeat_consumer_ms")
        producer = d.can.get("heartbeat_producer_ms")
        ok = consumer is not None and producer is not None and \
            consumer >= (lost + 1) * producer + JITTER_MS
        return check(ok, "premise: heartbeat_consumer_ms %s >= %d x heartbeat_producer_ms %s + %d"
                     % (consumer, lost + 1, producer, JITTER_MS))
    return premise


def ip_link(iface, updown):
    return subprocess.run(["ip", "link", "set", iface, updown], capture_output=True,
                          text=True).returncode == 0


def send_datagrams(d, packets):
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    for p in packets:
        s.sendto(p, ("127.0.0.1", d.port))
        time.sleep(0.01)
    s.close()


# name: what is injected, the expected fault cause (None: the ride must go on), the reaction
# (daemon/supervisor.hpp: controlled_stop while every drive still answers, quick_stop when one
# does not), and how it is cleared before fault-reset.
def scenarios(a):
    bad_f = (float("nan"),) + REST[1:]
    huge_f = (500.0,) + REST[1:]
    return {
        "heartbeat-loss": dict(inject=inject_sim("mute-heartbeat 3"),
                               fault="drive_heartbeat_lost", reaction="controlled_stop",
                               clear="mute-heartbeat 3 off"),
        # Unplugged: its TPDOs are missed first (3 cycles), before the heartbeat times out.
        "drive-unplugged": dict(inject=inject_sim("silent 3"), fault="pdo_missing",
                                reaction="quick_stop", clear="silent 3 off"),
        "pdo-missing": dict(inject=inject_sim("mute-pdos 3"), fault="pdo_missing",
                            reaction="quick_stop", clear="mute-pdos 3 off"),
        "emcy": dict(inject=inject_sim("fault 5 0x2310"), fault="drive_emergency",
                     reaction="quick_stop", clear=None),
        # STO or a local stop input: the drive powers off without EMCY or fault state. Not
        # stepped back up: a fault, and the others quick-stop with it.
        "drive-local-stop": dict(inject=inject_sim("local-stop 3"),
                                 fault="drive_state_unexpected", reaction="quick_stop",
                                 clear=None),
        # TPDO2 (velocity, load cell) of one drive lost, TPDO1 still there.
        "tpdo2-lost": dict(inject=inject_sim("mute-tpdo2 3"), fault="pdo_missing",
                           reaction="quick_stop", clear="mute-tpdo2 3 off"),
        # The drive restarts mid-ride: configuration lost; fault-reset starts the drives up again.
        "drive-reboot": dict(inject=inject_sim("reboot 3"), fault="drive_rebooted",
                             reaction="quick_stop", clear=None),
        # A non-finite torque from the controller: not sent (the drive keeps its last torque),
        # then the controlled stop, which does not need the controller.
        "setpoint-nan": dict(inject=inject_ctl("--bad-setpoints", "1"), fault="setpoint_invalid",
                             reaction="controlled_stop", clear=None),
        # QPs that end at the iteration cap cycle after cycle (each applied).
        "iteration-cap": dict(inject=inject_ctl("--iteration-caps", "40"),
                              fault="qp_iteration_cap", reaction="controlled_stop", clear=None),
        # The operator's brake-now command, mid-maneuver.
        "operator-quick-stop": dict(inject=operator_command("quick-stop"),
                                    fault="operator_quick_stop", reaction="quick_stop",
                                    clear=None),
        "bus-off": dict(inject="link-down", fault="bus_down", reaction="quick_stop",
                        clear="link-up"),
        # Below the thresholds: 5 % of the drives' frames lost, never more than two of one COB-ID
        # in a row (a TPDO may miss missing_pdo_fault_count − 1 = 2 windows, a heartbeat two
        # periods). Unbounded 5 % loss trips them by chance (three in a row: 1.25e-4 a frame,
        # over 6 s about 0.2 of the rides), which is loss-20's case, not this one's.
        "loss-5": dict(inject=inject_sim("loss 0.05 max-run 2"), fault=None, clear="clear",
                       premise=heartbeats_outlast_lost(2)),
        # Either of the drive-link faults, whichever a drive misses first.
        # Whichever sees it first: a drive's TPDOs or heartbeat missed, or (in UML, whose late
        # answers add to the loss) the estimate's consistency with too few fresh cables.
        "loss-20": dict(inject=inject_sim("loss 0.2"), fault=("pdo_missing",
                                                              "drive_heartbeat_lost",
                                                              "estimator_residual",
                                                              "cable_redundancy_lost"),
                        reaction=("quick_stop", "controlled_stop"), clear="clear"),
        "encoder-jump": dict(inject=inject_sim("encoder-jump 2 40000"), fault="estimator_residual",
                             reaction="controlled_stop", clear="clear", recalibrate=True),
        # Stuck at a plausible reading (within every bound): the EKF's length-force consistency
        # names the cable.
        "force-stuck": dict(inject=inject_sim("force-stuck 4 1200"), fault="estimator_residual",
                            reaction="controlled_stop", clear="clear"),
        # Stuck beyond the machine's limit (within the load cell's range): the force bound.
        "force-beyond-limit": dict(inject=inject_sim("force-stuck 4 16000"),
                                   fault=("cable_force_out_of_bounds", "estimator_residual"),
                                   reaction=("mpc_stop", "controlled_stop"), clear="clear"),
        "force-out-of-range": dict(inject=inject_sim("force-stuck 4 25000"),
                                   fault="sensor_out_of_range", reaction="controlled_stop",
                                   clear="clear"),
        "reference-stops": dict(inject="stop-sender", fault=None),
        # From a second sender during the ride: the bad ones named by their class, the valid
        # ones (another sender's reference) refused as foreign_sender, not tracked.
        "reference-bad": dict(
            inject=lambda d, ride: send_datagrams(
                d, [datagram(1 << 40, [bad_f]), datagram((1 << 40) + 1, [huge_f]),
                    datagram(1, [REST]), datagram(2, [REST])] * 5),
            fault=None, rejected=("non_finite", "out_of_range", "foreign_sender")),
        "qp-failure": dict(inject=inject_ctl("--qp-failures", "10"), fault="qp_failure",
                           reaction="controlled_stop", clear=None,
                           before=inject_ctl("--qp-failures", "2")),
        "overrun": dict(inject=inject_ctl("--stall-us", "80000", "--stall-cycles",
                                          str((a.overrun_cycles or 3) + 3)),
                        fault="cycle_overrun", reaction="mpc_stop", clear=None,
                        before=inject_ctl("--stall-us", "120000")),
        "sigterm": dict(inject="sigterm", fault=None),
        "sigkill": dict(inject="sigkill", fault=None),
    }


def plant_record(path, t0, t1):
    """Rows of the emulator's record with t0 <= t <= t1, as dicts of floats."""
    rows = []
    with open(path) as f:
        header = f.readline().strip().split(",")
        for line in f:
            v = line.strip().split(",")
            if len(v) != len(header):
                continue
            t = float(v[0])
            if t0 <= t <= t1:
                rows.append(dict(zip(header, map(float, v))))
    return rows


def tensions(r):
    return [r["tension_%d" % i] for i in range(1, 9)]


def speed(r):
    return math.hypot(r["vx"], r["vy"], r["vz"])


def check_plant(rows, machine, rest_from=None, uml=False):
    """The plant's own record over `rows` (from the injection on), in three phases:
    - controlled (every drive in operation enabled): forces within the machine's limits, with the
      daemon's own tolerance daemon.safety.force_margin (the winches follow with a lag);
    - braked (from the first brake closing): the drums lock while the platform moves and the
      cables take the deceleration; the forces are then the locked lengths', not the
      controller's. Measured and reported, not asserted (braking from ~1 m/s can exceed
      cable_force_max and slacken a cable: docs/safety.md): the speed when braked, the peak and
      lowest force and how long a cable was slack;
    - at rest (from `rest_from`, when given): still, every cable taut (>= SLACK_N) and at most
      cable_force_max + force_margin.
    And the platform inside the machine's workspace throughout."""
    if not check(len(rows) > 10, "plant record covers the reaction (%d rows)" % len(rows)):
        return
    f_lo = machine["cable_force_min"] - machine["force_margin"]
    f_hi = machine["cable_force_max"] + machine["force_margin"]
    enabled = [all(int(r["state_%d" % i]) == 4 for i in range(1, 9)) for r in rows]
    t_brake = next((r["t"] for r, e in zip(rows, enabled) if not e), None)
    controlled = [tensions(r) for r in rows if t_brake is None or r["t"] < t_brake]
    if controlled:
        lo, hi = min(min(t) for t in controlled), max(max(t) for t in controlled)
        figures.update(lowest_force_N=lo, peak_force_N=hi)
        check_physics(f_lo <= lo and hi <= f_hi, "cable forces within [%g, %g] N while the drives "
              "control them: %.0f … %.0f N" % (f_lo, f_hi, lo, hi), uml)
    if t_brake is not None:
        braked = [r for r in rows if r["t"] >= t_brake]
        dt = rows[1]["t"] - rows[0]["t"]
        figures.update(brake_speed_m_s=speed(braked[0]),
                       braked_lowest_force_N=min(min(tensions(r)) for r in braked),
                       braked_peak_force_N=max(max(tensions(r)) for r in braked),
                       slack_s=dt * sum(1 for r in braked if min(tensions(r)) < SLACK_N))
        print("       braked from %.2f m/s: %.0f … %.0f N, a cable below %d N for %.3f s%s"
              % (figures["brake_speed_m_s"], figures["braked_lowest_force_N"],
                 figures["braked_peak_force_N"], SLACK_N, figures["slack_s"],
                 "  (above cable_force_max)" if figures["braked_peak_force_N"] >
                 machine["cable_force_max"] else ""))
    p0 = (rows[0]["x"], rows[0]["y"], rows[0]["z"])
    figures["excursion_m"] = max(math.dist(p0, (r["x"], r["y"], r["z"])) for r in rows)
    lo, hi = machine["workspace_min"], machine["workspace_max"]
    inside = all(lo[k] <= r[c] <= hi[k] for r in rows for k, c in enumerate("xyz"))
    check(inside, "platform inside the workspace %s … %s (excursion %.3f m)"
          % (lo, hi, figures["excursion_m"]))
    if rest_from is None:
        return
    tail = [r for r in rows if r["t"] >= rest_from]
    v = max((speed(r) for r in tail), default=float("inf"))
    w = max((math.hypot(r["wx"], r["wy"], r["wz"]) for r in tail), default=float("inf"))
    f = [x for r in tail for x in tensions(r)] or [float("nan")]
    figures.update(rest_speed_m_s=v, rest_rate_rad_s=w, rest_force_N=[min(f), max(f)])
    check_physics(v < 0.02 and w < 0.02,
                  "at rest at the end: |v| %.4f m/s, |ω| %.4f rad/s" % (v, w), uml)
    check_physics(SLACK_N <= min(f) and max(f) <= f_hi,
                  "at rest every cable taut: %.0f … %.0f N (within [%d, %g] N)"
                  % (min(f), max(f), SLACK_N, f_hi), uml)


def recover(d, sc, a):
    """Clears the cause, fault-reset, back to holding (enable when the reset leaves it off)."""
    if sc.get("clear") == "link-up":
        check(ip_link(a.iface, "up"), "ip link set %s up" % a.iface)
    elif sc.get("clear"):
        inject_sim(sc["clear"])(d, None)
    time.sleep(0.5)
    # Under UML a re-enable can meet one of its stalls (TPDOs late): a second attempt there.
    attempts = 3 if a.uml else 1
    for attempt in range(1, attempts + 1):
        r = d.ctl("fault-reset")
        s = d.wait_state({"holding", "disabled"}, 30)
        if s.get("state") == "disabled":
            d.ctl("enable")
            s = d.wait_state({"holding", "fault"}, 30)
        if s.get("state") == "holding" and s.get("fault") is None:
            break
        print("       recovery attempt %d: fault-reset %s, then %s, %s"
              % (attempt, r, s.get("state"), s.get("fault")))
        time.sleep(1.0)
    figures["recovery_attempts"] = attempt
    check(s.get("state") == "holding" and s.get("fault") is None,
          "recovered after fault-reset: holding, no fault (%s, %s; attempt %d)"
          % (s.get("state"), s.get("fault"), attempt))


def run(a, sc, d):
    ride = Ride(d, a)
    if a.while_holding:  # the platform held still: the fault's function, without a ride's physics
        s = d.wait_state({"holding", "fault"}, 30)
        if not check(s.get("state") == "holding", "daemon reaches holding (%s)" % s.get("state")):
            raise RuntimeError("no holding")
        time.sleep(1.0)
    else:
        ride.start()
    if sc.get("before"):  # the same hook below its threshold: counted, no fault
        s0 = d.status()
        sc["before"](d, ride)
        time.sleep(1.0)
        s1 = d.status()
        check(s1.get("state") == "running" and s1.get("fault") is None,
              "below the threshold: still running, no fault (%s)" % s1.get("state"))
        figures["below_threshold"] = {
            "fallbacks": s1["controller"]["fallbacks"] - s0["controller"]["fallbacks"],
            "overruns": s1["statistics"]["overruns"] - s0["statistics"]["overruns"]}
        print("       below the threshold: %s" % figures["below_threshold"])
    if sc.get("premise"):
        sc["premise"](d)
    s0 = d.status()
    t_inject = sim_time(d)
    cycle0 = s0["cycle"]
    figures["t_inject"] = t_inject
    inject = sc["inject"]
    if inject == "link-down":
        check(ip_link(a.iface, "down"), "ip link set %s down" % a.iface)
    elif inject == "stop-sender":
        ride.stop_sender()
    elif inject in ("sigterm", "sigkill"):
        d.daemon.send_signal(signal.SIGTERM if inject == "sigterm" else signal.SIGKILL)
    else:
        inject(d, ride)

    if inject in ("sigterm", "sigkill"):
        try:
            rc = d.daemon.wait(timeout=90)
        except subprocess.TimeoutExpired:
            rc = None
        ride.stop_sender()
        if inject == "sigterm":
            check(rc == 0, "SIGTERM mid-maneuver: exit status %s" % rc)
            summary = json.load(open(d.path("summary.json")))
            check(summary["status"]["state"] == "disabled", "final state disabled")
            figures["reaction"] = "fade out, back to neutral, disable at rest"
        else:
            check(rc == -signal.SIGKILL, "killed (%s)" % rc)
            figures["reaction"] = "drives' own master-heartbeat watchdog: quick stop"
        # The drives' own state from now on (the daemon is gone): not operation enabled.
        time.sleep(d.can["heartbeat_consumer_ms"] / 1000.0 + SETTLE_S)
        return (t_inject, sim_time(d), True)

    deadline = time.monotonic() + a.react_timeout
    s = d.status()
    if sc["fault"] is None:
        time.sleep(a.ride_after)
        s = d.status()
        check(s.get("fault") is None and s.get("state") == "running",
              "no fault, still running (%s, %s)" % (s.get("state"), s.get("fault")))
        if inject == "stop-sender":
            time.sleep(1.0)
            s = d.status()
            check(s["reference"]["stale"] and s["reference"]["gain"] < 1e-6,
                  "stale reference faded to neutral (gain %.3f, phase %s)"
                  % (s["reference"]["gain"], s["reference"]["phase"]))
            figures["reaction"] = "reference faded out (fade_time), platform to neutral"
        for cls in sc.get("rejected", ()):
            n = s["reference"]["input"]["rejected"][cls]
            check(n > 0, "rejected as %s: %d" % (cls, n))
        if sc.get("rejected"):
            figures["reaction"] = "datagrams rejected, ride continues"
        if inject != "stop-sender" and not sc.get("rejected"):
            figures["reaction"] = "ride continues"
        figures["pdo_warnings"] = s["estimator"]["warnings"]
        if sc.get("clear"):
            inject_sim(sc["clear"])(d, ride)
        ride.stop_sender()
        check(d.ctl("stop").get("ok"), "stop accepted")
        s = d.wait_state({"holding", "fault"}, 30)
        check(s.get("state") == "holding", "stop -> holding (%s)" % s.get("state"))
        window = (t_inject, sim_time(d), False)
    else:
        while time.monotonic() < deadline:
            s = d.status()
            if s.get("fault") is not None and s.get("state") == "fault":
                break
            time.sleep(0.1)
        fault = s.get("fault") or {}
        want = sc["fault"] if isinstance(sc["fault"], tuple) else (sc["fault"],)
        check(fault.get("cause") in want, "fault %s (got %s, source %s, code %s)"
              % (" or ".join(want), fault.get("cause"), fault.get("source"), fault.get("code")))
        reactions = sc["reaction"] if isinstance(sc["reaction"], tuple) else (sc["reaction"],)
        check(fault.get("reaction") in reactions,
              "reaction %s (got %s)" % (" or ".join(reactions), fault.get("reaction")))
        check(s.get("state") == "fault", "end state fault (%s)" % s.get("state"))
        if fault.get("cycle") is not None:
            figures["detection_s"] = (fault["cycle"] - cycle0) * 0.05
            figures["detection_cycles"] = fault["cycle"] - cycle0
        figures["fault"] = fault
        figures["reaction"] = fault.get("reaction")
        ride.stop_sender()
        time.sleep(SETTLE_S)
        window = (t_inject, sim_time(d), True)
        recover(d, sc, a)
    rc = d.terminate_daemon(90)
    check(rc == 0, "SIGTERM at the end: exit status %s" % rc)
    return window


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--fault", required=True, help="one of the scenarios of scenarios()")
    add_hil_arguments(ap)
    ap.add_argument("--ride-before", type=float, default=4.0,
                    help="s of the maneuver before the injection")
    ap.add_argument("--ride-after", type=float, default=6.0,
                    help="s the ride must go on after a disturbance that is not a fault")
    ap.add_argument("--while-holding", action="store_true",
                    help="inject while the platform is held still instead of mid-maneuver")
    ap.add_argument("--react-timeout", type=float, default=30.0,
                    help="s for the fault to be named and the platform to come to rest")
    a = ap.parse_args()
    table = scenarios(a)
    if a.fault not in table:
        print("fault_injection: unknown fault %s; one of: %s" % (a.fault, ", ".join(table)))
        return 2
    sc = table[a.fault]
    if sc["inject"] == "link-down" and not (a.iface or a.iface_from_env):
        print("fault_injection: %s needs a CAN interface (--iface)" % a.fault)
        return 2
    d = hil_session(a, fade_time=0.5, allow_fault_injection=True)
    cfg = a.config_dir
    machine = yaml.safe_load(open(os.path.join(cfg, "machine.yaml")))["machine"]
    daemon_cfg = yaml.safe_load(open(os.path.join(cfg, "daemon.yaml")))["daemon"]
    machine["force_margin"] = daemon_cfg["safety"]["force_margin"]
    os.chdir(d.out)
    print("fault %s on %s" % (a.fault, a.iface or "the unix link"))
    window = None
    try:
        check(d.start_simulator(), "cablecue-sim started")
        d.start_daemon()
        window = run(a, sc, d)
    except Exception as e:  # noqa: BLE001 - report and fail
        check(False, "exception: %r" % e)
    finally:
        if a.iface and sc["inject"] == "link-down":
            ip_link(a.iface, "up")
        d.close()
    # The emulator's record is complete once it exited.
    if window is not None:
        t0, t1, at_rest = window
        rows = plant_record(d.path("sim.csv"), t0, t1)
        check_plant(rows, machine, t1 - 1.0 if at_rest else None, a.uml)
        if sc["inject"] in ("sigterm", "sigkill") and rows:
            states = [int(rows[-1]["state_%d" % i]) for i in range(1, 9)]
            # 1-3: a disabled power state (SIGTERM); 5 quick stop active, 6/7 fault (SIGKILL).
            want = {1, 2, 3} if sc["inject"] == "sigterm" else {5, 6, 7}
            check(set(states) <= want, "emulated drives after %s: CiA 402 states %s"
                  % (sc["inject"].upper(), states))
            braked = [r["t"] for r in rows
                      if all(int(r["state_%d" % i]) != 4 for i in range(1, 9))]
            if braked:
                figures["drives_stopped_after_s"] = braked[0] - t0
    figures["fault_name"] = a.fault + (" (holding)" if a.while_holding else "")
    figures["link"] = ("%s under UML" % a.iface) if a.uml else (a.iface or "unix link")
    figures["failures"] = failures
    figures["uml_reported"] = uml_reported
    json.dump(figures, open(d.path("fault-check.json"), "w"), indent=2)
    if failures:
        print("--- daemon log ---")
        print(d.log()[-5000:])
    print("figures:", json.dumps({k: v for k, v in figures.items() if k != "failures"}))
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
