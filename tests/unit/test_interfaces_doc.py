"""docs/interfaces.md's code tables say what the code does: each enum's codes (the order of the
enumerators in the C++ header) and names (its to_string), for the daemon state, the fault
cause, the QP status and the reference phase, and the datagram's rejection counters. The enums
and their to_string are found wherever they live in the tree. The Python signing example of
authenticated datagrams runs and gives the MAC OpenSSL gives (the constant of
test_reference_datagram_auth.cpp).

Run: /usr/bin/python3 tests/unit/test_interfaces_doc.py [SOURCE_DIR]"""
import glob
import os
import re
import struct
import sys
import tempfile
import unittest

SOURCE = os.path.abspath(sys.argv[1] if len(sys.argv) > 1 else
                         os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))
CODE_DIRS = ("core", "daemon", "drivers", "config", "tools")


def read(path):
    with open(path) as f:
        return f.read()


def doc():
    return read(os.path.join(SOURCE, "docs", "interfaces.md"))


def sources(pattern):
    for d in CODE_DIRS:
        yield from glob.glob(os.path.join(SOURCE, d, "**", pattern), recursive=True)


def enumerators(enum):
    """Enumerator names of `enum class ENUM` in declaration order."""
    for path in sources("*.hpp"):
        text = read(path)
        m = re.search(r"enum class %s\b[^{]*\{(.*?)\};" % enum, text, re.S)
        if m:
            body = re.sub(r"//[^\n]*", "", m.group(1))
            return [e.split("=")[0].strip() for e in body.split(",") if e.strip()]
    raise AssertionError("enum class %s not found" % enum)


def names(enum):
    """enumerator -> the text its to_string returns."""
    for path in sources("*.cpp"):
        text = read(path)
        m = re.search(r"const char\* to_string\(%s \w+\)[^{]*\{(.*?)\n\}" % enum, text, re.S)
        if m:
            return dict(re.findall(r"case %s::(\w+):\s*return \"([^\"]*)\";" % enum, m.group(1)))
    raise AssertionError("to_string(%s) not found" % enum)


def code_table(enum):
    """[(code, name)] in the enum's order, from the C++ sources."""
    n = names(enum)
    return [(i, n[e]) for i, e in enumerate(enumerators(enum))]


def doc_table(column):
    """[(code, name)] of the table in docs/interfaces.md whose first header cell is `column`."""
    lines = doc().splitlines()
    for i, line in enumerate(lines):
        if line.startswith("| `%s` |" % column) and lines[i + 1].startswith("|--"):
            rows = []
            for row in lines[i + 2:]:
                if not row.startswith("|"):
                    break
                cells = [c.strip() for c in row.strip("|").split("|")]
                rows.append((int(cells[0]), cells[1].strip("`")))
            return rows
    raise AssertionError("no table `%s` in docs/interfaces.md" % column)


def doc_inline(column):
    """[(code, name)] of a table row `| \\`column\\` | code | 0 a, 1 b, ... |`."""
    text = doc()
    m = re.search(r"^\| `%s` \| code \| ([^|]*) \|$" % column, text, re.M)
    assert m, "no row `%s` in docs/interfaces.md" % column
    return [(int(c), n) for c, n in re.findall(r"(\d+) (\w+)", m.group(1))]


def signing_example():
    """The namespace of the doc's Python signing example, run in a directory with a key file
    (00 01 … 1f) as the example reads it."""
    text = doc()
    start = text.index("### Authenticated datagrams (version 2)")
    m = re.search(r"```python\n(.*?)```", text[start:], re.S)
    assert m, "no Python example under 'Authenticated datagrams'"
    namespace = {}
    with tempfile.TemporaryDirectory() as d:
        with open(os.path.join(d, "reference.key"), "w") as f:
            f.write(bytes(range(32)).hex() + "\n")
        cwd = os.getcwd()
        os.chdir(d)
        try:
            exec(compile(m.group(1), "docs/interfaces.md", "exec"), namespace)
        finally:
            os.chdir(cwd)
    return namespace


class InterfacesDocTest(unittest.TestCase):
    def test_daemon_state_codes(self):
        self.assertEqual(doc_table("daemon_state"), code_table("DaemonState"))

    def test_fault_cause_codes(self):
        self.assertEqual(doc_table("fault_code"), code_table("FaultCause"))

    def test_qp_status_codes(self):
        self.assertEqual(doc_table("qp_status"), code_table("QpStatus"))

    def test_reference_phase_codes(self):
        self.assertEqual(doc_inline("reference_phase"), code_table("ShaperPhase"))

    def test_reference_source_codes(self):
        self.assertEqual([n for _, n in doc_inline("reference_source")],
                         [e[1:].lower() for e in enumerators("ReferenceSource")])

    def test_datagram_rejection_counters(self):
        text = doc()
        start = text.index("| counter | rejected when |")
        documented = re.findall(r"^\| `(\w+)` \|", text[start:text.index("\n\n", start)], re.M)
        self.assertEqual(documented, [n for _, n in code_table("DatagramStatus")][1:])

    def test_signing_example(self):
        ns = signing_example()
        self.assertEqual(ns["key"], bytes(range(32)))
        # The version 1 datagram of the doc's inline struct.pack, two samples.
        v1 = struct.pack("<IHHQdd", 0x43434652, 1, 2, 42, 12.5, 0.01) + \
            struct.pack("<6d", 0.5, -0.25, -9.75, 0.125, -0.0625, 0.03125) + \
            struct.pack("<6d", 1.5, -1.25, -9.5, 0.25, -0.125, 0.0625)
        signed = ns["sign"](v1, ns["key"], 7, 1700000000123456789)
        self.assertEqual(len(signed), 32 + 2 * 48 + 48)
        self.assertEqual(struct.unpack_from("<H", signed, 4)[0], 2)
        self.assertEqual(signed[6:len(v1)], v1[6:])
        self.assertEqual(struct.unpack_from("<IIq", signed, len(v1)), (7, 0, 1700000000123456789))
        self.assertEqual(signed[-32:].hex(),
                         "92767d0462d79bafd3b8f91b58fd22eb5303ebea6737c5eac36321f69559f28e")
        # Without a time: the sender's CLOCK_REALTIME now.
        import time
        now = time.clock_gettime_ns(time.CLOCK_REALTIME)
        sent = struct.unpack_from("<q", ns["sign"](v1, ns["key"], 7), len(v1) + 8)[0]
        self.assertLess(abs(sent - now), 10**9)

    def test_a_changed_enum_would_fail(self):
        # The parsers read what they should: a shuffled table differs.
        table = code_table("DaemonState")
        self.assertGreater(len(table), 5)
        self.assertNotEqual(table, [(c, n) for c, (_, n) in zip(range(len(table)),
                                                               reversed(table))])


if __name__ == "__main__":
    unittest.main(argv=sys.argv[:1])
