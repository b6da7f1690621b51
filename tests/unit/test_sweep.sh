#!/usr/bin/env bash
# Smoke test of tools/sweep: `--quick` (2 horizons, one maneuver) must write every table and
# plot, with the expected columns, finite numbers, one row per (N, strategy), and zero violations.
#   tests/unit/test_sweep.sh BUILD_DIR
set -euo pipefail
src=$(cd "$(dirname "$0")/../.." && pwd)
build=${1:?usage: test_sweep.sh BUILD_DIR}
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
# step.csv has no angular velocity, so the variance rule needs a second, swaying reference.
/usr/bin/python3 - "$out/sway.csv" <<'EOF'
import math, sys
with open(sys.argv[1], "w") as f:
    f.write("t,f_x,f_y,f_z,omega_x,omega_y,omega_z\n")
    for k in range(601):
        t = 0.01 * k
        s = math.sin(math.pi * t)
        f.write(f"{t:.2f},0,{1.5 * s:.6f},-9.81,{0.1 * s:.6f},0,0\n")
EOF
"$src/tools/sweep" --quick --build "$build" --out "$out" \
  --maneuvers "$src/data/maneuvers/step.csv" "$out/sway.csv" > "$out/log.txt"

SRC="$src" /usr/bin/python3 - "$out" <<'EOF'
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
tr = table("tracking.csv", ["N", "strategy", "e_f", "e_omega", "e_y", "violations",
                            "pe_f", "pe_omega", "pe_y"])
# The perceived errors are carried through from the replays' summaries.
assert all(float(r["pe_y"]) > 0 for r in tr)
pr = table("per_run.csv", ["maneuver", "controller", "e_y", "pe_f", "pe_omega", "pe_y"])
assert all(float(r["pe_y"]) > 0 for r in pr)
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
wo = table("washout.csv", ["e_y_washout", "e_y_mpc_N40_constant", "violations_washout",
                           "e_y_mpc_N40_constant_variance_rule_weight",
                           "violations_mpc_variance_rule_weight", "pe_y_washout",
                           "pe_y_mpc_N40_constant"])
# The variance rule: omega weight = pooled variance of f over that of omega, from the file alone.
rows = [[float(x) for x in l.split(",")[1:7]]
        for name in (os.path.join(os.environ["SRC"], "data", "maneuvers", "step.csv"),
                     os.path.join(out, "sway.csv"))
        for l in open(name) if l[0] not in "#t" and l.strip()]
var = [sum((r[i] - sum(q[i] for q in rows) / len(rows)) ** 2 for r in rows) / len(rows)
       for i in range(6)]
rho = sum(var[:3]) / sum(var[3:])
rule = json.load(open(os.path.join(out, "summary.json")))["variance_rule_output_weight"]
assert rule[:3] == [1.0, 1.0, 1.0] and all(abs(w / rho - 1) < 1e-9 for w in rule[3:]), (rule, rho)
runs = [json.load(open(os.path.join(out, "runs", f))) for f in os.listdir(os.path.join(out, "runs"))
        if "_wy" in f]
assert len(runs) == 2 and abs(runs[0]["output_weight"][3] / rho - 1) < 1e-5, runs
assert runs[0]["e_y_weight"] == [1.0, 1.0, 1.0, 100.0, 100.0, 100.0], runs[0]["e_y_weight"]
rule_ey = {os.path.basename(r["reference"])[:-4]: r["rms"]["e_y"] for r in runs}
for r in wo:
    if r["maneuver"] != "pooled":
        got = float(r["e_y_mpc_N40_constant_variance_rule_weight"])
        assert abs(got / rule_ey[r["maneuver"]] - 1) < 1e-5, (r, rule_ey)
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
