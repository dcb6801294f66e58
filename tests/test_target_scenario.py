"""The resolved-scenario file: what the Python reader resolved, written as JSON (`tlsmc
export-json`, `RawScenario.to_json`) and read back by tlsmc-rt's reader (`RawScenario.from_json`
is that reader) to a scenario equal to the one Python holds, for each plant kind and the arms."""

from __future__ import annotations

import itertools
import json
import socket
import subprocess
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import tlsmc
from target_peer import LO, TLSMC, drive, free_port
from tlsmc import _tlsmc
from tlsmc.resolved import export_json, resolve


@pytest.mark.parametrize(
    "name", ["sim1", "sim2", "experiment", "long-run", "panda-track", "panda-payload", "fr3-track", "ur5-track"]
)
def test_a_resolved_scenario_reads_back_equal(name: str) -> None:
    sc, source = resolve(name)
    text = export_json(sc, source)
    back, meta = _tlsmc.RawScenario.from_json(text)
    assert back == sc.raw
    assert meta["controllers"] == list(sc.controllers)
    assert meta["source"] == source
    doc = json.loads(text)
    assert doc["format"] == "tlsmc-resolved-scenario"
    assert len(doc["loop"]["tau_max"]) == sc.joints
    if name.startswith(("panda", "fr3", "ur5")):
        assert meta["plant_model"] == "urdf"
        assert meta["joint_names"] == list(sc.raw.plant.joint_names)
    # Written again from what was read: the same text, nothing lost on the way.
    again = back.to_json(plant_model=meta["plant_model"], controllers=meta["controllers"], source=meta["source"])
    assert again == text


def test_a_changed_scenario_is_not_equal() -> None:
    sc = tlsmc.builtin("panda-track")
    other = sc.raw.variant({"plant.scale.friction": 1.5})
    assert other != sc.raw
    back, _ = _tlsmc.RawScenario.from_json(export_json(sc))
    assert back != other


def test_a_toml_file_round_trips_through_the_cli(tmp_path: Path) -> None:
    f = tmp_path / "mine.toml"
    tlsmc.builtin("sim2").save_toml(f)
    out = tmp_path / "mine.json"
    r = subprocess.run([*TLSMC, "export-json", str(f), "--out", str(out)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    back, meta = _tlsmc.RawScenario.from_json(out.read_text(encoding="utf-8"))
    assert back == tlsmc.load(f).raw
    assert meta["source"] == str(f.resolve())


def test_bad_json_is_one_line_naming_the_key() -> None:
    doc = json.loads(export_json(tlsmc.builtin("panda-track")))
    doc["plant"]["links"][3]["mass"] = -2.0
    with pytest.raises(_tlsmc.ParameterError) as e:
        _tlsmc.RawScenario.from_json(json.dumps(doc), "bad.json")
    msg = str(e.value)
    assert "\n" not in msg
    assert msg.startswith("bad.json: `plant`"), msg
    assert "body.mass" in msg, msg


# --- the target of a scenario, as a real process on 127.0.0.1 --------------------------------------


def check_states(sc: tlsmc.Scenario, states: list[Any], seconds: float) -> int:
    """States of the scenario's joints every period, none lost; and wherever a period's torque was
    one command's throughout (the same applied torque reported at its start and end, from the
    same run), the target's state at its end is a simulation's of that period: the bindings' RK4
    of the same plant from the state at its start. Returns how many periods were checked."""
    raw = sc.raw
    n = raw.joints
    assert all(f.kind == "state" and f.joints == n for f in states)
    seqs = [f.seq for f in states]
    assert seqs == list(range(seqs[0], seqs[0] + len(seqs))), "a state was lost or reordered"
    # Every period: the target's own send times, 1 ms apart on average.
    stamps = [f.timestamp_us for f in states]
    mean_us = (stamps[-1] - stamps[0]) / (len(stamps) - 1)
    assert abs(mean_us - raw.ts * 1e6) < 0.02 * raw.ts * 1e6, mean_us
    assert len(states) > 0.8 * seconds / raw.ts
    h = raw.ts / raw.substeps
    checked = 0
    worst = 0.0
    for a, b in itertools.pairwise(states):
        if not (a.applied and b.applied and a.tau == b.tau):
            continue
        theta, theta_dot = raw.plant.step(a.theta, a.theta_dot, a.tau, 0.0, h, raw.substeps, raw.disturbance)
        worst = max(worst, float(np.max(np.abs(theta - b.theta))), float(np.max(np.abs(theta_dot - b.theta_dot))))
        checked += 1
    # The same arithmetic on the same numbers (ideal sensors: the states are the plant's).
    assert worst <= 1e-12, worst
    return checked


@pytest.mark.parametrize("name", ["panda-track", "sim1"])
def test_a_scenario_target_integrates_its_plant_in_real_time(name: str) -> None:
    sc = tlsmc.builtin(name)
    raw = sc.raw
    n = raw.joints
    theta0 = np.asarray(raw.theta0)
    if name == "panda-track":
        # Gravity at home held, and a PD of 10 rad/s on each joint's own inertia there.
        hold = np.asarray(raw.plant.gravity_torque(theta0))
        m_ii = np.diag(raw.plant.mass_matrix(theta0))
        kp, kd = m_ii * 100.0, m_ii * 20.0
    else:
        hold, kp, kd = np.zeros(n), np.array([100.0, 30.0]), np.array([20.0, 6.0])
    held: list[list[float]] = [list(hold)]

    def torque(k: int, f: Any) -> list[float]:
        # A PD towards steps of 0.1 rad on one joint after another, its torque held for 10 periods
        # (100 Hz): most periods have one torque throughout, and the arm moves.
        if k % 10 == 1:
            ref = theta0.copy()
            ref[(k // 300) % n] += 0.1
            tau = hold + kp * (ref - np.asarray(f.theta)) - kd * np.asarray(f.theta_dot)
            held[0] = [float(x) for x in tau]
        return held[0]

    seconds = 3.0
    states, rep, err = drive(name, seconds, torque)
    assert check_states(sc, states, seconds) > 0.5 * len(states), err
    theta = np.array([f.theta for f in states])
    moved = np.abs(theta - theta0).max(axis=0)
    assert np.all(moved > 0.01), moved  # every joint moved, none ran away
    assert np.all(moved < 1.0), moved
    assert rep["scenario"] == name
    assert rep["joints"] == n
    assert len(rep["final"]["theta"]) == n
    assert rep["runs"] == 1
    assert rep["dropped"]["joints_mismatch"] == 0
    # Before the first command the target holds the file's initial state (brakes on).
    first = states[0]
    assert first.applied == 0
    np.testing.assert_array_equal(first.theta, sc.raw.theta0)
    assert max(abs(x) for x in first.theta_dot) == 0.0


def _eight_joint_scenario(folder: Path) -> Path:
    inertia = '<inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/>'
    link = '<link name="l{k}"><inertial><mass value="1"/>' + inertia + "</inertial></link>"
    joint = (
        '<joint name="j{k}" type="revolute"><parent link="l{k}"/><child link="l{n}"/><origin xyz="0 0 0.1"/>'
        '<axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="10" velocity="1"/></joint>'
    )
    urdf = folder / "eight.urdf"
    body = "".join(link.format(k=k) for k in range(9)) + "".join(joint.format(k=k, n=k + 1) for k in range(8))
    urdf.write_text(f'<robot name="e">{body}</robot>', encoding="utf-8")
    toml = folder / "eight.toml"
    toml.write_text(
        f'[plant]\nmodel = "urdf"\npath = "{urdf}"\n[loop]\nduration = 1.0\n[reference]\namplitude = 0.1\n',
        encoding="utf-8",
    )
    return toml


def test_what_a_target_cannot_run_is_one_line_and_nothing_is_sent(tmp_path: Path) -> None:
    doc = json.loads(export_json(tlsmc.builtin("panda-track")))
    doc["plant"]["model"] = "mujoco"
    mujoco = tmp_path / "mj.json"
    mujoco.write_text(json.dumps(doc), encoding="utf-8")
    cases = [
        (str(mujoco), 'plant.model "mujoco"'),
        (str(_eight_joint_scenario(tmp_path)), "8 moving joints"),
        (str(tmp_path / "missing.toml"), "cannot read"),
        (str(tmp_path / "missing.json"), "cannot read"),
    ]
    for spec, words in cases:
        tp, lp = free_port(), free_port()
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as peer:
            peer.bind((LO, lp))
            r = subprocess.run(
                [*TLSMC, "target", "--scenario", spec, "--udp", f"{LO}:{tp}", "--peer", f"{LO}:{lp}", "--rt", "off"],
                capture_output=True,
                text=True,
                timeout=60,
            )
            assert r.returncode == 2, (spec, r.stderr)
            assert r.stdout == ""
            lines = r.stderr.strip().splitlines()
            assert len(lines) == 1, r.stderr
            assert lines[0].startswith("tlsmc target: error: --scenario"), lines[0]
            assert words in lines[0], lines[0]
            peer.setblocking(False)
            with pytest.raises(BlockingIOError):
                peer.recv(4096)
