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
import sys
from pathlib import Path

import tlsmc

# The loop that drives a target, shared with tests/test_target_scenario.py.
sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
from target_peer import drive

CASES = [("joint-1", None), ("sim1", "sim1"), ("panda-track", "panda-track")]


def run(spec: str | None, seconds: float) -> dict[str, object]:
    if spec == "panda-track":
        raw = tlsmc.builtin(spec).raw
        tau = [float(x) for x in raw.plant.gravity_torque(raw.theta0)]
    else:
        tau = [0.0] * (1 if spec is None else tlsmc.builtin(spec).joints)
    _, rep, _ = drive(spec, seconds, lambda k, f: tau, rt="auto", watchdog_us=100_000)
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
