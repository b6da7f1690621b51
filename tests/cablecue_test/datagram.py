"""Reference datagrams for the tests, packed by the project's one Python packer
(tools/send_reference.py, `pack_datagram`): the sample at rest and one datagram per rejection
class of the daemon's reference input (docs/interfaces.md)."""
from send_reference import pack_datagram

# A platform at rest and upright: f = (0, 0, -9.81) m/s², ω = 0.
REST = (0.0, 0.0, -9.81, 0.0, 0.0, 0.0)


def datagram(seq, samples, n=None, magic=None, version=None, t0=0.0, dt=0.05):
    """pack_datagram with the tests' defaults (t0 = 0, dt = 50 ms); n, magic and version
    override the header's to break it."""
    broken = {k: v for k, v in (("n", n), ("magic", magic), ("version", version))
              if v is not None}
    return pack_datagram(seq, t0, dt, samples, **broken)


def bad_datagrams(seq_base):
    """One datagram per rejection class (name -> bytes); the names are the daemon's counters.
    old_sequence is old once this sender had a datagram with a sequence above 1 accepted."""
    good = datagram(seq_base, [REST])
    return {
        "too_short": good[:20],
        "bad_magic": datagram(seq_base + 1, [REST], magic=0xDEADBEEF),
        "bad_version": datagram(seq_base + 2, [REST], version=7),
        "count_out_of_range": datagram(seq_base + 3, [REST], n=0)[:32],
        "size_mismatch": datagram(seq_base + 4, [REST, REST], n=3),
        "non_finite": datagram(seq_base + 5, [(float("nan"),) + REST[1:]]),
        "out_of_range": datagram(seq_base + 6, [(500.0,) + REST[1:]]),
        "bad_spacing": datagram(seq_base + 7, [REST, REST], dt=50.0),
        "old_sequence": datagram(1, [REST]),
    }
