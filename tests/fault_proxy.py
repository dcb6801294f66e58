"""A UDP man in the middle for the fault-injection suite (run as its own process, so it takes no
time from a loop under test): relays loop <-> target, spoils chosen frames, and on SIGTERM prints
what it did as JSON.

Usage: python fault_proxy.py LOOP_PORT TARGET_PORT FAULTS_JSON; prints ``ports FRONT BACK`` first.
FAULTS_JSON: {"to_loop": [...], "to_target": [...]}, each fault a list: ["drop_every", k],
["drop_burst", at, len], ["crc", at], ["version", at], ["foreign", at], ["v2", at] (also sends the frame
in version 2's 180-byte layout, as a peer of the old version would), ["garbage", at] (a state's θ made 1e308, CRC
resealed: valid but outside any physical range), ["jump", at] (also sends a copy with seq + 2³¹ - 1,
resealed), ["forge", at, ahead, tau] (from command `at` on, after each of the loop's commands a
forged one of the loop's own run, `ahead` further in its seq, with torque `tau`, sent from the
loop's side: a forger on the path), ["forge_end", at, ahead] (one forged END of the loop's run)
(frame indices are 0-based
per direction; states are counted from the loop's first command on, so that none of the faults
falls on the states queued before the loop was ready).
"""

from __future__ import annotations

import contextlib
import json
import select
import signal
import socket
import sys
import zlib
from typing import Any

import tlsmc._tlsmc as w

LO = "127.0.0.1"


def jumped(data: bytes) -> bytes:
    """The frame with its seq moved 2³¹ - 1 ahead (as far as "newer" reaches), CRC resealed."""
    seq = (int.from_bytes(data[8:12], "little") + 0x7FFF_FFFF) % (1 << 32)
    return w.reseal(data[:8] + seq.to_bytes(4, "little") + data[12:])


def garbage(data: bytes) -> bytes:
    f = w.decode(plain(data))
    assert f.theta is not None
    assert f.theta_dot is not None
    return w.encode_state(
        seq=f.seq,
        theta=[1e308],
        theta_dot=list(f.theta_dot[:1]),
        tau=list(f.tau[:1]),
        status=f.status or 0,
        ack=f.ack,
        ack_delay_us=f.ack_delay_us,
        timestamp_us=f.timestamp_us,
        run=f.run,
    )


def v2_of(data: bytes) -> bytes:
    """The frame as a version-2 peer sends it: a 32-byte header, six joint slots, CRC (zlib's)."""
    head = data[:4] + b"\x02" + data[5:32]
    blocks = b"".join(data[48 + 56 * k : 48 + 56 * k + 48] for k in range(3))
    body = head + blocks
    return body + zlib.crc32(body).to_bytes(4, "little")


def plain(data: bytes) -> bytes:
    """An authenticated frame (``--key``) as an unkeyed peer sends it: ``auth`` 0, no tag, CRC
    resealed (the proxy has no key: it reads the fields, it cannot make a tag)."""
    if len(data) != w.FRAME_LEN or data[44] == 0:
        return data
    return w.reseal(data[:44] + b"\x00" + data[45:216] + bytes(16) + data[232:])


def forged(data: bytes, ahead: int, tau: float, end: bool) -> bytes:
    """A command of the same run and target as the loop's `data`, `ahead` further in its seq. Of
    an authenticated `data`, with its `auth` and tag copied: the best a forger without the key can do."""
    f = w.decode(plain(data))
    seq = (f.seq + ahead) % (1 << 32) or 1
    out = w.encode_command(
        seq=seq, tau=[tau] * f.joints, watchdog_us=1_000_000, run=f.run, boot=f.boot, end=end, ack=f.ack
    )
    if data[44] != 0:
        out = w.reseal(out[:44] + data[44:45] + out[45:216] + data[216:232] + out[232:])
    return out


def spoil(faults: list[list[Any]], n: int, data: bytes) -> tuple[bytes | None, bytes | None, str | None]:
    """(the frame to forward or None, an extra frame to send from the stranger or the peer, what was done)."""
    out: bytes | None = data
    extra: bytes | None = None
    foreign = False
    what = None
    for f in faults:
        kind = f[0]
        if (kind == "drop_every" and n % f[1] == f[1] - 1) or (kind == "drop_burst" and f[1] <= n < f[1] + f[2]):
            out, what = None, "dropped"
        elif kind == "crc" and n == f[1] and out is not None:
            b = bytearray(out)
            b[40] ^= 0x10
            out, what = bytes(b), "corrupted"
        elif kind == "version" and n == f[1] and out is not None:
            out, what = w.reseal(out[:4] + bytes([w.PROTOCOL_VERSION + 1]) + out[5:]), "reversioned"
        elif kind == "foreign" and n == f[1]:
            foreign, what = True, "foreign"
        elif kind == "garbage" and n == f[1] and out is not None:
            out, what = garbage(out), "garbage"
        elif kind == "jump" and n == f[1]:
            extra, what = jumped(data), "jump"
        elif kind == "v2" and n == f[1]:
            extra, what = v2_of(data), "v2"
        elif kind == "forge" and n >= f[1]:
            extra, what = forged(data, f[2], f[3], False), "forge"
        elif kind == "forge_end" and n == f[1]:
            extra, what = forged(data, f[2], 0.0, True), "forge"
    return out, (data if foreign else extra), what


def main() -> None:
    loop_port, target_port, faults = int(sys.argv[1]), int(sys.argv[2]), json.loads(sys.argv[3])
    loop_addr, target_addr = (LO, loop_port), (LO, target_port)
    front = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    front.bind((LO, 0))
    back = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    back.bind((LO, 0))
    stranger = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    stranger.bind((LO, 0))
    tally: dict[str, dict[str, Any]] = {
        d: {"frames": 0, "spoiled": [], "foreign": 0, "forged": 0} for d in ("to_loop", "to_target")
    }
    running = True

    def stop(signum: int, frame: Any) -> None:
        nonlocal running
        running = False

    signal.signal(signal.SIGTERM, stop)
    print(f"ports {front.getsockname()[1]} {back.getsockname()[1]}", flush=True)
    while running:
        try:
            ready, _, _ = select.select([front, back], [], [], 0.05)
        except InterruptedError:
            continue
        for s in ready:
            try:
                data, addr = s.recvfrom(2048)
            except (ConnectionRefusedError, BlockingIOError):
                continue
            if s is front and addr == loop_addr:
                d, dest, src = "to_target", target_addr, back
            elif s is back and addr == target_addr:
                d, dest, src = "to_loop", loop_addr, front
            else:
                continue
            t = tally[d]
            if d == "to_loop" and tally["to_target"]["frames"] == 0:
                with contextlib.suppress(ConnectionRefusedError):
                    src.sendto(data, dest)
                continue
            out, extra, what = spoil(faults[d], t["frames"], data)
            t["frames"] += 1
            if what in ("dropped", "corrupted", "reversioned", "garbage"):
                t["spoiled"].append(w.decode(plain(data)).seq)
            with contextlib.suppress(ConnectionRefusedError):
                if out is not None:
                    src.sendto(out, dest)
                if what == "foreign" and extra is not None:
                    t["foreign"] += 1
                    stranger.sendto(extra, dest)
                elif what in ("jump", "forge", "v2") and extra is not None:
                    t["forged"] += what == "forge"
                    src.sendto(extra, dest)
    print(json.dumps(tally), flush=True)


if __name__ == "__main__":
    main()
