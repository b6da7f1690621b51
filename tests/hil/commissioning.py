#!/usr/bin/python3
"""HIL test of the drives' start-up (docs/commissioning.md): cablecued against cablecue-sim's
factory drives, with `can.identity` set to the emulated product.

1. Node 3 reports another product code: the start-up fails with `start_up_failed` from node 3,
   the log names the object, the expected and the reported value; nothing is written to node 3
   (read from the drive: its factory PDO layout), node 2 before it is configured, no drive is
   enabled, and `enable` is refused.
2. Node 3 is right again, but node 5 cannot map the torque actual value (0x6077:00) that
   can.yaml puts in TPDO1: after fault-reset the start-up fails at node 5 with the drive's SDO
   abort 0x06040041 and its CiA 301 meaning.
3. Node 5 mended, fault-reset: every drive is configured, `enable` holds the platform.
   Node 3 then reboots while holding: drive_rebooted, its configuration lost (read from the
   drive), not enabled again until fault-reset has configured it again.
4. `cablecuectl sdo` is refused while holding; disabled, it reads the identity and the device
   name (a segmented upload), writes a vendor object (read back from the drive itself), and an
   abort is named with its meaning. SIGTERM ends the daemon with exit status 0.

Writes OUT/commissioning-check.json with every figure; exits 1 when a check failed."""
import argparse
import json
import os
import re
import subprocess
import sys
import time

from cablecue_test.checks import Checks
from cablecue_test.session import add_hil_arguments, hil_session

# The emulated drive's identity (emulation::DriveIdentity), which can.identity expects here.
VENDOR, PRODUCT, REVISION = 0x00000CAB, 0x00001802, 0x00010000
WRONG_PRODUCT = 0x00001803

check = Checks()


def sdo(d, *args):
    """cablecuectl sdo ARGS; right after a disable the drives may still report their power
    stages on, and the daemon refuses until they are off: asked again for up to 2 s."""
    end = time.monotonic() + 2.0
    while True:
        r = d.ctl("sdo", *args)
        if r.get("ok") or "only while the drives are disabled" not in r.get("error", "") or \
                time.monotonic() > end:
            return r
        time.sleep(0.1)


def main():
    ap = argparse.ArgumentParser()
    add_hil_arguments(ap)
    a = ap.parse_args()
    d = hil_session(a, can_overrides={"identity": {"vendor_id": VENDOR, "product_code": PRODUCT,
                                                   "revision": REVISION}})
    os.chdir(d.out)
    figures = {}
    check(d.start_simulator(), "cablecue-sim started")
    try:
        check(d.sim_command("identity 3 %#x %#x %#x" % (VENDOR, WRONG_PRODUCT, REVISION)) == "ok",
              "node 3 reports product code %#x" % WRONG_PRODUCT)
        d.start_daemon()

        # 1. A wrong identity: nothing written to that drive, nothing enabled.
        s = d.wait_state({"holding", "fault", "disabled"}, 30)
        fault = s.get("fault") or {}
        check(s.get("state") == "fault" and fault.get("cause") == "start_up_failed" and
              fault.get("source") == 3,
              "wrong identity: start_up_failed from node 3 (got %s, %s)" % (s.get("state"), fault))
        m = d.wait_log(r"drive start-up failed: (node 3: identity 0x1018:02 \(product code\) "
                       r"expected 0x%08X, got 0x%08X)" % (PRODUCT, WRONG_PRODUCT))
        check(m is not None, "the log names node, object, expected and got")
        figures["identity_message"] = m.group(1) if m else None
        powered = [x["node"] for x in s.get("drives", []) if x.get("power") == "operation enabled"]
        check(not powered, "no drive enabled (enabled: %s)" % powered)
        # Read from the drives as a drive tool would: node 2 (before node 3) was configured,
        # node 3 is as it left the factory (TPDO1 maps 2 objects, TPDO2 not valid).
        od = {(n, o): d.sim_command("od %d %s" % (n, o)) for n in (2, 3)
              for o in ("0x1A00 0", "0x1801 1")}
        figures["od_after_identity_mismatch"] = {"%d %s" % k: v for k, v in od.items()}
        check(od[(2, "0x1A00 0")] == "ok 0x00000003" and od[(2, "0x1801 1")] == "ok 0x00000282",
              "node 2 configured as can.yaml says: %s, %s" % (od[(2, "0x1A00 0")],
                                                             od[(2, "0x1801 1")]))
        check(od[(3, "0x1A00 0")] == "ok 0x00000002" and
              od[(3, "0x1801 1")].startswith("ok 0x8"),
              "nothing written to node 3: %s, %s" % (od[(3, "0x1A00 0")], od[(3, "0x1801 1")]))
        r = d.ctl("enable")
        check(not r.get("ok"), "enable refused after a failed start-up: %s" % r.get("error"))
        # The engineer asks the drive itself what it is (the drives are pre-operational).
        r = d.ctl("sdo", "read", "3", "0x1018", "2")
        check(r.get("ok") and r.get("value") == WRONG_PRODUCT,
              "sdo read 3 0x1018 2 in fault: the drive reports %#x (%s)" % (WRONG_PRODUCT, r))

        # 2. An SDO abort at start-up, named with its CiA 301 meaning.
        check(d.sim_command("identity 3 %#x %#x %#x" % (VENDOR, PRODUCT, REVISION)) == "ok",
              "node 3 the right product again")
        check(d.sim_command("not-mappable 5 0x6077 0") == "ok",
              "node 5 cannot map 0x6077:00")
        t_reset = time.monotonic()
        r = d.ctl("fault-reset")
        check(r.get("ok"), "fault-reset accepted: %s" % r)
        m = None
        end = time.monotonic() + 30
        while m is None and time.monotonic() < end:
            m = re.search(r"drive start-up failed: (node 5: SDO write 0x1A00:0\d aborted "
                          r"0x06040041 \(object cannot be mapped to the PDO\))", d.log())
            time.sleep(0.1)
        check(m is not None, "the drive's abort named: node 5, the object, 0x06040041 and its "
              "meaning")
        figures["abort_message"] = m.group(1) if m else None
        s = d.wait_state({"fault"}, 5)
        fault = s.get("fault") or {}
        check(fault.get("cause") == "start_up_failed" and fault.get("source") == 5,
              "SDO abort: start_up_failed from node 5 (got %s)" % fault)

        # 3. Mended: the start-up completes and the platform is held.
        check(d.sim_command("not-mappable 5 0 0") == "ok", "node 5 maps everything again")
        t_reset = time.monotonic()
        r = d.ctl("fault-reset")
        check(r.get("ok"), "fault-reset accepted: %s" % r)
        # daemon.enable_at_start enables once the encoders are calibrated (home_at_start).
        s = d.wait_state({"holding"}, 30)
        if s.get("state") == "disabled":
            r = d.ctl("enable")
            check(r.get("ok"), "enable accepted once configured: %s" % r)
            s = d.wait_state({"holding"}, 15)
        figures["fault_reset_to_holding_s"] = round(time.monotonic() - t_reset, 2)
        check(s.get("state") == "holding", "holding after the start-up (got %s, %s)"
              % (s.get("state"), s.get("fault")))
        forces = [x.get("cable_force_N", 0) for x in s.get("drives", [])]
        figures["holding_forces_N"] = [round(f) for f in forces]
        check(len(forces) == 8 and min(forces) > 100,
              "every cable reads its force once configured: %s" % figures["holding_forces_N"])

        # 3b. Node 3 reboots while holding: it has lost its configuration (read from the drive:
        # the factory TPDO2), it is a fault, and it is enabled again only after fault-reset and
        # a new start-up (its TPDO2 configured again).
        check(d.sim_command("reboot 3") == "ok", "node 3 reboots")
        s = d.wait_state({"fault"}, 10)
        fault = s.get("fault") or {}
        check(fault.get("cause") == "drive_rebooted" and fault.get("source") == 3,
              "drive_rebooted from node 3 (got %s)" % fault)
        od = d.sim_command("od 3 0x1801 1")
        check(od.startswith("ok 0x8"), "node 3 lost its configuration: TPDO2 %s" % od)
        time.sleep(1.0)
        s = d.status()
        node3 = [x.get("power") for x in s.get("drives", []) if x.get("node") == 3]
        check(s.get("state") == "fault" and node3 != ["operation enabled"],
              "not enabled again before fault-reset (%s, node 3 %s)" % (s.get("state"), node3))
        t_reset = time.monotonic()
        check(d.ctl("fault-reset").get("ok"), "fault-reset accepted")
        s = d.wait_state({"disabled"}, 30)
        check(s.get("state") == "disabled", "the drives started up again (got %s)" % s.get("state"))
        od = d.sim_command("od 3 0x1801 1")
        check(od == "ok 0x00000283", "node 3 configured again: TPDO2 %s" % od)
        check(d.ctl("enable").get("ok"), "enable accepted")
        s = d.wait_state({"holding"}, 15)
        figures["reboot_fault_reset_to_holding_s"] = round(time.monotonic() - t_reset, 2)
        check(s.get("state") == "holding", "holding again (got %s)" % s.get("state"))

        # 4. An engineer's access to the drives' objects (cablecuectl sdo), only while the
        # drives are disabled.
        r = d.ctl("sdo", "read", "3", "0x1018", "2")
        check(not r.get("ok") and "only while the drives are disabled" in r.get("error", ""),
              "sdo read refused while holding: %s" % r.get("error"))
        check(d.ctl("disable").get("ok"), "disable accepted")
        s = d.wait_state({"disabled"}, 15)
        check(s.get("state") == "disabled", "disabled (got %s)" % s.get("state"))
        r = sdo(d, "read", "3", "0x1018", "2")
        check(r.get("ok") and r.get("value") == PRODUCT and r.get("raw") == "0x%08X" % PRODUCT,
              "sdo read 3 0x1018 2: the product code (%s)" % r)
        r = d.ctl("sdo", "read", "1", "0x1008", "0", "string")
        check(r.get("ok") and r.get("value") == "cablecue winch drive",
              "sdo read 1 0x1008 0 string: the device name, a segmented upload (%s)" % r)
        r = d.ctl("sdo", "write", "2", "0x2100", "1", "u32", "0xCAFE")
        check(r.get("ok"), "sdo write 2 0x2100 1 u32 0xCAFE accepted (%s)" % r)
        od = d.sim_command("od 2 0x2100 1")
        check(od == "ok 0x0000CAFE", "the drive holds the value written: %s" % od)
        r = d.ctl("sdo", "read", "1", "0x6078", "0")
        check(not r.get("ok") and "aborted 0x06020000 (object does not exist in the object "
              "dictionary)" in r.get("error", ""), "an abort named: %s" % r.get("error"))
        human = subprocess.run([os.path.join(a.bindir, "cablecuectl"), "--socket", d.sock, "sdo",
                                "read", "3", "0x1018", "2"], capture_output=True, text=True)
        figures["sdo_read_human"] = human.stdout.strip()
        check(human.returncode == 0 and human.stdout.strip() ==
              "node 3 0x1018:02 u32 = %d (0x%08X)" % (PRODUCT, PRODUCT),
              "the human output: %s" % human.stdout.strip())
        check(d.terminate_daemon() == 0, "SIGTERM: exit status 0")
    finally:
        d.close()
    figures["failures"] = check.failures
    with open(os.path.join(d.out, "commissioning-check.json"), "w") as f:
        json.dump(figures, f, indent=2)
    print(json.dumps(figures, indent=2))
    return 1 if check.failures else 0


if __name__ == "__main__":
    sys.exit(main())
