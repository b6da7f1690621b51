#!/usr/bin/python3
"""HIL test of the reference input's defences against other local processes (docs/security.md,
docs/interfaces.md "Senders and the run's session"): cablecued against cablecue-sim on the unix
link, the same maneuver ridden in separate sessions (a fresh emulator and daemon each), streamed
by cablecue-send as a vehicle simulation would:

1. undisturbed: the baseline;
2. disturbed: during the ride a second local sender (another port, higher sequence numbers, a
   valid reference of its own) and a flood of garbage datagrams at 10 000/s from a third. Checked:
   the run's reference stays fresh and tracked (no stale transition, the shaper tracking
   throughout), the second sender refused as foreign_sender and the flood rate-limited on its own
   budget, both counted in status per sender, and the ride's e_y within --tolerance (2 %) of
   the undisturbed ride's;
3. authenticated: `daemon.reference.authentication` on, cablecue-send signing (version 2), its
   datagrams relayed to the daemon through a socket of this script, which keeps copies as an
   eavesdropper on the loopback would; from another socket the script sends, throughout the ride,
   unsigned (version 1) datagrams, captured ones with one byte changed, captured ones replayed
   at once (their sequence is old) and captured ones replayed 1.5 s later (outside the 1 s
   window). Checked: each kind rejected and counted under its class (unauthenticated, bad_mac,
   old_sequence, outside_time_window), the ride as fresh and tracked as ever, e_y within
   --tolerance of the undisturbed ride's.

Under CABLECUE_HIL_SANITIZED=1 (tools/run-tests' ASan+UBSan stage) the daemon and the emulator
run several times slower: the disturbed and authenticated rides only, with the wider TPDO window
and watchdogs of daemon-test, every check but e_y and overruns (timing and tracking are measured
in the Release build).

Writes OUT/reference-session-check.json with every figure; exits 1 when a check failed."""
import argparse
import collections
import json
import os
import socket
import subprocess
import sys
import threading
import time

from cablecue_test.checks import Checks
from cablecue_test.datagram import datagram
from cablecue_test.session import add_hil_arguments, hil_session
from send_reference import sign_datagram

KEY_ID = 7

check = Checks()


class Senders:
    """Threads that send until stop()."""

    def __init__(self, *targets):
        self.stop_event = threading.Event()
        self.threads = [threading.Thread(target=t, daemon=True) for t in targets]

    def start(self):
        for t in self.threads:
            t.start()

    def stop(self):
        self.stop_event.set()
        for t in self.threads:
            t.join(5)


class Disturbance(Senders):
    """The second sender and the flood, each on its own socket and thread."""

    def __init__(self, port, flood_hz):
        self.dest = ("127.0.0.1", port)
        self.flood_hz = flood_hz
        self.sent = {"second_sender": 0, "flood": 0}
        Senders.__init__(self, self._second_sender, self._flood)

    def _second_sender(self):
        # A valid reference far from the maneuver's (2 m/s² sideways, a slow yaw), sequence
        # numbers far above the run's sender's, at the controller's rate.
        u = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        seq = 10 ** 9
        while not self.stop_event.wait(0.05):
            seq += 1
            u.sendto(datagram(seq, [(0.0, 2.0, -9.81, 0.0, 0.0, 0.2)]), self.dest)
            self.sent["second_sender"] += 1

    def _flood(self):
        # Garbage (no magic) paced in batches of 100 to flood_hz.
        u = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        junk = bytes(range(64))
        t0 = time.monotonic()
        n = 0
        while not self.stop_event.is_set():
            for _ in range(100):
                try:
                    u.sendto(junk, self.dest)
                except OSError:  # a full socket buffer: the kernel drops, we go on
                    pass
            n += 100
            self.sent["flood"] = n
            ahead = t0 + n / self.flood_hz - time.monotonic()
            if ahead > 0:
                time.sleep(ahead)
        self.elapsed = time.monotonic() - t0


class Eavesdropper(Senders):
    """Relays the run's sender's datagrams to the daemon from one socket (so the relay is the
    run's sender) and keeps copies; from another socket, every 50 ms, sends one bad datagram of
    each kind in turn: unsigned, a copy with one byte changed, the newest copy again, a copy
    older than 1.5 s again."""
    KINDS = ("unauthenticated", "bad_mac", "old_sequence", "outside_time_window")

    def __init__(self, daemon_port):
        self.dest = ("127.0.0.1", daemon_port)
        self.inbound = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.inbound.bind(("127.0.0.1", 0))
        self.inbound.settimeout(0.05)
        self.port = self.inbound.getsockname()[1]
        self.outbound = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.copies = collections.deque(maxlen=200)  # (time received, bytes)
        self.sent = {k: 0 for k in self.KINDS}
        self.relayed = 0
        self.armed = threading.Event()  # set once the ride's counts before the attack are read
        Senders.__init__(self, self._relay, self._attack)
        self.start()

    def _relay(self):
        while not self.stop_event.is_set():
            try:
                data = self.inbound.recv(65536)
            except socket.timeout:
                continue
            self.outbound.sendto(data, self.dest)
            self.relayed += 1
            self.copies.append((time.monotonic(), data))

    def _attack(self):
        u = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        k = 0
        while not self.armed.is_set():
            if self.stop_event.wait(0.01):
                return
        while not self.stop_event.wait(0.05):
            if not self.copies:
                continue
            kind = self.KINDS[k % len(self.KINDS)]
            now, newest = time.monotonic(), self.copies[-1][1]
            if kind == "unauthenticated":
                data = datagram(10 ** 9 + k, [(0.0, 2.0, -9.81, 0.0, 0.0, 0.2)])
            elif kind == "bad_mac":
                data = bytearray(newest)
                data[40] ^= 0x10  # f_x of the first sample
                data = bytes(data)
            elif kind == "old_sequence":
                data = newest
            else:
                old = [c for t, c in self.copies if now - t >= 1.5]
                if not old:
                    k += 1
                    continue
                data = old[-1]
            u.sendto(data, self.dest)
            self.sent[kind] += 1
            k += 1


def ride(a, name, disturb, authenticated=False):
    """One ride in a fresh session; its figures."""
    a.out = os.path.join(a.base_out, name)
    overrides = {}
    key_file = os.path.join(a.out, "reference.key")
    if authenticated:
        os.makedirs(a.out, exist_ok=True)
        fd = os.open(key_file, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        os.write(fd, (os.urandom(32).hex() + "\n").encode())
        os.close(fd)
        overrides = {"authentication": {"enabled": True, "key_file": key_file,
                                        "key_id": KEY_ID, "time_window_s": 1.0}}
    d = hil_session(a, reference_overrides=overrides)
    figures = {"name": name}
    check(d.start_simulator(), "%s: cablecue-sim started" % name)
    d.start_daemon()
    disturbance = None
    eavesdropper = None
    try:
        s = d.wait_state({"holding", "fault"}, 30)
        if not check(s.get("state") == "holding", "%s: holding (%s)" % (name, s.get("state"))):
            return None
        if name == "undisturbed":
            # Root holds every role, but fault injection is off (the shipped default).
            r = d.ctl("inject", "--qp-failures", "1")
            check(not r.get("ok") and "fault injection is off" in r.get("error", ""),
                  "%s: inject refused with fault injection off: %s" % (name, r.get("error")))
        check(d.ctl("start").get("ok"), "%s: start accepted" % name)
        t_start = time.monotonic()
        send = [os.path.join(a.bindir, "cablecue-send"), "--port", str(a.port)]
        if authenticated:
            eavesdropper = Eavesdropper(a.port)
            send = [os.path.join(a.bindir, "cablecue-send"), "--port", str(eavesdropper.port),
                    "--key-file", key_file, "--key-id", str(KEY_ID)]
        sender = subprocess.Popen(send + ["--start", str(a.start), a.maneuver],
                                  stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        # The run's sender is the first valid one after start: cablecue-send's.
        s = {}
        while time.monotonic() - t_start < 5.0:
            s = d.status()
            if s["reference"]["input"]["session"]["sender"] is not None:
                break
            time.sleep(0.02)
        owner = s["reference"]["input"]["session"]["sender"]
        figures["session_sender"] = owner
        check(owner is not None, "%s: the run's reference is cablecue-send's (%s)" % (name, owner))
        before = s["reference"]["input"]
        if eavesdropper is not None:
            eavesdropper.armed.set()
        if disturb:
            disturbance = Disturbance(a.port, a.flood_hz)
            disturbance.start()
        # Status while the maneuver streams: the reference phase and the stale count.
        samples = []
        while sender.poll() is None:
            s = d.status()
            if "reference" in s:
                samples.append((time.monotonic() - t_start, s["reference"]["phase"],
                                s["reference"]["input"]["stale_events"], s.get("state")))
            time.sleep(0.25)
        t_end = time.monotonic() - t_start
        err = sender.stderr.read()
        check(sender.returncode == 0, "%s: cablecue-send streamed the maneuver (%s)"
              % (name, err.strip()))
        # Stop sending first, let the receiver count what is queued, then read the counts.
        if disturbance is not None:
            disturbance.stop()
        if eavesdropper is not None:
            eavesdropper.stop()
        time.sleep(0.3)
        during = d.status()["reference"]["input"]
        if eavesdropper is not None:
            figures["relayed"] = eavesdropper.relayed
            figures["bad_sent"] = dict(eavesdropper.sent)
            figures["bad_counted"] = {}
            for kind, n in eavesdropper.sent.items():
                counted = during["rejected"][kind] - before["rejected"][kind]
                figures["bad_counted"][kind] = counted
                check(n >= 20 and counted == n, "%s: %d of %d %s datagrams rejected as %s"
                      % (name, counted, n, kind, kind))
            check(during["accepted"] - before["accepted"] >= 0.95 * eavesdropper.relayed - 5,
                  "%s: the relayed signed stream accepted (%d of %d)"
                  % (name, during["accepted"] - before["accepted"], eavesdropper.relayed))
        # After the fade-in (fade_time 2 s shipped) and before the stream's end.
        steady = [x for x in samples if 3.0 <= x[0] <= t_end - 0.5]
        figures["status_samples"] = len(steady)
        check(len(steady) >= 10, "%s: %d status samples during the ride" % (name, len(steady)))
        check(all(x[1] == "tracking" and x[3] == "running" for x in steady),
              "%s: running and tracking throughout (phases seen: %s)"
              % (name, sorted({x[1] for x in steady})))
        stale = steady[-1][2] - steady[0][2] if steady else -1
        figures["stale_events_during"] = stale
        check(stale == 0, "%s: no stale transition during the ride (%d)" % (name, stale))
        check(d.ctl("stop").get("ok"), "%s: stop accepted" % name)
        s = d.wait_state({"holding", "fault"}, 20)
        check(s.get("state") == "holding" and s.get("fault") is None,
              "%s: stop -> holding, no fault (%s)" % (name, s.get("state")))
        figures["tracking"] = s["tracking"]
        inputs = s["reference"]["input"]
        figures["input"] = {k: inputs[k] for k in ("received", "accepted", "rate_limited",
                                                   "stale_events", "rejected", "senders")}
        figures["overruns"] = s["statistics"]["overruns"]
        if not a.sanitized:
            check(s["statistics"]["overruns"] == 0, "%s: no overrun" % name)
        if disturbance is not None:
            sent = disturbance.sent
            figures["sent"] = dict(sent)
            figures["flood_rate_hz"] = sent["flood"] / disturbance.elapsed
            check(figures["flood_rate_hz"] >= 0.9 * a.flood_hz,
                  "%s: the flood at %.0f datagrams/s" % (name, figures["flood_rate_hz"]))
            foreign = during["rejected"]["foreign_sender"] - before["rejected"]["foreign_sender"]
            figures["foreign_sender"] = foreign
            check(foreign >= 0.9 * sent["second_sender"],
                  "%s: the second sender refused as foreign_sender: %d of %d sent"
                  % (name, foreign, sent["second_sender"]))
            limited = during["rate_limited"] - before["rate_limited"]
            garbage = during["rejected"]["bad_magic"] - before["rejected"]["bad_magic"]
            figures["flood_counted"] = {"rate_limited": limited, "bad_magic": garbage}
            check(limited > 0.8 * sent["flood"],
                  "%s: the flood rate-limited on its own budget: %d of %d (%d parsed: bad_magic)"
                  % (name, limited, sent["flood"], garbage))
            rows = {r["sender"]: r for r in during["senders"]}
            check(during["session"]["sender"] == owner and owner in rows and
                  rows[owner]["rate_limited"] == 0 and rows[owner]["rejected"] == 0,
                  "%s: the run's sender %s kept the session, never rate-limited or rejected (%s)"
                  % (name, owner, rows.get(owner)))
            flooder = max(during["senders"], key=lambda r: r["rate_limited"])
            check(flooder["sender"] != owner and flooder["rate_limited"] == limited,
                  "%s: status names the flood's sender %s with its %d rate-limited"
                  % (name, flooder["sender"], flooder["rate_limited"]))
        rc = d.terminate_daemon()
        check(rc == 0, "%s: SIGTERM -> exit 0 (%s)" % (name, rc))
        return figures
    finally:
        if disturbance is not None:
            disturbance.stop()
        if eavesdropper is not None:
            eavesdropper.stop()
        d.close()


def main():
    ap = argparse.ArgumentParser()
    add_hil_arguments(ap)
    ap.add_argument("--start", type=float, default=10.0, help="seconds into the maneuver")
    ap.add_argument("--flood-hz", type=float, default=10000.0)
    ap.add_argument("--tolerance", type=float, default=0.02)
    ap.add_argument("--rides", default="undisturbed,disturbed,authenticated")
    a = ap.parse_args()
    a.sanitized = os.environ.get("CABLECUE_HIL_SANITIZED", "0") == "1"
    if a.sanitized:
        a.rides = ",".join(r for r in a.rides.split(",") if r != "undisturbed")
        a.window_us, a.missing_pdo_cycles, a.overrun_cycles = 35000, 10, 10
        print("sanitized build: no undisturbed ride, e_y and overruns in the Release build only")
    a.base_out = os.path.abspath(a.out)
    os.makedirs(a.base_out, exist_ok=True)
    figures = {}
    for name in a.rides.split(","):
        figures[name] = ride(a, name, disturb=name.startswith("disturbed"),
                             authenticated=name.startswith("authenticated"))
    base = figures.get("undisturbed")
    for name, f in figures.items():
        if name == "undisturbed" or f is None or base is None:
            continue
        ratio = f["tracking"]["e_y"] / base["tracking"]["e_y"]
        f["e_y_ratio"] = ratio
        check(abs(ratio - 1.0) <= a.tolerance,
              "%s: e_y %.4f within %.0f %% of the undisturbed ride's %.4f (ratio %.4f)"
              % (name, f["tracking"]["e_y"], 100 * a.tolerance, base["tracking"]["e_y"], ratio))
    with open(os.path.join(a.base_out, "reference-session-check.json"), "w") as out:
        json.dump({"figures": figures, "failures": check.failures}, out, indent=1)
    print("figures:", json.dumps({n: {k: v for k, v in (f or {}).items()
                                      if k in ("tracking", "e_y_ratio", "foreign_sender",
                                               "flood_counted", "flood_rate_hz", "sent",
                                               "bad_counted")}
                                  for n, f in figures.items()}, indent=1))
    if check.failures:
        print("FAILED: %d checks" % len(check.failures))
        return 1
    print("all checks passed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
