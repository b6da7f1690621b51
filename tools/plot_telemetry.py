#!/usr/bin/python3
"""Plots a cablecued telemetry CSV log (daemon/include/cablecue/daemon/telemetry.hpp) to PNG.

usage: /usr/bin/python3 tools/plot_telemetry.py LOG.csv [LOG2.csv ...] [--output OUT.png]

Rotated files of one run may be given together (in order). Panels: specific force and angular
velocity (reference tracked vs model output at the estimate), cable forces (commanded and
measured), QP iterations and status, and the cycle's timing (period, wake-up latency, feedback
latency, phase times).
"""
import argparse
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

AXES = ("x", "y", "z")


def read_logs(paths):
    names, rows = None, []
    for path in paths:
        with open(path) as f:
            header = f.readline().strip().split(",")
            if names is None:
                names = header
            elif header != names:
                sys.exit(f"{path}: columns differ from {paths[0]}")
            for line_no, line in enumerate(f, 2):
                fields = line.strip().split(",")
                if len(fields) != len(names):
                    sys.exit(f"{path}:{line_no}: {len(fields)} fields, expected {len(names)}")
                rows.append([float(v) for v in fields])
    if not rows:
        sys.exit("no records in " + ", ".join(paths))
    data = np.array(rows)
    return {n: data[:, i] for i, n in enumerate(names)}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("logs", nargs="+", help="telemetry CSV file(s)")
    parser.add_argument("--output", "-o", default=None, help="PNG file (default: LOG.png)")
    args = parser.parse_args()
    out = args.output or args.logs[0].rsplit(".", 1)[0] + ".png"
    d = read_logs(args.logs)
    t = d["time_s"] - d["time_s"][0]

    fig, ax = plt.subplots(5, 1, figsize=(12, 16), sharex=True)
    for i, a in enumerate(AXES):
        line, = ax[0].plot(t, d[f"ref_f_{a}"], "--", lw=1, label=f"ref f_{a}")
        ax[0].plot(t, d[f"y_f_{a}"], color=line.get_color(), lw=1.2, label=f"f_{a}")
        line, = ax[1].plot(t, d[f"ref_omega_{a}"], "--", lw=1, label=f"ref ω_{a}")
        ax[1].plot(t, d[f"y_omega_{a}"], color=line.get_color(), lw=1.2, label=f"ω_{a}")
    ax[0].set_ylabel("specific force (m/s²)")
    ax[1].set_ylabel("angular velocity (rad/s)")
    for i in range(1, 9):
        line, = ax[2].plot(t, d[f"u_cmd_{i}"] / 1000.0, lw=1, label=f"cable {i}")
        ax[2].plot(t, d[f"u_meas_{i}"] / 1000.0, ":", color=line.get_color(), lw=1)
    ax[2].set_ylabel("cable force (kN)\n— commanded, ··· measured")
    ax[3].plot(t, d["qp_iterations"], lw=1, label="QP iterations")
    ax[3].plot(t, d["qp_status"], ".", ms=2, label="QP status")
    ax[3].plot(t, d["daemon_state"], lw=1, label="daemon state")
    ax[3].set_ylabel("QP / state")
    ax[4].plot(t, d["period_us"] - 50000.0, lw=1, label="period − 50 ms")
    for key in ("wakeup_latency_us", "feedback_latency_us", "feedback_us", "preparation_us",
                "estimate_us", "bus_us"):
        ax[4].plot(t, d[key], lw=1, label=key.replace("_us", ""))
    ax[4].set_ylabel("µs")
    ax[4].set_xlabel("time (s)")
    # The drives' start-up re-phases the first periods: scale to the running cycles.
    steady = np.concatenate([d[k][5:] for k in ("wakeup_latency_us", "feedback_latency_us",
                                                "bus_us", "preparation_us")])
    if steady.size:
        top = max(1000.0, 1.2 * float(np.percentile(steady, 99.9)))
        ax[4].set_ylim(-top, top)
    for a in ax:
        a.grid(True, alpha=0.3)
        a.legend(loc="upper right", fontsize=7, ncol=4)
    fig.suptitle(f"cablecued telemetry: {', '.join(args.logs)} ({len(t)} cycles)", fontsize=10)
    fig.tight_layout()
    fig.savefig(out, dpi=90)
    print(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
