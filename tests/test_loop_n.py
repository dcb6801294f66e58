"""The real-time loop over N joints from a scenario, from Python (`_tlsmc.LoopState(scenario=...)`):
a link of the test's own hands it each state of a simulation of the same scenario with the link's
timing modelled (`[actuator] delay = 1`), and its commands are the simulation's; what it cannot
run is refused naming the key, by the binding and by `tlsmc bridge` on both engines before any
frame is sent; and its log, CSV and MCAP have each joint's columns."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import tlsmc
from tlsmc import _tlsmc
from tlsmc.rt.bridge import BridgeConfig, BridgeResult

TLSMC = [sys.executable, "-m", "tlsmc.cli"]
LO = "127.0.0.1"
STEPS = 1000


@pytest.mark.parametrize("name", ["sim1", "panda-track", "fr3-track"])
@pytest.mark.parametrize("controller", _tlsmc.CONTROLLERS)
def test_the_loop_steps_a_scenario_as_its_simulation_with_the_links_timing(name: str, controller: str) -> None:
    sc = tlsmc.builtin(name)
    # The command of sample k acts over [t(k+1), t(k+2)): the simulation with a torque delay of one.
    delayed = sc.raw.variant({"actuator.delay": 1, "loop.duration": (STEPS + 1) * sc.ts})
    rec = delayed.run(controller)
    theta, theta_dot, tau = (np.asarray(rec.signal(s)) for s in ("theta", "theta_dot", "tau"))
    st = _tlsmc.LoopState(scenario=sc, controller=controller, duration=2.0, link="replay")
    assert st.joints == sc.joints
    commands = []
    for k in range(STEPS):
        # An ideal sensor reads positions and velocities; this link hands both, as the robot's.
        assert st.on_sample(k, k * 1_000_000, list(theta[k]), list(theta_dot[k]), list(tau[k]))
        commands.append(st.torque())
        st.on_torque_sent(True)
    worst = float(np.abs(np.asarray(commands) - tau[1 : STEPS + 1]).max())
    assert worst <= 1e-9, f"{name} {controller}: the loop's commands differ from the simulation's by {worst}"
    assert np.abs(commands).max() > 1e-3
    rep = st.report("replay")
    assert (rep["joints"], rep["scenario"], rep["steps"], rep["commands_sent"]) == (sc.joints, name, STEPS, STEPS)
    assert len(rep["last_tau"]) == sc.joints if sc.joints > 1 else isinstance(rep["last_tau"], float)
    if sc.raw.start is not None:
        # Planned again from the first measured position (here the file's own: the same move).
        assert rep["start_move"]["from"] == "measured"
        assert rep["start_move"]["duration_s"] == pytest.approx(sc.raw.start["duration"], abs=1e-12)
    log = st.log()
    assert log.shape == (STEPS, 6 + 11 * sc.joints)
    cols = st.columns
    for j in range(sc.joints):
        c = cols.index(f"tau_cmd_{j + 1}")
        np.testing.assert_array_equal(log[:, c], np.asarray(commands)[:, j])


def bad_files(tmp: Path) -> dict[str, Path]:
    """Scenario files the loop cannot run, each with the key its error must name."""
    iiwa = Path(tlsmc.__file__).parent / "models" / "iiwa" / "iiwa.urdf"
    base = f"""[plant]
model = "urdf"
path = "{iiwa}"
[loop]
ts = 0.001
substeps = 5
duration = 10.0
[initial]
theta = [0.0, 1.0, 0.0, -1.5, 0.0, 1.0, 0.0]
[reference]
amplitude = 0.1
omega = 1.0
offset = [OFFSET, 1.0, 0.0, -1.5, 0.0, 1.0, 0.0]
"""
    files = {
        "sensor.delay": base.replace("OFFSET", "0.0") + '[sensor]\nmodel = "ideal"\ndelay = 2\n',
        "actuator.delay": base.replace("OFFSET", "0.0") + "[actuator]\ndelay = 1\n",
        "sensor.noise_theta": base.replace("OFFSET", "0.0") + '[sensor]\nmodel = "ideal"\nnoise_theta = 1e-4\n',
        "reference": base.replace("OFFSET", "2.9"),
    }
    out = {}
    for key, text in files.items():
        p = tmp / f"{key}.toml"
        p.write_text(f'name = "bad-{key}"\n' + text, encoding="utf-8")
        out[key] = p
    return out


def test_a_scenario_the_loop_cannot_honour_is_a_parameter_error_naming_the_key(tmp_path: Path) -> None:
    for key, path in bad_files(tmp_path).items():
        with pytest.raises(_tlsmc.ParameterError, match=rf"^{key}\b") as e:
            BridgeConfig(scenario=path)
        assert "\n" not in str(e.value)
    # A --param on the scenario's controller, per joint.
    with pytest.raises(_tlsmc.ParameterError, match="k0_bar=1,2,3"):
        BridgeConfig(scenario="sim1", params=("k0_bar=1,2,3",))
    assert BridgeConfig(scenario="sim1", params=("k0_bar=1,2",)).loop_state().joints == 2
    with pytest.raises(_tlsmc.ParameterError, match="theta 3 values: must have one value per joint"):
        _tlsmc.LoopState(scenario=tlsmc.builtin("sim1")).on_sample(0, 0, [0.0, 0.0, 0.0])


@pytest.mark.parametrize("engine", ["python", "rust"])
def test_the_bridge_refuses_it_before_any_frame_is_sent(engine: str, tmp_path: Path) -> None:
    files = bad_files(tmp_path)
    # Eight joints: the scenario reader refuses the model.
    links = "".join(
        f'<link name="l{i}"><inertial><mass value="1"/><origin xyz="0 0 0.1"/>'
        '<inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>'
        for i in range(9)
    )
    joints = "".join(
        f'<joint name="j{i}" type="revolute"><parent link="l{i}"/><child link="l{i + 1}"/><origin xyz="0 0 0.2"/>'
        '<axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="50" velocity="2"/></joint>'
        for i in range(8)
    )
    (tmp_path / "eight.urdf").write_text(f'<robot name="eight">{links}{joints}</robot>', encoding="utf-8")
    eight = tmp_path / "eight.toml"
    eight.write_text(
        f'name = "eight"\n[plant]\nmodel = "urdf"\npath = "{tmp_path / "eight.urdf"}"\n'
        "[loop]\nduration = 10.0\n[initial]\ntheta = 0.1\n[reference]\namplitude = 0.1\nomega = 1.0\n",
        encoding="utf-8",
    )
    files["8 moving joints"] = eight
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as target:
        target.bind((LO, 0))
        port = target.getsockname()[1]
        for key, path in files.items():
            r = subprocess.run(
                [*TLSMC, "bridge", "--udp", f"{LO}:{port}", "--scenario", str(path), "--engine", engine, "--rt", "off"],
                capture_output=True,
                text=True,
                timeout=60,
                stdin=subprocess.DEVNULL,
            )
            assert r.returncode == 2, (key, r.stderr)
            lines = r.stderr.strip().splitlines()
            assert len(lines) == 1, (key, r.stderr)
            assert key in lines[0], (key, r.stderr)
            assert "Traceback" not in r.stderr
            assert r.stdout == ""
        target.setblocking(False)
        with pytest.raises(BlockingIOError):
            target.recv(4096)


def test_the_log_csv_and_mcap_have_each_joints_columns(tmp_path: Path) -> None:
    mcap = pytest.importorskip("mcap.reader")
    sc = tlsmc.builtin("sim1")
    st = _tlsmc.LoopState(scenario=sc, controller="RLTDE", duration=0.05)
    for k in range(st.steps_expected):
        st.on_sample(k, k * 1_000_000, [0.1 + 1e-4 * k, 0.4], [0.0, 0.0], st.torque())
        st.on_torque_sent(True)
    assert st.complete
    assert not st.on_sample(50, 0, [0.0, 0.0])
    result = BridgeResult(st.report("test"), st.log())
    assert result.columns == tuple(_tlsmc.log_columns(2)) == tuple(st.columns)
    assert result.columns[:5] == ("t", "state_seq", "cycle", "theta_1", "theta_2")
    assert _tlsmc.log_columns(1) == list(_tlsmc.LOG_COLUMNS)
    result.save_csv(tmp_path / "s.csv")
    lines = (tmp_path / "s.csv").read_text(encoding="utf-8").splitlines()
    assert lines[0].split(",") == list(result.columns)
    assert len(lines) == 51
    np.testing.assert_array_equal(result.column("theta_2"), np.full(50, 0.4))
    result.save_mcap(tmp_path / "s.mcap")
    with (tmp_path / "s.mcap").open("rb") as f:
        reader = mcap.make_reader(f)
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        assert meta["tlsmc"]["joints"] == "2"
        assert meta["tlsmc"]["columns"] == ",".join(result.columns)
        msgs = [(c.topic, json.loads(m.data)) for _, c, m in reader.iter_messages()]
    state = [d for t, d in msgs if t == "/state"]
    gains = [d for t, d in msgs if t == "/gains"]
    assert len(state) == 50
    assert set(state[0]) == {"t", "theta_1", "theta_2", "theta_dot_1", "theta_dot_2"}
    assert set(gains[0]) == {"t", "Kc2_1", "Kc2_2"}
    np.testing.assert_array_equal([d["theta_2"] for d in state], result.column("theta_2"))
