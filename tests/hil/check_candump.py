#!/usr/bin/python3
"""Independent check of a HIL run from the candump log alone (plus what the master logged).

Decodes the bus with its own code (not the C++ decoders): before the first SYNC, each factory
drive's PDO configuration by the CiA 301 procedure, every written object read back (strict and
loss modes); per cycle one SYNC, then the 16 TPDOs,
the 8 RPDOs with the controlword/torque the master logged, only the configured ids with the
configured payload sizes; optionally frame loss, EMCY, heartbeat gaps and the drives' quick stop
after the master dies. Measures bits per cycle (exact, with stuff bits and CRC) and the time from
SYNC to the last TPDO (candump's kernel timestamps). Prints a JSON summary; exit 1 on failure.
"""
import argparse
import csv
import json
import re
import statistics
import sys

NODES = range(1, 9)
SYNC, NMT, MASTER_HB = 0x080, 0x000, 0x77F
SIZES = {SYNC: 0, NMT: 2, MASTER_HB: 1}
for n in NODES:
    SIZES.update({0x180 + n: 8, 0x280 + n: 8, 0x200 + n: 4, 0x080 + n: 8, 0x700 + n: 1,
                  0x600 + n: 8, 0x580 + n: 8})

LINE = re.compile(r"^\((\d+\.\d+)\)\s+\S+\s+([0-9A-Fa-f]{3})#([0-9A-Fa-f]*)\s*$")


def read_candump(path):
    frames = []
    with open(path) as f:
        for line in f:
            m = LINE.match(line.strip())
            if not m:
                continue
            frames.append((float(m.group(1)), int(m.group(2), 16), bytes.fromhex(m.group(3))))
    return frames


def crc15(bits):
    crc = 0
    for b in bits:
        nxt = b ^ ((crc >> 14) & 1)
        crc = (crc << 1) & 0x7FFF
        if nxt:
            crc ^= 0x4599
    return crc


def frame_bits(can_id, data):
    """Exact bits on the wire of a classical 11-bit frame, incl. stuff bits and 3-bit IFS."""
    bits = [0]  # SOF
    bits += [(can_id >> (10 - i)) & 1 for i in range(11)]
    bits += [0, 0, 0]  # RTR, IDE, r0
    bits += [(len(data) >> (3 - i)) & 1 for i in range(4)]
    for byte in data:
        bits += [(byte >> (7 - i)) & 1 for i in range(8)]
    crc = crc15(bits)
    bits += [(crc >> (14 - i)) & 1 for i in range(15)]
    stuffed, run, last = 0, 0, None
    for b in bits:
        run = run + 1 if b == last else 1
        last = b
        if run == 5:
            stuffed += 1
            run = 1
            last = 1 - b  # the stuff bit starts the next run
    return len(bits) + stuffed + 1 + 2 + 7 + 3  # CRC delimiter, ACK, EOF, IFS


def u16(d, at):
    return d[at] | d[at + 1] << 8


def i16(d, at):
    v = u16(d, at)
    return v - 0x10000 if v & 0x8000 else v


# The PDO layouts of config/can.yaml as mapping entries (index << 16 | sub << 8 | bits), and the
# COB-ID base of each: what the start-up must configure into the factory drives.
PDO_LAYOUTS = [  # (communication, mapping, COB-ID base, entries)
    (0x1800, 0x1A00, 0x180, [0x60410010, 0x60640020, 0x60770010]),
    (0x1801, 0x1A01, 0x280, [0x606C0020, 0x20000020]),
    (0x1400, 0x1600, 0x200, [0x60400010, 0x60710010]),
]
EXPEDITED_SIZE = {0x2F: 1, 0x2B: 2, 0x27: 3, 0x23: 4, 0x4F: 1, 0x4B: 2, 0x47: 3, 0x43: 4}


def configuration_errors(frames, n, until):
    """The CiA 301 PDO configuration of node n on the bus before `until` (the first SYNC): for each
    PDO of PDO_LAYOUTS, disabled (a write with COB-ID bit 31, or the drive already reporting it),
    mapping count 0, the entries in order, the count, then the COB-ID valid; every object written
    is read back afterwards."""
    writes, reads, answers = [], [], {}
    for t, cid, d in frames:
        if t >= until:
            break
        if len(d) != 8:
            continue
        index, sub = d[1] | d[2] << 8, d[3]
        if cid == 0x600 + n and d[0] in EXPEDITED_SIZE:
            writes.append((index, sub, int.from_bytes(d[4:4 + EXPEDITED_SIZE[d[0]]], "little"),
                           len(reads)))
        elif cid == 0x600 + n and d[0] == 0x40:
            reads.append((index, sub))
        elif cid == 0x580 + n and d[0] in EXPEDITED_SIZE:
            answers.setdefault((index, sub), int.from_bytes(d[4:4 + EXPEDITED_SIZE[d[0]]], "little"))
    errors = []
    for comm, mapping, base, entries in PDO_LAYOUTS:
        steps = [(mapping, 0, 0)] + [(mapping, k + 1, e) for k, e in enumerate(entries)] + \
                [(mapping, 0, len(entries)), (comm, 1, base + n)]
        pos, found = 0, []
        for index, sub, value in steps:
            while pos < len(writes) and writes[pos][:3] != (index, sub, value):
                pos += 1
            if pos == len(writes):
                errors.append(f"node {n}: 0x{index:04X}:{sub:02X} = 0x{value:X} never written "
                              f"(in order) before the first SYNC")
                break
            found.append(pos)
            pos += 1
        else:
            first = found[0]
            disabled = any(w[0] == comm and w[1] == 1 and w[2] & 0x80000000 for w in writes[:first])
            if not disabled and not answers.get((comm, 1), 0) & 0x80000000:
                errors.append(f"node {n}: 0x{mapping:04X} mapped while 0x{comm:04X}:01 was valid")
    for index, sub, value, reads_before in writes:
        if (index, sub) not in reads[reads_before:]:
            errors.append(f"node {n}: 0x{index:04X}:{sub:02X} written, never read back")
    return errors


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--candump", required=True)
    ap.add_argument("--master-log", required=True)
    ap.add_argument("--mode", default="strict", choices=["strict", "loss", "fault", "kill", "bus-off"])
    ap.add_argument("--sim-stats")
    ap.add_argument("--master-summary")
    ap.add_argument("--expect-emcy", help="NODE:CODE")
    ap.add_argument("--silent-node", type=int)
    ap.add_argument("--timeout-ms", type=float, default=300.0)
    ap.add_argument("--tolerance-ms", type=float, default=30.0)
    ap.add_argument("--json")
    a = ap.parse_args()

    errors = []
    frames = read_candump(a.candump)
    with open(a.master_log) as f:
        rows = [r for r in csv.DictReader(f) if r["sync_sent"] == "1"]

    for t, cid, d in frames:
        if cid not in SIZES:
            errors.append(f"unexpected id 0x{cid:03X} at {t}")
        elif len(d) != SIZES[cid]:
            errors.append(f"id 0x{cid:03X}: {len(d)} bytes, expected {SIZES[cid]}")

    syncs = [i for i, (_, cid, _) in enumerate(frames) if cid == SYNC]
    if a.mode in ("strict", "loss") and syncs:
        for n in NODES:  # the start-up: factory drives configured as can.yaml says
            errors += configuration_errors(frames, n, frames[syncs[0]][0])
    if len(syncs) != len(rows) and not (a.mode == "kill" and abs(len(syncs) - len(rows)) <= 1):
        errors.append(f"{len(syncs)} SYNCs on the bus, master logged {len(rows)} sent")
    cycles = min(len(syncs), len(rows))
    sync_times = [frames[i][0] for i in syncs]
    # A drive answers every SYNC once and in order, so the i-th TPDO of a node belongs to the
    # i-th SYNC even when the answer comes late (UML); the master's own frames (RPDOs) follow
    # their SYNC before the next one, so the SYNC window attributes them exactly.
    bus_missing = {}
    answer = {}  # (cycle, node, kind) -> time
    for n in NODES:
        for k, base in ((1, 0x180), (2, 0x280)):
            times = [t for t, cid, _ in frames if cid == base + n and sync_times and t >= sync_times[0]]
            bus_missing[(k, n)] = max(0, len(syncs) - len(times))
            if len(times) > len(syncs):
                errors.append(f"TPDO{k} of node {n}: {len(times)} frames for {len(syncs)} SYNCs")
            if a.mode in ("strict", "kill") and len(times) < len(syncs) - (1 if a.mode == "kill" else 0):
                errors.append(f"TPDO{k} of node {n}: {len(syncs) - len(times)} never on the bus")
            if a.mode in ("strict", "kill"):
                for c, t in enumerate(times[:len(syncs)]):
                    answer[(c, n, k)] = t
                    if t < sync_times[c]:
                        errors.append(f"cycle {c}: TPDO{k} of node {n} before its SYNC")
    bits, latencies = [], []
    for c in range(cycles):
        start = syncs[c]
        end = syncs[c + 1] if c + 1 < len(syncs) else len(frames)
        window = frames[start:end]
        bits.append(sum(frame_bits(cid, d) for _, cid, d in window))
        row = rows[c]
        got = [answer.get((c, n, k)) for n in NODES for k in (1, 2)]
        if all(t is not None for t in got):
            latencies.append((max(got) - sync_times[c]) * 1e3)
        for n in NODES:
            rpdo = [d for _, cid, d in window if cid == 0x200 + n]
            if len(rpdo) != 1:
                killed = a.mode == "kill" and c == cycles - 1  # killed within its last cycle
                if not killed and not (a.mode == "bus-off" and row["phase"] in ("down", "recover")):
                    errors.append(f"cycle {c}: {len(rpdo)} RPDOs for node {n}")
                continue
            cw, torque = u16(rpdo[0], 0), i16(rpdo[0], 2)
            if cw != int(row[f"cw{n}"]) or torque != int(row[f"torque{n}"]):
                errors.append(f"cycle {c} node {n}: bus cw=0x{cw:02X} torque={torque}, master "
                              f"logged cw=0x{int(row[f'cw{n}']):02X} torque={row[f'torque{n}']}")

    summary = {"cycles": cycles, "frames": len(frames)}
    if bits:
        summary["bits_per_cycle"] = {"mean": statistics.mean(bits), "max": max(bits)}
        summary["bus_load_percent_at_1Mbit_50ms"] = statistics.mean(bits) / 50e3 * 100
    if latencies:
        latencies.sort()
        summary["sync_to_last_tpdo_ms"] = {
            "mean": statistics.mean(latencies), "median": statistics.median(latencies),
            "p99": latencies[min(len(latencies) - 1, len(latencies) * 99 // 100)],
            "max": latencies[-1], "cycles": len(latencies)}

    def keyvals(path):
        out = {}
        with open(path) as f:
            for line in f:
                if "=" in line:
                    k, v = line.strip().split("=", 1)
                    out[k] = v
        return out

    if a.mode == "loss":
        sim = keyvals(a.sim_stats)
        master = keyvals(a.master_summary)
        injected = master_missing = master_late = bus_total = 0
        for n in NODES:
            for k in (1, 2):
                dropped = int(sim[f"node.{n}.tpdo{k}_dropped"])
                injected += dropped
                if bus_missing[(k, n)] != dropped:
                    errors.append(f"node {n} TPDO{k}: {bus_missing[(k, n)]} missing on the bus, "
                                  f"sim dropped {dropped}")
            m = int(master[f"node.{n}.missing_tpdo1"]) + int(master[f"node.{n}.missing_tpdo2"])
            on_bus = bus_missing[(1, n)] + bus_missing[(2, n)]
            if m < on_bus:
                errors.append(f"node {n}: master counted {m} missing, {on_bus} never on the bus")
            master_missing += m
            master_late += int(master[f"node.{n}.late_tpdos"])
            bus_total += on_bus
        # A TPDO missing from its window was lost, or came late (after the next SYNC: late; inside
        # the next window before that cycle's own: taken for it, whose own is then a duplicate).
        dup = int(master.get("duplicates", 0))
        summary["missing"] = {"master": master_missing, "on_bus": bus_total, "late": master_late,
                              "duplicates": dup}
        if master_missing != bus_total + master_late + dup:
            errors.append(f"master missing {master_missing} != lost {bus_total} + late "
                          f"{master_late} + duplicates {dup}")
        rate = injected / (16.0 * cycles) if cycles else 0
        summary["tpdo_loss_rate"] = rate
        if not 0.03 <= rate <= 0.07:
            errors.append(f"TPDO loss rate {rate:.3f} is not about 5 %")

    if a.expect_emcy:
        node, code = a.expect_emcy.split(":")
        node, code = int(node), int(code, 0)
        codes = [u16(d, 0) for _, cid, d in frames if cid == 0x080 + node]
        summary["emcy_codes"] = [f"0x{c:04X}" for c in codes]
        if code not in codes:
            errors.append(f"no EMCY 0x{code:04X} from node {node} on the bus ({summary['emcy_codes']})")

    if a.silent_node:
        n = a.silent_node
        hb = [t for t, cid, _ in frames if cid == 0x700 + n]
        gaps = [b - x for x, b in zip(hb, hb[1:])]
        summary["silent_node_longest_heartbeat_gap_ms"] = max(gaps) * 1e3 if gaps else None
        if not gaps or max(gaps) * 1e3 < a.timeout_ms:
            errors.append(f"node {n}: no heartbeat gap beyond {a.timeout_ms} ms on the bus")

    if a.mode == "kill":
        master_ids = {SYNC, MASTER_HB} | {0x200 + n for n in NODES}
        last = max(t for t, cid, _ in frames if cid in master_ids)
        stops = {}
        for t, cid, d in frames:
            n = cid - 0x080
            if t > last and n in NODES and u16(d, 0) in (0x8130, 0x8250) and n not in stops:
                stops[n] = (t - last) * 1e3
        summary["quick_stop_after_master_ms"] = stops
        for n in NODES:
            if n not in stops:
                errors.append(f"node {n}: no quick-stop EMCY after the master died")
            elif stops[n] > a.timeout_ms + a.tolerance_ms:
                errors.append(f"node {n}: quick stop {stops[n]:.1f} ms after the master's last frame")
        if a.sim_stats:
            sim = keyvals(a.sim_stats)
            for n in NODES:
                if sim[f"node.{n}.safety_stop"] == "none":
                    errors.append(f"node {n}: the emulator reports no safety stop")

    summary["errors"] = errors[:50]
    summary["error_count"] = len(errors)
    text = json.dumps(summary, indent=2)
    print(text)
    if a.json:
        with open(a.json, "w") as f:
            f.write(text + "\n")
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main())
