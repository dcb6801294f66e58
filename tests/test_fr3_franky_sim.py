"""franky-sim as a real process on 127.0.0.1 and pylibfranka's torque interface against it: the
groundwork for the Franka link (issue 17; benches/franka_sim.py, docs/franka.md). Skips, saying
why, only where pylibfranka or franky-sim is not installed."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

import tlsmc

_spec = importlib.util.spec_from_file_location("franka_sim", Path(__file__).parents[1] / "benches" / "franka_sim.py")
assert _spec is not None
assert _spec.loader is not None
franka_sim = importlib.util.module_from_spec(_spec)
sys.modules["franka_sim"] = franka_sim  # its dataclasses look their module up there
_spec.loader.exec_module(franka_sim)

_why = franka_sim.missing()
pytestmark = pytest.mark.skipif(_why is not None, reason=_why or "")


@pytest.fixture
def robot():
    """franky-sim started for the test, and a pylibfranka ``Robot`` connected to it."""
    import pylibfranka as plf

    with franka_sim.franky_sim():
        yield plf.Robot(franka_sim.HOST, plf.RealtimeConfig.kIgnore)


def test_a_pylibfranka_torque_loop_runs_against_franky_sim(robot):
    state = robot.read_once()
    assert str(state.robot_mode) == "RobotMode.Idle"
    # fr3-track starts where franky-sim's robot starts.
    np.testing.assert_allclose(state.q, tlsmc.builtin("fr3-track").raw.theta0, atol=1e-4)
    # The measured joint torques at rest hold the arm against gravity: our URDF's gravity torque
    # there (measured 0.37 % of the largest apart: franky-sim's MuJoCo model has menagerie's
    # hand, 0.76 kg against the URDF's 0.71 kg).
    arm = tlsmc.Arm.from_urdf(tlsmc.scenarios.MODELS / "fr3/fr3.urdf", tip="fr3_hand")
    g = arm.gravity_torque(np.asarray(state.q))
    assert np.max(np.abs(np.asarray(state.tau_J) - g)) < 0.02 * np.max(np.abs(g))
    ticks = franka_sim.torque_loop(robot, 1.0, kp=30.0, kd=3.0)
    # The robot is the clock: one state per 1 ms of its time, however slow the simulation.
    assert len(ticks.robot_dt) >= 1000
    assert np.median(ticks.robot_dt) == pytest.approx(1e-3)
    assert min(ticks.success_rate) > 0.9
    # The PD about the start pose holds it (the robot adds gravity itself).
    assert np.max(np.abs(np.asarray(ticks.q) - np.asarray(ticks.q[0]))) < 0.01
    # Finished with motion_finished: a new torque loop starts on the same connection.
    again = franka_sim.torque_loop(robot, 0.05, kp=30.0, kd=3.0)
    assert len(again.robot_dt) >= 50
