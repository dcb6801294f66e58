"""Side-by-side timings of the Rust core behind Python and the same work in plain NumPy.

Measures, in one run, and prints as JSON:
  - the Python per-call cost of one proposed-controller step (`Proposed.step`, 2 joints),
  - the same step written here in plain NumPy from docs/model.md §4 (not imported from tlsmc),
  - a whole `sim1` (10 s, 10 000 samples, RK4 ×5 per sample) of the proposed controller through
    the Rust core, and
  - the same `sim1` as a NumPy loop written here from docs/model.md §2, §4 and §6,
and the ratios. Goals: ≤ 1.5 µs per step call; the Rust sim1 ≥ 1000× faster than the NumPy loop.
The NumPy loop's result is also compared with the Rust run, so the two do the same work.

Run: python benches/compare.py [--quick]

Measured (2-core shared machine, Python 3.11.7, NumPy 2.4.6, release build of the extension):
  2026-12-13 ~07:05 step call 0.64 µs (NumPy step 26.9 µs, 42×); sim1 Rust 5.6 ms, NumPy loop 2.71 s, 482×.
  2026-12-13 08:16  step call 0.66 µs (NumPy step 26.5 µs, 40×); sim1 Rust 4.9 ms, NumPy loop 2.42 s, 490×
              (goal 1000× not met: the sampled-data protocol's 50 000 sequential RK4 steps of the 2-DOF arm
              alone take ~3.5 ms); NumPy loop and Rust agree to 8.3e-5 rad in e. See BENCHMARKS.md §2.
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import sys
import time

import numpy as np

import tlsmc


# --- docs/model.md §4: the proposed controller, plain NumPy ------------------------------------------------
class NumpyProposed:
    """docs/model.md §4 with Table 2 defaults for the 2-DOF arm (explicit Euler adaptation after the torque)."""

    def __init__(self, ts: float = 1e-3, tau_max: float = 200.0) -> None:
        self.m_bar = np.array([0.01, 0.01])
        self.k0_bar, self.k1_bar, self.k2_bar = np.full(2, 5.0), np.full(2, 30.0), np.full(2, 5.0)
        self.eta0, self.eta1, self.eta2 = np.full(2, 0.02), np.full(2, 5.0), np.full(2, 35.0)
        self.xi_s, self.xi_e, self.xi_0 = np.array([1500.0, 500.0]), np.full(2, 5.0), np.full(2, 0.5)
        self.r1, self.r2 = 5 / 3, 1 / 3
        self.ts, self.tau_max = ts, np.full(2, tau_max)
        self.k0v, self.k1v, self.k2v = np.zeros(2), np.zeros(2), np.zeros(2)
        self.tau_prev = np.zeros(2)
        self.theta_dot_prev: np.ndarray | None = None

    def step(self, t, theta, theta_dot, theta_d, theta_d_dot, theta_d_ddot) -> np.ndarray:
        acc = np.zeros(2) if self.theta_dot_prev is None else (theta_dot - self.theta_dot_prev) / self.ts
        e, e_dot = theta - theta_d, theta_dot - theta_d_dot
        abs_e = np.abs(e)
        sig = np.sign(e) * abs_e**self.r1
        e_pow = abs_e ** (self.r1 - 1)
        K0 = self.k0_bar + self.k0v**2
        K1, K2 = self.k1_bar + self.k1v, self.k2_bar + self.k2v
        s = e_dot + K0 * (e + sig)
        abs_s = np.abs(s)
        v_hat = acc - self.tau_prev / self.m_bar
        dk0v = -self.eta0 * self.k0v + self.xi_e * e_pow - self.xi_0 * abs_s
        dK0 = 2 * self.k0v * dk0v
        sw = np.sign(s)
        tau_mod = (
            -v_hat
            + theta_d_ddot
            - K0 * (1 + self.r1 * e_pow) * e_dot
            - dK0 * (e + sig)
            - (e * K0 - e * e * self.k0v * self.xi_0 * sw) * abs_s ** (1 - self.r2)
        )
        tau = np.clip(self.m_bar * (tau_mod - K1 * s - K2 * sw), -self.tau_max, self.tau_max)
        self.k0v = self.k0v + self.ts * dk0v
        self.k1v = self.k1v + self.ts * (-self.eta1 * self.k1v + self.xi_s * abs_s ** (1 + self.r2))
        self.k2v = self.k2v + self.ts * (-self.eta2 * self.k2v + self.xi_s * abs_s**self.r2)
        self.tau_prev = tau
        self.theta_dot_prev = theta_dot
        return tau


# --- docs/model.md §2: the 2-DOF arm, plain NumPy -----------------------------------------------------------
L1, L2, M1, M2, A1, A2, G = 0.2, 0.1, 10.0, 5.0, 50.0, 50.0, 9.81


def arm_accel(theta: np.ndarray, w: np.ndarray, tau: np.ndarray) -> np.ndarray:
    c2, s2 = math.cos(theta[1]), math.sin(theta[1])
    m22 = M2 * L2 * L2
    m12 = m22 + L1 * L2 * M2 * c2
    m11 = m22 + 2 * L1 * L2 * M2 * c2 + (M1 + M2) * L1 * L1
    h = M2 * L1 * L2 * s2
    c12 = math.cos(theta[0] + theta[1])
    bias = np.array(
        [
            -h * w[1] * (w[1] + 2 * w[0]) + M2 * L2 * G * c12 + (M1 + M2) * L1 * G * math.cos(theta[0]) + A1 * w[0],
            h * w[0] * w[0] + M2 * L2 * G * c12 + A2 * w[1],
        ]
    )
    return np.linalg.solve(np.array([[m11, m12], [m12, m22]]), tau - bias)


def numpy_sim1(duration: float = 10.0) -> np.ndarray:
    """docs/model.md §6/§7 sim1 with the NumPy controller and RK4 plant; returns the error rows."""
    ts, sub = 1e-3, 5
    h = ts / sub
    ctrl = NumpyProposed()
    theta, w = np.array([0.1, 0.4]), np.zeros(2)
    amp, omega, phase = np.array([0.6, 0.5]), 0.5 * math.pi, np.array([0.0, 0.5 * math.pi])
    n = round(duration / ts)
    errors = np.empty((n, 2))
    for k in range(n):
        t = k * ts
        arg = omega * t + phase
        td, tdd, tddd = amp * np.sin(arg), amp * omega * np.cos(arg), -amp * omega * omega * np.sin(arg)
        tau = ctrl.step(t, theta, w, td, tdd, tddd)
        errors[k] = theta - td
        for _ in range(sub):
            k1v, k1a = w, arm_accel(theta, w, tau)
            k2v = w + 0.5 * h * k1a
            k2a = arm_accel(theta + 0.5 * h * k1v, k2v, tau)
            k3v = w + 0.5 * h * k2a
            k3a = arm_accel(theta + 0.5 * h * k2v, k3v, tau)
            k4v = w + h * k3a
            k4a = arm_accel(theta + h * k3v, k4v, tau)
            theta = theta + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
            w = w + h / 6 * (k1a + 2 * k2a + 2 * k3a + k4a)
    return errors


def per_call(fn, calls: int, repeats: int) -> float:
    """Best-of-`repeats` seconds per call of `fn(k)` over `calls` calls."""
    best = math.inf
    for r in range(repeats):
        # Time keeps increasing across repeats, as a controller requires.
        ks = range(r * calls, (r + 1) * calls)
        start = time.perf_counter()
        for k in ks:
            fn(k)
        best = min(best, (time.perf_counter() - start) / calls)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repetitions (for a smoke test)")
    args = ap.parse_args()
    calls, repeats = (20_000, 3) if args.quick else (200_000, 5)

    theta, z = np.array([0.1, 0.4]), np.zeros(2)
    rust_ctrl = tlsmc.Proposed()
    numpy_ctrl = NumpyProposed()
    rust_step = per_call(lambda k: rust_ctrl.step(k * 1e-3, theta, z, z, z, z), calls, repeats)
    numpy_step = per_call(lambda k: numpy_ctrl.step(k * 1e-3, theta, z, z, z, z), calls // 10, repeats)
    empty_loop = per_call(lambda k: None, calls, repeats)

    sc = tlsmc.builtin("sim1")
    rust_runs = []
    for _ in range(3 if args.quick else 10):
        start = time.perf_counter()
        record = sc.raw.run("Proposed")
        rust_runs.append(time.perf_counter() - start)
    start = time.perf_counter()
    result = sc.run("Proposed")
    rust_with_arrays = time.perf_counter() - start

    np_duration = 1.0 if args.quick else 10.0
    start = time.perf_counter()
    np_errors = numpy_sim1(np_duration)
    numpy_sim = (time.perf_counter() - start) * (10.0 / np_duration)
    n = len(np_errors)
    agreement = float(np.max(np.abs(np_errors - result.e[:n])))

    rust_sim = min(rust_runs)
    out = {
        "machine": {"python": sys.version.split()[0], "numpy": np.__version__, "platform": platform.platform()},
        "step_call_us": {
            "rust_via_python": rust_step * 1e6,
            "numpy": numpy_step * 1e6,
            "empty_python_loop": empty_loop * 1e6,
            "numpy_over_rust": numpy_step / rust_step,
            "goal_rust_via_python_at_most": 1.5,
        },
        "sim1_s": {
            "rust_core": rust_sim,
            "rust_core_plus_numpy_arrays": rust_with_arrays,
            "numpy_loop": numpy_sim,
            "numpy_loop_measured_over_s": np_duration,
            "numpy_over_rust": numpy_sim / rust_sim,
            "goal_numpy_over_rust_at_least": 1000,
            "samples": len(record),
        },
        "numpy_loop_vs_rust_max_abs_error_difference_rad": agreement,
        "goals_met": {"step_call": rust_step * 1e6 <= 1.5, "sim1_speedup": numpy_sim / rust_sim >= 1000},
    }
    json.dump(out, sys.stdout, indent=2)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
