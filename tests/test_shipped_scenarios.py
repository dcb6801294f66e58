"""The scenario files shipped in scenarios/ load, run, and show what docs/results.md says of them."""

from __future__ import annotations

from pathlib import Path

import pytest

import tlsmc

SCENARIOS = sorted((Path(__file__).resolve().parent.parent / "scenarios").glob("*.toml"))


def test_there_are_shipped_scenarios() -> None:
    assert SCENARIOS, "scenarios/ should hold at least one example file"


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.stem)
def test_shipped_scenario_loads_and_runs(path: Path) -> None:
    sc = tlsmc.load(path)
    assert sc.name == path.stem
    result = sc.run("Proposed")
    assert len(result.t) == sc.samples
    m = result.metrics()
    assert all(v < 5.0 for v in m.ma_deg)


def test_boundary_layer_reading_beats_spec_experiment_for_the_proposed_controller() -> None:
    """docs/results.md: with sat(s/0.2) the proposed controller is best of the four in the
    experiment; with the paper's sgn(s) it is not."""
    path = next(p for p in SCENARIOS if p.stem == "experiment-boundary-layer")
    bl = tlsmc.load(path).run_all()
    spec = tlsmc.builtin("experiment").run_all()
    ma_bl = {k: r.metrics().ma_deg[0] for k, r in bl.items()}
    ma_spec = {k: r.metrics().ma_deg[0] for k, r in spec.items()}
    assert min(ma_bl, key=ma_bl.__getitem__) == "Proposed"
    assert min(ma_spec, key=ma_spec.__getitem__) != "Proposed"
    # Only the proposed controller's parameters differ between the two files.
    for k in ("RLTDE", "MLTDE", "PPPD"):
        assert ma_bl[k] == ma_spec[k]
