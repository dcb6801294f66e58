"""tlsmc tune (python/tlsmc/study/tune.py): search spaces checked against the validation rules, the
same budget for every controller, held-out scores, the objective over Monte Carlo variants and
the files of the command."""

import json
import re
from pathlib import Path

import numpy as np
import pytest

import tlsmc
from tlsmc.cli import main
from tlsmc.study.batch import run_batch
from tlsmc.study.montecarlo import draw_variants
from tlsmc.study.tune import (
    FAILED,
    SEARCH_SPACES,
    VARIANT_STATS,
    _overrides,
    check_search_space,
    objective_values,
    tune,
)

pytest.importorskip("optuna")

SMALL = """
name = "tune-small"
[plant]
model = "two-link"
[loop]
duration = 1.0
tau_max = 200.0
[initial]
theta = [0.1, 0.4]
[reference]
amplitude = [0.6, 0.5]
omega = [1.5707963267948966, 1.5707963267948966]
phase = [0.0, 1.5707963267948966]
"""

MC = """
[montecarlo]
mass = [0.7, 1.3]
friction = [0.5, 1.5]
delay = [0, 2]
noise_theta = [0.0, 1e-4]
"""
DOCS = Path(__file__).resolve().parents[1] / "docs" / "tuning.md"


@pytest.fixture(scope="module")
def small():
    return tlsmc.Scenario.from_toml_string(SMALL, source="small.toml")


@pytest.fixture(scope="module")
def small_mc():
    return tlsmc.Scenario.from_toml_string(SMALL + MC, source="small_mc.toml")


def test_the_spaces_are_the_cores_and_in_declaration_order():
    assert set(SEARCH_SPACES) == set(tlsmc.CONTROLLERS)
    for c in tlsmc.CONTROLLERS:
        assert SEARCH_SPACES[c] == tlsmc.search_space(c) == tlsmc.search_space(c.lower())
        assert set(SEARCH_SPACES[c]) <= set(getattr(tlsmc, c).parameter_names)
    # The order Optuna suggests in (and so the shipped tuned gains) starts with the inertia.
    assert list(SEARCH_SPACES["Proposed"])[:2] == ["m_bar", "k0_bar"]
    with pytest.raises(tlsmc.ParameterError, match=r"controller \"LQR\": must be one of"):
        tlsmc.search_space("LQR")


def _documented_spaces() -> dict[str, dict[str, tuple[float, float]]]:
    text = DOCS.read_text(encoding="utf-8")
    table = text[text.index("| controller | parameter: factor range |") :].split("\n\n")[0]
    spaces: dict[str, dict[str, tuple[float, float]]] = {}
    for row in table.splitlines()[2:]:
        controller, cell = (c.strip() for c in row.strip("|").split("|"))
        space = spaces.setdefault(controller, {})
        for group in cell.split(";"):
            m = re.fullmatch(r"\s*((?:`\w+`(?:, )?)+) ([0-9.]+)–([0-9.]+)(?: \(.*\))?\s*", group)
            assert m, f"docs/tuning.md, {controller}: cannot read {group!r}"
            for name in re.findall(r"`(\w+)`", m.group(1)):
                space[name] = (float(m.group(2)), float(m.group(3)))
    return spaces


def test_the_docs_list_exactly_the_spaces_of_the_code():
    assert _documented_spaces() == SEARCH_SPACES


def test_every_declared_space_honours_the_validation_rules(small):
    for c, space in SEARCH_SPACES.items():
        assert check_search_space(small, c, space) == space
        assert check_search_space(tlsmc.experiment(), c, space) == space


def test_bad_spaces_are_refused_before_any_run(small):
    with pytest.raises(tlsmc.ParameterError, match=r"`k9` is not one of its parameters"):
        check_search_space(small, "Proposed", {"k9": (0.1, 10.0)})
    with pytest.raises(tlsmc.ParameterError, match=r"`kappa` × 10 breaks a validation rule"):
        check_search_space(small, "PPPD", {"kappa": (0.1, 10.0)})
    with pytest.raises(tlsmc.ParameterError, match="0 < low <= high"):
        check_search_space(small, "RLTDE", {"kc0": (2.0, 1.0)})
    with pytest.raises(tlsmc.ParameterError, match="objective"):
        tune(small, objective="speed")
    with pytest.raises(tlsmc.ParameterError, match="unknown controller 'LQR'"):
        tune(small, spaces={"LQR": {}})
    with pytest.raises(tlsmc.ParameterError, match=r"`k0_bar` = 5.0: must be \(low, high\) factors"):
        check_search_space(small, "Proposed", {"k0_bar": 5.0})
    with pytest.raises(tlsmc.ParameterError, match=r"search space of MLTDE: empty"):
        tune(small, controllers=["MLTDE"], spaces={"MLTDE": {}})
    with pytest.raises(tlsmc.ParameterError, match=r"`p1` is not a tunable number"):
        check_search_space(small, "Proposed", {"p1": (0.5, 2.0)})
    with pytest.raises(tlsmc.ParameterError, match=r"search space of PPPD: `kappa` × 10 breaks a validation rule"):
        tune(small, controllers=["PPPD"], trials=2, spaces={"PPPD": {"kappa": (0.1, 10.0)}})
    with pytest.raises(tlsmc.ParameterError, match=r"`controllers` entry 'LQR'"):
        tune(small, controllers=["LQR"])
    with pytest.raises(tlsmc.ParameterError, match=r"`engine` = 'rey'"):
        tune(small, engine="rey")


def test_a_failed_run_scores_failed_quietly(small, recwarn):
    t = run_batch([(small, "PPPD", {"plant.scale.mass": -1.0}), (small, "PPPD")], window=(0.0, 1.0), progress=False)
    v = objective_values(t, "rms+chattering", np.asarray(small.raw.tau_max))
    assert v[0] == FAILED
    assert 0 < v[1] < FAILED
    assert not [w for w in recwarn if issubclass(w.category, RuntimeWarning)]


def test_bad_monte_carlo_objectives_are_refused_before_any_run(small, small_mc):
    with pytest.raises(tlsmc.ParameterError, match=r"no \[montecarlo\] distributions"):
        tune(small, variants=4)
    with pytest.raises(tlsmc.ParameterError, match=r"`variant_stat` = 'p99': must be one of median, p95"):
        tune(small_mc, variants=4, variant_stat="p99")
    for bad in (-1, 10_001, 2.5, True):
        with pytest.raises(tlsmc.ParameterError, match=r"`variants`"):
            tune(small_mc, variants=bad)


def test_a_trial_over_variants_scores_the_statistic_of_its_variants(small_mc):
    variants, seed = 5, 3
    for stat in ("median", "p95"):
        r = tune(small_mc, controllers=["PPPD"], trials=6, seed=seed, batch=3, variants=variants, variant_stat=stat)
        res = r.results["PPPD"]
        assert len(res.history) == 6
        assert res.tuned_score == pytest.approx(min(res.history))
        # The tuned score by hand: the tuned gains on the same seeded variants, one run each.
        draws = draw_variants(small_mc.montecarlo, variants, seed)
        tuned = _overrides(small_mc.raw.controller("PPPD").params, res.factors)
        table = run_batch([(small_mc, "PPPD", {**tuned, **d}) for d in draws], window=(0.0, 1.0), progress=False)
        per_variant = objective_values(table, "rms+chattering", np.asarray(small_mc.raw.tau_max))
        assert res.tuned_score == VARIANT_STATS[stat](per_variant)
        assert len(set(per_variant)) == variants  # the variants really differ
        assert r.to_dict()["variants"] == variants
        assert r.to_dict()["variant_stat"] == stat
        assert f"{stat} of `rms+chattering` over {variants} Monte Carlo variants" in r.markdown()
    # The nominal objective is a different number: the variants are really used.
    nominal = tune(small_mc, controllers=["PPPD"], trials=6, seed=seed, batch=3)
    assert nominal.results["PPPD"].history != res.history


def test_tuning_is_seeded_equal_budget_and_never_worse_on_training(small):
    a = tune(small, controllers=["PPPD", "Proposed"], trials=12, seed=0, batch=4)
    b = tune(small, controllers=["PPPD", "Proposed"], trials=12, seed=0, batch=4)
    for c in ("PPPD", "Proposed"):
        assert len(a.results[c].history) == 12
        assert a.results[c].history == b.results[c].history
        assert a.results[c].tuned_score == pytest.approx(min(a.results[c].history))
        assert set(a.results[c].held_out) == {"fast", "pulse", "perturbed"}
        assert np.isfinite(a.results[c].default_score)
        # Trial 0 is the defaults, so the tuned score cannot be worse.
        assert a.results[c].history[0] == pytest.approx(a.results[c].default_score, rel=1e-12)
        assert a.results[c].tuned_score <= a.results[c].default_score * (1 + 1e-12)


def test_command_writes_tuned_files_report_and_figure(small, tmp_path):
    path = tmp_path / "small.toml"
    path.write_text(SMALL)
    out = tmp_path / "out"
    args = ["tune", str(path), "--controllers", "RLTDE,MLTDE", "--trials", "8", "--batch", "4", "--out", str(out)]
    assert main(args) == 0
    report = json.loads((out / "tune_report.json").read_text())
    assert set(report["controllers"]) == {"RLTDE", "MLTDE"}
    assert report["trials"] == 8
    tuned = tlsmc.load(out / "tune-small_RLTDE_tuned.toml")
    factors = report["controllers"]["RLTDE"]["factors"]
    want = np.asarray(small.raw.controller("RLTDE").params["kc0"]) * factors["kc0"]
    np.testing.assert_allclose(tuned.raw.controller("RLTDE").params["kc0"], want, rtol=1e-15)
    assert (out / "tune_convergence.png").stat().st_size > 1000
    assert "| RLTDE |" in (out / "tune_report.md").read_text()


def test_command_refuses_bad_input_before_any_run(small, tmp_path, capsys):
    path = tmp_path / "small.toml"
    path.write_text(SMALL)
    out = tmp_path / "out"
    cases = [
        (["--controllers", "LQR"], r"`controllers` entry 'LQR': must be one of"),
        (["--variants", "3"], r"`variants` = 3: scenario 'tune-small' has no \[montecarlo\] distributions"),
        (["--trials", "0"], r"`trials` = 0: must be an integer >= 1"),
    ]
    for extra, message in cases:
        assert main(["tune", str(path), "--trials", "2", "--out", str(out), *extra]) == 2
        assert re.search(message, capsys.readouterr().err), extra
        assert not out.exists()


def test_command_tunes_over_variants(tmp_path):
    path = tmp_path / "small_mc.toml"
    path.write_text(SMALL + MC)
    out = tmp_path / "out"
    args = ["tune", str(path), "--controllers", "MLTDE", "--trials", "4", "--batch", "4", "--out", str(out)]
    assert main([*args, "--variants", "3", "--variant-stat", "worst", "--no-figure"]) == 0
    report = json.loads((out / "tune_report.json").read_text())
    assert (report["variants"], report["variant_stat"]) == (3, "worst")
    assert len(report["controllers"]["MLTDE"]["history"]) == 4


def test_reproduce_reads_the_shipped_equal_effort_gains():
    from tlsmc.reproduce import TUNED_DIR, equal_effort_table

    table = equal_effort_table()
    assert set(table) == {"sim1", "sim2", "experiment"}
    # Each cell is the built-in run with the shipped tuned gains of its training scenario.
    params = tlsmc.load(TUNED_DIR / "sim1_PPPD_tuned.toml").raw.controller("PPPD").params
    overrides = {k: params[k] for k in SEARCH_SPACES["PPPD"]}
    lone = tlsmc.Scenario(tlsmc.sim2().raw.variant({f"controller.pppd.{k}": v for k, v in overrides.items()}))
    assert table["sim2"]["PPPD"]["rms_deg"] == [float(v) for v in lone.run("PPPD").metrics().rms_deg]
    for run in table.values():
        assert set(run) == set(tlsmc.CONTROLLERS)


@pytest.mark.parametrize("training", ["sim1", "experiment"])
def test_the_tuned_monte_carlo_files_carry_the_shipped_tuned_gains(training):
    # scenarios/<training>-tuned-montecarlo.toml is the training scenario with each controller
    # on its shipped equal-effort gains (docs/results.md); a re-tune must update both.
    from tlsmc.reproduce import TUNED_DIR

    mc = tlsmc.load(Path(__file__).parent.parent / "scenarios" / f"{training}-tuned-montecarlo.toml")
    for c in tlsmc.CONTROLLERS:
        shipped = tlsmc.load(TUNED_DIR / f"{training}_{c}_tuned.toml").raw.controller(c).params
        got = mc.raw.controller(c).params
        assert set(got) == set(shipped), c
        for k, v in shipped.items():
            np.testing.assert_array_equal(got[k], v, err_msg=f"{c}.{k}")


def test_command_tunes_an_arm_from_a_model_file(tmp_path):
    """An arm from a URDF (gains from its model): the held-out perturbed plant carries a tip load
    (its bodies' masses cannot be scaled) and the tuned files name the model."""
    from test_init import three_joint_urdf

    model = tmp_path / "three.urdf"
    model.write_text(three_joint_urdf(), encoding="utf-8")
    path = tmp_path / "arm.toml"
    path.write_text(
        f'name = "arm3"\n[plant]\nmodel = "urdf"\npath = "{model}"\n[loop]\nduration = 1.0\n'
        "[initial]\ntheta = [0.0, 0.3, 0.3]\n[reference]\namplitude = 0.1\nomega = 1.0\noffset = [0.0, 0.3, 0.3]\n",
        encoding="utf-8",
    )
    out = tmp_path / "out"
    args = ["tune", str(path), "--controllers", "PPPD", "--trials", "4", "--batch", "2", "--out", str(out)]
    assert main([*args, "--no-figure"]) == 0
    report = json.loads((out / "tune_report.json").read_text())
    assert set(report["controllers"]["PPPD"]["held_out"]) == {"fast", "pulse", "perturbed"}
    tuned = tlsmc.load(out / "arm3_PPPD_tuned.toml")
    assert tuned.raw.plant.joint_names == ["j1", "j2", "j3"]
    factors = report["controllers"]["PPPD"]["factors"]
    sc = tlsmc.load(path)
    want = np.asarray(sc.controller("PPPD").params["kp"]) * factors["kp"]
    np.testing.assert_allclose(tuned.controller("PPPD").params["kp"], want, rtol=1e-15)
