"""The FR3 as a built-in arm (python/tlsmc/models/fr3, from franky-sim's assets) and its
``fr3-track`` scenario, and the start move every scenario may have (``[reference.start]``: a
jerk-limited move computed with Ruckig in the core, crates/tlsmc-core/src/reference.rs)."""

from __future__ import annotations

import numpy as np
import pytest
from test_arm import mujoco_of_urdf

import tlsmc
from conftest import python_loop
from tlsmc import Arm, ScenarioError
from tlsmc.scenarios import FR3_ACCELERATION_MAX, FR3_ARMATURE, FR3_JERK_MAX, MODELS, START_FRACTION

URDF = MODELS / "fr3/fr3.urdf"
MJCF = MODELS / "fr3/fr3.xml"
# franka_description's FR3 limits, as the URDF gives them (and Franka's datasheet).
LOWER = [-2.9007, -1.8361, -2.9007, -3.077, -2.8763, 0.4398, -3.0508]
UPPER = [2.9007, 1.8361, 2.9007, -0.1169, 2.8763, 4.6216, 3.0508]
VELOCITY = [2.62, 2.62, 2.62, 2.62, 5.26, 4.18, 5.26]
HOME = [0.0, 0.0, 0.0, -1.57, 0.0, 1.57, 0.785]


def fr3() -> Arm:
    return Arm.from_urdf(URDF, tip="fr3_hand")


def test_the_fr3_urdf_has_franka_descriptions_limits():
    arm = fr3()
    assert arm.joints == 7
    assert arm.joint_names == [f"fr3_joint{i}" for i in range(1, 8)]
    np.testing.assert_array_equal(arm.tau_max, [87.0] * 4 + [12.0] * 3)
    np.testing.assert_array_equal(arm.velocity_limits, VELOCITY)
    np.testing.assert_array_equal(np.column_stack(arm.position_limits), np.column_stack([LOWER, UPPER]))
    np.testing.assert_array_equal(arm.damping, [0.003] * 7)
    np.testing.assert_array_equal(arm.friction, [0.2] * 7)
    # The hand and its fingers hang off the chain's end either way: locked and lumped into it.
    np.testing.assert_array_equal(Arm.from_urdf(URDF, tip="fr3_link8").gravity_torque(HOME), arm.gravity_torque(HOME))


def test_the_fr3_mjcf_compiles_without_meshes_and_has_the_same_bodies():
    mujoco = pytest.importorskip("mujoco")
    model = mujoco.MjModel.from_xml_path(str(MJCF))
    assert model.nmesh == 0
    assert model.nv == 9  # seven arm joints and the hand's two fingers
    names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(model.njnt)]
    assert names[:7] == [f"fr3_joint{i}" for i in range(1, 8)]
    np.testing.assert_array_equal(model.jnt_actfrcrange[:7, 1], [87.0] * 4 + [12.0] * 3)
    # menagerie's masses are franka_description's to the digits it keeps (link 1: 2.92747 kg).
    mass = {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b): model.body_mass[b] for b in range(model.nbody)}
    assert mass["fr3_link1"] == pytest.approx(2.9274653454, rel=1e-5)
    assert mass["fr3_link7"] == pytest.approx(0.6271432862, rel=1e-5)


def test_fr3_rigid_bodies_and_friction_agree_with_mujoco_on_the_same_urdf():
    # MuJoCo reads <dynamics friction> as a frictionloss constraint; we model it as a smooth
    # Fc·tanh(θ̇/ω_c). So the rigid bodies are compared with friction and damping off in MuJoCo,
    # and our friction terms are checked as the formula says.
    mujoco = pytest.importorskip("mujoco")
    arm = fr3()
    model = mujoco_of_urdf(URDF, arm)
    np.testing.assert_allclose(model.dof_frictionloss, arm.friction)
    np.testing.assert_allclose(model.dof_damping, arm.damping)
    model.dof_frictionloss[:] = 0.0
    model.dof_damping[:] = 0.0
    data = mujoco.MjData(model)
    lo, hi = np.array(LOWER) + 0.05, np.array(UPPER) - 0.05
    rng = np.random.default_rng(17)
    worst = worst_friction = 0.0
    for _ in range(500):
        q, v = rng.uniform(lo, hi), rng.uniform(-2.0, 2.0, 7)
        tau = rng.uniform(-1.0, 1.0, 7) * arm.tau_max
        data.qpos[:], data.qvel[:], data.qfrc_applied[:] = q, v, tau
        mujoco.mj_forward(model, data)
        assert data.nefc == 0
        rigid = arm.forward_dynamics(q, v, tau)
        worst = max(worst, float(np.max(np.abs(rigid - data.qacc)) / np.max(np.abs(data.qacc))))
        friction = arm.damping * v + arm.friction * np.tanh(v / 0.01)
        full = arm.forward_dynamics(q, v, tau - friction)
        worst_friction = max(worst_friction, float(np.max(np.abs(arm.acceleration(q, v, tau) - full))))
    assert worst < 1e-9
    assert worst_friction < 1e-9


def test_fr3_track_is_about_franky_sims_start_pose_inside_every_limit():
    sc = tlsmc.builtin("fr3-track")
    arm = sc.raw.plant
    assert sc.joints == 7
    np.testing.assert_array_equal(sc.raw.theta0, HOME)
    np.testing.assert_array_equal(sc.raw.theta_dot0, 0.0)
    ref = sc.raw.reference
    np.testing.assert_array_equal(ref.offset, HOME)
    assert np.all(ref.offset - ref.amplitude > LOWER)
    assert np.all(ref.offset + ref.amplitude < UPPER)
    # The sinusoid's own peaks are inside the robot's velocity, acceleration and jerk limits.
    assert np.all(ref.amplitude * ref.omega < VELOCITY)
    assert np.all(ref.amplitude * ref.omega**2 < FR3_ACCELERATION_MAX)
    assert np.all(ref.amplitude * ref.omega**3 < FR3_JERK_MAX)
    # The start move, at START_FRACTION of the limits, from rest at home to the first point.
    start = sc.raw.start
    assert start is not None
    np.testing.assert_allclose(start["velocity"], START_FRACTION * np.array(VELOCITY))
    np.testing.assert_allclose(start["acceleration"], START_FRACTION * FR3_ACCELERATION_MAX)
    np.testing.assert_allclose(start["jerk"], START_FRACTION * FR3_JERK_MAX)
    assert 0.05 < start["duration"] < 1.0
    # Gains by the arm rules (tlsmc.scenarios.arm_m_bar, arm_pppd_gains), as for the other arms.
    np.testing.assert_allclose(sc.controller("Proposed").params["m_bar"], arm.nominal_inertia(np.array(HOME)))


def sample_move(raw: tlsmc._tlsmc.RawScenario, points: int) -> tuple[np.ndarray, ...]:
    duration = raw.start["duration"]
    t = np.linspace(0.0, duration, points)
    p, v, a = (np.array(x) for x in zip(*(raw.reference_at(float(s)) for s in t), strict=True))
    return t, p, v, a


def test_the_start_move_keeps_its_limits_and_meets_the_trajectory_without_a_jump():
    raw = tlsmc.builtin("fr3-track").raw
    start = raw.start
    t, p, v, a = sample_move(raw, 4001)
    tol = 1e-9
    assert np.all(np.abs(v) <= start["velocity"] * (1 + tol))
    assert np.all(np.abs(a) <= start["acceleration"] * (1 + tol))
    # Jerk: the acceleration's slope between samples (jerk is piecewise constant, so every such
    # slope is an average of jerks within the limit).
    jerk = np.diff(a, axis=0) / np.diff(t)[:, None]
    assert np.all(np.abs(jerk) <= start["jerk"] * (1 + 1e-6))
    # It starts where the robot is, at rest, and ends on the sinusoid's first point.
    np.testing.assert_allclose(p[0], raw.theta0, atol=1e-12)
    np.testing.assert_allclose(v[0], 0.0, atol=1e-12)
    np.testing.assert_allclose(a[0], 0.0, atol=1e-12)
    first = raw.reference.at(0.0)
    big_t = start["duration"]
    for side in (big_t * (1 - 1e-12), big_t):
        for ours, theirs in zip(raw.reference_at(side), first, strict=True):
            np.testing.assert_allclose(ours, theirs, atol=1e-8)
    # After the seam the reference is the sinusoid, shifted by the move's duration.
    for s in (0.5, 3.0):
        for ours, theirs in zip(raw.reference_at(big_t + s), raw.reference.at(s), strict=True):
            np.testing.assert_allclose(ours, theirs, atol=1e-12)


def test_the_start_move_is_the_one_ruckig_computes():
    # The core's move is rsruckig's (a Rust port); the original C++ Ruckig, through its Python
    # package, must find the same time-optimal duration and pass through the same states.
    ruckig = pytest.importorskip("ruckig")
    raw = tlsmc.builtin("fr3-track").raw
    start = raw.start
    first = raw.reference.at(0.0)
    inp = ruckig.InputParameter(7)
    inp.current_position, inp.current_velocity, inp.current_acceleration = list(raw.theta0), [0.0] * 7, [0.0] * 7
    inp.target_position, inp.target_velocity, inp.target_acceleration = (list(x) for x in first)
    inp.max_velocity = list(start["velocity"])
    inp.max_acceleration = list(start["acceleration"])
    inp.max_jerk = list(start["jerk"])
    traj = ruckig.Trajectory(7)
    assert ruckig.Ruckig(7).calculate(inp, traj) == ruckig.Result.Working
    assert start["duration"] == pytest.approx(traj.duration, rel=1e-9, abs=1e-12)
    for s in np.linspace(0.0, traj.duration, 57):
        theirs = traj.at_time(float(s))
        for ours, x in zip(raw.reference_at(float(s)), theirs[:3], strict=True):
            np.testing.assert_allclose(ours, x, atol=1e-9)


# The largest |e| over the whole run, per controller, from docs/results.md's fr3-track figures
# (measured 2026-12-18 with franky-sim's rotor inertia, scenarios.FR3_ARMATURE: RLTDE 0.093°,
# MLTDE 0.228°, Proposed 0.058°, PPPD 0.906°), with a third of margin.
BOUND_DEG = {"RLTDE": 0.125, "MLTDE": 0.3, "Proposed": 0.08, "PPPD": 1.2}


@pytest.mark.parametrize("controller", tlsmc.CONTROLLERS)
def test_every_controller_on_fr3_track_within_the_stated_bound(controller):
    sc = tlsmc.builtin("fr3-track")
    r = sc.run(controller)
    assert np.all(np.abs(r.tau) <= sc.raw.tau_max)
    # The reference starts where the robot is: no error at t = 0.
    np.testing.assert_allclose(r.e[0], 0.0, atol=1e-12)
    worst = np.rad2deg(np.abs(r.e)).max(axis=0)
    assert worst.max() < BOUND_DEG[controller], worst


def test_fr3_track_carries_franky_sims_rotor_inertia():
    # franky-sim's MJCF (fr3.xml): <default class="fr3"> armature 0.195, joints 5-7 their own 0.074.
    mujoco = pytest.importorskip("mujoco")
    sc = tlsmc.builtin("fr3-track")
    mj = mujoco.MjModel.from_xml_path(str(MJCF))
    names = [mujoco.mj_id2name(mj, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(mj.njnt)]
    want = [float(mj.dof_armature[mj.jnt_dofadr[names.index(f"fr3_joint{i}")]]) for i in range(1, 8)]
    np.testing.assert_array_equal(sc.raw.plant.armature, want)
    np.testing.assert_array_equal(FR3_ARMATURE, want)
    # On the light wrist the rotor is most of the joint's inertia.
    m77 = sc.raw.plant.mass_matrix(np.asarray(HOME))[6, 6]
    assert want[6] / m77 > 0.95


def test_python_loops_follow_the_start_move_too():
    sc = tlsmc.builtin("fr3-track")
    ours = python_loop(sc, "MLTDE", samples=600)  # the move lasts ~0.3 s: past its end
    theirs = sc.run("MLTDE")
    np.testing.assert_allclose(ours["e"], theirs.e[:600], atol=1e-9)


def test_a_start_move_round_trips_through_a_scenario_file(tmp_path):
    sc = tlsmc.builtin("fr3-track")
    path = tmp_path / "fr3.toml"
    sc.save_toml(path)
    text = path.read_text()
    assert "[reference.start]" in text
    back = tlsmc.load(path)
    assert back.raw.start["duration"] == sc.raw.start["duration"]
    np.testing.assert_array_equal(back.run("PPPD").e, sc.run("PPPD").e)


START_FILE = """
name = "two-link-start"
[plant]
model = "two-link"
[loop]
duration = 2.0
tau_max = 200.0
[initial]
theta = [0.5, -0.3]
[reference]
amplitude = [0.6, 0.5]
omega = 1.5
[reference.start]
{start}
"""


def test_a_start_move_from_a_file_on_the_paper_arm():
    sc = tlsmc.Scenario.from_toml_string(
        START_FILE.format(start="velocity = 1.0\nacceleration = 4.0\njerk = 40.0"), source="s.toml"
    )
    big_t = sc.raw.start["duration"]
    p0, v0, _ = sc.raw.reference_at(0.0)
    np.testing.assert_array_equal(p0, [0.5, -0.3])
    np.testing.assert_array_equal(v0, 0.0)
    r = sc.run("RLTDE")
    assert r.t[-1] > big_t > 0.5


@pytest.mark.parametrize(
    ("start", "match"),
    [
        ("velocity = 1.0\nacceleration = 4.0", r"s\.toml: `reference\.start\.jerk`: is required"),
        ("velocity = 1.0\nacceleration = 4.0\njerk = 40.0\nsnap = 1", r"`reference\.start\.snap`: unknown key"),
        (
            "velocity = 0.5\nacceleration = 4.0\njerk = 40.0",
            r"`reference\.start\.velocity\[0\]` = 0\.5: must be at least the trajectory's first velocity",
        ),
        (
            "velocity = 1.0\nacceleration = [4.0, 0.0]\njerk = 40.0",
            r"`reference\.start\.acceleration\[1\]` = 0: must be",
        ),
        ("velocity = 1.0\nacceleration = 4.0\njerk = [1, 2, 3]", r"`reference\.start\.jerk`: has 3 values"),
    ],
)
def test_bad_start_tables_name_the_key_and_the_rule(start, match):
    with pytest.raises(ScenarioError, match=match):
        tlsmc.Scenario.from_toml_string(START_FILE.format(start=start), source="s.toml")
