"""The loop's period jitter with and without ``--key`` (BENCHMARKS.md §21): alternating rounds of a
fresh ``tlsmc-target`` and a loop (``tlsmc-rt``, then the Python bridge) on 127.0.0.1.

Usage (from the repository, after ``cargo build --release``): ``python benches/key_cost.py [ROUNDS] [SECONDS]``.
"""

from __future__ import annotations

import json
import os
import secrets
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

BIN = Path(__file__).resolve().parents[1] / "target" / "release"
TLSMC = [sys.executable, "-m", "tlsmc.cli"]


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def one(loop: str, key: str | None, seconds: float) -> tuple[float, float, float, str, float]:
    """(period p99, p99.9, round-trip p99 in µs, exit reason, MA in degrees) of one run."""
    tp, lp = free_port(), free_port()
    k = ["--key", key] if key else []
    target = subprocess.Popen(
        [str(BIN / "tlsmc-target"), "--udp", f"127.0.0.1:{tp}", "--peer", f"127.0.0.1:{lp}",
         "--duration", str(seconds + 3), *k],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    assert target.stderr is not None
    while "ready" not in target.stderr.readline():
        pass
    cmd = [str(BIN / "tlsmc-rt")] if loop == "rt" else [*TLSMC, "bridge", "--engine", "python"]
    where = ["--udp", f"127.0.0.1:{tp}", "--bind", f"127.0.0.1:{lp}", "--duration", str(seconds), "--window", "1,inf"]
    r = subprocess.run([*cmd, *where, *k], capture_output=True, text=True, check=False)
    target.terminate()
    target.communicate()
    rep = json.loads(r.stdout)
    j = rep["period_jitter_us"]
    return j["p99"], j["p99_9"], rep["round_trip_us"]["p99"], rep["exit_reason"], rep["tracking"]["ma_deg"]


def main() -> None:
    rounds = int(sys.argv[1]) if len(sys.argv) > 1 else 3
    seconds = float(sys.argv[2]) if len(sys.argv) > 2 else 6.0
    d = tempfile.mkdtemp()
    key = os.path.join(d, "tlsmc.key")
    fd = os.open(key, os.O_WRONLY | os.O_CREAT, 0o600)
    os.write(fd, (secrets.token_hex(32) + "\n").encode())
    os.close(fd)
    print("load", Path("/proc/loadavg").read_text().strip(), time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime()))
    res: dict[tuple[str, bool], list[tuple[float, float, float, str, float]]] = {}
    for r in range(rounds):
        for loop in ("rt", "python"):
            for keyed in (False, True) if r % 2 == 0 else (True, False):
                v = one(loop, key if keyed else None, seconds)
                res.setdefault((loop, keyed), []).append(v)
                print(r, loop, "key" if keyed else "no key", v, flush=True)
    print("load", Path("/proc/loadavg").read_text().strip())
    for (loop, keyed), v in res.items():
        print(loop, "key" if keyed else "no key", "period p99 (µs) per round", [x[0] for x in v])
    os.unlink(key)


if __name__ == "__main__":
    main()
