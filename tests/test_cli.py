"""The `tlsmc` command end to end (tlsmc.cli); `reproduce` is in test_reproduce.py."""

from __future__ import annotations

import json
import re
import shutil
import subprocess

import numpy as np
import pytest

import tlsmc
from tlsmc.cli import SUBCOMMANDS, build_parser, main

PNG = b"\x89PNG\r\n\x1a\n"


def test_export_then_run(tmp_path, capsys):
    toml = tmp_path / "sim2.toml"
    assert main(["export", "sim2", "--out", str(toml)]) == 0
    assert tlsmc.load(toml).to_dict() == tlsmc.builtin("sim2").to_dict()
    out = tmp_path / "out"
    argv = ["run", str(toml), "--out", str(out), "--controller", "proposed", "--controller", "RLTDE", "--csv"]
    assert main(argv) == 0
    captured = capsys.readouterr()
    text = captured.out
    assert "tlsmc run sim2: done (5/5)" in captured.err
    assert "sim2: 2 joints, 10 s" in text
    assert max(len(line) for line in text.splitlines() if str(out) not in line) <= 100  # paths aside
    folder = out / "sim2"
    assert f"wrote {folder}/" in text
    metrics = json.loads((folder / "metrics.json").read_text())
    assert set(metrics["controllers"]) == {"Proposed", "RLTDE"}
    assert metrics["window_s"] == [5.0, 8.0]
    assert metrics["units"]["ma_deg"] == "degree"
    direct = tlsmc.builtin("sim2").run("Proposed").metrics()
    assert metrics["controllers"]["Proposed"]["rms_deg"] == [float(x) for x in direct.rms_deg]
    for c in ("Proposed", "RLTDE"):
        assert f"{c:<10}" in text
        assert (folder / f"{c}.png").read_bytes()[:8] == PNG
        assert (folder / f"{c}.svg").stat().st_size > 0
        assert (folder / f"{c}.csv").stat().st_size > 0
        with np.load(folder / f"{c}.npz") as f:
            assert f["tau"].shape == (10_000, 2)
    for name in ("errors", "torques", "sliding"):
        assert (folder / f"{name}.png").read_bytes()[:8] == PNG
    # What ran is kept beside the results, every key, and reads back to the same scenario.
    assert tlsmc.load(folder / "scenario.toml").to_dict() == tlsmc.builtin("sim2").to_dict()
    page = (folder / "index.html").read_text()
    listed = set(re.findall(r'(?:href|src)="([^"]+)"', page))
    assert listed == {p.name for p in folder.iterdir()} - {"index.html"}


def test_each_run_gets_its_own_folder(tmp_path, capsys):
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir()
    b.mkdir()
    main(["export", "experiment", "--out", str(a / "mine.toml")])
    text = (a / "mine.toml").read_text().replace("duration = 10.0", "duration = 1.0")
    (a / "mine.toml").write_text(text)
    (b / "mine.toml").write_text(text.replace("amplitude = [0.5235987755982988]", "amplitude = [0.1]"))
    out = tmp_path / "out"
    common = ["--out", str(out), "--controller", "Proposed", "--no-figures"]
    assert main(["run", str(a / "mine.toml"), *common]) == 0
    assert main(["run", str(b / "mine.toml"), *common]) == 0  # same file name: never overwrites
    assert main(["run", str(a / "mine.toml"), *common]) == 0
    text = capsys.readouterr().out
    assert sorted(p.name for p in out.iterdir()) == ["mine", "mine-2", "mine-3"]
    assert f"{out / 'mine'}/ exists: writing to {out / 'mine-2'}/ instead" in text
    sources = [json.loads((out / n / "metrics.json").read_text())["source"] for n in ("mine", "mine-2", "mine-3")]
    assert sources == [str(a / "mine.toml"), str(b / "mine.toml"), str(a / "mine.toml")]
    assert "experiment: 1 joint, 1 s" in text
    # --overwrite reuses the folder.
    before = (out / "mine" / "Proposed.npz").stat().st_mtime_ns
    assert main(["run", str(b / "mine.toml"), *common, "--overwrite"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["mine", "mine-2", "mine-3"]
    assert (out / "mine" / "Proposed.npz").stat().st_mtime_ns >= before
    assert json.loads((out / "mine" / "metrics.json").read_text())["source"] == str(b / "mine.toml")
    # ... but only a run folder, and what is left of the earlier run goes.
    (out / "mine" / "RLTDE.npz").write_bytes(b"stale")
    assert main(["run", str(a / "mine.toml"), *common, "--overwrite"]) == 0
    assert not (out / "mine" / "RLTDE.npz").exists()
    (out / "other").mkdir()
    (out / "other" / "keep.txt").write_text("mine")
    other = tmp_path / "other.toml"
    other.write_text((a / "mine.toml").read_text())
    assert main(["run", str(other), *common, "--overwrite"]) == 2
    assert "is not a tlsmc run folder" in capsys.readouterr().err
    assert (out / "other" / "keep.txt").read_text() == "mine"


@pytest.mark.parametrize("name", tlsmc.BUILTIN)
def test_every_builtin_runs_from_the_command_line(name, tmp_path, capsys):
    extra = ["--duration", "3"] if name.startswith("long-run") else []
    assert main(["run", name, "--out", str(tmp_path), "--controller", "Proposed", "--no-figures", *extra]) == 0
    doc = json.loads((tmp_path / name / "metrics.json").read_text())
    assert doc["scenario"] == name
    assert set(doc["controllers"]) == {"Proposed"}
    assert "wrote" in capsys.readouterr().out


def test_long_run_bounded_is_a_builtin():
    sc = tlsmc.builtin("long-run-bounded", duration=5.0)
    assert sc.name == "long-run-bounded"
    params = sc.controller("proposed").params
    assert [float(params[k][0]) for k in ("k0_var_max", "k1_var_max", "k2_var_max")] == [1.0, 15.0, 15.0]
    # The same pulses as long-run.
    assert sc.raw.disturbance.pulses == tlsmc.builtin("long-run", duration=5.0).raw.disturbance.pulses
    assert tlsmc.builtin("long_run_bounded", duration=5.0, seed=3).raw.disturbance.pulses == (
        tlsmc.builtin("long-run", duration=5.0, seed=3).raw.disturbance.pulses
    )


def test_run_refuses_what_it_cannot_run(tmp_path, capsys):
    assert main(["run", "nope", "--out", str(tmp_path)]) == 2
    assert "nope: no such file, and not a built-in scenario (sim1, sim2" in capsys.readouterr().err
    assert main(["run", "sim1", "--duration", "3", "--out", str(tmp_path)]) == 2
    assert "apply only to long-run" in capsys.readouterr().err


def test_leakage_rule_error_names_the_eta(tmp_path, capsys):
    path = tmp_path / "fast.toml"
    main(["export", "sim1", "--out", str(path)])
    path.write_text(path.read_text().replace("eta2 = [35.0, 35.0]", "eta2 = [35.0, 2000.0]"))
    assert main(["run", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "parameter `eta2[1]` = 2000: must satisfy ts·η < 1" in err
    assert "`ts`" not in err


def test_export_to_stdout_and_long_run_options(capsys):
    assert main(["export", "long-run", "--duration", "5", "--seed", "2"]) == 0
    text = capsys.readouterr().out
    assert "duration = 5.0" in text
    sc = tlsmc.Scenario.from_toml_string(text)
    assert sc.raw.disturbance.pulses == tlsmc.builtin("long-run", duration=5.0, seed=2).raw.disturbance.pulses


def test_errors_exit_2_naming_the_file(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[plant]\nmodel = 'two-link'\nmass = 3\n")
    assert main(["run", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert f"tlsmc run: error: {bad}: `plant.mass`: unknown key" in err
    assert main(["export", "nope"]) == 2
    with pytest.raises(SystemExit) as info:
        main(["frobnicate"])
    assert info.value.code == 2
    with pytest.raises(SystemExit):
        main(["reproduce", "--long-run-seconds", "-1"])


def test_subcommands_are_pluggable():
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    assert {"reproduce", "run", "export", "target", "bridge"} <= set(sub.choices)
    calls = []

    def add_demo(s):
        p = s.add_parser("demo")
        p.set_defaults(handler=lambda args: calls.append("demo") or 0)

    SUBCOMMANDS.append(add_demo)
    try:
        assert main(["demo"]) == 0
    finally:
        SUBCOMMANDS.remove(add_demo)
    assert calls == ["demo"]


@pytest.mark.skipif(shutil.which("tlsmc") is None, reason="console script not on PATH")
def test_console_script_is_installed():
    proc = subprocess.run(["tlsmc", "--version"], capture_output=True, text=True, timeout=60, check=True)
    assert proc.stdout.strip() == f"tlsmc {tlsmc.__version__}"


# --- export: every key, with its unit and rule, and back -------------------------------------------

EXPORTS = {name: {"duration": 5.0} if name.startswith("long-run") else {} for name in tlsmc.BUILTIN}
_UNCOMMENT = re.compile(r"^# (\[[a-z_.]+\]|[a-z_0-9]+ = .*)$")


def _allowed(doc: dict, path: list[str]) -> list[str]:
    """The keys the reader accepts in the table at ``path`` of ``doc``, from its own error."""
    probe = json.loads(json.dumps(doc))
    table = probe
    for p in path:
        table = table.setdefault(p, {})
    table["zz_unknown"] = 1
    with pytest.raises(tlsmc.ScenarioError) as info:
        tlsmc.Scenario.from_dict(probe)
    return re.search(r"allowed here: ([^)]*)\)", str(info.value)).group(1).split(", ")


def _sections(text: str) -> dict[str, str]:
    """The exported text cut at each table header (commented-out headers included)."""
    out: dict[str, str] = {"": ""}
    current = ""
    for line in text.splitlines():
        m = re.match(r"^(?:# )?\[([a-z_.]+)\]$", line)
        if m:
            current = m.group(1)
            out[current] = ""
        out[current] += line + "\n"
    return out


@pytest.mark.parametrize("name", tlsmc.BUILTIN)
def test_export_round_trip_shows_every_key(name):
    sc = tlsmc.builtin(name, **EXPORTS[name])
    text = sc.to_toml()
    back = tlsmc.Scenario.from_toml_string(text, source=f"{name}.toml")
    assert back.to_dict() == sc.to_dict()
    doc = sc.to_dict()
    sections = _sections(text)
    tables = [[], ["plant"], ["loop"], ["initial"], ["reference"], ["sensor"], ["disturbance"]]
    tables += [["disturbance", "poisson"], *(["controller", c] for c in ("proposed", "rltde", "mltde", "pppd"))]
    tables += [["actuator"], ["reference", "start"]]
    if doc["plant"]["model"] in ("two-link", "joint-one"):
        tables += [["plant", "scale"], ["plant", "payload"]]
    elif doc["plant"]["model"] == "urdf":
        tables += [["plant", "payload"]]
    for path in tables:
        if path in ([], ["disturbance"]):
            subtables = {k for k, v in (doc if not path else doc["disturbance"]).items() if isinstance(v, dict)}
            # Optional tables, written commented out; [montecarlo] is described in docs/tuning.md.
            subtables |= {"poisson"} if path else {"actuator", "montecarlo"}
        elif path == ["plant"]:
            subtables = {"scale", "payload", "locked"}
        elif path == ["reference"]:
            subtables = {"start"}
        else:
            subtables = set()
        if path == ["sensor"] and doc["sensor"]["model"] == "ideal":
            probe = {**doc, "sensor": {"model": "encoder", "quantum": 0.001}}
            keys = _allowed(probe, path)
        elif path == ["disturbance", "poisson"]:
            keys = _allowed({**doc, "disturbance": {"poisson": {}}}, path)
        else:
            keys = _allowed(doc, path)
        body = sections[".".join(path)]
        for key in (k for k in keys if k not in subtables):
            assert re.search(rf"(^|[\s#]){key} = ", body, re.M), f"{name}: [{'.'.join(path)}] does not show `{key}`"
    # Every key line, written or commented out, sits under a note giving its meaning, unit and rule.
    lines = text.splitlines()
    for i, line in enumerate(lines):
        if re.match(r"^(# )?[a-z_0-9]+ = ", line) and not lines[i - 1].startswith("#   "):
            assert lines[i - 1].startswith("# "), (name, line)
            assert not re.match(r"^# [a-z_0-9]+ = ", lines[i - 1]), (name, line)


@pytest.mark.parametrize("name", ["sim2", "experiment"])
def test_exported_options_switch_on_when_uncommented(name):
    sc = tlsmc.builtin(name)
    text = "\n".join(
        _UNCOMMENT.sub(r"\1", line) if _UNCOMMENT.match(line) else line for line in sc.to_toml().splitlines()
    )
    text = text.replace("rate = 0.2", "rate = 2.0")  # so that 10 s surely hold a pulse
    on = tlsmc.Scenario.from_toml_string(text, source="on.toml")
    params = on.controller("proposed").params
    assert float(params["boundary_layer"][0]) == 0.2
    assert [float(params[k][0]) for k in ("k0_var_max", "k1_var_max", "k2_var_max")] == [1.0, 15.0, 15.0]
    assert float(on.controller("rltde").params["kc2_max"][0]) == 100.0
    assert float(on.controller("mltde").params["m_bar_max"][0]) == 0.1
    assert len(on.raw.disturbance.pulses) > len(sc.raw.disturbance.pulses)  # the Poisson pulses
    on.run("Proposed")  # and it runs


def test_export_notes_cite_the_model_page():
    text = tlsmc.builtin("sim1").to_toml()
    assert "docs/model.md" in text
    assert "SPEC" not in text
    assert "# nominal inertia M̄ of the TDE, eq. (8) [kg·m²]; per joint, > 0\nm_bar = [0.01, 0.01]" in text
