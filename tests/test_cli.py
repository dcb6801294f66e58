"""The `tlsmc` command end to end (tlsmc.cli, tlsmc.reproduce)."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import time

import numpy as np
import pytest

import tlsmc
from tlsmc.cli import SUBCOMMANDS, build_parser, main
from tlsmc.reproduce import FIGURES, PAPER_TABLE3, _fig_builders

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def reproduced(tmp_path_factory):
    out = tmp_path_factory.mktemp("repro")
    start = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, "-m", "tlsmc.cli", "reproduce", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    return out, proc, time.perf_counter() - start


def test_reproduce_prints_table_3_beside_the_paper(reproduced):
    _, proc, elapsed = reproduced
    assert proc.returncode == 0, proc.stderr
    assert elapsed < 60
    text = proc.stdout
    for run in ("sim1", "sim2", "experiment"):
        assert f"\n{run} " in text
    # Every paper value appears, formatted, beside ours.
    for run, by_ctrl in PAPER_TABLE3.items():
        for c, v in by_ctrl.items():
            for x in v["ma_deg"] + v["rms_deg"]:
                assert f"{x:.4f} (" in text, (run, c, x)
    # Table 3 on Table 2 gains, then on the equal-effort gains (tlsmc/tuned/).
    assert text.count("ranking agrees with the paper in") == 6
    assert "Equal tuning effort" in text
    assert "tlsmc reproduce: done" in proc.stderr  # the progress bar


def test_reproduce_writes_table3_json(reproduced):
    out, _, _ = reproduced
    doc = json.loads((out / "table3.json").read_text())
    assert set(doc) == {"sim1", "sim2", "experiment"}
    for run, joints in (("sim1", 2), ("sim2", 2), ("experiment", 1)):
        assert set(doc[run]) == set(tlsmc.CONTROLLERS)
        for c, v in doc[run].items():
            assert set(v) == {"ma_deg", "rms_deg"}, (run, c)
            assert len(v["ma_deg"]) == len(v["rms_deg"]) == joints
            assert all(isinstance(x, float) and x >= 0 for x in v["ma_deg"] + v["rms_deg"])
    # The JSON is the same numbers a direct run gives.
    m = tlsmc.builtin("sim1").run("Proposed").metrics()
    assert doc["sim1"]["Proposed"]["ma_deg"] == [float(x) for x in m.ma_deg]


def test_reproduce_writes_every_figure(reproduced):
    out, _, _ = reproduced
    assert [name for name, _ in FIGURES] == [name for name, _, _ in _fig_builders()]
    for name, _ in FIGURES:
        data = (out / name).read_bytes()
        assert data[:8] == PNG, name
        assert len(data) > 10_000, name


def test_export_then_run(tmp_path, capsys):
    toml = tmp_path / "sim2.toml"
    assert main(["export", "sim2", "--out", str(toml)]) == 0
    assert tlsmc.load(toml).to_dict() == tlsmc.builtin("sim2").to_dict()
    out = tmp_path / "out"
    assert (
        main(["run", str(toml), "--out", str(out), "--controller", "proposed", "--controller", "RLTDE", "--csv"]) == 0
    )
    captured = capsys.readouterr()
    text = captured.out
    assert "tlsmc run sim2: done (3/3)" in captured.err
    assert "sim2: 2 joints, 10.0 s" in text
    assert "Proposed" in text
    assert "RLTDE" in text
    metrics = json.loads((out / "metrics.json").read_text())
    assert set(metrics["sim2"]) == {"Proposed", "RLTDE"}
    direct = tlsmc.builtin("sim2").run("Proposed").metrics()
    assert metrics["sim2"]["Proposed"]["rms_deg"] == [float(x) for x in direct.rms_deg]
    for stem in ("sim2_Proposed", "sim2_RLTDE"):
        assert (out / f"{stem}.png").read_bytes()[:8] == PNG
        assert (out / f"{stem}.csv").stat().st_size > 0
        with np.load(out / f"{stem}.npz") as f:
            assert f["tau"].shape == (10_000, 2)
    assert (out / "sim2_errors.png").read_bytes()[:8] == PNG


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
