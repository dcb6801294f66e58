"""The `tlsmc` command: `reproduce`, `run FILE.toml`, `export NAME`, `target`, `bridge`.

Subcommands register themselves through :data:`SUBCOMMANDS`: each entry adds its parser to
the sub-parser set and sets ``handler`` (a function of the parsed arguments returning the exit
code). The real-time `target` and `bridge` subcommands come from their own modules
(:mod:`tlsmc.target`, :mod:`tlsmc.bridge_cli`) and are appended to :data:`SUBCOMMANDS` here.

Exit codes of `reproduce`, `run` and `export`: 0 done; 1 `reproduce` found a result outside its
bounds; 2 bad input (an argument, a scenario file, an ``--out`` path), reported as one line on
stderr before anything runs or is written; 130 interrupted (Ctrl-C).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from tlsmc._tlsmc import ParameterError, TlsmcError

__all__ = ["SUBCOMMANDS", "build_parser", "main"]

SubParsers = Any  # argparse's _SubParsersAction is private
Adder = Callable[[SubParsers], None]


def _probe(folder: Path, shown: str) -> None:
    """Creates and removes a file in ``folder``: the only reliable test that it can be written
    (permissions, read-only or pseudo file systems such as /proc, running as root)."""
    try:
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".tlsmc-probe-"):
            pass
    except OSError as e:
        raise ParameterError(f"--out {shown}: cannot write there ({e.strerror or e})") from None


def output_dir(path: str) -> Path:
    """The ``--out DIR`` of `run` and `reproduce`, checked before any work starts: made if
    missing, and probed for writing. A problem is a :class:`ParameterError`, which :func:`main`
    reports as one line with exit code 2."""
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise ParameterError(f"--out {path}: exists and is not a directory")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise ParameterError(f"--out {path}: cannot make the folder ({e.strerror or e})") from None
    _probe(out, path)
    return out


def output_file(path: str) -> Path:
    """The ``--out FILE`` of `export`, checked like :func:`output_dir`: not a folder, in an
    existing folder that can be written (an existing file is replaced)."""
    out = Path(path)
    if out.is_dir():
        raise ParameterError(f"--out {path}: is a directory: must be a file name")
    if not out.parent.is_dir():
        raise ParameterError(f"--out {path}: the folder {out.parent} does not exist")
    _probe(out.parent, path)
    return out


def _inside(folder: Path, filename: str) -> Path:
    """``folder / filename``, refusing anything that would land elsewhere (a scenario name is
    checked when read; this keeps the guarantee if that check ever changes)."""
    target = folder / filename
    if Path(filename).name != filename or target.resolve().parent != folder.resolve():
        raise ParameterError(f"output file name {filename!r} would leave the --out folder {folder}")
    return target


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
    p.add_argument(
        "--tune",
        action="store_true",
        help="re-derive the equal-effort gains (tlsmc tune, 300 trials each) instead of reading the shipped ones",
    )
    p.set_defaults(handler=_reproduce)


def _reproduce(args: argparse.Namespace) -> int:
    from tlsmc.reproduce import reproduce

    if not (math.isfinite(args.long_run_seconds) and 0 < args.long_run_seconds <= 10_000):
        raise SystemExit(f"tlsmc reproduce: --long-run-seconds = {args.long_run_seconds}: must be in (0, 10000]")
    output_dir(args.out)
    rep = reproduce(args.out, long_run_seconds=args.long_run_seconds, figures=not args.no_figures, tune=args.tune)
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
    out = output_dir(args.out)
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
            # Suffixes are appended, not swapped in: a name may contain dots ("run-1.5").
            stem = f"{sc.name}_{c}"
            r.save_npz(_inside(out, f"{stem}.npz"))
            if args.csv:
                r.save_csv(_inside(out, f"{stem}.csv"))
            r.plot().savefig(_inside(out, f"{stem}.png"), dpi=100)
            bar.advance(note=c)
        plot_errors(results, steady=window, title=f"{sc.name}: control errors").savefig(
            _inside(out, f"{sc.name}_errors.png"), dpi=100
        )
        bar.advance(note="errors figure")
    (out / "metrics.json").write_text(json.dumps({sc.name: metrics}, indent=2) + "\n", encoding="utf-8")
    print(f"wrote results to {out}/")
    return 0


def _add_export(sub: SubParsers) -> None:
    p = sub.add_parser("export", help="write a built-in scenario as a TOML file to start your own from")
    p.add_argument("name", help="sim1, sim2, experiment or long-run")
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
    target = output_file(args.out) if args.out else None
    text = builtin(args.name, **kw).to_toml()
    if target is not None:
        target.write_text(text, encoding="utf-8")
    else:
        sys.stdout.write(text)
    return 0


def _add_target(sub: SubParsers) -> None:
    from tlsmc.target import add_target

    add_target(sub)


def _add_bridge(sub: SubParsers) -> None:
    from tlsmc.bridge_cli import add_bridge

    add_bridge(sub)


def _add_montecarlo(sub: SubParsers) -> None:
    from tlsmc.montecarlo import add_montecarlo

    add_montecarlo(sub)


def _add_tune(sub: SubParsers) -> None:
    from tlsmc.tune import add_tune

    add_tune(sub)


#: Subcommand registrars, in the order `tlsmc --help` lists them.
SUBCOMMANDS: list[Adder] = [_add_reproduce, _add_run, _add_export, _add_target, _add_bridge]
SUBCOMMANDS += [_add_tune, _add_montecarlo]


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
