"""A cablecued session against cablecue-sim's emulated drives, for the demo (tools/demo,
tools/measure-latency) and the HIL tests (through tests/cablecue_test/session.py): writes a
configuration (with yaml.safe_dump) that includes the shipped machine, controller, plant and
estimator files unchanged and overrides only where the daemon talks and writes (CAN interface or
unix link, UDP port, telemetry directory, command socket), starts the emulator and the daemon,
and talks to the daemon through cablecuectl --json."""
import json
import os
import re
import signal
import shutil
import socket
import subprocess
import threading
import time

import yaml


class Session:
    def __init__(self, bindir, out, config_dir, iface=None, window_us=20000, heartbeat_ms=None,
                 rpdo_timeout_ms=250, port=47811, fade_time=None, overrun_cycles=None,
                 estimator_overrides=None, allow_fault_injection=False,
                 missing_pdo_fault_count=None, sdo_timeout_ms=None, can_overrides=None,
                 reference_overrides=None):
        """`heartbeat_ms` None: the shipped can.heartbeat_consumer_ms.
        `can_overrides` {key: value} go into the can section as given (e.g. can.identity),
        `reference_overrides` into daemon.reference (e.g. session_sender)."""
        self.bindir = os.path.abspath(bindir)
        self.out = os.path.abspath(out)
        self.config_dir = os.path.abspath(config_dir)
        self.iface = iface
        self.port = port
        self.sock = os.path.join(self.out, "cablecued.sock")
        self.link = "@cablecue-session-%d" % os.getpid()
        self.control = "@cablecue-sim-control-%d" % os.getpid()
        self.sim = None
        self.daemon = None
        os.makedirs(self.out, exist_ok=True)
        # The shipped can section, with only the link and the test's watchdogs overridden: the
        # session's drives are supervised as the shipped configuration supervises them, and
        # `self.can` says with what (e.g. heartbeat_consumer_ms, heartbeat_producer_ms).
        with open(os.path.join(self.config_dir, "can.yaml")) as f:
            can = yaml.safe_load(f)["can"]
        can.update({"backend": "socketcan", "interface": iface} if iface else
                   {"backend": "unix_link", "unix_link_path": self.link})
        can.update(tpdo_window_us=window_us, drive_rpdo_timeout_ms=rpdo_timeout_ms)
        if heartbeat_ms is not None:
            can["heartbeat_consumer_ms"] = heartbeat_ms
        if missing_pdo_fault_count is not None:
            can["missing_pdo_fault_count"] = missing_pdo_fault_count
        if sdo_timeout_ms is not None:
            can["sdo_timeout_ms"] = sdo_timeout_ms
        can.update(can_overrides or {})
        daemon = {"realtime": {"allow_non_realtime": True}}
        if overrun_cycles is not None:
            daemon["safety"] = {"overrun_cycles": overrun_cycles}
        daemon["reference"] = {"port": port}
        if fade_time is not None:
            daemon["reference"]["fade_time"] = float(fade_time)
        daemon["reference"].update(reference_overrides or {})
        daemon["telemetry"] = {"directory": os.path.join(self.out, "telemetry")}
        # The emulated platform starts at the homing pose (daemon.calibration_position): the
        # bench homes there at start; the calibration is kept in the session's directory.
        daemon["calibration"] = {"home_at_start": True}
        daemon["state_directory"] = os.path.join(self.out, "state")
        daemon["command"] = {"socket_path": self.sock,
                             "allow_fault_injection": bool(allow_fault_injection)}
        self.can = can
        self._write_yaml("can.yaml", {"can": can})
        self._write_yaml("daemon.yaml", {"daemon": daemon})
        # A copy of the controller file, so that a test may edit it and reload.
        shutil.copyfile(os.path.join(self.config_dir, "controller.yaml"),
                        self.path("controller.yaml"))
        # The estimator file, with `estimator_overrides` {key: value} applied (else a copy).
        if estimator_overrides:
            with open(os.path.join(self.config_dir, "estimator.yaml")) as f:
                estimator = yaml.safe_load(f)
            estimator["estimator"].update(estimator_overrides)
            self._write_yaml("estimator.yaml", estimator)
        else:
            shutil.copyfile(os.path.join(self.config_dir, "estimator.yaml"),
                            self.path("estimator.yaml"))
        c = self.config_dir
        self._write_yaml("cablecue.yaml", {"include": [
            os.path.join(c, "machine.yaml"), "controller.yaml", os.path.join(c, "plant.yaml"),
            "estimator.yaml", "can.yaml", "daemon.yaml"]})
        self.config = self.path("cablecue.yaml")

    def _write_yaml(self, name, document):
        with open(self.path(name), "w") as f:
            yaml.safe_dump(document, f, sort_keys=False)

    def path(self, name):
        return os.path.join(self.out, name)

    def start_simulator(self, timeout=10.0):
        cmd = [os.path.join(self.bindir, "cablecue-sim"), "--config", self.config,
               "--record", self.path("sim.csv"), "--stats", self.path("sim.stats"),
               "--ready-file", self.path("sim.ready"), "--control", self.control]
        cmd += ["--iface", self.iface] if self.iface else ["--unix", self.link]
        # The emulated drives stand for hardware: real-time priority where we may.
        if subprocess.run(["chrt", "-f", "70", "true"], capture_output=True).returncode == 0:
            cmd = ["chrt", "-f", "70"] + cmd
        if os.path.exists(self.path("sim.ready")):
            os.remove(self.path("sim.ready"))
        self.sim = subprocess.Popen(cmd, stdout=open(self.path("sim.out"), "w"),
                                    stderr=subprocess.STDOUT)
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if os.path.exists(self.path("sim.ready")):
                return True
            time.sleep(0.1)
        return False

    def start_daemon(self, notify=False, watchdog_usec=1000000, umask=None):
        """With `notify`, the daemon gets a NOTIFY_SOCKET (and WATCHDOG_USEC) as systemd would
        give it; what it sends is collected in `self.notifications` as (time, message). With
        `umask`, the daemon starts under that umask (e.g. 0, the worst case)."""
        env = dict(os.environ)
        self.notifications = []
        if notify:
            path = self.path("notify.sock")
            if os.path.exists(path):
                os.remove(path)
            self._notify = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
            self._notify.bind(path)
            self._notify.settimeout(0.2)
            self._notify_stop = False

            def listen():
                while not self._notify_stop:
                    try:
                        msg = self._notify.recv(4096).decode()
                    except socket.timeout:
                        continue
                    except OSError:
                        return
                    self.notifications.append((time.monotonic(), msg))

            self._notify_thread = threading.Thread(target=listen, daemon=True)
            self._notify_thread.start()
            env["NOTIFY_SOCKET"] = path
            env["WATCHDOG_USEC"] = str(watchdog_usec)
        self.daemon = subprocess.Popen(
            [os.path.join(self.bindir, "cablecued"), "--config", self.config,
             "--summary", self.path("summary.json")],
            stdout=open(self.path("daemon.out"), "w"), stderr=subprocess.STDOUT, env=env,
            preexec_fn=None if umask is None else (lambda: os.umask(umask)))

    def sim_command(self, command):
        """A control command of cablecue-sim (loss, silent, mute-pdos, fault, force-stuck, ...);
        its reply ("ok ..." or "error ...")."""
        p = subprocess.run([os.path.join(self.bindir, "cablecue-sim"), "--control", self.control,
                            "--command", command], capture_output=True, text=True, timeout=10)
        return (p.stdout + p.stderr).strip()

    def notified(self, text):
        """Times at which a notification containing `text` (e.g. "READY=1") arrived."""
        return [t for t, m in self.notifications if text in m.split("\n")]

    def ctl(self, *args, timeout=5.0):
        p = subprocess.run([os.path.join(self.bindir, "cablecuectl"), "--socket", self.sock,
                            "--json", "--timeout", str(timeout), *args],
                           capture_output=True, text=True, timeout=timeout + 5)
        try:
            return json.loads(p.stdout.strip().splitlines()[-1])
        except (ValueError, IndexError):
            return {"ok": False, "error": "no reply: " + p.stderr.strip()}

    def status(self):
        return self.ctl("status")

    def wait_state(self, states, timeout):
        end = time.monotonic() + timeout
        s = {}
        while time.monotonic() < end:
            s = self.status()
            if s.get("state") in states:
                return s
            time.sleep(0.1)
        return s

    def send(self, maneuver, *args):
        return subprocess.run([os.path.join(self.bindir, "cablecue-send"), "--port",
                               str(self.port), *args, maneuver], capture_output=True, text=True)

    def terminate_daemon(self, timeout=60):
        """SIGTERM; the exit status, or None when it did not exit in time."""
        if self.daemon is None or self.daemon.poll() is not None:
            return None if self.daemon is None else self.daemon.returncode
        self.daemon.send_signal(signal.SIGTERM)
        try:
            return self.daemon.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            return None

    def close(self):
        if getattr(self, "_notify", None) is not None:
            self._notify_stop = True
        if self.daemon is not None and self.daemon.poll() is None:
            if self.terminate_daemon(30) is None:
                self.daemon.kill()
        if self.sim is not None and self.sim.poll() is None:
            self.sim.send_signal(signal.SIGTERM)
            try:
                self.sim.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.sim.kill()

    def log(self):
        return open(self.path("daemon.out")).read()

    def wait_log(self, pattern, timeout=3.0):
        """The first match of the regular expression in the daemon's log, waiting up to
        timeout seconds: the monitor thread logs events after the cycle has applied them."""
        deadline = time.monotonic() + timeout
        while True:
            m = re.search(pattern, self.log())
            if m is not None or time.monotonic() > deadline:
                return m
            time.sleep(0.05)
