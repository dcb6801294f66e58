"""tlsmc tune (python/tlsmc/tune.py): search spaces checked against the validation rules, the
same budget for every controller, held-out scores and the files of the command."""

import json

import numpy as np
import pytest

import tlsmc
from tlsmc.cli import main
from tlsmc.tune import SEARCH_SPACES, check_search_space, tune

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


@pytest.fixture(scope="module")
def small():
    return tlsmc.Scenario.from_toml_string(SMALL, source="small.toml")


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
    with pytest.raises(tlsmc.ParameterError, match="unknown controller"):
        tune(small, spaces={"LQR": {}})


def test_tuning_is_seeded_equal_budget_and_never_worse_on_training(small):
    a = tune(small, controllers=["PPPD", "Proposed"], trials=12, seed=0, batch=4)
    b = tune(small, controllers=["PPPD", "Proposed"], trials=12, seed=0, batch=4)
    for c in ("PPPD", "Proposed"):
        assert len(a.results[c].history) == 12
        assert a.results[c].history == b.results[c].history
        assert a.results[c].tuned_score == pytest.approx(min(a.results[c].history))
        assert set(a.results[c].held_out) == {"fast", "pulse", "perturbed"}
        assert np.isfinite(a.results[c].default_score)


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
