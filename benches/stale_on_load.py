"""Is a default real-time run that ends "stale" the machine or the loop's rules? Runs default
`tlsmc bridge` runs (both engines, default options) against a default `tlsmc target`, one after
the other, and prints per run: exit, steps, the longest time without a state as each side saw it
(the loop's wake lateness, the target's tick lateness), and what the OS granted each. A target
that was itself held up past the stale limit (10 periods) means the machine stalled it; a stale
exit while the target ticked on time would mean the rule.

Usage: python benches/stale_on_load.py [RUNS] [DURATION_S] [extra bridge flags...] (`--no-rt` is
also given to the target).
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
from pathlib import Path

TLSMC = [sys.executable, "-m", "tlsmc.cli"]
LO = "127.0.0.1"


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind((LO, 0))
        return int(s.getsockname()[1])


def one(engine: str, duration: str, extra: list[str]) -> dict[str, object]:
    tp, lp = free_port(), free_port()

    def link(d: str) -> list[str]:
        return ["--duration", duration, "--out", d, *extra]

    target = subprocess.Popen(
        [*TLSMC, "target", "--udp", f"{LO}:{tp}", "--peer", f"{LO}:{lp}", "--duration", "600"]
        + (["--no-rt"] if "--no-rt" in extra else []),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert target.stderr is not None
    target.stderr.readline()
    with tempfile.TemporaryDirectory() as d:
        load = os.getloadavg()[0]
        r = subprocess.run(
            [*TLSMC, "bridge", "--engine", engine, "--target", f"udp://{LO}:{tp}", "--bind", f"{LO}:{lp}", *link(d)],
            capture_output=True,
            text=True,
            timeout=float(duration) + 60,
        )
        rep = json.loads((Path(d) / "report.json").read_text())
    target.send_signal(signal.SIGTERM)
    tgt = json.loads(target.communicate(timeout=30)[0])
    return {
        "engine": engine,
        "load1": round(load, 1),
        "exit": r.returncode,
        "reason": rep["exit_reason"],
        "steps": rep["steps"],
        "cycles_without_state": rep["cycles_without_state"],
        "skipped_cycles": rep["skipped_cycles"],
        "states_not_ours": rep["states_not_ours"],
        "loop_wake_late_max_us": rep["wake_late_us"]["max"],
        "loop_rt": rep["realtime"],
        "target_tick_late_max_us": tgt["tick_late_us"]["max"],
        "target_late_ticks": tgt["late_ticks"],
        "target_watchdog_trips": tgt["watchdog_trips"],
        "target_rt": tgt["realtime"],
    }


def main() -> None:
    runs = int(sys.argv[1]) if len(sys.argv) > 1 else 6
    duration = sys.argv[2] if len(sys.argv) > 2 else "15"
    extra = sys.argv[3:]
    for k in range(runs):
        print(json.dumps(one(("python", "rust")[k % 2], duration, extra)), flush=True)


if __name__ == "__main__":
    main()
