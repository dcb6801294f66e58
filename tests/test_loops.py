"""Both controller loops against one fault-injection suite (one test definition, parametrised by
engine): the Python bridge (`tlsmc bridge`) and tlsmc-rt's Rust loop (`tlsmc bridge --engine
rust`) drive a real `tlsmc target` process through a UDP proxy process that drops, corrupts,
re-versions and copies-from-a-stranger chosen frames. Each fault must be detected, counted and
logged the same way by both, with nothing missing from the log; and both reports have the same keys."""

from __future__ import annotations

import json
import math
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from conftest import sigint_default
from target_peer import free_port
from tlsmc.rt.bridge import LOG_COLUMNS

TLSMC = [sys.executable, "-m", "tlsmc.cli"]
LO = "127.0.0.1"
PROXY = Path(__file__).with_name("fault_proxy.py")
# States (target -> loop): every 10th dropped, one CRC corrupted, one re-versioned, one copy from a
# stranger, one CRC-valid state with θ = 1e308, one extra copy 2³¹ - 1 ahead in sequence, one extra
# copy in version 2's layout (an old peer).
# Commands (loop -> target): every 10th dropped, a burst of 5 (longer than the 3-period watchdog),
# the same faults but garbage.
FAULTS = {
    "to_loop": [
        ["drop_every", 10],
        ["crc", 305],
        ["version", 405],
        ["foreign", 605],
        ["garbage", 805],
        ["jump", 1205],
        ["v2", 1405],
    ],
    "to_target": [
        ["drop_every", 10],
        ["drop_burst", 1000, 5],
        ["crc", 505],
        ["version", 705],
        ["foreign", 905],
        ["jump", 1305],
        ["v2", 1505],
    ],
}


def popen(*args: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        list(args),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        stdin=subprocess.DEVNULL,
        preexec_fn=sigint_default,
    )


def finish(p: subprocess.Popen[str], sig: int | None = None) -> tuple[int, str, str]:
    if sig is not None:
        p.send_signal(sig)
    out, err = p.communicate(timeout=30)
    return p.returncode, out, err


def reap(*procs: subprocess.Popen[str]) -> None:
    """Kills what a test left running and closes its pipes (an open pipe of a failed test would
    fail a later one on a ResourceWarning)."""
    for p in procs:
        if p.poll() is None:
            p.kill()
        p.communicate(timeout=10)


def wait_line(p: subprocess.Popen[str], stream: str, marker: str) -> str:
    f = p.stderr if stream == "stderr" else p.stdout
    assert f is not None
    for _ in range(50):
        line = f.readline()
        if marker in line:
            return line.strip()
        if not line and p.poll() is not None:
            break
    pytest.fail(f"no {marker!r} from {p.args}")


def read_log(d: Path) -> np.ndarray:
    lines = (d / "samples.csv").read_text().splitlines()
    assert lines[0].split(",") == list(LOG_COLUMNS)
    return np.array([[float(x) if x else math.nan for x in line.split(",")] for line in lines[1:]])


def keys(d: dict[str, Any], prefix: str = "") -> set[str]:
    out = set()
    for k, v in d.items():
        out.add(prefix + k)
        if isinstance(v, dict) and k not in ("realtime",):
            out |= keys(v, f"{prefix}{k}.")
    return out


def through_proxy(engine: str, faults: dict[str, Any], *bridge_args: str) -> tuple[int, str, str, str, str]:
    """A bridge run through fault_proxy.py to a target: (exit code, stdout, stderr, the target's
    and the proxy's stdout)."""
    tp, lp = free_port(), free_port()
    proxy = popen(sys.executable, str(PROXY), str(lp), str(tp), json.dumps(faults))
    front, back = wait_line(proxy, "stdout", "ports").split()[1:]
    target = popen(*TLSMC, "target", "--udp", f"{LO}:{tp}", "--peer", f"{LO}:{back}", "--duration", "60")
    procs = [proxy, target]
    try:
        wait_line(target, "stderr", "ready")
        loop = popen(
            *TLSMC, "bridge", "--engine", engine, "--udp", f"{LO}:{front}", "--bind", f"{LO}:{lp}", *bridge_args
        )
        code, out, err = finish(loop)
        _, tout, _ = finish(target, signal.SIGTERM)
        _, pout, _ = finish(proxy, signal.SIGTERM)
    finally:
        reap(*procs)
    return code, out, err, tout, pout


@pytest.fixture(scope="module")
def reports() -> dict[str, dict[str, Any]]:
    """The report of each engine's fault run, for the comparison of their keys."""
    return {}


@pytest.mark.parametrize("engine", ["python", "rust"])
def test_each_fault_is_detected_counted_and_logged_by_both_loops(engine, tmp_path, reports):
    code, out, err, tout, pout = through_proxy(
        engine, FAULTS, "--controller", "rltde", "--duration", "2.5", "--stale-periods", "100", "--out", str(tmp_path)
    )
    assert code == 0, err
    rep, tgt = json.loads(out), json.loads(tout)
    tally = json.loads(pout.strip().splitlines()[-1])
    down, up = tally["to_loop"], tally["to_target"]
    reports[engine] = rep
    assert rep["role"] == ("loop" if engine == "rust" else "bridge")
    assert rep["exit_reason"] == "duration", rep

    # The loop: every spoiled state between its first and last step is a lost state it counted,
    # each bad frame in its own counter, none of them used, no row missing from the log.
    log = read_log(tmp_path)
    assert json.loads((tmp_path / "report.json").read_text()) == rep
    seqs = log[:, 1].astype(int)
    assert len(log) == rep["steps"] == rep["log"]["rows_expected"] == rep["log"]["rows_written"] == 2500
    assert rep["log"]["rows_dropped"] == 0
    inside = [q for q in down["spoiled"] if seqs[0] < q < seqs[-1]]
    assert len(inside) >= 200, down
    assert rep["states_lost"] == len(inside)
    assert len(seqs) + len(inside) == seqs[-1] - seqs[0] + 1, "a row is missing from the log"
    assert not set(down["spoiled"]) & set(seqs.tolist()), "a spoiled state was used"
    d = rep["dropped"]
    # The version-2 copy is counted by its version, as the re-versioned one is.
    assert (d["crc"], d["version"], d["wrong_peer"], d["out_of_range"], d["seq_jump"]) == (1, 2, 1, 1, 1), d
    # The wild jump locked nobody out: nothing after it was stale, and control went on.
    assert d["stale"] == 0, d
    assert (d["total"], d["invalid"]) == (6, 3), d
    assert rep["controller_errors"] == 0
    assert np.abs(log[:, LOG_COLUMNS.index("theta")]).max() < 1.0  # never the 1e308
    # The watchdog the burst tripped is seen, and the target's last word is recorded.
    assert rep["watchdog_trips"] >= 1, rep
    assert rep["target_last_status"]["bits"] == int(log[-1, LOG_COLUMNS.index("status")])
    assert (rep["zero_commands_attempted"], rep["last_tau"]) == (3, 0.0)

    # The target: the same three faults, never applied; every spoiled command a counted gap.
    assert tgt["exit_reason"] == "signal"
    td = tgt["dropped"]
    assert (td["crc"], td["version"], td["wrong_peer"], td["seq_jump"], td["stale"]) == (1, 2, 1, 1, 0), td
    spoiled_cmds = [q for q in up["spoiled"] if q < tgt["last_command_seq"]]
    assert len(spoiled_cmds) >= 150  # about one in ten of ~2250 commands: the faults were injected
    assert tgt["commands_lost"] == len(spoiled_cmds), tgt
    # The burst trips the watchdog mid-run; the loop's leaving is counted apart.
    assert tgt["watchdog_trips"] >= 1, tgt
    assert tgt["watchdog_trips_controller_left"] == 1, tgt
    assert tgt["zero_torque_after_us_max"] <= 6000, tgt
    assert tgt["final"]["tau"] == 0.0


@pytest.mark.parametrize("engine", ["python", "rust"])
@pytest.mark.parametrize(
    "attack",
    [
        # Commands of the loop's own run, 500 ahead in its seq, +20 N·m, from the loop's address.
        ["forge", 500, 500, 20.0],
        # One forged END of the loop's run: it must not silently retire the live run.
        ["forge_end", 500, 500],
    ],
    ids=["forge_ahead", "forge_end"],
)
def test_a_forger_of_our_run_on_the_path_ends_the_run_by_name(engine, attack, tmp_path):
    # The forger sits on the path (a relay both sides talk to), so no raw socket is needed to
    # forge the loop's source address: the target sees its configured peer.
    faults = {"to_loop": [], "to_target": [attack]}
    code, out, err, tout, pout = through_proxy(
        engine, faults, "--duration", "5", "--stale-periods", "1000", "--out", str(tmp_path)
    )
    rep, tgt = json.loads(out), json.loads(tout)
    forged = json.loads(pout.strip().splitlines()[-1])["to_target"]["forged"]
    assert forged >= 1
    assert code == 5, (err, rep)
    assert "applies a command we did not send" in err, err
    assert rep["exit_reason"] == "foreign_command"
    assert rep["foreign_command"]["rule"] in {"ack_unsent", "applied_unsent", "torque", "ended_unsent"}, rep
    # Seen within a few periods of the first forged command (after our 500th), not at the end.
    assert 500 < rep["commands_sent"] < 520, (rep["commands_sent"], rep["foreign_command"])
    assert rep["target_boot"] == tgt["boot"]
    assert len(read_log(tmp_path)) == rep["steps"] == rep["log"]["rows_written"]


@pytest.mark.parametrize("engine", ["python", "rust"])
def test_a_target_restarted_mid_run_ends_the_run_by_name(engine, tmp_path):
    tp, lp = free_port(), free_port()

    def start() -> subprocess.Popen[str]:
        t = popen(*TLSMC, "target", "--udp", f"{LO}:{tp}", "--peer", f"{LO}:{lp}", "--duration", "60")
        wait_line(t, "stderr", "ready")
        return t

    first = start()
    procs = [first]
    try:
        # A long --stale-periods: the restart must be noticed by its boot id, not by silence.
        p = bridge_on(engine, tp, lp, "--duration", "20", "--stale-periods", "20000", "--out", str(tmp_path))
        procs.append(p)
        wait_line(p, "stderr", "tlsmc bridge:")
        time.sleep(1.5)
        first.kill()
        first.communicate(timeout=10)
        second = start()
        procs.append(second)
        code, out, err = finish(p, None)
        _, tout, _ = finish(second, signal.SIGTERM)
    finally:
        reap(*procs)
    rep, tgt = json.loads(out), json.loads(tout)
    assert code == 6, (err, rep)
    assert rep["exit_reason"] == "target_restarted"
    assert rep["target_boot_new"] == tgt["boot"] != rep["target_boot"]
    # The restarted plant was never driven by the old run: its commands answer the old boot.
    assert tgt["commands_applied"] == 0, tgt
    assert tgt["dropped"]["wrong_boot"] >= 1, tgt["dropped"]
    assert len(read_log(tmp_path)) == rep["steps"] == rep["log"]["rows_written"]


def test_both_loops_report_the_same_keys(reports):
    if set(reports) != {"python", "rust"}:
        pytest.skip("needs both fault runs of this module")
    py, rs = keys(reports["python"]), keys(reports["rust"])
    # The bridge adds only what is Python's: which interpreter ran it.
    assert py - rs == {"python", "python.implementation", "python.version", "python.gc"}
    assert rs - py == set()


def bridge(engine: str, target_port: int, *extra: str) -> subprocess.Popen[str]:
    return bridge_on(engine, target_port, free_port(), *extra)


def bridge_on(engine: str, target_port: int, local_port: int, *extra: str) -> subprocess.Popen[str]:
    return popen(
        *TLSMC,
        "bridge",
        "--engine",
        engine,
        "--udp",
        f"{LO}:{target_port}",
        "--bind",
        f"{LO}:{local_port}",
        *extra,
    )


@pytest.mark.parametrize("engine", ["python", "rust"])
def test_ctrl_c_before_the_first_state_still_reports(engine):
    # No target at all: the loop is waiting for its first state when SIGINT comes.
    p = bridge(engine, free_port(), "--startup-timeout", "30")
    try:
        wait_line(p, "stderr", "tlsmc bridge:")
        time.sleep(1.0)
        code, out, err = finish(p, signal.SIGINT)
    finally:
        reap(p)
    assert code == 0, err
    rep = json.loads(out)
    assert (rep["exit_reason"], rep["steps"], rep["zero_commands_attempted"]) == ("signal", 0, 3), rep


@pytest.mark.parametrize("engine", ["python", "rust"])
def test_ctrl_c_mid_run_sends_zero_torque_and_reports(engine, tmp_path):
    tp, lp = free_port(), free_port()
    target = popen(*TLSMC, "target", "--udp", f"{LO}:{tp}", "--peer", f"{LO}:{lp}", "--duration", "30")
    procs = [target]
    try:
        wait_line(target, "stderr", "ready")
        p = popen(
            *TLSMC,
            "bridge",
            "--engine",
            engine,
            "--udp",
            f"{LO}:{tp}",
            "--bind",
            f"{LO}:{lp}",
            "--duration",
            "20",
            # A second without states: this test is about Ctrl-C, and this VM can stall a
            # process for ~100 ms now and then, which a shorter limit would call a stale target.
            "--stale-periods",
            "1000",
            "--out",
            str(tmp_path),
        )
        procs.append(p)
        wait_line(p, "stderr", "tlsmc bridge:")
        time.sleep(2.0)
        code, out, err = finish(p, signal.SIGINT)
        _, tout, _ = finish(target, signal.SIGTERM)
    finally:
        reap(*procs)
    assert code == 0, (err, out)
    rep, tgt = json.loads(out), json.loads(tout)
    assert rep["exit_reason"] == "signal"
    assert 300 < rep["steps"] < 20_000
    assert (rep["zero_commands_attempted"], rep["zero_commands_sent"], rep["last_tau"]) == (3, 3, 0.0)
    assert tgt["final"]["last_command_tau"] == 0.0
    assert len(read_log(tmp_path)) == rep["steps"] == rep["log"]["rows_written"]


@pytest.mark.parametrize("engine", ["python", "rust"])
def test_controller_parameters_are_set_run_and_reported(engine, tmp_path):
    # RLTDE's k̂c2 reaches 51.7 in the first 0.2 s of the experiment; bounded at 30 it must stop there.
    tp, lp = free_port(), free_port()
    target = popen(*TLSMC, "target", "--udp", f"{LO}:{tp}", "--peer", f"{LO}:{lp}", "--duration", "30")
    try:
        wait_line(target, "stderr", "ready")
        args = ["--controller", "rltde", "--param", "kc2_max=30", "--param", "kc0 = 10", "--duration", "0.5"]
        code, out, err = finish(
            popen(
                *TLSMC,
                "bridge",
                "--engine",
                engine,
                "--udp",
                f"{LO}:{tp}",
                "--bind",
                f"{LO}:{lp}",
                *args,
                "--stale-periods",
                "1000",
                "--out",
                str(tmp_path),
            )
        )
        finish(target, signal.SIGTERM)
    finally:
        if target.poll() is None:
            target.kill()
            target.wait(10)
    assert code == 0, err
    rep = json.loads(out)
    params = rep["controller_params"]
    assert (params["kc2_max"], params["kc0"], params["kc2_init"]) == (30.0, 10.0, 10.0), params
    gain = read_log(tmp_path)[:, LOG_COLUMNS.index("gain1")]
    assert gain.max() == 30.0, gain.max()
