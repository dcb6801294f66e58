"""Scenarios: the ``Scenario`` class, the built-in ones of docs/model.md §7, and running them.

A scenario file is plain data, read by :mod:`tlsmc.scenario_file.read`; its layout and every
key: docs/scenario-file.md (``Scenario.to_toml`` writes a full example with every rule).
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from tlsmc import _tlsmc
from tlsmc._tlsmc import ParameterError
from tlsmc.controller_names import CONTROLLERS, canonical
from tlsmc.progress import Progress, ProgressArg
from tlsmc.result import Result
from tlsmc.scenario_file import read, write
from tlsmc.scenario_file.rules import START_KEYS, ModelRule

if TYPE_CHECKING:
    from tlsmc.mujoco_plant import MujocoPlant

__all__ = [
    "BUILTIN",
    "CONTROLLERS",
    "Scenario",
    "builtin",
    "experiment",
    "load",
    "long_run",
    "sim1",
    "sim2",
]

#: The built-in scenarios on the shipped arm models (see :func:`arm_track`).
ARM_BUILTIN: tuple[str, ...] = ("ur5-track", "panda-track", "panda-payload", "fr3-track")
#: Names of the built-in scenarios: the core's, then the arms'.
BUILTIN: tuple[str, ...] = (*_tlsmc.BUILTIN, *ARM_BUILTIN)

AUTO_PROGRESS_SAMPLES = 2_000_000
"""Runs at least this long show a progress bar unless told otherwise (a few seconds)."""


def _tolist(a: Any) -> list[float]:
    return [float(x) for x in np.asarray(a, dtype=float).ravel()]


class Scenario:
    """A closed-loop experiment ready to run: plant, reference, disturbance, sensor, loop and
    the four controllers' parameters.

    Make one with :func:`builtin` (``"sim1"``, ``"sim2"``, ``"experiment"``, ``"long-run"``),
    :func:`load` (a TOML file), :meth:`from_dict`, or from a :class:`tlsmc._tlsmc.RawScenario`.

    Parameters
    ----------
    raw : tlsmc._tlsmc.RawScenario
        The part of the scenario the core runs (plant, signals, loop, the controllers'
        parameters).
    controllers : iterable of str
        The controllers :meth:`run_all` runs (default all four, in Table 3's order).
    """

    def __init__(
        self,
        raw: _tlsmc.RawScenario,
        *,
        controllers: Iterable[str] = CONTROLLERS,
        montecarlo: Mapping[str, Any] | None = None,
        plant: MujocoPlant | None = None,
        plant_table: Mapping[str, Any] | None = None,
        model_rules: Mapping[str, ModelRule] | None = None,
    ) -> None:
        if not isinstance(raw, _tlsmc.RawScenario):
            raise TypeError(f"parameter `raw`: expected a tlsmc._tlsmc.RawScenario, got {type(raw).__name__}")
        self.raw = raw
        #: A plant stepped from Python (a :class:`tlsmc.MujocoPlant`) instead of ``raw.plant``;
        #: ``raw.plant`` is then its rigid-body model, the source of ``M̄``.
        self.plant = plant
        self._plant_table = dict(plant_table) if plant_table is not None else None
        #: An arm's model-derived controller parameters (docs/model.md §5.4), by dotted key, as
        #: the scenario file was read; ``None`` for the paper's plants.
        self.model_rules = dict(model_rules) if model_rules is not None else None
        names = []
        for c in controllers:
            canon = canonical(str(c))
            if canon is None:
                raise ParameterError(f"parameter `controllers` entry {c!r}: must be one of {', '.join(CONTROLLERS)}")
            if canon not in names:
                names.append(canon)
        if not names:
            raise ParameterError("parameter `controllers`: must name at least one controller")
        self.controllers: tuple[str, ...] = tuple(names)
        #: The scenario file's ``[montecarlo]`` table (checked), if it has one.
        self.montecarlo: dict[str, Any] | None = dict(montecarlo) if montecarlo is not None else None

    def __repr__(self) -> str:
        names = ", ".join(self.controllers)
        return f"<Scenario {self.name!r}: {joints_text(self.joints)}, {self.duration} s, controllers {names}>"

    @property
    def name(self) -> str:
        return self.raw.name

    @property
    def joints(self) -> int:
        return self.raw.joints

    @property
    def duration(self) -> float:
        return self.raw.duration

    @property
    def ts(self) -> float:
        return self.raw.ts

    @property
    def samples(self) -> int:
        return self.raw.samples

    def controller(self, kind: str) -> _tlsmc.Controller:
        """A fresh controller of ``kind`` with this scenario's parameters (for a Python loop)."""
        return self.raw.controller(kind)

    def run(self, controller: str = "Proposed", *, progress: ProgressArg = None) -> Result:
        """Runs one controller through the whole scenario in Rust (interpreter released).

        Parameters
        ----------
        controller : str
            ``"Proposed"``, ``"RLTDE"``, ``"MLTDE"`` or ``"PPPD"`` (any case).
        progress : bool or callable, optional
            ``True``: a progress bar on stderr; ``False``: none; a callable is called as
            ``progress(done, total)`` every 1000 samples; ``None`` (default): a bar only for runs
            of at least ``AUTO_PROGRESS_SAMPLES`` samples.

        Raises
        ------
        DivergedError
            If the closed loop diverged; like every error of a whole run, its ``record`` holds
            the samples recorded before it (a :class:`tlsmc.Record`), so nothing logged is lost.
        KeyboardInterrupt
            On Ctrl-C (checked every 1000 samples).
        """
        if self.plant is not None:
            return self._run_python(controller, progress)
        with self._progress(progress, controller) as shown:
            record = self.raw.run(controller, shown.hook)
            shown.finish(len(record))
        return Result(record, self.name)

    def _progress(self, progress: ProgressArg, controller: str) -> Progress:
        return Progress(progress, self.samples, f"{self.name}/{controller}", auto_from=AUTO_PROGRESS_SAMPLES)

    def _run_python(self, controller: str, progress: ProgressArg) -> Result:
        """The run loop in Python against ``self.plant`` (the controller step stays in Rust)."""
        from tlsmc.mujoco_plant import simulate_python

        with self._progress(progress, controller) as shown:
            record = simulate_python(self.raw, self.plant, controller, shown.hook)
            shown.finish(len(record))
        return Result(record, self.name)

    def run_all(self, controllers: Iterable[str] | None = None, *, progress: ProgressArg = None) -> dict[str, Result]:
        """Runs each controller (default: this scenario's list) and returns the results by name."""
        names = Scenario(self.raw, controllers=controllers).controllers if controllers is not None else self.controllers
        return {c: self.run(c, progress=progress) for c in names}

    # --- files -------------------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """The scenario as the plain data of a scenario file (every value explicit)."""
        raw = self.raw
        plant = raw.plant
        ref = raw.reference
        sensor: dict[str, Any]
        if raw.quantum is None:
            sensor = {"model": "ideal"}
        else:
            sensor = {"model": "encoder", "quantum": raw.quantum, "cutoff_hz": raw.cutoff_hz}
        if raw.measurement_delay:
            sensor["delay"] = raw.measurement_delay
        if raw.noise_theta or raw.noise_theta_dot:
            sensor.update(noise_theta=raw.noise_theta, noise_theta_dot=raw.noise_theta_dot, noise_seed=raw.noise_seed)
        tau_max = _tolist(raw.tau_max)
        controllers: dict[str, Any] = {}
        for key in (c.lower() for c in CONTROLLERS):
            params = raw.controller(key).params
            table: dict[str, Any] = {}
            for name, value in params.items():
                if value is None:
                    continue
                if name == "ts" and value == raw.ts:
                    continue
                if name == "tau_max" and _tolist(value) == tau_max:
                    continue
                table[name] = _tolist(value) if isinstance(value, np.ndarray) else value
            controllers[key] = table
        return {
            "name": raw.name,
            "controllers": list(self.controllers),
            "plant": self._plant_dict(plant),
            "loop": {"ts": raw.ts, "substeps": raw.substeps, "duration": raw.duration, "tau_max": tau_max},
            "initial": {"theta": _tolist(raw.theta0), "theta_dot": _tolist(raw.theta_dot0)},
            "reference": {
                "amplitude": _tolist(ref.amplitude),
                "omega": _tolist(ref.omega),
                "phase": _tolist(ref.phase),
                "offset": _tolist(ref.offset),
                **({"start": {k: _tolist(raw.start[k]) for k in START_KEYS}} if raw.start else {}),
            },
            "sensor": sensor,
            **({"actuator": {"delay": raw.torque_delay}} if raw.torque_delay else {}),
            **({"montecarlo": self.montecarlo} if self.montecarlo else {}),
            "disturbance": {
                "pulses": [
                    {"joint": j, "start": s, "width": w, "amplitude": a} for (j, s, w, a) in raw.disturbance.pulses
                ]
            },
            "controller": controllers,
        }

    def _plant_dict(self, plant: Any) -> dict[str, Any]:
        if self._plant_table is not None:
            return dict(self._plant_table)
        if isinstance(plant, _tlsmc.Arm):
            raise ParameterError(
                "this scenario's Arm was built in Python, not read from a file: it has no [plant] table"
            )
        model = "two-link" if isinstance(plant, _tlsmc.TwoLink) else "joint-one"
        return {"model": model, **{k: float(v) for k, v in plant.params.items()}}

    def to_toml(self) -> str:
        """The scenario as the text of a TOML scenario file; :func:`load` reads it back to a
        scenario that runs identically.

        Every key is written, each under a comment giving its meaning, unit and rule; options
        that are off are written commented out (``# key = example``), so the file shows all a
        user can set."""
        return write.annotated_toml(self.to_dict(), self.joints, self.name, self.model_rules)

    def save_toml(self, path: str | os.PathLike[str]) -> None:
        Path(path).write_text(self.to_toml(), encoding="utf-8")

    @classmethod
    def from_toml(cls, path: str | os.PathLike[str]) -> Scenario:
        """Reads a TOML scenario file. Raises :class:`ScenarioError` naming the file, the key and
        the rule for anything wrong in it."""
        return cls.from_toml_string(read.read_text(path), source=str(Path(path)))

    @classmethod
    def from_toml_string(cls, text: str, *, source: str = "<string>") -> Scenario:
        """Reads the text of a TOML scenario file; ``source`` names it in errors."""
        return cls.from_dict(read.parse(text, source=source), source=source)

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any], *, source: str = "<dict>") -> Scenario:
        """Builds a scenario from the plain data of a scenario file (see the module doc)."""
        return cls(**read.read(doc, source=source)._asdict())


def joints_text(n: int) -> str:
    """``"1 joint"``, ``"2 joints"``."""
    return f"{n} joint" if n == 1 else f"{n} joints"


def builtin(name: str, *, duration: float | None = None, seed: int = 0) -> Scenario:
    """A built-in scenario by name: the core's of docs/model.md §7, or one on a shipped arm.

    Parameters
    ----------
    name : str
        One of :data:`BUILTIN`: ``"sim1"``, ``"sim2"``, ``"experiment"``, ``"long-run"`` or
        ``"long-run-bounded"`` (built by the core, ``tlsmc._tlsmc.builtin``; ``long_run`` also
        works), or ``"ur5-track"``, ``"panda-track"``, ``"panda-payload"``, ``"fr3-track"``
        (:func:`arm_track`).
    duration : float, optional
        Only for the long runs: length in seconds (default 600).
    seed : int
        Only for the long runs: the seed of the random disturbance pulses.
    """
    key = name.replace("_", "-").lower()
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**64:
        raise ParameterError(f"parameter `seed` = {seed!r}: must be an integer in 0..2**64")
    if duration is not None and (isinstance(duration, bool) or not isinstance(duration, int | float)):
        raise ParameterError(f"parameter `duration` = {duration!r}: must be a number of seconds")
    if not key.startswith("long-run") and (duration is not None or seed != 0):
        raise ParameterError(f"parameters `duration` and `seed` apply only to long-run(-bounded), not {name!r}")
    if key in _tlsmc.BUILTIN:
        return Scenario(_tlsmc.builtin(key, duration=None if duration is None else float(duration), seed=seed))
    if key in ARM_BUILTIN:
        return arm_track(key)
    raise ParameterError(f"parameter `name` = {name!r}: must be one of {', '.join(BUILTIN)}")


MODELS = Path(__file__).parent / "models"
"""The robot models shipped with tlsmc (see ``models/README.md`` there)."""

#: The FR3's rotor inertia per joint [kg·m²], which its URDF has no place for: franky-sim's MJCF
#: (``models/fr3/fr3.xml``, its ``<default class="fr3">`` 0.195 and joints 5-7's own 0.074;
#: mujoco_menagerie's ``franka_fr3``, Apache-2.0, ``models/fr3/NOTICE``). ``fr3-track`` simulates
#: and computes its gains with it, so its plant and its gains are those of the arm it drives.
FR3_ARMATURE: tuple[float, ...] = (0.195, 0.195, 0.195, 0.195, 0.074, 0.074, 0.074)

# Joint-space sinusoids about a home pose, inside the joint limits, every joint moving at its own
# frequency. Home poses: the Panda's "ready" pose of franka_ros, the UR5's arm-up pose, and the
# FR3's start pose in franky-sim (its DEFAULT_INITIAL_JOINT_POS: where the simulated robot starts).
_ARMS: dict[str, dict[str, Any]] = {
    "ur5": {
        "plant": {"model": "urdf", "path": "ur5/ur5.urdf"},
        "home": [0.0, -1.5707963267948966, 1.5707963267948966, -1.5707963267948966, -1.5707963267948966, 0.0],
        "amplitude": [0.5, 0.4, 0.4, 0.5, 0.5, 0.6],
        "omega": [1.0, 1.2, 1.4, 1.6, 1.8, 2.0],
    },
    "panda": {
        "plant": {"model": "urdf", "path": "panda/panda.urdf", "tip": "panda_hand"},
        "home": [0.0, -0.7853981633974483, 0.0, -2.356194490192345, 0.0, 1.5707963267948966, 0.7853981633974483],
        "amplitude": [0.4, 0.3, 0.4, 0.3, 0.5, 0.4, 0.5],
        "omega": [1.0, 1.2, 1.4, 1.6, 1.8, 2.0, 2.2],
    },
    "fr3": {
        "plant": {"model": "urdf", "path": "fr3/fr3.urdf", "tip": "fr3_hand", "armature": list(FR3_ARMATURE)},
        "home": [0.0, 0.0, 0.0, -1.57, 0.0, 1.57, 0.785],
        "amplitude": [0.4, 0.3, 0.4, 0.3, 0.5, 0.4, 0.5],
        "omega": [1.0, 1.2, 1.4, 1.6, 1.8, 2.0, 2.2],
    },
}
#: The FR3's joint acceleration and jerk limits: libfranka's ``kMaxJointAcceleration`` (10 rad/s²)
#: and ``kMaxJointJerk`` (5000 rad/s³), ``franka/rate_limiting.h``, the same for every joint (its
#: velocity limits are the URDF's).
FR3_ACCELERATION_MAX = 10.0
FR3_JERK_MAX = 5000.0
START_FRACTION = 0.5
"""The start move of ``fr3-track`` runs at this fraction of the robot's velocity, acceleration and
jerk limits: a start, not a race, with room left for the controller's own corrections."""
#: The unknown load of ``panda-payload``: 2.5 kg, 10 cm beyond the hand frame, from t = 5 s.
PANDA_PAYLOAD: dict[str, Any] = {"mass": 2.5, "com": [0.0, 0.0, 0.1], "t_on": 5.0}


PPPD_OMEGA: float = _tlsmc.Arm.PPPD_OMEGA
"""PPPD's PD bandwidth on the arms [rad/s] (:func:`arm_pppd_gains`; the core's ``PPPD_OMEGA``)."""
PPPD_OMEGA_EPS: float = _tlsmc.Arm.PPPD_OMEGA_EPS
"""The bandwidth [rad/s] of PPPD's funnel term near its final bound on the arms (the core's
``PPPD_OMEGA_EPS``)."""


def arm_pppd_gains(arm: _tlsmc.Arm, home: Iterable[float]) -> dict[str, list[float]]:
    """PPPD's torque gains on an arm at the home pose, as a scenario's ``[controller.pppd]`` table
    takes them: ``kp = M_ii ω²``, ``kv = 2 M_ii ω``, ``k_eps = M_ii (ω_ε ρ∞)² / 4`` per joint
    (``M_ii`` the mass matrix diagonal there). The rules are the core's
    (``tlsmc_core::arm``, docs/model.md §5.4); this reads them from :meth:`tlsmc.Arm.model_gains`,
    which a scenario file on an arm applies by itself."""
    pppd = arm.model_gains(np.asarray(list(home), dtype=float))["controller"]["pppd"]
    return {k: _tolist(pppd[k]) for k in ("kp", "kv", "k_eps")}


def arm_m_bar(arm: _tlsmc.Arm, home: Iterable[float]) -> list[float]:
    """``M̄`` for the TDE controllers at the home pose: ``c · diag M(home)``, ``c`` the smallest
    eigenvalue of ``M(home)`` scaled to a unit diagonal (:meth:`tlsmc.Arm.nominal_inertia`, the
    core's rule of docs/model.md §5.4)."""
    return _tolist(arm.nominal_inertia(np.asarray(list(home), dtype=float)))


def arm_track(name: str) -> Scenario:
    """A built-in scenario on a shipped arm: ``"ur5-track"``, ``"panda-track"``,
    ``"panda-payload"`` (``panda-track`` with :data:`PANDA_PAYLOAD` switched on at 5 s) or
    ``"fr3-track"`` (the FR3 of franky-sim about its start pose, after a start move: the
    reference's ``[reference.start]``, at :data:`START_FRACTION` of the robot's limits).

    Every joint tracks ``amplitude·sin(ω t) + home`` from rest at ``home`` for 10 s at 1 kHz
    (5 RK4 substeps), ideal sensor, torque limits from the URDF. Gains: as for any arm from a
    model file, Table 2 except the parameters that scale with inertia, which the model's mass
    matrix at home sets (docs/model.md §5.4). A first choice, not a tuning (docs/results.md).
    """
    arm_key = name.split("-")[0]
    spec = _ARMS[arm_key]
    plant = dict(spec["plant"], path=str(MODELS / spec["plant"]["path"]))
    if name == "panda-payload":
        plant["payload"] = PANDA_PAYLOAD
    reference: dict[str, Any] = {"amplitude": spec["amplitude"], "omega": spec["omega"], "offset": spec["home"]}
    if arm_key == "fr3":
        # From rest to the sinusoid's first point (where it moves at A·ω): a jerk-limited move first.
        kw = {k: v for k, v in plant.items() if k in ("base", "tip", "armature")}
        arm = _tlsmc.Arm.from_urdf(plant["path"], **kw)
        n = arm.joints
        reference["start"] = {
            "velocity": _tolist(START_FRACTION * arm.velocity_limits),
            "acceleration": [START_FRACTION * FR3_ACCELERATION_MAX] * n,
            "jerk": [START_FRACTION * FR3_JERK_MAX] * n,
        }
    doc = {
        "name": name,
        "plant": plant,
        "loop": {"ts": 1e-3, "substeps": 5, "duration": 10.0},
        "initial": {"theta": spec["home"]},
        "reference": reference,
    }
    return Scenario.from_dict(doc, source=f"<built-in {name}>")


def sim1() -> Scenario:
    """``builtin("sim1")``: the 2-DOF arm tracking two sinusoids, 10 s."""
    return builtin("sim1")


def sim2() -> Scenario:
    """``builtin("sim2")``: sim1 with a 100 N·m pulse on joint 2 at 6.0–6.2 s."""
    return builtin("sim2")


def experiment() -> Scenario:
    """``builtin("experiment")``: the joint-1 target with a 5760 ppr encoder, 10 s."""
    return builtin("experiment")


def long_run(duration: float = 600.0, seed: int = 0) -> Scenario:
    """``builtin("long-run")``: the experiment with seeded random disturbance pulses."""
    return builtin("long-run", duration=duration, seed=seed)


def load(path: str | os.PathLike[str]) -> Scenario:
    """Reads a TOML scenario file (see :meth:`Scenario.from_toml`)."""
    return Scenario.from_toml(path)
