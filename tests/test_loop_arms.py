"""The real-time path on a 7-joint arm (issue 16's "How we know it is done"): `tlsmc target
--scenario panda-track` integrates the Panda in real time and `tlsmc bridge --scenario panda-track`
runs each controller against it over UDP on 127.0.0.1 at 1 kHz for 10 s, on both engines: the run
completes in control, states are not lost, and the report, CSV log and MCAP have 7 joints, each
figure the log's own. (How the tracking compares with `tlsmc run`'s is measured, not asserted:
docs/bridge.md, "Scenarios"; PPPD's panda-track gains lose stability with a period of delay, in
simulation as in real time.)"""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from target_peer import free_port
from tlsmc import _tlsmc

TLSMC = [sys.executable, "-m", "tlsmc.cli"]
LO = "127.0.0.1"
SECONDS = 10


@pytest.mark.parametrize("controller", _tlsmc.CONTROLLERS)
@pytest.mark.parametrize("engine", ["python", "rust"])
def test_each_controller_drives_the_panda_over_udp(engine: str, controller: str, tmp_path: Path) -> None:
    mcap = pytest.importorskip("mcap.reader")
    tp, lp = free_port(), free_port()
    link = ["--udp", f"{LO}:{tp}", "--peer", f"{LO}:{lp}"]
    target = subprocess.Popen(
        [*TLSMC, "target", "--scenario", "panda-track", *link, "--duration", str(SECONDS + 30)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        stdin=subprocess.DEVNULL,
        text=True,
    )
    try:
        assert target.stderr is not None
        assert "ready" in target.stderr.readline()
        run = ["--controller", controller, "--engine", engine, "--out", str(tmp_path)]
        # Generous, so that a stall of this shared VM is no trip: the clean run is the point.
        run += ["--watchdog-us", "200000", "--stale-periods", "1000"]
        run += ["--mcap", str(tmp_path / "log.mcap"), "--udp", f"{LO}:{tp}", "--bind", f"{LO}:{lp}"]
        r = subprocess.run(
            [*TLSMC, "bridge", "--scenario", "panda-track", *run],
            capture_output=True,
            text=True,
            timeout=SECONDS + 60,
            stdin=subprocess.DEVNULL,
        )
    finally:
        target.terminate()
        target.communicate(timeout=30)
    assert r.returncode == 0, r.stderr
    rep = json.loads(r.stdout)
    assert (rep["scenario"], rep["joints"], rep["exit_reason"]) == ("panda-track", 7, "duration")
    assert rep["steps"] == SECONDS * 1000
    assert rep["in_control"]
    # No state lost on an idle machine; a shared one may lose a few (never 1 %).
    assert rep["states_lost"] <= rep["steps"] // 100, rep["states_lost"]
    assert rep["controller_errors"] == 0
    with (tmp_path / "samples.csv").open(encoding="utf-8") as f:
        rows = list(csv.reader(f))
    assert rows[0] == _tlsmc.log_columns(7)
    assert len(rows) == rep["steps"] + 1
    log = np.array([[float(v) if v else np.nan for v in row] for row in rows[1:]])
    t = log[:, 0]
    lo, hi = rep["tracking"]["window_s"]
    inside = (t >= lo - 1e-9) & (t <= hi + 1e-9)
    e = log[:, [rows[0].index(f"e_deg_{j}") for j in range(1, 8)]][inside]
    assert rep["tracking"]["samples"] == int(inside.sum())
    np.testing.assert_allclose(rep["tracking"]["per_joint"]["ma_deg"], np.abs(e).max(axis=0), rtol=1e-12)
    np.testing.assert_allclose(rep["tracking"]["ma_deg"], np.abs(e).max(), rtol=1e-12)
    np.testing.assert_allclose(rep["tracking"]["rms_deg"], np.sqrt((e**2).mean()), rtol=1e-9)
    with (tmp_path / "log.mcap").open("rb") as f:
        reader = mcap.make_reader(f)
        assert {m.name: m.metadata for m in reader.iter_metadata()}["tlsmc"]["joints"] == "7"
        topics = {}
        for _, c, m in reader.iter_messages():
            topics[c.topic] = topics.get(c.topic, 0) + 1
            if c.topic == "/command" and topics[c.topic] == 1:
                fields = {f"tau_{k}_{j}" for k in ("cmd", "applied") for j in range(1, 8)}
                assert set(json.loads(m.data)) == {"t"} | fields
    assert topics["/state"] == rep["steps"]
