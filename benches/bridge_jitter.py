"""Jitter benchmark of the Python bridge (not a test): a `tlsmc target` process and the Python
bridge (tlsmc.rt.bridge.run_bridge, in this process) at 1 kHz over loopback UDP (or a pty the target
creates, --link serial) for --duration s (default 60); prints one JSON document: the machine, the
load, and the bridge's and the target's timing figures. Goal (issue 4): period jitter p99 ≤ 300 µs.

Run: python benches/bridge_jitter.py [--duration 60] [--controller proposed] [--link udp|serial]
     [--watchdog-us 3000] [--spin-us 400] [--phase-us 150] [--stale-periods 10] [--rt auto|off]

Results and their discussion: BENCHMARKS.md §4.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from tlsmc.rt.bridge import BridgeConfig, Link, SerialLink, UdpLink, run_bridge


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def loadavg() -> str:
    return " ".join(Path("/proc/loadavg").read_text().split()[:3])


def wait_line(proc: subprocess.Popen[str], marker: str, timeout: float = 10.0) -> str:
    assert proc.stderr is not None
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        line = proc.stderr.readline()
        if not line:
            break
        if marker in line:
            return line.strip()
    raise SystemExit(f"bridge_jitter: the target did not print {marker!r}")


def pick(d: dict[str, Any], *keys: str) -> dict[str, Any]:
    return {k: d[k] for k in keys if k in d}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--controller", default="proposed")
    ap.add_argument("--link", choices=("udp", "serial"), default="udp")
    ap.add_argument("--watchdog-us", type=int, default=BridgeConfig.watchdog_us)
    ap.add_argument("--spin-us", type=int, default=BridgeConfig.spin_us)
    ap.add_argument("--phase-us", type=int, default=BridgeConfig.phase_us)
    ap.add_argument("--stale-periods", type=int, default=BridgeConfig.stale_periods)
    ap.add_argument("--rt", choices=("auto", "off"), default="auto", help="off: bridge and target at normal priority")
    args = ap.parse_args()

    tlsmc = [sys.executable, "-m", "tlsmc.cli", "target", "--duration", str(args.duration + 30)]
    tlsmc += ["--rt", args.rt]
    link: Link
    if args.link == "udp":
        tp, bp = free_port(), free_port()
        target = subprocess.Popen(
            [*tlsmc, "--udp", f"127.0.0.1:{tp}", "--peer", f"127.0.0.1:{bp}"],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        wait_line(target, "ready")
        link = UdpLink(("127.0.0.1", tp), ("127.0.0.1", bp))
    else:
        target = subprocess.Popen(
            [*tlsmc, "--serial", "pty"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )
        path = wait_line(target, "serial-pty:").removeprefix("serial-pty: ")
        link = SerialLink(path)
    started = datetime.datetime.now(datetime.UTC)
    load_before = loadavg()
    try:
        result = run_bridge(
            link,
            controller=args.controller,
            duration=args.duration,
            watchdog_us=args.watchdog_us,
            spin_us=args.spin_us,
            phase_us=args.phase_us,
            stale_periods=args.stale_periods,
            realtime=args.rt == "auto",
        )
    finally:
        load_after = loadavg()
        link.close()
        target.send_signal(signal.SIGTERM)
        out, _ = target.communicate(timeout=30)
    tgt = json.loads(out)
    rep = result.report
    doc = {
        "date_utc": started.strftime("%Y-%m-%dT%H:%MZ"),
        "machine": {
            "nproc": os.cpu_count(),
            "uname_r": platform.release(),
            "python": platform.python_version(),
            "load_before": load_before,
            "load_after": load_after,
        },
        "settings": vars(args),
        "bridge": pick(
            rep,
            "controller",
            "link",
            "exit_reason",
            "cycles",
            "steps",
            "missed_deadlines",
            "skipped_cycles",
            "cycles_without_state",
            "period_jitter_us",
            "wake_late_us",
            "round_trip_us",
            "states_lost",
            "watchdog_trips",
            "tracking",
            "realtime",
        ),
        "bridge_dropped_total": rep["dropped"]["total"],
        "log_rows": len(result.log),
        "target": pick(tgt, "ticks", "late_ticks", "watchdog_trips", "round_trip_us", "response_us", "realtime"),
        "target_dropped_total": tgt["dropped"]["total"],
    }
    print(json.dumps(doc, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
