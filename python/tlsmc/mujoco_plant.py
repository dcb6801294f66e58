"""MuJoCo as a plant: a model file stepped by MuJoCo at the substep rate with the controller's
torque held over each sample, and the Python sample loop that runs a scenario against it.

MuJoCo is the optional extra ``tlsmc[mujoco]``; it is imported when a :class:`MujocoPlant` is
made, never by ``import tlsmc``.
"""

from __future__ import annotations

import contextlib
import math
import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from tlsmc import _tlsmc
from tlsmc._tlsmc import DivergedError, InputError, ParameterError, TlsmcError

__all__ = ["MujocoPlant", "simulate_python"]

FloatArray = NDArray[np.float64]


def _mujoco() -> Any:
    try:
        import mujoco
    except ImportError as e:  # pragma: no cover - the dev extra installs it
        raise ImportError("tlsmc.MujocoPlant needs MuJoCo's Python bindings: pip install 'tlsmc[mujoco]'") from e
    return mujoco


def _error(
    cls: type[TlsmcError],
    message: str,
    *,
    parameter: str | None = None,
    joint: int | None = None,
    value: float | None = None,
    rule: str | None = None,
    t: float | None = None,
) -> TlsmcError:
    """An exception carrying the same details as the ones the Rust bindings raise."""
    err = cls(message)
    err.parameter, err.joint, err.value, err.rule, err.t = parameter, joint, value, rule, t
    return err


#: The largest model file read (bytes), as for a URDF (tlsmc-urdf's ``MAX_BYTES``).
MAX_MODEL_BYTES = 8 << 20
#: The most copies an MJCF ``<replicate>`` (nested ones multiplied) may make: MuJoCo would
#: otherwise build 10⁸ bodies in memory before any check of ours could run.
MAX_REPLICATE = 10_000
#: The most ``<include>`` elements a model and the files it includes may hold in all.
MAX_INCLUDES = 256


def _check_model_file(path: Path) -> None:
    """Refuses, before MuJoCo reads it, a model that is not a regular file (a FIFO would block,
    /dev/zero never end), one past :data:`MAX_MODEL_BYTES`, and ``<replicate>`` counts past
    :data:`MAX_REPLICATE`; every file it includes (``<include file=…>``, and those in turn) is held to the same
    rules, a ``<replicate>`` around an include multiplying the included file's counts, and at most
    :data:`MAX_INCLUDES` includes in all (a cycle is refused by that bound)."""
    import stat
    import xml.etree.ElementTree as ET

    def refuse(where: Path, rule: str) -> TlsmcError:
        what = f"{path}: " + ("" if where == path else f"included file {where}: ")
        return _error(ParameterError, what + rule, parameter="path", rule=rule)

    includes = 0
    # (file, copies its content is made) to read; MuJoCo resolves an include's path against the
    # including file's folder, then the main file's.
    todo = [(path, 1)]
    while todo:
        file, outer = todo.pop()
        try:
            st = file.stat()
        except OSError:
            continue  # MuJoCo's own error names the problem
        if not stat.S_ISREG(st.st_mode):
            raise refuse(
                file, "is not a regular file (a folder, FIFO, socket or device): a model must be a regular file"
            )
        if st.st_size > MAX_MODEL_BYTES:
            raise refuse(file, f"is {st.st_size} bytes: a model file may have at most {MAX_MODEL_BYTES}")
        try:
            root = ET.parse(file).getroot()
        except (ET.ParseError, OSError, ValueError):
            continue  # MuJoCo's own error names the problem
        stack = [(root, outer)]
        while stack:
            node, copies = stack.pop()
            if node.tag == "replicate":
                with contextlib.suppress(ValueError):
                    copies *= max(int(node.get("count", "1")), 1)
                if copies > MAX_REPLICATE:
                    raise refuse(
                        file, f"<replicate count={node.get('count')!r}> makes {copies} copies: at most {MAX_REPLICATE}"
                    )
            if node.tag == "include" and node.get("file"):
                includes += 1
                if includes > MAX_INCLUDES:
                    raise refuse(file, f"includes more than {MAX_INCLUDES} files in all (an include cycle?)")
                name = Path(str(node.get("file")))
                found = [d / name for d in (file.parent, path.parent) if (d / name).exists() or (d / name).is_symlink()]
                todo.extend((f, copies) for f in found[:1])
            stack.extend((child, copies) for child in node)


def _warning_names(mj: Any) -> list[str]:
    """MuJoCo's warning names by index (``mjWARN_BADQACC`` …)."""
    names = {int(getattr(mj.mjtWarning, n)): n for n in dir(mj.mjtWarning) if n.startswith("mjWARN_")}
    return [names.get(i, f"warning {i}") for i in range(int(mj.mjtWarning.mjNWARNING))]


class MujocoPlant:
    """A serial arm simulated by MuJoCo, used like the built-in plants.

    Every joint of the model must be a hinge or a slide (one degree of freedom each); their
    order in the file is the joint order. The controller's torque goes in as generalised force
    (``qfrc_applied``), so actuators in the file are left at zero control. MuJoCo's own
    integrator, joint damping, armature, friction loss, joint limits and contacts all act: that
    is the point of this backend.

    Parameters
    ----------
    path : str or path-like
        An MJCF file (or a URDF, which MuJoCo also compiles).
    gravity : sequence of 3 floats, optional
        Replaces the model's gravity (m/s²).

    Attributes
    ----------
    model, data : mujoco.MjModel, mujoco.MjData
        MuJoCo's model and state (``data`` is overwritten by every call).
    joint_names : tuple of str
    tau_max : numpy.ndarray
        Per-joint torque limit from the file: a motor actuator's ``ctrlrange`` times its gear,
        else the joint's ``actuatorfrcrange``, else ``inf``.
    """

    def __init__(self, path: str | os.PathLike[str], *, gravity: Sequence[float] | None = None) -> None:
        mj = _mujoco()
        self.path = Path(path)
        _check_model_file(self.path)
        try:
            model = mj.MjModel.from_xml_path(str(self.path))
        except ValueError as e:
            raise _error(
                ParameterError, f"{self.path}: MuJoCo cannot compile the model: {e}", parameter="path"
            ) from None
        names = []
        for j in range(model.njnt):
            name = mj.mj_id2name(model, mj.mjtObj.mjOBJ_JOINT, j) or f"joint {j}"
            if int(model.jnt_type[j]) not in (int(mj.mjtJoint.mjJNT_HINGE), int(mj.mjtJoint.mjJNT_SLIDE)):
                raise _error(
                    ParameterError,
                    f"{self.path}: joint {name!r}: must be a hinge or a slide (a serial arm on a fixed base)",
                    parameter="path",
                    rule="hinge or slide joints only",
                )
            names.append(name)
        if not 1 <= model.nv <= _tlsmc.MAX_JOINTS:
            raise _error(
                ParameterError,
                f"{self.path}: has {model.nv} joints: must be 1 to {_tlsmc.MAX_JOINTS}",
                parameter="path",
                rule=f"1 to {_tlsmc.MAX_JOINTS} joints",
            )
        if gravity is not None:
            g = np.asarray(gravity, dtype=float)
            if g.shape != (3,) or not np.all(np.isfinite(g)):
                raise _error(ParameterError, "parameter `gravity`: must be 3 finite numbers", parameter="gravity")
            model.opt.gravity[:] = g
        self.model = model
        self.data = mj.MjData(model)
        self.joint_names: tuple[str, ...] = tuple(names)
        self.tau_max: FloatArray = self._limits(mj)
        self._warnings = _warning_names(mj)
        self._step = mj.mj_step
        self._forward = mj.mj_forward
        # MuJoCo's warnings are errors: one at the first evaluation (a bad inertia) is the file's.
        mj.mj_forward(model, self.data)
        warned = self._warned(self._counts())
        if warned:
            raise _error(
                ParameterError,
                f"{self.path}: MuJoCo warned {warned} when the model was first evaluated: the model is not physical",
                parameter="path",
                rule="no MuJoCo warning",
            )
        mj.mj_resetData(model, self.data)

    def _counts(self) -> list[int]:
        return [int(self.data.warning[i].number) for i in range(len(self._warnings))]

    def _warned(self, before: list[int]) -> str:
        """The names of the MuJoCo warnings raised since ``before`` ('' for none)."""
        now = self._counts()
        return ", ".join(n for n, a, b in zip(self._warnings, before, now, strict=True) if b != a)

    def _limits(self, mj: Any) -> FloatArray:
        m = self.model
        out = np.full(m.nv, math.inf)
        for j in range(m.njnt):
            if m.jnt_actfrclimited[j]:
                out[m.jnt_dofadr[j]] = max(abs(m.jnt_actfrcrange[j, 0]), abs(m.jnt_actfrcrange[j, 1]))
        for a in range(m.nu):
            if int(m.actuator_trntype[a]) != int(mj.mjtTrn.mjTRN_JOINT) or not m.actuator_ctrllimited[a]:
                continue
            dof = m.jnt_dofadr[m.actuator_trnid[a, 0]]
            out[dof] = max(abs(m.actuator_ctrlrange[a, 0]), abs(m.actuator_ctrlrange[a, 1])) * abs(
                m.actuator_gear[a, 0]
            )
        return out

    def __repr__(self) -> str:
        return f"MujocoPlant({str(self.path)!r}, joints={self.joints})"

    @property
    def joints(self) -> int:
        return int(self.model.nv)

    def arm(self) -> _tlsmc.Arm:
        """The model's rigid bodies as a :class:`tlsmc.Arm` (our own dynamics of the same file):
        joint frames, axes, masses, centres of mass and inertias read from MuJoCo's compiled
        model at ``qpos = 0``, bodies without a joint lumped into the joint body they hang on,
        ``damping`` → damping, ``frictionloss`` → Coulomb friction (smoothed), ``armature`` →
        rotor inertia (as MuJoCo compiled it, ``<default>`` classes resolved), limits and
        ``tau_max`` as here. What an Arm has no place for is left out and makes the two
        differ: joint springs, contacts and limit constraints.

        Raises
        ------
        ParameterError
            If the joints are not one serial chain, or a joint's ``ref`` is not 0.
        """
        mj = _mujoco()
        m = self.model
        d = mj.MjData(m)
        if np.any(m.qpos0 != 0.0):
            raise _error(ParameterError, f"{self.path}: a joint has ref != 0: Arm needs qpos0 = 0", parameter="path")
        d.qpos[:] = 0.0
        mj.mj_kinematics(m, d)
        mj.mj_comPos(m, d)
        owner = np.full(m.nbody, -1)  # index of the joint moving each body (-1: the fixed base)
        for b in range(1, m.nbody):
            parent = owner[m.body_parentid[b]]
            if m.body_jntnum[b] > 1:
                raise _error(ParameterError, f"{self.path}: body {b} has several joints: must be a serial chain")
            if m.body_jntnum[b] == 1:
                j = m.body_jntadr[b]
                if j != parent + 1:
                    raise _error(
                        ParameterError, f"{self.path}: joint {self.joint_names[j]!r} is not next on a serial chain"
                    )
                owner[b] = j
            else:
                owner[b] = parent
        frames = []  # joint frames in the world: (rotation, origin)
        for j in range(m.njnt):
            b = m.jnt_bodyid[j]
            frames.append((d.xmat[b].reshape(3, 3).copy(), d.xanchor[j].copy()))
        joints = []
        for j in range(m.njnt):
            rot, org = frames[j]
            prot, porg = frames[j - 1] if j > 0 else (np.eye(3), np.zeros(3))
            mass, first, second = 0.0, np.zeros(3), np.zeros((3, 3))
            for b in np.flatnonzero(owner == j).tolist():
                mb = float(m.body_mass[b])
                c = rot.T @ (d.xipos[b] - org)
                r = rot.T @ d.ximat[b].reshape(3, 3)
                inertia_c = r @ np.diag(m.body_inertia[b]) @ r.T
                mass += mb
                first += mb * c
                # Inertia about the joint origin (parallel axis), summed; shifted back below.
                second += inertia_c + mb * (np.dot(c, c) * np.eye(3) - np.outer(c, c))
            com = first / mass if mass > 0 else np.zeros(3)
            inertia = second - mass * (np.dot(com, com) * np.eye(3) - np.outer(com, com))
            kind = "revolute" if int(m.jnt_type[j]) == int(mj.mjtJoint.mjJNT_HINGE) else "prismatic"
            dof = m.jnt_dofadr[j]
            lower, upper = m.jnt_range[j] if m.jnt_limited[j] else (-math.inf, math.inf)
            joints.append(
                {
                    "name": self.joint_names[j],
                    "type": kind,
                    "axis": m.jnt_axis[j].tolist(),
                    "xyz": (prot.T @ (org - porg)).tolist(),
                    "rotation": (prot.T @ rot).tolist(),
                    "mass": mass,
                    "com": com.tolist(),
                    "inertia": ((inertia + inertia.T) / 2).tolist(),
                    "damping": float(m.dof_damping[dof]),
                    "friction": float(m.dof_frictionloss[dof]),
                    "armature": float(m.dof_armature[dof]),
                    "effort": float(self.tau_max[dof]),
                    "lower": float(lower),
                    "upper": float(upper),
                }
            )
        return _tlsmc.Arm(joints, gravity=m.opt.gravity.tolist())

    def _vector(self, name: str, v: Any) -> FloatArray:
        a = np.asarray(v, dtype=float)
        if a.shape != (self.joints,):
            raise _error(
                InputError,
                f"input `{name}` has shape {a.shape}: must have one value per joint ({self.joints})",
                parameter=name,
            )
        if not np.all(np.isfinite(a)):
            i = int(np.flatnonzero(~np.isfinite(a))[0])
            raise _error(
                InputError, f"input `{name}[{i}]` = {a[i]}: must be finite", parameter=name, joint=i, value=float(a[i])
            )
        return a

    def _set(self, theta: Any, theta_dot: Any) -> None:
        d = self.data
        d.qpos[:] = self._vector("theta", theta)
        d.qvel[:] = self._vector("theta_dot", theta_dot)
        d.ctrl[:] = 0.0
        d.act[:] = 0.0

    def acceleration(self, theta: Any, theta_dot: Any, tau: Any, tau_d: Any = None) -> FloatArray:
        """The joint accelerations MuJoCo computes at this state under ``tau + tau_d`` (rad/s²)."""
        self._set(theta, theta_dot)
        force = self._vector("tau", tau)
        if tau_d is not None:
            # A disturbance opposes the motor, as in every plant: M θ̈ + … + τ_d = τ.
            force = force - self._vector("tau_d", tau_d)
        self.data.qfrc_applied[:] = force
        self._forward(self.model, self.data)
        out: FloatArray = self.data.qacc.copy()
        return out

    def step(
        self,
        theta: Any,
        theta_dot: Any,
        tau: Any,
        t: float,
        h: float,
        substeps: int = 1,
        disturbance: _tlsmc.PulseTrain | None = None,
    ) -> tuple[FloatArray, FloatArray]:
        """``substeps`` MuJoCo steps of length ``h`` from ``t`` with ``tau`` held (zero-order
        hold), the same call signature as :meth:`tlsmc.TwoLink.step`. The disturbance, if any,
        is evaluated at the start of each substep (MuJoCo holds applied forces over a step) and
        opposes the torque, as in every plant (``M θ̈ + … + τ_d = τ``).

        Raises
        ------
        DivergedError
            If MuJoCo found the accelerations not finite or too large (it would otherwise
            reset the state silently) or the state left the finite numbers.
        """
        if not (math.isfinite(h) and h > 0):
            raise _error(ParameterError, f"parameter `h` = {h}: must be finite and > 0", parameter="h", value=h)
        if not math.isfinite(t):
            raise _error(InputError, f"input `t` = {t}: must be finite", parameter="t", value=t)
        if isinstance(substeps, bool) or not isinstance(substeps, int) or not 1 <= substeps <= _tlsmc.MAX_SUBSTEPS:
            raise _error(
                ParameterError,
                f"parameter `substeps` = {substeps!r}: must be an integer from 1 to {_tlsmc.MAX_SUBSTEPS} "
                "(the cap of every plant: one call must stay short enough for Ctrl-C)",
                parameter="substeps",
            )
        m, d = self.model, self.data
        self._set(theta, theta_dot)
        force = self._vector("tau", tau)
        m.opt.timestep = h
        warnings = self._counts()
        d.time = t
        if disturbance is None or len(disturbance) == 0:
            d.qfrc_applied[:] = force
            self._step(m, d, substeps)  # the force is constant over the sample: one call
        else:
            for i in range(substeps):
                d.qfrc_applied[:] = force - disturbance.at(t + i * h)
                self._step(m, d)
        # MuJoCo resets the state on a bad position, velocity or acceleration and only counts a
        # warning; every warning is an error, checked once per sample (a reset state is finite,
        # so the counts are what tell).
        warned = self._warned(warnings)
        if warned or not (np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))):
            why = f"MuJoCo warned {warned} (it resets the state)" if warned else "the state is not finite"
            if "BADQACC" in warned:
                why = f"MuJoCo found the accelerations not finite: {why}"
            raise _error(
                DivergedError,
                f"simulation diverged in the sample from t = {t:.6g} s: {why}",
                parameter="theta_dot",
                t=t + substeps * h,
            )
        return d.qpos.copy(), d.qvel.copy()


def simulate_python(
    raw: _tlsmc.RawScenario,
    plant: Any,
    kind: str,
    progress: Callable[[int, int], object] | None = None,
) -> _tlsmc.Record:
    """Runs controller ``kind`` of scenario ``raw`` against ``plant`` one sample at a time in
    Python, with the same protocol as the core's simulator: measure, reference, controller step
    (in Rust), actuator limit, record, then the plant's ``step`` over one sample with the torque
    held. ``progress(done, total)`` is called every 1000 samples.

    Raises
    ------
    DivergedError, NumericalError, InputError
        As a Rust run does; ``err.record`` holds the samples recorded before the error.
    """
    if plant.joints != raw.joints:
        raise ParameterError(f"parameter `plant` has {plant.joints} joints: must match the scenario's {raw.joints}")
    ctrl = raw.controller(kind)
    sensor = raw.sensor()
    dist = raw.disturbance
    ts, sub = raw.ts, raw.substeps
    h = ts / sub
    tau_max = raw.tau_max
    theta, theta_dot = raw.theta0, raw.theta_dot0
    n = raw.samples
    names = ("theta", "theta_dot", "theta_measured", "theta_dot_measured", "theta_d", "e", "tau", "tau_d", "s", "tde")
    gain_names = list(ctrl.gain_names)
    # This loop keeps a record, so the core's record cap applies here too (it preallocates).
    if n * (1 + (len(names) + len(gain_names)) * raw.joints) * 8.0 > _tlsmc.MAX_RECORD_BYTES:
        raise ParameterError(
            f"parameter `duration` = {raw.duration:g}: the run's record would take more than "
            f"{_tlsmc.MAX_RECORD_BYTES / 1e9:g} GB: shorten the run or lengthen ts"
        )
    cols: dict[str, FloatArray] = {k: np.empty((n, raw.joints)) for k in (*names, *gain_names)}
    t_col: FloatArray = np.arange(n, dtype=np.float64) * ts
    done = 0

    def record() -> _tlsmc.Record:
        signals = {k: v[:done] for k, v in cols.items()}
        signals["t"] = t_col[:done]
        return _tlsmc.Record.from_signals(ctrl, signals)

    try:
        for k in range(n):
            t = k * ts
            y, y_dot = sensor.measure(theta, theta_dot)
            rd, rd_dot, rd_ddot = raw.reference_at(t)  # the start move, then the sinusoid
            command = ctrl.step(t, y, y_dot, rd, rd_dot, rd_ddot)
            tau = np.clip(command, -tau_max, tau_max)
            if not np.array_equal(tau, command):
                ctrl.set_applied_torque(tau)
            row = (theta, theta_dot, y, y_dot, rd, theta - rd, tau, dist.at(t), ctrl.s, ctrl.tde)
            for name, v in zip(names, row, strict=True):
                cols[name][k] = v
            for g, v in ctrl.gains.items():
                cols[g][k] = v
            done = k + 1
            theta, theta_dot = plant.step(theta, theta_dot, tau, t, h, sub, dist)
            if progress is not None and done % 1000 == 0:
                progress(done, n)
    except TlsmcError as e:
        e.record = record()
        raise
    return record()
