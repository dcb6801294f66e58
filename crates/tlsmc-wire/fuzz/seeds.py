"""Writes the wire fuzzers' named seed frames from docs/protocol.md's layout and zlib's CRC-32.

An implementation apart from the codec: tests/corpus.rs decodes these seeds and checks that Rust
encodes the same bytes. ``--upgrade`` also carries the corpus's version-1 frames (176 bytes, no
run id) over to version 2 (a zero run id at offset 28), so the coverage they found is kept.
Run from crates/tlsmc-wire/fuzz: ``python3 seeds.py [--upgrade]``.
"""

import struct
import sys
import zlib
from pathlib import Path

MAGIC = b"TLSM"
VERSION = 2
HEADER = "<4sBBBBIIIQI"  # magic, version, kind, joints, flags, seq, ack, ack_delay, timestamp, run
FRAME_LEN = 180
CORPUS = Path(__file__).parent / "corpus"


def frame(kind, joints, flags, seq, ack, ack_delay, ts, run, a, b=(), c=(), watchdog_us=None):
    """One frame: header, three 6-slot f64 blocks (a command's watchdog u32 where B starts), CRC."""
    head = struct.pack(HEADER, MAGIC, VERSION, kind, joints, flags, seq, ack, ack_delay, ts, run)
    block = lambda v: struct.pack("<6d", *(list(v) + [0.0] * (6 - len(v))))  # noqa: E731
    if watchdog_us is None:
        body = block(a) + block(b) + block(c)
    else:
        body = block(a) + struct.pack("<I", watchdog_us) + bytes(92)
    out = head + body
    assert len(out) == FRAME_LEN - 4
    return out + struct.pack("<I", zlib.crc32(out))


def named():
    """The frames tests/corpus.rs checks, plus run-id cases."""
    return {
        "state_1joint": frame(1, 1, 0x02, 7, 6, 120, 1_234_567_890_123, 0xA1B2C3D4, [0.5], [-1.25], [3.0]),
        "state_6joint_watchdog": frame(1, 6, 0x01, 1000, 999, 0, 5, 42, range(6), [0.1] * 6, [-1.0] * 6),
        "state_no_command": frame(1, 1, 0x04, 1, 0, 0, 1000, 0, [0.0], [0.0], [0.0]),
        "command_1joint": frame(2, 1, 0, 2, 1, 80, 2000, 0x00000001, [12.5], watchdog_us=3000),
        "command_end": frame(2, 1, 0x01, 3001, 3000, 40, 3_000_000, 0x5EED, [0.0], watchdog_us=3000),
        "command_6joint": frame(
            2, 6, 0, 0xFFFFFFFF, 0, 0, 1 << 63, 0xFFFFFFFF, [30.0, -30.0, 1e-9, -1e9, 0.0, 7.0], watchdog_us=0
        ),
    }


def upgrade(old):
    """A version-1 frame as version 2 (run 0 inserted), CRC recomputed."""
    new = old[:4] + bytes([VERSION]) + old[5:28] + bytes(4) + old[28:172]
    return new + struct.pack("<I", zlib.crc32(new))


def upgrade_stream(data):
    """Every CRC-valid version-1 frame inside `data` replaced by its version-2 form."""
    out, i = bytearray(), 0
    while i < len(data):
        w = data[i : i + 176]
        if len(w) == 176 and w[:5] == MAGIC + b"\x01" and zlib.crc32(w[:172]) == struct.unpack("<I", w[172:])[0]:
            out += upgrade(w)
            i += 176
        else:
            out.append(data[i])
            i += 1
    return bytes(out)


def main():
    seeds = named()
    for d in ("decode", "decode_sealed"):
        for name, b in seeds.items():
            (CORPUS / d / name).write_bytes(b)
    s1, c1 = seeds["state_1joint"], seeds["command_1joint"]
    (CORPUS / "decode" / "torn_then_whole").write_bytes(s1[:100] + s1)
    (CORPUS / "decode" / "two_frames_with_noise").write_bytes(b"\x00TL\xff" + s1 + b"TLS" + c1)

    # The gate fuzzer's events (6 bytes: run | idle << 4, big step bit, u32 step): a run in
    # control, a second controller refused, the first ending, the second taking over, late
    # frames of the first, wild jumps and reorders.
    def ev(run, idle, step, big=False):
        return bytes([run | (0x10 if idle else 0), 0x80 if big else 0]) + struct.pack("<I", step)

    gate = {
        "one_run": b"".join(ev(1, k == 0, 1) for k in range(20)),
        "takeover": b"".join(ev(*e) for e in [(1, True, 5), (1, False, 1), (2, False, 1), (2, True, 1), (1, True, 1)]),
        "jumps": ev(3, True, 1) + ev(3, False, 1001, True) + ev(3, False, 1000, True) + ev(3, False, 2**31 - 1, True),
        "reorder": ev(4, True, 10) + ev(4, False, 0) + ev(4, False, 0xFFFFFFFF, True) + ev(4, False, 2),
        "many_runs": b"".join(ev(k % 16, True, 1) for k in range(40)),
    }
    (CORPUS / "gate").mkdir(exist_ok=True)
    for name, b in gate.items():
        (CORPUS / "gate" / name).write_bytes(b)
    if "--upgrade" in sys.argv:
        for p in sorted((CORPUS / "decode").iterdir()):
            if p.name not in seeds:
                p.write_bytes(upgrade_stream(p.read_bytes()))
        for p in sorted((CORPUS / "decode_sealed").iterdir()):
            b = p.read_bytes()
            if p.name not in seeds and len(b) == 176:
                p.write_bytes(upgrade(b)[:176] if b[4] != 1 else upgrade(b))


if __name__ == "__main__":
    main()
