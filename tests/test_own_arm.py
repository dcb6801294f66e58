"""Bring your own arm (issue 21): the gains and limits a scenario on an arm takes from its model,
and `tlsmc run` surviving one controller's failure."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import tlsmc
from tlsmc.cli import EXIT_CONTROLLER_FAILED, main
from tlsmc.scenarios import CONTROLLERS, MODELS

UR5 = MODELS / "ur5" / "ur5.urdf"
HOME = [0.0, -1.5707963267948966, 1.5707963267948966, -1.5707963267948966, -1.5707963267948966, 0.0]


def _minimal(path: Path = UR5, extra: str = "") -> str:
    """The issue's new user's file: the plant, a pose, a sinusoid about it; nothing else."""
    return f"""
name = "mine"
[plant]
model = "urdf"
path = "{path}"
[loop]
duration = 2.0
{extra}
[initial]
theta = {HOME}
[reference]
amplitude = 0.1
omega = 1.0
offset = {HOME}
"""


def test_a_minimal_arm_file_takes_tau_max_and_every_inertia_scaled_gain_from_the_model():
    sc = tlsmc.Scenario.from_toml_string(_minimal(), source="mine.toml")
    arm = tlsmc.Arm.from_urdf(UR5)
    assert np.array_equal(sc.raw.tau_max, arm.tau_max)
    gains = arm.model_gains(np.asarray(HOME))
    m = arm.mass_matrix(np.asarray(HOME))
    # The rules, spelled out here once more: c·diag M, Table 2's alpha/m_bar_min ratio, and PPPD's PD.
    c = np.linalg.eigvalsh(m / np.sqrt(np.outer(np.diag(m), np.diag(m)))).min()
    assert gains["coupling"] == pytest.approx(c, rel=1e-9)
    m_bar = c * np.diag(m)
    table2 = {k: tlsmc.MLTDE(joints=6).params[k] for k in ("alpha", "m_bar_min")}
    expected = {
        ("rltde", "m_bar"): m_bar,
        ("proposed", "m_bar"): m_bar,
        ("mltde", "m_bar_min"): m_bar,
        ("mltde", "alpha"): table2["alpha"] / table2["m_bar_min"] * m_bar,
        ("pppd", "kp"): np.diag(m) * 40.0**2,
        ("pppd", "kv"): np.diag(m) * 80.0,
        ("pppd", "k_eps"): np.diag(m) * (200.0 * tlsmc.PPPD(joints=6).params["rho_inf"]) ** 2 / 4,
    }
    assert {(c_, p) for c_, p, _ in tlsmc.Arm.MODEL_RULES} == set(expected)
    for (ctrl, param), want in expected.items():
        got = sc.controller(ctrl).params[param]
        assert np.allclose(got, want, rtol=1e-9, atol=0), (ctrl, param, got, want)
        assert np.allclose(gains["controller"][ctrl][param], want, rtol=1e-9, atol=0)
    # Every other parameter keeps Table 2, and every controller uses the model's limits.
    assert np.array_equal(sc.controller("proposed").params["k0_bar"], tlsmc.Proposed(joints=6).params["k0_bar"])
    for c_ in CONTROLLERS:
        assert np.array_equal(sc.controller(c_).params["tau_max"], arm.tau_max)


def test_a_file_value_wins_over_the_rule_and_the_export_says_both():
    text = _minimal(extra="tau_max = 100.0") + "[controller.rltde]\nm_bar = 0.5\n"
    sc = tlsmc.Scenario.from_toml_string(text, source="mine.toml")
    assert np.all(sc.raw.tau_max == 100.0)
    assert np.all(sc.controller("rltde").params["m_bar"] == 0.5)
    exported = sc.to_toml()
    assert "set by this file; the model's rule (docs/model.md §5.4)" in exported
    assert exported.count("from the model (docs/model.md §5.4)") == len(tlsmc.Arm.MODEL_RULES) - 1
    # The export reads back to the same gains, and then shows each as the rule's again.
    back = tlsmc.Scenario.from_toml_string(exported, source="back.toml")
    for c in CONTROLLERS:
        for k, v in sc.controller(c).params.items():
            w = back.controller(c).params[k]
            assert (v is None and w is None) or np.array_equal(np.asarray(v), np.asarray(w)), (c, k)
    assert back.to_toml() == exported


def test_the_papers_scenarios_keep_table_2():
    for name in ("sim1", "sim2", "experiment"):
        sc = tlsmc.builtin(name)
        assert sc.model_rules is None
        assert "from the model" not in sc.to_toml()
    sim1 = tlsmc.builtin("sim1")
    for c, cls in tlsmc._tlsmc.CONTROLLER_CLASSES.items():
        table2 = cls(joints=2).params
        for k, v in sim1.controller(c).params.items():
            if k not in ("ts", "tau_max"):
                assert (v is None and table2[k] is None) or np.array_equal(np.asarray(v), np.asarray(table2[k])), (c, k)


def test_an_arm_without_effort_limits_needs_tau_max(tmp_path):
    from test_init import three_joint_urdf

    model = tmp_path / "free.urdf"
    model.write_text(three_joint_urdf(joint1_limit=None), encoding="utf-8")
    text = _minimal(model).replace(str(HOME), "[0.0, 0.3, 0.3]")
    with pytest.raises(
        tlsmc.ScenarioError, match=r"`loop.tau_max`: is required: the model gives no effort limit for joint\(s\) j1"
    ):
        tlsmc.Scenario.from_toml_string(text, source="mine.toml")
    ok = tlsmc.Scenario.from_toml_string(
        _minimal(model, "tau_max = [20.0, 60.0, 30.0]").replace(str(HOME), "[0.0, 0.3, 0.3]"), source="x.toml"
    )
    assert list(ok.raw.tau_max) == [20.0, 60.0, 30.0]


def _diverging_file(tmp_path: Path) -> Path:
    """sim1 with the proposed controller's Ξe a billion: its K1 overflows within milliseconds."""
    text = tlsmc.builtin("sim1").to_toml()
    text = text.replace('name = "sim1"', 'name = "one-fails"')
    lines, table = text.splitlines(), ""
    for i, line in enumerate(lines):
        table = line if line.startswith("[") else table
        if table == "[controller.proposed]" and line.startswith("xi_e = "):
            lines[i] = "xi_e = 1e9"
    text = "\n".join(lines) + "\n"
    path = tmp_path / "one-fails.toml"
    path.write_text(text, encoding="utf-8")
    assert tlsmc.load(path).controller("proposed").params["xi_e"][0] == 1e9
    return path


def test_one_failed_controller_is_a_row_its_record_is_saved_and_the_exit_code_says_so(tmp_path, capsys):
    path = _diverging_file(tmp_path)
    code = main(["run", str(path), "--out", str(tmp_path / "runs")])
    captured = capsys.readouterr()
    assert code == EXIT_CONTROLLER_FAILED == 3
    out = tmp_path / "runs" / "one-fails"
    # The others' rows, files and figures are all there.
    doc = json.loads((out / "metrics.json").read_text(encoding="utf-8"))
    assert set(doc["controllers"]) == {"RLTDE", "PPPD", "MLTDE"}
    for c in ("RLTDE", "PPPD", "MLTDE"):
        assert (out / f"{c}.npz").is_file()
        assert (out / f"{c}.png").is_file()
        assert np.all(np.asarray(doc["controllers"][c]["ma_deg"]) < 5.0)
    for fig in ("errors", "torques", "sliding"):
        assert (out / f"{fig}.png").is_file()
        assert (out / f"{fig}.svg").is_file()
    # The failed one: what diverged and when, and its samples up to the failure.
    failed = doc["failed"]["Proposed"]
    assert failed["error"] == "NumericalError"
    assert failed["quantity"] == "k1_var[0]"
    assert 0 < failed["t"] < 0.1
    saved = np.load(out / "Proposed.npz")
    assert 0 < saved["t"].size == failed["samples_saved"]
    assert saved["t"][-1] < failed["t"]
    row = next(line for line in captured.out.splitlines() if line.strip().startswith("Proposed"))
    assert f"FAILED at t = {failed['t']:.4g} s: `k1_var[0]` not finite (NumericalError)" in row
    assert "exit code 3" in captured.err
    assert "Traceback" not in captured.err
    index = (out / "index.html").read_text(encoding="utf-8")
    assert "FAILED at t" in index
    assert "Proposed.npz" in index
