"""`tlsmc target`: the virtual target (tlsmc-rt's, through the bindings) as its own process: the
paper's joint 1, or with ``--scenario FILE|NAME`` any scenario's plant (docs/bridge.md, "The
virtual target"; the scenario is resolved here, by the Python reader, as `tlsmc export-json` does).

It needs no cargo-built binary: :class:`tlsmc._tlsmc.Target` runs tlsmc-rt's ``run_target`` in a
thread of the extension with the interpreter released. Ctrl-C or SIGTERM stops it within a period
and its counters are printed as JSON, exactly as ``tlsmc-target`` prints them.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from tlsmc import _tlsmc
from tlsmc._tlsmc import ParameterError, Target, TlsmcError
from tlsmc.outputs import check_output_file, print_stdout
from tlsmc.rt.cli_options import add_deprecated, add_options
from tlsmc.rt.sigterm import sigterm_as_interrupt

__all__ = [
    "add_target",
    "check_output_file",
    "main_target",
    "print_stdout",
    "rt_mode",
    "say_rt",
]


def rt_mode(args: argparse.Namespace, who: str) -> str:
    """``"auto"`` or ``"off"`` from ``--rt`` and the deprecated ``--no-rt`` (a warning; not both),
    by the binaries' rule and words (:func:`tlsmc._tlsmc.rt_mode`)."""
    mode, warnings = _tlsmc.rt_mode(args.rt, args.no_rt)
    for w in warnings:
        print(f"{who}: warning: {w}", file=sys.stderr)
    return mode


def say_rt(mode: str, priority: int, who: str) -> None:
    """Says on stderr what real time is asked for (the report says what was granted)."""
    if mode == "off":
        print(f"{who}: real time off (--rt off): normal priority, memory not locked", file=sys.stderr, flush=True)
    else:
        msg = f"{who}: real time (--rt auto): asking for SCHED_FIFO priority {priority} and locked memory"
        print(msg, file=sys.stderr, flush=True)


def rt_report(mode: str, priority: int, granted: Any) -> dict[str, Any]:
    """A report's ``realtime`` entry: the mode asked for, the priority, what the OS granted (as
    tlsmc-rt's ``cli::rt_report``)."""
    return {"requested": mode, "priority": priority, **(granted if isinstance(granted, dict) else {})}


def add_target(sub: Any) -> None:
    """Registers ``tlsmc target`` (for :data:`tlsmc.cli.SUBCOMMANDS`): the options of
    ``tlsmc-target --help``, from its one table (:data:`tlsmc._tlsmc.TARGET_OPTIONS`)."""
    p = sub.add_parser(
        "target",
        help="run the virtual target (joint 1, or --scenario's plant) in real time over UDP or a serial line",
        description="The virtual joint-1 target: 1 kHz RK4 plant, 5760 ppr encoder, a state frame every period, "
        "commands applied from the first substep after they arrive, a watchdog that ramps torque to zero. "
        "With --scenario, that scenario's plant, disturbances, initial state, period, substeps, tau_max and "
        "encoder instead, its N joints on the wire. "
        "Runs until --duration or Ctrl-C/SIGTERM, then prints its counters as JSON on stdout. "
        "The same options, names, defaults and help as tlsmc-target.",
    )
    add_options(p, _tlsmc.TARGET_OPTIONS)
    add_deprecated(p, _tlsmc.TARGET_DEPRECATED)
    p.set_defaults(handler=main_target)


def scenario_json(spec: str) -> str:
    """The resolved-scenario file ``--scenario SPEC`` names: a ``.json`` as it is, anything else
    (a TOML file, a built-in name) resolved by the Python reader (:mod:`tlsmc.resolved`)."""
    if spec.lower().endswith(".json"):
        try:
            return Path(spec).read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as e:
            raise ParameterError(f"--scenario {spec}: cannot read: {getattr(e, 'strerror', None) or e}") from None
    from tlsmc.resolved import export_json, resolve

    try:
        return export_json(*resolve(spec))
    except TlsmcError as e:
        # Named as tlsmc-target names what `tlsmc export-json` refused.
        raise ParameterError(f"--scenario {spec}: {e}") from None


def main_target(args: argparse.Namespace) -> int:
    """Runs the target as the CLI asks; returns the exit code."""
    if args.udp is None and args.serial is None:
        print("tlsmc target: error: give --udp HOST:PORT --peer HOST:PORT, or --serial PATH|pty", file=sys.stderr)
        return 2
    if args.json:
        # Checked before the run: a bad path must not lose the counters at the end.
        try:
            check_output_file("--json", Path(args.json))
        except ParameterError as e:
            print(f"tlsmc target: error: {e}", file=sys.stderr)
            return 2
    mode = rt_mode(args, "tlsmc target")
    # Resolved before the link opens: a scenario the target cannot run sends nothing.
    scenario = None if args.scenario is None else scenario_json(args.scenario)
    try:
        target = Target(
            udp=args.udp,
            peer=args.peer,
            serial=args.serial,
            baud_rate=args.baud,
            duration=args.duration,
            watchdog_periods=args.watchdog_periods,
            ramp_ms=args.ramp_ms,
            spin_us=args.spin_us,
            cmd_spin_us=args.cmd_spin_us,
            realtime=mode == "auto",
            priority=args.priority,
            key=args.key,
            scenario_json=scenario,
        )
    except OverflowError as e:
        print(f"tlsmc target: error: a value is out of range: {e}", file=sys.stderr)
        return 2
    except OSError as e:
        print(f"tlsmc target: error: {e}", file=sys.stderr)
        return 2
    if target.pty_path is not None:
        # Machine-readable for scripts and tests: the device a controller opens.
        print(f"serial-pty: {target.pty_path}", file=sys.stderr, flush=True)
    if target.scenario is None:
        print(f"tlsmc target: {target.link} ready", file=sys.stderr, flush=True)
    else:
        ready = f"tlsmc target: {target.link} ready: scenario {target.scenario} ({target.joints} joints)"
        print(ready, file=sys.stderr, flush=True)
    say_rt(mode, args.priority, "tlsmc target")
    report: dict[str, Any] | None
    try:
        with sigterm_as_interrupt():
            report = target.run()
    except KeyboardInterrupt:
        # The target stopped cleanly before the interrupt was raised; its counters are kept.
        report = target.report
        if report is None:
            raise
    report["realtime"] = rt_report(mode, args.priority, report.get("realtime"))
    text = json.dumps(report, indent=2)
    if args.json:
        Path(args.json).write_text(text + "\n", encoding="utf-8")
    print_stdout(text)
    return 0
