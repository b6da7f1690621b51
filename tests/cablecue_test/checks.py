"""The test scripts' list of checks."""


class Checks:
    """check(ok, what) prints "ok" or "FAIL" and what, keeps the failed ones in `failures`, and
    returns ok."""

    def __init__(self):
        self.failures = []

    def __call__(self, ok, what):
        print(("  ok   " if ok else "  FAIL ") + what, flush=True)
        if not ok:
            self.failures.append(what)
        return ok
