"""Side-by-side measurements of tlsmc.run_batch (issue 9), in one run, printed as JSON:

  scaling   run_batch on every core against one core (goal >= 1.8x on 2 cores);
  overhead  per-run cost of run_batch(workers=1) against a lone Scenario.run (goal <= 5 %);
  numba     run_batch against a Numba `prange` BASELINE of the same sim1 batch (PPPD on the 2-DOF
            arm, masses scaled per run), written here from docs/model.md §2, §5 and §6 — the best a Python
            user could write without tlsmc (goal: run_batch >= 2x its runs per second);
  ray       the Ray engine against the local engine at 10 000 runs (goal <= 10 % overhead);
  memory    peak resident memory of a 10^6-run metrics-only batch, in a fresh process (< 1 GiB).

Run: python benches/batch_bench.py [--quick] [--only scaling,overhead,numba,ray,memory]
Needs the `bench` extra (numba, ray) for the numba and ray sections.

The machine is shared (2 cores; other sessions build and test on it at the same time): figures
are noisy, report ratios measured side by side in one run.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import resource
import subprocess
import sys
import time
from typing import Any

import numpy as np

import tlsmc
from tlsmc import _tlsmc


def _best(f: Any, repeats: int) -> float:
    return _timed(f, repeats)[0]


def _timed(f: Any, repeats: int) -> tuple[float, float]:
    """Best wall time of `repeats` calls, and the CPU time (every thread) of that call. On a
    machine other sessions load, CPU time shows the work done; wall time what a user waits."""
    best, cpu = math.inf, math.inf
    for _ in range(repeats):
        t, c = time.perf_counter(), time.process_time()
        f()
        wall = time.perf_counter() - t
        if wall < best:
            best, cpu = wall, time.process_time() - c
    return best, cpu


def _paired(a: Any, b: Any, rounds: int) -> dict[str, Any]:
    """``a`` against ``b`` in alternating rounds (``a`` first in even rounds, ``b`` in odd ones), so
    that a machine that slows down or speeds up during the run weighs on both alike. Per round the
    wall-time ratio a/b and the CPU-time ratio; their median and range, and best against best."""
    walls: dict[str, list[float]] = {"a": [], "b": []}
    cpus: dict[str, list[float]] = {"a": [], "b": []}
    for r in range(rounds):
        for name in ("a", "b") if r % 2 == 0 else ("b", "a"):
            wall, cpu = _timed(a if name == "a" else b, 1)
            walls[name].append(wall)
            cpus[name].append(cpu)
    ratio = [x / y for x, y in zip(walls["a"], walls["b"], strict=True)]
    cpu_ratio = [x / y for x, y in zip(cpus["a"], cpus["b"], strict=True)]
    return {
        "rounds": rounds,
        "ratio_median": float(np.median(ratio)),
        "ratio_range": [min(ratio), max(ratio)],
        "ratio_best_vs_best": min(walls["a"]) / min(walls["b"]),
        "cpu_ratio_median": float(np.median(cpu_ratio)),
        "a_best_s": min(walls["a"]),
        "b_best_s": min(walls["b"]),
    }


def scaling(quick: bool) -> dict[str, Any]:
    s = tlsmc.sim1()
    n, rounds = (16, 2) if quick else (80, 7)
    runs = [(s, c, {"plant.scale.mass": 0.8 + 0.4 * i / n}) for i in range(n) for c in ("PPPD", "Proposed")]
    pair = _paired(
        lambda: tlsmc.run_batch(runs, workers=1, progress=False), lambda: tlsmc.run_batch(runs, progress=False), rounds
    )
    return {
        "runs": len(runs),
        "cores": os.cpu_count(),
        "one_core_s": pair["a_best_s"],
        "all_cores_s": pair["b_best_s"],
        # One core's time over every core's: per alternating round, then best against best.
        "speedup": pair["ratio_median"],
        "speedup_range": pair["ratio_range"],
        "speedup_best_vs_best": pair["ratio_best_vs_best"],
        # CPU time of all cores over one core's for the same runs: > 1 is what running side by side costs.
        "cpu_all_over_one": 1.0 / pair["cpu_ratio_median"],
        "rounds": rounds,
        "goal": ">= 1.8",
    }


def overhead(quick: bool) -> dict[str, Any]:
    """Per-run cost of run_batch(workers=1) against lone runs. `keep="records"` returns a
    tlsmc.Result per run, as the public `Scenario.run` does; `s.raw.run` (the bare Rust record,
    no Result) is shown beside it. The lone runs keep their results alive, as a batch does."""
    s = tlsmc.sim1()
    k = 5 if quick else 20
    lone_raw, lone_raw_cpu = _timed(lambda: [s.raw.run("Proposed") for _ in range(k)], 3)
    lone, lone_cpu = _timed(lambda: [s.run("Proposed", progress=False) for _ in range(k)], 3)
    batch, batch_cpu = _timed(lambda: tlsmc.run_batch([(s, "Proposed")] * k, workers=1, progress=False), 3)
    rec, rec_cpu = _timed(lambda: tlsmc.run_batch([(s, "Proposed")] * k, workers=1, keep="records", progress=False), 3)
    return {
        "lone_raw_run_ms": 1e3 * lone_raw / k,
        "lone_run_ms": 1e3 * lone / k,
        "batch_metrics_per_run_ms": 1e3 * batch / k,
        "batch_records_per_run_ms": 1e3 * rec / k,
        "overhead_metrics": batch / lone - 1.0,
        "overhead_records": rec / lone - 1.0,
        "overhead_records_vs_raw_run": rec / lone_raw - 1.0,
        "cpu_overhead_metrics": batch_cpu / lone_cpu - 1.0,
        "cpu_overhead_records": rec_cpu / lone_cpu - 1.0,
        "cpu_overhead_records_vs_raw_run": rec_cpu / lone_raw_cpu - 1.0,
        "goal": "<= 0.05",
    }


# --- BASELINE: the sim1 batch of PPPD in Numba, from docs/model.md §2 (plant), §5 (PPPD), §6 (loop) -------
def _numba_batch() -> Any:
    import numba

    # error_model="numpy": no zero-division check on every `/` (what a user tuning Numba sets;
    # no division here can be by zero). fastmath stays off: it would reorder the arithmetic.
    @numba.njit(cache=False, fastmath=False, error_model="numpy")
    def accel(th1, th2, w1, w2, tau1, tau2, m1, m2):  # type: ignore[no-untyped-def]
        l1, l2, a1, a2, g = 0.2, 0.1, 50.0, 50.0, 9.81
        c1, s2, c2 = math.cos(th1), math.sin(th2), math.cos(th2)
        c12 = math.cos(th1 + th2)
        m22 = m2 * l2 * l2
        m12 = m22 + l1 * l2 * m2 * c2
        m11 = m22 + 2.0 * l1 * l2 * m2 * c2 + (m1 + m2) * l1 * l1
        h = m2 * l1 * l2 * s2
        b1 = -h * w2 * (w2 + 2.0 * w1) + m2 * l2 * g * c12 + (m1 + m2) * l1 * g * c1 + a1 * w1
        b2 = h * w1 * w1 + m2 * l2 * g * c12 + a2 * w2
        r1, r2 = tau1 - b1, tau2 - b2
        inv = 1.0 / (m11 * m22 - m12 * m12)
        return (m22 * r1 - m12 * r2) * inv, (m11 * r2 - m12 * r1) * inv

    @numba.njit(parallel=True, error_model="numpy")
    def run(mass_scale, n, lo, hi):  # type: ignore[no-untyped-def]
        n_runs = mass_scale.size
        rms = np.zeros((n_runs, 2))
        ts, sub = 1e-3, 5
        h = ts / sub
        amp = np.array([0.6, 0.5])
        omega = 0.5 * math.pi
        phase = np.array([0.0, 0.5 * math.pi])
        rho0, rho_inf, gamma, kappa = math.radians(60.0), math.radians(0.287), 5.0, 1.0
        kv, kp, keps = np.array([5.0, 5.0]), np.array([100.0, 100.0]), np.array([5.0, 1.0])
        margin, tau_max = 0.001, 200.0
        for r in numba.prange(n_runs):
            m1, m2 = 10.0 * mass_scale[r], 5.0 * mass_scale[r]
            th = np.array([0.1, 0.4])
            w = np.zeros(2)
            pos = np.ones(2, dtype=np.bool_)
            sq = np.zeros(2)
            count = 0
            tau = np.zeros(2)
            for k in range(n):
                t = k * ts
                rho = (rho0 - rho_inf) * math.exp(-gamma * t) + rho_inf
                for i in range(2):
                    e = th[i] - amp[i] * math.sin(omega * t + phase[i])
                    ed = w[i] - amp[i] * omega * math.cos(omega * t + phase[i])
                    if k == 0:
                        pos[i] = e >= 0.0
                    if pos[i]:
                        x = min(max(e / rho, -kappa + margin), 1.0 - margin)
                        eps = math.log((kappa + x) / (kappa - kappa * x))
                        deps = (1.0 + kappa) / (rho * (kappa + x) * (1.0 - x))
                    else:
                        x = min(max(e / rho, -1.0 + margin), kappa - margin)
                        eps = math.log((kappa + kappa * x) / (kappa - x))
                        deps = (1.0 + kappa) / (rho * (1.0 + x) * (kappa - x))
                    tau[i] = min(max(-kv[i] * ed - kp[i] * e - keps[i] * deps * eps, -tau_max), tau_max)
                    if lo - 1e-8 <= t <= hi + 1e-8:
                        sq[i] += e * e
                if lo - 1e-8 <= t <= hi + 1e-8:
                    count += 1
                for _ in range(sub):
                    t0, t1, v0, v1 = th[0], th[1], w[0], w[1]
                    a10, a11 = accel(t0, t1, v0, v1, tau[0], tau[1], m1, m2)
                    k2v0, k2v1 = v0 + 0.5 * h * a10, v1 + 0.5 * h * a11
                    a20, a21 = accel(t0 + 0.5 * h * v0, t1 + 0.5 * h * v1, k2v0, k2v1, tau[0], tau[1], m1, m2)
                    k3v0, k3v1 = v0 + 0.5 * h * a20, v1 + 0.5 * h * a21
                    a30, a31 = accel(t0 + 0.5 * h * k2v0, t1 + 0.5 * h * k2v1, k3v0, k3v1, tau[0], tau[1], m1, m2)
                    k4v0, k4v1 = v0 + h * a30, v1 + h * a31
                    a40, a41 = accel(t0 + h * k3v0, t1 + h * k3v1, k4v0, k4v1, tau[0], tau[1], m1, m2)
                    th[0] = t0 + h / 6.0 * (v0 + 2.0 * k2v0 + 2.0 * k3v0 + k4v0)
                    th[1] = t1 + h / 6.0 * (v1 + 2.0 * k2v1 + 2.0 * k3v1 + k4v1)
                    w[0] = v0 + h / 6.0 * (a10 + 2.0 * a20 + 2.0 * a30 + a40)
                    w[1] = v1 + h / 6.0 * (a11 + 2.0 * a21 + 2.0 * a31 + a41)
            for i in range(2):
                rms[r, i] = math.degrees(math.sqrt(sq[i] / count))
        return rms

    return run


def numba_baseline(quick: bool) -> dict[str, Any]:
    try:
        run = _numba_batch()
    except ImportError:
        return {"skipped": "numba not installed (pip install 'tlsmc[bench]')"}
    n, rounds = (40, 2) if quick else (400, 7)
    scales = np.linspace(0.8, 1.2, n)
    # Same work: over the first 50 ms both give the same errors to rounding. (Later the two
    # drift apart: sim1's PPPD is bang-bang at the torque limit most of the time, which
    # amplifies last-bit differences of the trigonometry.)
    short = tlsmc.Scenario(tlsmc.sim1().raw.variant({"loop.duration": 0.05}))
    check = tlsmc.run_batch([(short, "PPPD", {"plant.scale.mass": float(f)}) for f in scales[:4]], window=(0, 0.05))
    agree = float(np.max(np.abs(check["rms_deg"] - run(scales[:4], 50, 0.0, 0.05)) / check["rms_deg"]))
    s = tlsmc.sim1()
    runs = [(s, "PPPD", {"plant.scale.mass": float(f)}) for f in scales]
    ours = tlsmc.run_batch(runs, progress=False)["rms_deg"]
    theirs = run(scales, 10_000, 5.0, 8.0)  # also compiles the baseline before it is timed
    import numba

    # Both instruction sets of the lanes (tlsmc.simd_path: the baseline build's, and AVX2 chosen
    # at run time), each against the baseline in its own alternating rounds; same numbers on both.
    paths: dict[str, Any] = {}
    for path in ("scalar", "avx2") if _tlsmc.simd_path() == "avx2" else ("scalar",):
        _tlsmc.set_simd_path(path)
        try:
            assert np.array_equal(tlsmc.run_batch(runs, progress=False)["rms_deg"], ours), path
            pair = _paired(lambda: run(scales, 10_000, 5.0, 8.0), lambda: tlsmc.run_batch(runs, progress=False), rounds)
        finally:
            _tlsmc.set_simd_path("auto")
        paths[path] = {
            "numba_runs_per_s": n / pair["a_best_s"],
            "run_batch_runs_per_s": n / pair["b_best_s"],
            # run_batch's runs per second over the baseline's: per alternating round, then best against best.
            "ratio": pair["ratio_median"],
            "ratio_range": pair["ratio_range"],
            "ratio_best_vs_best": pair["ratio_best_vs_best"],
            "cpu_ratio": pair["cpu_ratio_median"],
        }
    return {
        "runs": n,
        "numba": numba.__version__,
        "numba_threads": numba.get_num_threads(),
        "paths": paths,
        "rounds": rounds,
        "goal": ">= 2.5",
        "rel_diff_rms_first_50ms": agree,
        "max_rel_diff_rms_5_8s": float(np.max(np.abs(ours - theirs) / np.abs(ours))),
    }


def ray_engine(quick: bool) -> dict[str, Any]:
    os.environ["RAY_USAGE_STATS_ENABLED"] = "0"
    try:
        import ray
    except ImportError:
        return {"skipped": "ray not installed (pip install 'tlsmc[ray]')"}
    n = 1000 if quick else 10_000
    s = tlsmc.Scenario(tlsmc.sim1().raw.variant({"loop.duration": 2.0}))
    runs = [(s, "PPPD", {"plant.scale.mass": 0.8 + 0.4 * i / n}) for i in range(n)]
    t0 = time.perf_counter()
    ray.init(num_cpus=os.cpu_count(), include_dashboard=False, _node_ip_address="127.0.0.1", log_to_driver=False)
    init_s = time.perf_counter() - t0
    try:
        # Warm every worker (each imports tlsmc once) with a chunk per CPU before timing.
        from tlsmc.study.engine_ray import CHUNK

        warm = runs[: CHUNK * (os.cpu_count() or 1)]
        tlsmc.run_batch(warm, engine="ray", window=(1.0, 2.0), progress=False)
        local = _best(lambda: tlsmc.run_batch(runs, window=(1.0, 2.0), progress=False), 2)
        remote = _best(lambda: tlsmc.run_batch(runs, engine="ray", window=(1.0, 2.0), progress=False), 2)
    finally:
        ray.shutdown()
    return {
        "runs": n,
        "run": "sim1 cut to 2 s (PPPD)",
        "ray_init_s": init_s,
        "local_s": local,
        "ray_s": remote,
        "overhead": remote / local - 1.0,
        "goal": "<= 0.10",
    }


# The child reads its own high-water mark (VmHWM, per process image; ru_maxrss would carry the
# parent's peak across exec on Linux).
_MEMORY_CHILD = """
import sys, time, tlsmc
def hwm():
    for line in open("/proc/self/status"):
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) * 1024
n = int(sys.argv[1])
s = tlsmc.Scenario(tlsmc.sim1().raw.variant({"loop.duration": 0.005}))
before = hwm()
t = time.perf_counter()
table = tlsmc.run_batch(((s, "PPPD") for _ in range(n)), window=(0.0, 0.005), progress=False)
dt = time.perf_counter() - t
assert len(table) == n and table.failures == 0
print(before, hwm(), dt)
"""


def memory(quick: bool) -> dict[str, Any]:
    n = 100_000 if quick else 1_000_000
    out = subprocess.run(
        [sys.executable, "-c", _MEMORY_CHILD, str(n)], check=True, capture_output=True, text=True
    ).stdout.split()
    before, peak, dt = int(out[0]), int(out[1]), float(out[2])
    return {
        "runs": n,
        "run": "sim1 cut to 5 samples (PPPD), runs given as a generator",
        "rss_before_mib": before / 2**20,
        "peak_rss_mib": peak / 2**20,
        "seconds": dt,
        "goal": "< 1024 MiB",
    }


def variant_cost(quick: bool) -> dict[str, Any]:
    """What building a run's variant costs with the interpreter held: runs whose overrides are
    refused before they start (delay 99 > 64) cost only the conversion and their table row."""
    s = tlsmc.sim1()
    n = 10_000 if quick else 100_000
    runs = [(s, "Proposed", {"plant.scale.mass": 1.1, "k0_bar": 6.0, "sensor.delay": 99}) for _ in range(n)]
    dt = _best(lambda: tlsmc.run_batch(runs, progress=False), 3)
    from_dict = tlsmc.Scenario.from_dict
    doc = s.to_dict()
    k = 200
    fd = _best(lambda: [from_dict(doc) for _ in range(k)], 3) / k
    return {
        "runs": n,
        "per_run_us": 1e6 * dt / n,
        "scenario_from_dict_us": 1e6 * fd,
        "note": "per_run_us: override parsing, scenario copy and table row of a refused run (GIL held)",
    }


SECTIONS = {
    "variant": variant_cost,
    "scaling": scaling,
    "overhead": overhead,
    "numba": numba_baseline,
    "ray": ray_engine,
    "memory": memory,
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small sizes (a smoke run, not a measurement)")
    ap.add_argument("--only", default=",".join(SECTIONS), help="comma-separated sections")
    args = ap.parse_args()
    report: dict[str, Any] = {
        "when": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
        "python": platform.python_version(),
        "cpus": os.cpu_count(),
        "load_average": os.getloadavg(),
        "note": "shared 2-core machine, other sessions building and testing at the same time",
    }
    for name in args.only.split(","):
        report[name] = SECTIONS[name](args.quick)
        print(json.dumps({name: report[name]}), file=sys.stderr)
    report["max_rss_mib_this_process"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
