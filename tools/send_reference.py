#!/usr/bin/python3
"""Stream a reference CSV to cablecued's UDP reference input, one sample per datagram, in real
time: the short example sender of docs/interfaces.md (Python standard library only; copy it into
a vehicle simulation). `pack_datagram` is the project's one Python packer of the datagram; the
tests build theirs with it too. `sign_datagram` makes it an authenticated version 2 datagram.

usage: send_reference.py FILE.csv [--address 127.0.0.1] [--port 47800] [--rate-hz 20]
                                  [--duration S] [--key-file F --key-id N]

The file is read as docs/interfaces.md describes it (`#` comments, the header
t,f_x,f_y,f_z,omega_x,omega_y,omega_z, t increasing); the sample sent at time t after the start
is the file's linearly interpolated at t_first + t. With --key-file (64 hexadecimal digits, the
key of daemon.reference.authentication.key_file) and --key-id every datagram is signed, version
2, stamped with CLOCK_REALTIME when sent. Prints the number of datagrams sent on stderr; exits 1
when a file cannot be read or a datagram could not be sent."""
import argparse
import bisect
import hashlib
import hmac
import os
import socket
import stat
import struct
import sys
import time

MAGIC = 0x43434652  # "RFCC" read as a little-endian u32
VERSION = 1
VERSION_AUTHENTICATED = 2
TRAILER = struct.Struct("<IIq")  # key_id, reserved (0), sent_unix_ns; then the 32-byte MAC
KEY_BYTES = 32
MAX_SAMPLES = 1000
HEADER = struct.Struct("<IHHQdd")  # magic, version, n, sequence, t0, dt: 32 bytes
SAMPLE = struct.Struct("<6d")  # f_x, f_y, f_z, omega_x, omega_y, omega_z: 48 bytes
COLUMNS = ["t", "f_x", "f_y", "f_z", "omega_x", "omega_y", "omega_z"]
DEFAULT_PORT = 47800


def pack_datagram(sequence, t0, dt, samples, *, magic=MAGIC, version=VERSION, n=None):
    """The datagram of `samples` (each 6 numbers: f in m/s², ω in rad/s, platform frame).
    sequence: strictly increasing per sender; t0: time of the first sample on the sender's clock
    (s); dt: spacing of the samples (s, ignored by the daemon when there is one). magic, version
    and n (default len(samples)) are parameters only so that tests can break them."""
    count = len(samples) if n is None else n
    return HEADER.pack(magic, version, count, sequence, t0, dt) + \
        b"".join(SAMPLE.pack(*s) for s in samples)


def sign_datagram(datagram, key, key_id, sent_unix_ns=None, *, reserved=0):
    """The version 1 `datagram` as version 2: version 2, then key_id, reserved, sent_unix_ns (the
    sender's CLOCK_REALTIME in ns; default: now) and HMAC-SHA-256(key, all bytes before it).
    reserved is a parameter only so that tests can break it."""
    if sent_unix_ns is None:
        sent_unix_ns = time.clock_gettime_ns(time.CLOCK_REALTIME)
    body = datagram[:4] + struct.pack("<H", VERSION_AUTHENTICATED) + datagram[6:] + \
        TRAILER.pack(key_id, reserved, sent_unix_ns)
    return body + hmac.new(key, body, hashlib.sha256).digest()


def read_key_file(path):
    """The 32-byte key of a key file: 64 hexadecimal digits and an optional newline, in a file
    that group and others may not access (as the daemon requires)."""
    with open(path, "rb") as f:
        mode = stat.S_IMODE(os.fstat(f.fileno()).st_mode)
        text = f.read(67)
    if mode & 0o077:
        raise ValueError("%s: expected a key file readable only by its owner (mode 0600 or 0400),"
                         " got %04o" % (path, mode))
    digits = text[:-1] if text.endswith(b"\n") else text
    if len(digits) != 2 * KEY_BYTES or any(c not in b"0123456789abcdefABCDEF" for c in digits):
        raise ValueError("%s: expected 64 hexadecimal digits and an optional newline" % path)
    key = bytes.fromhex(digits.decode("ascii"))
    return key


def read_reference(path):
    """(times, samples) of a reference CSV."""
    times, samples = [], []
    with open(path) as f:
        lines = (line.strip() for line in f if not line.startswith("#"))
        header = next(lines, "")
        if header.split(",") != COLUMNS:
            raise ValueError("%s: header %r, expected %s" % (path, header, ",".join(COLUMNS)))
        for number, line in enumerate(lines, start=2):
            if not line:
                continue
            values = [float(v) for v in line.split(",")]
            if len(values) != 7 or (times and values[0] <= times[-1]):
                raise ValueError("%s: row %d: 7 numbers with t increasing expected" % (path,
                                                                                    number))
            times.append(values[0])
            samples.append(values[1:])
    if not times:
        raise ValueError("%s: no samples" % path)
    return times, samples


def interpolate(times, samples, t):
    """The sample at t (held at the ends)."""
    if t <= times[0]:
        return samples[0]
    if t >= times[-1]:
        return samples[-1]
    i = bisect.bisect_right(times, t)
    a = (t - times[i - 1]) / (times[i] - times[i - 1])
    return [x + a * (y - x) for x, y in zip(samples[i - 1], samples[i])]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("file")
    ap.add_argument("--address", default="127.0.0.1")
    ap.add_argument("--port", type=int, default=DEFAULT_PORT)
    ap.add_argument("--rate-hz", type=float, default=20.0, help="datagrams per second")
    ap.add_argument("--duration", type=float, help="s (default: the whole file)")
    ap.add_argument("--key-file", help="sign with this key (64 hex digits, mode 0600): version 2")
    ap.add_argument("--key-id", type=int, help="key id of the signed datagrams (0 … 2^32 - 1)")
    a = ap.parse_args()
    if (a.key_file is None) != (a.key_id is None) or \
            (a.key_id is not None and not 0 <= a.key_id < 2**32):
        ap.error("--key-file and --key-id go together; the key id is 0 … 4294967295")
    try:
        key = None if a.key_file is None else read_key_file(a.key_file)
        times, samples = read_reference(a.file)
    except (OSError, ValueError) as e:
        print("send_reference: %s" % e, file=sys.stderr)
        return 1
    duration = times[-1] - times[0] if a.duration is None else a.duration
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    start, sent, failed = time.monotonic(), 0, 0
    while True:
        t = sent / a.rate_hz
        if t > duration:
            break
        data = pack_datagram(sent + 1, times[0] + t, 0.0,
                             [interpolate(times, samples, times[0] + t)])
        if key is not None:
            data = sign_datagram(data, key, a.key_id)
        try:
            sock.sendto(data, (a.address, a.port))
        except OSError:
            failed += 1
        sent += 1
        time.sleep(max(0.0, start + sent / a.rate_hz - time.monotonic()))
    print("send_reference: %d datagrams to %s:%d, %d failed" % (sent, a.address, a.port, failed),
          file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
