"""Jitter of the Rust loop by joint count (not a test): `tlsmc-rt` against `tlsmc-target` over
loopback UDP, the paper's joint 1 (no `--scenario`) against the Panda (`--scenario panda-track`,
7 joints, on both sides), in alternating rounds of one run, so the machine's load falls on both
alike. Prints a Markdown table (one row per run) and the medians' ratios 7 : 1 of the loop's
period jitter p99 and round trip p99 (issue 16: within 1.2×).

Run: python benches/loop_joints.py [ROUNDS] [SECONDS] [CONTROLLER]   (default 4 10 rltde)
The binaries are target/release's (`cargo build --release -p tlsmc-rt`); `tlsmc export-json`
writes the Panda's resolved file once, which both take. Results: BENCHMARKS.md §27.
"""

from __future__ import annotations

import json
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
BIN = ROOT / "target" / "release"
LO = "127.0.0.1"


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind((LO, 0))
        return int(s.getsockname()[1])


def load() -> str:
    return Path("/proc/loadavg").read_text().split()[0]


def one_run(scenario: Path | None, seconds: float, controller: str) -> dict[str, Any]:
    """One loop run against a fresh target; the loop's report with the target's and the load."""
    tp, lp = free_port(), free_port()
    spec = [] if scenario is None else ["--scenario", str(scenario)]
    target = subprocess.Popen(
        [
            str(BIN / "tlsmc-target"),
            "--udp",
            f"{LO}:{tp}",
            "--peer",
            f"{LO}:{lp}",
            "--duration",
            str(seconds + 5),
            *spec,
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert target.stderr is not None
        for _ in range(20):
            if "ready" in target.stderr.readline():
                break
        loop = [str(BIN / "tlsmc-rt"), "--udp", f"{LO}:{tp}", "--bind", f"{LO}:{lp}", "--controller", controller]
        run = subprocess.run(
            [*loop, "--duration", str(seconds), *spec],
            capture_output=True,
            text=True,
            timeout=seconds + 60,
        )
        rep: dict[str, Any] = json.loads(run.stdout)
        rep["load"] = load()
    finally:
        target.terminate()
        target.communicate(timeout=20)
    return rep


def main() -> int:
    rounds = int(sys.argv[1]) if len(sys.argv) > 1 else 4
    seconds = float(sys.argv[2]) if len(sys.argv) > 2 else 10.0
    controller = sys.argv[3] if len(sys.argv) > 3 else "rltde"
    with tempfile.TemporaryDirectory() as tmp:
        panda = Path(tmp) / "panda-track.json"
        text = subprocess.run(
            [sys.executable, "-m", "tlsmc.cli", "export-json", "panda-track"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout
        panda.write_text(text, encoding="utf-8")
        print(f"# {time.strftime('%Y-%m-%d %H:%M:%S UTC', time.gmtime())}, load average {load()}, {controller}")
        print(
            "| round | joints | period jitter p50 / p99 (µs) | round trip p50 / p99 (µs) | missed deadlines "
            "| states lost | allocations in the loop | load |"
        )
        print("|---|---|---|---|---|---|---|---|")
        p99: dict[int, dict[str, list[float]]] = {1: {"jitter": [], "rtt": []}, 7: {"jitter": [], "rtt": []}}
        for r in range(rounds):
            # Alternating which goes first, so neither always follows the other.
            order = [None, panda] if r % 2 == 0 else [panda, None]
            for scenario in order:
                rep = one_run(scenario, seconds, controller)
                j, t = rep["period_jitter_us"], rep["round_trip_us"]
                n = int(rep["joints"])
                p99[n]["jitter"].append(float(j["p99"]))
                p99[n]["rtt"].append(float(t["p99"]))
                counts = f"{rep['missed_deadlines']} | {rep['states_lost']} | {rep['allocations_in_loop']}"
                print(
                    f"| {r} | {n} | {j['p50']:.0f} / {j['p99']:.0f} | {t['p50']:.0f} / {t['p99']:.0f} "
                    f"| {counts} | {rep['load']} |",
                    flush=True,
                )
        for what in ("jitter", "rtt"):
            one, seven = statistics.median(p99[1][what]), statistics.median(p99[7][what])
            print(
                f"median p99 {what}: 1 joint {one:.1f} µs, 7 joints {seven:.1f} µs, ratio {seven / max(one, 1e-9):.2f}"
            )
        print(f"# end {time.strftime('%H:%M:%S UTC', time.gmtime())}, load average {load()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
