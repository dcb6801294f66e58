"""`tlsmc bridge --ros2`'s bad input: one line naming the flag, exit 2, before any DDS traffic (no
network is touched: every refusal comes before the participant is made)."""

from __future__ import annotations

import subprocess
import sys

import pytest

pytest.importorskip("cyclonedds")


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--ros2-stale-ms", "0"], "--ros2-stale-ms = 0.0: must be > 0"),
        (
            ["--ros2-joints", "a,b", "--scenario", "panda-track"],
            "--ros2-joints = 'a,b': must name each of the 7 joints",
        ),
        (["--ros2-joints", "j,j"], "--ros2-joints = 'j,j'"),
        (["--ros2-states", "joint_states"], "--ros2-states = 'joint_states': a ROS 2 topic must be absolute"),
        (["--ros2-commands", "/a//b"], "--ros2-commands = '/a//b'"),
    ],
)
def test_bad_ros2_flags_are_one_line(args, message):
    p = subprocess.run(
        [sys.executable, "-m", "tlsmc.cli", "bridge", "--ros2", "--duration", "0.1", *args],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1, lines
    assert message in lines[0]
