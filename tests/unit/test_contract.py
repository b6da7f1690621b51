"""The interface checks of tests/cablecue_test/contract.py can fail: valid documents pass, and
each deliberately broken one is rejected with a message that names the key, line or offset.

Run: PYTHONPATH=tests:tools /usr/bin/python3 tests/unit/test_contract.py"""
import copy
import json
import os
import struct
import subprocess
import sys
import tempfile
import unittest

from cablecue_test import contract
from send_reference import pack_datagram, sign_datagram

REST = (0.0, 0.0, -9.81, 0.0, 0.0, 0.0)


def replay_summary():
    stats = {"mean": 1.0, "p99": 2.0, "max": 3.0}
    return {"reference": "step.csv", "controller": "mpc", "strategy": "constant",
            "horizon": 40, "plant": "ideal", "steps": 400,
            "rms": {"e_f": 0.1, "e_omega": 0.01, "e_y": 0.2},
            "timing_ms": {"preparation": dict(stats), "feedback": dict(stats),
                          "total": dict(stats)},
            "qp_iterations": {"mean": 4.5, "max": 9},
            "qp_status": {"solved": 400, "max_iter": 0, "failed": 0},
            "cable_force_N": {"min": 900.0, "max": 7000.0},
            "violations": {"cable_force": 0, "workspace": 0, "velocity": 0},
            "extra": "allowed"}


def qpbench_summary():
    return {"qps": 3, "failed": 0, "iterations": {"mean": 5.0, "max": 7},
            "solve_us": {"median": 80.0, "max": 120.0}, "per_iteration_us": {"median": 16.0}}


def qp_dump(n=2, nx=3, nu=2):
    def mat(r, c, v=0.5):
        return [[v if i == j else 0.0 for j in range(c)] for i in range(r)]
    stage = {"A": mat(nx, nx, 1.0), "B": mat(nx, nu), "b": [0.0] * nx, "Q": mat(nx, nx, 2.0),
             "S": mat(nu, nx, 0.0), "R": mat(nu, nu, 1.0), "q": [0.0] * nx, "r": [0.0] * nu,
             "idxbx": [0], "lbx": [-1.0], "ubx": [1.0],
             "idxbu": [0, 1], "lbu": [0.0, 0.0], "ubu": [5.0, 5.0]}
    last = {"Q": mat(nx, nx, 2.0), "q": [0.0] * nx, "idxbx": [], "lbx": [], "ubx": []}
    return {"N": n, "x0": [0.1] * nx, "stages": [copy.deepcopy(stage) for _ in range(n)] + [last]}


REFERENCE = "# a comment\nt,f_x,f_y,f_z,omega_x,omega_y,omega_z\n" \
            "0,0,0,-9.81,0,0,0\n0.01,0.1,0,-9.81,0,0,0.01\n"


class ContractTest(unittest.TestCase):
    def rejects(self, errors, *words):
        """errors is not empty and one message contains every word."""
        self.assertTrue(errors, "accepted")
        self.assertTrue(any(all(w in e for w in words) for e in errors),
                        "no message names %s: %s" % (words, errors))

    # --- replay summary
    def test_replay_valid(self):
        self.assertEqual(contract.check_replay(replay_summary()), [])

    def test_replay_missing_nested_key(self):
        doc = replay_summary()
        del doc["timing_ms"]["feedback"]["p99"]
        self.rejects(contract.check_replay(doc), "timing_ms.feedback.p99", "missing")

    def test_replay_missing_top_key(self):
        doc = replay_summary()
        del doc["violations"]
        self.rejects(contract.check_replay(doc), "violations", "missing")

    def test_replay_wrong_types(self):
        for key, value in (("horizon", 40.5), ("steps", True), ("plant", 1), ("rms", [])):
            with self.subTest(key=key):
                doc = replay_summary()
                doc[key] = value
                self.rejects(contract.check_replay(doc), key)

    def test_replay_non_finite_and_negative(self):
        doc = replay_summary()
        doc["rms"]["e_y"] = float("nan")
        self.rejects(contract.check_replay(doc), "rms.e_y", "finite")
        doc = replay_summary()
        doc["violations"]["workspace"] = -1
        self.rejects(contract.check_replay(doc), "violations.workspace", "negative")

    def test_replay_perceived_errors_optional_but_checked(self):
        doc = replay_summary()
        doc["rms"].update({"pe_f": 0.05, "pe_omega": 0.01, "pe_y": 0.15})
        self.assertEqual(contract.check_replay(doc), [])
        for value, word in ((-0.1, "negative"), (float("nan"), "finite"), ("0.1", "finite")):
            with self.subTest(value=value):
                doc["rms"]["pe_omega"] = value
                self.rejects(contract.check_replay(doc), "rms.pe_omega", word)

    def test_replay_min_above_max(self):
        doc = replay_summary()
        doc["cable_force_N"]["min"] = 8000.0
        self.rejects(contract.check_replay(doc), "cable_force_N.min", "cable_force_N.max")

    def test_replay_not_an_object(self):
        self.rejects(contract.check_replay([1, 2]), "document", "object")

    # --- qpbench summary
    def test_qpbench_valid(self):
        self.assertEqual(contract.check_qpbench(qpbench_summary()), [])

    def test_qpbench_broken(self):
        doc = qpbench_summary()
        del doc["per_iteration_us"]["median"]
        self.rejects(contract.check_qpbench(doc), "per_iteration_us.median", "missing")
        doc = qpbench_summary()
        doc["iterations"]["max"] = 7.5
        self.rejects(contract.check_qpbench(doc), "iterations.max", "integer")
        doc = qpbench_summary()
        doc["failed"] = 4
        self.rejects(contract.check_qpbench(doc), "failed", "qps")

    # --- QP dump
    def test_qpdump_valid(self):
        self.assertEqual(contract.check_qpdump(qp_dump()), [])

    def test_qpdump_stage_count(self):
        doc = qp_dump()
        doc["N"] = 3
        self.rejects(contract.check_qpdump(doc), "stages", "N + 1")

    def test_qpdump_missing_matrix(self):
        doc = qp_dump()
        del doc["stages"][1]["B"]
        self.rejects(contract.check_qpdump(doc), "stages[1].B", "missing")

    def test_qpdump_wrong_sizes(self):
        doc = qp_dump()
        doc["stages"][0]["A"][2] = [1.0, 0.0]
        self.rejects(contract.check_qpdump(doc), "stages[0].A", "row 2")
        doc = qp_dump()
        doc["x0"] = [0.0] * 4
        self.rejects(contract.check_qpdump(doc), "x0")
        doc = qp_dump()
        doc["stages"][0]["S"] = [[0.0] * 2] * 2  # nu x nu instead of nu x nx
        self.rejects(contract.check_qpdump(doc), "stages[0].S")

    def test_qpdump_bad_bounds(self):
        doc = qp_dump()
        doc["stages"][0]["idxbu"] = [0, 2]
        self.rejects(contract.check_qpdump(doc), "stages[0].idxbu", "outside")
        doc = qp_dump()
        doc["stages"][1]["lbu"] = [6.0, 0.0]
        self.rejects(contract.check_qpdump(doc), "stages[1].lbu[0]", "ubu[0]")
        doc = qp_dump()
        doc["stages"][0]["ubx"] = [1.0, 2.0]
        self.rejects(contract.check_qpdump(doc), "stages[0].ubx", "expected 1")

    def test_qpdump_input_on_last_stage(self):
        doc = qp_dump()
        doc["stages"][2]["R"] = [[1.0]]
        self.rejects(contract.check_qpdump(doc), "stages[2].R", "stage N")

    # --- reference CSV
    def test_reference_valid(self):
        self.assertEqual(contract.check_reference(REFERENCE), [])

    def test_reference_broken(self):
        cases = {
            "header": REFERENCE.replace("omega_z", "w_z"),
            "line 4": REFERENCE.replace("0.01,0.1", "0,0.1"),  # t does not increase
            "line 3": REFERENCE.replace("0,0,0,-9.81,0,0,0", "0,0,0,-9.81,0,0"),  # 6 fields
            "line 4:": REFERENCE.replace("0.1,0,", "x,0,"),  # not a number
            "f_z": REFERENCE.replace("-9.81,0,0,0.01", "nan,0,0,0.01"),
            "rows": "t,f_x,f_y,f_z,omega_x,omega_y,omega_z\n",
        }
        for word, text in cases.items():
            with self.subTest(word=word):
                self.rejects(contract.check_reference(text), word.rstrip(":"))
        self.rejects(contract.check_reference("# only comments\n"), "header", "missing")

    # --- reference datagram
    def test_datagram_valid(self):
        self.assertEqual(contract.check_datagram(pack_datagram(1, 0.0, 0.0, [REST])), [])
        self.assertEqual(contract.check_datagram(pack_datagram(2, 1.0, 0.05, [REST] * 41)), [])
        signed = sign_datagram(pack_datagram(3, 1.0, 0.05, [REST] * 2), bytes(range(32)), 7)
        self.assertEqual(len(signed), 32 + 2 * 48 + 48)
        self.assertEqual(contract.check_datagram(signed), [])

    def test_datagram_broken(self):
        good = pack_datagram(5, 0.0, 0.05, [REST, REST])
        header = struct.Struct("<IHHQdd")
        _, _, n, seq, t0, dt = header.unpack_from(good)
        body = good[header.size:]
        cases = {
            "magic": header.pack(0xDEADBEEF, 1, n, seq, t0, dt) + body,
            "version": header.pack(contract.DATAGRAM_MAGIC, 3, n, seq, t0, dt) + body,
            "trailer": header.pack(contract.DATAGRAM_MAGIC, 2, n, seq, t0, dt) + body,
            "reserved (offset 132)": sign_datagram(good, bytes(32), 1, 0, reserved=1),
            "n (offset 6)": header.pack(contract.DATAGRAM_MAGIC, 1, 0, seq, t0, dt),
            "size": good[:-1],
            "dt": header.pack(contract.DATAGRAM_MAGIC, 1, n, seq, t0, 0.0) + body,
            "t0": header.pack(contract.DATAGRAM_MAGIC, 1, n, seq, float("inf"), dt) + body,
            "sample 1": good[:-48] + struct.pack("<6d", 0, float("nan"), -9.81, 0, 0, 0),
            "header": good[:20],
        }
        for word, data in cases.items():
            with self.subTest(word=word):
                self.rejects(contract.check_datagram(data), word)
        too_many = header.pack(contract.DATAGRAM_MAGIC, 1, 1001, seq, t0, dt) + body
        self.rejects(contract.check_datagram(too_many), "n (offset 6)", "1000")

    # --- command line
    def test_command_line_exit_codes(self):
        script = os.path.join(os.path.dirname(contract.__file__), "contract.py")
        with tempfile.TemporaryDirectory() as d:
            good, bad = os.path.join(d, "good.json"), os.path.join(d, "bad.json")
            broken = qpbench_summary()
            del broken["qps"]
            garbage = os.path.join(d, "garbage.json")
            for path, text in ((good, json.dumps(qpbench_summary())),
                               (bad, json.dumps(broken)), (garbage, "{not json")):
                with open(path, "w") as f:
                    f.write(text)

            def run(*args):
                return subprocess.run([sys.executable, script, *args], capture_output=True,
                                      text=True)
            self.assertEqual(run("qpbench", good).returncode, 0)
            p = run("qpbench", bad)
            self.assertEqual(p.returncode, 1)
            self.assertIn("qps: missing", p.stderr)
            p = run("qpbench", garbage)
            self.assertEqual(p.returncode, 1)
            self.assertIn("cannot read", p.stderr)
            self.assertEqual(run("nosuchkind", good).returncode, 2)
            self.assertEqual(run("qpbench").returncode, 2)


if __name__ == "__main__":
    unittest.main()
