"""A scenario file's ``[montecarlo]`` table: its checks, and the scenario option each entry varies.

The keys and what each varies: docs/scenario-file.md. The file format knows nothing of the
study that draws the variants (:mod:`tlsmc.study.montecarlo`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from tlsmc._tlsmc import ScenarioError
from tlsmc.scenario_file.rules import MAX_DELAY, Reader

__all__ = ["DISTRIBUTIONS", "MAX_RUNS", "OTHER_KEYS", "check_distributions", "check_range", "read_montecarlo"]

#: ``[montecarlo]`` key -> (override key, kind, lowest allowed, lowest exclusive?).
DISTRIBUTIONS: dict[str, tuple[str, str, float, bool]] = {
    "mass": ("plant.scale.mass", "uniform", 0.0, True),
    "length": ("plant.scale.length", "uniform", 0.0, True),
    "friction": ("plant.scale.friction", "uniform", 0.0, False),
    "payload": ("plant.payload.mass", "uniform", 0.0, False),
    "payload_radius": ("plant.payload.radius", "uniform", 0.0, False),
    "delay": ("sensor.delay", "integers", 0, False),
    "torque_delay": ("actuator.delay", "integers", 0, False),
    "noise_theta": ("sensor.noise_theta", "uniform", 0.0, False),
    "noise_theta_dot": ("sensor.noise_theta_dot", "uniform", 0.0, False),
    "ppr": ("sensor.ppr", "counts", 0.0, True),
}
OTHER_KEYS = ("runs", "seed", "window")
MAX_RUNS = 10_000_000


def check_range(source: str, key: str, value: Any) -> list[float] | list[int]:
    _, kind, lowest, exclusive = DISTRIBUTIONS[key]
    where = f"{source}: `montecarlo.{key}`"
    if not isinstance(value, list) or not value:
        raise ScenarioError(f"{where} = {value!r}: must be a list ({'choices' if kind == 'counts' else '[lo, hi]'})")
    if any(isinstance(v, bool) or not isinstance(v, int | float) for v in value):
        raise ScenarioError(f"{where} = {value!r}: must hold numbers only")
    if kind == "integers" and any(not isinstance(v, int) for v in value):
        raise ScenarioError(f"{where} = {value!r}: must be integers (samples)")
    if kind == "counts" and any(not isinstance(v, int) for v in value):
        raise ScenarioError(f"{where} = {value!r}: must be integers (pulses per revolution)")
    if kind != "counts" and len(value) != 2:
        raise ScenarioError(f"{where} = {value!r}: must be [lo, hi]")
    vals = [float(v) for v in value]
    if not all(math.isfinite(v) for v in vals):
        raise ScenarioError(f"{where} = {value!r}: must be finite")
    if kind != "counts" and vals[0] > vals[1]:
        raise ScenarioError(f"{where} = {value!r}: lo must be <= hi")
    low = min(vals)
    if low < lowest or (exclusive and low <= lowest):
        rule = f"> {lowest:g}" if exclusive else f">= {lowest:g}"
        what = "an impossible plant" if key in ("mass", "length") else "a value its rule refuses"
        raise ScenarioError(f"{where} = {value!r}: every value must be {rule} (lower values make {what})")
    if kind == "integers" and max(vals) > MAX_DELAY:
        raise ScenarioError(f"{where} = {value!r}: at most {MAX_DELAY} samples")
    return [int(v) for v in value] if kind == "counts" else vals


def _plant_keys() -> list[str]:
    """The distributions that vary the plant (their corners are checked together)."""
    return [k for k, (option, *_) in DISTRIBUTIONS.items() if option.startswith("plant.")]


def check_distributions(raw: Any, spec: Mapping[str, Any], source: str) -> None:
    """Builds the scenario at the ends of every distribution, and at every corner of the plant's
    (a plant's rules bound products: a mass times a payload), so a range the scenario's rules
    refuse (a mass beyond the plant's envelope, an encoder resolution the sensor refuses) is an
    error naming the key and the rule before any run. Raises :class:`ScenarioError`."""
    checks: list[tuple[list[str], dict[str, Any]]] = []
    for key in DISTRIBUTIONS:  # each key alone first, so an error names just that key
        if key in spec:
            values = spec[key] if DISTRIBUTIONS[key][1] == "counts" else sorted({spec[key][0], spec[key][1]})
            checks += [([key], {key: v}) for v in values]
    plant = [k for k in _plant_keys() if k in spec]
    corners: list[dict[str, Any]] = [{}]
    for key in plant:
        corners = [{**c, key: e} for c in corners for e in sorted({min(spec[key]), max(spec[key])})]
    if len(plant) > 1:
        checks += [(plant, c) for c in corners]
    for keys, at in checks:
        overrides = {DISTRIBUTIONS[k][0]: at[k] for k in at}
        try:
            raw.variant(overrides)
        except ValueError as e:
            shown = ", ".join(f"`montecarlo.{k}` = {spec[k]!r}" for k in keys)
            point = ", ".join(f"{k} = {at[k]!r}" for k in at)
            raise ScenarioError(f"{source}: {shown}: the scenario at {point} breaks a rule: {e}") from e


def read_montecarlo(r: Reader, table: Any, joints: int, raw: Any) -> dict[str, Any]:
    """Checks a ``[montecarlo]`` table (for :meth:`Scenario.from_dict`); returns it as plain data."""
    if not isinstance(table, dict):
        r.fail("montecarlo", "must be a table", table)
    r.known(table, "montecarlo", [*OTHER_KEYS, *DISTRIBUTIONS])
    out: dict[str, Any] = {}
    if "runs" in table:
        out["runs"] = r.integer(table, "runs", "montecarlo", default=None, lo=1, hi=MAX_RUNS)
    if "seed" in table:
        out["seed"] = r.integer(table, "seed", "montecarlo", default=None, lo=0, hi=2**63 - 1)
    if "window" in table:
        w = table["window"]
        if not (isinstance(w, list) and len(w) == 2 and all(isinstance(x, int | float) for x in w) and w[0] <= w[1]):
            r.fail("montecarlo.window", "must be [lo, hi] in seconds with lo <= hi", w)
        out["window"] = [float(w[0]), float(w[1])]
    for key in DISTRIBUTIONS:
        if key in table:
            vals = check_range(r.source, key, table[key])
            out[key] = [int(v) for v in vals] if DISTRIBUTIONS[key][1] == "integers" else vals
    if "payload" in out and joints == 1 and "payload_radius" not in out:
        r.fail("montecarlo.payload", "a single joint's payload needs `payload_radius` (m) too")
    check_distributions(raw, out, r.source)
    return out
