"""The four controllers by name, as the core lists them: the one map from any-case names and the
parameter names of each, which the scenario file, the Scenario class and the study tools read."""

from __future__ import annotations

from tlsmc import _tlsmc

ControllerClass = type[_tlsmc.Proposed] | type[_tlsmc.RLTDE] | type[_tlsmc.MLTDE] | type[_tlsmc.PPPD]

#: The four controllers, in the order of the paper's Table 3 (the core's one list).
CONTROLLERS: tuple[str, ...] = tuple(_tlsmc.CONTROLLERS)
#: Each controller's class, by its canonical name.
CLASSES: dict[str, ControllerClass] = dict(_tlsmc.CONTROLLER_CLASSES)
#: Canonical names by lower-case name (a file's ``[controller.<name>]`` tables and every
#: ``controller`` argument are read in any case).
CANONICAL: dict[str, str] = {c.lower(): c for c in CONTROLLERS}
#: Each controller's parameter names (its keyword arguments), by canonical name.
PARAMETERS: dict[str, frozenset[str]] = {c: frozenset(cls.parameter_names) for c, cls in CLASSES.items()}


def canonical(name: object) -> str | None:
    """The canonical name of controller ``name`` in any case, ``None`` if it names none."""
    return CANONICAL.get(name.lower()) if isinstance(name, str) else None
