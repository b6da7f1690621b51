"""bench/hpipm/compare's parsing and arithmetic, without HPIPM: canned per-QP CSV rows in the
format cablecue-qpbench --csv and cablecue-hpipm-qp print go in; the medians, the minimum over
rounds, the ratios and the u0 differences are computed here from them and checked by hand. With
a build directory as argument, also checks that cablecue-qpbench --csv prints that format.

Run: /usr/bin/python3 bench/hpipm/test_compare.py [BUILD_DIR]"""
import importlib.machinery
import importlib.util
import os
import subprocess
import sys
import tempfile
import unittest

sys.dont_write_bytecode = True  # no __pycache__ in the source tree
HERE = os.path.dirname(os.path.abspath(__file__))
BUILD = sys.argv.pop(1) if len(sys.argv) > 1 and not sys.argv[1].startswith("-") else None

loader = importlib.machinery.SourceFileLoader("compare", os.path.join(HERE, "compare"))
spec = importlib.util.spec_from_loader("compare", loader)
compare = importlib.util.module_from_spec(spec)
loader.exec_module(compare)

HEADER = ("solver,qp,N,status,iterations,solve_us,us_per_iter,residual,flops_per_iter,objective,"
          "u0\n")


def csv_text(solver, rows):
    """rows: (qp, status, iterations, solve_us, u0 list[, objective])."""
    out = HEADER
    for row in rows:
        qp, status, it, us, u0 = row[:5]
        obj = row[5] if len(row) > 5 else -1.25
        out += "%s,%s,40,%s,%d,%.3f,%.4f,1.0e-07,%s,%r,%s\n" % (
            solver, qp, status, it, us, us / it if it else 0.0,
            "123456" if solver == "cablecue" else "", obj, ";".join(repr(v) for v in u0))
    return out


class ParseRows(unittest.TestCase):
    def test_types(self):
        rows = compare.parse_rows(csv_text("cablecue",
                                           [("a.json", "solved", 7, 70.0, [1.5, -2.0])]))
        self.assertEqual(len(rows), 1)
        r = rows[0]
        self.assertEqual((r["qp"], r["N"], r["status"], r["iterations"]),
                         ("a.json", 40, "solved", 7))
        self.assertAlmostEqual(r["solve_us"], 70.0)
        self.assertAlmostEqual(r["us_per_iter"], 10.0)
        self.assertEqual(r["flops_per_iter"], 123456.0)
        self.assertEqual(r["u0"], [1.5, -2.0])
        self.assertEqual(r["objective"], -1.25)

    def test_hpipm_has_no_flops(self):
        rows = compare.parse_rows(csv_text("hpipm_speed", [("a.json", "solved", 5, 50.0, [1.0])]))
        self.assertIsNone(rows[0]["flops_per_iter"])

    def test_bad_header(self):
        with self.assertRaises(ValueError):
            compare.parse_rows("qp,N\na,40\n")

    def test_bad_number(self):
        with self.assertRaises(ValueError):
            compare.parse_rows(HEADER + "cablecue,a.json,40,solved,seven,1,1,1,,0,1\n")


class Arithmetic(unittest.TestCase):
    def setUp(self):
        self.ours = [
            compare.parse_rows(csv_text("cablecue", [("a", "solved", 10, 100.0, [1.0, 2.0]),
                                                     ("b", "solved", 5, 40.0, [3.0, 4.0]),
                                                     ("c", "max_iter", 50, 900.0, [0.0, 0.0])])),
            compare.parse_rows(csv_text("cablecue", [("a", "solved", 10, 80.0, [1.0, 2.0]),
                                                     ("b", "solved", 5, 45.0, [3.0, 4.0]),
                                                     ("c", "max_iter", 50, 1000.0, [0.0, 0.0])])),
        ]

    def test_min_over_rounds(self):
        best = compare.merge_rounds(self.ours)
        self.assertEqual({k: v["solve_us"] for k, v in best.items()},
                         {"a": 80.0, "b": 40.0, "c": 900.0})

    def test_rounds_must_agree_on_iterations(self):
        other = compare.parse_rows(csv_text("cablecue", [("a", "solved", 11, 80.0, [1.0, 2.0])]))
        with self.assertRaises(ValueError):
            compare.merge_rounds([self.ours[0], other])

    def test_summary(self):
        m = compare.summarize(compare.merge_rounds(self.ours))
        self.assertEqual(m["qps"], 3)
        self.assertAlmostEqual(m["solve_us"], 80.0)          # median of 80, 40, 900
        self.assertAlmostEqual(m["us_per_iter"], 8.0)        # median of 8, 8, 18
        self.assertAlmostEqual(m["it_mean"], 65.0 / 3.0)
        self.assertEqual(m["it_max"], 50)
        self.assertEqual(m["failed"], 1)

    def test_ratios(self):
        s = {"cablecue": {"solve_us": 30.0, "us_per_iter": 3.0},
             "hpipm_speed": {"solve_us": 60.0, "us_per_iter": 7.0},
             "hpipm_speed_abs": {"solve_us": 50.0, "us_per_iter": 4.0}}
        r = compare.ratios(s)
        self.assertAlmostEqual(r["solve_vs_speed"], 0.5)
        self.assertAlmostEqual(r["per_iter_vs_speed_abs"], 0.75)

    def test_u0_differences(self):
        ours = compare.merge_rounds(self.ours)
        theirs = compare.merge_rounds([compare.parse_rows(csv_text(
            "hpipm_speed", [("a", "solved", 6, 50.0, [1.0, 2.5]),
                            ("b", "solved", 6, 50.0, [3.0, 4.0 - 8e-6])]))])
        d = compare.u0_differences(ours, theirs)
        self.assertEqual(set(d), {"a", "b"})               # c is not in theirs
        self.assertAlmostEqual(d["a"][0], 0.5)
        self.assertAlmostEqual(d["a"][1], 0.25)            # over max(1, |u0|inf) = 2
        self.assertAlmostEqual(d["b"][0], 8e-6)
        self.assertAlmostEqual(d["b"][1], 2e-6)

    def test_u0_sizes_must_match(self):
        ours = compare.merge_rounds(self.ours)
        theirs = compare.merge_rounds([compare.parse_rows(csv_text(
            "hpipm_speed", [("a", "solved", 6, 50.0, [1.0])]))])
        with self.assertRaises(ValueError):
            compare.u0_differences(ours, theirs)

    def test_table_mentions_every_solver(self):
        best = compare.merge_rounds(self.ours)
        s = {k: compare.summarize(best) for k in compare.SOLVERS}
        text = compare.format_table(s, compare.ratios(s),
                                    {"hpipm_speed": {}, "hpipm_speed_abs": {}},
                                    flops=123456.0, ghz=2.0)
        for label in ("cablecue", "HPIPM SPEED", "HPIPM SPEED_ABS", "32.0 GFLOP/s"):
            self.assertIn(label, text)


class SelfCheck(unittest.TestCase):
    def rows(self, solver, rows):
        return compare.merge_rounds([compare.parse_rows(csv_text(solver, rows))])

    def test_objective_differences(self):
        ours = self.rows("cablecue", [("a", "solved", 9, 90.0, [0.0], -200.0),
                                      ("b", "solved", 9, 90.0, [0.0], 0.5)])
        theirs = self.rows("hpipm_speed", [("a", "solved", 8, 80.0, [0.0], -200.002),
                                           ("b", "solved", 8, 80.0, [0.0], 0.5001)])
        d = compare.objective_differences(ours, theirs)
        self.assertAlmostEqual(d["a"], 1e-5)               # relative to |J| = 200
        self.assertAlmostEqual(d["b"], 1e-4)               # relative to max(1, 0.5) = 1

    def test_agreeing_solutions_pass(self):
        # u0 differs (flat QP) but the cost agrees; b is not solved by HPIPM: not compared.
        ours = self.rows("cablecue", [("a", "solved", 9, 90.0, [0.02, -0.01], -3.0),
                                      ("b", "solved", 9, 90.0, [0.5, 0.25], -4.0)])
        theirs = self.rows("hpipm_speed", [("a", "solved", 8, 80.0, [0.03, -0.01], -3.0 - 1e-9),
                                           ("b", "min_step", 11, 80.0, [9.0, 9.0], 7.0)])
        self.assertEqual(compare.agreement_failures(ours, theirs, "SPEED", 1e-8), [])

    def test_disagreement_fails(self):
        ours = self.rows("cablecue", [("a", "solved", 9, 90.0, [0.02, -0.01], -3.0)])
        theirs = self.rows("hpipm_speed", [("a", "solved", 8, 80.0, [0.02, -0.01], -2.9)])
        bad = compare.agreement_failures(ours, theirs, "SPEED", 1e-8)
        self.assertEqual(len(bad), 1)
        self.assertIn("objective differs", bad[0])

    def test_ours_unsolved_or_hpipm_none_fails(self):
        ours = self.rows("cablecue", [("a", "max_iter", 50, 90.0, [0.0])])
        theirs = self.rows("hpipm_speed", [("a", "min_step", 8, 80.0, [0.0])])
        bad = compare.agreement_failures(ours, theirs, "SPEED", 1e-8)
        self.assertTrue(any("cablecue" in b for b in bad))
        self.assertTrue(any("solved no QP" in b for b in bad))


class DumpPlan(unittest.TestCase):
    def test_dump_every(self):
        self.assertEqual(compare.dump_every(801, 7), 115)   # steps 0, 115, ..., 690: 7 dumps
        self.assertEqual(len(range(0, 801, compare.dump_every(801, 7))), 7)
        self.assertEqual(compare.dump_every(3, 7), 1)

    def test_duration(self):
        with tempfile.NamedTemporaryFile("w", suffix=".csv", delete=False) as f:
            f.write("# duration_s: 2\nt,f_x\n0.5,0\n1.0,0\n2.5,0\n")
        try:
            self.assertAlmostEqual(compare.duration_s(f.name), 2.0)
        finally:
            os.unlink(f.name)


@unittest.skipUnless(BUILD, "no build directory given")
class QpbenchCsv(unittest.TestCase):
    """cablecue-qpbench --csv on a dump the replay writes parses with compare's reader."""

    def test_qpbench_csv(self):
        repo = os.path.dirname(os.path.dirname(HERE))
        with tempfile.TemporaryDirectory() as d:
            ref = os.path.join(d, "ref.csv")
            with open(ref, "w") as f:
                f.write("t,f_x,f_y,f_z,omega_x,omega_y,omega_z\n")
                for i in range(31):
                    f.write("%.2f,0.5,0,-9.81,0,0,0.1\n" % (0.01 * i))
            dumps = os.path.join(d, "qps")
            os.mkdir(dumps)
            subprocess.run([os.path.join(BUILD, "bin", "cablecue-replay"), "--reference", ref,
                            "--dump-qp", dumps, "--config", os.path.join(repo, "config",
                                                                         "cablecue.yaml")],
                           check=True, stdout=subprocess.DEVNULL)
            p = subprocess.run([os.path.join(BUILD, "bin", "cablecue-qpbench"), "--csv", "--stat",
                                "min", "--repeat", "2", dumps], check=True, capture_output=True,
                               text=True)
            rows = compare.parse_rows(p.stdout)
            self.assertGreater(len(rows), 0)
            for r in rows:
                self.assertEqual(r["solver"], "cablecue")
                self.assertEqual(r["status"], "solved")
                self.assertGreater(r["iterations"], 0)
                self.assertGreater(r["flops_per_iter"], 0)
                self.assertEqual(len(r["u0"]), 8)


if __name__ == "__main__":
    unittest.main()
