#!/usr/bin/env bash
# Smoke test of tools/sweep: `--quick` (2 horizons, one maneuver) must write every table and
# plot, with the expected columns, finite numbers, one row per (N, strategy), and zero violations.
#   tests/unit/test_sweep.sh BUILD_DIR
set -euo pipefail
src=$(cd "$(dirname "$0")/../.." && pwd)
build=${1:?usage: test_sweep.sh BUILD_DIR}
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
"$src/tools/sweep" --quick --build "$build" --out "$out" > "$out/log.txt"

/usr/bin/python3 - "$out" <<'EOF'
import csv, json, math, os, sys
out = sys.argv[1]
def table(name, columns):
    with open(os.path.join(out, name)) as f:
        rows = list(csv.DictReader(f))
    assert rows, f"{name}: no rows"
    missing = [c for c in columns if c not in rows[0]]
    assert not missing, f"{name}: missing columns {missing}"
    for r in rows:
        for c in columns:
            if c in ("strategy", "maneuver", "set", "controller", "cap"):
                continue
            v = r[c]
            assert v != "" and math.isfinite(float(v)), f"{name}: {c} = {v!r}"
    return rows
tr = table("tracking.csv", ["N", "strategy", "e_f", "e_omega", "e_y", "violations"])
assert sorted((int(r["N"]), r["strategy"]) for r in tr) == sorted(
    (n, s) for n in (10, 40) for s in ("constant", "oracle", "predict")), tr
assert all(int(r["violations"]) == 0 for r in tr)
assert all(float(r["e_y"]) > 0 for r in tr)
ey = {(int(r["N"]), r["strategy"]): float(r["e_y"]) for r in tr}
assert ey[(40, "oracle")] < ey[(40, "constant")], ey  # knowing the future helps on step.csv
tm = table("timing.csv", ["N", "prep_mean", "prep_max", "fb_mean", "fb_max", "iter_mean",
                          "iter_max", "iter_ms_max"])
for r in tm:
    assert 0 < float(r["prep_mean"]) <= float(r["prep_max"])
    assert 0 < float(r["fb_mean"]) <= float(r["fb_max"])
    assert 1 <= float(r["iter_mean"]) <= float(r["iter_max"])
bd = table("bound.csv", ["N", "cap", "bound_ms", "measured_max_total_ms"])
assert all(float(r["bound_ms"]) > 0 and float(r["measured_max_total_ms"]) > 0 for r in bd), bd
table("washout.csv", ["e_y_washout", "e_y_mpc_N40_constant", "violations_washout"])
table("predictor.csv", ["e_y_constant", "e_y_oracle", "e_y_predict"])
for png in ("fig3_tracking", "fig4_cpu_time", "fig5_feedback", "fig6_iterations", "fig7_bound",
            "fig_washout"):
    p = os.path.join(out, png + ".png")
    with open(p, "rb") as f:
        assert f.read(8) == b"\x89PNG\r\n\x1a\n", p
s = json.load(open(os.path.join(out, "summary.json")))
assert s["replays"] == len(os.listdir(os.path.join(out, "runs"))), s["replays"]
assert s["wall_time_s"] > 0
print("test_sweep: ok")
EOF
