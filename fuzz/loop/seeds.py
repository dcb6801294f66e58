"""Writes the loop fuzzer's seeds (fuzz/corpus/loop_state): event streams in the 12-byte chunks
fuzz_targets/loop_state.rs reads (byte 0: deadline 0x80 | wild step 0x40 | run 0..3; bytes 1-4:
sequence step; 5: θ sign and magnitude; 6-7: θ fraction; 8: θ̇ magnitude; 9: status; 10-11: τ).
Run from the repository root: ``python3 fuzz/loop/seeds.py``."""

import struct
from pathlib import Path

OUT = Path(__file__).parent.parent / "corpus" / "loop_state"


def state(step=1, mag=1, frac=1000, vel=0, status=0, tau=0, run=0, wild=False):
    head = bytes([(0x40 if wild else 0) | run]) + struct.pack("<I", step)
    return head + bytes([mag << 1]) + struct.pack("<H", frac) + bytes([vel, status]) + struct.pack("<h", tau)


DEADLINE = bytes([0x80]) + bytes(11)


def main():
    OUT.mkdir(parents=True, exist_ok=True)
    clean = b"".join(state() + DEADLINE for _ in range(40))
    seeds = {
        "clean": b"\x00" + clean,
        "garbage_1e308": b"\x01" + clean[:240] + state(mag=7, frac=65535) + DEADLINE + clean[:240],
        "jump_then_normal": b"\x02" + clean[:120] + state(step=0x7FFFFFFF, wild=True) + state(step=2) + clean[:120],
        "other_run_and_none": b"\x03" + b"".join(state(run=r) + DEADLINE for r in (2, 0, 3, 3, 1, 1)),
        "reordered_and_lost": b"\x00"
        + state()
        + state(step=5, wild=True)
        + state(step=0)
        + state(step=1001, wild=True)
        + state(),
        "watchdog_states": b"\x01" + b"".join(state(status=1, tau=300) + DEADLINE for _ in range(10)),
    }
    for name, b in seeds.items():
        (OUT / name).write_bytes(b)


if __name__ == "__main__":
    main()
