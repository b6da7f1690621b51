"""A cablecued session against cablecue-sim's emulated drives, for the demo (tools/demo) and the
HIL test (tests/hil/daemon_lifecycle.py): writes a configuration that includes the shipped
machine, controller, plant and estimator files unchanged and overrides only where the daemon
talks and writes (CAN interface or unix link, UDP port, telemetry directory, command socket),
starts the emulator and the daemon, and talks to the daemon through cablecuectl --json."""
import json
import os
import re
import signal
import socket
import subprocess
import threading
import time


class Checks:
    """The test scripts' checks: check(ok, what) prints "ok" or "FAIL" and what, keeps the failed
    ones in `failures`, and returns ok."""

    def __init__(self):
        self.failures = []

    def __call__(self, ok, what):
        print(("  ok   " if ok else "  FAIL ") + what, flush=True)
        if not ok:
            self.failures.append(what)
        return ok


class Session:
    def __init__(self, bindir, out, config_dir, iface=None, window_us=20000, heartbeat_ms=300,
                 rpdo_timeout_ms=250, port=47811, fade_time=None, overrun_cycles=None,
                 estimator_overrides=None, allow_fault_injection=False,
                 missing_pdo_fault_count=None):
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
        can = ["can:"]
        if iface:
            can += ["  backend: socketcan", "  interface: %s" % iface]
        else:
            can += ["  backend: unix_link", "  unix_link_path: '%s'" % self.link]
        can += ["  tpdo_window_us: %d" % window_us, "  heartbeat_consumer_ms: %d" % heartbeat_ms,
                "  drive_rpdo_timeout_ms: %d" % rpdo_timeout_ms]
        if missing_pdo_fault_count is not None:
            can.append("  missing_pdo_fault_count: %d" % missing_pdo_fault_count)
        reference = ["  reference:", "    port: %d" % port]
        if fade_time is not None:
            reference.append("    fade_time: %g" % fade_time)
        safety = [] if overrun_cycles is None else ["  safety:",
                                                    "    overrun_cycles: %d" % overrun_cycles]
        daemon = ["daemon:", "  realtime:", "    allow_non_realtime: true"] + safety + reference + [
            "  telemetry:", "    directory: '%s/telemetry'" % self.out,
            "  command:", "    socket_path: '%s'" % self.sock,
            "    allow_fault_injection: %s" % ("true" if allow_fault_injection else "false")]
        self._write("can.yaml", "\n".join(can) + "\n")
        self._write("daemon.yaml", "\n".join(daemon) + "\n")
        # A copy of the controller file, so that a test may edit it and reload.
        self._write("controller.yaml", open(os.path.join(self.config_dir, "controller.yaml")).read())
        # A copy of the estimator file with `estimator_overrides` {key: value} applied.
        estimator = open(os.path.join(self.config_dir, "estimator.yaml")).read()
        for key, value in (estimator_overrides or {}).items():
            estimator = re.sub(r"(?m)^(  %s:) *[^ #]+" % re.escape(key), r"\g<1> %s" % value,
                               estimator)
        self._write("estimator.yaml", estimator)
        c = self.config_dir
        self._write("cablecue.yaml",
                    "include: ['%s/machine.yaml', controller.yaml, '%s/plant.yaml', "
                    "estimator.yaml, can.yaml, daemon.yaml]\n" % (c, c))
        self.config = os.path.join(self.out, "cablecue.yaml")

    def _write(self, name, text):
        with open(os.path.join(self.out, name), "w") as f:
            f.write(text)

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


# Inside a busy UML the emulator answers SYNCs late enough that one window can hold TPDOs of two
# SYNCs (no SYNC counter on the wire): lengths from two instants, a residual of a few mm. Not what
# a real bus does: the HIL tests widen these estimator limits there only.
UML_ESTIMATOR_OVERRIDES = {"residual_rms_max": "5.0e-3", "normalized_residual_max": "8.0e-3",
                           "rate_residual_rms_max": "0.5"}


def add_hil_arguments(ap):
    """The command-line options the HIL scripts share (tests/hil/daemon-test, fault-test)."""
    ap.add_argument("--bindir", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--config-dir", required=True, help="the repository's config/")
    ap.add_argument("--maneuver", required=True)
    ap.add_argument("--iface", help="SocketCAN interface (else the unix link)")
    ap.add_argument("--iface-from-env", action="store_true",
                    help="the interface run-on-vcan created ($CAN_IFACE)")
    ap.add_argument("--window-us", type=int, default=20000)
    ap.add_argument("--heartbeat-ms", type=int, default=300)
    ap.add_argument("--rpdo-timeout-ms", type=int, default=250)
    ap.add_argument("--overrun-cycles", type=int, help="daemon.safety.overrun_cycles")
    ap.add_argument("--missing-pdo-cycles", type=int, help="can.missing_pdo_fault_count")
    ap.add_argument("--port", type=int, default=47811)
    ap.add_argument("--uml", action="store_true",
                    help="inside User-Mode Linux: slow system calls and sleeps, stalls")


def hil_session(a, **options):
    """A Session from add_hil_arguments' options (paths made absolute, $CAN_IFACE resolved),
    with the UML estimator limits under --uml."""
    if a.iface_from_env:
        a.iface = os.environ.get("CAN_IFACE", "vcan0")
    a.bindir, a.maneuver = os.path.abspath(a.bindir), os.path.abspath(a.maneuver)
    a.config_dir = os.path.abspath(a.config_dir)
    return Session(a.bindir, a.out, a.config_dir, iface=a.iface, window_us=a.window_us,
                   heartbeat_ms=a.heartbeat_ms, rpdo_timeout_ms=a.rpdo_timeout_ms, port=a.port,
                   overrun_cycles=a.overrun_cycles,
                   missing_pdo_fault_count=a.missing_pdo_cycles,
                   estimator_overrides=UML_ESTIMATOR_OVERRIDES if a.uml else None, **options)
