"""Writes the wire fuzzers' named seed frames from docs/protocol.md's layout and zlib's CRC-32.

An implementation apart from the codec: tests/corpus.rs decodes these seeds and checks that Rust
encodes the same bytes. ``--upgrade`` also carries the corpus's version-2 frames (180 bytes: a
32-byte header, six joint slots) over to version 3 (48-byte header with zero boot id, applied seq
and auth, seven slots, 16 tag bytes), so the coverage they found is kept; a version-2 command
with run id 0 or an END with torque keeps its bytes, as v3 refuses it (the refusal is covered).
The authenticated-frame fuzzer's seeds (corpus/auth) are a selector byte and a named frame.
Run from crates/tlsmc-wire/fuzz: ``python3 seeds.py [--upgrade]``.
"""

import struct
import sys
import zlib
from pathlib import Path

MAGIC = b"TLSM"
VERSION = 3
SLOTS = 7
# magic, version, kind, joints, flags, seq, ack, ack_delay, timestamp, run, boot, applied, auth, 3 reserved
HEADER = "<4sBBBBIIIQIQIB3x"
TAG_LEN = 16
FRAME_LEN = 236
CORPUS = Path(__file__).parent / "corpus"


def frame(kind, joints, flags, seq, ack, ack_delay, ts, run, a, b=(), c=(), watchdog_us=None, boot=0, applied=0):
    """One frame: header, three 7-slot f64 blocks (a command's watchdog u32 where B starts), tag room, CRC."""
    head = struct.pack(HEADER, MAGIC, VERSION, kind, joints, flags, seq, ack, ack_delay, ts, run, boot, applied, 0)
    assert len(head) == 48
    block = lambda v: struct.pack(f"<{SLOTS}d", *(list(v) + [0.0] * (SLOTS - len(v))))  # noqa: E731
    if watchdog_us is None:
        body = block(a) + block(b) + block(c)
    else:
        body = block(a) + struct.pack("<I", watchdog_us) + bytes(2 * 8 * SLOTS - 4)
    out = head + body + bytes(TAG_LEN)
    assert len(out) == FRAME_LEN - 4
    return out + struct.pack("<I", zlib.crc32(out))


BOOT = 0x0123456789ABCDEF


def named():
    """The frames tests/corpus.rs checks, plus run-id, boot and refusal cases."""
    return {
        "state_1joint": frame(
            1, 1, 0x02, 7, 6, 120, 1_234_567_890_123, 0xA1B2C3D4, [0.5], [-1.25], [3.0], boot=BOOT, applied=5
        ),
        "state_7joint_watchdog": frame(1, 7, 0x01, 1000, 999, 0, 5, 42, range(7), [0.1] * 7, [-1.0] * 7, boot=1),
        "state_no_command": frame(1, 1, 0x04, 1, 0, 0, 1000, 0, [0.0], [0.0], [0.0], boot=0xFFFFFFFFFFFFFFFF),
        "state_ended": frame(
            1, 2, 0x10, 9, 3001, 10, 9000, 0x5EED, [0.1, 0.2], [0.0, 0.0], [0.0, 0.0], boot=7, applied=3001
        ),
        "command_1joint": frame(2, 1, 0, 2, 1, 80, 2000, 0x00000001, [12.5], watchdog_us=3000, boot=BOOT),
        "command_end": frame(2, 1, 0x01, 3001, 3000, 40, 3_000_000, 0x5EED, [0.0], watchdog_us=3000, boot=7),
        "command_7joint": frame(
            2,
            7,
            0,
            0xFFFFFFFF,
            0,
            0,
            1 << 63,
            0xFFFFFFFF,
            [30.0, -30.0, 1e-9, -1e9, 0.0, 7.0, -0.5],
            watchdog_us=0,
            boot=BOOT,
        ),
    }


def refused():
    """Frames v3 refuses, each for one named reason (tests/corpus.rs checks which)."""
    v2 = bytearray(180)
    v2[:5] = MAGIC + bytes([2])
    struct.pack_into("<I", v2, 176, zlib.crc32(bytes(v2[:176])))
    auth = bytearray(frame(2, 1, 0, 5, 4, 0, 1, 9, [1.0], watchdog_us=0, boot=BOOT))
    auth[44] = 1
    struct.pack_into("<I", auth, 232, zlib.crc32(bytes(auth[:232])))
    return {
        "refused_version_2": bytes(v2),
        "refused_run_zero": frame(2, 1, 0, 3, 2, 0, 1, 0, [25.0], watchdog_us=0, boot=BOOT),
        "refused_end_torque": frame(2, 1, 0x01, 4, 3, 0, 1, 9, [17.0], watchdog_us=1_000_000, boot=BOOT),
        "refused_auth": bytes(auth),
    }


def upgrade(old):
    """A version-2 frame (180 bytes) as version 3: header grows by boot 0, applied 0, auth 0 and
    three reserved bytes; each 6-slot block gains a zero seventh slot; tag room; CRC recomputed."""
    blocks = [old[32 + 48 * k : 32 + 48 * (k + 1)] + bytes(8) for k in range(3)]
    new = old[:4] + bytes([VERSION]) + old[5:32] + bytes(16) + b"".join(blocks) + bytes(TAG_LEN)
    assert len(new) == FRAME_LEN - 4
    return new + struct.pack("<I", zlib.crc32(new))


def upgrade_stream(data):
    """Every CRC-valid version-2 frame inside `data` replaced by its version-3 form."""
    out, i = bytearray(), 0
    while i < len(data):
        w = data[i : i + 180]
        if len(w) == 180 and w[:5] == MAGIC + b"\x02" and zlib.crc32(w[:176]) == struct.unpack("<I", w[176:])[0]:
            out += upgrade(w)
            i += 180
        else:
            out.append(data[i])
            i += 1
    return bytes(out)


def main():
    seeds = named()
    for d in ("decode", "decode_sealed"):
        for old in ("state_6joint_watchdog", "command_6joint"):
            (CORPUS / d / old).unlink(missing_ok=True)
        for name, b in {**seeds, **refused()}.items():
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

    # The authenticated-frame fuzzer's inputs: a selector byte (which byte to change; bit 7: reseal
    # the CRC after it), then an unsealed frame the fuzzer seals itself (it has the key).
    (CORPUS / "auth").mkdir(exist_ok=True)
    for name, b in seeds.items():
        for sel in (0x00, 0x86):
            (CORPUS / "auth" / f"{name}_{sel:02x}").write_bytes(bytes([sel]) + b)
    (CORPUS / "auth" / "refused_auth").write_bytes(b"\x05" + refused()["refused_auth"])
    if "--upgrade" in sys.argv:
        for p in sorted((CORPUS / "decode").iterdir()):
            if p.name not in seeds and not p.name.startswith("refused_"):
                p.write_bytes(upgrade_stream(p.read_bytes()))
        for p in sorted((CORPUS / "decode_sealed").iterdir()):
            b = p.read_bytes()
            # decode_sealed reseals what it reads, so a 180-byte input is a v2 frame by layout.
            if p.name not in seeds and not p.name.startswith("refused_") and len(b) == 180:
                p.write_bytes(upgrade(b[:176] + struct.pack("<I", zlib.crc32(b[:176]))))


if __name__ == "__main__":
    main()
