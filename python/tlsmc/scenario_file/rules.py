"""The scenario file's limits, names and checks: what the reader, the ``[montecarlo]`` table and
the annotated export share (each limit the core owns is read from it)."""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping
from typing import Any, NamedTuple, NoReturn

from tlsmc import _tlsmc
from tlsmc._tlsmc import ScenarioError

#: The paper's plants by ``plant.model``, with their joint counts.
PLANTS: dict[str, tuple[type[_tlsmc.TwoLink] | type[_tlsmc.JointOne], int]] = {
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
"""Longest measurement or torque delay (samples): the core's one maximum."""
MAX_PPR: int = _tlsmc.MAX_PPR
"""Most encoder pulses per revolution: the core's one maximum."""
#: The keys of ``[reference.start]``, the start move's limits.
START_KEYS = ("velocity", "acceleration", "jerk")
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


class ModelRule(NamedTuple):
    """One controller parameter an arm's model sets (docs/model.md §5.4): the rule in words, the
    value it gives at the initial pose, and whether the file set its own value instead."""

    rule: str
    value: list[float]
    from_file: bool
