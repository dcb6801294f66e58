"""The Ray engine (python/tlsmc/study/engine_ray.py) against a real local Ray head on 127.0.0.1 with 2
CPUs, started and stopped by this module: a 2000-run Monte Carlo equals the local engine, and so
do records; an address that does not answer is refused before any run."""

import os
import socket

import numpy as np
import pytest

import tlsmc
from tlsmc.cli import main
from tlsmc.study.batch import METRIC_NAMES
from tlsmc.study.montecarlo import montecarlo

os.environ["RAY_USAGE_STATS_ENABLED"] = "0"
ray = pytest.importorskip("ray")

SMALL = """
name = "ray-small"
[plant]
model = "two-link"
[loop]
duration = 0.2
tau_max = 200.0
[initial]
theta = [0.1, 0.4]
[reference]
amplitude = [0.6, 0.5]
omega = [1.5707963267948966, 1.5707963267948966]
phase = [0.0, 1.5707963267948966]
[montecarlo]
window = [0.0, 0.2]
mass = [0.8, 1.2]
friction = [0.5, 1.5]
delay = [0, 2]
noise_theta = [0.0, 1e-4]
"""


@pytest.fixture(scope="module")
def head():
    ray.init(num_cpus=2, include_dashboard=False, _node_ip_address="127.0.0.1", log_to_driver=False)
    try:
        yield
    finally:
        ray.shutdown()


def test_a_2000_run_monte_carlo_on_ray_equals_the_local_engine(head):
    sc = tlsmc.Scenario.from_toml_string(SMALL)
    local = montecarlo(sc, runs=500, seed=7, progress=False)
    remote = montecarlo(sc, runs=500, seed=7, progress=False, engine="ray")
    assert len(local.table) == len(remote.table) == 2000
    assert remote.table["controller"] == local.table["controller"]
    assert remote.table["error"] == local.table["error"]
    for m in METRIC_NAMES:
        np.testing.assert_array_equal(remote.table[m], local.table[m], err_msg=m)
    assert remote.summary == local.summary


def test_records_on_ray_equal_the_local_engines(head):
    from tlsmc.study.engine_ray import CHUNK_RECORDS

    sc = tlsmc.Scenario.from_toml_string(SMALL)
    runs = [
        (sc, c, {"plant.scale.mass": m, "sensor.delay": d})
        for m in (0.8, 0.9, 1.0, 1.1, 1.2)
        for d in (0, 2)
        for c in tlsmc.CONTROLLERS
    ]
    # A 3 N·m actuator: saturated most of the time, so the records' torque metrics use its limit.
    tight = tlsmc.Scenario.from_toml_string(SMALL.replace("tau_max = 200.0", "tau_max = 3.0"))
    runs += [(tight, c) for c in tlsmc.CONTROLLERS]
    runs += [
        (sc, "PPPD", {"tau_max": 50.0}),  # the controller's own output limit, not the actuator's
        (sc, "Proposed", {"k0_bar": 2.5, "controller.proposed.eta1": 1.0}),  # the run's own gains
        (sc, "PPPD", {"plant.scale.mass": -1.0}),  # refused: an error row, no record
        (sc, "MLTDE", {"k0": 1e12, "plant.scale.mass": 0.01}),  # fails mid-run: a partial record
    ]
    assert len(runs) > 2 * CHUNK_RECORDS  # several tasks
    local = tlsmc.run_batch(runs, keep="records", window=(0.0, 0.2), progress=False)
    remote = tlsmc.run_batch(runs, keep="records", window=(0.0, 0.2), progress=False, engine="ray")
    assert remote.columns["error"] == local.columns["error"]
    assert local.records is not None
    assert remote.records is not None
    assert len(remote.records) == len(local.records) == len(runs)
    assert remote.records[-2] is None
    assert local.records[-2] is None
    for i, (a, b) in enumerate(zip(local.records, remote.records, strict=True)):
        if a is None:
            assert b is None, i
            continue
        assert b is not None, i
        assert (b.controller, b.joints, b.gain_names, b.scenario) == (a.controller, a.joints, a.gain_names, a.scenario)
        for name in ("t", *tlsmc._tlsmc.SIGNALS[1:]):
            np.testing.assert_array_equal(getattr(b, name), getattr(a, name), err_msg=f"run {i}: {name}")
        for g in a.gain_names:
            np.testing.assert_array_equal(b.gains[g], a.gains[g], err_msg=f"run {i}: {g}")
        if local.ok[i]:
            ma, mb = a.metrics((0.0, 0.2)), b.metrics((0.0, 0.2))
            for m in METRIC_NAMES:
                np.testing.assert_array_equal(getattr(mb, m), getattr(ma, m), err_msg=f"run {i}: {m}")
                np.testing.assert_array_equal(getattr(ma, m), local[m][i], err_msg=f"run {i}: {m}")
    assert (local["saturation"][40:44] > 0.5).all()
    assert len(local.records[-1]) > 0  # the failed run kept its samples
    for m in METRIC_NAMES:
        np.testing.assert_array_equal(remote[m], local[m], err_msg=m)


def _dead_address() -> str:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    # Nothing listens on the port just released.
    return f"127.0.0.1:{port}"


def test_an_address_that_does_not_answer_is_refused_before_any_run(head, tmp_path, capsys):
    from tlsmc.study.engine_ray import _check_address
    from tlsmc.study.tune import tune

    dead = _dead_address()
    with pytest.raises(tlsmc.ParameterError, match="no Ray cluster answers"):
        _check_address(dead)
    with pytest.raises(tlsmc.ParameterError, match="HOST:PORT"):
        _check_address("nowhere")
    sc = tlsmc.Scenario.from_toml_string(SMALL)
    calls: list[int] = []
    # Even with Ray initialised here (the head), a given address must answer; nothing runs.
    with pytest.raises(tlsmc.ParameterError, match=r"parameter `address` = '127\.0\.0\.1:\d+': no Ray cluster answers"):
        tlsmc.run_batch([(sc, "PPPD")] * 3, engine="ray", address=dead, progress=lambda d, t: calls.append(d))
    assert calls == []
    with pytest.raises(tlsmc.ParameterError, match="no Ray cluster answers"):
        montecarlo(sc, runs=3, engine="ray", address=dead, progress=False)
    pytest.importorskip("optuna")
    with pytest.raises(tlsmc.ParameterError, match="no Ray cluster answers"):
        tune(sc, controllers=["PPPD"], trials=2, engine="ray", address=dead)
    path = tmp_path / "small.toml"
    path.write_text(SMALL)
    out = tmp_path / "out"
    code = main(["montecarlo", str(path), "--runs", "3", "--engine", "ray", "--address", dead, "--out", str(out)])
    assert code != 0
    assert "no Ray cluster answers" in capsys.readouterr().err
    assert not out.exists()
