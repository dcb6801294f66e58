"""The virtual target's tick at 1 kHz by joint count (not a test): `tlsmc target` (the wheel's
`run_target`, release build) as the joint-1 target, as sim1's 2-DOF arm and as panda-track's
7-joint arm, in alternating rounds, each driven for S seconds by a small loop here that answers
every state with a command. From each target's report: its tick work (waking at the tick →
integrating the period → sending the state; `tick_work_us`) and how late it woke
(`tick_late_us`), p50/p99/max, with the load average of the round.

Run: python benches/target_tick.py [ROUNDS [S]] (default 2 rounds of 8 s). Results: BENCHMARKS.md §23.
"""

from __future__ import annotations

import json
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import tlsmc
from tlsmc import _tlsmc

LO = "127.0.0.1"
CASES = [("joint-1", None), ("sim1", "sim1"), ("panda-track", "panda-track")]


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind((LO, 0))
        return int(s.getsockname()[1])


def run(spec: str | None, seconds: float) -> dict[str, object]:
    tp, lp = free_port(), free_port()
    cmd = [sys.executable, "-m", "tlsmc.cli", "target", "--udp", f"{LO}:{tp}", "--peer", f"{LO}:{lp}"]
    cmd += ["--duration", str(seconds + 5)]
    if spec is not None:
        cmd += ["--scenario", spec]
    if spec == "panda-track":
        raw = tlsmc.builtin(spec).raw
        tau = [float(x) for x in raw.plant.gravity_torque(raw.theta0)]
    else:
        tau = [0.0] * (1 if spec is None else tlsmc.builtin(spec).joints)
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, stdin=subprocess.DEVNULL, text=True)
    assert p.stderr is not None
    assert "ready" in p.stderr.readline()
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind((LO, lp))
        s.connect((LO, tp))
        s.settimeout(2.0)
        end = time.monotonic() + seconds
        seq = 0
        while time.monotonic() < end:
            f = _tlsmc.decode(s.recv(4096))
            seq += 1
            s.send(_tlsmc.encode_command(seq=seq, tau=tau, watchdog_us=100_000, ack=f.seq, run=1, boot=f.boot))
    p.send_signal(signal.SIGTERM)
    out, _ = p.communicate(timeout=30)
    rep = json.loads(out)
    rep["load"] = Path("/proc/loadavg").read_text().split()[0]
    return rep


def main() -> None:
    rounds = int(sys.argv[1]) if len(sys.argv) > 1 else 2
    seconds = float(sys.argv[2]) if len(sys.argv) > 2 else 8.0
    print("| round | target | joints | ticks | work p50 / p99 / max (µs) ", end="")
    print("| woke late p50 / p99 (µs) | late ticks | load |")
    print("|---|---|---|---|---|---|---|---|")
    for r in range(rounds):
        for name, spec in CASES:
            rep = run(spec, seconds)
            w, late = rep["tick_work_us"], rep["tick_late_us"]
            assert isinstance(w, dict)
            assert isinstance(late, dict)
            work = f"{w['p50']:.0f} / {w['p99']:.0f} / {w['max']:.0f}"
            print(
                f"| {r + 1} | {name} | {rep['joints']} | {rep['ticks']} | {work} "
                f"| {late['p50']:.0f} / {late['p99']:.0f} | {rep['late_ticks']} | {rep['load']} |",
                flush=True,
            )
    print(f"realtime: {json.dumps(rep['realtime'])}")


if __name__ == "__main__":
    main()
