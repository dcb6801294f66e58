"""`tlsmc target`: the virtual joint-1 target (tlsmc-rt's, through the bindings) as its own process.

It needs no cargo-built binary: :class:`tlsmc._tlsmc.Target` runs tlsmc-rt's ``run_target`` in a
thread of the extension with the interpreter released. Ctrl-C or SIGTERM stops it within a period
and its counters are printed as JSON, exactly as ``tlsmc-target`` prints them.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
from pathlib import Path
from types import FrameType
from typing import Any

from tlsmc._tlsmc import Target

__all__ = ["add_target", "int_arg", "main_target", "print_stdout"]


def int_arg(text: str) -> int:
    """An integer option (argparse ``type=``): one the loop's 64-bit integers can hold, so that
    its own rule, with its range, is what refuses it (not an ``OverflowError`` traceback)."""
    v = int(text)
    if not -(2**63) <= v < 2**63:
        raise argparse.ArgumentTypeError(f"{text}: far outside the option's range (see --help)")
    return v


int_arg.__name__ = "int"  # argparse's message for a non-number stays "invalid int value: 'x'"


def print_stdout(text: str) -> None:
    """Prints ``text`` on stdout; a reader that went away (``| head -c1``: EPIPE) is not an error.

    Files are written before this is called, so nothing is lost. stdout is pointed at /dev/null
    so that the interpreter's own flush at exit raises nothing either.
    """
    try:
        print(text, flush=True)
    except BrokenPipeError:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)


def add_target(sub: Any) -> None:
    """Registers ``tlsmc target`` (for :data:`tlsmc.cli.SUBCOMMANDS`)."""
    p = sub.add_parser(
        "target",
        help="run the virtual joint-1 target (docs/model.md §3) in real time over UDP or a serial line",
        description="The virtual joint-1 target: 1 kHz RK4 plant, 5760 ppr encoder, a state frame every period, "
        "commands applied from the first substep after they arrive, a watchdog that ramps torque to zero. "
        "Runs until --duration or Ctrl-C/SIGTERM, then prints its counters as JSON on stdout.",
    )
    p.add_argument("--udp", metavar="HOST:PORT", help="address to bind (e.g. 127.0.0.1:9000)")
    p.add_argument("--peer", metavar="HOST:PORT", help="with --udp: the only address commands are accepted from")
    p.add_argument(
        "--serial",
        metavar="PATH",
        help="a tty device, or `pty` to create a pseudo-terminal (its path is printed on stderr as `serial-pty: PATH`)",
    )
    p.add_argument("--baud", type=int_arg, default=921_600, help="serial baud rate (default 921600)")
    p.add_argument(
        "--duration", type=float, metavar="S", help="stop after S seconds (at most 604800; default: run until stopped)"
    )
    p.add_argument(
        "--watchdog-periods",
        type=int_arg,
        default=3,
        metavar="N",
        help="no valid command for N periods ramps torque to zero (1..1000, default 3; a command may ask for another "
        "timeout, at most 1 s): torque is zero at most 1.1 s after the last valid command",
    )
    p.add_argument("--ramp-ms", type=float, default=2.0, help="watchdog ramp to zero torque (ms, 0..100, default 2)")
    p.add_argument("--spin-us", type=int_arg, default=50, help="spin this long before each tick (µs, default 50)")
    p.add_argument(
        "--cmd-spin-us",
        type=int_arg,
        default=100,
        help="also spin ± this long around when commands have been arriving (µs, default 100; 0: off)",
    )
    p.add_argument("--json", metavar="PATH", help="also write the counters to PATH")
    p.add_argument("--no-rt", action="store_true", help="do not ask for SCHED_FIFO and locked memory")
    p.add_argument("--priority", type=int_arg, default=80, help="SCHED_FIFO priority (default 80)")
    p.set_defaults(handler=main_target)


def _unwritable(path: Path) -> str | None:
    """Why ``path`` cannot be the output file (``None`` if it can): checked by opening it to append."""
    if path.is_dir():
        return "is a directory: must be a file name"
    if not path.parent.is_dir():
        return f"the folder {path.parent} does not exist"
    try:
        with path.open("a", encoding="utf-8"):
            pass
    except OSError as e:
        return f"cannot write there ({e.strerror or e})"
    return None


def _sigterm_as_interrupt(signum: int, frame: FrameType | None) -> None:
    raise KeyboardInterrupt


def main_target(args: argparse.Namespace) -> int:
    """Runs the target as the CLI asks; returns the exit code."""
    if args.udp is None and args.serial is None:
        print("tlsmc target: error: give --udp HOST:PORT --peer HOST:PORT, or --serial PATH|pty", file=sys.stderr)
        return 2
    if args.json:
        # Checked before the run: a bad path must not lose the counters at the end.
        problem = _unwritable(Path(args.json))
        if problem:
            print(f"tlsmc target: error: --json {args.json}: {problem}", file=sys.stderr)
            return 2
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
            realtime=not args.no_rt,
            priority=args.priority,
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
    print(f"tlsmc target: {target.link} ready", file=sys.stderr, flush=True)
    previous = signal.signal(signal.SIGTERM, _sigterm_as_interrupt)
    report: dict[str, Any] | None
    try:
        report = target.run()
    except KeyboardInterrupt:
        # The target stopped cleanly before the interrupt was raised; its counters are kept.
        report = target.report
        if report is None:
            raise
    finally:
        signal.signal(signal.SIGTERM, previous)
    text = json.dumps(report, indent=2)
    if args.json:
        Path(args.json).write_text(text + "\n", encoding="utf-8")
    print_stdout(text)
    return 0
