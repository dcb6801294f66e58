"""The Franka link (python/tlsmc/rt/franka.py) against franky-sim, a MuJoCo FR3 that speaks
libfranka's protocol, started as a real process on 127.0.0.1 and driven through pylibfranka (the
robot's own client library): the four controllers on fr3-track, the stops, the rate limit, the dry
run, Ctrl-C and SIGTERM, a robot that dies mid-run, bad input. docs/franka.md says what franky-sim
does not check. Skips, saying why, only where pylibfranka or franky-sim is not installed.

One franky-sim serves the module (it takes one client at a time; each run connects and leaves);
the test that kills it starts it again."""

from __future__ import annotations

import importlib.util
import json
import os
import signal
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import tlsmc
from conftest import sigint_default
from tlsmc.rt.franka import STATE_TIMEOUT

_spec = importlib.util.spec_from_file_location("franka_sim", Path(__file__).parents[1] / "benches" / "franka_sim.py")
assert _spec is not None
assert _spec.loader is not None
franka_sim = importlib.util.module_from_spec(_spec)
sys.modules["franka_sim"] = franka_sim
_spec.loader.exec_module(franka_sim)

_why = franka_sim.missing()
pytestmark = pytest.mark.skipif(_why is not None, reason=_why or "")

HOST = franka_sim.HOST
FR3 = tlsmc.Arm.from_urdf(tlsmc.scenarios.MODELS / "fr3/fr3.urdf", tip="fr3_hand")


class Sim:
    """The module's franky-sim, which a test may kill and start again."""

    def __init__(self) -> None:
        self._cm: Any = None
        self.proc: subprocess.Popen[bytes] | None = None

    def start(self) -> None:
        self._cm = franka_sim.franky_sim()
        self.proc = self._cm.__enter__()

    def stop(self) -> None:
        if self._cm is not None:
            self._cm.__exit__(None, None, None)
            self._cm = None

    def restart(self) -> None:
        self.stop()
        self.start()


@pytest.fixture(scope="module")
def sim() -> Iterator[Sim]:
    s = Sim()
    s.start()
    try:
        yield s
    finally:
        s.stop()


@pytest.fixture
def fresh(sim: Sim) -> Sim:
    """The module's franky-sim started again (1-2 s): its arm at its start pose, at rest, as a run
    that depends on where it starts needs it (a run starts where the last one left the arm)."""
    sim.restart()
    return sim


def run(**kw: Any) -> Any:
    from tlsmc.rt.franka import run_franka

    kw.setdefault("rt", "ignore")  # this machine's kernel has no real-time scheduling
    # A longer wait for a state than the link's 75 ms (franky-sim stalled past 60 ms once at load
    # 7.5): only the test of a killed robot needs the watchdog's default.
    kw.setdefault("state_timeout", 0.5)
    return run_franka(HOST, **kw)


def steps_of(result: Any) -> np.ndarray:
    n = 7
    sent = np.column_stack([result.column(f"tau_sent_{j}") for j in range(1, n + 1)])
    return np.abs(np.diff(sent, axis=0))


# --- the four controllers -------------------------------------------------------------------------

HOME = [0.0, 0.0, 0.0, -1.57, 0.0, 1.57, 0.785]


def armature() -> np.ndarray:
    """franky-sim's rotor inertia per joint (its MJCF's `armature`, python/tlsmc/models/fr3/fr3.xml):
    0.195 kg·m² on joints 1-4, 0.074 on 5-7, which the URDF (and so fr3-track's gains) lacks."""
    root = ET.parse(tlsmc.scenarios.MODELS / "fr3/fr3.xml").getroot()
    default = float(root.find("default/default[@class='fr3']/joint").get("armature"))
    joints = {j.get("name"): j for j in root.iter("joint") if (j.get("name") or "").startswith("fr3_joint")}
    return np.array([float(joints[f"fr3_joint{i}"].get("armature", default)) for i in range(1, 8)])


def pppd_with_rotor_inertia(scale: float = 1.0) -> tuple[str, ...]:
    """PPPD's gains by the arm rule (`kp = M_ii ω²`, `kv = 2 M_ii ω`, `k_eps ∝ M_ii`: linear in the
    mass matrix's diagonal) on `M(home) + armature`: fr3-track's gains scaled joint by joint."""
    pppd = FR3.model_gains(np.asarray(HOME))["controller"]["pppd"]
    d = np.diag(FR3.mass_matrix(np.asarray(HOME)))
    ratio = scale * (d + armature()) / d
    return tuple(f"{k}=" + ",".join(f"{v:.9g}" for v in np.asarray(pppd[k]) * ratio) for k in ("kp", "kv", "k_eps"))


# With fr3-track's own gains (the URDF's inertias) every controller loses joint 7 on franky-sim,
# whose MJCF adds 0.074 kg·m² of rotor inertia and 0.248 N·m of friction to a joint the URDF gives
# 0.002 kg·m²: it sticks, then the controller's torque breaks it loose and it spins up (measured
# 2026-12-18, docs/franka.md: stopped at 1.39 s, 0.23 s, 5.28 s and 0.79 s). The velocity stop
# ends each run before joint 7 reaches its 5.26 rad/s.
@pytest.mark.parametrize("controller", ["Proposed", "RLTDE", "MLTDE", "PPPD"])
def test_fr3_tracks_gains_lose_joint_7_on_franky_sim_and_the_velocity_stop_ends_the_run(fresh, controller):
    r = run(scenario="fr3-track", controller=controller, duration=10.0)
    rep = r.report
    stop = rep["franka"]["stop"]
    assert rep["exit_reason"] == "link_stop", rep["tracking"]
    j = stop["joint"]
    assert j == 7
    assert stop["rule"] == "joint_velocity_limit"
    assert abs(stop["limit"]) == FR3.velocity_limits[j - 1]
    assert abs(stop["value"]) <= abs(stop["limit"]) < abs(stop["predicted"])
    assert np.abs(r.column(f"theta_dot_{j}")).max() <= abs(stop["limit"])
    assert rep["franka"]["motion_finished"]
    assert rep["franka"]["last_command"] == [0.0] * 7
    assert steps_of(r).max() <= 1.0


# With the rotor inertia in the rule, PPPD tracks: MA 0.014° over 5-8 s, largest |e| 0.71° over
# the run (measured 2026-12-18; `tlsmc run fr3-track`'s PPPD, gravity and no armature: MA 78.9°).
def test_pppd_with_the_rotor_inertia_tracks_fr3_track_for_10_s(fresh):
    r = run(scenario="fr3-track", controller="PPPD", duration=10.0, params=pppd_with_rotor_inertia())
    rep = r.report
    assert rep["exit_reason"] == "duration", rep["link_stop"]
    assert rep["steps"] == 10_000
    assert rep["tracking"]["ma_deg"] < 0.1, rep["tracking"]
    e = np.column_stack([r.column(f"e_deg_{j}") for j in range(1, 8)])
    assert np.abs(e).max() < 2.0
    assert rep["franka"]["motion_finished"]
    # franky-sim is the clock; it lets robot time pass only when this process stalls (a few ms
    # under load here, docs/franka.md): the loop counts them lost.
    assert rep["franka"]["robot_ms_lost"] == rep["states_lost"] < 100
    assert steps_of(r).max() <= 1.0
    assert rep["franka"]["work_us"]["p99"] < 1000.0


# --- the stops ------------------------------------------------------------------------------------


def limits_with(**override: Any) -> Any:
    """The FR3 model's limits and stops with one joint's `lower`, `upper` or `velocity` changed."""
    from tlsmc._tlsmc import Limits
    from tlsmc.rt.franka import FR3_TAU_MAX, FRANKA_RATE_MAX

    lo, hi = (np.array(v) for v in FR3.position_limits)
    vel = np.array(FR3.velocity_limits)
    for key, (joint, value) in override.items():
        {"lower": lo, "upper": hi, "velocity": vel}[key][joint - 1] = value
    return Limits(list(FR3_TAU_MAX), FRANKA_RATE_MAX, lo, hi, vel)


def test_a_reference_that_leaves_a_joint_limit_stops_before_it(fresh):
    # fr3-track swings joint 4 by ±0.3 rad about -1.57: an upper limit at -1.45 is left at once.
    r = run(
        scenario="fr3-track",
        controller="PPPD",
        duration=5.0,
        params=pppd_with_rotor_inertia(),
        limits=limits_with(upper=(4, -1.45)),
    )
    rep = r.report
    stop = rep["franka"]["stop"]
    assert rep["exit_reason"] == "link_stop"
    assert (stop["rule"], stop["joint"], stop["limit"]) == ("joint_position_limit", 4, -1.45)
    assert stop["value"] < -1.45 < stop["predicted"]  # before the limit, from the start pose
    assert rep["franka"]["motion_finished"]
    assert rep["franka"]["last_command"] == [0.0] * 7
    q4 = r.column("theta_4")
    assert q4.max() < -1.45


def fr3_without_start_move(shift: float) -> Any:
    """fr3-track without its start move, about ``HOME + shift``: the reference starts away from
    where the robot is (a step the start move exists to avoid)."""
    path = str(tlsmc.scenarios.MODELS / "fr3/fr3.urdf")
    doc = {
        "name": "fr3-step",
        "plant": {"model": "urdf", "path": path, "tip": "fr3_hand"},
        "loop": {"ts": 1e-3, "substeps": 5, "duration": 10.0},
        "initial": {"theta": HOME},
        "reference": {
            "amplitude": [0.4, 0.3, 0.4, 0.3, 0.5, 0.4, 0.5],
            "omega": [1.0, 1.2, 1.4, 1.6, 1.8, 2.0, 2.2],
            "offset": [h + shift for h in HOME],
        },
    }
    return tlsmc.Scenario.from_dict(doc, source="<test fr3-step>")


def test_a_torque_step_past_the_rate_limit_is_clipped_and_counted(fresh):
    # PPPD's stiffness (2600 N·m/rad on joint 1), 0.01 rad from its reference at the first tick:
    # it asks for a step of tens of N·m, far past 1 N·m per ms.
    sc = fr3_without_start_move(0.01)
    r = run(scenario=sc, controller="PPPD", duration=1.0, params=pppd_with_rotor_inertia())
    rep = r.report
    assert np.abs(r.column("tau_cmd_1")[:5]).max() > 5.0  # the step asked for
    clipped = r.column("clipped").astype(int)
    assert sum(rep["franka"]["rate_clips"]) > 0
    # Each clip is logged: the ticks whose mask has a rate bit are those counted.
    per_joint = [int(np.count_nonzero(clipped & (1 << (8 + i)))) for i in range(7)]
    assert per_joint == rep["franka"]["rate_clips"]
    assert steps_of(r).max() <= 1.0


def test_a_dry_run_computes_every_torque_and_commands_zero(sim):
    r = run(scenario="fr3-track", controller="Proposed", duration=1.0, dry_run=True)
    rep = r.report
    assert rep["exit_reason"] == "duration"
    assert rep["franka"]["dry_run"]
    sent = np.column_stack([r.column(f"tau_sent_{j}") for j in range(1, 8)])
    assert np.all(sent == 0.0)
    tau = np.column_stack([r.column(f"tau_cmd_{j}") for j in range(1, 8)])
    assert np.abs(tau).max() > 0.1  # the controller ran
    got = np.column_stack([r.column(f"tau_J_d_{j}") for j in range(1, 8)])
    assert np.abs(got).max() < 1e-6  # and the robot got zero
    assert rep["steps"] == 1000


# --- the way out ----------------------------------------------------------------------------------


def cli(*args: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "tlsmc.cli", "bridge", "--franka", HOST, "--rt", "ignore", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=sigint_default,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_mid_run_gives_zero_torque_motion_finished_and_a_report(fresh, tmp_path, sig):
    log = tmp_path / "samples.csv"
    gains = [a for g in pppd_with_rotor_inertia() for a in ("--param", g)]
    p = cli("--scenario", "fr3-track", "--controller", "PPPD", "--duration", "30", "--log", str(log), *gains)
    try:
        # Running once the link says so, and a little longer.
        assert p.stderr is not None
        line = p.stderr.readline()
        assert "Franka" in line, line
        time.sleep(3.0)
        p.send_signal(sig)
        out, err = p.communicate(timeout=30)
    finally:
        if p.poll() is None:
            p.kill()
            p.communicate()
    assert p.returncode == 0, err
    rep = json.loads(out)
    assert rep["exit_reason"] == "signal"
    assert rep["franka"]["signal"] == signal.Signals(sig).name
    assert rep["franka"]["motion_finished"]
    assert rep["franka"]["last_command"] == [0.0] * 7
    assert 0 < rep["steps"] < 30_000
    assert log.read_text().count("\n") == rep["steps"] + 1
    link = (tmp_path / "samples.franka.csv").read_text().splitlines()
    assert link[0].split(",")[-3:] == ["clipped", "success_rate", "work_us"]
    assert len(link) == rep["steps"] + 1
    # The robot is back in Idle, holding still: nothing drives it.
    import pylibfranka as plf

    state = plf.Robot(HOST, plf.RealtimeConfig.kIgnore).read_once()
    assert str(state.robot_mode) == "RobotMode.Idle"


def test_a_robot_killed_mid_run_ends_the_run_with_a_reason_within_100_ms(fresh):
    killed: list[float] = []

    def kill_at_500(k: int, state: Any) -> None:
        if k == 500 and fresh.proc is not None:
            fresh.proc.kill()
            killed.append(time.monotonic())

    try:
        r = run(
            scenario="fr3-track",
            controller="PPPD",
            duration=10.0,
            params=pppd_with_rotor_inertia(),
            on_tick=kill_at_500,
            state_timeout=STATE_TIMEOUT,
        )
        ended = time.monotonic()
    finally:
        fresh.restart()
    rep = r.report
    assert killed
    assert rep["exit_reason"] == "link_stop"
    # libfranka raises (its socket refused, or shut down by the watchdog): the robot is gone.
    assert rep["franka"]["reason"] == "robot_lost", rep["franka"]
    assert "NetworkException" in rep["franka"]["error"]
    assert rep["franka"]["watchdog"]["fired"], rep["franka"]["error"]
    assert ended - killed[0] < 0.1, ended - killed[0]
    assert 500 <= rep["steps"] <= 501


# --- bad input ------------------------------------------------------------------------------------


def test_a_host_that_does_not_answer_is_one_line_and_no_torque(sim):
    # 127.0.0.2 is the loopback too, and nothing listens there.
    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "tlsmc.cli",
            "bridge",
            "--franka",
            "127.0.0.2",
            "--rt",
            "ignore",
            "--scenario",
            "fr3-track",
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert lines[-1].startswith("tlsmc bridge: error: --franka 127.0.0.2: no robot answers"), p.stderr
    assert p.stdout == ""


@pytest.mark.parametrize(
    ("scenario", "says"),
    [
        ("ur5-track", "scenario: the arm has 6 joints: an FR3 has 7"),
        ("panda-track", "scenario: joint "),
    ],
)
def test_a_scenario_that_does_not_fit_an_fr3_is_one_line_and_no_torque(sim, scenario, says):
    from tlsmc._tlsmc import ParameterError

    with pytest.raises(ParameterError, match=says):
        run(scenario=scenario, controller="Proposed", duration=1.0)
    # franky-sim was never connected: its robot still rests where the last run left it.
    import pylibfranka as plf

    state = plf.Robot(HOST, plf.RealtimeConfig.kIgnore).read_once()
    assert str(state.robot_mode) == "RobotMode.Idle"
