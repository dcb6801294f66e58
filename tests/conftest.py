"""Shared helpers for the tests: a Python-driven closed loop that mirrors the Rust simulation."""

from __future__ import annotations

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
