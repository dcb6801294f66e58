"""Scenario files: the TOML reader (every key checked, sizes capped) and the annotated export.

The reader turns the plain data of a file into the parts of a :class:`tlsmc.Scenario` (see the
layout in :mod:`tlsmc.scenarios`); the export writes every key with its meaning, unit and rule.
Nothing in a file is executed. Every error names the file, the key and the rule.
"""

from __future__ import annotations

import functools
import math
import os
import re
import stat
import tomllib
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple, NoReturn

import numpy as np

from tlsmc import _tlsmc
from tlsmc._tlsmc import ParameterError, ScenarioError
from tlsmc._toml import Commented, dumps

if TYPE_CHECKING:
    from tlsmc.mujoco_plant import MujocoPlant

ControllerClass = type[_tlsmc.Proposed] | type[_tlsmc.RLTDE] | type[_tlsmc.MLTDE] | type[_tlsmc.PPPD]
#: A file's ``[controller.<name>]`` tables: the core's controllers by lower-case name.
_TABLES: dict[str, ControllerClass] = {name.lower(): cls for name, cls in _tlsmc.CONTROLLER_CLASSES.items()}
_PLANTS: dict[str, tuple[type[_tlsmc.TwoLink] | type[_tlsmc.JointOne], int]] = {
    "two-link": (_tlsmc.TwoLink, 2),
    "joint-one": (_tlsmc.JointOne, 1),
}

MAX_FILE_BYTES = 1 << 20
"""Largest scenario file read (bytes)."""
MAX_SAMPLES = 10_000_000
"""Most samples one run may record (``duration / ts``): 10⁴ s at 1 ms, ~1 GB of record."""
MAX_SUBSTEPS: int = _tlsmc.MAX_SUBSTEPS
"""Most RK4 substeps per sample: the core's one maximum."""
MAX_PULSES = 100_000
MAX_EXPONENT = 999
"""Largest exponent numerator or denominator (``p1, q1, p2, q2``) a file may set."""
MAX_NAME: int = _tlsmc.MAX_NAME
"""Longest scenario name (characters): the bindings' one maximum."""
MAX_DELAY: int = _tlsmc.MAX_DELAY
MAX_PPR: int = _tlsmc.MAX_PPR
#: The keys of ``[reference.start]``, the start move's limits.
START_KEYS = ("velocity", "acceleration", "jerk")
"""Longest measurement or torque delay (samples): the core's one maximum."""
NAME_RULE = (
    f"must be 1 to {MAX_NAME} letters, digits, '.', '_' or '-', start with a letter or digit, "
    "not end with '.', and not be a reserved device name (CON, NUL, COM1, ...): "
    "`tlsmc run` names its output files after it"
)
"""The rule a scenario's ``name`` follows, so that it is always a safe file-name stem."""
_NAME = re.compile(rf"[A-Za-z0-9](?:[A-Za-z0-9._-]{{0,{MAX_NAME - 2}}}[A-Za-z0-9_-])?")
_RESERVED = re.compile(r"(?i)(CON|PRN|AUX|NUL|COM[0-9]|LPT[0-9])(\..*)?")


class Reader:
    """Checks one scenario document, naming the source and the dotted key in every error."""

    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, key: str, rule: str, value: Any = ...) -> NoReturn:
        shown = "" if value is ... else f" = {_show(value)}"
        raise ScenarioError(f"{self.source}: `{key}`{shown}: {rule}")

    def table(
        self, parent: Mapping[str, Any], key: str, path: str, allowed: Iterable[str], *, required: bool
    ) -> dict[str, Any]:
        full = f"{path}.{key}" if path else key
        if key not in parent:
            if required:
                self.fail(full, "this table is required")
            return {}
        value = parent[key]
        if not isinstance(value, dict):
            self.fail(full, "must be a table", value)
        self.known(value, full, allowed)
        return value

    def known(self, t: Mapping[str, Any], path: str, allowed: Iterable[str]) -> None:
        allowed = list(allowed)
        for k in t:
            if k not in allowed:
                where = f"{path}.{k}" if path else k
                self.fail(where, f"unknown key (allowed here: {', '.join(allowed)})")

    def number(
        self,
        t: Mapping[str, Any],
        key: str,
        path: str,
        *,
        default: float | None = None,
        lo: float | None = None,
        hi: float | None = None,
        positive: bool = False,
    ) -> float:
        full = f"{path}.{key}"
        if key not in t:
            if default is None:
                self.fail(full, "is required")
            return default
        v = t[key]
        if isinstance(v, bool) or not isinstance(v, int | float):
            self.fail(full, "must be a number", v)
        x = self.to_float(full, v)
        if math.isnan(x):
            self.fail(full, "must not be NaN", v)
        if positive and not x > 0:
            self.fail(full, "must be > 0", v)
        if lo is not None and x < lo:
            self.fail(full, f"must be >= {lo}", v)
        if hi is not None and x > hi:
            self.fail(full, f"must be <= {hi}", v)
        return x

    def integer(self, t: Mapping[str, Any], key: str, path: str, *, default: int | None, lo: int, hi: int) -> int:
        full = f"{path}.{key}"
        if key not in t:
            if default is None:
                self.fail(full, "is required")
            return default
        v = t[key]
        if isinstance(v, bool) or not isinstance(v, int):
            self.fail(full, "must be an integer", v)
        if not lo <= v <= hi:
            self.fail(full, f"must be an integer in {lo}..={hi}", v)
        return v

    def vector(
        self, t: Mapping[str, Any], key: str, path: str, n: int, *, default: float | list[float] | None
    ) -> float | list[float]:
        full = f"{path}.{key}"
        if key not in t:
            if default is None:
                self.fail(full, "is required")
            return default
        v = t[key]
        if isinstance(v, int | float) and not isinstance(v, bool):
            return self.to_float(full, v)
        if not isinstance(v, list):
            self.fail(full, f"must be a number or a list of {n} numbers (one per joint)", v)
        if len(v) != n:
            self.fail(full, f"has {len(v)} values: must be one number or {n} (one per joint)")
        for i, x in enumerate(v):
            if isinstance(x, bool) or not isinstance(x, int | float):
                self.fail(f"{full}[{i}]", "must be a number", x)
        return [self.to_float(f"{full}[{i}]", x) for i, x in enumerate(v)]

    def to_float(self, key: str, v: int | float) -> float:
        """A TOML number as a float; an integer too large for one is refused, not overflowed."""
        try:
            return float(v)
        except OverflowError:
            self.fail(key, "is too large for a floating-point number", v)


def name_problem(name: object) -> str | None:
    """Why ``name`` cannot be a scenario's name (:data:`NAME_RULE`), or ``None`` if it can.

    A name becomes the stem of ``tlsmc run``'s output files, so it must never be a path: no
    separators, no ``..``, no absolute path, no NUL or control characters, no reserved device
    name."""
    if isinstance(name, str) and _NAME.fullmatch(name) and not _RESERVED.fullmatch(name):
        return None
    return NAME_RULE


def safe_name(stem: str) -> str:
    """A valid scenario name made from a file's stem (a name the user did not write, so it is
    made safe rather than refused): runs of other characters become ``_``."""
    name = re.sub(r"[^A-Za-z0-9._-]+", "_", stem).strip("._-")[:MAX_NAME].rstrip(".")
    return name if name_problem(name) is None else "scenario"


def _show(v: Any) -> str:
    text = repr(v)
    return text if len(text) <= 60 else text[:57] + "..."


def _param_kinds(cls: ControllerClass) -> dict[str, str]:
    """Which keyword of a controller class is per-joint, an integer, or a plain number."""
    kinds: dict[str, str] = {}
    for name, value in cls(joints=1).params.items():
        if isinstance(value, np.ndarray) or value is None:
            kinds[name] = "vector"
        elif isinstance(value, int):
            kinds[name] = "integer"
        else:
            kinds[name] = "number"
    return kinds


class ModelRule(NamedTuple):
    """One controller parameter an arm's model sets (docs/model.md §5.4): the rule in words, the
    value it gives at the initial pose, and whether the file set its own value instead."""

    rule: str
    value: list[float]
    from_file: bool


class Parts(NamedTuple):
    """What a scenario file holds: the keyword arguments of :class:`tlsmc.Scenario`."""

    raw: _tlsmc.RawScenario
    controllers: list[str]
    montecarlo: dict[str, Any] | None
    plant: MujocoPlant | None
    plant_table: dict[str, Any] | None
    model_rules: dict[str, ModelRule] | None


def read_text(path: str | os.PathLike[str]) -> str:
    """The text of a scenario file, refused if it is unreadable, not a regular file, too large
    or not UTF-8."""
    p = Path(path)
    source = str(p)
    try:
        # Opened without blocking and checked before reading: a FIFO or a terminal given as a
        # scenario would otherwise wait for a writer for ever.
        fd = os.open(p, os.O_RDONLY | os.O_NONBLOCK)
        with os.fdopen(fd, "rb") as f:
            if not stat.S_ISREG(os.fstat(f.fileno()).st_mode):
                raise ScenarioError(f"{source}: not a regular file")
            data = f.read(MAX_FILE_BYTES + 1)
    except OSError as e:
        raise ScenarioError(f"{source}: cannot read: {e.strerror or e}") from e
    if len(data) > MAX_FILE_BYTES:
        raise ScenarioError(f"{source}: file is larger than {MAX_FILE_BYTES} bytes")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise ScenarioError(f"{source}: not UTF-8 text ({e.reason} at byte {e.start})") from e


def parse(text: str, *, source: str) -> dict[str, Any]:
    """The TOML document of ``text`` (``source`` names it in errors)."""
    if len(text) > MAX_FILE_BYTES:
        raise ScenarioError(f"{source}: text is longer than {MAX_FILE_BYTES} characters")
    # One leading byte-order mark (some Windows editors write it) is not part of the TOML.
    text = text.removeprefix("\ufeff")
    try:
        return tomllib.loads(text)
    except ValueError as e:  # TOMLDecodeError, or an integer too long to convert
        raise ScenarioError(f"{source}: not valid TOML: {e}") from e
    except RecursionError as e:
        raise ScenarioError(f"{source}: arrays or tables nested too deeply to read") from e


def read(doc: Mapping[str, Any], *, source: str) -> Parts:
    """Checks the plain data of a scenario file and builds its parts (see :mod:`tlsmc.scenarios`)."""
    r = Reader(source)
    if not isinstance(doc, Mapping):
        r.fail("(top level)", "must be a table")
    r.known(
        doc,
        "",
        [
            "name",
            "controllers",
            "plant",
            "loop",
            "initial",
            "reference",
            "sensor",
            "actuator",
            "disturbance",
            "controller",
            "montecarlo",
        ],
    )

    name = doc.get("name", safe_name(Path(source).stem) if source.endswith(".toml") else "scenario")
    problem = name_problem(name)
    if problem is not None:
        r.fail("name", problem, name)

    controllers = doc.get("controllers", list(_tlsmc.CONTROLLERS))
    if not isinstance(controllers, list) or not controllers:
        r.fail("controllers", f"must be a non-empty list of names ({', '.join(_tlsmc.CONTROLLERS)})", controllers)
    for i, c in enumerate(controllers):
        if not isinstance(c, str) or c.lower() not in _TABLES:
            r.fail(f"controllers[{i}]", f"must be one of {', '.join(_tlsmc.CONTROLLERS)}", c)

    # Plant: fixes the joint count.
    plant_t = doc.get("plant")
    if not isinstance(plant_t, dict):
        r.fail("plant", 'this table is required (with model = "two-link" or "joint-one")')
    model = plant_t.get("model")
    python_plant: MujocoPlant | None = None
    plant_table: dict[str, Any] | None = None
    plant: Any
    options: dict[str, Any] = {}
    if not isinstance(model, str) or model not in (*_PLANTS, *_MODEL_PLANTS):
        r.fail("plant.model", f"must be one of {', '.join([*_PLANTS, *_MODEL_PLANTS])}", model)
    if model in _MODEL_PLANTS:
        plant, python_plant, plant_table = _read_model_plant(r, plant_t)
        n = plant.joints
    else:
        plant_cls, n = _PLANTS[model]
        plant_keys = list(plant_cls().params)
        r.known(plant_t, "plant", ["model", *plant_keys, "scale", "payload"])
        plant_kw = {k: r.number(plant_t, k, "plant") for k in plant_keys if k in plant_t}
        scale_t = r.table(plant_t, "scale", "plant", ["mass", "length", "friction"], required=False)
        for k in scale_t:
            options[f"plant.scale.{k}"] = r.number(scale_t, k, "plant.scale", positive=k != "friction", lo=0.0)
        # A radius means something only for the single joint (the arm carries it at its tip).
        payload_keys = ["mass", "radius"] if model == "joint-one" else ["mass"]
        payload_t = r.table(plant_t, "payload", "plant", payload_keys, required=False)
        for k in payload_t:
            options[f"plant.payload.{k}"] = r.number(payload_t, k, "plant.payload", lo=0.0)
        plant = _build(r, "plant", lambda: plant_cls(**plant_kw))

    loop_t = r.table(doc, "loop", "", ["ts", "substeps", "duration", "tau_max"], required=True)
    ts = r.number(loop_t, "ts", "loop", default=1e-3, positive=True, hi=1.0)
    substeps = r.integer(loop_t, "substeps", "loop", default=5, lo=1, hi=MAX_SUBSTEPS)
    duration = r.number(loop_t, "duration", "loop", positive=True)
    if duration / ts > MAX_SAMPLES:
        r.fail("loop.duration", f"duration / ts = {duration / ts:.3g} samples: must be at most {MAX_SAMPLES}", duration)
    tau_default = None if "tau_max" in loop_t else _model_tau_max(r, plant)
    tau_max = r.vector(loop_t, "tau_max", "loop", n, default=tau_default)

    init_t = r.table(doc, "initial", "", ["theta", "theta_dot"], required=False)
    theta0 = r.vector(init_t, "theta", "initial", n, default=0.0)
    theta_dot0 = r.vector(init_t, "theta_dot", "initial", n, default=0.0)

    ref_t = r.table(doc, "reference", "", ["amplitude", "omega", "phase", "offset", "start"], required=True)
    ref_kw = {k: r.vector(ref_t, k, "reference", n, default=0.0) for k in ("amplitude", "omega", "phase", "offset")}
    reference = _build(r, "reference", lambda: _tlsmc.Sinusoid(joints=n, **ref_kw))
    # The start move (Ruckig, in the core): from [initial] to the sinusoid's first point.
    start_t = r.table(ref_t, "start", "reference", START_KEYS, required=False)
    start: dict[str, Any] | None = None
    if start_t:
        start = {k: r.vector(start_t, k, "reference.start", n, default=None) for k in START_KEYS}

    loop_options = ["delay", "noise_theta", "noise_theta_dot", "noise_seed"]
    sens_t = r.table(doc, "sensor", "", ["model", "quantum", "ppr", "cutoff_hz", *loop_options], required=False)
    sensor_model = sens_t.get("model", "ideal")
    if not isinstance(sensor_model, str):
        r.fail("sensor.model", 'must be "ideal" or "encoder"', sensor_model)
    quantum: float | None = None
    cutoff_hz = math.inf
    for k in loop_options:
        if k in sens_t:
            if k in ("delay", "noise_seed"):
                hi = MAX_DELAY if k == "delay" else 2**64 - 1
                options[f"sensor.{k}"] = r.integer(sens_t, k, "sensor", default=None, lo=0, hi=hi)
            else:
                options[f"sensor.{k}"] = r.number(sens_t, k, "sensor", lo=0.0)
    act_t = r.table(doc, "actuator", "", ["delay"], required=False)
    if "delay" in act_t:
        options["actuator.delay"] = r.integer(act_t, "delay", "actuator", default=None, lo=0, hi=MAX_DELAY)
    if sensor_model == "ideal":
        r.known(sens_t, "sensor", ["model", *loop_options])
    elif sensor_model == "encoder":
        if ("quantum" in sens_t) == ("ppr" in sens_t):
            r.fail("sensor", "an encoder needs exactly one of `quantum` (rad) or `ppr` (pulses per revolution)")
        if "ppr" in sens_t:
            # Pulses per revolution: a count (the resolution is 2π over it).
            quantum = 2 * math.pi / r.integer(sens_t, "ppr", "sensor", default=None, lo=1, hi=MAX_PPR)
        else:
            quantum = r.number(sens_t, "quantum", "sensor", positive=True, hi=1e3)
        cutoff_hz = r.number(sens_t, "cutoff_hz", "sensor", default=math.inf, positive=True)
    else:
        r.fail("sensor.model", 'must be "ideal" or "encoder"', sensor_model)

    dist_t = r.table(doc, "disturbance", "", ["pulses", "poisson"], required=False)
    pulses = _read_pulses(r, dist_t, n)
    if "poisson" in dist_t:
        pulses += _read_poisson(r, dist_t, n, duration)
    if len(pulses) > MAX_PULSES:
        r.fail("disturbance", f"has {len(pulses)} pulses: must be at most {MAX_PULSES}")
    disturbance = _build(r, "disturbance", lambda: _tlsmc.PulseTrain(pulses, joints=n))

    ctrl_t = r.table(doc, "controller", "", list(_TABLES), required=False)
    # An arm from a model file: the parameters that scale with inertia come from its mass matrix
    # at the initial pose unless the file sets them (docs/model.md §5.4).
    model_rules = _model_rules(r, plant, theta0, n, ctrl_t) if isinstance(plant, _tlsmc.Arm) else None
    built: dict[str, _tlsmc.Controller] = {}
    for key, ccls in _TABLES.items():
        if key not in ctrl_t and model_rules is None:
            continue
        path = f"controller.{key}"
        table = ctrl_t.get(key, {})
        if not isinstance(table, dict):
            r.fail(path, "must be a table", table)
        kinds = _param_kinds(ccls)
        r.known(table, path, kinds)
        kw: dict[str, Any] = {"ts": ts, "tau_max": tau_max}
        for dotted, rule in (model_rules or {}).items():
            if dotted.startswith(f"{path}.") and not rule.from_file:
                kw[dotted.rsplit(".", 1)[1]] = rule.value
        for pname, kind in kinds.items():
            if pname not in table:
                continue
            if kind == "vector":
                kw[pname] = r.vector(table, pname, path, n, default=None)
            elif kind == "integer":
                kw[pname] = r.integer(table, pname, path, default=None, lo=1, hi=MAX_EXPONENT)
            else:
                kw[pname] = r.number(table, pname, path)
        built[key] = _build(r, path, functools.partial(ccls, joints=n, **kw))

    raw = _build(
        r,
        "loop",
        lambda: _tlsmc.RawScenario(
            name,
            plant,
            reference,
            theta0=theta0,
            theta_dot0=theta_dot0,
            disturbance=disturbance,
            ts=ts,
            substeps=substeps,
            duration=duration,
            tau_max=tau_max,
            quantum=quantum,
            cutoff_hz=cutoff_hz,
            start=start,
            **built,
        ),
    )
    if options:
        raw = _build(r, "plant/sensor/actuator options", lambda: raw.variant(options))
    montecarlo = None
    if "montecarlo" in doc:
        from tlsmc.montecarlo import read_montecarlo

        montecarlo = read_montecarlo(r, doc["montecarlo"], n, raw)
    return Parts(
        raw,
        controllers=controllers,
        montecarlo=montecarlo,
        plant=python_plant,
        plant_table=plant_table,
        model_rules=model_rules,
    )


def _model_tau_max(r: Reader, plant: Any) -> list[float] | None:
    """``loop.tau_max`` of an arm from a model file when the file leaves it out: the model's
    effort limits, refused (naming the joints) where the model gives none."""
    if not isinstance(plant, _tlsmc.Arm):
        return None
    limits = [float(x) for x in plant.tau_max]
    missing = [name for name, x in zip(plant.joint_names, limits, strict=True) if not math.isfinite(x)]
    if missing:
        r.fail(
            "loop.tau_max",
            f"is required: the model gives no effort limit for joint(s) {', '.join(missing)} "
            "(set tau_max in [loop], one number or one per joint, N·m)",
        )
    return limits


def _model_rules(
    r: Reader, arm: _tlsmc.Arm, theta0: float | list[float], n: int, ctrl_t: Mapping[str, Any]
) -> dict[str, ModelRule]:
    """The model-derived parameters of every controller (``Arm.model_gains`` at ``theta0``), by
    dotted key."""
    theta = np.broadcast_to(np.asarray(theta0, dtype=float), (n,))
    gains = _build(r, "initial", lambda: arm.model_gains(theta))
    out: dict[str, ModelRule] = {}
    for ctrl, param, rule in _tlsmc.Arm.MODEL_RULES:
        table = ctrl_t.get(ctrl, {})
        from_file = isinstance(table, dict) and param in table
        out[f"controller.{ctrl}.{param}"] = ModelRule(rule, _floats(gains["controller"][ctrl][param]), from_file)
    return out


def _floats(v: Any) -> list[float]:
    return [float(x) for x in np.asarray(v, dtype=float).ravel()]


_MODEL_PLANTS = ("urdf", "mujoco")


def _model_path(r: Reader, plant_t: Mapping[str, Any]) -> Path:
    """``plant.path``, relative to the scenario file's folder (or absolute)."""
    path = plant_t.get("path")
    if not isinstance(path, str) or not path:
        r.fail("plant.path", "must be the path of the model file (relative to this file)", path)
    p = Path(path)
    if not p.is_absolute() and r.source.endswith(".toml"):
        p = Path(r.source).parent / p
    try:
        found = p.is_file()
    except OSError as e:  # a name too long for the file system (ENAMETOOLONG), a loop of links
        found = False
        r.fail("plant.path", f"cannot be read: {e.strerror or e}", path[:200] + ("…" if len(path) > 200 else ""))
    if not found:
        r.fail("plant.path", f"no such file: {p}", path)
    return p


def _read_model_plant(r: Reader, plant_t: Mapping[str, Any]) -> tuple[_tlsmc.Arm, MujocoPlant | None, dict[str, Any]]:
    """``[plant] model = "urdf"`` (our own dynamics) or ``"mujoco"`` (MuJoCo steps the plant;
    the scenario's ``raw.plant`` is then the file's rigid bodies as an Arm). Returns the Arm,
    the MuJoCo plant if any, and the table as ``to_dict`` writes it back (absolute path)."""
    model = plant_t["model"]
    keys = ["model", "path", "gravity"]
    if model == "urdf":
        keys += ["base", "tip", "locked", "payload"]
    r.known(plant_t, "plant", keys)
    path = _model_path(r, plant_t)
    table: dict[str, Any] = {"model": model, "path": str(path.resolve())}
    gravity = [0.0, 0.0, -9.81]
    if "gravity" in plant_t:
        g = r.vector(plant_t, "gravity", "plant", 3, default=None)
        if not isinstance(g, list):
            r.fail("plant.gravity", "must be a list of 3 numbers (m/s²)", g)
        gravity = g
        table["gravity"] = g
    if model == "mujoco":
        from tlsmc.mujoco_plant import MujocoPlant

        mj = _build(r, "plant", lambda: MujocoPlant(path, gravity=gravity if "gravity" in plant_t else None))
        return _build(r, "plant", mj.arm), mj, table
    kw: dict[str, Any] = {"gravity": gravity}
    for key in ("base", "tip"):
        if key in plant_t:
            v = plant_t[key]
            if not isinstance(v, str) or not v:
                r.fail(f"plant.{key}", "must be a link name", v)
            kw[key] = table[key] = v
    if "locked" in plant_t:
        locked = plant_t["locked"]
        if not isinstance(locked, dict):
            r.fail("plant.locked", "must be a table of joint name = position (rad or m)", locked)
        kw["locked"] = table["locked"] = {k: r.number(locked, k, "plant.locked") for k in locked}
    if "payload" in plant_t:
        pt = r.table(plant_t, "payload", "plant", ["mass", "com", "inertia", "t_on"], required=True)
        payload: dict[str, Any] = {"mass": r.number(pt, "mass", "plant.payload", lo=0.0)}
        if "com" in pt:
            payload["com"] = r.vector(pt, "com", "plant.payload", 3, default=None)
        if "inertia" in pt:
            rows = pt["inertia"]
            if not (
                isinstance(rows, list) and len(rows) == 3 and all(isinstance(x, list) and len(x) == 3 for x in rows)
            ):
                r.fail(
                    "plant.payload.inertia",
                    "must be a 3×3 matrix: 3 lists of 3 numbers (kg·m², about the centre of mass)",
                    rows,
                )
            payload["inertia"] = [[r.to_float("plant.payload.inertia", x) for x in row] for row in rows]
        payload["t_on"] = r.number(pt, "t_on", "plant.payload", default=-math.inf)
        kw["payload"] = table["payload"] = payload
    arm = _build(r, "plant", lambda: _tlsmc.Arm.from_urdf(path, **kw))
    return arm, None, table


def _build(r: Reader, table: str, make: Callable[[], Any]) -> Any:
    """Calls a binding constructor, turning its error into one that names the file and table."""
    try:
        return make()
    except (ParameterError, ValueError, TypeError, OSError) as e:
        raise ScenarioError(f"{r.source}: [{table}]: {e}") from e


def _read_pulses(r: Reader, dist_t: Mapping[str, Any], n: int) -> list[tuple[int, float, float, float]]:
    raw = dist_t.get("pulses", [])
    if not isinstance(raw, list):
        r.fail("disturbance.pulses", "must be a list of tables {joint, start, width, amplitude}", raw)
    if len(raw) > MAX_PULSES:
        r.fail("disturbance.pulses", f"has {len(raw)} entries: must be at most {MAX_PULSES}")
    out = []
    for i, p in enumerate(raw):
        path = f"disturbance.pulses[{i}]"
        if not isinstance(p, dict):
            r.fail(path, "must be a table {joint, start, width, amplitude}", p)
        r.known(p, path, ["joint", "start", "width", "amplitude"])
        joint = r.integer(p, "joint", path, default=None, lo=0, hi=n - 1)
        out.append(
            (
                joint,
                r.number(p, "start", path, lo=0.0),
                r.number(p, "width", path, positive=True),
                r.number(p, "amplitude", path),
            )
        )
    return out


def _read_poisson(
    r: Reader, dist_t: Mapping[str, Any], n: int, duration: float
) -> list[tuple[int, float, float, float]]:
    path = "disturbance.poisson"
    t = r.table(
        dist_t, "poisson", "disturbance", ["joint", "rate", "amplitude", "width", "seed", "duration"], required=True
    )
    joint = r.integer(t, "joint", path, default=0, lo=0, hi=n - 1)
    rate = r.number(t, "rate", path, positive=True)
    amplitude = r.number(t, "amplitude", path, lo=0.0)
    width = t.get("width")
    if not (
        isinstance(width, list)
        and len(width) == 2
        and all(isinstance(w, int | float) and not isinstance(w, bool) for w in width)
    ):
        r.fail(f"{path}.width", "must be [min, max] in seconds", width)
    seed = r.integer(t, "seed", path, default=0, lo=0, hi=2**64 - 1)
    span = r.number(t, "duration", path, default=duration, positive=True)
    if rate * span > MAX_PULSES / 2:
        r.fail(
            f"{path}.rate",
            f"rate × duration = {rate * span:.3g} pulses expected: must be at most {MAX_PULSES // 2}",
            rate,
        )
    train = _build(
        r,
        path,
        lambda: _tlsmc.PulseTrain.poisson(
            joint=joint,
            rate=rate,
            amplitude=amplitude,
            width=(r.to_float(f"{path}.width[0]", width[0]), r.to_float(f"{path}.width[1]", width[1])),
            duration=span,
            seed=seed,
            joints=n,
        ),
    )
    return list(train.pulses)


# --- annotated export: every key with its meaning, unit and rule (docs/model.md) ------------------

_TOML_HEADER = """tlsmc scenario {name!r}: every key with its value, unit and rule. Edit it, then
  tlsmc run FILE.toml
The equations behind the keys are in docs/model.md (section numbers below). Per-joint values are
one number (every joint) or a list with one per joint. A commented-out key (# key = value) is an
option that is off: remove the "# " to switch it on. A controller key left out takes its Table 2
value, except on an arm from a model file, where the ones that scale with inertia come from its
mass matrix at the initial pose (docs/model.md §5.4). SI units: rad, rad/s, N·m, s."""

#: Comment above each key of an exported scenario: meaning [unit]; rule (docs/model.md section).
KEY_NOTES: dict[str, str] = {
    "name": f"scenario name, shown in tables and figures; 1 to {MAX_NAME} characters",
    "controllers": f"the controllers `tlsmc run` runs; any of {', '.join(_tlsmc.CONTROLLERS)}",
    "plant": "the plant (docs/model.md §2-3)",
    "plant.model": (
        '"two-link" (the 2-DOF arm of Appendix C), "joint-one" (the joint-1 target), "urdf" (any serial arm,\n'
        'our rigid-body dynamics) or "mujoco" (an MJCF model stepped by MuJoCo)'
    ),
    "plant.l1": "link 1 length [m]; > 0 (Table 1)",
    "plant.l2": "link 2 length [m]; > 0 (Table 1)",
    "plant.m1": "link 1 mass [kg]; > 0 (Table 1)",
    "plant.m2": "link 2 mass [kg]; > 0 (Table 1)",
    "plant.a1": "joint 1 viscous friction [N·m·s/rad]; >= 0 (Table 1)",
    "plant.a2": "joint 2 viscous friction [N·m·s/rad]; >= 0 (Table 1)",
    "plant.g": "gravitational acceleration [m/s²]; >= 0",
    "plant.j": "joint inertia J [kg·m²]; > 0",
    "plant.b": "viscous friction b [N·m·s/rad]; >= 0",
    "plant.fc": "Coulomb friction level Fc [N·m]; >= 0",
    "plant.omega_c": "velocity scale of the smoothed Coulomb friction Fc·tanh(θ̇/ω_c) [rad/s]; > 0",
    "loop": "the sampled-data loop (docs/model.md §6)",
    "loop.ts": "sample time Ts, also every controller's unless it sets its own [s]; 0 < ts <= 1",
    "loop.substeps": "RK4 steps per sample (h = ts/substeps); integer in 1..=1000",
    "loop.duration": "run length [s]; > 0, at most 10 million samples (duration/ts)",
    "loop.tau_max": "actuator limit |τ| <= tau_max, also every controller's output limit [N·m]; per joint, > 0",
    "initial": "the plant state at t = 0",
    "initial.theta": "joint angles θ(0) [rad]; per joint",
    "initial.theta_dot": "joint velocities θ̇(0) [rad/s]; per joint",
    "reference": "desired angle amplitude·sin(omega·t + phase) + offset, per joint (docs/model.md §7)",
    "reference.amplitude": "amplitude [rad]; per joint, finite",
    "reference.omega": "angular frequency [rad/s]; per joint, finite",
    "reference.phase": "phase [rad]; per joint, finite",
    "reference.offset": "offset [rad]; per joint, finite",
    "reference.start": (
        "a jerk-limited move (Ruckig) from [initial] to the sinusoid's first point (its angle, velocity and\n"
        "acceleration), before it: the sinusoid then runs from the move's end, θ_d(t) = sinusoid(t - T)"
    ),
    "reference.start.velocity": "the move's limit |θ̇_d| <= velocity [rad/s]; per joint, > 0, >= |θ̇_d(0)|",
    "reference.start.acceleration": "the move's limit |θ̈_d| <= acceleration [rad/s²]; per joint, > 0, >= |θ̈_d(0)|",
    "reference.start.jerk": "the move's limit on the jerk of θ_d [rad/s³]; per joint, > 0",
    "sensor": "what the controller measures (docs/model.md §6.1)",
    "sensor.quantum": "encoder resolution [rad]; > 0 (or ppr = pulses per revolution instead, an integer >= 1)",
    "sensor.cutoff_hz": "velocity low-pass cut-off f_c [Hz]; > 0, inf = no filter",
    "disturbance": "disturbance torque τ_d (enters as in eq. (1), opposing τ) (docs/model.md §7)",
    "disturbance.pulses": (
        "rectangular pulses: joint (0-based), start [s] >= 0, width [s] > 0, amplitude [N·m];\n"
        "each acts for start <= t < start + width; overlapping pulses add"
    ),
    "disturbance.poisson": "seeded random pulses (a Poisson process), added to `pulses`",
    "disturbance.poisson.joint": "the joint they act on (0-based)",
    "disturbance.poisson.rate": "mean arrivals per second [1/s]; > 0",
    "disturbance.poisson.amplitude": "each pulse's amplitude is uniform in ±amplitude [N·m]; >= 0",
    "disturbance.poisson.width": "each pulse's width is uniform in [min, max] [s]",
    "disturbance.poisson.seed": "seed of the generator (the same pulses on every platform); integer >= 0",
    "disturbance.poisson.duration": "pulses start within [0, duration) [s]; > 0; default: loop.duration",
    "controller": "controller parameters; a key left out takes the value of Table 2 (docs/model.md §4-5)",
    "controller.proposed": "the proposed controller, eqs. (3)-(17) (docs/model.md §4)",
    "controller.proposed.m_bar": "nominal inertia M̄ of the TDE, eq. (8) [kg·m²]; per joint, > 0",
    "controller.proposed.k0_bar": "nominal sliding gain k̄0, eq. (15) [1/s]; per joint, > 0",
    "controller.proposed.k1_bar": "nominal driving gain k̄1, eq. (10) [1/s]; per joint, >= 0",
    "controller.proposed.k2_bar": "nominal robust gain k̄2, eq. (11) [rad/s²]; per joint, >= 0",
    "controller.proposed.eta0": "leakage rate η0 of ǩ0, eq. (16) [1/s]; per joint, >= 0, ts·η0 < 1",
    "controller.proposed.eta1": "leakage rate η1 of ǩ1, eq. (14) [1/s]; per joint, >= 0, ts·η1 < 1",
    "controller.proposed.eta2": "leakage rate η2 of ǩ2, eq. (14) [1/s]; per joint, >= 0, ts·η2 < 1",
    "controller.proposed.xi_s": "excitation rate Ξs of ǩ1, ǩ2, eq. (14) [SI, as the law is written]; per joint, >= 0",
    "controller.proposed.xi_e": "excitation rate Ξe of ǩ0, eq. (16) [SI, as the law is written]; per joint, >= 0",
    "controller.proposed.xi_0": "damping rate Ξ0 of ǩ0, eq. (16) [SI, as the law is written]; per joint, >= 0",
    "controller.proposed.p1": "manifold exponent r1 = p1/q1, eq. (4); odd integers, q1 < p1 < 2·q1",
    "controller.proposed.q1": "manifold exponent r1 = p1/q1, eq. (4); odd integer",
    "controller.proposed.p2": "learning-law exponent r2 = p2/q2, eq. (14); odd integers, p2 < q2",
    "controller.proposed.q2": "learning-law exponent r2 = p2/q2, eq. (14); odd integer",
    "controller.proposed.boundary_layer": (
        "boundary layer φ: sgn(s) -> sat(s/φ) in (11) and (17) [rad/s]; per joint, > 0; off: sgn(s)"
    ),
    "controller.proposed.k0_var_max": "bound |ǩ0| <= k0_var_max [1/√s]; per joint, >= 0; off: unbounded",
    "controller.proposed.k1_var_max": "bound |ǩ1| <= k1_var_max [1/s]; per joint, >= 0; off: unbounded",
    "controller.proposed.k2_var_max": "bound |ǩ2| <= k2_var_max [rad/s²]; per joint, >= 0; off: unbounded",
    "controller.rltde": "RLTDE, eq. (29) (docs/model.md §5.1)",
    "controller.rltde.m_bar": "nominal inertia M̄ of the TDE [kg·m²]; per joint, > 0",
    "controller.rltde.kc0": "sliding gain Kc0 [1/s]; per joint, > 0",
    "controller.rltde.kc1": "driving gain Kc1 [1/s]; per joint, >= 0",
    "controller.rltde.kc2_init": "start value of the learned robust gain k̂c2 [rad/s²]; per joint, >= 0",
    "controller.rltde.chi": "sliding band χ of the switch sgn(max|s| - χ) [rad/s]; one number, > 0",
    "controller.rltde.phi": "learning rate φ (φ·|s|/α is in rad/s³); per joint, >= 0",
    "controller.rltde.alpha": "learning scale α [rad/s]; per joint, > 0",
    "controller.rltde.kc2_max": "bound k̂c2 <= kc2_max [rad/s²]; per joint, >= 0; off: unbounded",
    "controller.mltde": "MLTDE, eq. (30) (docs/model.md §5.2)",
    "controller.mltde.m_bar_min": "lower bound and start value M̄⁻ of the learned inertia [kg·m²]; per joint, > 0",
    "controller.mltde.k0": "error-dynamics gain K0 (ë + 2K0ė + K0²e = 0) [1/s]; per joint, > 0",
    "controller.mltde.alpha": "learning rate α of M̄ [kg·m²·s²/rad²]; per joint, >= 0",
    "controller.mltde.delta": "weight δ of s² in the learning law [1/s]; per joint, >= 0",
    "controller.mltde.m_bar_max": "bound M̄ <= m_bar_max [kg·m²]; per joint, >= m_bar_min; off: unbounded",
    "controller.pppd": "PPPD, eqs. (26)-(28) (docs/model.md §5.3)",
    "controller.pppd.rho0": "initial error bound ρ0 [rad]; per joint, > rho_inf (Table 2: 60°)",
    "controller.pppd.rho_inf": "final error bound ρ∞ [rad]; per joint, > 0 (Table 2: 0.287°)",
    "controller.pppd.gamma": "decay rate γ of the bound [1/s]; one number, >= 0",
    "controller.pppd.kappa": "undershoot κ; one number, 0 < kappa <= 1",
    "controller.pppd.kv": "velocity gain Kv [N·m·s/rad]; per joint, >= 0",
    "controller.pppd.kp": "position gain Kp [N·m/rad]; per joint, >= 0",
    "controller.pppd.k_eps": "transformed-error gain Kε [N·m·rad]; per joint, >= 0",
}
KEY_NOTES.update(
    {
        "plant.scale": "the plant varied from its nominal parameters (robustness studies, docs/tuning.md)",
        "plant.scale.mass": "factor on every mass and inertia; > 0 (1: nominal)",
        "plant.scale.length": "factor on every length; > 0 (1: nominal)",
        "plant.scale.friction": "factor on every friction coefficient; >= 0 (1: nominal)",
        "plant.payload": "a point mass the controllers are not told of, carried from t = 0",
        "plant.payload.mass": "payload mass [kg]; >= 0 (two-link: at the tip of link 2)",
        "plant.payload.radius": "joint-one only: the payload's distance from the axis [m]; >= 0",
        "sensor.delay": f"measurement delay [samples]; integer in 0..={MAX_DELAY}",
        "sensor.noise_theta": "standard deviation of white noise on the measured angle [rad]; >= 0",
        "sensor.noise_theta_dot": "standard deviation of white noise on the measured velocity [rad/s]; >= 0",
        "sensor.noise_seed": "seed of the measurement noise (the same noise on every platform); integer >= 0",
        "plant.path": "urdf/mujoco: the model file, relative to this file's folder (or absolute)",
        "plant.gravity": "urdf/mujoco: gravity in the base frame [m/s²]; 3 numbers",
        "plant.base": "urdf: the chain's base link; default: the root link",
        "plant.tip": "urdf: the chain's tip link; default: the end of the chain when it is unique",
        "plant.locked": "urdf: joints held fixed, name = position [rad or m]; joints off the chain are held at 0",
        "plant.payload.com": "urdf: the payload's centre of mass in the tip frame [m]; 3 numbers",
        "plant.payload.inertia": "urdf: the payload's inertia about its centre of mass [kg·m²]; 3×3, symmetric",
        "plant.payload.t_on": "urdf: when the payload is switched on [s]; default: from the start",
        "actuator": "the actuator between controller and plant",
        "actuator.delay": f"torque (actuation) delay [samples]; integer in 0..={MAX_DELAY}",
    }
)
for _c in _TABLES:
    KEY_NOTES[f"controller.{_c}.ts"] = "sample time [s]; > 0; default: loop.ts"
    KEY_NOTES[f"controller.{_c}.tau_max"] = "output limit [N·m]; per joint, > 0; default: loop.tau_max"

#: Example values of options that are off by default (written commented out).
_OPTION_EXAMPLES: dict[str, dict[str, float]] = {
    "proposed": {"boundary_layer": 0.2, "k0_var_max": 1.0, "k1_var_max": 15.0, "k2_var_max": 15.0},
    "rltde": {"kc2_max": 100.0},
    "mltde": {"m_bar_max": 0.1},
}
_POISSON_EXAMPLE: dict[str, Any] = {"joint": 0, "rate": 0.2, "amplitude": 10.0, "width": [0.05, 0.5], "seed": 0}


def _annotated(doc: dict[str, Any], n: int) -> dict[str, Any]:
    """``doc`` with the keys it leaves to defaults or to options written commented out."""
    out = dict(doc)
    loop = doc["loop"]
    ctrl: dict[str, Any] = {}
    for key, table in doc["controller"].items():
        t = dict(table)
        t.setdefault("ts", Commented(loop["ts"]))
        t.setdefault("tau_max", Commented(loop["tau_max"]))
        for opt, example in _OPTION_EXAMPLES.get(key, {}).items():
            if opt == "m_bar_max" and "m_bar_min" in t:
                # An example that is valid when switched on: ten times the floor where it is above.
                floor = np.broadcast_to(np.asarray(t["m_bar_min"], dtype=float), (n,))
                t.setdefault(opt, Commented([example if example >= x else 10.0 * float(x) for x in floor]))
            t.setdefault(opt, Commented([example] * n))
        ctrl[key] = t
    out["controller"] = ctrl
    if doc["plant"]["model"] == "urdf":
        plant = dict(doc["plant"])
        plant.setdefault("gravity", Commented([0.0, 0.0, -9.81]))
        plant.setdefault("base", Commented("base_link"))
        plant.setdefault("tip", Commented("tool0"))
        plant.setdefault("locked", {"joint_name": Commented(0.0)})
        payload_example: dict[str, Any] = {"mass": 2.5, "com": [0.0, 0.0, 0.1], "inertia": [[0.0] * 3] * 3, "t_on": 5.0}
        payload = dict(plant.get("payload", {}))
        for k, v in payload_example.items():
            payload.setdefault(k, Commented(v))
        plant["payload"] = payload
        out["plant"] = plant
    elif doc["plant"]["model"] in _PLANTS:
        plant = dict(doc["plant"])
        plant.setdefault("scale", {k: Commented(1.0) for k in ("mass", "length", "friction")})
        payload = {"mass": Commented(0.0)}
        if doc["plant"]["model"] == "joint-one":
            payload["radius"] = Commented(0.0)
        plant.setdefault("payload", payload)
        out["plant"] = plant
    ref = dict(doc["reference"])
    ref.setdefault("start", {k: Commented([v] * n) for k, v in zip(START_KEYS, (1.0, 5.0, 2500.0), strict=True)})
    out["reference"] = ref
    sensor = dict(doc["sensor"])
    for k, v in (("delay", 0), ("noise_theta", 0.0), ("noise_theta_dot", 0.0), ("noise_seed", 0)):
        sensor.setdefault(k, Commented(v))
    out["sensor"] = sensor
    out.setdefault("actuator", {"delay": Commented(0)})
    dist = dict(doc["disturbance"])
    dist.setdefault("poisson", {k: Commented(v) for k, v in {**_POISSON_EXAMPLE, "duration": loop["duration"]}.items()})
    out["disturbance"] = dist
    return out


def _notes(doc: Mapping[str, Any]) -> dict[str, str]:
    notes = dict(KEY_NOTES)
    if doc["sensor"]["model"] == "ideal":
        notes["sensor.model"] = (
            '"ideal": the controller sees the plant state; for an encoder, write instead\n'
            '  model = "encoder", quantum = <rad> (or ppr = <pulses per revolution>), cutoff_hz = <Hz>'
        )
    else:
        notes["sensor.model"] = '"encoder": quantised angle, filtered difference velocity (or "ideal")'
    return notes


def _rule_notes(doc: Mapping[str, Any], rules: Mapping[str, ModelRule]) -> dict[str, str]:
    """The comments of the model-derived keys: the rule, and the numbers it gives."""
    notes = {}
    for key, rule in rules.items():
        _, ctrl, param = key.split(".")
        value = doc["controller"].get(ctrl, {}).get(param)
        shown = "[" + ", ".join(f"{x:.4g}" for x in rule.value) + "]"
        same = value is not None and np.allclose(np.asarray(value, dtype=float), rule.value, rtol=1e-12, atol=0.0)
        if same:
            how = f"from the model (docs/model.md §5.4): {rule.rule}\n  = {shown}"
        else:
            how = f"set by this file; the model's rule (docs/model.md §5.4), {rule.rule},\n  gives {shown}"
        notes[key] = f"{KEY_NOTES[key]}\n{how}"
    return notes


def annotated_toml(
    doc: dict[str, Any], joints: int, name: str, model_rules: Mapping[str, ModelRule] | None = None
) -> str:
    """The text of a scenario file for ``doc`` (:meth:`tlsmc.Scenario.to_dict`): every key under
    a comment giving its meaning, unit and rule, options that are off written commented out;
    a parameter an arm's model sets also shows the rule and the numbers it gives."""
    notes = _notes(doc)
    if model_rules:
        notes.update(_rule_notes(doc, model_rules))
        notes["loop.tau_max"] = KEY_NOTES["loop.tau_max"] + "\nthe model's effort limits unless the file sets its own"
    return dumps(_annotated(doc, joints), header=_TOML_HEADER.format(name=name), notes=notes)
