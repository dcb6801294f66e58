"""The `tlsmc` command: `reproduce`, `run FILE.toml`, `init MODEL`, `export NAME`, `target`, `bridge`.

Subcommands register themselves through :data:`SUBCOMMANDS`: each entry adds its parser to
the sub-parser set and sets ``handler`` (a function of the parsed arguments returning the exit
code). The real-time `target` and `bridge` subcommands come from their own modules
(:mod:`tlsmc.rt.target`, :mod:`tlsmc.rt.bridge_cli`) and are appended to :data:`SUBCOMMANDS` here.

Exit codes of `reproduce`, `run`, `init` and `export`: 0 done; 1 `reproduce` found a result
outside its bounds; 2 bad input (an argument, a scenario file, a model file, an ``--out`` path),
reported as one line on stderr before anything runs or is written; 3 `run` ran every controller
and wrote everything, but at least one controller failed (diverged, or its step refused a
non-finite value): its row in the table says what failed and when (:data:`EXIT_CONTROLLER_FAILED`);
130 interrupted (Ctrl-C).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tlsmc import _tlsmc
from tlsmc._tlsmc import ParameterError, TlsmcError
from tlsmc.outputs import output_dir, output_file
from tlsmc.rt.cli_options import rule_of, take_negative_values
from tlsmc.windows import DEFAULT_WINDOW_TEXT, default_window

__all__ = ["SUBCOMMANDS", "build_parser", "main"]

SubParsers = Any  # argparse's _SubParsersAction is private
EXIT_CONTROLLER_FAILED = 3
"""`tlsmc run`'s exit code when at least one controller failed and everything else was written."""
Adder = Callable[[SubParsers], None]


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
        "controller; prints Table 3 beside the paper's values; writes DIR/table3.json, every figure as PNG and SVG, "
        "and DIR/index.html (the table and every figure on one page). The model: docs/model.md.",
    )
    p.add_argument("--out", default="tlsmc-out", metavar="DIR", help="output folder (default: tlsmc-out/)")
    p.add_argument(
        "--long-run-seconds",
        type=float,
        default=120.0,
        metavar="S",
        help="length of the long run of Figs. 14-15 (default: 120)",
    )
    p.add_argument("--no-figures", action="store_true", help="skip the figures")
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
    from tlsmc.scenarios import BUILTIN

    p = sub.add_parser(
        "run",
        help="run a TOML scenario file or a built-in scenario",
        description="Runs the controllers a scenario lists; prints MA/RMS errors; writes a folder of its own, "
        "DIR/NAME/ (NAME: the file's name without .toml, or the built-in's name; never overwritten: an existing "
        "folder gets the next free NAME-2, NAME-3, ... unless --overwrite), holding scenario.toml (exactly what ran, "
        "every key), metrics.json, per controller CONTROLLER.npz (every signal) and a figure, comparison figures "
        "(PNG and SVG) and index.html. A controller that fails (diverges) is a row of the table saying what "
        "failed and when, its record up to the failure is saved, and the run goes on with the others; the exit "
        f"code is then {EXIT_CONTROLLER_FAILED}, after everything is written. The model: docs/model.md.",
    )
    p.add_argument(
        "file",
        metavar="FILE.toml|NAME",
        help=f"scenario file (start from `tlsmc export sim1`) or a built-in: {', '.join(BUILTIN)}",
    )
    p.add_argument(
        "--out", default="tlsmc-out/runs", metavar="DIR", help="where the run's folder goes (default: tlsmc-out/runs/)"
    )
    p.add_argument("--overwrite", action="store_true", help="reuse DIR/NAME/ if it exists, replacing its files")
    p.add_argument(
        "--controller",
        action="append",
        metavar="NAME",
        help="run only this controller (repeatable; default: the scenario's list)",
    )
    p.add_argument(
        "--window",
        nargs=2,
        type=float,
        metavar=("LO", "HI"),
        help=f"metrics window in s (default: {DEFAULT_WINDOW_TEXT}; -inf inf: the whole run)",
    )
    take_negative_values(p)
    p.add_argument("--duration", type=float, metavar="S", help="built-in long runs only: length in s (default 600)")
    p.add_argument("--seed", type=int, default=0, help="built-in long runs only: seed of the disturbance pulses")
    p.add_argument("--csv", action="store_true", help="also write CONTROLLER.csv")
    p.add_argument("--no-figures", action="store_true", help="skip the figures")
    p.set_defaults(handler=_run)


def run_folder(parent: Path, name: str, *, overwrite: bool = False) -> Path:
    """``parent/name``, or the first free ``parent/name-2``, ``name-3``, … if it exists (unless
    ``overwrite``): a run never silently replaces another's files."""
    folder = parent / name
    if overwrite:
        return folder
    k = 2
    while folder.exists():
        folder = parent / f"{name}-{k}"
        k += 1
    return folder


def _load_scenario(args: argparse.Namespace) -> tuple[Any, str]:
    """The scenario ``args.file`` names (a file, else a built-in) and the run folder's name."""
    from tlsmc._tlsmc import ScenarioError
    from tlsmc.scenarios import BUILTIN, builtin, load

    path = Path(args.file)
    key = args.file.replace("_", "-").lower()
    if path.exists() or (key not in BUILTIN and args.file.endswith(".toml")):
        if args.duration is not None or args.seed != 0:
            raise ScenarioError(f"{args.file}: --duration and --seed apply only to the built-in long runs")
        return load(path), path.stem or "scenario"
    if key not in BUILTIN:
        raise ScenarioError(f"{args.file}: no such file, and not a built-in scenario ({', '.join(BUILTIN)})")
    kw: dict[str, Any] = {"seed": args.seed}
    if args.duration is not None:
        kw["duration"] = args.duration
    return builtin(key, **kw), key


def _metrics_table(
    joints: int,
    rows: dict[str, Any],
    failures: dict[str, Failure] | None = None,
    order: Sequence[str] | None = None,
) -> list[str]:
    """MA / RMS per controller and joint, at most 100 columns (blocks of four joints); a failed
    controller's row says what failed and when."""
    from tlsmc.index_page import format_value

    failures = failures or {}
    names = list(order) if order is not None else [*rows, *failures]
    out = []
    for lo in range(0, joints, 4):
        js = range(lo, min(joints, lo + 4))
        head = f"{'controller':<10}" + "".join(
            f"{'J' + str(j + 1) + ' MA':>11}{'J' + str(j + 1) + ' RMS':>11}" for j in js
        )
        out += [head, "-" * len(head)]
        for c in names:
            if c in failures:
                out.append(f"{c:<10}  {failures[c].summary()}")
            elif c in rows:
                m = rows[c]
                out.append(
                    f"{c:<10}" + "".join(f"{format_value(m.ma_deg[j]):>11}{format_value(m.rms_deg[j]):>11}" for j in js)
                )
    return out


def _run(args: argparse.Namespace) -> int:
    from tlsmc._tlsmc import ScenarioError
    from tlsmc.progress import ProgressBar
    from tlsmc.scenarios import Scenario, joints_text

    sc, stem = _load_scenario(args)
    names = Scenario(sc.raw, controllers=args.controller).controllers if args.controller else sc.controllers
    if args.window:
        try:
            window = _tlsmc.window_bounds(args.window[0], args.window[1], sc.duration)
        except ParameterError as e:
            raise ParameterError(f"--window {args.window[0]:g} {args.window[1]:g}: {rule_of(e)}") from None
    else:
        window = default_window(sc.duration)
    parent = output_dir(args.out)
    out = run_folder(parent, stem, overwrite=args.overwrite)
    if args.overwrite and out.exists():
        if not (out / "scenario.toml").is_file():
            raise ScenarioError(
                f"--overwrite: {out}/ exists and is not a tlsmc run folder (no scenario.toml); not touched"
            )
        for old in out.iterdir():
            if old.is_file():
                old.unlink()  # a run folder holds only what `tlsmc run` wrote
    if out.name != stem:
        print(f"{parent / stem}/ exists: writing to {out}/ instead (--overwrite reuses it)")
    out.mkdir(parents=True, exist_ok=True)
    (out / "scenario.toml").write_text(sc.to_toml(), encoding="utf-8")
    # The header first, flushed: a long run shows at once what it is running.
    print(f"{sc.name}: {joints_text(sc.joints)}, {sc.duration:g} s; {', '.join(names)}", flush=True)
    results: dict[str, Any] = {}
    metrics: dict[str, Any] = {}
    failures: dict[str, Failure] = {}
    steps = len(names) + (0 if args.no_figures else 3)
    with ProgressBar(steps, f"tlsmc run {sc.name}") as bar:
        for c in names:
            try:
                r = sc.run(c)
            except TlsmcError as e:
                # A failed controller is a result: its row says what and when, its samples so
                # far are saved, and the others still run.
                failures[c] = Failure.of(e)
                if e.record is None or len(e.record) == 0:
                    bar.advance(note=f"{c} failed")
                    continue
                from tlsmc.result import Result

                r = Result(e.record, sc.name)
            else:
                metrics[c] = r.metrics(window)
            results[c] = r
            r.save_npz(_inside(out, f"{c}.npz"))
            if args.csv:
                r.save_csv(_inside(out, f"{c}.csv"))
            bar.advance(note=c if c not in failures else f"{c} failed")
        figures = [] if args.no_figures or not results else _run_figures(results, out, window, bar)
    doc = {
        "scenario": sc.name,
        "source": str(args.file),
        "joints": sc.joints,
        "window_s": list(window),
        "units": {"ma_deg": "degree", "rms_deg": "degree", "window_s": "second", "t": "second"},
        "controllers": {c: m.to_dict() for c, m in metrics.items()},
        "failed": {c: f.to_dict() for c, f in failures.items()},
    }
    (out / "metrics.json").write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
    _run_index(out, sc, args, metrics, window, figures, failures, saved=list(results))
    print(f"MA and RMS tracking error (deg) over {window[0]:g}-{window[1]:g} s")
    for line in _metrics_table(sc.joints, metrics, failures, order=names):
        print(f"  {line}")
    print(f"wrote {out}/; open {out / 'index.html'} to see it all")
    if failures:
        print(
            f"{len(failures)} of {len(names)} controllers failed ({', '.join(failures)}); exit code "
            f"{EXIT_CONTROLLER_FAILED}",
            file=sys.stderr,
        )
        return EXIT_CONTROLLER_FAILED
    return 0


@dataclass
class Failure:
    """How a controller's run failed: the error's kind and message, when, and which quantity."""

    kind: str
    message: str
    t: float | None
    quantity: str | None
    samples: int

    @classmethod
    def of(cls, e: TlsmcError) -> Failure:
        quantity = None
        if e.parameter is not None:
            quantity = e.parameter if e.joint is None else f"{e.parameter}[{e.joint}]"
        t = float(e.t) if e.t is not None else None
        samples = len(e.record) if e.record is not None else 0
        return cls(type(e).__name__, str(e), t, quantity, samples)

    def summary(self) -> str:
        """One line: what failed, when, which quantity."""
        when = f" at t = {self.t:.4g} s" if self.t is not None else ""
        what = f": `{self.quantity}` not finite" if self.quantity is not None and self.kind != "ParameterError" else ""
        return f"FAILED{when}{what} ({self.kind})"

    def to_dict(self) -> dict[str, Any]:
        return {
            "error": self.kind,
            "message": self.message,
            "t": self.t,
            "quantity": self.quantity,
            "samples_saved": self.samples,
        }


def _run_figures(results: dict[str, Any], out: Path, window: tuple[float, ...], bar: Any) -> list[tuple[str, str]]:
    import matplotlib

    matplotlib.use("Agg")
    from tlsmc import plotting as p

    lo, hi = window
    figures: list[tuple[str, str]] = []

    def save(fig: Any, name: str, caption: str) -> None:
        p.save_figure(fig, out / name)
        figures.append((f"{name}.png", caption))

    save(
        p.plot_errors(results, transient=(0.0, min(2.0, hi)), steady=(lo, hi), title="tracking errors"),
        "errors",
        f"Tracking errors: (a) the first seconds, (b) the peak error per 20 ms over {lo:g}–{hi:g} s, log scale.",
    )
    bar.advance(note="errors")
    zoom = (lo + 0.5 * (hi - lo), min(hi, lo + 0.5 * (hi - lo) + 0.1))
    save(
        p.plot_torques(results, zoom=zoom, title="applied torques"),
        "torques",
        f"Applied torques: the whole run and {zoom[0]:g}–{zoom[1]:g} s sample by sample.",
    )
    bar.advance(note="torques")
    sliding = [c for c in results if c in p.SLIDING]
    if sliding:
        save(p.plot_sliding(results, title="sliding variable"), "sliding", "Sliding variable s (PPPD has none).")
    bar.advance(note="sliding")
    for c, r in results.items():
        save(r.plot(), c, f"{c}: tracking, error, torque, sliding variable and adapted gains.")
    return figures


def _run_index(
    out: Path,
    sc: Any,
    args: argparse.Namespace,
    metrics: dict[str, Any],
    window: tuple[float, ...],
    figures: list[tuple[str, str]],
    failures: dict[str, Failure] | None = None,
    saved: Sequence[str] | None = None,
) -> None:
    import html

    from tlsmc.index_page import format_value, write_index

    failures = failures or {}
    saved = list(saved) if saved is not None else list(metrics)
    head = "".join(f"<th>J{j + 1} MA</th><th>J{j + 1} RMS</th>" for j in range(sc.joints))
    rows = "".join(
        f"<tr><th>{html.escape(c)}</th>"
        + "".join(
            f"<td>{format_value(m.ma_deg[j])}</td><td>{format_value(m.rms_deg[j])}</td>" for j in range(sc.joints)
        )
        + "</tr>"
        for c, m in metrics.items()
    )
    rows += "".join(
        f'<tr><th>{html.escape(c)}</th><td colspan="{2 * sc.joints}">{html.escape(f.summary())}: '
        f"{html.escape(f.message)}</td></tr>"
        for c, f in failures.items()
    )
    files = [("scenario.toml", "the scenario exactly as it ran, every key"), ("metrics.json", "the table above")]
    note = {c: " up to its failure" for c in failures}
    files += [(f"{c}.npz", f"{c}: every recorded signal{note.get(c, '')} (NumPy)") for c in saved]
    if args.csv:
        files += [(f"{c}.csv", f"{c}: every recorded signal{note.get(c, '')} (CSV)") for c in saved]
    write_index(
        out,
        title=f"tlsmc run {sc.name}",
        intro=f"{args.file}: MA and RMS tracking error in degrees over {window[0]:g}–{window[1]:g} s.",
        tables=f"<table>\n<tr><th>controller</th>{head}</tr>\n{rows}\n</table>",
        figures=figures,
        files=files,
    )


def _add_init(sub: SubParsers) -> None:
    p = sub.add_parser(
        "init",
        help="write a starter scenario for your own arm from its URDF or MJCF",
        description="Reads MODEL (a URDF, or an MJCF run by MuJoCo) and writes a scenario file that `tlsmc run` "
        "runs as it is: the joint names, an initial pose inside the position limits, a slow sinusoid inside the "
        "position and velocity limits, per-joint tau_max from the effort limits, and all four controllers with the "
        "gains the model sets (docs/model.md §5.4), each key under a comment giving its rule, and notes on what to "
        "change. What it had to assume (a joint without limits) is written in the file and printed on stderr.",
    )
    p.add_argument("model", metavar="MODEL", help="the arm's URDF (.urdf) or MJCF (.xml, .mjcf) file")
    p.add_argument("--base", metavar="LINK", help="URDF: the chain's base link (default: the root link)")
    p.add_argument("--tip", metavar="LINK", help="URDF: the chain's tip link (default: the end of the chain if unique)")
    p.add_argument("--out", metavar="FILE", help="file to write (default: print to stdout)")
    p.set_defaults(handler=_init)


def _init(args: argparse.Namespace) -> int:
    from tlsmc.starter import starter

    target = output_file(args.out) if args.out else None
    try:
        made = starter(args.model, base=args.base, tip=args.tip, out=target)
    except (ValueError, OSError) as e:
        # A model the reader refuses: one line, as every bad input.
        if isinstance(e, TlsmcError):
            raise
        raise ParameterError(f"{args.model}: {e}") from None
    for line in made.assumptions:
        print(f"tlsmc init: assumed: {line}", file=sys.stderr)
    if target is not None:
        target.write_text(made.text, encoding="utf-8")
        print(f"wrote {target}; run it with: tlsmc run {target}", file=sys.stderr)
    else:
        sys.stdout.write(made.text)
    return 0


def _add_export(sub: SubParsers) -> None:
    from tlsmc.scenarios import BUILTIN

    p = sub.add_parser(
        "export",
        help="write a built-in scenario as a TOML file to start your own from",
        description="Writes every key of a built-in scenario with its value and a comment giving its unit and rule; "
        "options that are off are written commented out. `tlsmc run FILE.toml` reads it back to the same scenario.",
    )
    p.add_argument("name", help=", ".join(BUILTIN))
    p.add_argument("--out", metavar="FILE", help="file to write (default: print to stdout)")
    p.add_argument("--duration", type=float, help="long runs only: their length in s (default 600)")
    p.add_argument("--seed", type=int, default=0, help="long runs only: seed of their disturbance pulses")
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
    from tlsmc.rt.target import add_target

    add_target(sub)


def _add_export_json(sub: SubParsers) -> None:
    from tlsmc.resolved import add_export_json

    add_export_json(sub)


def _add_bridge(sub: SubParsers) -> None:
    from tlsmc.rt.bridge_cli import add_bridge

    add_bridge(sub)


def _add_montecarlo(sub: SubParsers) -> None:
    from tlsmc.study.montecarlo import add_montecarlo

    add_montecarlo(sub)


def _add_tune(sub: SubParsers) -> None:
    from tlsmc.study.tune import add_tune

    add_tune(sub)


#: Subcommand registrars, in the order `tlsmc --help` lists them.
SUBCOMMANDS: list[Adder] = [_add_reproduce, _add_run, _add_init, _add_export, _add_target, _add_bridge]
SUBCOMMANDS += [_add_tune, _add_montecarlo, _add_export_json]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="tlsmc",
        description="Two-level gain-learning nonlinear sliding mode control of robot manipulators. "
        "Every equation it implements, and how it reads the paper: docs/model.md.",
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
        # An option the bindings refused carries its words naming the flag (`--phase-us`, not `phase_us`).
        print(f"tlsmc {args.command}: error: {getattr(e, 'cli_message', None) or e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"tlsmc {args.command}: interrupted", file=sys.stderr)
        return 130
    return code


if __name__ == "__main__":
    sys.exit(main())
