"""A minimal TOML writer for scenario files (``tomllib`` only reads).

It writes exactly what scenario files hold: tables of strings, integers, floats (``inf``
included), booleans, flat lists of those, and lists of inline tables. Floats use ``repr`` so
they read back to the same bits.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

__all__ = ["Commented", "dumps"]

_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")


def _key(k: str) -> str:
    return k if _BARE_KEY.match(k) else _string(k)


def _string(s: str) -> str:
    out = ['"']
    for ch in s:
        if ch == '"':
            out.append('\\"')
        elif ch == "\\":
            out.append("\\\\")
        elif ch == "\n":
            out.append("\\n")
        elif ch == "\t":
            out.append("\\t")
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04x}")
        else:
            out.append(ch)
    out.append('"')
    return "".join(out)


def _float(x: float) -> str:
    if math.isnan(x):
        return "nan"
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    text = repr(x)
    # TOML needs a digit on both sides of the point and no bare exponent on an integer.
    if "e" in text and "." not in text.split("e")[0]:
        mant, exp = text.split("e")
        text = f"{mant}.0e{exp}"
    return text


@dataclass(frozen=True)
class Commented:
    """A value written as a commented-out line (``# key = value``): an option that is off, shown
    with an example a user can switch on by removing the ``# ``."""

    value: Any


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return _float(v)
    if isinstance(v, str):
        return _string(v)
    if isinstance(v, Mapping):
        return "{ " + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + " }"
    if isinstance(v, Sequence):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def dumps(doc: Mapping[str, Any], header: str = "", notes: Mapping[str, str] | None = None) -> str:
    """TOML text for ``doc``: top-level scalars first, then one ``[table]`` per mapping (nested
    mappings as ``[table.sub]``).

    ``notes`` maps a dotted key (``"loop.ts"``) or table (``"loop"``) to a comment written above
    it. A :class:`Commented` value is written as a commented-out line; a mapping whose values are
    all :class:`Commented` becomes a commented-out table."""
    notes = notes or {}
    lines: list[str] = [f"# {line}" if line else "#" for line in header.splitlines()]
    if lines:
        lines.append("")

    def note(dotted: str) -> None:
        lines.extend(f"# {line}" for line in notes.get(dotted, "").splitlines())

    def table(path: list[str], t: Mapping[str, Any]) -> None:
        scalars = [(k, v) for k, v in t.items() if not isinstance(v, Mapping)]
        subs = [(k, v) for k, v in t.items() if isinstance(v, Mapping)]
        off = bool(scalars) and all(isinstance(v, Commented) for _, v in scalars)
        if path and (scalars or not subs):
            note(".".join(path))
            lines.append(f"{'# ' if off else ''}[{'.'.join(_key(p) for p in path)}]")
        for k, v in scalars:
            if v is None:
                continue
            note(".".join([*path, k]))
            if isinstance(v, Commented):
                lines.append(f"# {_key(k)} = {_value(v.value)}")
            elif isinstance(v, list) and v and all(isinstance(x, Mapping) for x in v):
                # One inline table per line, so a long list stays readable.
                lines.extend([f"{_key(k)} = [", *(f"    {_value(x)}," for x in v), "]"])
            else:
                lines.append(f"{_key(k)} = {_value(v)}")
        if scalars:
            lines.append("")
        for k, v in subs:
            table([*path, k], v)

    table([], doc)
    return "\n".join(lines).rstrip() + "\n"
