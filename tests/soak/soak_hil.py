#!/usr/bin/python3
"""Real-time HIL soak (issue 8): cablecued against cablecue-sim for MINUTES, riding the maneuver
again and again, with a fault injected in most rides and recovered from (fault-reset, enable),
in turn: the faults of the fault-injection suite that can be cleared (tests/hil/fault_injection.py
scenarios), and disturbances that are no fault (frame loss, the reference stream stopping).

Asserts, for every ride, the named fault and the recovery to holding (no stuck state); for the
whole run: no memory growth of the daemon or the emulator (VmRSS, from the end of the first
ride to the end, less than --rss-growth-kib), no cycle overrun on the host, no event dropped,
and a clean SIGTERM at the end. Writes OUT/soak-hil.json (docs/safety.md); exits 1 on a failed
check."""
import argparse
import json
import os
import sys
import time

import fault_injection as fi  # tests/hil: its scenarios and checks (on PYTHONPATH)
from cablecue_test.session import add_hil_arguments, hil_session
from soak_replay import vm_rss_kib

# The rides in turn: a scenario of fault_injection.scenarios(), or None for a ride to the end.
# CI's short soak (1.2 min) ends before the last two, which have their own tests
# (hil_fault_drive-unplugged, hil_fault_loss-5): an unplugged drive's quick stop timed to its
# watchdog, and 5 % frame loss, which in an earlier 15-min soak tripped the estimator's length
# residual in 1 of its rides (docs/safety.md, "Soak").
ROTATION = ["qp-failure", "heartbeat-loss", "encoder-jump", "pdo-missing", None, "force-stuck",
            "emcy", "reference-stops", "force-out-of-range", "drive-unplugged", "loss-5"]


def ride(d, a, name, sc):
    """One ride with `name`'s fault (or none); True when it ended back in holding, no fault."""
    r = fi.Ride(d, a)
    r.start()
    if sc is None or sc["fault"] is None:
        if sc is not None:
            inject = sc["inject"]
            if inject == "stop-sender":
                r.stop_sender()
            else:
                inject(d, r)
        time.sleep(a.ride_after)
        s = d.status()
        fi.check(s.get("state") == "running" and s.get("fault") is None,
                 "%s: still running, no fault (%s, %s)"
                 % (name or "ride", s.get("state"), s.get("fault")))
        if sc is not None and sc.get("clear"):
            fi.inject_sim(sc["clear"])(d, r)
        r.stop_sender()
        if s.get("state") != "running":
            # An unexpected fault (counted as failed above): recover and go on, so that the rest
            # of the soak still shows whether the daemon gets stuck.
            time.sleep(2.0)
            fi.recover(d, {"clear": None}, a)
            return False
        fi.check(d.ctl("stop").get("ok"), "stop accepted")
        s = d.wait_state({"holding", "fault"}, 30)
        return fi.check(s.get("state") == "holding" and s.get("fault") is None,
                        "%s: stop -> holding (%s)" % (name or "ride", s.get("state")))
    sc["inject"](d, r)
    s = d.wait_state({"fault"}, a.react_timeout)
    fault = s.get("fault") or {}
    want = sc["fault"] if isinstance(sc["fault"], tuple) else (sc["fault"],)
    fi.check(fault.get("cause") in want, "%s: fault %s (got %s, reaction %s)"
             % (name, " or ".join(want), fault.get("cause"), fault.get("reaction")))
    r.stop_sender()
    time.sleep(2.0)
    fi.recover(d, sc, a)
    s = d.status()
    return s.get("state") == "holding" and s.get("fault") is None


def main():
    ap = argparse.ArgumentParser()
    add_hil_arguments(ap)
    ap.add_argument("--minutes", type=float, default=15.0)
    ap.add_argument("--ride-before", type=float, default=5.0)
    ap.add_argument("--ride-after", type=float, default=5.0)
    ap.add_argument("--react-timeout", type=float, default=30.0)
    ap.add_argument("--rss-growth-kib", type=int, default=1024)
    a = ap.parse_args()
    table = fi.scenarios(a)
    d = hil_session(a, fade_time=0.5, allow_fault_injection=True)
    os.chdir(d.out)
    print("soak-hil: %.0f min on %s" % (a.minutes, a.iface or "the unix link"), flush=True)
    rides, stuck, failed, samples = [], 0, 0, []  # samples: (s, daemon KiB, emulator KiB)
    t0 = time.monotonic()
    status = {}
    rc = None
    try:
        fi.check(d.start_simulator(), "cablecue-sim started")
        d.start_daemon()
        i = 0
        while time.monotonic() - t0 < a.minutes * 60.0:
            name = ROTATION[i % len(ROTATION)]
            i += 1
            t_ride = time.monotonic() - t0
            ok = ride(d, a, name, table[name] if name else None)
            rides.append({"t_s": round(t_ride, 1), "ride": name or "none", "ok": ok})
            if not ok:
                failed += 1
                print("       ride %d (%s) failed" % (i, name), flush=True)
                if d.status().get("state") != "holding":
                    stuck += 1
                    break  # stuck: the remaining rides would only repeat it
            samples.append((time.monotonic() - t0, vm_rss_kib(d.daemon.pid),
                            vm_rss_kib(d.sim.pid)))
            print("       %5.0f s: ride %d (%s) %s, VmRSS daemon %s KiB, emulator %s KiB"
                  % (samples[-1][0], i, name or "none", "ok" if ok else "FAILED",
                     samples[-1][1], samples[-1][2]), flush=True)
        status = d.status()
        rc = d.terminate_daemon(90)
    except Exception as e:  # noqa: BLE001 - report and fail
        fi.check(False, "exception: %r" % e)
    finally:
        d.close()
    elapsed = time.monotonic() - t0
    fi.check(rc == 0, "SIGTERM at the end: exit status %s" % rc)
    fi.check(stuck == 0 and rides, "no stuck state: every ride ended back in holding (%d rides)"
             % len(rides))
    fi.check(failed == 0, "every ride as expected: %d of %d" % (len(rides) - failed, len(rides)))
    faults = sum(1 for r in rides if r["ride"] != "none" and table[r["ride"]]["fault"])
    figures = {"minutes": elapsed / 60.0, "rides": len(rides), "rides_failed": failed,
               "faults_injected": faults,
               "rides_detail": rides}
    if len(samples) >= 2:
        for k, who in ((1, "daemon"), (2, "emulator")):
            v = [s[k] for s in samples if s[k] is not None]
            growth = max(v) - v[0]
            figures[who + "_rss_kib"] = {"first": v[0], "last": v[-1], "max": max(v),
                                         "growth": growth}
            fi.check(growth < a.rss_growth_kib, "no memory growth of the %s: VmRSS %d KiB after "
                     "the first ride, at most %d KiB (growth %d < %d KiB)"
                     % (who, v[0], max(v), growth, a.rss_growth_kib))
    st = status.get("statistics", {})
    figures["statistics"] = st
    figures["events_dropped"] = status.get("events_dropped")
    fi.check(st.get("overruns") == 0, "no overrun on the host: %s of %s cycles"
             % (st.get("overruns"), st.get("cycles")))
    fi.check(status.get("events_dropped") == 0,
             "no event dropped: %s" % status.get("events_dropped"))
    figures["failures"] = fi.failures
    with open(os.path.join(a.out, "soak-hil.json"), "w") as f:
        json.dump(figures, f, indent=1)
    print("soak-hil: %.1f min, %d rides, %d faults injected and recovered from, %d failed checks"
          % (elapsed / 60.0, len(rides), faults, len(fi.failures)))
    return 1 if fi.failures else 0


if __name__ == "__main__":
    sys.exit(main())
