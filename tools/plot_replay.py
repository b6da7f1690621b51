#!/usr/bin/python3
"""plot_replay.py LOG.csv OUT.png — reference vs. achieved specific force and angular velocity,
the position and the cable forces, from a cablecue-replay --log file; when the log has the
perceived_* columns (docs/evaluation.md, vestibular models), also the perceived specific force
and angular velocity of the platform against those of the reference."""
import csv
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def main():
    if len(sys.argv) != 3:
        print(__doc__)
        return 2
    rows = list(csv.DictReader(open(sys.argv[1])))
    if not rows:
        print(f"{sys.argv[1]}: no rows")
        return 1
    t = [float(r["time_s"]) for r in rows]
    perceived = "perceived_y_f_x" in rows[0]
    fig, ax = plt.subplots(6 if perceived else 4, 1, figsize=(11, 16 if perceived else 11),
                           sharex=True)
    for i, c in enumerate("xyz"):
        ax[0].plot(t, [float(r[f"ref_f_{c}"]) for r in rows], "--", color=f"C{i}", lw=1)
        ax[0].plot(t, [float(r[f"y_f_{c}"]) for r in rows], color=f"C{i}", lw=1, label=f"f_{c}")
        ax[1].plot(t, [float(r[f"ref_omega_{c}"]) for r in rows], "--", color=f"C{i}", lw=1)
        ax[1].plot(t, [float(r[f"y_omega_{c}"]) for r in rows], color=f"C{i}", lw=1,
                   label=f"omega_{c}")
        ax[2].plot(t, [float(r[f"x_r_{c}"]) for r in rows], color=f"C{i}", lw=1, label=f"r_{c}")
        for j, q in enumerate(("f", "omega") if perceived else ()):
            a = ax[4 + j]
            a.plot(t, [float(r[f"perceived_ref_{q}_{c}"]) for r in rows], "--", color=f"C{i}",
                   lw=1)
            a.plot(t, [float(r[f"perceived_y_{q}_{c}"]) for r in rows], color=f"C{i}", lw=1,
                   label=f"perceived {q}_{c}")
    for k in range(1, 9):
        ax[3].plot(t, [float(r[f"u_cmd_{k}"]) / 1000 for r in rows], lw=0.8, label=f"u{k}")
    ax[0].set_ylabel("specific force [m/s²]\n(dashed: reference)")
    ax[1].set_ylabel("angular velocity [rad/s]")
    ax[2].set_ylabel("position [m]")
    ax[3].set_ylabel("cable force [kN]")
    if perceived:
        ax[4].set_ylabel("perceived specific force\n[m/s²] (dashed: reference)")
        ax[5].set_ylabel("perceived angular\nvelocity [rad/s]")
    ax[-1].set_xlabel("t [s]")
    for a in ax:
        a.grid(True, alpha=0.3)
        a.legend(loc="upper right", fontsize=7, ncol=4)
    fig.tight_layout()
    fig.savefig(sys.argv[2], dpi=90)
    return 0


if __name__ == "__main__":
    sys.exit(main())
