"""tlsmc montecarlo (python/tlsmc/study/montecarlo.py): the [montecarlo] table, seeded variants, the
summary and the files of the command."""

import json

import numpy as np
import pytest

import tlsmc
from tlsmc.cli import main
from tlsmc.study.montecarlo import draw_variants, montecarlo

SMALL = """
name = "mc-small"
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
[montecarlo]
runs = 12
window = [0.5, 1.0]
mass = [0.8, 1.2]
friction = [0.5, 1.5]
payload = [0.0, 1.0]
delay = [0, 2]
noise_theta = [0.0, 1e-4]
ppr = [2048, 5760]
"""


@pytest.fixture(scope="module")
def small():
    return tlsmc.Scenario.from_toml_string(SMALL, source="small.toml")


def test_variants_are_seeded_and_inside_their_ranges(small):
    a = draw_variants(small.montecarlo, 50, 3)
    assert a == draw_variants(small.montecarlo, 50, 3)
    assert a != draw_variants(small.montecarlo, 50, 4)
    assert all(0.8 <= v["plant.scale.mass"] <= 1.2 and v["sensor.delay"] in (0, 1, 2) for v in a)
    assert {v["sensor.delay"] for v in a} == {0, 1, 2}
    assert {v["sensor.ppr"] for v in a} == {2048, 5760}


def test_every_controller_runs_the_same_variants(small):
    mc = montecarlo(small, progress=False)
    assert len(mc.table) == 12 * 4
    assert set(mc.summary) == set(tlsmc.CONTROLLERS)
    # Row 4k + j is variant k under controller j: rerun one by hand.
    k, j = 5, 2
    row = 4 * k + j
    c = mc.table["controller"][row]
    v = mc.variants[k]
    lone = tlsmc.Scenario(small.raw.variant(v)).run(c).metrics((0.5, 1.0))
    np.testing.assert_array_equal(mc.table["rms_deg"][row], lone.rms_deg)
    entry = mc.summary[c]
    assert entry["runs"] == 12
    rms = mc.table["rms_deg"][np.array(mc.table["controller"]) == c][:, 0]
    assert entry["rms_deg"][0]["median"] == pytest.approx(float(np.median(rms)))
    assert entry["rms_deg"][0]["worst"] == pytest.approx(float(rms.max()))


def test_impossible_distributions_are_refused_when_read():
    bad = SMALL.replace("mass = [0.8, 1.2]", "mass = [-0.2, 1.2]")
    with pytest.raises(tlsmc.ScenarioError, match=r"montecarlo\.mass.*impossible plant"):
        tlsmc.Scenario.from_toml_string(bad)
    with pytest.raises(tlsmc.ScenarioError, match=r"montecarlo\.delay"):
        tlsmc.Scenario.from_toml_string(SMALL.replace("delay = [0, 2]", "delay = [0, 100]"))
    with pytest.raises(tlsmc.ScenarioError, match=r"montecarlo\.spread"):
        tlsmc.Scenario.from_toml_string(SMALL + "spread = 2\n")
    with pytest.raises(tlsmc.ScenarioError, match=r"montecarlo\.ppr.*must be integers \(pulses per revolution\)"):
        tlsmc.Scenario.from_toml_string(SMALL.replace("ppr = [2048, 5760]", "ppr = [2048.5, 5760]"))
    with pytest.raises(tlsmc.ScenarioError, match="lo must be <= hi"):
        tlsmc.Scenario.from_toml_string(SMALL.replace("friction = [0.5, 1.5]", "friction = [1.5, 0.5]"))


def test_distributions_beyond_the_scenarios_rules_are_refused_before_any_run(small):
    # Each end is built: a mass factor the plant's envelope refuses names the key and the rule.
    with pytest.raises(tlsmc.ScenarioError, match=r"`montecarlo\.mass` = \[0\.8, 1e\+300\].*`m1` .*within"):
        tlsmc.Scenario.from_toml_string(SMALL.replace("mass = [0.8, 1.2]", "mass = [0.8, 1e300]"))
    # Each end alone is a valid plant; together (m2·mass + payload) they are not.
    combo = {"mass": [1.0, 0.9e11], "payload": [0.0, 6e11]}
    for key in combo:
        montecarlo(small, spec={key: combo[key]}, runs=1, controllers=["PPPD"], progress=False)
    with pytest.raises(tlsmc.ScenarioError, match=r"montecarlo\.mass.*montecarlo\.payload.*`m2`"):
        montecarlo(small, spec=combo, runs=1, progress=False)
    with pytest.raises(tlsmc.ScenarioError, match=r"montecarlo\.mass.*impossible plant"):
        montecarlo(small, spec={"mass": [-0.5, 1.0]}, runs=1, progress=False)
    with pytest.raises(tlsmc.ParameterError, match=r"`spec`: `mas` is unknown; must be one of runs, seed"):
        montecarlo(small, spec={"mass": [0.9, 1.1], "mas": [0.5, 1.0]}, runs=1, progress=False)


def test_command_writes_rows_summary_and_box_plots(tmp_path):
    path = tmp_path / "small.toml"
    path.write_text(SMALL)
    out = tmp_path / "out"
    assert main(["montecarlo", str(path), "--runs", "6", "--seed", "1", "--out", str(out)]) == 0
    lines = (out / "mc-small_montecarlo.csv").read_text().splitlines()
    assert len(lines) == 1 + 6 * 4
    summary = json.loads((out / "mc-small_montecarlo_summary.json").read_text())
    assert summary["variants"] == 6
    assert summary["summary"]["Proposed"]["failures"] == 0
    assert (out / "mc-small_montecarlo_rms_deg.png").stat().st_size > 1000
    assert "| Proposed | rms_deg | 1 |" in (out / "mc-small_montecarlo_summary.md").read_text()


def test_a_scenario_without_distributions_is_refused():
    with pytest.raises(tlsmc.ParameterError, match="nothing would vary"):
        montecarlo(tlsmc.sim1(), runs=3, progress=False)


def test_parquet_has_the_csv_columns(small, tmp_path):
    pq = pytest.importorskip("pyarrow.parquet")
    mc = montecarlo(small, runs=3, progress=False)
    mc.table.save_parquet(tmp_path / "t.parquet")
    t = pq.read_table(tmp_path / "t.parquet")
    assert t.num_rows == 12
    assert t.column_names == list(mc.table.flat_columns())
    np.testing.assert_array_equal(np.asarray(t.column("rms_deg_1")), mc.table["rms_deg"][:, 0])


def test_a_new_distribution_is_one_entry_in_distributions_and_its_docs_line(small, monkeypatch):
    # README "Where to change what": a Monte Carlo distribution is one DISTRIBUTIONS entry (and its
    # line in docs/scenario-file.md). With one made-up entry, varying the sensor's cutoff, the
    # reader takes the key, checks its range against the scenario's rules, and the draw varies
    # the option: nothing else names the keys.
    from pathlib import Path

    from tlsmc.scenario_file.montecarlo_table import DISTRIBUTIONS

    docs = (Path(__file__).resolve().parent.parent / "docs" / "scenario-file.md").read_text(encoding="utf-8")
    table = docs[docs.index("\n[montecarlo]\n") :]
    table = table[: table.index("```")].splitlines()
    for key, (option, *_) in DISTRIBUTIONS.items():
        line = next((ln for ln in table if ln.startswith(f"{key} = ")), None)
        assert line is not None, f"docs/scenario-file.md has no [montecarlo] line for {key}"
        assert line.endswith(f"-> {option}"), line
    monkeypatch.setitem(DISTRIBUTIONS, "cutoff", ("sensor.cutoff_hz", "uniform", 0.0, True))
    text = SMALL.replace("ppr = [2048, 5760]", "ppr = [2048, 5760]\ncutoff = [20.0, 40.0]")
    text = text.replace("[montecarlo]", '[sensor]\nmodel = "encoder"\nppr = 5760\ncutoff_hz = 50.0\n[montecarlo]')
    sc = tlsmc.Scenario.from_toml_string(text, source="small.toml")
    assert sc.montecarlo["cutoff"] == [20.0, 40.0]
    v = draw_variants(sc.montecarlo, 20, 1)
    assert all(20.0 <= x["sensor.cutoff_hz"] <= 40.0 for x in v)
    assert len({x["sensor.cutoff_hz"] for x in v}) == 20
    with pytest.raises(tlsmc.ScenarioError, match=r"montecarlo\.cutoff"):
        tlsmc.Scenario.from_toml_string(text.replace("[20.0, 40.0]", "[-5.0, 40.0]"), source="small.toml")
    mc = montecarlo(sc, runs=2, controllers=["PPPD"], progress=False)
    assert len(mc.table) == 2
