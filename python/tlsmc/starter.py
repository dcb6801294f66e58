"""`tlsmc init MODEL`: a starter scenario file for an arm you own, from its URDF or MJCF alone.

The file it writes runs as it is (`tlsmc run FILE`): the joint names, an initial pose inside the
position limits, a slow sinusoid about it inside the position and velocity limits, per-joint
``tau_max`` from the model's effort limits, and all four controllers with the gains the model
sets (docs/model.md §5.4), each under a comment giving its rule, plus notes on what to change.
Where the model gives no limit, what is assumed is written beside the value and printed.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tlsmc import _tlsmc
from tlsmc._tlsmc import ScenarioError
from tlsmc.scenario_file.rules import safe_name

__all__ = ["Starter", "starter"]

AMPLITUDE_MAX = 0.2
"""Largest reference amplitude [rad] a starter gives a joint: a motion that shows tracking without
asking a first, untuned set of gains for much."""
AMPLITUDE_SPAN = 0.1
"""...and at most this fraction of the joint's range, so narrow joints move less."""
OMEGA_BASE = 0.5
OMEGA_STEP = 0.1
"""Reference frequencies [rad/s]: joint i (from 0) moves at ``OMEGA_BASE + i·OMEGA_STEP``, every
joint at its own, capped so that the peak speed ``A·ω`` is at most :data:`VELOCITY_SHARE` of the
joint's velocity limit."""
VELOCITY_SHARE = 0.5
MARGIN_SPAN = 0.05
"""The pose keeps the reference this fraction of the range away from each limit."""
POSE_REACH = 1.5
"""The initial pose is sought within this distance [rad] of the middle of each joint's range."""
ASSUMED_RANGE = (-math.pi, math.pi)
"""The range assumed for a joint the model gives no position limits (a continuous joint) [rad]."""
ASSUMED_VELOCITY = 1.0
"""The velocity limit assumed for a joint the model gives none [rad/s]."""
ASSUMED_ACCELERATION = 50.0
"""A joint without an effort limit gets ``2 (|g_i(θ0)| + M_ii(θ0)·ASSUMED_ACCELERATION)`` [N·m]:
twice what holds it against gravity at the initial pose and accelerates it at 50 rad/s²."""


@dataclass
class Starter:
    """What :func:`starter` made: the scenario file's text, the scenario, and the assumptions it
    had to make (one line each, also written into the file)."""

    text: str
    scenario: Any
    assumptions: list[str] = field(default_factory=list)


def _kind(path: Path) -> str:
    """``"urdf"`` or ``"mujoco"`` from the file's suffix, else from its first element."""
    suffix = path.suffix.lower()
    if suffix == ".urdf":
        return "urdf"
    if suffix in (".mjcf",):
        return "mujoco"
    try:
        head = path.read_bytes()[:4096].decode("utf-8", "replace")
    except OSError as e:
        raise ScenarioError(f"{path}: cannot read: {e.strerror or e}") from None
    if "<robot" in head:
        return "urdf"
    if "<mujoco" in head:
        return "mujoco"
    raise ScenarioError(f"{path}: not a URDF (<robot>) or an MJCF (<mujoco>) model")


def _arm(path: Path, kind: str, base: str | None, tip: str | None) -> _tlsmc.Arm:
    if kind == "mujoco":
        if base is not None or tip is not None:
            raise ScenarioError(f"{path}: --base and --tip apply to a URDF; an MJCF model is taken whole")
        from tlsmc.mujoco_plant import MujocoPlant

        return MujocoPlant(path).arm()
    return _tlsmc.Arm.from_urdf(path, base=base, tip=tip)


def _ranges(arm: _tlsmc.Arm, assumptions: list[str]) -> tuple[np.ndarray, np.ndarray]:
    lower, upper = (np.array(v, dtype=float) for v in arm.position_limits)
    for i, name in enumerate(arm.joint_names):
        if not (math.isfinite(lower[i]) and math.isfinite(upper[i])):
            lower[i], upper[i] = ASSUMED_RANGE
            assumptions.append(
                f"joint {name}: the model gives no position limits; assumed "
                f"[{ASSUMED_RANGE[0]:.4g}, {ASSUMED_RANGE[1]:.4g}] rad for the pose and the reference"
            )
        elif upper[i] - lower[i] <= 0:
            raise ScenarioError(
                f"joint {name}: position limits [{lower[i]:g}, {upper[i]:g}]: the joint cannot move; "
                "lock it (plant.locked) or choose another --tip"
            )
    return lower, upper


def _amplitudes(lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    out: np.ndarray = np.minimum(AMPLITUDE_MAX, AMPLITUDE_SPAN * (upper - lower))
    return out


def _pose(arm: _tlsmc.Arm, lower: np.ndarray, upper: np.ndarray, amplitude: np.ndarray) -> np.ndarray:
    """The initial pose: inside each joint's range with room for the reference, and among those
    points, the one with the least coupled mass matrix (the largest ``coupling`` c, found joint by
    joint on a grid from the middle of the range), where the model's ``M̄ = c·diag M`` is closest
    to the arm's own inertia. Deterministic: the same model gives the same pose."""
    span = upper - lower
    mid = 0.5 * (lower + upper)
    lo = np.maximum(lower + amplitude + MARGIN_SPAN * span, mid - POSE_REACH)
    hi = np.minimum(upper - amplitude - MARGIN_SPAN * span, mid + POSE_REACH)
    hi = np.maximum(hi, lo)
    theta: np.ndarray = np.clip(mid, lo, hi)

    def coupling(q: np.ndarray) -> float:
        return float(arm.model_gains(q)["coupling"])

    best = coupling(theta)
    for _ in range(2):
        for i in range(theta.size):
            for v in np.linspace(lo[i], hi[i], 9):
                q = theta.copy()
                q[i] = v
                c = coupling(q)
                if c > best + 1e-9:
                    best, theta = c, q
    return theta


def _omegas(arm: _tlsmc.Arm, amplitude: np.ndarray, assumptions: list[str]) -> np.ndarray:
    vmax = np.array(arm.velocity_limits, dtype=float)
    for i, name in enumerate(arm.joint_names):
        if not math.isfinite(vmax[i]):
            vmax[i] = ASSUMED_VELOCITY
            assumptions.append(
                f"joint {name}: the model gives no velocity limit; assumed {ASSUMED_VELOCITY:g} rad/s for the reference"
            )
    omega = OMEGA_BASE + OMEGA_STEP * np.arange(amplitude.size)
    out: np.ndarray = np.minimum(omega, VELOCITY_SHARE * vmax / np.maximum(amplitude, 1e-12))
    return out


def _tau_max(arm: _tlsmc.Arm, theta: np.ndarray, assumptions: list[str]) -> np.ndarray:
    tau = np.array(arm.tau_max, dtype=float)
    m_ii = np.diag(arm.mass_matrix(theta))
    g = np.abs(arm.gravity_torque(theta))
    for i, name in enumerate(arm.joint_names):
        if not math.isfinite(tau[i]):
            v = 2.0 * (g[i] + m_ii[i] * ASSUMED_ACCELERATION)
            tau[i] = float(math.ceil(v))
            assumptions.append(
                f"joint {name}: the model gives no effort limit; assumed tau_max = {tau[i]:g} N·m "
                f"(2·(|g(θ0)| + M_ii·{ASSUMED_ACCELERATION:g} rad/s²)); set your drive's limit"
            )
    return tau


def _comment(lines: list[str]) -> str:
    return "".join(f"# {line}".rstrip() + "\n" for line in lines)


def starter(
    model: str | os.PathLike[str],
    *,
    base: str | None = None,
    tip: str | None = None,
    out: str | os.PathLike[str] | None = None,
) -> Starter:
    """A starter scenario for the arm of ``model`` (a URDF, or an MJCF run by MuJoCo).

    Parameters
    ----------
    model : path
        The model file.
    base, tip : str, optional
        URDF only: the chain's base and tip links (default: the root, and the end of the chain
        when it is unique).
    out : path, optional
        Where the file will be written: its ``plant.path`` is then relative to that folder.

    Raises
    ------
    ScenarioError, ParameterError
        A model that cannot be an arm here (no moving joint, a tip not below the base, more
        than 7 moving joints, a joint that cannot move, ...): one line naming what and why.
    """
    from tlsmc.scenarios import Scenario

    path = Path(model)
    if not path.is_file():
        raise ScenarioError(f"{path}: no such file")
    kind = _kind(path)
    arm = _arm(path, kind, base, tip)
    assumptions: list[str] = []
    lower, upper = _ranges(arm, assumptions)
    amplitude = _amplitudes(lower, upper)
    theta0 = _pose(arm, lower, upper, amplitude)
    omega = _omegas(arm, amplitude, assumptions)
    tau_max = _tau_max(arm, theta0, assumptions)

    shown = str(path.resolve())
    if out is not None:
        rel = os.path.relpath(path.resolve(), Path(out).resolve().parent)
        # Relative only when the model sits beside or below the file: then the two move together.
        shown = rel if not rel.startswith("..") else shown
    plant: dict[str, Any] = {"model": kind, "path": shown}
    if base is not None:
        plant["base"] = base
    if tip is not None:
        plant["tip"] = tip
    name = safe_name(path.stem)
    doc = {
        "name": name,
        "plant": dict(plant, path=str(path.resolve())),
        "loop": {"ts": 1e-3, "substeps": 5, "duration": 10.0, "tau_max": [float(x) for x in tau_max]},
        "initial": {"theta": [float(x) for x in theta0]},
        "reference": {
            "amplitude": [float(x) for x in amplitude],
            "omega": [float(x) for x in omega],
            "offset": [float(x) for x in theta0],
        },
    }
    sc = Scenario.from_dict(doc, source=f"{path}")
    # The file names the model relative to where it is written, so the two can move together.
    sc._plant_table = dict(sc._plant_table or {}, path=shown)
    limits = [
        f"  {n}: [{lo:.4g}, {hi:.4g}] rad, {v:.4g} rad/s, {t:.4g} N·m"
        for n, lo, hi, v, t in zip(arm.joint_names, *arm.position_limits, arm.velocity_limits, arm.tau_max, strict=True)
    ]
    notes = [
        f"Starter scenario written by `tlsmc init {path.name}`; run it with `tlsmc run FILE`.",
        f"Arm: {arm.joints} moving joints ({', '.join(arm.joint_names)}), from {path.name}.",
        "Model limits (position, velocity, effort; inf: none given):",
        *limits,
        "What to change:",
        "  - [reference]: the motion you want; keep offset ± amplitude inside the position limits and",
        "    amplitude·omega inside the velocity limits. This one is a slow sinusoid about the initial",
        f"    pose (amplitude ≤ {AMPLITUDE_MAX:g} rad, peak speed ≤ {VELOCITY_SHARE:g} of the limit).",
        "  - [initial] theta: the pose the gains are computed at (the least coupled pose found inside",
        "    the limits); a different start pose changes the model-derived gains.",
        "  - loop.tau_max: your drives' limits if they are below the model's.",
        "  - [controller.*]: keys marked `from the model` follow the rule beside them; the others are",
        "    Table 2's. `tlsmc tune FILE` tunes every controller with the same budget (docs/tuning.md).",
    ]
    if assumptions:
        notes += ["Assumed (the model does not say):", *(f"  - {a}" for a in assumptions)]
    text = _comment(notes) + "\n" + sc.to_toml()
    return Starter(text, sc, assumptions)
