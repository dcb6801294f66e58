"""The ROS 2 link (tlsmc.rt.ros2.run_link) against a ros2_control-like robot on Eclipse Cyclone DDS in
another process (tests/ros2_peer.py: the Panda integrated by the core's Arm.step at 1 kHz). DDS
discovery multicasts, so every run is inside a fresh network namespace the test makes (`unshare -n`,
only loopback up, multicast routed to it); where one cannot be made the tests skip saying why."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import tlsmc

pytest.importorskip("cyclonedds")
PEER = Path(__file__).with_name("ros2_peer.py")


def _namespace_reason() -> str | None:
    if shutil.which("unshare") is None or shutil.which("ip") is None:
        return "needs unshare(1) and ip(8) to make a network namespace"
    probe = subprocess.run(
        ["unshare", "-n", "ip", "link", "set", "lo", "up"], capture_output=True, text=True, check=False
    )
    if probe.returncode != 0:
        return f"cannot make a network namespace here (unshare -n: {probe.stderr.strip() or probe.returncode})"
    return None


REASON = _namespace_reason()
pytestmark = pytest.mark.skipif(REASON is not None, reason=REASON or "")


def run(tmp_path: Path, kill: str | None = None) -> tuple[int, Path]:
    out = tmp_path / "out.json"
    args = ["unshare", "-n", sys.executable, str(PEER), "netns", str(out), *([kill] if kill else [])]
    p = subprocess.run(args, capture_output=True, text=True, timeout=120, check=False)
    if kill != "link":
        assert p.returncode == 0, p.stderr
    return p.returncode, out


def test_the_link_runs_the_robot_and_zeroes_it_at_the_end(tmp_path):
    _, out = run(tmp_path)
    d = json.loads(out.read_text())
    rep, robot = d["report"], d["robot"]
    assert rep["exit_reason"] == "duration"
    assert rep["steps"] == 1000
    assert rep["commands_sent"] == 1000
    assert rep["zero_commands_sent"] == 1
    # The robot took (nearly) every command (reliable, keep last 10) and was left at zero effort;
    # it ended by itself when the commands stopped.
    assert robot["commands_received"] >= 900
    assert robot["last_command"] == [0.0] * 7
    assert robot["reason"] == "commands_stale"
    # Tracking over the run (0-1 s): the offline simulation of the same scenario and controller has
    # a worst per-joint MA of 1.59 deg (joint 6); through DDS with the lockstep robot, 2.51 deg
    # (joint 7; the same in 3 runs, 2026-12-18): the robot holds zero effort until the link's first
    # command and the start move is planned from what it then measures. Bound: 5 deg, about 3x the
    # simulation's worst; a diverging joint (125-243 deg, seen with a free-running robot whose
    # states the link sampled by arrival) fails it.
    sim = tlsmc.builtin("panda-track").run("PPPD").metrics((0.0, 1.0))
    ma = np.array(rep["tracking"]["per_joint"]["ma_deg"])
    assert ma.shape == (7,)
    assert np.all(ma <= 5.0), (ma, sim.ma_deg)
    assert np.all(sim.ma_deg <= 5.0)


def test_a_killed_robot_ends_the_run_as_stale_with_zero_efforts(tmp_path):
    _, out = run(tmp_path, "robot")
    rep = json.loads(out.read_text())["report"]
    assert rep["exit_reason"] == "link_stop"
    assert rep["link_stop"]["rule"] == "stale"
    assert 500 <= rep["steps"] < 30_000
    assert rep["zero_commands_attempted"] == 1
    assert rep["zero_commands_sent"] == 1


def test_a_killed_link_stops_the_robot_with_a_reason(tmp_path):
    code, out = run(tmp_path, "link")
    assert code == -9
    robot_out = Path(str(out) + ".robot.json")
    end = time.monotonic() + 20
    while not robot_out.exists() and time.monotonic() < end:
        time.sleep(0.1)
    time.sleep(0.2)
    robot = json.loads(robot_out.read_text())
    assert robot["reason"] == "commands_stale"
    assert 400 <= robot["commands_received"] < 500  # killed at its 500th state, before that command


def test_tlsmc_bridge_ros2_runs_the_robot_and_writes_its_bag(tmp_path):
    pytest.importorskip("rosbags.rosbag2")
    pytest.importorskip("mcap_ros2.reader")
    from test_rosbag import check_loop_bag

    out = tmp_path / "cli.json"
    p = subprocess.run(
        ["unshare", "-n", sys.executable, str(PEER), "cli", str(out)],
        capture_output=True,
        text=True,
        timeout=150,
        check=False,
    )
    assert p.returncode == 0, p.stderr
    d = json.loads(out.read_text())
    assert d["code"] == 0, d["stderr"]
    rep = json.loads(d["stdout"])
    assert rep["exit_reason"] == "duration"
    assert rep["steps"] == 1000
    assert rep["joints"] == 7
    assert d["robot"]["last_command"] == [0.0] * 7
    assert max(rep["tracking"]["per_joint"]["ma_deg"]) <= 5.0  # the bound of the test above
    run = Path(str(out) + ".run")
    log = np.genfromtxt(run / "samples.csv", delimiter=",", skip_header=1, missing_values="", filling_values=np.nan)
    assert log.shape[0] == 1000
    check_loop_bag(run / "bag", log, rep)
