"""The `tlsmc` command: `reproduce`, `run FILE.toml`, `export NAME`, `target`, `bridge`.

Subcommands register themselves through :data:`SUBCOMMANDS`: each entry adds its parser to
the sub-parser set and sets ``handler`` (a function of the parsed arguments returning the exit
code). The real-time `target` and `bridge` subcommands come from their own modules
(:mod:`tlsmc.target`, :mod:`tlsmc.bridge`) and are appended to :data:`SUBCOMMANDS` here.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from tlsmc._tlsmc import TlsmcError

__all__ = ["SUBCOMMANDS", "build_parser", "main"]

SubParsers = Any  # argparse's _SubParsersAction is private
Adder = Callable[[SubParsers], None]


def _add_reproduce(sub: SubParsers) -> None:
    p = sub.add_parser(
        "reproduce",
        help="Table 3 and Figs. 3-9, 11-15 of the paper from the built-in scenarios",
        description="Runs sim1, sim2 and experiment with all four controllers and a long run of the proposed "
        "controller; prints Table 3 beside the paper's values; writes DIR/table3.json and PNG figures.",
    )
    p.add_argument("--out", default="tlsmc-out", metavar="DIR", help="output folder (default: tlsmc-out/)")
    p.add_argument(
        "--long-run-seconds",
        type=float,
        default=120.0,
        metavar="S",
        help="length of the long run of Figs. 14-15 (default: 120)",
    )
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.set_defaults(handler=_reproduce)


def _reproduce(args: argparse.Namespace) -> int:
    from tlsmc.reproduce import reproduce

    if not (math.isfinite(args.long_run_seconds) and 0 < args.long_run_seconds <= 10_000):
        raise SystemExit(f"tlsmc reproduce: --long-run-seconds = {args.long_run_seconds}: must be in (0, 10000]")
    rep = reproduce(args.out, long_run_seconds=args.long_run_seconds, figures=not args.no_figures)
    return 1 if rep.failures else 0


def _add_run(sub: SubParsers) -> None:
    p = sub.add_parser(
        "run",
        help="run a TOML scenario file",
        description="Runs the controllers a scenario file lists; prints MA/RMS errors; writes per controller "
        "NAME_CONTROLLER.npz (every signal) and .png, a comparison figure, and metrics.json to DIR.",
    )
    p.add_argument("file", metavar="FILE.toml", help="scenario file (see `tlsmc export sim1` for an example)")
    p.add_argument("--out", default="tlsmc-out", metavar="DIR", help="output folder (default: tlsmc-out/)")
    p.add_argument(
        "--controller",
        action="append",
        metavar="NAME",
        help="run only this controller (repeatable; default: the file's list)",
    )
    p.add_argument(
        "--window",
        nargs=2,
        type=float,
        metavar=("LO", "HI"),
        help="metrics window in s (default: 5 8, or the whole run if shorter than 8 s)",
    )
    p.add_argument("--csv", action="store_true", help="also write NAME_CONTROLLER.csv")
    p.set_defaults(handler=_run)


def _run(args: argparse.Namespace) -> int:
    import matplotlib

    matplotlib.use("Agg")
    from tlsmc.plotting import plot_errors
    from tlsmc.progress import ProgressBar
    from tlsmc.scenarios import Scenario, load

    sc = load(args.file)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    window = tuple(args.window) if args.window else ((5.0, 8.0) if sc.duration >= 8.0 else (0.0, sc.duration))
    names = Scenario(sc.raw, controllers=args.controller).controllers if args.controller else sc.controllers
    results = {}
    metrics: dict[str, Any] = {}
    print(f"{sc.name}: {sc.joints} joints, {sc.duration} s; MA / RMS error (deg) over {window[0]}-{window[1]} s")
    with ProgressBar(len(names) + 1, f"tlsmc run {sc.name}") as bar:
        for c in names:
            r = sc.run(c)
            results[c] = r
            m = r.metrics(window)
            metrics[c] = m.to_dict()
            cells = "  ".join(f"J{j + 1} {m.ma_deg[j]:.4f} / {m.rms_deg[j]:.4f}" for j in range(r.joints))
            print(f"  {c:<9} {cells}")
            stem = out / f"{sc.name}_{c}"
            r.save_npz(stem.with_suffix(".npz"))
            if args.csv:
                r.save_csv(stem.with_suffix(".csv"))
            r.plot().savefig(stem.with_suffix(".png"), dpi=100)
            bar.advance(note=c)
        plot_errors(results, steady=window, title=f"{sc.name}: control errors").savefig(
            out / f"{sc.name}_errors.png", dpi=100
        )
        bar.advance(note="errors figure")
    (out / "metrics.json").write_text(json.dumps({sc.name: metrics}, indent=2) + "\n", encoding="utf-8")
    print(f"wrote results to {out}/")
    return 0


def _add_export(sub: SubParsers) -> None:
    p = sub.add_parser("export", help="write a built-in scenario as a TOML file to start your own from")
    p.add_argument("name", help="sim1, sim2, experiment, long-run, ur5-track, panda-track or panda-payload")
    p.add_argument("--out", metavar="FILE", help="file to write (default: print to stdout)")
    p.add_argument("--duration", type=float, help="long-run only: its length in s (default 600)")
    p.add_argument("--seed", type=int, default=0, help="long-run only: seed of its disturbance pulses")
    p.set_defaults(handler=_export)


def _export(args: argparse.Namespace) -> int:
    from tlsmc.scenarios import builtin

    kw: dict[str, Any] = {}
    if args.duration is not None:
        kw["duration"] = args.duration
    if args.seed:
        kw["seed"] = args.seed
    text = builtin(args.name, **kw).to_toml()
    if args.out:
        Path(args.out).write_text(text, encoding="utf-8")
    else:
        sys.stdout.write(text)
    return 0


def _add_target(sub: SubParsers) -> None:
    from tlsmc.target import add_target

    add_target(sub)


def _add_bridge(sub: SubParsers) -> None:
    from tlsmc.bridge import add_bridge

    add_bridge(sub)


#: Subcommand registrars, in the order `tlsmc --help` lists them.
SUBCOMMANDS: list[Adder] = [_add_reproduce, _add_run, _add_export, _add_target, _add_bridge]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="tlsmc",
        description="Two-level gain-learning nonlinear sliding mode control of robot manipulators.",
    )
    from tlsmc import __version__

    parser.add_argument("--version", action="version", version=f"tlsmc {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for add in SUBCOMMANDS:
        add(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the `tlsmc` console script; returns the exit code."""
    args = build_parser().parse_args(argv)
    try:
        code: int = args.handler(args)
    except TlsmcError as e:
        print(f"tlsmc {args.command}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"tlsmc {args.command}: interrupted", file=sys.stderr)
        return 130
    return code


if __name__ == "__main__":
    sys.exit(main())
