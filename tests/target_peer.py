"""A small loop that drives a virtual target (`tlsmc target`, a real process on 127.0.0.1) from
Python: every state it sends is answered by one command. Shared by tests/test_target_scenario.py
and benches/target_tick.py (which puts tests/ on its path)."""

from __future__ import annotations

import json
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable
from typing import Any

from tlsmc import _tlsmc

TLSMC = [sys.executable, "-m", "tlsmc.cli"]
LO = "127.0.0.1"


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind((LO, 0))
        return int(s.getsockname()[1])


def stop_target(p: subprocess.Popen[str]) -> tuple[int, str, str]:
    if p.poll() is None:
        p.send_signal(signal.SIGTERM)
    try:
        out, err = p.communicate(timeout=30)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait(10)
    return p.returncode, out, err


def drive(
    spec: str | None,
    seconds: float,
    torque: Callable[[int, Any], list[float]],
    *,
    rt: str = "off",
    watchdog_us: int = 200_000,
) -> tuple[list[Any], dict[str, Any], str]:
    """Starts ``tlsmc target`` (``--scenario spec``, or the joint-1 target for ``None``; ``--rt
    rt``) and drives it from here for ``seconds``: every state received is answered by a command of
    ``torque(k, state)`` (k: states received so far). Returns the states, the target's report and
    its stderr."""
    tp, lp = free_port(), free_port()
    cmd = [*TLSMC, "target", "--udp", f"{LO}:{tp}", "--peer", f"{LO}:{lp}"]
    if spec is not None:
        cmd += ["--scenario", spec]
    p = subprocess.Popen(
        [*cmd, "--duration", str(seconds + 30), "--rt", rt],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        stdin=subprocess.DEVNULL,
        text=True,
    )
    states: list[Any] = []
    try:
        assert p.stderr is not None
        line = p.stderr.readline()
        assert ("ready: scenario" if spec is not None else "ready") in line, line
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.bind((LO, lp))
            s.connect((LO, tp))
            s.settimeout(2.0)
            end = time.monotonic() + seconds
            seq = 0
            while time.monotonic() < end:
                f = _tlsmc.decode(s.recv(4096))
                states.append(f)
                seq += 1
                # A long watchdog by default: this loop is Python on a shared machine.
                s.send(
                    _tlsmc.encode_command(
                        seq=seq, tau=torque(len(states), f), watchdog_us=watchdog_us, ack=f.seq, run=7, boot=f.boot
                    )
                )
    finally:
        code, out, err = stop_target(p)
    assert code == 0, err
    return states, json.loads(out), err
