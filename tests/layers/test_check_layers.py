"""The layer check (check_layers.py) passes on the repository and fails, naming the file, the line
and the rule, on a copy of it with one forbidden dependency planted: core → drivers, core → daemon,
config → daemon, the daemon → a tool's header, the daemon → the test doubles, and a product
library linking a tool's library.

Run: /usr/bin/python3 tests/layers/test_check_layers.py [SOURCE_DIR]"""
import os
import shutil
import subprocess
import sys
import tempfile
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
SOURCE = os.path.abspath(sys.argv[1] if len(sys.argv) > 1 else os.path.join(HERE, "..", ".."))
CHECK = os.path.join(HERE, "check_layers.py")
# What the check reads: the product's folders and the tools (for their headers and libraries).
FOLDERS = ["core", "platform", "formats", "drivers", "emulation", "config", "daemon", "tools"]


def run(root):
    p = subprocess.run([sys.executable, CHECK, "--root", root], capture_output=True, text=True)
    return p.returncode, p.stdout + p.stderr


class LayerCheck(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.mkdtemp(prefix="check-layers-")
        for folder in FOLDERS:
            src = os.path.join(SOURCE, folder)
            if os.path.isdir(src):
                shutil.copytree(src, os.path.join(self.tmp, folder),
                                ignore=shutil.ignore_patterns("build*", "*.csv"))

    def tearDown(self):
        shutil.rmtree(self.tmp)

    def plant(self, path, line, before=None):
        """Adds `line` to the file at `path` (relative), after its first line or before `before`."""
        full = os.path.join(self.tmp, path)
        text = open(full, encoding="utf-8").read()
        if before is None:
            first, rest = text.split("\n", 1)
            text = first + "\n" + line + "\n" + rest
        else:
            self.assertIn(before, text)
            text = text.replace(before, line + "\n" + before, 1)
        open(full, "w", encoding="utf-8").write(text)
        return text.split("\n").index(line) + 1

    def expect_rejected(self, path, line_no, words):
        rc, out = run(self.tmp)
        self.assertEqual(rc, 1, out)
        self.assertIn(f"{path}:{line_no}:", out)
        for w in words:
            self.assertIn(w, out)

    def test_the_repository_follows_the_layers(self):
        rc, out = run(SOURCE)
        self.assertEqual(rc, 0, out)
        self.assertIn("every include and link follows the layers", out)

    def test_the_copy_follows_them_too(self):
        rc, out = run(self.tmp)
        self.assertEqual(rc, 0, out)

    def test_core_including_drivers_is_refused(self):
        path = "core/model/src/robot_model.cpp"
        n = self.plant(path, '#include "cablecue/drivers/can_bus.hpp"')
        self.expect_rejected(path, n, ["(drivers)", "the model layer may use only nothing of ours"])

    def test_control_including_the_daemon_is_refused(self):
        path = "core/control/include/cablecue/control/rti_controller.hpp"
        n = self.plant(path, '#include "cablecue/daemon/supervisor.hpp"')
        self.expect_rejected(path, n, ["(daemon)", "the control layer may use only"])

    def test_config_including_the_daemon_is_refused(self):
        path = "config/src/configuration.cpp"
        n = self.plant(path, '#include "cablecue/daemon/telemetry.hpp"')
        self.expect_rejected(path, n, ["(daemon)", "the config layer may use only"])

    def test_the_daemon_including_a_tool_is_refused(self):
        path = "daemon/src/control_cycle.cpp"
        n = self.plant(path, '#include "replay/replay.hpp"')
        self.expect_rejected(path, n, ["(tools)", "the daemon layer may use only"])

    def test_the_daemon_including_the_test_doubles_is_refused(self):
        path = "daemon/src/daemon.cpp"
        n = self.plant(path, '#include "cablecue/emulation/fake_can_bus.hpp"')
        self.expect_rejected(path, n, ["(emulation)", "the daemon layer may use only"])

    def test_a_product_library_linking_a_tool_is_refused(self):
        cmake = os.path.join(self.tmp, "formats", "CMakeLists.txt")
        with open(cmake, "a", encoding="utf-8") as f:
            f.write("target_link_libraries(cablecue_formats PUBLIC cablecue_replay)\n")
        rc, out = run(self.tmp)
        self.assertEqual(rc, 1, out)
        self.assertIn("formats/CMakeLists.txt: cablecue_formats (formats) links cablecue_replay (tools)",
                      out)


if __name__ == "__main__":
    unittest.main(argv=[sys.argv[0], "-v"])
