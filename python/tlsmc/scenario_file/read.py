"""The scenario-file reader: the text of a file (capped, UTF-8, regular), its TOML, and the parts of a
:class:`tlsmc.Scenario`, every key checked. Nothing in a file is executed; every error names the
file, the key and the rule (the format: docs/scenario-file.md)."""

from __future__ import annotations

import functools
import math
import os
import stat
import tomllib
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from tlsmc import _tlsmc
from tlsmc._tlsmc import ParameterError, ScenarioError
from tlsmc.controller_names import CANONICAL, CLASSES, ControllerClass
from tlsmc.scenario_file.montecarlo_table import read_montecarlo
from tlsmc.scenario_file.rules import (
    MAX_DELAY,
    MAX_EXPONENT,
    MAX_FILE_BYTES,
    MAX_PPR,
    MAX_PULSES,
    MAX_SAMPLES,
    MAX_SUBSTEPS,
    PLANTS,
    START_KEYS,
    ModelRule,
    Reader,
    name_problem,
    safe_name,
)

if TYPE_CHECKING:
    from tlsmc.mujoco_plant import MujocoPlant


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
    r.known(doc, "", TOP_KEYS)
    name, controllers = _read_names(r, doc, source)
    # The plant fixes the joint count; its [plant.scale] and [plant.payload] are overrides.
    overrides: dict[str, Any] = {}
    plant, n, python_plant, plant_table = _read_plant(r, doc, overrides)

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
    reference, start = _read_reference(r, doc, n)
    quantum, cutoff_hz = _read_sensor(r, doc, overrides)
    disturbance = _read_disturbance(r, doc, n, duration)
    ctrl_t = r.table(doc, "controller", "", list(CANONICAL), required=False)
    # An arm from a model file: the parameters that scale with inertia come from its mass matrix
    # at the initial pose unless the file sets them (docs/model.md §5.4).
    model_rules = _model_rules(r, plant, theta0, n, ctrl_t) if isinstance(plant, _tlsmc.Arm) else None
    built = _read_controllers(r, ctrl_t, n, ts, tau_max, model_rules)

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
    if overrides:
        raw = _build(r, "plant/sensor/actuator options", lambda: raw.variant(overrides))
    montecarlo = read_montecarlo(r, doc["montecarlo"], n, raw) if "montecarlo" in doc else None
    return Parts(
        raw,
        controllers=controllers,
        montecarlo=montecarlo,
        plant=python_plant,
        plant_table=plant_table,
        model_rules=model_rules,
    )


#: The top-level keys and tables of a scenario file.
TOP_KEYS = (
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
)


def _read_names(r: Reader, doc: Mapping[str, Any], source: str) -> tuple[str, list[str]]:
    """``name`` (default: the file's stem, made safe) and ``controllers`` (default: all four)."""
    name = doc.get("name", safe_name(Path(source).stem) if source.endswith(".toml") else "scenario")
    problem = name_problem(name)
    if problem is not None:
        r.fail("name", problem, name)
    controllers = doc.get("controllers", list(_tlsmc.CONTROLLERS))
    if not isinstance(controllers, list) or not controllers:
        r.fail("controllers", f"must be a non-empty list of names ({', '.join(_tlsmc.CONTROLLERS)})", controllers)
    for i, c in enumerate(controllers):
        if not isinstance(c, str) or c.lower() not in CANONICAL:
            r.fail(f"controllers[{i}]", f"must be one of {', '.join(_tlsmc.CONTROLLERS)}", c)
    return name, controllers


def _read_plant(
    r: Reader, doc: Mapping[str, Any], overrides: dict[str, Any]
) -> tuple[Any, int, MujocoPlant | None, dict[str, Any] | None]:
    """``[plant]``: the plant, its joint count, a plant stepped in Python (MuJoCo) and a model
    plant's table; a paper plant's ``[plant.scale]`` and ``[plant.payload]`` go to ``overrides``."""
    plant_t = doc.get("plant")
    if not isinstance(plant_t, dict):
        r.fail("plant", 'this table is required (with model = "two-link" or "joint-one")')
    model = plant_t.get("model")
    if not isinstance(model, str) or model not in (*PLANTS, *_MODEL_PLANTS):
        r.fail("plant.model", f"must be one of {', '.join([*PLANTS, *_MODEL_PLANTS])}", model)
    if model in _MODEL_PLANTS:
        plant, python_plant, plant_table = _read_model_plant(r, plant_t)
        return plant, plant.joints, python_plant, plant_table
    plant_cls, n = PLANTS[model]
    plant_keys = list(plant_cls().params)
    r.known(plant_t, "plant", ["model", *plant_keys, "scale", "payload"])
    plant_kw = {k: r.number(plant_t, k, "plant") for k in plant_keys if k in plant_t}
    scale_t = r.table(plant_t, "scale", "plant", ["mass", "length", "friction"], required=False)
    for k in scale_t:
        overrides[f"plant.scale.{k}"] = r.number(scale_t, k, "plant.scale", positive=k != "friction", lo=0.0)
    # A radius means something only for the single joint (the arm carries it at its tip).
    payload_keys = ["mass", "radius"] if model == "joint-one" else ["mass"]
    payload_t = r.table(plant_t, "payload", "plant", payload_keys, required=False)
    for k in payload_t:
        overrides[f"plant.payload.{k}"] = r.number(payload_t, k, "plant.payload", lo=0.0)
    return _build(r, "plant", lambda: plant_cls(**plant_kw)), n, None, None


def _read_reference(r: Reader, doc: Mapping[str, Any], n: int) -> tuple[Any, dict[str, Any] | None]:
    """``[reference]``: the sinusoid, and the limits of its start move (``[reference.start]``)."""
    ref_t = r.table(doc, "reference", "", ["amplitude", "omega", "phase", "offset", "start"], required=True)
    ref_kw = {k: r.vector(ref_t, k, "reference", n, default=0.0) for k in ("amplitude", "omega", "phase", "offset")}
    reference = _build(r, "reference", lambda: _tlsmc.Sinusoid(joints=n, **ref_kw))
    # The start move (Ruckig, in the core): from [initial] to the sinusoid's first point.
    start_t = r.table(ref_t, "start", "reference", START_KEYS, required=False)
    start: dict[str, Any] | None = None
    if start_t:
        start = {k: r.vector(start_t, k, "reference.start", n, default=None) for k in START_KEYS}
    return reference, start


def _read_sensor(r: Reader, doc: Mapping[str, Any], overrides: dict[str, Any]) -> tuple[float | None, float]:
    """``[sensor]`` and ``[actuator]``: the encoder's quantum and cut-off (``None``, inf: ideal);
    the delays and the noise go to ``overrides``."""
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
                overrides[f"sensor.{k}"] = r.integer(sens_t, k, "sensor", default=None, lo=0, hi=hi)
            else:
                overrides[f"sensor.{k}"] = r.number(sens_t, k, "sensor", lo=0.0)
    act_t = r.table(doc, "actuator", "", ["delay"], required=False)
    if "delay" in act_t:
        overrides["actuator.delay"] = r.integer(act_t, "delay", "actuator", default=None, lo=0, hi=MAX_DELAY)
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
    return quantum, cutoff_hz


def _read_disturbance(r: Reader, doc: Mapping[str, Any], n: int, duration: float) -> Any:
    """``[disturbance]``: its pulses and its Poisson pulses as one pulse train."""
    dist_t = r.table(doc, "disturbance", "", ["pulses", "poisson"], required=False)
    pulses = _read_pulses(r, dist_t, n)
    if "poisson" in dist_t:
        pulses += _read_poisson(r, dist_t, n, duration)
    if len(pulses) > MAX_PULSES:
        r.fail("disturbance", f"has {len(pulses)} pulses: must be at most {MAX_PULSES}")
    return _build(r, "disturbance", lambda: _tlsmc.PulseTrain(pulses, joints=n))


def _read_controllers(
    r: Reader,
    ctrl_t: Mapping[str, Any],
    n: int,
    ts: float,
    tau_max: float | list[float],
    model_rules: Mapping[str, ModelRule] | None,
) -> dict[str, _tlsmc.Controller]:
    """``[controller.<name>]``: each controller the file (or an arm's model) sets, by lower-case name."""
    built: dict[str, _tlsmc.Controller] = {}
    for key, canon in CANONICAL.items():
        ccls = CLASSES[canon]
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
    return built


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
        keys += ["base", "tip", "locked", "payload", "armature"]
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
    if "armature" in plant_t:
        kw["armature"] = table["armature"] = _read_armature(r, plant_t["armature"])
    try:
        arm = _tlsmc.Arm.from_urdf(path, **kw)
    except ParameterError as e:
        if getattr(e, "parameter", None) != "armature":
            raise ScenarioError(f"{r.source}: [plant]: {e}") from e
        # The count is the chain's, known once the URDF is read: the key is named all the same.
        r.fail("plant.armature", f"has {len(kw['armature'])} values: {_ARMATURE_RULE} ({e})")
    except (ValueError, TypeError, OSError) as e:
        raise ScenarioError(f"{r.source}: [plant]: {e}") from e
    return arm, None, table


_ARMATURE_RULE = "must be a list of one rotor inertia per moving joint [kg·m² or kg], each finite and >= 0"


def _read_armature(r: Reader, v: Any) -> list[float]:
    """``plant.armature``: each joint's rotor inertia, which a URDF has no place for."""
    if not isinstance(v, list) or not all(isinstance(x, int | float) and not isinstance(x, bool) for x in v):
        r.fail("plant.armature", _ARMATURE_RULE, v)
    out = [r.to_float("plant.armature", x) for x in v]
    for i, x in enumerate(out):
        if not (math.isfinite(x) and x >= 0.0):
            r.fail(f"plant.armature[{i}]", "must be finite and >= 0 [kg·m² or kg]", x)
    return out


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
