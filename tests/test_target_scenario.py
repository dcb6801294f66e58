"""The resolved-scenario file: what the Python reader resolved, written as JSON (`tlsmc
export-json`, `RawScenario.to_json`) and read back by tlsmc-rt's reader (`RawScenario.from_json`
is that reader) to a scenario equal to the one Python holds, for each plant kind and the arms."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

import tlsmc
from tlsmc import _tlsmc
from tlsmc.resolved import export_json, resolve

TLSMC = [sys.executable, "-m", "tlsmc.cli"]


@pytest.mark.parametrize(
    "name", ["sim1", "sim2", "experiment", "long-run", "panda-track", "panda-payload", "fr3-track", "ur5-track"]
)
def test_a_resolved_scenario_reads_back_equal(name: str) -> None:
    sc, source = resolve(name)
    text = export_json(sc, source)
    back, meta = _tlsmc.RawScenario.from_json(text)
    assert back == sc.raw
    assert meta["controllers"] == list(sc.controllers)
    assert meta["source"] == source
    doc = json.loads(text)
    assert doc["format"] == "tlsmc-resolved-scenario"
    assert len(doc["loop"]["tau_max"]) == sc.joints
    if name.startswith(("panda", "fr3", "ur5")):
        assert meta["plant_model"] == "urdf"
        assert meta["joint_names"] == list(sc.raw.plant.joint_names)
    # Written again from what was read: the same text, nothing lost on the way.
    again = back.to_json(plant_model=meta["plant_model"], controllers=meta["controllers"], source=meta["source"])
    assert again == text


def test_a_changed_scenario_is_not_equal() -> None:
    sc = tlsmc.builtin("panda-track")
    other = sc.raw.variant({"plant.scale.friction": 1.5})
    assert other != sc.raw
    back, _ = _tlsmc.RawScenario.from_json(export_json(sc))
    assert back != other


def test_a_toml_file_round_trips_through_the_cli(tmp_path: Path) -> None:
    f = tmp_path / "mine.toml"
    tlsmc.builtin("sim2").save_toml(f)
    out = tmp_path / "mine.json"
    r = subprocess.run([*TLSMC, "export-json", str(f), "--out", str(out)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    back, meta = _tlsmc.RawScenario.from_json(out.read_text(encoding="utf-8"))
    assert back == tlsmc.load(f).raw
    assert meta["source"] == str(f.resolve())


def test_bad_json_is_one_line_naming_the_key() -> None:
    doc = json.loads(export_json(tlsmc.builtin("panda-track")))
    doc["plant"]["links"][3]["mass"] = -2.0
    with pytest.raises(_tlsmc.ParameterError) as e:
        _tlsmc.RawScenario.from_json(json.dumps(doc), "bad.json")
    msg = str(e.value)
    assert "\n" not in msg
    assert msg.startswith("bad.json: `plant`"), msg
    assert "body.mass" in msg, msg
