"""Shared helpers for the tests: a Python-driven closed loop that mirrors the Rust simulation, and
SIGINT's default disposition for the tests that send it."""

from __future__ import annotations

import inspect
import signal
from collections.abc import Iterator

import numpy as np
import pytest

import tlsmc


def python_loop(sc: tlsmc.Scenario, kind: str, samples: int | None = None) -> dict[str, np.ndarray]:
    """Runs ``kind`` through ``sc`` one sample at a time from Python, with the bindings' sensor,
    reference, disturbance and RK4 plant step, the way docs/model.md §6 says (and the core does)."""
    raw = sc.raw
    ctrl = raw.controller(kind)
    sensor = raw.sensor()
    plant = raw.plant
    dist = raw.disturbance
    ts, sub = raw.ts, raw.substeps
    h = ts / sub
    tau_max = raw.tau_max
    theta, theta_dot = raw.theta0, raw.theta_dot0
    n = raw.samples if samples is None else samples
    out: dict[str, list[np.ndarray]] = {k: [] for k in ("theta", "theta_dot", "e", "tau", "s", *ctrl.gain_names)}
    for k in range(n):
        t = k * ts
        y, y_dot = sensor.measure(theta, theta_dot)
        rd, rd_dot, rd_ddot = raw.reference_at(t)  # the start move (if any), then the sinusoid
        command = ctrl.step(t, y, y_dot, rd, rd_dot, rd_ddot)
        tau = np.clip(command, -tau_max, tau_max)
        if not np.array_equal(tau, command):
            ctrl.set_applied_torque(tau)
        out["theta"].append(theta)
        out["theta_dot"].append(theta_dot)
        out["e"].append(theta - rd)
        out["tau"].append(tau)
        out["s"].append(ctrl.s)
        for g, v in ctrl.gains.items():
            out[g].append(v)
        theta, theta_dot = plant.step(theta, theta_dot, tau, t, h, sub, dist)
    return {k: np.array(v) for k, v in out.items()}


@pytest.fixture(scope="session")
def sim1() -> tlsmc.Scenario:
    return tlsmc.builtin("sim1")


# --- SIGINT, however the suite is started ---------------------------------------------------------
# A shell starts an asynchronous command (`bash scripts/test.sh &` in a script) with SIGINT ignored
# (POSIX, Shell Command Language 2.11); a child inherits that, and Python then installs no
# KeyboardInterrupt handler. A test that sends SIGINT therefore sets the disposition it means.


def sigint_default() -> None:
    """``preexec_fn`` of a child a test sends SIGINT: the default disposition, as in a terminal."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.fixture
def sigint_raises() -> Iterator[None]:
    """SIGINT raises KeyboardInterrupt in this process for the test, whatever it inherited."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


# --- pytest-xdist (scripts/test.sh runs the suite on workers) ---------------------------------------
# The files whose tests run the 1 kHz loops against a target in real time (their tolerances:
# docs/bridge.md, BENCHMARKS.md §4) and test_sigint_ignored.py, which runs some of them again: marked
# `realtime`, and scripts/test.sh runs them in one process after the rest, with no other test
# beside them (on two cores, a loop and its target spinning beside a worker busy with another test
# missed their periods: CI, 2026-12-18); one xdist group as well, so that a plain `pytest -n 2`
# still runs them one at a time on one worker.
REALTIME_FILES = frozenset(
    {
        "test_bridge.py",
        "test_loops.py",
        "test_runs.py",
        "test_cli_parity.py",
        "test_rt_bad_input.py",
        "test_sigint_ignored.py",
        "test_keyed_links.py",
        "test_target_scenario.py",
        "test_loop_arms.py",
        # franky-sim, the robot's clock, beside the Franka link (docs/franka.md)
        "test_fr3_franky_sim.py",
        "test_live.py",  # the live view (--foxglove) against a target
        "test_franka_link.py",
        "test_ros2_bag_cli.py",
        "test_ros2_link.py",
    }
)


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        # Every test whose code says SIGINT is marked `sigint`: test_sigint_ignored.py runs them all
        # again from a background job, so a new one cannot forget the disposition unnoticed.
        fn = getattr(item, "function", None)
        if fn is not None and "SIGINT" in inspect.getsource(fn):
            item.add_marker(pytest.mark.sigint)
        if item.path.name in REALTIME_FILES:
            item.add_marker(pytest.mark.realtime)
            item.add_marker(pytest.mark.xdist_group("realtime"))
        elif item.path.name == "test_reproduce.py":
            # Its module fixture runs `tlsmc reproduce` (67 s and 88 s under load, BENCHMARKS.md §20):
            # once, on one worker, not once per worker.
            item.add_marker(pytest.mark.xdist_group("reproduce"))
