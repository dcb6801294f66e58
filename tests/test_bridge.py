"""The Python bridge and `tlsmc target` (tlsmc.rt.bridge, tlsmc.rt.target, crates/tlsmc-py/src/rt.rs):
10 s closed-loop `experiment` runs against a real target process over loopback UDP and over a
pseudo-terminal, checked against the offline simulation and for missing samples; and the faults
of the bridge side: target killed, bridge killed, foreign, corrupted and wrong-version frames,
Ctrl-C, an exception in the loop, no target at all."""

from __future__ import annotations

import functools
import gc
import importlib.util
import json
import math
import select
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import tlsmc
import tlsmc._tlsmc as w
from conftest import sigint_default
from target_peer import free_port
from tlsmc.cli import main
from tlsmc.rt.bridge import (
    LOG_COLUMNS,
    BridgeConfig,
    StartupError,
    UdpLink,
    parse_udp_target,
    run_bridge,
)

TLSMC = [sys.executable, "-m", "tlsmc.cli"]
LO = "127.0.0.1"
# A shared 2-core VM stalls both processes for 3-15 ms now and then (measured: the bridge's
# period jitter max, the target's late ticks). With the default 3 ms watchdog each stall ramps the
# torque to zero, which a TDE controller pays for in tracking; the clean runs ask for a 20 ms
# watchdog and a 100-period stale limit. The watchdog and the stale exit have their own tests.
CLEAN_RUN_SLACK = ("--stale-periods", "100", "--watchdog-us", "20000")

has_pyserial = pytest.mark.skipif(importlib.util.find_spec("serial") is None, reason="needs pyserial (tlsmc[serial])")


@functools.cache
def offline(kind: str) -> tuple[float, float]:
    """MA and RMS (deg, 5–8 s) of the offline `experiment` on the basis the bridge reports:
    encoder position minus reference."""
    rec = tlsmc.experiment().raw.run(kind)
    t = rec.signal("t")
    e = np.degrees((rec.signal("theta_measured") - rec.signal("theta_d"))[:, 0])
    m = (t >= 5.0 - 1e-9) & (t <= 8.0 + 1e-9)
    return float(np.abs(e[m]).max()), float(np.sqrt(np.mean(e[m] ** 2)))


class Proc:
    """A `tlsmc ...` process whose stderr lines are collected by a thread as they come."""

    def __init__(self, *args: str) -> None:
        self.p = subprocess.Popen(
            [*TLSMC, *args],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            stdin=subprocess.DEVNULL,
            preexec_fn=sigint_default,
        )
        self.lines: list[str] = []
        self._cv = threading.Condition()
        self._eof = False
        threading.Thread(target=self._pump, daemon=True).start()

    def _pump(self) -> None:
        assert self.p.stderr is not None
        for line in self.p.stderr:
            with self._cv:
                self.lines.append(line.rstrip("\n"))
                self._cv.notify_all()
        with self._cv:
            self._eof = True
            self._cv.notify_all()

    def wait_line(self, marker: str, timeout: float = 10.0) -> str:
        """The first stderr line containing `marker` (fails if the process ends or time runs out)."""
        end = time.monotonic() + timeout
        with self._cv:
            while True:
                for line in self.lines:
                    if marker in line:
                        return line
                left = end - time.monotonic()
                if self._eof or left <= 0:
                    pytest.fail(f"no {marker!r} on stderr within {timeout} s; got {self.lines!r}")
                self._cv.wait(left)

    def finish(self, sig: int | None = None, timeout: float = 15.0) -> tuple[int, dict[str, Any], str]:
        """Signals the process (if `sig`), waits, and returns its exit code, JSON report and stderr."""
        if sig is not None:
            self.p.send_signal(sig)
        code = self.p.wait(timeout)
        assert self.p.stdout is not None
        out = self.p.stdout.read()
        with self._cv:
            self._cv.wait_for(lambda: self._eof, 5)
            err = "\n".join(self.lines)
        try:
            report = json.loads(out)
        except json.JSONDecodeError:
            pytest.fail(f"exit {code}, no JSON report on stdout: {out!r}; stderr: {err}")
        return code, report, err


@pytest.fixture
def spawn() -> Iterator[Callable[..., Proc]]:
    """Starts `tlsmc ...` processes; any still running at the end of the test is killed."""
    procs: list[Proc] = []

    def start(*args: str) -> Proc:
        procs.append(Proc(*args))
        return procs[-1]

    yield start
    for pr in procs:
        if pr.p.poll() is None:
            pr.p.kill()
        pr.p.wait(10)
        for f in (pr.p.stdout, pr.p.stderr):
            if f is not None:
                f.close()


def read_log(d: Path) -> tuple[list[str], np.ndarray]:
    text = (d / "samples.csv").read_text().splitlines()
    rows = [[float(x) if x else math.nan for x in line.split(",")] for line in text[1:]]
    return text[0].split(","), np.array(rows)


def check_log(d: Path, rep: dict[str, Any]) -> np.ndarray:
    """Every sample of the run is in the log: one row per step, consecutive target samples."""
    header, log = read_log(d)
    assert header == list(LOG_COLUMNS)
    assert len(log) == rep["steps"] == rep["log"]["rows_pushed"]
    seq = log[:, 1]
    assert np.all(np.diff(seq) > 0)
    assert seq[-1] - seq[0] == len(log) - 1 + rep["states_lost"]
    np.testing.assert_allclose(log[:, 0], (seq - seq[0]) * 1e-3, rtol=0, atol=1e-9)
    assert json.loads((d / "report.json").read_text()) == rep
    return log


def stalled(rep: dict[str, Any]) -> bool:
    """The machine stopped the run for longer than the clean runs' 20 ms watchdog (the target said
    WATCHDOG), or the bridge for more than 10 periods."""
    return rep["watchdog_trips"] > 0 or rep["period_jitter_us"]["max"] > 10_000


def check_clean_run(rep: dict[str, Any], tgt: dict[str, Any], d: Path, kind: str) -> str | None:
    """Asserts a clean 10 s run; returns why its tracking is outside 2x offline, or None."""
    assert rep["exit_reason"] == "duration", rep
    assert rep["steps"] == 10_000
    assert rep["log"]["rows_expected"] == 10_000
    assert rep["dropped"]["total"] == 0, rep["dropped"]
    assert tgt["dropped"]["total"] == 0, tgt["dropped"]
    # A loopback link at 1 kHz loses nothing; allow a stray state on a loaded machine, but counted.
    assert rep["states_lost"] <= 2, rep
    check_log(d, rep)
    assert (rep["zero_commands_attempted"], rep["zero_commands_sent"], rep["last_tau"]) == (3, 3, 0.0)
    # Every command the bridge sent reached the target and was applied (a stray loss allowed).
    sent = rep["commands_sent"] + rep["zero_commands_sent"]
    assert sent - 2 <= tgt["commands_applied"] <= sent, (sent, tgt["commands_applied"])
    assert rep["commands_sent"] >= 9_000, rep
    # After the bridge left, the target's watchdog took the torque to zero.
    assert tgt["final"]["tau"] == 0.0
    for key in ("period_jitter_us", "round_trip_us"):
        h = rep[key]
        assert h["count"] > 9_000, (key, h)
        assert 0 <= h["p50"] <= h["p99"] <= h["p99_9"] <= h["max"], (key, h)
    ma_off, rms_off = offline(kind)
    tr = rep["tracking"]
    assert tr["samples"] == 3001
    events = {k: rep[k] for k in ("missed_deadlines", "cycles_without_state", "states_lost", "watchdog_trips")}
    print(f"{kind}: bridge MA {tr['ma_deg']:.4f} RMS {tr['rms_deg']:.4f}; offline MA {ma_off:.4f} RMS {rms_off:.4f}")
    print(f"  {events}, period jitter {rep['period_jitter_us']}")
    # Not suspiciously better than the simulation of the same loop (no stall makes a run better).
    assert tr["ma_deg"] >= 0.5 * ma_off, (tr, ma_off)
    assert tr["rms_deg"] >= 0.5 * rms_off, (tr, rms_off)
    if tr["ma_deg"] <= 2 * ma_off and tr["rms_deg"] <= 2 * rms_off:
        return None
    got = f"MA {tr['ma_deg']:.4f} RMS {tr['rms_deg']:.4f}"
    return f"tracking {got} outside 2x offline (MA {ma_off:.4f} RMS {rms_off:.4f}): {events}"


def tracks_like_offline(run: Callable[[Path], tuple[dict[str, Any], dict[str, Any]]], d: Path, kind: str) -> None:
    """One clean run must pass every check. Only if the machine visibly stalled it (see `stalled`:
    measured by the run itself) and it failed is it run once more, and then that run must pass."""
    out = d / "attempt1"
    rep, tgt = run(out)
    try:
        problem = check_clean_run(rep, tgt, out, kind)
    except AssertionError as e:
        if not stalled(rep):
            raise
        problem = f"{type(e).__name__}: {e}"
    if problem is None:
        return
    if not stalled(rep):
        pytest.fail(problem)
    print(f"attempt 1: the machine stalled the run ({problem}); running it again")
    out = d / "attempt2"
    rep, tgt = run(out)
    problem = check_clean_run(rep, tgt, out, kind)
    if problem is not None:
        pytest.fail(problem)


def test_udp_experiment_10s_through_the_bridge_tracks_like_the_offline_simulation(spawn, tmp_path):
    def run(out: Path) -> tuple[dict[str, Any], dict[str, Any]]:
        tp, bp = free_port(), free_port()
        target = spawn("target", "--udp", f"{LO}:{tp}", "--peer", f"{LO}:{bp}", "--duration", "60")
        target.wait_line("ready")
        bridge = subprocess.run(
            [
                *TLSMC,
                "bridge",
                "--udp",
                f"{LO}:{tp}",
                "--bind",
                f"{LO}:{bp}",
                "--controller",
                "proposed",
                "--duration",
                "10",
                "--out",
                str(out),
                *CLEAN_RUN_SLACK,
            ],
            capture_output=True,
            text=True,
            timeout=60,
            check=False,
        )
        code, tgt, _ = target.finish(signal.SIGTERM)
        assert bridge.returncode == 0, bridge.stderr
        assert code == 0
        rep = json.loads(bridge.stdout)
        assert rep["role"] == "bridge"
        assert rep["controller"] == "Proposed"
        assert rep["link"] == f"udp {LO}:{bp} <-> {LO}:{tp}"
        return rep, tgt

    tracks_like_offline(run, tmp_path, "Proposed")


@pytest.mark.serial
@has_pyserial
def test_serial_pty_experiment_10s_through_the_bridge_tracks_like_the_offline_simulation(spawn, tmp_path):
    def run(out: Path) -> tuple[dict[str, Any], dict[str, Any]]:
        target = spawn("target", "--serial", "pty", "--duration", "60")
        path = target.wait_line("serial-pty:").removeprefix("serial-pty: ")
        assert path.startswith("/dev/")
        target.wait_line("ready")
        bridge = subprocess.run(
            [
                *TLSMC,
                "bridge",
                "--serial",
                path,
                "--controller",
                "mltde",
                "--duration",
                "10",
                "--out",
                str(out),
                *CLEAN_RUN_SLACK,
            ],
            capture_output=True,
            text=True,
            timeout=60,
            check=False,
        )
        code, tgt, _ = target.finish(signal.SIGTERM)
        assert bridge.returncode == 0, bridge.stderr
        assert code == 0
        rep = json.loads(bridge.stdout)
        assert rep["link"] == f"serial {path}"
        assert tgt["link"] == f"serial pty {path}"
        # At most the tail of a frame torn when the bridge opened the line (the pty moves bytes to
        # the reader asynchronously, so the open-time flush can split one); none during the run.
        assert rep["dropped"]["serial_skipped_bytes"] < w.FRAME_LEN
        return rep, tgt

    tracks_like_offline(run, tmp_path, "MLTDE")


class Proxy:
    """A UDP relay the bridge takes for its target: forwards both ways, records every command the
    bridge sent (arrival time, torque), and injects frames from the peer's own address."""

    def __init__(self, bridge: tuple[str, int], target: tuple[str, int]) -> None:
        self.bridge, self.target = bridge, target
        self.front = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.front.bind((LO, 0))
        self.back = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.back.bind((LO, 0))
        self.commands: list[tuple[float, float]] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    @property
    def front_port(self) -> int:
        return int(self.front.getsockname()[1])

    @property
    def back_port(self) -> int:
        return int(self.back.getsockname()[1])

    def _run(self) -> None:
        while not self._stop.is_set():
            ready, _, _ = select.select([self.front, self.back], [], [], 0.05)
            for s in ready:
                try:
                    data, addr = s.recvfrom(2048)
                except ConnectionRefusedError:
                    continue  # the target is gone; the bridge's commands still arrive at the front
                try:
                    if s is self.front and addr == self.bridge:
                        self.commands.append((time.monotonic(), w.decode(data).tau[0]))
                        self.back.sendto(data, self.target)
                    elif s is self.back and addr == self.target:
                        self.front.sendto(data, self.bridge)
                except ConnectionRefusedError:
                    pass  # an ICMP port-unreachable from a peer that is gone

    def inject(self, data: bytes) -> None:
        self.front.sendto(data, self.bridge)

    def wait_commands(self, n: int, timeout: float = 15.0) -> None:
        end = time.monotonic() + timeout
        while len(self.commands) < n:
            assert time.monotonic() < end, f"only {len(self.commands)} commands relayed"
            time.sleep(0.02)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(5)
        self.front.close()
        self.back.close()


@pytest.fixture
def relay() -> Iterator[Callable[[tuple[str, int], tuple[str, int]], Proxy]]:
    made: list[Proxy] = []

    def make(bridge: tuple[str, int], target: tuple[str, int]) -> Proxy:
        made.append(Proxy(bridge, target))
        return made[-1]

    yield make
    for p in made:
        p.close()


def start_behind_proxy(spawn, relay, tmp_path: Path, controller: str, *extra: str):
    tp, bp = free_port(), free_port()
    proxy = relay((LO, bp), (LO, tp))
    target = spawn("target", "--udp", f"{LO}:{tp}", "--peer", f"{LO}:{proxy.back_port}", "--duration", "60")
    target.wait_line("ready")
    bridge = spawn(
        "bridge",
        "--udp",
        f"{LO}:{proxy.front_port}",
        "--bind",
        f"{LO}:{bp}",
        "--controller",
        controller,
        "--duration",
        "10",
        "--out",
        str(tmp_path),
        *extra,
    )
    return proxy, target, bridge, bp


def test_target_killed_mid_run_is_stale_and_the_bridge_commands_zero(spawn, relay, tmp_path):
    proxy, target, bridge, _ = start_behind_proxy(spawn, relay, tmp_path, "rltde")
    proxy.wait_commands(500)
    killed_at = time.monotonic()
    target.p.kill()
    target.p.wait(10)
    code, rep, err = bridge.finish()
    assert code == 3, err
    assert rep["exit_reason"] == "stale_target"
    assert 400 <= rep["steps"] < 10_000
    assert rep["cycles_without_state"] >= 10
    assert (rep["zero_commands_attempted"], rep["last_tau"]) == (3, 0.0)
    # The zero torque really went out, after the target died, and was the last word.
    last = proxy.commands[-3:]
    assert [tau for _, tau in last] == [0.0, 0.0, 0.0]
    assert all(at > killed_at for at, _ in last)
    check_log(tmp_path, rep)


def test_bridge_killed_mid_run_trips_the_target_watchdog_to_zero_torque(spawn, tmp_path):
    tp, bp = free_port(), free_port()
    target = spawn("target", "--udp", f"{LO}:{tp}", "--peer", f"{LO}:{bp}", "--duration", "60")
    target.wait_line("ready")
    bridge = spawn("bridge", "--udp", f"{LO}:{tp}", "--bind", f"{LO}:{bp}", "--controller", "pppd")
    bridge.wait_line("tlsmc bridge: pppd")
    time.sleep(1.2)
    bridge.p.kill()
    bridge.p.wait(10)
    time.sleep(0.2)
    code, tgt, _ = target.finish(signal.SIGTERM)
    assert code == 0
    assert tgt["commands_applied"] > 300, tgt
    assert tgt["watchdog_trips_controller_left"] == 1, tgt  # the killed bridge's silence
    assert tgt["final"]["watchdog_tripped"] is True
    assert tgt["final"]["tau"] == 0.0
    # Zero torque within the watchdog (3 periods), its ramp (2 ms) and one period.
    assert 0 < tgt["zero_torque_after_us_max"] <= 6000, tgt


def test_foreign_corrupted_and_wrong_version_frames_are_dropped_counted_and_ctrl_c_sends_zero(spawn, relay, tmp_path):
    proxy, target, bridge, bp = start_behind_proxy(spawn, relay, tmp_path, "proposed", "--stale-periods", "100")
    proxy.wait_commands(300)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as stranger:
        stranger.bind((LO, 0))
        for i in range(20):
            # Valid states far ahead in sequence and far off in position: taken, they would show.
            good = w.encode_state(seq=1_000_000 + i, theta=[1.0], theta_dot=[0.0], tau=[0.0])
            stranger.sendto(good, (LO, bp))
            bad_crc = bytearray(good)
            bad_crc[30] ^= 0x40
            proxy.inject(bytes(bad_crc))
            proxy.inject(w.reseal(good[:4] + bytes([w.PROTOCOL_VERSION + 1]) + good[5:]))
            time.sleep(0.01)
    time.sleep(0.2)
    sent_before = len(proxy.commands)
    code, rep, err = bridge.finish(signal.SIGINT)
    assert code == 0, err
    assert rep["exit_reason"] == "signal"
    d = rep["dropped"]
    assert (d["wrong_peer"], d["crc"], d["version"], d["total"], d["invalid"]) == (20, 20, 20, 60, 40), d
    assert d["stale"] == 0, d
    assert rep["states_lost"] == 0, rep
    log = check_log(tmp_path, rep)
    assert np.abs(log[:, LOG_COLUMNS.index("theta")]).max() < 0.6  # never the injected 1 rad
    assert (rep["zero_commands_attempted"], rep["zero_commands_sent"], rep["last_tau"]) == (3, 3, 0.0)
    assert len(proxy.commands) > sent_before
    assert [tau for _, tau in proxy.commands[-3:]] == [0.0, 0.0, 0.0]
    _, tgt, _ = target.finish(signal.SIGTERM)
    assert tgt["dropped"]["total"] == 0


class Recording(UdpLink):
    """A UDP link that keeps what it sent and, after `fail_after` received events, raises."""

    def __init__(self, target: tuple[str, int], fail_after: int | None = None) -> None:
        super().__init__(target)
        self.sent: list[bytes] = []
        self.received = 0
        self.fail_after = fail_after

    def send(self, frame: bytes) -> bool:
        self.sent.append(frame)
        return super().send(frame)

    def pump(self, loop: w.LoopState) -> bool:
        got = super().pump(loop)
        if got:
            self.received += 1
            if self.fail_after is not None and self.received > self.fail_after:
                raise RuntimeError("a bug in the loop")
        return got


def test_an_exception_in_the_loop_sends_zero_torque_and_propagates():
    tp = free_port()
    link = Recording((LO, tp), fail_after=300)
    target = w.Target(udp=f"{LO}:{tp}", peer=f"{LO}:{link.address[1]}", duration=20, realtime=False)
    runner = threading.Thread(target=target.run)
    runner.start()
    try:
        with pytest.raises(RuntimeError, match="a bug in the loop"):
            run_bridge(link, controller="pppd", duration=5.0, realtime=False)
    finally:
        target.stop()
        runner.join(10)
        link.close()
    assert gc.isenabled()
    taus = [w.decode(b).tau[0] for b in link.sent]
    # One command per deadline with a new state: at normal priority on a loaded machine several
    # of the 300 states can fall between two deadlines (146 and 200 commands seen at load 10).
    assert len(taus) > 100
    assert taus[-3:] == [0.0, 0.0, 0.0]
    assert any(t != 0.0 for t in taus[:-3])
    rep = target.report
    assert rep is not None
    assert rep["commands_applied"] == len(taus)


def test_no_target_is_a_startup_error_after_zero_torque():
    link = Recording((LO, free_port()))
    try:
        with pytest.raises(StartupError, match="no valid state from the target") as e:
            run_bridge(link, startup_timeout=0.2, realtime=False)
    finally:
        link.close()
    assert isinstance(e.value, TimeoutError)
    assert isinstance(e.value, tlsmc.TlsmcError)
    assert [w.decode(b).tau[0] for b in link.sent] == [0.0, 0.0, 0.0]


def test_the_target_binding_runs_stops_and_checks_its_parameters():
    t = w.Target(udp=f"{LO}:0", peer=f"{LO}:{free_port()}", realtime=False)
    assert t.link.startswith(f"udp {LO}:")
    assert t.pty_path is None
    assert t.report is None
    threading.Timer(0.3, t.stop).start()
    start = time.monotonic()
    rep = t.run()
    assert 0.25 < time.monotonic() - start < 3
    assert rep == t.report
    assert rep["role"] == "target"
    assert 200 <= rep["ticks"] <= 3000
    assert rep["states_sent"] + rep["states_not_sent"] == rep["ticks"]
    assert rep["commands_applied"] == 0
    assert rep["final"]["tau"] == 0.0
    assert "not requested" in rep["realtime"]
    for kw, name in (
        ({"udp": f"{LO}:0"}, "peer"),
        ({"udp": "nowhere", "peer": f"{LO}:1"}, "udp"),
        ({"udp": f"{LO}:0", "peer": "x:y"}, "peer"),
        ({"udp": f"{LO}:0", "peer": f"{LO}:1", "serial": "pty"}, "serial"),
        ({}, "udp"),
        ({"udp": f"{LO}:0", "peer": f"{LO}:1", "duration": 0.0}, "duration"),
        ({"udp": f"{LO}:0", "peer": f"{LO}:1", "watchdog_periods": 0}, "watchdog_periods"),
        ({"udp": f"{LO}:0", "peer": f"{LO}:1", "ramp_ms": math.nan}, "ramp_ms"),
        ({"udp": f"{LO}:0", "peer": f"{LO}:1", "priority": 0}, "priority"),
        ({"udp": f"{LO}:0", "peer": f"{LO}:1", "cmd_spin_us": 501}, "cmd_spin_us"),
        ({"serial": "/dev/null", "baud_rate": 12345}, "baud_rate"),
    ):
        with pytest.raises(tlsmc.ParameterError, match=name) as e:
            w.Target(**kw)
        assert e.value.parameter == name
    with pytest.raises(OSError, match="cannot open serial device /nonexistent/tty"):
        w.Target(serial="/nonexistent/tty")


@pytest.mark.parametrize("kind", ["Proposed", "MLTDE"])
def test_the_bridge_velocity_is_the_offline_experiments(kind):
    # The bridge gets positions only; Sensor.from_position must give the offline run's velocity.
    rec = tlsmc.experiment().raw.run(kind)
    sensor = tlsmc.experiment().raw.sensor()
    theta = rec.signal("theta_measured")
    got = np.array([sensor.from_position(th)[1] for th in theta])
    np.testing.assert_array_equal(got, rec.signal("theta_dot_measured"))


def test_configuration_and_usage_errors_are_named(capsys):
    for kw, name in (
        ({"controller": "foo"}, "controller"),
        ({"duration": -1.0}, "duration"),
        ({"duration": math.nan}, "duration"),
        ({"phase_us": 1000}, "phase_us"),
        ({"spin_us": -1}, "spin_us"),
        ({"stale_periods": 0}, "stale_periods"),
        ({"stale_periods": 2**40}, "stale_periods"),
        ({"watchdog_us": -1}, "watchdog_us"),
        # Shorter than a period: the target's watchdog would trip between any two commands.
        ({"watchdog_us": 500}, "watchdog_us"),
        ({"phase_us": 950}, "phase_us"),
        ({"startup_timeout": 0.0}, "startup_timeout"),
        ({"window": (8.0, 5.0)}, "window"),
    ):
        with pytest.raises(tlsmc.ParameterError, match=name) as e:
            BridgeConfig(**kw)  # type: ignore[arg-type]
        assert e.value.parameter == name
    link = UdpLink((LO, 9))
    try:
        with pytest.raises(TypeError, match="bogus"):
            run_bridge(link, bogus=1)
        with pytest.raises(TypeError, match="not both"):
            run_bridge(link, BridgeConfig(), duration=1.0)
    finally:
        link.close()
    assert parse_udp_target("udp://127.0.0.1:9000") == (LO, 9000)
    for bad in ("tcp://127.0.0.1:9000", "udp://127.0.0.1", "udp://127.0.0.1:0", "udp://:80", "udp://h:99999"):
        with pytest.raises(tlsmc.ParameterError, match="--target"):
            parse_udp_target(bad)
    assert main(["bridge"]) == 2
    assert main(["bridge", "--target", "udp://127.0.0.1:9", "--serial", "/dev/null"]) == 2
    assert "give one of --udp" in capsys.readouterr().err
    assert main(["bridge", "--target", "http://x"]) == 2
    assert "must be udp://HOST:PORT" in capsys.readouterr().err
    assert main(["target"]) == 2
    assert main(["target", "--udp", f"{LO}:0"]) == 2
    assert "`peer` is required" in capsys.readouterr().err
    assert main(["target", "--serial", "/nonexistent/tty"]) == 2
    assert "cannot open serial device" in capsys.readouterr().err
