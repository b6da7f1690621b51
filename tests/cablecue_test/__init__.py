"""Test support of cablecue (tests only, never imported by the product or its tools).

- `checks`: the HIL scripts' ok/FAIL list.
- `session`: the HIL scripts' shared command-line options and the session they start
  (on top of tools/cablecue_session.py, the daemon session the demo uses too).
- `datagram`: reference datagrams for the tests, the valid ones and one per rejection class.
- `contract`: checks of the form of the files the tools exchange (docs/interfaces.md), also a
  command line: `python3 -m cablecue_test.contract KIND FILE`.

Import with `tests/` and `tools/` on PYTHONPATH (the CMake test definitions and the wrapper
scripts set it)."""
