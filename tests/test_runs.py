"""Runs as the target and both loops see them, with real processes and real UDP on 127.0.0.1:
consecutive runs against a target that stays up are each recognised by their run id and end in
control with exit 0 (the Python bridge and tlsmc-rt's loop, in any order); a command of an ended
run, or of a second controller while one is in control, is refused and counted by the target; and
SIGTERM to the bridge, before its first state or mid-run, sends zero torque and still reports."""

from __future__ import annotations

import json
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

import tlsmc._tlsmc as w
from target_peer import free_port

TLSMC = [sys.executable, "-m", "tlsmc.cli"]
LO = "127.0.0.1"
PROXY = Path(__file__).with_name("fault_proxy.py")


def popen(cmd: list[str]) -> subprocess.Popen[str]:
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, stdin=subprocess.DEVNULL, text=True)


def start_target(tp: int, lp: int, duration: float = 60) -> subprocess.Popen[str]:
    p = popen(
        [*TLSMC, "target", "--udp", f"{LO}:{tp}", "--peer", f"{LO}:{lp}", "--duration", str(duration), "--rt", "off"]
    )
    assert p.stderr is not None
    assert "ready" in p.stderr.readline()
    return p


def stop(p: subprocess.Popen[str], sig: int = signal.SIGTERM) -> tuple[int, dict[str, Any], str]:
    if p.poll() is None:
        p.send_signal(sig)
    try:
        out, err = p.communicate(timeout=30)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait(10)
    return p.returncode, json.loads(out), err


def bridge(engine: str, tp: int, lp: int, *extra: str) -> list[str]:
    return [
        *TLSMC,
        "bridge",
        "--engine",
        engine,
        "--udp",
        f"{LO}:{tp}",
        "--bind",
        f"{LO}:{lp}",
        # This VM stalls a process for ~100 ms now and then (docs/safety.md): a 3 ms watchdog
        # would trip, and 10 empty periods call the target stale. These tests are about runs.
        "--watchdog-us",
        "100000",
        "--stale-periods",
        "1000",
        "--rt",
        "off",
        *extra,
    ]


@pytest.mark.parametrize("engines", [("python", "python"), ("rust", "rust"), ("python", "rust")])
def test_consecutive_runs_against_a_target_that_stays_up_are_each_in_control(engines, tmp_path: Path) -> None:
    tp, lp = free_port(), free_port()
    target = start_target(tp, lp)
    reports = []
    try:
        for k, engine in enumerate(engines):
            out = tmp_path / str(k)
            r = subprocess.run(
                bridge(engine, tp, lp, "--duration", "1.5", "--out", str(out)),
                capture_output=True,
                text=True,
                timeout=60,
            )
            rep = json.loads((out / "report.json").read_text())
            assert r.returncode == 0, (r.stderr, rep)
            # In control: a start costs a state or more (before our first command arrives), never 5 %.
            assert rep["in_control"], rep
            assert (rep["exit_reason"], rep["steps"]) == ("duration", 1500)
            reports.append(rep)
    finally:
        _, tgt, _ = stop(target)
    first, second = (r["run_id"] for r in reports)
    assert first != second
    assert 0 not in (first, second)
    # The target followed both runs, the second from its own seq 1, and refused nothing of either.
    assert (tgt["runs"], tgt["run_id"]) == (2, second), tgt
    d = tgt["dropped"]
    assert (d["stale"], d["old_run"], d["other_run"]) == (0, 0, 0), d


@pytest.mark.parametrize("engine", ["python", "rust"])
def test_a_run_whose_commands_the_target_never_applies_is_not_a_success(engine: str) -> None:
    """Every command lost on the way (a proxy drops them all): the target follows no run, its
    states say so, and the run ends with exit 4 and one line on stderr, not as a success."""
    tp, lp = free_port(), free_port()
    proxy = popen(
        [sys.executable, str(PROXY), str(lp), str(tp), json.dumps({"to_loop": [], "to_target": [["drop_every", 1]]})]
    )
    try:
        assert proxy.stdout is not None
        front, back = proxy.stdout.readline().split()[1:]
        target = start_target(tp, int(back))
        try:
            r = subprocess.run(
                bridge(engine, int(front), lp, "--duration", "1"), capture_output=True, text=True, timeout=60
            )
        finally:
            _, tgt, _ = stop(target)
    finally:
        proxy.send_signal(signal.SIGTERM)
        proxy.communicate(timeout=30)
    rep = json.loads(r.stdout)
    assert r.returncode == 4, (r.stderr, rep)
    assert "did not follow our run in 1000 states of 1000 steps" in r.stderr, r.stderr
    assert not rep["in_control"]
    assert (tgt["commands_applied"], tgt["runs"], tgt["run_id"]) == (0, 0, None), tgt


def command(run: int, seq: int, tau: float = 0.0, boot: int = 0) -> bytes:
    # The longest watchdog (1 s): a stall of this process must not end its control.
    return w.encode_command(seq=seq, tau=[tau], watchdog_us=1_000_000, run=run, boot=boot)


def test_commands_of_an_ended_run_or_of_a_second_controller_are_refused_and_counted() -> None:
    tp, lp = free_port(), free_port()
    target = start_target(tp, lp, duration=60)
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.bind((LO, lp))
            dest = (LO, tp)
            # Commands answer this target's states: they carry its boot id.
            s.settimeout(5.0)
            boot = w.decode(s.recv(w.FRAME_LEN + 1)).boot
            # Run 11 takes the target; run 12, while 11 is in control, is refused: one
            # controller at a time.
            for seq in range(1, 21):
                s.sendto(command(11, seq, boot=boot), dest)
                s.sendto(command(12, seq, tau=5.0, boot=boot), dest)
                time.sleep(0.002)
            # Run 11 ends (its last command says so); run 13 takes over at its own seq 1 ...
            s.sendto(w.encode_command(seq=21, tau=[0.0], run=11, end=True, boot=boot), dest)
            for seq in range(1, 11):
                s.sendto(command(13, seq, boot=boot), dest)
                time.sleep(0.002)
            # ... and late commands of run 11, even newer in its own sequence, are refused,
            # as is a command that answers another target (a restart's predecessor).
            for seq in range(22, 32):
                s.sendto(command(11, seq, tau=5.0, boot=boot), dest)
            s.sendto(command(13, 11, tau=5.0, boot=boot ^ 1), dest)
            # The target's states name the run they follow (the queued older ones drained first).
            s.setblocking(False)
            try:
                while True:
                    s.recv(w.FRAME_LEN + 1)
            except BlockingIOError:
                pass
            s.settimeout(1.0)
            runs = set()
            for _ in range(20):
                f = w.decode(s.recv(w.FRAME_LEN + 1))
                runs.add(f.run)
    finally:
        _, tgt, _ = stop(target)
    d = tgt["dropped"]
    assert (d["other_run"], d["old_run"], d["stale"], d["wrong_boot"]) == (20, 10, 0, 1), d
    assert (tgt["runs"], tgt["run_id"], tgt["commands_applied"]) == (2, 13, 31), tgt
    assert tgt["final"]["last_command_tau"] == 0.0, "no refused command was applied"
    assert runs == {13}, runs


@pytest.mark.parametrize("engine", ["python", "rust"])
def test_a_loop_held_up_after_its_start_up_discard_starts_on_the_newest_state(engine: str, tmp_path: Path) -> None:
    """The order CI met (a first run on a fresh target, exit 4: 108 states not followed, the
    loop's commands 1392 of 1500): the loop is held up after it discarded what queued before it was
    ready, so a backlog of states waits when it takes its first. It starts on the newest of them
    (the older ones counted as discarded), not by stepping the backlog in one period (a step each,
    of states the target sent before any command of ours could reach it)."""
    tp, lp = free_port(), free_port()
    p = popen(bridge(engine, tp, lp, "--duration", "1.5", "--startup-timeout", "30", "--out", str(tmp_path)))
    target = None
    try:
        assert p.stderr is not None
        # The line naming the controller and link comes as the loop starts; no target sends yet, so
        # a second later the loop waits for its first state, past its start-up discard.
        lines = [p.stderr.readline()]
        while lines[-1] and not re.match(r"tlsmc bridge: \S+ on ", lines[-1]):
            lines.append(p.stderr.readline())
        assert lines[-1], lines
        time.sleep(1.0)
        p.send_signal(signal.SIGSTOP)
        try:
            target = start_target(tp, lp)
            time.sleep(0.15)
        finally:
            p.send_signal(signal.SIGCONT)
        out, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
            p.communicate(timeout=10)
        tgt = stop(target)[1] if target is not None else None
    rep = json.loads(out)
    assert p.returncode == 0, (err, rep)
    assert rep["startup_discarded"] >= 100, "the backlog (150 ms of states) was discarded, not stepped"
    assert rep["in_control"], rep
    assert rep["states_not_ours"] <= 3, rep
    assert (rep["exit_reason"], rep["steps"]) == ("duration", 1500), rep
    assert tgt is not None
    assert tgt["runs"] == 1, tgt


@pytest.mark.parametrize("engine", ["python", "rust"])
@pytest.mark.parametrize("with_target", [False, True])
def test_sigterm_sends_zero_torque_and_the_report_is_written(engine: str, with_target: bool, tmp_path: Path) -> None:
    tp, lp = free_port(), free_port()
    target = start_target(tp, lp) if with_target else None
    p = popen(bridge(engine, tp, lp, "--duration", "20", "--startup-timeout", "30", "--out", str(tmp_path)))
    try:
        assert p.stderr is not None
        assert "tlsmc bridge:" in p.stderr.readline()
        time.sleep(2.0)
        code, rep, err = stop(p)
    finally:
        tgt = stop(target)[1] if target is not None else None
    assert code == 0, err
    assert json.loads((tmp_path / "report.json").read_text()) == rep, "the file and stdout carry one report"
    assert (rep["exit_reason"], rep["zero_commands_attempted"]) == ("signal", 3), rep
    if tgt is None:
        assert rep["steps"] == 0
    else:
        assert rep["steps"] > 300, rep
        assert (rep["zero_commands_sent"], rep["last_tau"]) == (3, 0.0), rep
        assert tgt["final"]["last_command_tau"] == 0.0, tgt
