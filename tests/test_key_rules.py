"""The rules the exported scenario file states in words (``KEY_NOTES``) are the rules the reader and
the core enforce: each stated bound is tried at its edge, on both sides, through a scenario file.
A rule changed on one side only (the prose, or a check in Rust or the reader) fails here."""

from __future__ import annotations

import copy
import math
import re
from typing import Any

import pytest

import tlsmc
from tlsmc._tlsmc import ScenarioError
from tlsmc.scenario_file.write import KEY_NOTES

#: The stated rule: the first clause after ``;`` (a "per joint" / "one number" aside skipped).
_CLAUSE = re.compile(r";\s*(?:per joint, |one number, )?([^,;(\n]+)")
_RANGE = re.compile(r"integer in (-?\d+)\.\.=(\d+)$")
_UNIT = re.compile(r"0 < \w+ <= 1$")

#: The built-in each key is tried on: the 2-DOF arm's file, or the joint-1 target's for its own
#: plant and its encoder.
_BASE = {"plant.j": "experiment", "plant.b": "experiment", "plant.fc": "experiment", "plant.omega_c": "experiment"}
_BASE |= {"plant.payload.radius": "experiment", "sensor.quantum": "experiment", "sensor.cutoff_hz": "experiment"}

#: Tables a key needs beside itself when the built-in's file leaves them out (values that are
#: valid on their own, so only the key under test is at an edge).
_TABLES: dict[str, dict[str, Any]] = {
    "disturbance.poisson": {"joint": 0, "rate": 0.2, "amplitude": 10.0, "width": [0.05, 0.5], "seed": 0},
    "reference.start": {"velocity": 1.0, "acceleration": 5.0, "jerk": 2500.0},
}

#: Keys whose edge also moves another rule, and what holds that one still: at `loop.ts` = 1 s
#: every controller would sample at 1 s too (and ts·η < 1 fails), so each keeps its own 1 ms.
_HOLD: dict[str, dict[str, Any]] = {
    "loop.ts": {f"controller.{c}.ts": 1e-3 for c in ("proposed", "rltde", "mltde", "pppd")},
}

# A rule stated for a key that the reader checks against another key, not a bound of its own.
_NOT_A_BOUND = {"loop.duration"}  # "> 0, at most 10 million samples": the second part needs ts


def _rule(note: str) -> str | None:
    m = _CLAUSE.search(note)
    if m is None:
        return None
    rule = m.group(1).strip()
    if rule in ("> 0", ">= 0", "integer >= 0") or _RANGE.match(rule) or _UNIT.match(rule):
        return rule
    return None


RULED = {k: r for k, n in KEY_NOTES.items() if (r := _rule(n)) is not None and k not in _NOT_A_BOUND}

_DOCS: dict[str, dict[str, Any]] = {}


def _set(doc: dict[str, Any], key: str, value: Any) -> None:
    path = key.split(".")
    t = doc
    for i, p in enumerate(path[:-1]):
        if p not in t:
            t[p] = copy.deepcopy(_TABLES.get(".".join(path[: i + 1]), {}))
        t = t[p]
    old = t.get(path[-1])
    t[path[-1]] = [value] * len(old) if isinstance(old, list) else value


def _with(key: str, value: float) -> dict[str, Any]:
    base = _BASE.get(key, "sim1")
    if base not in _DOCS:
        _DOCS[base] = tlsmc.builtin(base).to_dict()
    doc = copy.deepcopy(_DOCS[base])
    for other, v in _HOLD.get(key, {}).items():
        _set(doc, other, v)
    _set(doc, key, value)
    return doc


def _refused(key: str, value: float) -> bool:
    try:
        tlsmc.Scenario.from_dict(_with(key, value), source="rules.toml")
    except (ScenarioError, ValueError) as e:
        error = str(e)
    else:
        return False
    # The reader names the dotted key; a rule the core checks names the parameter.
    assert key in error or key.rsplit(".", 1)[1] in error, f"`{key}` = {value}: refused without naming it: {error}"
    return True


def _edges(rule: str) -> tuple[list[float], list[float]]:
    """(values the rule allows, values it refuses) at its edges."""
    tiny = 1e-9
    if rule == "> 0":
        return [], [0.0, -tiny]
    if rule == ">= 0":
        return [0.0], [-tiny]
    if rule == "integer >= 0":
        return [0], [-1]
    if m := _RANGE.match(rule):
        lo, hi = int(m.group(1)), int(m.group(2))
        return [lo, hi], [lo - 1, hi + 1]
    assert _UNIT.match(rule)
    return [1.0], [0.0, math.nextafter(1.0, 2.0)]


def test_the_rules_are_read_from_most_notes() -> None:
    # The parser must keep finding the rules (a rewording that hides them all would pass vacuously).
    assert len(RULED) >= 60
    assert RULED["sensor.delay"] == f"integer in 0..={tlsmc._tlsmc.MAX_DELAY}"
    assert RULED["loop.substeps"] == f"integer in 1..={tlsmc._tlsmc.MAX_SUBSTEPS}"
    assert RULED["controller.pppd.kappa"] == "0 < kappa <= 1"


@pytest.mark.parametrize("key", sorted(RULED))
def test_each_stated_rule_is_the_enforced_rule(key: str) -> None:
    rule = RULED[key]
    allowed, refused = _edges(rule)
    for v in allowed:
        assert not _refused(key, v), f"`{key}` = {v}: refused, though its note says {rule!r}"
    for v in refused:
        assert _refused(key, v), f"`{key}` = {v}: accepted, though its note says {rule!r}"
