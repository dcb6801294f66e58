"""The live view's cost to the Python bridge's timing (not a test): `tlsmc bridge` runs against one
`tlsmc target` over loopback UDP, in rounds that alternate without and with `--foxglove
127.0.0.1:0` (a Foxglove client in this process subscribed to every channel, counting what it
receives); prints one JSON document: the machine, the load, each round's period jitter, wake-up
lateness and live counts, and the with/without ratios of the medians over rounds. Goal (issue 18):
period jitter p99 with the view within 1.1x without.

Run: python benches/live_jitter.py [--rounds 4] [--duration 10] [--scenario NAME]

Results and their discussion: BENCHMARKS.md §28.
"""

from __future__ import annotations

import argparse
import datetime
import json
import signal
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from bridge_jitter import free_port, loadavg, machine  # this folder's: the same machine account

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
from live_client import TOPICS, Client

LO = "127.0.0.1"
TLSMC = [sys.executable, "-m", "tlsmc.cli"]


def one_round(args: argparse.Namespace, tp: int, bp: int, live: bool) -> dict[str, Any]:
    cmd = [*TLSMC, "bridge", "--udp", f"{LO}:{tp}", "--bind", f"{LO}:{bp}", "--controller", args.controller]
    cmd += ["--duration", str(args.duration), "--stale-periods", "100", "--watchdog-us", "20000"]
    if args.scenario:
        cmd += ["--scenario", args.scenario]
    if live:
        cmd += ["--foxglove", f"{LO}:0"]
    load = loadavg()
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, stdin=subprocess.DEVNULL)
    client = None
    if live:
        assert p.stderr is not None
        line = p.stderr.readline()
        while "live view on" not in line:
            if not line:
                raise SystemExit(f"live_jitter: the bridge ended: {p.communicate()}")
            line = p.stderr.readline()
        client = Client(line.split("live view on ")[1].split()[0])
        if not client.subscribed.wait(30):
            raise SystemExit("live_jitter: no advertise of the six channels")
    out, err = p.communicate(timeout=args.duration + 120)
    if not out.strip():
        raise SystemExit(f"live_jitter: bridge exit {p.returncode}, no report: {err}")
    rep = json.loads(out)  # a run that ended early (a stale target on a stalled machine) is kept
    doc: dict[str, Any] = {
        "live": live,
        "exit_reason": rep["exit_reason"],
        "load_before": load,
        "steps": rep["steps"],
        "missed_deadlines": rep.get("missed_deadlines"),
        "period_jitter_us": rep["period_jitter_us"],
        "wake_late_us": rep["wake_late_us"],
    }
    if client is not None:
        client.thread.join(10)
        doc["live_report"] = rep["live"]
        doc["received"] = {t: len(client.messages.get(t, [])) for t in TOPICS}
    return doc


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rounds", type=int, default=4, help="pairs of rounds (without, with; then with, without; ...)")
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--controller", default="proposed")
    ap.add_argument("--scenario", default=None)
    args = ap.parse_args()
    tp, bp = free_port(), free_port()
    target_cmd = [*TLSMC, "target", "--udp", f"{LO}:{tp}", "--peer", f"{LO}:{bp}", "--duration", "100000"]
    if args.scenario:
        target_cmd += ["--scenario", args.scenario]
    target = subprocess.Popen(target_cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert target.stderr is not None
    while "ready" not in target.stderr.readline():
        if target.poll() is not None:
            raise SystemExit("live_jitter: the target ended")
    started = datetime.datetime.now(datetime.UTC)
    rounds: list[dict[str, Any]] = []
    try:
        for r in range(args.rounds):
            for live in (False, True) if r % 2 == 0 else (True, False):
                rounds.append(one_round(args, tp, bp, live))
                time.sleep(0.5)
    finally:
        target.send_signal(signal.SIGTERM)
        target.communicate(timeout=30)

    def med(live: bool, key: str, q: str) -> float:
        # Over the rounds that ran their whole duration.
        return statistics.median(r[key][q] for r in rounds if r["live"] == live and r["exit_reason"] == "duration")

    ratios = {
        f"{key}.{q}": med(True, key, q) / med(False, key, q)
        for key in ("period_jitter_us", "wake_late_us")
        for q in ("p50", "p99")
        if med(False, key, q) > 0
    }
    doc = {
        "date_utc": started.strftime("%Y-%m-%dT%H:%MZ"),
        "machine": machine(load_after=loadavg()),
        "settings": vars(args),
        "rounds": rounds,
        "ratio_with_over_without_of_medians": ratios,
    }
    print(json.dumps(doc, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
