"""Checks of the form of the files cablecue's tools exchange, as docs/interfaces.md specifies
them: the replay JSON summary, the qpbench JSON summary, a QP dump, a reference CSV and a
reference datagram (one datagram's bytes in a file).

Each check returns the list of what is wrong, every entry naming the key (or the line, or the
byte offset) it is about; an empty list is a pass. Keys beyond the required ones are allowed:
the documents say "at least".

Command line (exit 0: the file has the form; 1: it has not, the problems on stderr; 2: usage):
    python3 -m cablecue_test.contract KIND FILE
    /usr/bin/python3 tests/cablecue_test/contract.py KIND FILE
KIND is one of replay, qpbench, qpdump, reference, datagram."""
import json
import math
import struct
import sys

NUMBER = "number"
INTEGER = "integer"
STRING = "string"

# Required keys of the JSON summaries: a dict is a nested object, a str the type of a leaf.
REPLAY_SUMMARY = {
    "reference": STRING, "controller": STRING, "strategy": STRING, "horizon": INTEGER,
    "plant": STRING, "steps": INTEGER,
    "rms": {"e_f": NUMBER, "e_omega": NUMBER, "e_y": NUMBER},
    "timing_ms": {phase: {"mean": NUMBER, "p99": NUMBER, "max": NUMBER}
                  for phase in ("preparation", "feedback", "total")},
    "qp_iterations": {"mean": NUMBER, "max": INTEGER},
    "qp_status": {"solved": INTEGER, "max_iter": INTEGER, "failed": INTEGER},
    "cable_force_N": {"min": NUMBER, "max": NUMBER},
    "violations": {"cable_force": INTEGER, "workspace": INTEGER, "velocity": INTEGER},
}

# Keys a replay summary may have (summaries of older replays do not): checked when present.
REPLAY_OPTIONAL_NUMBERS = ["rms.pe_f", "rms.pe_omega", "rms.pe_y"]

QPBENCH_SUMMARY = {
    "qps": INTEGER, "failed": INTEGER,
    "iterations": {"mean": NUMBER, "max": INTEGER},
    "solve_us": {"median": NUMBER, "max": NUMBER},
    "per_iteration_us": {"median": NUMBER},
}

REFERENCE_HEADER = ["t", "f_x", "f_y", "f_z", "omega_x", "omega_y", "omega_z"]

DATAGRAM_MAGIC = 0x43434652
DATAGRAM_VERSION = 1
DATAGRAM_VERSION_AUTHENTICATED = 2  # followed by the trailer
DATAGRAM_TRAILER = struct.Struct("<IIq32s")  # key_id, reserved, sent_unix_ns, MAC: 48 bytes
DATAGRAM_HEADER = struct.Struct("<IHHQdd")  # magic, version, n, sequence, t0, dt: 32 bytes
DATAGRAM_SAMPLE = struct.Struct("<6d")  # f_x, f_y, f_z, omega_x, omega_y, omega_z: 48 bytes
DATAGRAM_MAX_SAMPLES = 1000


def is_integer(v):
    return isinstance(v, int) and not isinstance(v, bool)


def is_number(v):
    """A finite JSON number (JSON has no NaN or infinity; Python's json reads them anyway)."""
    return (is_integer(v) or isinstance(v, float)) and math.isfinite(v)


def _type_name(v):
    return {dict: "object", list: "array", str: "string", bool: "boolean",
            type(None): "null"}.get(type(v), type(v).__name__)


def _check_keys(doc, spec, path, errors):
    if not isinstance(doc, dict):
        errors.append("%s: expected an object, got %s" % (path or "document", _type_name(doc)))
        return
    for key, want in spec.items():
        name = path + "." + key if path else key
        if key not in doc:
            errors.append("%s: missing" % name)
        elif isinstance(want, dict):
            _check_keys(doc[key], want, name, errors)
        elif want == STRING and not isinstance(doc[key], str):
            errors.append("%s: expected a string, got %s" % (name, _type_name(doc[key])))
        elif want == INTEGER and not is_integer(doc[key]):
            errors.append("%s: expected an integer, got %r" % (name, doc[key]))
        elif want == NUMBER and not is_number(doc[key]):
            errors.append("%s: expected a finite number, got %r" % (name, doc[key]))


def _get(doc, dotted):
    """doc's value at a dotted key, or None where the path is missing or not an object."""
    for key in dotted.split("."):
        if not isinstance(doc, dict) or key not in doc:
            return None
        doc = doc[key]
    return doc


def _check_not_negative(doc, keys, errors):
    for key in keys:
        v = _get(doc, key)
        if is_number(v) and v < 0:
            errors.append("%s: %r is negative" % (key, v))


def _check_order(doc, low, high, errors):
    a, b = _get(doc, low), _get(doc, high)
    if is_number(a) and is_number(b) and a > b:
        errors.append("%s: %r is above %s %r" % (low, a, high, b))


def check_replay(doc):
    """cablecue-replay --json: required keys and types, counts and times not negative,
    min <= max, mean <= max; the perceived errors rms.pe_* finite and not negative if present."""
    errors = []
    _check_keys(doc, REPLAY_SUMMARY, "", errors)
    if errors and not isinstance(doc, dict):
        return errors
    counts = ["horizon", "steps", "qp_iterations.max"] + \
             ["qp_status." + k for k in REPLAY_SUMMARY["qp_status"]] + \
             ["violations." + k for k in REPLAY_SUMMARY["violations"]]
    times = ["timing_ms.%s.%s" % (p, s) for p in REPLAY_SUMMARY["timing_ms"]
             for s in ("mean", "p99", "max")]
    for key in REPLAY_OPTIONAL_NUMBERS:
        v = _get(doc, key)
        if v is not None and not is_number(v):
            errors.append("%s: expected a finite number, got %r" % (key, v))
    _check_not_negative(doc, counts + times + ["rms.e_f", "rms.e_omega", "rms.e_y",
                                               "qp_iterations.mean"] + REPLAY_OPTIONAL_NUMBERS,
                        errors)
    _check_order(doc, "cable_force_N.min", "cable_force_N.max", errors)
    _check_order(doc, "qp_iterations.mean", "qp_iterations.max", errors)
    for phase in REPLAY_SUMMARY["timing_ms"]:
        _check_order(doc, "timing_ms.%s.mean" % phase, "timing_ms.%s.max" % phase, errors)
        _check_order(doc, "timing_ms.%s.p99" % phase, "timing_ms.%s.max" % phase, errors)
    return errors


def check_qpbench(doc):
    """cablecue-qpbench --json: required keys and types, failed <= qps, medians <= max."""
    errors = []
    _check_keys(doc, QPBENCH_SUMMARY, "", errors)
    if errors and not isinstance(doc, dict):
        return errors
    _check_not_negative(doc, ["qps", "failed", "iterations.mean", "iterations.max",
                              "solve_us.median", "solve_us.max", "per_iteration_us.median"],
                        errors)
    _check_order(doc, "failed", "qps", errors)
    _check_order(doc, "iterations.mean", "iterations.max", errors)
    _check_order(doc, "solve_us.median", "solve_us.max", errors)
    return errors


def _vector(stage, key, path, errors, length=None):
    """stage[key] as a list of finite numbers (None and an error when it is not one)."""
    v = stage.get(key)
    name = "%s.%s" % (path, key)
    if v is None:
        errors.append("%s: missing" % name)
        return None
    if not isinstance(v, list) or not all(is_number(x) for x in v):
        errors.append("%s: expected an array of finite numbers" % name)
        return None
    if length is not None and len(v) != length:
        errors.append("%s: %d entries, expected %d" % (name, len(v), length))
        return None
    return v


def _matrix(stage, key, path, errors, rows, cols):
    """stage[key] as a rows x cols list of rows of finite numbers (a 0 x n matrix is [])."""
    m = stage.get(key)
    name = "%s.%s" % (path, key)
    if m is None:
        errors.append("%s: missing" % name)
        return
    if not isinstance(m, list) or not all(isinstance(r, list) for r in m):
        errors.append("%s: expected an array of rows" % name)
        return
    if len(m) != rows:
        errors.append("%s: %d rows, expected %d" % (name, len(m), rows))
        return
    for i, r in enumerate(m):
        if len(r) != cols or not all(is_number(x) for x in r):
            errors.append("%s: row %d is not %d finite numbers" % (name, i, cols))
            return


def _bounds(stage, kind, size, path, errors):
    """idxb<kind>, lb<kind>, ub<kind>: indices into a vector of `size`, distinct, lb <= ub."""
    idx = stage.get("idxb" + kind)
    name = "%s.idxb%s" % (path, kind)
    if idx is None:
        errors.append("%s: missing" % name)
        return
    if not isinstance(idx, list) or not all(is_integer(i) for i in idx):
        errors.append("%s: expected an array of integers" % name)
        return
    if any(i < 0 or i >= size for i in idx):
        errors.append("%s: an index outside 0 ... %d" % (name, size - 1))
    if len(set(idx)) != len(idx):
        errors.append("%s: an index given twice" % name)
    lb = _vector(stage, "lb" + kind, path, errors, len(idx))
    ub = _vector(stage, "ub" + kind, path, errors, len(idx))
    if lb is not None and ub is not None:
        for j, (lo, hi) in enumerate(zip(lb, ub)):
            if lo > hi:
                errors.append("%s.lb%s[%d]: %r is above ub%s[%d] %r" % (path, kind, j, lo, kind,
                                                                       j, hi))
                break


def check_qpdump(doc):
    """One QP as the feedback phase solves it: N, x0 and N + 1 stages whose matrix sizes agree
    (nx of a stage from its Q, nu from its R; stage N has no input)."""
    errors = []
    if not isinstance(doc, dict):
        return ["document: expected an object, got %s" % _type_name(doc)]
    n = doc.get("N")
    if "N" not in doc:
        errors.append("N: missing")
    elif not is_integer(n) or n < 1:
        errors.append("N: expected an integer >= 1, got %r" % (n,))
    x0 = _vector(doc, "x0", "document", errors)
    stages = doc.get("stages")
    if "stages" not in doc:
        errors.append("stages: missing")
        return errors
    if not isinstance(stages, list) or not all(isinstance(s, dict) for s in stages):
        errors.append("stages: expected an array of objects")
        return errors
    if errors:
        return errors
    if len(stages) != n + 1:
        return errors + ["stages: %d stages, expected N + 1 = %d" % (len(stages), n + 1)]
    nx = []
    for k, s in enumerate(stages):
        q = s.get("Q")
        nx.append(len(q) if isinstance(q, list) else 0)
    if len(x0) != nx[0]:
        errors.append("x0: %d entries, stage 0 has nx = %d" % (len(x0), nx[0]))
    for k, s in enumerate(stages):
        path = "stages[%d]" % k
        _matrix(s, "Q", path, errors, nx[k], nx[k])
        _vector(s, "q", path, errors, nx[k])
        _bounds(s, "x", nx[k], path, errors)
        if k == n:
            for key in ("A", "B", "b", "S", "R", "r", "idxbu", "lbu", "ubu"):
                if s.get(key):
                    errors.append("%s.%s: stage N has no input, expected none" % (path, key))
            continue
        r = s.get("R")
        nu = len(r) if isinstance(r, list) else 0
        _matrix(s, "R", path, errors, nu, nu)
        _matrix(s, "S", path, errors, nu, nx[k])
        _vector(s, "r", path, errors, nu)
        _matrix(s, "A", path, errors, nx[k + 1], nx[k])
        _matrix(s, "B", path, errors, nx[k + 1], nu)
        _vector(s, "b", path, errors, nx[k + 1])
        _bounds(s, "u", nu, path, errors)
    return errors


def check_reference(text):
    """A reference CSV: `#` comment lines, the header, rows of 7 finite numbers, t strictly
    increasing, at least one row."""
    errors = []
    header_seen = False
    rows = 0
    last_t = None
    for number, line in enumerate(text.splitlines(), start=1):
        if line.startswith("#"):
            continue
        where = "line %d" % number
        if not header_seen:
            fields = [f.strip() for f in line.split(",")]
            if fields != REFERENCE_HEADER:
                return ["%s: header %r, expected %r" % (where, line, ",".join(REFERENCE_HEADER))]
            header_seen = True
            continue
        fields = line.split(",")
        if len(fields) != len(REFERENCE_HEADER):
            errors.append("%s: %d fields, expected %d" % (where, len(fields),
                                                         len(REFERENCE_HEADER)))
            continue
        try:
            values = [float(f) for f in fields]
        except ValueError:
            errors.append("%s: a field is not a number" % where)
            continue
        bad = [REFERENCE_HEADER[i] for i, v in enumerate(values) if not math.isfinite(v)]
        if bad:
            errors.append("%s: %s not finite" % (where, ", ".join(bad)))
            continue
        if last_t is not None and values[0] <= last_t:
            errors.append("%s: t = %r does not increase (previous %r)" % (where, values[0],
                                                                        last_t))
        last_t = values[0]
        rows += 1
        if len(errors) >= 20:
            errors.append("(further lines not checked)")
            break
    if not header_seen:
        errors.append("header: missing (expected %r)" % ",".join(REFERENCE_HEADER))
    elif rows == 0 and not errors:
        errors.append("rows: none after the header")
    return errors


def check_datagram(data):
    """One reference datagram: magic, version 1 or 2, n in 1 ... 1000, size 32 + 48 n (+ 48 for
    version 2's trailer, whose reserved field is 0), every value finite (dt only when n > 1, where
    it must also be positive). The MAC of version 2 is not checked (no key here)."""
    if len(data) < DATAGRAM_HEADER.size:
        return ["size: %d bytes, shorter than the %d-byte header" % (len(data),
                                                                     DATAGRAM_HEADER.size)]
    magic, version, n, _sequence, t0, dt = DATAGRAM_HEADER.unpack_from(data)
    errors = []
    if magic != DATAGRAM_MAGIC:
        errors.append("magic (offset 0): 0x%08X, expected 0x%08X" % (magic, DATAGRAM_MAGIC))
    if version not in (DATAGRAM_VERSION, DATAGRAM_VERSION_AUTHENTICATED):
        errors.append("version (offset 4): %d, expected %d or %d"
                      % (version, DATAGRAM_VERSION, DATAGRAM_VERSION_AUTHENTICATED))
    if not 1 <= n <= DATAGRAM_MAX_SAMPLES:
        errors.append("n (offset 6): %d, expected 1 ... %d" % (n, DATAGRAM_MAX_SAMPLES))
        return errors
    size = DATAGRAM_HEADER.size + n * DATAGRAM_SAMPLE.size
    trailer = DATAGRAM_TRAILER.size if version == DATAGRAM_VERSION_AUTHENTICATED else 0
    if len(data) != size + trailer:
        errors.append("size: %d bytes, expected %d for n = %d%s"
                      % (len(data), size + trailer, n, " and the trailer" if trailer else ""))
        return errors
    if trailer:
        _key_id, reserved, _sent, _mac = DATAGRAM_TRAILER.unpack_from(data, size)
        if reserved != 0:
            errors.append("reserved (offset %d): %d, expected 0" % (size + 4, reserved))
    if not math.isfinite(t0):
        errors.append("t0 (offset 16): %r not finite" % t0)
    if n > 1 and not (math.isfinite(dt) and dt > 0):
        errors.append("dt (offset 24): %r, expected a finite spacing > 0" % dt)
    names = ("f_x", "f_y", "f_z", "omega_x", "omega_y", "omega_z")
    for k in range(n):
        sample = DATAGRAM_SAMPLE.unpack_from(data, DATAGRAM_HEADER.size + k * DATAGRAM_SAMPLE.size)
        bad = [names[i] for i, v in enumerate(sample) if not math.isfinite(v)]
        if bad:
            errors.append("sample %d (offset %d): %s not finite"
                          % (k, DATAGRAM_HEADER.size + k * DATAGRAM_SAMPLE.size, ", ".join(bad)))
    return errors


def _load_json(path):
    with open(path) as f:
        return json.load(f)


def _load_text(path):
    with open(path) as f:
        return f.read()


def _load_bytes(path):
    with open(path, "rb") as f:
        return f.read()


# KIND -> (reader of the file, its check)
KINDS = {
    "replay": (_load_json, check_replay),
    "qpbench": (_load_json, check_qpbench),
    "qpdump": (_load_json, check_qpdump),
    "reference": (_load_text, check_reference),
    "datagram": (_load_bytes, check_datagram),
}


def check_file(kind, path):
    """The problems of the file at `path` as a `kind` (a read or parse error is one)."""
    read, check = KINDS[kind]
    try:
        content = read(path)
    except (OSError, ValueError) as e:  # json.JSONDecodeError and UnicodeDecodeError included
        return ["%s: cannot read: %s" % (path, e)]
    return check(content)


def main(argv):
    if len(argv) != 3 or argv[1] not in KINDS:
        print("usage: contract.py %s FILE" % "|".join(KINDS), file=sys.stderr)
        return 2
    kind, path = argv[1], argv[2]
    errors = check_file(kind, path)
    for e in errors:
        print("%s %s: %s" % (kind, path, e), file=sys.stderr)
    if not errors:
        print("%s %s: ok" % (kind, path))
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
