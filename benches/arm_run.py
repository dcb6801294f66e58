"""Whole 10 s Panda runs, side by side in one process: our Rust plant against MuJoCo as the plant.

One closed loop (the built-in ``panda-track`` reference, gains and ``M̄`` rule, 1 kHz, 5 substeps
per sample, Proposed) on robosuite's Panda MJCF, timed four ways:
  - ``rust``: the whole run in Rust, plant = the MJCF's rigid bodies as a ``tlsmc.Arm`` (RK4 ×5);
  - ``python_loop_arm``: the Python sample loop (``tlsmc.mujoco_plant.simulate_python``) with that Arm as
    plant, which prices the loop itself;
  - ``mujoco``: the same Python loop with ``tlsmc.MujocoPlant`` (MuJoCo's Euler ×5 per sample);
  - ``mj_step_only``: 50 000 bare ``mujoco.mj_step`` calls, MuJoCo's own share of that.
Plus the built-in ``panda-track`` itself (the URDF Panda, fingers lumped) in Rust, the issue's goal:
a whole 10 s run ≤ 0.2 s. Each figure is the best of ``--repeat`` runs; per-sample cost is the run
time over 10 000 samples. Prints JSON.

Run: python benches/arm_run.py [--repeat N]
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from collections.abc import Callable
from typing import Any

import mujoco
import numpy as np

import tlsmc
from tlsmc.mujoco_plant import MujocoPlant, simulate_python
from tlsmc.scenarios import _ARMS, MODELS, arm_m_bar


def best(f: Callable[[], Any], repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        times.append(time.perf_counter() - t0)
    return min(times)


def mujoco_panda() -> tlsmc.Scenario:
    spec = _ARMS["panda"]
    plant = MujocoPlant(MODELS / "panda/panda.xml")
    m_bar = arm_m_bar(plant.arm(), spec["home"])
    doc = {
        "name": "panda-track-mujoco",
        "plant": {"model": "mujoco", "path": str(MODELS / "panda/panda.xml")},
        "loop": {"ts": 1e-3, "substeps": 5, "duration": 10.0, "tau_max": [float(v) for v in plant.tau_max]},
        "initial": {"theta": spec["home"]},
        "reference": {"amplitude": spec["amplitude"], "omega": spec["omega"], "offset": spec["home"]},
        "controller": {"proposed": {"m_bar": m_bar}, "rltde": {"m_bar": m_bar}, "mltde": {"m_bar_min": m_bar}},
    }
    return tlsmc.Scenario.from_dict(doc, source="<bench>")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    kind = "Proposed"
    urdf = tlsmc.builtin("panda-track")
    sc = mujoco_panda()
    assert sc.plant is not None
    samples = sc.samples
    out: dict[str, Any] = {
        "python": platform.python_version(),
        "mujoco_version": mujoco.__version__,
        "machine": platform.machine(),
        "samples": samples,
        "substeps": sc.raw.substeps,
    }
    runs = {
        "rust_builtin_panda_track": lambda: urdf.raw.run(kind),
        "rust": lambda: sc.raw.run(kind),
        "python_loop_arm": lambda: simulate_python(sc.raw, sc.raw.plant, kind),
        "mujoco": lambda: simulate_python(sc.raw, sc.plant, kind),
    }
    for name, f in runs.items():
        s = best(f, args.repeat)
        out[name] = {"run_s": s, "per_sample_us": 1e6 * s / samples}
    m, d = sc.plant.model, sc.plant.data
    m.opt.timestep = sc.ts / sc.raw.substeps

    def bare() -> None:
        for _ in range(samples * sc.raw.substeps):
            mujoco.mj_step(m, d)

    s = best(bare, args.repeat)
    out["mj_step_only"] = {"run_s": s, "per_sample_us": 1e6 * s / samples}
    out["ratio_mujoco_over_rust"] = out["mujoco"]["run_s"] / out["rust"]["run_s"]
    # Both loops track the same reference: how far apart they end up (integrators differ).
    e_rust = tlsmc.Scenario(sc.raw).run(kind).e
    e_mj = sc.run(kind).e
    out["max_abs_e_deg"] = {
        "rust": float(np.rad2deg(np.abs(e_rust).max())),
        "mujoco": float(np.rad2deg(np.abs(e_mj).max())),
    }
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
