"""`tlsmc init MODEL` then `tlsmc run FILE`, from a model file alone (issue 21, items 1 and 2).

Each shipped arm's URDF (and the Panda's MJCF), and a 3-joint URDF written here: the starter
scenario runs all four controllers, every one bounded, with a maximum error over 5-8 s below 5
degrees on every joint. Bad models: one line on stderr, exit code 2, or a stated assumption."""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

import tlsmc
from tlsmc.cli import main
from tlsmc.scenarios import CONTROLLERS, MODELS
from tlsmc.starter import starter

BOUND_DEG = 5.0


def _link(name: str, mass: float, length: float) -> str:
    # A slender rod along z from the joint: centre of mass at length/2.
    i = mass * length**2 / 12.0
    return (
        f'<link name="{name}"><inertial><origin xyz="0 0 {length / 2}"/><mass value="{mass}"/>'
        f'<inertia ixx="{i}" iyy="{i}" izz="{mass * 1e-3}" ixy="0" ixz="0" iyz="0"/></inertial></link>'
    )


def _joint(name: str, parent: str, child: str, z: float, axis: str, limit: str | None, kind: str = "revolute") -> str:
    lim = f"<limit {limit}/>" if limit is not None else ""
    return (
        f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
        f'<origin xyz="0 0 {z}"/><axis xyz="{axis}"/>{lim}<dynamics damping="0.5"/></joint>'
    )


def three_joint_urdf(*, joint1_limit: str | None = 'lower="-2.5" upper="2.5" effort="60" velocity="2"') -> str:
    """A 3-joint arm (a base yaw, two pitch joints), 0.3 + 0.4 + 0.3 m, 3 + 2 + 1 kg."""
    kind = "revolute" if joint1_limit is not None else "continuous"
    return (
        '<robot name="three">'
        + _link("base", 5.0, 0.1)
        + _link("l1", 3.0, 0.3)
        + _link("l2", 2.0, 0.4)
        + _link("l3", 1.0, 0.3)
        + _joint("j1", "base", "l1", 0.1, "0 0 1", joint1_limit, kind)
        + _joint("j2", "l1", "l2", 0.3, "0 1 0", 'lower="-2" upper="2" effort="60" velocity="2"')
        + _joint("j3", "l2", "l3", 0.4, "0 1 0", 'lower="-2.5" upper="2.5" effort="30" velocity="2.5"')
        + "</robot>"
    )


def _init_and_run(tmp_path: Path, model: Path, *extra: str) -> tuple[dict, str]:
    out = tmp_path / f"{model.stem}.toml"
    assert main(["init", str(model), *extra, "--out", str(out)]) == 0
    text = out.read_text(encoding="utf-8")
    assert main(["run", str(out), "--out", str(tmp_path / "runs"), "--no-figures"]) == 0
    doc = json.loads((tmp_path / "runs" / out.stem / "metrics.json").read_text(encoding="utf-8"))
    return doc, text


def _check_bounded(doc: dict, joints: int) -> dict[str, float]:
    assert doc["failed"] == {}
    assert set(doc["controllers"]) == set(CONTROLLERS)
    worst = {}
    for c, m in doc["controllers"].items():
        ma = np.asarray(m["ma_deg"], dtype=float)
        assert ma.shape == (joints,)
        assert np.all(np.isfinite(ma)), (c, ma)
        assert np.all(ma < BOUND_DEG), (c, ma)
        worst[c] = float(ma.max())
    return worst


SHIPPED = [
    ("ur5/ur5.urdf", ()),
    ("panda/panda.urdf", ("--tip", "panda_hand")),
    ("iiwa/iiwa.urdf", ()),
    ("fr3/fr3.urdf", ("--tip", "fr3_hand")),
]


@pytest.mark.parametrize(("model", "extra"), SHIPPED, ids=[m.split("/")[0] for m, _ in SHIPPED])
def test_init_then_run_tracks_on_every_shipped_arm(tmp_path, model, extra):
    path = MODELS / model
    doc, text = _init_and_run(tmp_path, path, *extra)
    arm = tlsmc.Arm.from_urdf(path, tip=extra[1] if extra else None)
    _check_bounded(doc, arm.joints)
    file = tomllib.loads(text)
    # Per-joint tau_max from the effort limits; the pose and the reference inside the limits.
    assert file["loop"]["tau_max"] == [float(x) for x in arm.tau_max]
    lo, hi = arm.position_limits
    theta0 = np.asarray(file["initial"]["theta"])
    ref = file["reference"]
    amp, omega = np.asarray(ref["amplitude"]), np.asarray(ref["omega"])
    assert np.all(theta0 - amp >= lo)
    assert np.all(theta0 + amp <= hi)
    assert np.all(amp * omega <= arm.velocity_limits)
    # Every model-derived gain is in the file under its rule, with the numbers the rule gives.
    gains = arm.model_gains(theta0)["controller"]
    for ctrl, param, rule in tlsmc.Arm.MODEL_RULES:
        assert np.allclose(file["controller"][ctrl][param], gains[ctrl][param], rtol=1e-12, atol=0)
        assert rule in text
    assert text.count("from the model (docs/model.md §5.4)") == len(tlsmc.Arm.MODEL_RULES)
    for name in arm.joint_names:
        assert name in text


def test_init_then_run_on_a_three_joint_urdf_written_here(tmp_path):
    model = tmp_path / "three.urdf"
    model.write_text(three_joint_urdf(), encoding="utf-8")
    doc, text = _init_and_run(tmp_path, model)
    worst = _check_bounded(doc, 3)
    assert max(worst.values()) < BOUND_DEG
    assert tomllib.loads(text)["loop"]["tau_max"] == [60.0, 60.0, 30.0]
    assert "Assumed" not in text


def test_init_on_the_panda_mjcf_runs_with_mujoco(tmp_path):
    pytest.importorskip("mujoco")
    doc, text = _init_and_run(tmp_path, MODELS / "panda" / "panda.xml")
    _check_bounded(doc, 7)
    assert 'model = "mujoco"' in text
    # robosuite's MJCF gives no velocity limits: the assumption is written down.
    assert "the model gives no velocity limit; assumed" in text


def test_a_joint_without_limits_is_a_stated_assumption_and_still_runs(tmp_path, capsys):
    model = tmp_path / "free.urdf"
    model.write_text(three_joint_urdf(joint1_limit=None), encoding="utf-8")
    doc, text = _init_and_run(tmp_path, model)
    _check_bounded(doc, 3)
    err = capsys.readouterr().err
    for what in ("no position limits", "no velocity limit", "no effort limit"):
        assert f"joint j1: the model gives {what}" in err
        assert f"joint j1: the model gives {what}" in text
    tau = tomllib.loads(text)["loop"]["tau_max"]
    assert math.isfinite(tau[0])
    assert tau[0] > 0
    assert tau[1:] == [60.0, 30.0]


def _one_line_error(capsys, argv: list[str], *needles: str) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("tlsmc init: error: ")
    assert "Traceback" not in err
    for n in needles:
        assert n in lines[0], lines[0]
    return lines[0]


def test_bad_models_are_one_line_errors(tmp_path, capsys):
    fixed = tmp_path / "fixed.urdf"
    fixed.write_text(
        '<robot name="f">'
        + _link("a", 1.0, 0.1)
        + _link("b", 1.0, 0.1)
        + '<joint name="j" type="fixed"><parent link="a"/><child link="b"/></joint></robot>',
        encoding="utf-8",
    )
    _one_line_error(capsys, ["init", str(fixed)], "no moving joint")

    three = tmp_path / "three.urdf"
    three.write_text(three_joint_urdf(), encoding="utf-8")
    _one_line_error(capsys, ["init", str(three), "--base", "l2", "--tip", "l1"], "is not below base link `l2`")
    _one_line_error(capsys, ["init", str(three), "--tip", "nowhere"], "tip link `nowhere`", "is not a link")

    links = "".join(_link(f"l{k}", 1.0, 0.1) for k in range(9))
    joints = "".join(
        _joint(f"j{k}", f"l{k}", f"l{k + 1}", 0.1, "0 1 0", 'lower="-1" upper="1" effort="10" velocity="1"')
        for k in range(8)
    )
    eight = tmp_path / "eight.urdf"
    eight.write_text(f'<robot name="e">{links}{joints}</robot>', encoding="utf-8")
    _one_line_error(capsys, ["init", str(eight)], "8 moving joints", "(7)")

    _one_line_error(capsys, ["init", str(tmp_path / "missing.urdf")], "no such file")
    junk = tmp_path / "junk.txt"
    junk.write_text("hello", encoding="utf-8")
    _one_line_error(capsys, ["init", str(junk)], "not a URDF")
    _one_line_error(capsys, ["init", str(MODELS / "panda" / "panda.xml"), "--tip", "x"], "--base and --tip apply")


def test_starter_is_deterministic_and_reads_back_to_the_same_scenario(tmp_path):
    path = MODELS / "ur5" / "ur5.urdf"
    a, b = starter(path), starter(path)
    assert a.text == b.text
    out = tmp_path / "ur5.toml"
    out.write_text(a.text, encoding="utf-8")
    back = tlsmc.load(out)
    for c in CONTROLLERS:
        for k, v in a.scenario.controller(c).params.items():
            w = back.controller(c).params[k]
            assert (v is None and w is None) or np.array_equal(np.asarray(v), np.asarray(w)), (c, k)
