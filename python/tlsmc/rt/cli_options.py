"""The real-time CLIs' options in argparse, built from tlsmc-rt's one table per binary.

``tlsmc bridge`` and ``tlsmc target`` take the options of ``tlsmc-rt`` and ``tlsmc-target``: their
names, order, value placeholders, defaults and help texts are the tables the binaries parse with
(:data:`tlsmc._tlsmc.LOOP_OPTIONS`, :data:`tlsmc._tlsmc.TARGET_OPTIONS`). Only how Python reads a
value (argparse's ``type=``, from the placeholder) is decided here, and the defaults are strings
argparse reads through the same ``type=``, so a default is written once, in the table.
"""

from __future__ import annotations

import argparse
import math
import re
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from tlsmc import _tlsmc

__all__ = [
    "NEGATIVE_VALUE",
    "PYTHON_ONLY",
    "READERS",
    "add_deprecated",
    "add_options",
    "deprecation",
    "int_arg",
    "option_default",
    "rule_of",
    "take_negative_values",
    "window_arg",
]

#: An option table: ``(name, value placeholder, default, help)`` per option, in ``--help``'s order.
Table = Sequence[tuple[str, str, str, str]]


def int_arg(text: str) -> int:
    """An integer option (argparse ``type=``): one the loop's 64-bit integers can hold, so that
    its own rule, with its range, is what refuses it (not an ``OverflowError`` traceback)."""
    v = int(text)
    if not -(2**63) <= v < 2**63:
        raise argparse.ArgumentTypeError(f"{text}: far outside the option's range (see --help)")
    return v


int_arg.__name__ = "int"  # argparse's message for a non-number stays "invalid int value: 'x'"


def window_arg(text: str) -> tuple[float, float]:
    """``START,END`` (s) for ``--window`` (argparse ``type=``), by tlsmc-rt's rule
    (:func:`tlsmc._tlsmc.window_bounds`). An infinite bound stays infinite here; the command
    resolves it against its run's duration (``-inf,inf``: the whole run)."""
    try:
        lo, hi = (float(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: {_tlsmc.WINDOW_RULE}") from None
    try:
        return _tlsmc.window_bounds(lo, hi, math.inf)
    except _tlsmc.ParameterError as e:
        raise argparse.ArgumentTypeError(f"{text!r}: {rule_of(e)}") from None


window_arg.__name__ = "window"

#: How a value is read, by its placeholder in the table (the table's convention, tlsmc-rt's
#: ``options::Opt``): ``N`` and ``US`` integers, ``S`` and ``MS`` numbers, ``START,END`` a window; any
#: other placeholder is text.
READERS: Mapping[str, Callable[[str], Any]] = {
    "N": int_arg,
    "US": int_arg,
    "S": float,
    "MS": float,
    "START,END": window_arg,
}

#: argparse keywords Python adds to a table's option, by name (the binaries check these themselves).
#: ``--rt`` has no argparse default, so that ``--rt`` given with the deprecated ``--no-rt`` is seen.
PYTHON_ONLY: Mapping[str, Mapping[str, Any]] = {
    "rt": {"choices": ("auto", "off"), "default": None},
    "param": {"action": "append", "default": [], "dest": "params"},
}


def rule_of(error: _tlsmc.ParameterError) -> str:
    """The rule part of a binding's ``"name value: rule"`` message."""
    return str(error).partition(": ")[2] or str(error)


#: What argparse must read as a value although it starts with ``-``: a negative number, ``-inf``,
#: or a window that starts with one (``--window -inf,inf``, ``--window -inf inf``). argparse's own
#: matcher knows ``-5`` and ``-.5`` only, so ``-inf`` and ``-1e3`` were taken for unknown options.
NEGATIVE_VALUE = re.compile(r"^-(\d|\.\d|inf)", re.IGNORECASE)


def take_negative_values(parser: argparse.ArgumentParser) -> None:
    """Makes ``parser`` read :data:`NEGATIVE_VALUE` arguments as values (none of our options'
    names looks like one). argparse keeps the matcher as a private attribute of each parser."""
    parser._negative_number_matcher = NEGATIVE_VALUE


def option_default(table: Table, name: str) -> Any:
    """The default of ``--name`` in ``table``, read as the CLI reads it; ``None`` if it has none.

    Raises
    ------
    KeyError
        If ``table`` has no ``--name``.
    """
    for n, value, default, _ in table:
        if n == name:
            return READERS.get(value, str)(default) if default else None
    raise KeyError(f"--{name} is not in the option table")


def add_options(parser: argparse.ArgumentParser, table: Table) -> None:
    """Adds every option of ``table`` to ``parser``, in its order, with its placeholder, default and
    help (argparse's own ``--help`` stands in for the table's)."""
    take_negative_values(parser)
    for name, value, default, text in table:
        if name == "help":
            continue
        kw: dict[str, Any] = {"help": (text + (f" (default: {default})" if default else "")).replace("%", "%%")}
        if value:
            kw.update(metavar=value, type=READERS.get(value, str), default=default or None)
        else:
            kw.update(action="store_true")
        kw.update(PYTHON_ONLY.get(name, {}))
        parser.add_argument(f"--{name}", **kw)


def add_deprecated(parser: argparse.ArgumentParser, table: Sequence[tuple[str, str, str, str]]) -> None:
    """Adds the old spellings a binary still takes (:data:`tlsmc._tlsmc.LOOP_DEPRECATED`,
    :data:`tlsmc._tlsmc.TARGET_DEPRECATED`): ``(flag, value, instead, warning)`` each, a switch
    where ``value`` is empty."""
    for flag, value, instead, _warning in table:
        kw: dict[str, Any] = {"metavar": value} if value else {"action": "store_true"}
        parser.add_argument(f"--{flag}", help=f"deprecated: same as {instead}", **kw)


def deprecation(table: Sequence[tuple[str, str, str, str]], flag: str) -> str:
    """The warning both CLIs print for the deprecated ``--flag`` of ``table``."""
    return next(w for f, _value, _instead, w in table if f == flag)
