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
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import tlsmc
from conftest import sigint_default
from tlsmc.rt.franka import STATE_TIMEOUT
from tlsmc.scenarios import FR3_ARMATURE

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


def tracking_bound_deg(controller: str) -> float:
    """The largest |e| (°, any joint, the whole run) ``tlsmc run fr3-track`` gives this controller,
    times four: the bound on franky-sim, whose plant differs from the simulation's in what the
    URDF lacks (friction loss 0.25-1.14 N·m where the URDF has 0.2, damping 0.21), which adds
    gravity itself, and which lets robot time pass while this process stalls. Measured 2026-12-18:
    simulation 0.093°, 0.228°, 0.906° for RLTDE, MLTDE, PPPD; franky-sim 0.074°, 0.231°, 0.705°
    (ratios 0.80, 1.01, 0.78, the same in 4-10 runs each at load 7-10.5), and once RLTDE 0.225°
    (2.4×, its MA unchanged) in a whole-suite run at load 14."""
    r = tlsmc.builtin("fr3-track").run(controller)
    return 4.0 * float(np.rad2deg(np.abs(r.e)).max())


def largest_error_deg(result: Any) -> float:
    return float(np.abs(np.column_stack([result.column(f"e_deg_{j}") for j in range(1, 8)])).max())


# fr3-track carries franky-sim's rotor inertia (scenarios.FR3_ARMATURE), so its gains by the arm
# rule are those of the arm franky-sim simulates: RLTDE, MLTDE and PPPD track for 10 s.
@pytest.mark.parametrize("controller", ["RLTDE", "MLTDE", "PPPD"])
def test_each_controller_tracks_fr3_track_on_franky_sim_within_four_times_the_simulation(fresh, controller):
    r = run(scenario="fr3-track", controller=controller, duration=10.0)
    rep = r.report
    assert rep["exit_reason"] == "duration", rep["link_stop"]
    assert rep["steps"] == 10_000
    bound = tracking_bound_deg(controller)
    assert largest_error_deg(r) < bound, (largest_error_deg(r), bound, rep["tracking"])
    assert rep["franka"]["motion_finished"]
    assert rep["franka"]["last_command"] == [0.0] * 7
    # franky-sim is the clock; it lets robot time pass only when this process stalls (a few ms
    # under load here, docs/franka.md): the loop counts them lost.
    assert rep["franka"]["robot_ms_lost"] == rep["states_lost"] < 100
    assert steps_of(r).max() <= 1.0
    assert sum(rep["franka"]["rate_clips"]) < 500  # measured 0-109
    assert rep["franka"]["work_us"]["p99"] < 1000.0


# The proposed controller's torque chatters on joints 1-4 with fr3-track's gains: in the
# simulation too, 76-100 % of its 1 ms steps there are larger than 1 N·m (up to 5.7 N·m; the
# others': under 0.5 %). A Franka allows 1 N·m per ms, so on franky-sim the rate limit clips it
# thousands of times per joint, and then it mostly loses joint 1 or 2: measured 2026-12-18, 8 runs
# of 10 ended by the velocity stop (at 2.8-8.5 s), two tracked 10 s (worst joint's MA 0.034° and
# 0.038°). docs/franka.md, "Tracking on franky-sim". Either way the rate limit held and a stop is
# named.
def test_the_proposed_controller_chatters_into_the_rate_limit_on_franky_sim(fresh):
    r = run(scenario="fr3-track", controller="Proposed", duration=10.0)
    rep = r.report
    clips = rep["franka"]["rate_clips"]
    assert min(clips[:4]) > 1000, clips
    assert steps_of(r).max() <= 1.0
    if rep["exit_reason"] == "duration":
        assert max(rep["tracking"]["per_joint"]["ma_deg"]) < 0.1, rep["tracking"]  # measured 0.034-0.038°
    else:
        assert rep["exit_reason"] == "link_stop", rep["franka"]
        assert rep["franka"]["stop"]["rule"] == "joint_velocity_limit", rep["franka"]["stop"]
    assert rep["franka"]["motion_finished"]
    assert rep["franka"]["last_command"] == [0.0] * 7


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


def test_a_joint_driven_past_its_velocity_limit_stops_before_it(fresh):
    # fr3-track's start move brings joint 7 up to the sinusoid's speed there, A·ω = 0.5 · 2.2 =
    # 1.1 rad/s, within its 0.53 s: a limit of 0.6 rad/s is passed on the way (at 0.12 s, measured).
    r = run(scenario="fr3-track", controller="PPPD", duration=5.0, limits=limits_with(velocity=(7, 0.6)))
    rep = r.report
    stop = rep["franka"]["stop"]
    assert rep["exit_reason"] == "link_stop", rep["franka"]
    assert (stop["rule"], stop["joint"], abs(stop["limit"])) == ("joint_velocity_limit", 7, 0.6)
    assert abs(stop["value"]) <= 0.6 < abs(stop["predicted"])  # before the limit
    assert np.abs(r.column("theta_dot_7")).max() <= 0.6
    assert 0.05 < stop["t"] < 0.53
    assert rep["franka"]["motion_finished"]
    assert rep["franka"]["last_command"] == [0.0] * 7


def fr3_without_start_move(shift: float) -> Any:
    """fr3-track without its start move, about ``HOME + shift``: the reference starts away from
    where the robot is (a step the start move exists to avoid)."""
    path = str(tlsmc.scenarios.MODELS / "fr3/fr3.urdf")
    doc = {
        "name": "fr3-step",
        "plant": {"model": "urdf", "path": path, "tip": "fr3_hand", "armature": list(FR3_ARMATURE)},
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
    r = run(scenario=sc, controller="PPPD", duration=1.0)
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


@pytest.fixture
def faulty(sim: Sim, request: pytest.FixtureRequest) -> Iterator[subprocess.Popen[bytes]]:
    """franky-sim with the fault ``request.param`` (benches/franky_sim_faults.py) in the module's
    franky-sim's place (one robot server per port), which is started again after it."""
    sim.stop()
    try:
        with franka_sim.franky_sim(fault=request.param) as proc:
            yield proc
    finally:
        sim.start()


# franky-sim reports a success rate of 1.0 whatever happens; this one falls from 2.0 s of robot
# time on by 0.001 per ms, as a robot's does whose commands stop arriving.
@pytest.mark.parametrize("faulty", ["success-rate-drop=2.0"], indirect=True)
def test_a_falling_command_success_rate_stops_the_run_below_the_threshold(faulty):
    r = run(scenario="fr3-track", controller="PPPD", duration=6.0)
    rep = r.report
    stop = rep["franka"]["stop"]
    assert rep["exit_reason"] == "link_stop", rep["franka"]
    assert stop["rule"] == "command_success_rate"
    assert stop["joint"] is None
    assert stop["limit"] == rep["franka"]["limits"]["min_success_rate"] == pytest.approx(0.9)
    rate = r.column("success_rate")
    # libfranka's rate is a 32-bit float: 90 of 100 arrives as 0.89999998, which runs on. The
    # run went on through every state at or above the threshold and stopped at the first below
    # it (the rate falls 0.001 per ms; a lost state skips one).
    floor = float(np.float32(0.9))
    assert np.all(rate >= floor), rate[-5:]
    assert stop["value"] < floor <= rate[-1]
    assert rate[-1] - stop["value"] < 0.001 * (1 + rep["states_lost"]) + 1e-6
    assert 0 < np.count_nonzero(rate < 1.0) <= 100
    # From 2.1 s of franky-sim's own clock, which started before this run did.
    assert 1_000 <= rep["steps"] < 2_200
    assert rep["franka"]["motion_finished"]
    assert rep["franka"]["last_command"] == [0.0] * 7


# --- the way out ----------------------------------------------------------------------------------


CLI = (sys.executable, "-m", "tlsmc.cli", "bridge")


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
    p = cli("--scenario", "fr3-track", "--controller", "PPPD", "--duration", "30", "--log", str(log))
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


# A robot whose safety functions are active rejects the Move command that starts torque control
# (franky-sim never does; benches/franky_sim_faults.py makes it answer as an FR3 then does).
@pytest.mark.parametrize("faulty", ["refuse-torque"], indirect=True)
def test_a_robot_that_refuses_torque_control_is_one_line_and_no_torque(faulty, tmp_path):
    log = tmp_path / "samples.csv"
    p = subprocess.run(
        [*CLI, "--franka", HOST, "--rt", "ignore", "--scenario", "fr3-track", "--log", str(log)],
        capture_output=True,
        text=True,
        timeout=60,
        preexec_fn=sigint_default,
    )
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    # The banner (what runs where), then the one line of the error.
    assert len(lines) == 2, p.stderr
    assert lines[0] == f"tlsmc bridge: proposed on the Franka at {HOST} (libfranka ignore)"
    refused = f"tlsmc bridge: error: --franka {HOST}: the robot refuses torque control (CommandException"
    assert lines[1].startswith(refused), lines[1]
    assert "safety function" in lines[1]
    assert p.stdout == ""
    assert not log.exists()  # no tick ran
    # The robot never left Idle: no torque was commanded.
    import pylibfranka as plf

    state = plf.Robot(HOST, plf.RealtimeConfig.kIgnore).read_once()
    assert str(state.robot_mode) == "RobotMode.Idle"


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
