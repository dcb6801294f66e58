"""The Ray engine (python/tlsmc/engine_ray.py) against a real local Ray head on 127.0.0.1 with 2
CPUs, started and stopped by this module: a 2000-run Monte Carlo equals the local engine."""

import os
import socket

import numpy as np
import pytest

import tlsmc
from tlsmc.batch import METRIC_NAMES
from tlsmc.montecarlo import montecarlo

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


def test_an_address_that_does_not_answer_is_refused_before_any_run():
    from tlsmc.engine_ray import _check_address

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    # Nothing listens on the port just released.
    with pytest.raises(tlsmc.ParameterError, match="no Ray cluster answers"):
        _check_address(f"127.0.0.1:{port}")
    with pytest.raises(tlsmc.ParameterError, match="HOST:PORT"):
        _check_address("nowhere")
    with pytest.raises(tlsmc.ParameterError, match="records"):
        tlsmc.run_batch([(tlsmc.sim1(), "PPPD")], engine="ray", keep="records")
