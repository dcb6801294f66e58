"""`tlsmc export-json FILE|NAME`: a scenario as the core holds it, for the Rust binaries.

The Python reader is the only reader of scenario files (TOML, model files, the model-derived
gains); this writes what it resolved, every number, as the resolved-scenario file that
``tlsmc-target --scenario`` (and ``tlsmc-rt --scenario``) read (tlsmc-rt's ``scenario``
module). A binary given a TOML file or a Python built-in name runs this command and reads its
stdout; a ``.json`` it reads directly. The layout: docs/bridge.md, "The virtual target".
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from tlsmc import _tlsmc
from tlsmc.outputs import output_file, print_stdout
from tlsmc.scenarios import BUILTIN, Scenario, builtin, load

__all__ = ["add_export_json", "export_json", "resolve"]


def resolve(spec: str) -> tuple[Scenario, str]:
    """The scenario ``spec`` names, and where it came from: a built-in name (:data:`BUILTIN`),
    else a scenario file's path."""
    if spec in BUILTIN:
        return builtin(spec), f"<built-in {spec}>"
    return load(spec), str(Path(spec).resolve())


def plant_model(scenario: Scenario) -> str:
    """The scenario file's ``plant.model``: ``mujoco`` when MuJoCo steps the plant, the file's
    model table's otherwise, or the plant's kind for one built in Python."""
    if scenario.plant is not None:
        return "mujoco"
    try:
        return str(scenario.to_dict()["plant"]["model"])
    except _tlsmc.ParameterError:
        # An Arm built in Python has no [plant] table to name its model.
        return "arm"


def export_json(scenario: Scenario, source: str = "") -> str:
    """The resolved-scenario file (JSON text) of ``scenario``."""
    controllers = list(scenario.controllers)
    return scenario.raw.to_json(plant_model=plant_model(scenario), controllers=controllers, source=source)


def add_export_json(sub: Any) -> None:
    """Registers ``tlsmc export-json`` (for :data:`tlsmc.cli.SUBCOMMANDS`)."""
    p = sub.add_parser(
        "export-json",
        help="write a scenario as the real-time binaries read it (resolved JSON, every number)",
        description="Reads a scenario file or a built-in as `tlsmc run` does and writes what it resolved (the arm's "
        "bodies and joints, friction, payload, disturbances, initial state, loop, sensor, reference and start move, "
        "every controller parameter) as JSON: what `tlsmc-target --scenario FILE.json` reads. The binaries run this "
        "command themselves when given a TOML file or a built-in name.",
    )
    p.add_argument("scenario", metavar="FILE|NAME", help=f"a scenario file, or one of {', '.join(BUILTIN)}")
    p.add_argument("--out", metavar="FILE", help="file to write (default: print to stdout)")
    p.set_defaults(handler=main_export_json)


def main_export_json(args: argparse.Namespace) -> int:
    """Writes the resolved-scenario file; returns the exit code."""
    target = output_file(args.out) if args.out else None
    scenario, source = resolve(args.scenario)
    text = export_json(scenario, source)
    if target is not None:
        target.write_text(text + "\n", encoding="utf-8")
    else:
        print_stdout(text)
    return 0
