"""tlsmc.Arm (crates/tlsmc-py/src/arm.rs) on the shipped arms against Pinocchio and MuJoCo, its
errors, URDF scenarios, and the built-in arm scenarios in closed loop."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

import tlsmc
from tlsmc import Arm, ParameterError, ScenarioError
from tlsmc.scenarios import MODELS, PPPD_OMEGA, PPPD_OMEGA_EPS

pin = pytest.importorskip("pinocchio")
mujoco = pytest.importorskip("mujoco")

# The shipped URDFs and how to choose their chain (the Panda's hand has two finger joints).
ARMS = {
    "ur5": (MODELS / "ur5/ur5.urdf", {}),
    "panda": (MODELS / "panda/panda.urdf", {"tip": "panda_hand"}),
    "iiwa": (MODELS / "iiwa/iiwa.urdf", {}),
    "fr3": (MODELS / "fr3/fr3.urdf", {"tip": "fr3_hand"}),
}
STATES = 1000
RTOL = 1e-9


def relative(ours: np.ndarray, theirs: np.ndarray) -> float:
    """Largest difference relative to the largest entry of the reference."""
    return float(np.max(np.abs(ours - theirs)) / max(float(np.max(np.abs(theirs))), 1e-300))


def pinocchio_model(path: Path, arm: Arm):
    """Pinocchio's model of the same chain: joints off it locked at 0 (its reduced model)."""
    model = pin.buildModelFromUrdf(str(path))
    off = [model.getJointId(n) for n in list(model.names)[1:] if n not in arm.joint_names]
    if off:
        model = pin.buildReducedModel(model, off, pin.neutral(model))
    assert list(model.names)[1:] == arm.joint_names
    return model


def worst_vs_pinocchio(arm: Arm, model: Any, *, seed: int) -> dict[str, float]:
    """The largest relative difference of each rigid-body function from Pinocchio's on
    :data:`STATES` random states."""
    data = model.createData()
    rng = np.random.default_rng(seed)
    n = arm.joints
    worst = dict.fromkeys(("M", "nle", "g", "rnea", "aba"), 0.0)
    for _ in range(STATES):
        q = rng.uniform(-np.pi, np.pi, n)
        v = rng.uniform(-3.0, 3.0, n)
        a = rng.uniform(-20.0, 20.0, n)
        tau = rng.uniform(-100.0, 100.0, n)
        m_pin = pin.crba(model, data, q)
        m_pin = np.triu(m_pin) + np.triu(m_pin, 1).T  # crba fills the upper triangle
        worst["M"] = max(worst["M"], relative(arm.mass_matrix(q), m_pin))
        worst["nle"] = max(worst["nle"], relative(arm.nonlinear_effects(q, v), pin.nonLinearEffects(model, data, q, v)))
        worst["g"] = max(worst["g"], relative(arm.gravity_torque(q), pin.computeGeneralizedGravity(model, data, q)))
        worst["rnea"] = max(worst["rnea"], relative(arm.inverse_dynamics(q, v, a), pin.rnea(model, data, q, v, a)))
        worst["aba"] = max(worst["aba"], relative(arm.forward_dynamics(q, v, tau), pin.aba(model, data, q, v, tau)))
    return worst


@pytest.mark.parametrize("name", list(ARMS))
def test_rigid_body_functions_agree_with_pinocchio(name):
    path, kw = ARMS[name]
    arm = Arm.from_urdf(path, **kw)
    worst = worst_vs_pinocchio(arm, pinocchio_model(path, arm), seed=8)
    assert max(worst.values()) < RTOL, worst


@pytest.mark.parametrize("name", list(ARMS))
def test_rotor_inertia_agrees_with_pinocchio_armature(name):
    # Pinocchio's `model.armature` is the rotor inertia on M's diagonal, in crba, rnea and aba
    # alike; ours is `armature` on the same arm. Rotors of an FR3's size (0.07-0.2 kg·m²), one
    # joint without, so a rotor that is ignored, or added to the wrong joint, shows.
    path, kw = ARMS[name]
    plain = Arm.from_urdf(path, **kw)
    n = plain.joints
    rotors = np.array([0.195, 0.0, 0.195, 0.074, 0.11, 0.074, 0.074][:n])
    arm = Arm.from_urdf(path, armature=rotors, **kw)
    np.testing.assert_array_equal(arm.armature, rotors)
    np.testing.assert_array_equal(plain.armature, 0.0)
    model = pinocchio_model(path, arm)
    model.armature = rotors
    worst = worst_vs_pinocchio(arm, model, seed=18)
    assert max(worst.values()) < RTOL, worst
    # And it is a different arm: the rotors move M by more than the tolerance.
    q = np.zeros(n)
    assert relative(plain.mass_matrix(q), arm.mass_matrix(q)) > 1e-3


@pytest.mark.parametrize(
    ("armature", "match"),
    [
        ([0.1] * 3, r"`armature` has 3 values: must have one per moving joint \(7\)"),
        ([0.1] * 6 + [-0.1], r"`armature\[6\]` = -0.1: must be finite and ≥ 0"),
        ([0.1] * 6 + [float("nan")], r"`armature\[6\]` = NaN: must be finite and ≥ 0"),
    ],
)
def test_bad_armature_is_named(armature, match):
    path, kw = ARMS["fr3"]
    with pytest.raises(ParameterError, match=match) as info:
        Arm.from_urdf(path, armature=armature, **kw)
    assert info.value.parameter == "armature"


def mujoco_of_urdf(path: Path, arm: Arm):
    """MuJoCo's own compilation of the same URDF, with the joints off the chain removed (their
    bodies welded where they are at 0, as our loader locks them) and the finger mimic
    equality with them."""
    spec = mujoco.MjSpec.from_file(str(path))
    for j in list(spec.joints):
        if j.name not in arm.joint_names:
            spec.delete(j)
    for e in list(spec.equalities):
        spec.delete(e)
    return spec.compile()


# The FR3's URDF friction is a MuJoCo frictionloss constraint, not our smooth tanh: its MuJoCo
# comparison is tests/test_fr3.py's, on the rigid bodies and the friction terms separately.
@pytest.mark.parametrize("name", [a for a in ARMS if a != "fr3"])
def test_plant_acceleration_agrees_with_mujoco_on_the_same_urdf(name):
    # MuJoCo reads the URDF's <dynamics damping> as its dof damping and sets no armature, so the
    # two describe the same plant; the differences left are conventions kept out of the
    # comparison: MuJoCo's joint-limit constraints (states kept 0.05 rad inside the limits)
    # and our actuator saturation (torques kept inside the effort limits). What remains is
    # round-off of two different factorisations: 1e-9 relative.
    path, kw = ARMS[name]
    arm = Arm.from_urdf(path, **kw)
    model = mujoco_of_urdf(path, arm)
    data = mujoco.MjData(model)
    assert model.nv == arm.joints
    np.testing.assert_array_equal(model.dof_armature, 0.0)
    np.testing.assert_allclose(model.dof_damping, arm.damping)
    lo, hi = model.jnt_range[:, 0] + 0.05, model.jnt_range[:, 1] - 0.05
    lo, hi = np.maximum(lo, -np.pi), np.minimum(hi, np.pi)
    rng = np.random.default_rng(9)
    worst = 0.0
    for _ in range(STATES):
        q = rng.uniform(lo, hi)
        v = rng.uniform(-2.0, 2.0, arm.joints)
        tau = rng.uniform(-1.0, 1.0, arm.joints) * arm.tau_max
        data.qpos[:], data.qvel[:], data.qfrc_applied[:] = q, v, tau
        mujoco.mj_forward(model, data)
        assert data.nefc == 0  # no constraint acted
        worst = max(worst, relative(arm.acceleration(q, v, tau), data.qacc))
    assert worst < RTOL


def test_arm_matches_the_urdf_facts():
    ur5 = Arm.from_urdf(*ARMS["ur5"][:1])
    assert ur5.joints == 6
    assert ur5.joint_names[0] == "shoulder_pan_joint"
    np.testing.assert_array_equal(ur5.tau_max, [150.0, 150.0, 150.0, 28.0, 28.0, 28.0])
    panda = Arm.from_urdf(ARMS["panda"][0], tip="panda_hand")
    assert panda.joints == 7
    np.testing.assert_array_equal(panda.tau_max, [87.0] * 4 + [12.0] * 3)
    np.testing.assert_array_equal(panda.damping, [0.003] * 7)
    iiwa = Arm.from_urdf(ARMS["iiwa"][0])
    np.testing.assert_array_equal(iiwa.damping, [0.5] * 7)
    # Gravity is an option: none, none to hold.
    flat = Arm.from_urdf(ARMS["iiwa"][0], gravity=(0.0, 0.0, 0.0))
    np.testing.assert_array_equal(flat.gravity_torque(np.full(7, 0.3)), 0.0)
    # A 2.5 kg payload at the hand adds that weight: the gravity torque of joint 2 grows.
    q = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
    loaded = Arm.from_urdf(ARMS["panda"][0], tip="panda_hand", payload={"mass": 2.5, "com": [0, 0, 0.1]})
    th = np.zeros(7)
    assert abs(loaded.step(q, th, loaded.gravity_torque(q), 0.0, 1e-3)[1][1]) > 0  # payload acts in the plant
    # The rigid-body functions are the arm without payload (as the model file says).
    np.testing.assert_array_equal(loaded.gravity_torque(q), panda.gravity_torque(q))


def test_step_is_rk4_of_acceleration_and_holds_the_torque():
    arm = Arm.from_urdf(ARMS["iiwa"][0])
    q = np.full(7, 0.2)
    v = np.zeros(7)
    tau = arm.gravity_torque(q)  # holds the arm up but for damping (v = 0): stays put
    q1, v1 = arm.step(q, v, tau, 0.0, 1e-3, 5)
    np.testing.assert_allclose(q1, q, atol=1e-12)
    np.testing.assert_allclose(v1, 0.0, atol=1e-9)
    # A tiny step is the acceleration times the step (to first order in h).
    tau2 = tau + 1.0
    acc = arm.acceleration(q, v, tau2)
    _, v2 = arm.step(q, v, tau2, 0.0, 1e-8, 1)
    np.testing.assert_allclose(v2, acc * 1e-8, rtol=1e-4)


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda a: a.mass_matrix(np.zeros(6)), r"`theta` has 6 values: must have one per joint \(7\)"),
        (lambda a: a.mass_matrix([0.0, 0.0, 0.0, np.nan, 0.0, 0.0, 0.0]), r"`theta\[3\]` = NaN: must be finite"),
        (lambda a: a.forward_dynamics(np.zeros(7), np.zeros(7), np.full(7, np.inf)), r"`tau\[0\]` = inf"),
        (lambda a: a.step(np.zeros(7), np.zeros(7), np.zeros(7), 0.0, -1.0), r"`h` = -1: must be finite and > 0"),
    ],
)
def test_bad_inputs_raise_naming_the_input(call, match):
    arm = Arm.from_urdf(ARMS["iiwa"][0])
    with pytest.raises(ValueError, match=match):
        call(arm)


URDF_HEAD = '<?xml version="1.0"?>\n<robot name="bad">\n<link name="base"/>\n'


def link(name: str, mass: float = 1.0, inertia: str = 'ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"') -> str:
    return f'<link name="{name}"><inertial><mass value="{mass}"/><inertia {inertia}/></inertial></link>\n'


def joint(name: str, parent: str, child: str, kind: str = "revolute", extra: str = "") -> str:
    return (
        f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
        f'<axis xyz="0 0 1"/><limit effort="10" lower="-1" upper="1" velocity="1"/>{extra}</joint>\n'
    )


def chain(n: int) -> str:
    parts = [link(f"l{i + 1}") + joint(f"j{i + 1}", "base" if i == 0 else f"l{i}", f"l{i + 1}") for i in range(n)]
    return "".join(parts)


@pytest.mark.parametrize(
    ("body", "match"),
    [
        (link("l1", mass=-1.0) + joint("j1", "base", "l1"), r"link `l1`.*mass"),
        (
            link("l1", inertia='ixx="0.1" iyy="0.1" izz="0.1" ixy="0.5" ixz="0" iyz="0"') + joint("j1", "base", "l1"),
            r"l1.*inertia",
        ),
        (link("l1") + joint("j1", "base", "l1", kind="helical"), r"joint `j1`.*helical"),
        (link("l1") + joint("j1", "base", "l1", kind="floating"), r"j1.*floating"),
        (
            link("l1") + link("l2") + joint("j1", "base", "l1") + joint("j2", "l1", "l2", extra='<mimic joint="j1"/>'),
            r"j2.*mimic",
        ),
        (link("l1") + link("l2") + joint("j1", "base", "l1") + joint("j2", "base", "l2"), r"tip"),
        (chain(8), r"8 moving joints|more than 7|at most 7"),
    ],
)
def test_bad_urdf_files_raise_naming_file_element_and_rule(tmp_path, body, match):
    path = tmp_path / "bad.urdf"
    path.write_text(URDF_HEAD + body + "</robot>\n")
    with pytest.raises(ParameterError, match=match) as info:
        Arm.from_urdf(path)
    assert str(path) in str(info.value)
    assert info.value.parameter == "path"


def test_unreadable_and_malformed_urdf(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"nothing\.urdf"):
        Arm.from_urdf(tmp_path / "nothing.urdf")
    bad = tmp_path / "broken.urdf"
    bad.write_text("<robot><link name='a'></robot>")
    with pytest.raises(ParameterError, match=r"broken.urdf: not well-formed XML"):
        Arm.from_urdf(bad)
    with pytest.raises(ParameterError, match=r"tip"):
        Arm.from_urdf(ARMS["panda"][0])  # two finger joints: the chain's end is not unique
    with pytest.raises(ParameterError, match=r"nowhere"):
        Arm.from_urdf(ARMS["panda"][0], tip="nowhere")


def test_arm_from_a_joint_list_and_its_errors():
    arm = Arm(
        [
            {"name": "a", "axis": [0, 0, 1], "mass": 1.0, "com": [0.5, 0, 0]},
            {"xyz": [1, 0, 0], "mass": 2.0, "com": [0.3, 0, 0]},
        ]
    )
    assert arm.joint_names == ["a", "joint2"]
    # A horizontal two-link chain about vertical axes feels no gravity.
    np.testing.assert_allclose(arm.gravity_torque([0.3, 0.2]), 0.0, atol=1e-12)
    with pytest.raises(ParameterError, match=r"joints\[0\]: unknown key `mas`"):
        Arm([{"mas": 1.0}])
    with pytest.raises(ParameterError, match=r"model joint 0: `body.mass` = -1"):
        Arm([{"mass": -1.0}])
    with pytest.raises(ParameterError, match=r"must be 1 to 7"):
        Arm([{"mass": 1.0}] * 8)


def write_scenario(tmp_path: Path, plant: str) -> Path:
    (tmp_path / "arm").mkdir()
    (tmp_path / "arm" / "iiwa.urdf").write_text(ARMS["iiwa"][0].read_text())
    path = tmp_path / "s.toml"
    path.write_text(
        f"""
name = "iiwa-file"
[plant]
{plant}
[loop]
duration = 1.0
tau_max = 300.0
[reference]
amplitude = 0.2
omega = 2.0
[controller.rltde]
m_bar = 0.5
"""
    )
    return path


def test_a_urdf_scenario_file_reads_with_paths_relative_to_it(tmp_path):
    path = write_scenario(
        tmp_path,
        'model = "urdf"\npath = "arm/iiwa.urdf"\n[plant.payload]\nmass = 2.0\ncom = [0.0, 0.0, 0.05]\nt_on = 0.5',
    )
    sc = tlsmc.load(path)
    assert sc.joints == 7
    assert isinstance(sc.raw.plant, Arm)
    r = sc.run("RLTDE")
    assert np.all(np.isfinite(r.e))
    # It writes back and reads back to the same run.
    again = tmp_path / "again.toml"
    sc.save_toml(again)
    np.testing.assert_array_equal(tlsmc.load(again).run("RLTDE").theta, r.theta)


def test_a_scenario_sets_the_rotor_inertia_a_urdf_lacks(tmp_path):
    rotors = [0.2, 0.2, 0.1, 0.1, 0.05, 0.05, 0.02]
    path = write_scenario(tmp_path, f'model = "urdf"\npath = "arm/iiwa.urdf"\narmature = {rotors}')
    sc = tlsmc.load(path)
    np.testing.assert_array_equal(sc.raw.plant.armature, rotors)
    plain = Arm.from_urdf(ARMS["iiwa"][0])
    q = np.full(7, 0.3)
    np.testing.assert_allclose(sc.raw.plant.mass_matrix(q), plain.mass_matrix(q) + np.diag(rotors), rtol=0, atol=1e-12)
    # The model-derived gains see it (through M), and the file writes it back.
    m_ii = np.diag(plain.mass_matrix(np.zeros(7))) + rotors
    np.testing.assert_allclose(sc.model_rules["controller.pppd.kp"].value, m_ii * PPPD_OMEGA**2, rtol=1e-12)
    again = tmp_path / "again.toml"
    sc.save_toml(again)
    np.testing.assert_array_equal(tlsmc.load(again).raw.plant.armature, rotors)


@pytest.mark.parametrize(
    ("plant", "match"),
    [
        ('model = "urdf"\npath = "missing.urdf"', r"`plant.path`.*no such file"),
        ('model = "urdf"\npath = "arm/iiwa.urdf"\ntip = "nowhere"', r"\[plant\].*nowhere"),
        ('model = "urdf"\npath = "arm/iiwa.urdf"\nspeed = 3', r"`plant.speed`: unknown key"),
        (
            'model = "urdf"\npath = "arm/iiwa.urdf"\n[plant.payload]\nmass = -2.0',
            r"`plant.payload.mass` = -2.0: must be >= 0",
        ),
        ('model = "robot"', r"`plant.model` = 'robot': must be one of two-link, joint-one, urdf, mujoco"),
        (
            'model = "urdf"\npath = "arm/iiwa.urdf"\narmature = [0.1, 0.1]',
            r"`plant.armature`: has 2 values: must be a list of one rotor inertia per moving joint",
        ),
        (
            'model = "urdf"\npath = "arm/iiwa.urdf"\narmature = [0.1, 0.1, 0.1, -0.1, 0.1, 0.1, 0.1]',
            r"`plant.armature\[3\]` = -0.1: must be finite and >= 0",
        ),
        ('model = "urdf"\npath = "arm/iiwa.urdf"\narmature = "heavy"', r"`plant.armature` = 'heavy': must be a list"),
        ('model = "urdf"\npath = "arm/iiwa.urdf"\narmature = [nan, 0, 0, 0, 0, 0, 0]', r"`plant.armature\[0\]` = nan"),
    ],
)
def test_bad_urdf_scenarios_name_file_key_and_rule(tmp_path, plant, match):
    path = write_scenario(tmp_path, plant)
    with pytest.raises(ScenarioError, match=match) as info:
        tlsmc.load(path)
    assert str(path) in str(info.value)


@pytest.mark.parametrize("name", ["ur5-track", "panda-track", "panda-payload"])
def test_every_controller_keeps_the_builtin_arms_bounded(name):
    sc = tlsmc.builtin(name)
    assert sc.joints == (6 if name.startswith("ur5") else 7)
    home = sc.raw.theta0
    m = sc.raw.plant.mass_matrix(home)
    m_bar = sc.raw.plant.nominal_inertia(home)
    # M̄ = c·diag M with every eigenvalue of M⁻¹M̄ in (0, 1]: TDE's stability condition at home.
    c = m_bar / np.diag(m)
    np.testing.assert_allclose(c, c[0], rtol=1e-12)
    eig = np.linalg.eigvals(np.linalg.solve(m, np.diag(m_bar))).real
    assert eig.min() > 0
    assert eig.max() == pytest.approx(1.0, abs=1e-9)
    np.testing.assert_allclose(sc.controller("Proposed").params["m_bar"], m_bar, rtol=1e-15)
    np.testing.assert_allclose(sc.controller("MLTDE").params["m_bar_min"], m_bar, rtol=1e-15)
    lower_upper = {
        "panda": (
            [-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973],
            [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973],
        )
    }
    ref = sc.raw.reference
    if name.startswith("panda"):
        lo, hi = lower_upper["panda"]
        assert np.all(ref.offset - ref.amplitude > lo)
        assert np.all(ref.offset + ref.amplitude < hi)
    assert np.all(ref.amplitude > 0)
    # PPPD: Table 2's funnel, torque gains from M_ii at home (the rule of arm_pppd_gains, which
    # crates/tlsmc-urdf/tests/arms.rs's closed-loop test writes out the same way).
    pppd = sc.controller("PPPD").params
    m_ii, w, w_eps = np.diag(m), PPPD_OMEGA, PPPD_OMEGA_EPS
    np.testing.assert_allclose(pppd["rho_inf"], tlsmc.PPPD().params["rho_inf"][0])
    np.testing.assert_allclose(pppd["kp"], m_ii * w**2, rtol=1e-12)
    np.testing.assert_allclose(pppd["kv"], m_ii * 2 * w, rtol=1e-12)
    np.testing.assert_allclose(pppd["k_eps"], m_ii * (w_eps * pppd["rho_inf"]) ** 2 / 4, rtol=1e-12)
    for c in tlsmc.CONTROLLERS:
        r = sc.run(c)
        assert np.all(np.abs(r.tau) <= sc.raw.tau_max), c
        # Tracking: every joint within 15° of its reference all run long (measured: ≤ 11°).
        assert np.max(np.abs(r.e)) < np.deg2rad(15.0), c


def test_pppd_with_table_2_gains_oscillates_on_the_panda():
    # Why the arm scenarios scale PPPD's torque gains to the arm: with Table 2's (set for the
    # paper's 2-DOF arm) its wrist joints oscillate with a growing amplitude (docs/results.md).
    # Pinned so a change of PPPD or of the arms that removes the need shows up here.
    raw = tlsmc.builtin("panda-track").raw
    table2 = tlsmc._tlsmc.RawScenario(
        "x",
        raw.plant,
        raw.reference,
        theta0=raw.theta0,
        duration=3.0,
        tau_max=raw.tau_max,
        pppd=tlsmc.PPPD(joints=7, tau_max=raw.tau_max),
    )
    e = tlsmc.Scenario(table2).run("PPPD").e
    assert np.max(np.abs(e[2000:, 4:])) > np.deg2rad(30.0)
