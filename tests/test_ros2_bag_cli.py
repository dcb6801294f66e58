"""`tlsmc bridge --bag DIR` (both engines): a real 1 kHz run against `tlsmc target`, its log written as
a rosbag2 folder beside samples.csv, every row read back by rosbags and by mcap-ros2-support; a bad
--bag refused in one line before any work."""

from __future__ import annotations

import json
import signal
import subprocess

import numpy as np
import pytest
from test_bridge import CLEAN_RUN_SLACK, LO, TLSMC, Proc, free_port
from test_rosbag import check_loop_bag

pytest.importorskip("rosbags.rosbag2")
pytest.importorskip("mcap_ros2.reader")


@pytest.mark.parametrize(("engine", "scenario"), [("python", None), ("rust", "sim1")])
def test_bridge_bag_holds_every_logged_row(engine, scenario, tmp_path):
    tp, bp = free_port(), free_port()
    with_scenario = ["--scenario", scenario] if scenario else []
    target = Proc("target", "--udp", f"{LO}:{tp}", "--peer", f"{LO}:{bp}", "--duration", "30", *with_scenario)
    try:
        target.wait_line("ready")
        out = tmp_path / "run"
        bridge = subprocess.run(
            [
                *TLSMC,
                "bridge",
                "--udp",
                f"{LO}:{tp}",
                "--bind",
                f"{LO}:{bp}",
                "--engine",
                engine,
                "--duration",
                "1",
                "--out",
                str(out),
                "--bag",
                str(out / "bag"),
                *with_scenario,
                *CLEAN_RUN_SLACK,
            ],
            capture_output=True,
            text=True,
            timeout=60,
            check=False,
        )
    finally:
        if target.p.poll() is None:
            target.finish(signal.SIGTERM)
        for f in (target.p.stdout, target.p.stderr):
            if f is not None:
                f.close()
    assert bridge.returncode == 0, bridge.stderr
    report = json.loads(bridge.stdout)
    log = np.genfromtxt(out / "samples.csv", delimiter=",", skip_header=1, missing_values="", filling_values=np.nan)
    assert log.shape[0] == report["steps"] > 900
    check_loop_bag(out / "bag", log, report)


def test_a_bad_bag_is_refused_before_the_run(tmp_path):
    full = tmp_path / "full"
    full.mkdir()
    (full / "x").write_text("")
    # No target listens: a refused --bag must end the run before any link is opened.
    p = subprocess.run(
        [*TLSMC, "bridge", "--udp", f"{LO}:{free_port()}", "--duration", "1", "--bag", str(full)],
        capture_output=True,
        text=True,
        timeout=30,
        check=False,
    )
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1, lines
    assert "--bag" in lines[0]
    assert "not empty" in lines[0]
