"""CPU share of an idle `tlsmc-target` (not a test): before any loop has connected, and after a 1 s
`tlsmc-rt` run has left, each measured from /proc over 3 s. Issue 11: an idle target used to spin
at ~25 % of a core once a loop had left (its command-arrival spin window stayed on).

Run: cargo build --release -p tlsmc-rt && python benches/target_idle_cpu.py [TARGET_BIN [LOOP_BIN]]
(defaults: target/release/tlsmc-target and target/release/tlsmc-rt). Results: BENCHMARKS.md §4.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def share(pid: int, seconds: float) -> float:
    c0, w0 = cpu_seconds(pid), time.monotonic()
    time.sleep(seconds)
    return (cpu_seconds(pid) - c0) / (time.monotonic() - w0)


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def main() -> None:
    target_bin = sys.argv[1] if len(sys.argv) > 1 else str(ROOT / "target/release/tlsmc-target")
    loop_bin = sys.argv[2] if len(sys.argv) > 2 else str(ROOT / "target/release/tlsmc-rt")
    tp, lp = f"127.0.0.1:{free_port()}", f"127.0.0.1:{free_port()}"
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    target = subprocess.Popen([target_bin, "--udp", tp, "--peer", lp, "--duration", "12"], **quiet)
    try:
        time.sleep(0.5)
        before = share(target.pid, 3.0)
        subprocess.run([loop_bin, "--udp", tp, "--bind", lp, "--duration", "1"], check=False, **quiet)
        time.sleep(1.5)  # past the target's 1 s idle time
        after = share(target.pid, 3.0)
    finally:
        target.terminate()
        target.wait()
    print(f"{target_bin}: idle before any loop {100 * before:.1f} % of a core; after a loop left {100 * after:.1f} %")
    print(f"load average {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
