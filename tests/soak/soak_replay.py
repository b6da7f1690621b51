#!/usr/bin/python3
"""Controller soak (issue 8): MINUTES of the shipped maneuvers, back to back, through
cablecue-replay (the RTI MPC against the drives plant) faster than real time, in one process.

The maneuvers are concatenated, in turn, into one reference of the requested length (each one
starts and ends at rest, so the joins are smooth). While the replay runs its resident memory is
sampled from /proc; at the end the test asserts:
  - no memory growth: VmRSS from the end of the first quarter of the run to 90 % of it grows
    less than --rss-growth-kib (the controller's memory is all sized at set-up; the last part is
    the report's);
  - no overrun: the largest preparation + feedback CPU time of any step is below the 50 ms period;
  - no stuck state: every step's QP returned a usable result (solved or iteration-capped), the plant
    integrated every step.
Writes OUT/soak-replay.json with the figures (docs/safety.md); exits 1 when a check failed."""
import argparse
import glob
import json
import os
import subprocess
import sys
import time

from cablecue_test.checks import Checks

PERIOD_MS = 50.0


def vm_rss_kib(pid):
    try:
        with open("/proc/%d/status" % pid) as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1])
    except OSError:
        return None
    return None


def read_maneuver(path):
    """(header comment lines, column line, rows of floats)."""
    rows, columns = [], None
    with open(path) as f:
        for line in f:
            if line.startswith("#") or not line.strip():
                continue
            if columns is None:
                columns = line.strip()
                continue
            rows.append([float(v) for v in line.split(",")])
    return columns, rows


def build_reference(maneuvers, seconds, out):
    """Concatenates `maneuvers` in turn until `seconds`; returns the count of maneuvers used."""
    loaded = [read_maneuver(p) for p in maneuvers]
    columns = loaded[0][0]
    t_end, used = 0.0, 0
    with open(out, "w") as f:
        f.write("# soak reference: %s, back to back\n%s\n" % (
            ", ".join(os.path.basename(p) for p in maneuvers), columns))
        while t_end < seconds:
            cols, rows = loaded[used % len(loaded)]
            assert cols == columns, "maneuver columns differ"
            dt = rows[1][0] - rows[0][0]
            offset = t_end + dt - rows[0][0] if used else 0.0
            for r in rows:
                f.write("%.6f,%s\n" % (r[0] + offset, ",".join("%.9g" % v for v in r[1:])))
            t_end = rows[-1][0] + offset
            used += 1
    return used, t_end


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bindir", required=True)
    ap.add_argument("--config", required=True, help="configuration entry file")
    ap.add_argument("--maneuvers", required=True, help="directory of the shipped maneuvers")
    ap.add_argument("--minutes", type=float, default=60.0)
    ap.add_argument("--plant", default="drives", choices=("drives", "ideal"))
    ap.add_argument("--rss-growth-kib", type=int, default=512)
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    check = Checks()
    failures = check.failures

    maneuvers = sorted(glob.glob(os.path.join(a.maneuvers, "car_*.csv")) +
                       glob.glob(os.path.join(a.maneuvers, "helicopter_*.csv")))
    if not check(len(maneuvers) > 0, "maneuvers in %s" % a.maneuvers):
        return 1
    reference = os.path.join(a.out, "soak-reference.csv")
    used, seconds = build_reference(maneuvers, a.minutes * 60.0, reference)
    print("soak-replay: %.0f s of maneuvers (%d maneuvers back to back), plant %s"
          % (seconds, used, a.plant), flush=True)

    summary = os.path.join(a.out, "replay.json")
    t0 = time.monotonic()
    p = subprocess.Popen([os.path.join(a.bindir, "cablecue-replay"), "--config", a.config,
                          "--reference", reference, "--plant", a.plant, "--json", summary],
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    samples = []  # (wall s, VmRSS KiB)
    while p.poll() is None:
        rss = vm_rss_kib(p.pid)
        if rss is not None:
            samples.append((time.monotonic() - t0, rss))
        time.sleep(0.2)
    wall = time.monotonic() - t0
    err = p.stderr.read()
    if not check(p.returncode == 0, "cablecue-replay exit status %d %s" % (p.returncode,
                                                                          err.strip()[-300:])):
        return 1
    r = json.load(open(summary))
    figures = {"maneuver_s": seconds, "maneuvers": used, "plant": a.plant, "wall_s": wall,
               "faster_than_real_time": seconds / wall, "steps": r["steps"]}

    # Memory while the steps run: from the end of the first quarter (set-up, reference parsed)
    # to 90 % of the run; the rest is the report (percentiles sort copies of the per-step
    # timings: ~24 bytes a step), reported as rss_end_kib.
    check(len(samples) >= 8, "memory sampled %d times" % len(samples))
    if samples:
        running = [rss for t, rss in samples if wall / 4 <= t <= 0.9 * wall] or [samples[-1][1]]
        figures.update(rss_start_kib=samples[0][1], rss_quarter_kib=running[0],
                       rss_end_kib=samples[-1][1], rss_max_kib=max(s for _, s in samples),
                       rss_samples=[(round(t, 1), rss) for t, rss in samples[::10]])
        growth = max(running) - running[0]
        figures["rss_growth_kib"] = growth
        check(growth < a.rss_growth_kib,
              "no memory growth: VmRSS %d KiB after the first quarter, at most %d KiB until 90 %% "
              "of the run (growth %d KiB < %d; %d KiB at the end, with the report)"
              % (running[0], max(running), growth, a.rss_growth_kib, samples[-1][1]))

    total = r["timing_ms"]["total"]
    figures["cpu_ms"] = {k: r["timing_ms"][k] for k in ("preparation", "feedback", "total")}
    check(total["max"] < PERIOD_MS, "no overrun: preparation + feedback at most %.2f ms "
          "(mean %.2f ms) < %.0f ms" % (total["max"], total["mean"], PERIOD_MS))
    qs = r["qp_status"]
    figures["qp_status"] = qs
    figures["violations"] = r["violations"]
    figures["rms"] = r["rms"]
    check(qs["failed"] == 0 and qs["solved"] + qs["max_iter"] == r["steps"],
          "no stuck state: every QP usable (%d solved, %d capped, %d failed of %d steps)"
          % (qs["solved"], qs["max_iter"], qs["failed"], r["steps"]))
    print("soak-replay: %.0f s of maneuvers in %.0f s (%.0fx real time), VmRSS %s KiB"
          % (seconds, wall, seconds / wall, figures.get("rss_end_kib")))
    figures["failures"] = failures
    with open(os.path.join(a.out, "soak-replay.json"), "w") as f:
        json.dump(figures, f, indent=1)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
