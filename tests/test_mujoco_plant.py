"""tlsmc.MujocoPlant and the Python sample loop (python/tlsmc/mujoco_plant.py): the loop against
the Rust run, MuJoCo against our own dynamics, MJCF scenarios, errors."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import tlsmc
from tlsmc import DivergedError, InputError, ParameterError, ScenarioError, _tlsmc
from tlsmc.mujoco_plant import simulate_python
from tlsmc.scenarios import MODELS

mujoco = pytest.importorskip("mujoco")
MujocoPlant = tlsmc.MujocoPlant

MJCF = {"panda": MODELS / "panda/panda.xml", "iiwa": MODELS / "iiwa/iiwa.xml", "ur5e": MODELS / "ur5/ur5e.xml"}


def test_import_tlsmc_does_not_import_mujoco():
    code = "import sys, tlsmc; tlsmc.builtin('sim1'); assert 'mujoco' not in sys.modules, 'mujoco imported'"
    subprocess.run([sys.executable, "-c", code], check=True)


@pytest.mark.parametrize(("name", "kind"), [("sim1", "Proposed"), ("sim2", "RLTDE"), ("experiment", "MLTDE")])
def test_the_python_loop_is_the_rust_run_sample_for_sample(name, kind):
    # With a built-in plant in the loop, simulate_python must give exactly the core's record: the same
    # protocol (measure, reference, step, saturate, record, advance) in the same order.
    sc = tlsmc.builtin(name)
    rust = sc.raw.run(kind)
    py = simulate_python(sc.raw, sc.raw.plant, kind)
    assert py.signal_names == rust.signal_names
    for s in rust.signal_names:
        np.testing.assert_array_equal(py.signal(s), rust.signal(s), err_msg=s)
    np.testing.assert_array_equal(py.metrics()["ma_deg"], rust.metrics()["ma_deg"])


def test_the_python_loop_refuses_a_record_that_would_not_fit_in_memory():
    # The Python loop preallocates its record as the core's does: the same cap, before any work.
    raw = _tlsmc.RawScenario("x", tlsmc.TwoLink(), tlsmc.Sinusoid(0.1, 1.0), theta0=0.0, duration=9e4, tau_max=1.0)
    with pytest.raises(tlsmc.ParameterError, match=r"`duration` = 90000: the run's record would take more than 4 GB"):
        simulate_python(raw, raw.plant, "PPPD")


def test_the_python_loop_matches_the_rust_run_on_a_7_dof_arm_with_payload():
    sc = tlsmc.builtin("panda-payload")
    rust = sc.raw.run("Proposed")
    py = simulate_python(sc.raw, sc.raw.plant, "Proposed")
    for s in ("theta", "theta_dot", "tau", "s", "K0"):
        np.testing.assert_array_equal(py.signal(s), rust.signal(s), err_msg=s)


@pytest.mark.parametrize("name", list(MJCF))
def test_shipped_mjcf_models_compile_without_meshes(name):
    p = MujocoPlant(MJCF[name])
    assert p.joints == (6 if name == "ur5e" else 7)
    assert p.model.nmesh == 0
    assert np.all(p.model.body_mass[1:].sum() > 10.0)
    assert np.all(np.isfinite(p.tau_max))


def worst_acceleration_vs_mujoco(p: MujocoPlant, arm: tlsmc.Arm, *, seed: int) -> float:
    """The largest relative difference of the Arm's and MuJoCo's accelerations over 1000 random
    states 0.05 rad inside the joint limits, torques inside the effort limits."""
    rng = np.random.default_rng(seed)
    lo, hi = p.model.jnt_range[:, 0] + 0.05, p.model.jnt_range[:, 1] - 0.05
    worst = 0.0
    for _ in range(1000):
        q = rng.uniform(lo, hi)
        v = rng.uniform(-2.0, 2.0, p.joints)
        tau = rng.uniform(-1.0, 1.0, p.joints) * p.tau_max
        mj = p.acceleration(q, v, tau)
        worst = max(worst, float(np.max(np.abs(arm.acceleration(q, v, tau) - mj)) / np.max(np.abs(mj))))
    return worst


@pytest.mark.parametrize("name", ["panda", "iiwa"])
def test_the_rigid_bodies_of_an_mjcf_are_the_arm_mujoco_simulates(name):
    # robosuite's Panda and iiwa have no armature and no friction loss: MuJoCo's forward
    # dynamics (its joint damping included) and the Arm read from the same compiled model
    # agree to round-off. States stay inside the joint limits (MuJoCo's limit constraints are
    # not part of an Arm) and torques inside the limits (the Arm saturates, MuJoCo's
    # qfrc_applied does not).
    p = MujocoPlant(MJCF[name])
    np.testing.assert_array_equal(p.model.dof_armature, 0.0)
    arm = p.arm()
    assert arm.joint_names == list(p.joint_names)
    np.testing.assert_array_equal(arm.tau_max, p.tau_max)
    assert worst_acceleration_vs_mujoco(p, arm, seed=3) < 1e-9


def test_an_mjcf_armature_with_its_default_classes_is_the_arm_s_rotor_inertia(tmp_path):
    # fr3.xml's way of giving rotor inertia (franky-sim's plant): a <default class> for every
    # joint, some joints their own. On robosuite's Panda: MuJoCo resolves the classes, the Arm
    # reads what it compiled, and the two forward dynamics agree to round-off again.
    text = MJCF["panda"].read_text()
    text = text.replace(
        '<compiler angle="radian" />',
        '<compiler angle="radian" />\n  <default><default class="arm"><joint armature="0.195" /></default></default>',
    )
    text = text.replace('<body name="link0" pos="0 0 0">', '<body name="link0" pos="0 0 0" childclass="arm">')
    text = text.replace('name="joint7" pos="0 0 0"', 'name="joint7" armature="0.074" pos="0 0 0"')
    path = tmp_path / "panda-rotors.xml"
    path.write_text(text)
    p = MujocoPlant(path)
    want = [0.195] * 6 + [0.074]
    np.testing.assert_array_equal(p.model.dof_armature, want)
    arm = p.arm()
    np.testing.assert_array_equal(arm.armature, want)
    assert worst_acceleration_vs_mujoco(p, arm, seed=4) < 1e-9
    # Without the rotors the Arm is another plant.
    plain = MujocoPlant(MJCF["panda"]).arm()
    q, v, tau = np.full(7, 0.2), np.zeros(7), np.full(7, 5.0)
    assert np.max(np.abs(plain.acceleration(q, v, tau) - arm.acceleration(q, v, tau))) > 1.0


def test_ur5e_friction_loss_is_where_mujoco_and_the_arm_differ():
    # robosuite's UR5e has frictionloss = 0.01 N·m: MuJoCo solves it as a constraint, the Arm
    # smooths it as Fc·tanh(θ̇/ω_c). Away from zero velocity the two are the same force.
    p = MujocoPlant(MJCF["ur5e"])
    arm = p.arm()
    np.testing.assert_array_equal(arm.friction, p.model.dof_frictionloss)
    q = np.array([0.1, -1.2, 1.3, -1.0, -1.5, 0.2])
    v = np.full(6, 1.0)  # tanh(1 / 0.01) = 1: the smoothed friction is the full level
    np.testing.assert_allclose(arm.acceleration(q, v, np.zeros(6)), p.acceleration(q, v, np.zeros(6)), rtol=1e-8)


def test_mujoco_rk4_steps_are_our_rk4_steps():
    # The same URDF compiled by MuJoCo, MuJoCo's RK4 integrator, the torque held over the
    # substeps: the two plants step alike to round-off (Euler, MuJoCo's default, differs by
    # its first-order error instead).
    p = MujocoPlant(MODELS / "iiwa/iiwa.urdf")
    p.model.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    arm = tlsmc.Arm.from_urdf(MODELS / "iiwa/iiwa.urdf")
    q, v, tau = np.full(7, 0.3), np.full(7, 0.5), np.linspace(-20.0, 20.0, 7)
    for ours, theirs in zip(arm.step(q, v, tau, 0.0, 2e-4, 5), p.step(q, v, tau, 0.0, 2e-4, 5), strict=True):
        np.testing.assert_allclose(theirs, ours, rtol=0, atol=1e-12)


def test_step_holds_the_torque_and_adds_the_disturbance_per_substep():
    p = MujocoPlant(MJCF["iiwa"])
    q, v = np.full(7, 0.2), np.zeros(7)
    dist = tlsmc.PulseTrain([(6, 0.0, 1.0, 5.0)], joints=7)
    x1 = p.step(q, v, np.zeros(7), 0.0, 2e-4, 5, dist)
    x2 = p.step(q, v, np.r_[np.zeros(6), -5.0], 0.0, 2e-4, 5)  # the disturbance opposes τ
    for a, b in zip(x1, x2, strict=True):
        np.testing.assert_array_equal(a, b)
    assert p.model.opt.timestep == 2e-4


def mujoco_scenario(tmp_path, extra: str = "") -> tlsmc.Scenario:
    (tmp_path / "m").mkdir(exist_ok=True)
    (tmp_path / "m" / "panda.xml").write_text(MJCF["panda"].read_text())
    path = tmp_path / "panda.toml"
    path.write_text(
        f"""
name = "panda-mujoco"
[plant]
model = "mujoco"
path = "m/panda.xml"
{extra}
[loop]
duration = 2.0
tau_max = [80.0, 80.0, 80.0, 80.0, 80.0, 12.0, 12.0]
[initial]
theta = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
[reference]
amplitude = [0.3, 0.2, 0.3, 0.2, 0.3, 0.3, 0.3]
omega = 2.0
offset = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
[controller.rltde]
m_bar = [0.1, 0.3, 0.2, 0.2, 0.01, 0.01, 0.002]
"""
    )
    return tlsmc.load(path)


def test_a_mujoco_scenario_file_runs_in_the_python_loop(tmp_path):
    sc = mujoco_scenario(tmp_path)
    assert isinstance(sc.plant, MujocoPlant)
    assert isinstance(sc.raw.plant, tlsmc.Arm)
    seen = []
    r = sc.run("RLTDE", progress=lambda done, total: seen.append((done, total)))
    assert len(r) == 2000
    assert seen[-1] == (2000, 2000)
    assert np.max(np.abs(r.e)) < np.deg2rad(5.0)
    assert r.metrics((0.5, 2.0)).ma_deg.shape == (7,)
    assert sc.to_dict()["plant"]["model"] == "mujoco"
    # The same scenario on our own dynamics of the MJCF's rigid bodies tracks alike. Not to
    # round-off: MuJoCo steps with the file's integrator (semi-implicit Euler, damping implicit),
    # we with RK4, and the switching law feeds the difference back (measured 0.92°).
    ours = tlsmc.Scenario(sc.raw).run("RLTDE")
    assert np.max(np.abs(ours.e - r.e)) < np.deg2rad(2.0)


def test_a_diverging_mujoco_run_raises_with_its_record(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo writes its warning to MUJOCO_LOG.TXT in the working folder
    sc = mujoco_scenario(tmp_path)
    raw = sc.raw
    wild = _tlsmc.RawScenario(
        "wild",
        raw.plant,
        raw.reference,
        theta0=raw.theta0,
        duration=1.0,
        tau_max=1e12,
        pppd=tlsmc.PPPD(joints=7, kp=1e12, tau_max=1e12),  # the largest gains the rules allow
    )
    with pytest.raises(DivergedError, match="MuJoCo found the accelerations not finite") as info:
        simulate_python(wild, sc.plant, "PPPD")
    assert info.value.record is not None
    assert len(info.value.record) >= 1


def test_mujoco_plant_errors(tmp_path):
    free = tmp_path / "free.xml"
    free.write_text('<mujoco><worldbody><body><freejoint/><geom size="0.1"/></body></worldbody></mujoco>')
    with pytest.raises(ParameterError, match=r"free.xml: joint .*: must be a hinge or a slide"):
        MujocoPlant(free)
    with pytest.raises(ParameterError, match=r"nothing.xml: MuJoCo cannot compile the model"):
        MujocoPlant(tmp_path / "nothing.xml")
    p = MujocoPlant(MJCF["iiwa"])
    with pytest.raises(InputError, match=r"`theta` has shape \(6,\)"):
        p.step(np.zeros(6), np.zeros(7), np.zeros(7), 0.0, 1e-3)
    with pytest.raises(InputError, match=r"`tau\[2\]` = nan"):
        p.acceleration(np.zeros(7), np.zeros(7), [0, 0, np.nan, 0, 0, 0, 0])
    with pytest.raises(ParameterError, match=r"`h` = 0"):
        p.step(np.zeros(7), np.zeros(7), np.zeros(7), 0.0, 0.0)
    with pytest.raises(ScenarioError, match=r"`plant.tip`: unknown key"):
        mujoco_scenario(tmp_path, 'tip = "hand"')
    with pytest.raises(ParameterError, match="must match the scenario's 2"):
        simulate_python(tlsmc.builtin("sim1").raw, p, "Proposed")
