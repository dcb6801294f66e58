"""``--window`` wherever it is taken (issue 22, item 12's rest): ``-inf``/``inf`` are read as
values, not options, an infinite bound is the run's own (``-inf inf``: the whole run), and a bad
window's error names the good bound, not the rule only."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

import tlsmc._tlsmc as w
from target_peer import free_port

TLSMC = [sys.executable, "-m", "tlsmc.cli"]


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*TLSMC, *args], capture_output=True, text=True, timeout=120, stdin=subprocess.DEVNULL)


def test_tlsmc_run_takes_an_infinite_window_as_the_whole_run(tmp_path):
    p = run("run", "sim1", "--window", "-inf", "inf", "--no-figures", "--out", str(tmp_path))
    assert p.returncode == 0, p.stderr
    assert "over 0-10 s" in p.stdout, p.stdout
    metrics = json.loads((tmp_path / "sim1" / "metrics.json").read_text())
    assert metrics["window_s"] == [0.0, 10.0]


@pytest.mark.parametrize(
    ("window", "said"),
    [
        (("8", "5"), "--window 8 5: END = 5 s is before START = 8 s: must be ≥ 8 s (or inf, the run's end)"),
        (("-1", "3"), "--window -1 3: START = -1 s is before the run: must be ≥ 0 s (or -inf, the run's start)"),
        (("-1e3", "3"), "--window -1000 3: START = -1000 s is before the run"),
    ],
)
def test_tlsmc_run_names_the_good_bound(window, said, tmp_path):
    p = run("run", "sim1", "--window", *window, "--no-figures", "--out", str(tmp_path))
    assert p.returncode == 2, p.stderr
    assert said in p.stderr, p.stderr
    assert "Traceback" not in p.stderr


@pytest.mark.parametrize("spelling", [["--window", "-inf,inf"], ["--window=-inf,inf"]])
@pytest.mark.parametrize("engine", ["python", "rust"])
def test_the_bridge_reads_an_infinite_window_as_a_value(engine, spelling):
    # No target: the run gets as far as waiting for a state, so the window was read and taken.
    p = run("bridge", "--engine", engine, "--udp", f"127.0.0.1:{free_port()}", *spelling, "--duration", "1",
            "--startup-timeout", "0.2")  # fmt: skip
    assert p.returncode == 2, p.stderr
    assert "no valid state from the target" in p.stderr, p.stderr
    assert "warning" not in p.stderr, p.stderr  # the whole run is no window past its end


def test_the_bridge_names_the_good_bound():
    p = run("bridge", "--udp", f"127.0.0.1:{free_port()}", "--window", "8,5")
    assert p.returncode == 2
    assert "END = 5 s is before START = 8 s: must be ≥ 8 s" in p.stderr, p.stderr


def test_the_binding_resolves_infinite_bounds_against_the_run():
    assert w.window_bounds(float("-inf"), float("inf"), 10.0) == (0.0, 10.0)
    # A real-time loop's last step is one period before its end (tlsmc-rt's rule).
    assert w.window_bounds(2.0, float("inf"), 10.0, loop_run=True) == (2.0, 9.999)
    with pytest.raises(w.ParameterError, match=r"window 3,1: END = 1 s is before START = 3 s: must be ≥ 3 s"):
        w.window_bounds(3.0, 1.0, 10.0)
    with pytest.raises(w.ParameterError, match="not NaN"):
        w.window_bounds(float("nan"), 1.0, 10.0)
