"""The repository stands on its own: no file in it reads, links or points at a sibling
directory outside the clone (a user's clone has none). Scans every file git knows of (tracked,
and untracked unless ignored) or, outside a git checkout, the tree without .git and build
directories.

Run: /usr/bin/python3 tests/unit/test_self_contained.py [SOURCE_DIR]"""
import os
import subprocess
import sys
import tempfile
import unittest

SOURCE = os.path.abspath(sys.argv[1] if len(sys.argv) > 1 else
                         os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))
# Written in two parts so that this file does not match itself.
FORBIDDEN = ["../" + "shared", "shared" + "/tools", "shared" + "/DESIGN", "/work" + "/shared"]
SKIP_DIRS = {".git", "build", "out"}


def files_of(root):
    """The repository's files, relative to root."""
    try:
        p = subprocess.run(["git", "-C", root, "ls-files", "-z", "--cached", "--others",
                            "--exclude-standard"], capture_output=True, check=True)
        return [f for f in p.stdout.decode().split("\0") if f]
    except (OSError, subprocess.CalledProcessError):
        found = []
        for top, dirs, names in os.walk(root):
            dirs[:] = [d for d in dirs if d not in SKIP_DIRS and not d.startswith("build")]
            found += [os.path.relpath(os.path.join(top, n), root) for n in names]
        return found


def references_outside(root):
    """(file, line number, text) of every line that names a forbidden path."""
    hits = []
    for name in files_of(root):
        path = os.path.join(root, name)
        if not os.path.isfile(path) or os.path.islink(path):
            continue
        with open(path, "rb") as f:
            data = f.read()
        if b"\0" in data[:8192]:  # binary (corpus entries, images)
            continue
        for number, line in enumerate(data.decode("utf-8", "replace").splitlines(), start=1):
            if any(word in line for word in FORBIDDEN):
                hits.append((name, number, line.strip()))
    return hits


class SelfContainedTest(unittest.TestCase):
    def test_no_file_points_outside_the_repository(self):
        hits = references_outside(SOURCE)
        self.assertEqual(hits, [], "\n".join("%s:%d: %s" % h for h in hits))

    def test_the_scan_finds_a_planted_reference(self):
        with tempfile.TemporaryDirectory() as d:
            os.makedirs(os.path.join(d, "docs"))
            with open(os.path.join(d, "docs", "a.md"), "w") as f:
                f.write("fine\nsee ../" + "shar" + "ed/DESIGN.md\n")
            with open(os.path.join(d, "run.sh"), "w") as f:
                f.write("python3 /wo" + "rk/sha" + "red/x.py\n")
            hits = sorted(references_outside(d))
            self.assertEqual([(h[0], h[1]) for h in hits],
                             [(os.path.join("docs", "a.md"), 2), ("run.sh", 1)])


if __name__ == "__main__":
    unittest.main(argv=sys.argv[:1])
