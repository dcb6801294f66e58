"""Issue 12 against the real-time CLIs from outside (`tlsmc bridge`, `tlsmc target` as processes,
real UDP on 127.0.0.1, real files): a closed stdout, a bad --out, absurd numbers, unbounded safety
settings and a port-0 peer each get a one-line error naming the option (or are handled), never a
traceback, and never after the run's work was done."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

from target_peer import free_port

TLSMC = [sys.executable, "-m", "tlsmc.cli"]
LO = "127.0.0.1"


def closed_stdout(*args: str, timeout: float = 60) -> subprocess.CompletedProcess[str]:
    """Runs ``tlsmc ARGS`` with its stdout's reader gone from the start (as ``| head -c0``)."""
    p = subprocess.Popen([*TLSMC, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert p.stdout is not None
    p.stdout.close()
    try:
        _, err = p.communicate(timeout=timeout)
    finally:
        p.kill()
    return subprocess.CompletedProcess(p.args, p.returncode, "", err)


def refused(*args: str, expect: str) -> None:
    """``tlsmc ARGS`` exits 2 at once with one line naming what is wrong (a run would take 30 s)."""
    t0 = time.monotonic()
    r = subprocess.run([*TLSMC, *args], capture_output=True, text=True, timeout=25, stdin=subprocess.DEVNULL)
    assert r.returncode == 2, (args, r.stderr)
    assert expect in r.stderr, (args, r.stderr)
    assert "Traceback" not in r.stderr, r.stderr
    assert time.monotonic() - t0 < 20


def test_a_closed_stdout_loses_nothing_and_gives_no_traceback(tmp_path: Path) -> None:
    counters = tmp_path / "target.json"
    for engine in ("python", "rust"):
        # A fresh target for each run: a second run against one target is not in control (item 2).
        tp, lp = free_port(), free_port()
        target = subprocess.Popen(
            [*TLSMC, "target", "--udp", f"{LO}:{tp}", "--peer", f"{LO}:{lp}", "--duration", "20", "--rt", "off"],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        try:
            assert target.stderr is not None
            assert "ready" in target.stderr.readline()
            out = tmp_path / engine
            link = ["--udp", f"{LO}:{tp}", "--bind", f"{LO}:{lp}"]
            slack = [
                "--watchdog-us",
                "50000",
                "--stale-periods",
                "100",
            ]  # a stall of this loaded VM is not what is tested here
            r = closed_stdout(
                "bridge", "--engine", engine, *link, *slack, "--duration", "0.3", "--rt", "off", "--out", str(out)
            )
        finally:
            target.kill()
            target.communicate(timeout=10)
        # 3 (stale) or 4 (not in control: its watchdog tripped by stalls) on a loaded machine: not
        # what is tested here.
        assert r.returncode in (0, 3, 4), r.stderr
        assert "Traceback" not in r.stderr, r.stderr
        assert "BrokenPipe" not in r.stderr, r.stderr
        assert json.loads((out / "report.json").read_text())["steps"] > 0
    r = closed_stdout(
        "target", "--udp", f"{LO}:{free_port()}", "--peer", f"{LO}:{free_port()}", "--duration", "0.2",
        "--rt", "off", "--json", str(counters),
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert "Traceback" not in r.stderr, r.stderr
    assert "BrokenPipe" not in r.stderr, r.stderr
    assert json.loads(counters.read_text())["exit_reason"] == "duration"


def test_bad_output_paths_are_refused_before_any_work(tmp_path: Path) -> None:
    existing = tmp_path / "a-file"
    existing.write_text("keep\n")
    wait = ["--udp", f"{LO}:{free_port()}", "--startup-timeout", "30", "--rt", "off"]
    for engine in ("python", "rust"):
        refused("bridge", "--engine", engine, *wait, "--out", str(existing), expect=f"--out {existing}: exists and")
    assert existing.read_text() == "keep\n"
    peers = ["--udp", f"{LO}:{free_port()}", "--peer", f"{LO}:{free_port()}", "--duration", "30", "--rt", "off"]
    refused("target", *peers, "--json", str(tmp_path), expect=f"--json {tmp_path}: is a directory")
    refused("target", *peers, "--json", str(tmp_path / "no" / "x.json"), expect="the folder")


BRIDGE = ["bridge", "--udp", f"{LO}:9", "--rt", "off"]


@pytest.mark.parametrize(
    ("flag", "value", "rule"),
    [
        ("--startup-timeout", "1e300", "--startup-timeout 1e300: must be a number of seconds in (0, 3600]"),
        (
            "--duration",
            "1e12",
            "--duration 1000000000000: must be a number of seconds in (0, 3600] for a loop run from Python",
        ),
        ("--stale-periods", "4294967296", "--stale-periods 4294967296: must be an integer in 1..=100000"),
        ("--watchdog-us", "4294967296", "--watchdog-us 4294967296: must be an integer in 1000..=1000000 µs"),
        ("--phase-us", "4294967296000", "--phase-us 4294967296000: must be an integer in 0..=900 µs"),
        ("--priority", "100", "--priority 100: must be an integer in 1..=99"),
    ],
)
def test_bridge_absurd_numbers_get_the_rule_they_broke(flag: str, value: str, rule: str) -> None:
    refused(*BRIDGE, "--startup-timeout", "30", flag, value, expect=rule)


@pytest.mark.parametrize("engine", ["python", "rust"])
@pytest.mark.parametrize(
    ("params", "rule"),
    [
        (["kc2_max=-1"], "--param kc2_max=-1: RLTDE refuses it: parameter `kc2_max[0]` = -1: must be finite and ≥ 0"),
        (["k0_bar=1"], "--param k0_bar=1: `k0_bar` is not a parameter of RLTDE (its parameters: m_bar, kc0,"),
        (["kc0=fast"], "--param kc0=fast: `kc0` must be a number (the controller has one joint)"),
        (["kc2_max"], "--param kc2_max: must be NAME=VALUE"),
        (["kc0=1", "ts=0.002"], "--param ts=0.002: the controller's ts must be the loop's period, 0.001 s"),
    ],
)
def test_bad_controller_parameters_are_refused_before_the_run(engine: str, params: list[str], rule: str) -> None:
    flags = [x for p in params for x in ("--param", p)]
    refused(*BRIDGE, "--engine", engine, "--startup-timeout", "30", "--controller", "rltde", *flags, expect=rule)


TARGET = ["target", "--udp", f"{LO}:0", "--peer", f"{LO}:9", "--rt", "off"]


@pytest.mark.parametrize(
    ("flag", "value", "rule"),
    [
        ("--ramp-ms", "1e300", "--ramp-ms 1e300: must be a number of milliseconds in [0, 100]"),
        ("--watchdog-periods", "4294967295", "--watchdog-periods 4294967295: must be an integer in 1..=1000 (periods)"),
        ("--watchdog-periods", "1001", "--watchdog-periods 1001: must be an integer in 1..=1000 (periods)"),
        ("--duration", "1e300", "--duration 1e300: must be a number of seconds in (0, 604800]"),
        ("--spin-us", "4294967296000", "--spin-us 4294967296000: must be an integer in 0..=1000 µs"),
        ("--cmd-spin-us", "501", "--cmd-spin-us 501: must be an integer in 0..=500 µs"),
    ],
)
def test_target_safety_settings_and_numbers_have_maxima(flag: str, value: str, rule: str) -> None:
    refused(*TARGET, flag, value, expect=rule)


def test_a_udp_peer_on_port_0_is_refused_naming_the_option() -> None:
    refused("target", "--udp", f"{LO}:0", "--peer", f"{LO}:0", "--rt", "off", expect="`peer` = 127.0.0.1:0: the port")
    for engine in ("python", "rust"):
        refused(
            "bridge",
            "--engine",
            engine,
            "--target",
            f"udp://{LO}:0",
            "--rt",
            "off",
            expect="--target 'udp://127.0.0.1:0'",
        )


def _cap_memory() -> None:
    import resource

    # A regression (a day's log preallocated: 8 GB) fails in the child, not on the shared machine.
    resource.setrlimit(resource.RLIMIT_AS, (3 << 30, 3 << 30))


@pytest.mark.parametrize("engine", ["python", "rust"])
def test_a_day_long_bridge_run_is_refused_and_an_hour_starts_at_once(engine: str) -> None:
    """Both engines keep every log row in memory (96 B per step): a day would be 8.3 GB."""
    base = [*BRIDGE, "--engine", engine, "--startup-timeout", "0.5"]
    refused(
        *base,
        "--duration",
        "86400",
        expect="--duration 86400: must be a number of seconds in (0, 3600] for a loop run from Python",
    )
    t0 = time.monotonic()
    r = subprocess.run(
        [*TLSMC, *base, "--duration", "3600"], capture_output=True, text=True, timeout=60, preexec_fn=_cap_memory
    )
    # No target: the start-up wait (0.5 s) ends it; nothing was preallocated that a 3 GiB cap refuses.
    assert r.returncode == 2, r.stderr
    assert "no valid state" in r.stderr, r.stderr
    assert time.monotonic() - t0 < 30


@pytest.mark.parametrize(
    "args",
    [
        [*BRIDGE, "--stale-periods", "100000000000000000000"],
        [*BRIDGE, "--watchdog-us", "-100000000000000000000"],
        [*TARGET, "--watchdog-periods", "100000000000000000000"],
        [*TARGET, "--spin-us", "100000000000000000000"],
    ],
)
def test_integers_beyond_64_bits_are_one_line_errors_naming_the_option(args: list[str]) -> None:
    refused(*args, expect=f"argument {args[-2]}: {args[-1]}: far outside the option's range")
