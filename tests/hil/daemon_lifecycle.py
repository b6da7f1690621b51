#!/usr/bin/python3
"""HIL test of cablecued (issue 6): the real daemon against cablecue-sim's emulated drives, on a
CAN interface (vcan, natively or under UML) or on the unix link (hosts without kernel CAN).

Life cycle: start -> holding -> running a maneuver sent over UDP by cablecue-send -> stop ->
holding; reload with new weights (SIGHUP) takes effect, an invalid file is rejected and changes
nothing; every rejection class of docs/interfaces.md, random bytes and a flood of 10 000
datagrams/s are counted and leave the cycle undisturbed; running again on the example sender
tools/send_reference.py; SIGTERM -> drives disabled, exit 0. The tracking RMS is
compared with cablecue-replay on the same maneuver (drives plant) when --replay-json is given.

Writes OUT/daemon-check.json with every figure; exits 1 on the first failed check list."""
import argparse
import json
import os
import random
import re
import signal
import socket
import subprocess
import sys
import time

import yaml

import send_reference
from cablecue_test.checks import Checks
from cablecue_test.datagram import REST, bad_datagrams, datagram
from cablecue_test.session import add_hil_arguments, hil_session

check = Checks()
failures = check.failures


def write_yaml(path, document):
    with open(path, "w") as f:
        yaml.safe_dump(document, f, sort_keys=False)


def main():
    ap = argparse.ArgumentParser()
    add_hil_arguments(ap)  # --uml: the flood is a burst from this script, the watchdog may
    # see UML's stalls
    ap.add_argument("--replay-json", help="cablecue-replay summary of the same maneuver")
    ap.add_argument("--tolerance", type=float, default=0.2)
    a = ap.parse_args()
    if a.replay_json:
        a.replay_json = os.path.abspath(a.replay_json)
    d = hil_session(a, fade_time=0.5)
    duration = max(float(l.split(",")[0]) for l in open(a.maneuver)
                   if l[:1].isdigit() or l[:1] == "-")
    os.chdir(d.out)
    check(d.start_simulator(), "cablecue-sim started")
    t_start = time.monotonic()
    d.start_daemon(notify=True, watchdog_usec=1000000, umask=0)
    dmn = d.daemon
    figures = {}
    try:
        s = d.wait_state({"holding", "fault"}, 30)
        if not check(s.get("state") == "holding", "daemon reaches holding (got %s)" % s.get("state")):
            raise RuntimeError("no holding")
        check(s["estimator"]["calibrated"], "encoders calibrated")
        mode = os.stat(d.sock).st_mode & 0o777
        check(mode & 0o007 == 0, "command socket mode %o under umask 0: nothing for others" % mode)
        t_holding = time.monotonic()
        # The status shows holding as the cycle publishes it; READY=1 comes from the monitor
        # thread when it has read the transition: wait the 0.5 s the check allows for it.
        ready = d.notified("READY=1")
        while not ready and time.monotonic() < t_holding + 0.5:
            time.sleep(0.02)
            ready = d.notified("READY=1")
        check(len(ready) >= 1 and ready[0] <= t_holding + 0.5,
              "sd_notify READY=1 once holding (%.2f s after start)"
              % ((ready[0] - t_start) if ready else -1))

        # Run a maneuver sent over UDP, as a vehicle simulation would.
        r = d.ctl("start")
        check(r.get("ok"), "start accepted: %s" % r)
        send = d.send(a.maneuver)
        check(send.returncode == 0, "cablecue-send streamed the maneuver: " + send.stderr.strip())
        s = d.status()
        check(s.get("state") == "running", "still running after the maneuver (%s)" % s.get("state"))
        figures["tracking"] = s["tracking"]
        r = d.ctl("stop")
        check(r.get("ok"), "stop accepted")
        s = d.wait_state({"holding", "fault"}, 20)
        check(s.get("state") == "holding", "stop -> holding (got %s)" % s.get("state"))
        inputs = s["reference"]["input"]
        figures["reference_input"] = inputs
        check(inputs["accepted"] > 0.9 * send.stderr.count("\n") or inputs["accepted"] > 100,
              "datagrams accepted: %d" % inputs["accepted"])

        # Tracking against the offline replay of the same maneuver (drives plant).
        t = figures["tracking"]
        if a.replay_json:
            rep = json.load(open(a.replay_json))["rms"]
            figures["replay_rms"] = rep
            ratio = t["e_y"] / rep["e_y"] if rep["e_y"] > 0 else float("inf")
            figures["e_y_ratio"] = ratio
            check(abs(ratio - 1.0) <= a.tolerance,
                  "tracking e_y %.3f within %d %% of the replay's %.3f (ratio %.3f; e_f %.3f vs "
                  "%.3f, e_omega %.4f vs %.4f)" % (t["e_y"], 100 * a.tolerance, rep["e_y"], ratio,
                                                   t["e_f"], rep["e_f"], t["e_omega"],
                                                   rep["e_omega"]))

        # SIGHUP with new weights: in effect at once (the next cycle).
        with open("controller.yaml") as f:
            ctrl = f.read()
        controller = yaml.safe_load(ctrl)
        check(controller["controller"]["output_weight"] == [1, 1, 1, 100, 100, 100],
              "controller.yaml has the shipped output_weight")
        controller["controller"]["output_weight"] = [2, 2, 2, 50, 50, 50]
        write_yaml("controller.yaml", controller)
        c0 = d.status()["cycle"]
        dmn.send_signal(signal.SIGHUP)
        s = {}
        for _ in range(100):
            s = d.status()
            if s["controller"]["weights"]["output_weight"] == [2, 2, 2, 50, 50, 50]:
                break
            time.sleep(0.02)
        w_ok = s["controller"]["weights"]["output_weight"] == [2.0, 2.0, 2.0, 50.0, 50.0, 50.0]
        figures["reload_status_cycles"] = s["cycle"] - c0
        check(w_ok, "SIGHUP: new output weights in status %d cycles after the signal was sent"
              % (s["cycle"] - c0))
        # Parsed off the cycle; taken at the next cycle boundary once handed over.
        m = d.wait_log(r"applied in cycle (\d+) \(posted after cycle (\d+)\)")
        if check(m is not None, "the reload names the cycle that applied it"):
            lag = int(m.group(1)) - int(m.group(2))
            figures["reload_handover_cycles"] = lag
            check(0 <= lag <= 1, "SIGHUP: applied %d cycle(s) after the hand-over" % lag)
        # An invalid file: rejected, nothing changes, the daemon keeps running.
        controller["controller"]["output_weight"] = [2, 2, -1, 50, 50]
        write_yaml("controller.yaml", controller)
        dmn.send_signal(signal.SIGHUP)
        time.sleep(1.0)
        s = d.status()
        check(dmn.poll() is None and s.get("state") == "holding",
              "invalid reload: daemon still holding")
        check(s["controller"]["weights"]["output_weight"] == [2.0, 2.0, 2.0, 50.0, 50.0, 50.0],
              "invalid reload: weights unchanged")
        check(d.wait_log(r"reload rejected[^\n]*\n[^\n]*controller\.output_weight") is not None,
              "invalid reload: the error names controller.output_weight")
        r = d.ctl("reload")
        check(not r.get("ok") and "controller.output_weight" in r.get("error", ""),
              "cablecuectl reload reports the same error")
        with open("controller.yaml", "w") as f:
            f.write(ctrl)  # the shipped file again, as it was
        r = d.ctl("reload")
        check(r.get("ok"), "reload of the shipped weights accepted")

        # Bad datagrams: each class counted; random bytes; a flood. The cycle is undisturbed.
        before = d.status()
        u = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        dest = ("127.0.0.1", a.port)
        u.sendto(datagram(2 * 10**9, [REST]), dest)  # accepted: this sender's sequence is set
        time.sleep(0.02)
        for name, data in bad_datagrams(10**9).items():
            u.sendto(data, dest)
            time.sleep(0.02)
        rng = random.Random(7)
        for _ in range(200):
            u.sendto(bytes(rng.randrange(256) for _ in range(rng.randrange(1, 400))), dest)
        time.sleep(0.3)
        mid = d.status()
        rej = mid["reference"]["input"]["rejected"]
        rej0 = before["reference"]["input"]["rejected"]
        for name in bad_datagrams(0):
            check(rej.get(name, 0) > rej0.get(name, 0), "rejection class %s counted" % name)
        # The flood: cablecue-send at 10 000 datagrams/s for the last second of the maneuver
        # (under UML, whose sleeps take milliseconds, as fast as this script can for 1 s).
        t0 = time.monotonic()
        if a.uml:
            sent, payload = 0, datagram(5 * 10**9, [REST])
            while time.monotonic() - t0 < 1.0:
                for _ in range(50):
                    u.sendto(payload, dest)
                sent += 50
        else:
            flood = d.send(a.maneuver, "--rate-hz", "10000", "--start", "%.3f" % (duration - 1.0))
            m = re.search(r"(\d+) datagrams", flood.stderr)
            sent = int(m.group(1)) if m else 0
        flood_s = time.monotonic() - t0
        figures["flood_rate_hz"] = sent / flood_s
        time.sleep(0.3)
        after = d.status()
        cnt = after["reference"]["input"]
        figures["flood"] = {"sent": sent, "counters": cnt}
        handled = cnt["received"] - mid["reference"]["input"]["received"]
        # Python and the sender under UML manage fewer system calls per second than the host.
        check(sent / flood_s >= (300.0 if a.uml else 8000.0),
              "flood: %d datagrams in %.2f s (%.0f/s)" % (sent, flood_s, sent / flood_s))
        check(cnt["rate_limited"] > mid["reference"]["input"]["rate_limited"],
              "flood: rate limit counted (%d received, %d rate-limited)"
              % (handled, cnt["rate_limited"]))
        st0, st1 = before["statistics"], after["statistics"]
        check(st1["overruns"] == st0["overruns"], "no overrun during the bad input (%d -> %d)"
              % (st0["overruns"], st1["overruns"]))
        check(after["state"] == "holding" and after["fault"] is None,
              "still holding, no fault after the bad input")

        # set-weights through cablecuectl: in effect at once; back to the shipped ones.
        r = d.ctl("set-weights", "--output-weight", "3,3,3,100,100,100")
        s = d.status()
        check(r.get("ok") and s["controller"]["weights"]["output_weight"][0] == 3.0,
              "cablecuectl set-weights took effect: %s" % s["controller"]["weights"]["output_weight"])
        r = d.ctl("set-weights", "--input-weight", "0,1,1,1,1,1,1,1")
        check(not r.get("ok"), "set-weights with a zero input weight refused: %s" % r.get("error"))
        d.ctl("set-weights", "--output-weight", "1,1,1,100,100,100")

        # park: to the park pose, then disabled; enable again: holding.
        r = d.ctl("park")
        check(r.get("ok"), "park accepted")
        s = d.wait_state({"disabled", "fault"}, 40)
        pos = s["estimator"]["state"][:3]
        figures["park_position"] = pos
        check(s.get("state") == "disabled", "park -> disabled (got %s, at %s)" % (s.get("state"), pos))
        r = d.ctl("enable")
        s = d.wait_state({"holding", "fault"}, 20)
        check(s.get("state") == "holding", "enable after park -> holding (%s)" % s.get("state"))
        start = d.ctl("start")
        check(start.get("ok"), "start again")
        # The example sender of docs/interfaces.md drives the daemon: 1.5 s of the maneuver.
        accepted = d.status()["reference"]["input"]["accepted"]
        py = subprocess.Popen([sys.executable, send_reference.__file__, a.maneuver,
                               "--port", str(a.port), "--duration", "1.5"],
                              stderr=subprocess.PIPE, text=True)
        # Wait on the daemon's answer, not on time: under UML the interpreter alone can take
        # longer than a second to start, so poll while the sender runs.
        s = d.status()
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline:
            s = d.status()
            if s.get("state") == "running" and not s["reference"]["stale"]:
                break
            if py.poll() is not None:
                break
            time.sleep(0.05)
        check(s.get("state") == "running" and not s["reference"]["stale"],
              "tools/send_reference.py: running on its reference (phase %s, stale %s)"
              % (s["reference"].get("phase"), s["reference"].get("stale")))
        err = py.communicate(timeout=30)[1]
        m = re.search(r"(\d+) datagrams", err)
        sent = int(m.group(1)) if m else 0
        got = d.status()["reference"]["input"]["accepted"] - accepted
        check(py.returncode == 0 and sent >= 25 and got == sent,
              "tools/send_reference.py: %d datagrams sent, %d accepted (%s)"
              % (sent, got, err.strip()))

        # The watchdog: WATCHDOG=1 at least every 0.5 s of the 1 s WATCHDOG_USEC.
        pings = d.notified("WATCHDOG=1")
        gaps = [b - a for a, b in zip(pings, pings[1:])]
        figures["watchdog_pings"] = len(pings)
        check(len(pings) >= 10 and max(gaps) < (2.5 if a.uml else 0.9),
              "WATCHDOG=1: %d pings, largest gap %.2f s" % (len(pings), max(gaps) if gaps else -1))
        check(len(d.notified("RELOADING=1")) >= 3, "RELOADING=1 around each reload")

        # SIGTERM mid-run: fade out, back to neutral, drives disabled, exit 0.
        rc = d.terminate_daemon(60)
        check(rc == 0, "SIGTERM: cablecued exited with %s" % rc)
        summary = json.load(open("summary.json"))
        figures["summary"] = summary["statistics"]
        figures["final_state"] = summary["status"]["state"]
        check(summary["status"]["state"] == "disabled", "final state disabled")
        powers = {x["power"] for x in summary["status"]["drives"]}
        check(powers <= {"switch on disabled", "ready to switch on", "switched on"},
              "every drive reports a disabled power state: %s" % sorted(powers))
        check(len(d.notified("STOPPING=1")) == 1, "STOPPING=1 on SIGTERM")

    except Exception as e:  # noqa: BLE001 - report and fail
        check(False, "exception: %r" % e)
    finally:
        d.close()
    # The emulator's own record (complete once it exited): at the end every drive is below
    # operation enabled (CiA 402 states 1 switch on disabled, 2 ready to switch on, 3 switched on).
    try:
        with open(d.path("sim.csv")) as f:
            header = f.readline().strip().split(",")
            last = f.readlines()[-1].strip().split(",")
        states = [int(float(last[header.index("state_%d" % i)])) for i in range(1, 9)]
        check(all(1 <= x <= 3 for x in states), "emulated drives disabled at the end: %s" % states)
    except (OSError, IndexError, ValueError) as e:
        check(False, "emulator record unreadable: %r" % e)
    # Started with umask 0: still nothing it wrote is accessible to others.
    written = [os.path.join(root, n) for root, _, names in os.walk(d.path("telemetry"))
               for n in names] + [d.path("summary.json")]
    open_to_others = ["%s %o" % (p, os.stat(p).st_mode & 0o777) for p in written
                      if os.stat(p).st_mode & 0o007]
    check(len(written) > 1 and not open_to_others,
          "%d files the daemon wrote under umask 0, none accessible to others %s"
          % (len(written), open_to_others))
    figures["failures"] = failures
    json.dump(figures, open("daemon-check.json", "w"), indent=2)
    print("--- daemon log ---")
    print(d.log()[-6000:])
    print("figures:", json.dumps({k: figures[k] for k in figures if k != "flood"}, indent=1)[:3000])
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
