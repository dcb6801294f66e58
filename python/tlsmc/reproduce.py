"""`tlsmc reproduce`: the paper's Table 3 and Figs. 3–9, 11–15 from this project's scenarios.

The scenarios are readings (docs/model.md §7) of a paper that gives no formulas for them, so the
numbers differ from the paper's; what is compared is the ranking of the four controllers. The
output folder gets ``table3.json`` (ours beside the paper's, with window and units), every figure
as PNG and SVG, and ``index.html``, one page with the table and every figure.
"""

from __future__ import annotations

import html
import json
import os
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from tlsmc._tlsmc import TlsmcError, __version__
from tlsmc.index_page import FORMATS, format_value, write_index
from tlsmc.progress import ProgressBar
from tlsmc.result import Result
from tlsmc.scenarios import CONTROLLERS, Scenario, builtin
from tlsmc.windows import TABLE3_WINDOW

__all__ = [
    "BOUNDARY_LAYER_PHI",
    "FIGURES",
    "PAPER_TABLE3",
    "FigureSpec",
    "Reproduction",
    "format_table",
    "format_value",
    "reproduce",
    "table3_document",
    "write_index",
]

#: The paper's Table 3: degrees over 5–8 s, per run, controller and joint (docs/model.md §8).
PAPER_TABLE3: dict[str, dict[str, dict[str, list[float]]]] = {
    "sim1": {
        "RLTDE": {"ma_deg": [0.4749, 0.2406], "rms_deg": [0.1417, 0.0694]},
        "PPPD": {"ma_deg": [0.2715, 0.2505], "rms_deg": [0.2170, 0.1890]},
        "MLTDE": {"ma_deg": [0.0847, 0.2652], "rms_deg": [0.0413, 0.1776]},
        "Proposed": {"ma_deg": [0.0268, 0.0086], "rms_deg": [0.0171, 0.0049]},
    },
    "sim2": {
        "RLTDE": {"ma_deg": [8.3728, 46.2209], "rms_deg": [1.8853, 8.5338]},
        "PPPD": {"ma_deg": [36.1909, 164.64], "rms_deg": [8.9667, 38.9088]},
        "MLTDE": {"ma_deg": [153.5829, 139.2691], "rms_deg": [38.5389, 36.503]},
        "Proposed": {"ma_deg": [1.7547, 14.1212], "rms_deg": [0.3691, 3.3696]},
    },
    "experiment": {
        "RLTDE": {"ma_deg": [0.75], "rms_deg": [0.28]},
        "PPPD": {"ma_deg": [0.7], "rms_deg": [0.43]},
        "MLTDE": {"ma_deg": [0.98], "rms_deg": [0.42]},
        "Proposed": {"ma_deg": [0.39], "rms_deg": [0.13]},
    },
}

RUNS: tuple[str, ...] = ("sim1", "sim2", "experiment")
WINDOW = TABLE3_WINDOW
LONG_RUN_SECONDS = 120.0
#: The boundary layer of the extra experiment run (the value of
#: scenarios/experiment-boundary-layer.toml; docs/results.md).
BOUNDARY_LAYER_PHI = 0.2


@dataclass
class Reproduction:
    """Everything `reproduce` computed: results by run and controller, our Table 3, errors of
    runs that failed, the long run, the boundary-layer run and the files written."""

    results: dict[str, dict[str, Result]] = field(default_factory=dict)
    table: dict[str, dict[str, Any]] = field(default_factory=dict)
    failures: dict[str, dict[str, str]] = field(default_factory=dict)
    long_run: Result | None = None
    boundary_layer: Result | None = None
    figures: list[Path] = field(default_factory=list)
    captions: dict[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class FigureSpec:
    """One figure `reproduce` draws: its file stem, the paper figure it stands for (or ``""``),
    a one-line caption, and how to draw it."""

    name: str
    paper: str
    caption: str
    build: Callable[[Reproduction], Any]


def _res(rep: Reproduction, run: str, names: Sequence[str] = CONTROLLERS) -> dict[str, Result]:
    chosen = {c: r for c, r in rep.results.get(run, {}).items() if c in names}
    if not chosen:
        raise RuntimeError(f"none of {', '.join(names)} completed {run}")
    return chosen


def _first(rep: Reproduction, run: str) -> Result:
    return next(iter(_res(rep, run).values()))


def _long(rep: Reproduction) -> Result:
    if rep.long_run is None:
        raise RuntimeError("the long run did not complete")
    return rep.long_run


def _boundary(rep: Reproduction) -> tuple[Result, Result]:
    plain = rep.results.get("experiment", {}).get("Proposed")
    if plain is None or rep.boundary_layer is None:
        raise RuntimeError("the experiment runs of the proposed controller did not complete")
    return plain, rep.boundary_layer


def _figures() -> tuple[FigureSpec, ...]:
    from tlsmc import plotting as p

    learners = ("RLTDE", "MLTDE", "Proposed")
    log = f"(b) the peak error per 20 ms over Table 3's {WINDOW[0]:g}–{WINDOW[1]:g} s window on a log scale"
    return (
        FigureSpec(
            "fig03_sim1_references",
            "Fig. 3",
            "sim1: the desired joint angles (our reading of the paper's Fig. 3).",
            lambda r: p.plot_references(_first(r, "sim1"), title="Fig. 3 — sim1: reference signals"),
        ),
        FigureSpec(
            "fig04_sim1_errors",
            "Fig. 4",
            f"sim1: tracking errors of the four controllers; (a) the first 2 s, {log}.",
            lambda r: p.plot_errors(_res(r, "sim1"), title="Fig. 4 — sim1: control errors"),
        ),
        FigureSpec(
            "fig04s_sim1_sliding",
            "",
            "sim1: sliding variable s of the three sliding-mode controllers (each on its own manifold; "
            "PPPD has none); (b) its peak per 20 ms on a log scale.",
            lambda r: p.plot_sliding(_res(r, "sim1"), title="sim1: sliding variable"),
        ),
        FigureSpec(
            "fig05_sim1_gains",
            "Fig. 5",
            "sim1: the learned gains with their units (RLTDE's robust gain, MLTDE's inertia, the proposed K0, K1, K2).",
            lambda r: p.plot_gains(_res(r, "sim1", learners), title="Fig. 5 — sim1: gain learning"),
        ),
        FigureSpec(
            "fig06_sim2_disturbance",
            "Fig. 6",
            "sim2: the disturbance, 100 N·m on joint 2 for 6.0 ≤ t < 6.2 s.",
            lambda r: p.plot_disturbance(_first(r, "sim2"), title="Fig. 6 — sim2: disturbance torque"),
        ),
        FigureSpec(
            "fig07_sim2_errors",
            "Fig. 7",
            f"sim2: tracking errors; (a) around the pulse, 5.8–7.5 s, {log}.",
            lambda r: p.plot_errors(_res(r, "sim2"), transient=(5.8, 7.5), title="Fig. 7 — sim2: control errors"),
        ),
        FigureSpec(
            "fig08_sim2_gains",
            "Fig. 8",
            "sim2: the learned gains through the pulse.",
            lambda r: p.plot_gains(_res(r, "sim2", learners), title="Fig. 8 — sim2: gain variation"),
        ),
        FigureSpec(
            "fig09_sim2_torques",
            "Fig. 9",
            "sim2: applied torques, the whole run and, sample by sample, 5.95–6.3 s around the pulse.",
            lambda r: p.plot_torques(_res(r, "sim2"), zoom=(5.95, 6.3), title="Fig. 9 — sim2: control torques"),
        ),
        FigureSpec(
            "fig11_experiment_errors",
            "Fig. 11",
            f"experiment (joint-1 target, 5760 ppr encoder): tracking errors; (a) the first 2 s, {log}.",
            lambda r: p.plot_errors(_res(r, "experiment"), title="Fig. 11 — experiment: control errors"),
        ),
        FigureSpec(
            "fig11s_experiment_sliding",
            "",
            "experiment: sliding variable s of the three sliding-mode controllers; (b) its peak per 20 ms, log scale.",
            lambda r: p.plot_sliding(_res(r, "experiment"), title="experiment: sliding variable"),
        ),
        FigureSpec(
            "fig12_experiment_gains",
            "Fig. 12",
            "experiment: the learned gains of RLTDE and the proposed controller.",
            lambda r: p.plot_gains(
                _res(r, "experiment", ("RLTDE", "Proposed")), title="Fig. 12 — experiment: gain learning"
            ),
        ),
        FigureSpec(
            "fig13_experiment_torques",
            "Fig. 13",
            "experiment: applied torques, the whole run and 7.0–7.1 s sample by sample (the ripple).",
            lambda r: p.plot_torques(_res(r, "experiment"), title="Fig. 13 — experiment: control torques"),
        ),
        FigureSpec(
            "fig13b_experiment_boundary_layer",
            "",
            "experiment, proposed controller: the paper's sgn(s) against the boundary layer "
            f"sat(s/{BOUNDARY_LAYER_PHI:g}) (an option; scenarios/experiment-boundary-layer.toml).",
            lambda r: p.plot_boundary_layer(
                *_boundary(r), phi=BOUNDARY_LAYER_PHI, title="experiment: proposed controller with a boundary layer"
            ),
        ),
        FigureSpec(
            "fig14_long_run_error",
            "Fig. 14",
            "long-run: tracking error of the proposed controller and the random disturbance pulses (shaded).",
            lambda r: p.plot_long_run_error(_long(r), title="Fig. 14 — long run: control error"),
        ),
        FigureSpec(
            "fig15_long_run_gains",
            "Fig. 15",
            "long-run: the proposed controller's adapted gains K0, K1, K2 with their units; pulses shaded.",
            lambda r: p.plot_long_run_gains(_long(r), title="Fig. 15 — long run: gain adaptation"),
        ),
    )


#: The figures `reproduce` draws, in order: ``(file stem, paper figure or "")``.
FIGURES: tuple[tuple[str, str], ...] = (
    ("fig03_sim1_references", "Fig. 3"),
    ("fig04_sim1_errors", "Fig. 4"),
    ("fig04s_sim1_sliding", ""),
    ("fig05_sim1_gains", "Fig. 5"),
    ("fig06_sim2_disturbance", "Fig. 6"),
    ("fig07_sim2_errors", "Fig. 7"),
    ("fig08_sim2_gains", "Fig. 8"),
    ("fig09_sim2_torques", "Fig. 9"),
    ("fig11_experiment_errors", "Fig. 11"),
    ("fig11s_experiment_sliding", ""),
    ("fig12_experiment_gains", "Fig. 12"),
    ("fig13_experiment_torques", "Fig. 13"),
    ("fig13b_experiment_boundary_layer", ""),
    ("fig14_long_run_error", "Fig. 14"),
    ("fig15_long_run_gains", "Fig. 15"),
)


#: The formats every figure is written in.
def _boundary_layer_scenario() -> Scenario:
    doc = builtin("experiment").to_dict()
    doc["name"] = "experiment-boundary-layer"
    doc["controller"]["proposed"]["boundary_layer"] = [BOUNDARY_LAYER_PHI]
    return Scenario.from_dict(doc, source="experiment with a boundary layer")


def reproduce(
    out: str | os.PathLike[str] = "tlsmc-out",
    *,
    long_run_seconds: float = LONG_RUN_SECONDS,
    figures: bool = True,
    stream: TextIO | None = None,
    progress: bool = True,
    tune: bool = False,
) -> Reproduction:
    """Runs sim1, sim2 and experiment with all four controllers, the experiment once more with
    the proposed controller's boundary layer, and a long run of the proposed controller; prints
    Table 3 beside the paper's; writes ``table3.json``, the figures (PNG and SVG) and
    ``index.html`` (the table and every figure on one page).

    Parameters
    ----------
    out : path
        Output folder (created if missing; files of an earlier reproduction are replaced).
    long_run_seconds : float
        Length of the long run of Figs. 14–15.
    figures : bool
        Whether to draw the figures.
    stream : TextIO, optional
        Where the table is printed (stdout by default); progress goes to stderr.
    progress : bool
        Whether to show each stage's progress on stderr.
    tune : bool
        Re-derive the equal-effort gains (``tlsmc tune``, 300 trials per controller, seed 0, on
        sim1 and on experiment) instead of reading the shipped ones (``tlsmc/tuned/``).
    """
    stream = stream if stream is not None else sys.stdout
    out_dir = Path(out)
    out_dir.mkdir(parents=True, exist_ok=True)
    rep = Reproduction()
    builders = _figures() if figures else ()
    stages = len(RUNS) + 1 + (1 if builders else 0)

    def stage(i: int, what: str, total: int) -> ProgressBar | None:
        return ProgressBar(total, f"tlsmc reproduce [{i}/{stages}] {what}", stream=sys.stderr) if progress else None

    for i, run in enumerate(RUNS, start=1):
        sc = builtin(run)
        extra = run == "experiment"
        bar = stage(
            i,
            f"{run}: {len(CONTROLLERS)} controllers" + (" + boundary layer" if extra else ""),
            len(CONTROLLERS) + extra,
        )
        rep.results[run] = {}
        rep.table[run] = {}
        try:
            for c in CONTROLLERS:
                try:
                    r = sc.run(c, progress=False)
                except TlsmcError as e:
                    rep.failures.setdefault(run, {})[c] = str(e)
                    rep.table[run][c] = {"error": str(e)}
                else:
                    rep.results[run][c] = r
                    rep.table[run][c] = r.metrics(WINDOW).to_dict()
                if bar:
                    bar.advance(note=c)
            if extra:
                try:
                    rep.boundary_layer = _boundary_layer_scenario().run("Proposed", progress=False)
                except TlsmcError as e:
                    rep.failures.setdefault("experiment-boundary-layer", {})["Proposed"] = str(e)
                if bar:
                    bar.advance(note="boundary layer")
        finally:
            if bar:
                bar.close()
    long_sc = builtin("long-run", duration=long_run_seconds)
    bar = stage(len(RUNS) + 1, f"long-run: {long_run_seconds:g} s, Proposed", long_sc.samples)

    def tick(done: int, _total: int) -> None:
        if bar:
            bar.update(done)

    try:
        rep.long_run = long_sc.run("Proposed", progress=tick if bar else False)
    except TlsmcError as e:
        rep.failures.setdefault("long-run", {})["Proposed"] = str(e)
    finally:
        if bar:
            bar.update(long_sc.samples if rep.long_run is not None else bar.done)
            bar.close()
    table_path = out_dir / "table3.json"
    table_path.write_text(json.dumps(table3_document(rep.table), indent=2) + "\n", encoding="utf-8")
    tuned = equal_effort_table(out_dir / "tuned" if tune else None)
    tuned_path = out_dir / "table3_tuned.json"
    tuned_path.write_text(json.dumps(tuned, indent=2) + "\n", encoding="utf-8")
    if builders:
        import matplotlib

        matplotlib.use("Agg")
        from tlsmc.plotting import save_figure

        bar = stage(
            stages, f"figures: {len(builders)}, each as {' and '.join(f.upper() for f in FORMATS)}", len(builders)
        )
        try:
            for fig_spec in builders:
                try:
                    fig = fig_spec.build(rep)
                except RuntimeError as e:
                    rep.failures.setdefault("figures", {})[fig_spec.name] = f"not drawn: a run it needs failed ({e})"
                else:
                    paths = save_figure(fig, out_dir / fig_spec.name, formats=FORMATS)
                    rep.figures.extend(paths)
                    rep.captions[fig_spec.name] = _caption(fig_spec, rep)
                if bar:
                    bar.advance(note=fig_spec.name)
        finally:
            if bar:
                bar.close()
    index = write_index(
        out_dir,
        title="tlsmc reproduce: the paper's Table 3 and figures",
        intro=(
            f"tlsmc {__version__}. Our runs of the paper's scenarios as we read them (docs/model.md §7) beside the "
            "paper's numbers. Errors in degrees over 5 ≤ t ≤ 8 s. Each cell: the value and, in brackets, its rank "
            "among the four controllers (1 = smallest error); a bold rank of ours agrees with the paper's."
        ),
        tables=_html_table3(rep.table)
        + "<h2>Equal tuning effort</h2><p>Every controller on the gains <code>tlsmc tune</code> found with the same "
        + "budget (300 trials, seed 0; trained on sim1 for sim1 and sim2, on experiment for experiment).</p>"
        + _html_table3(tuned),
        figures=[(p.name, rep.captions[p.stem]) for p in rep.figures if p.suffix == ".png"],
        files=[
            (table_path.name, "Table 3: ours beside the paper's, with the window and units (JSON)"),
            (tuned_path.name, "Table 3 on the equal-effort gains (JSON)"),
        ],
        failures=rep.failures,
    )
    stream.write(format_table(rep.table))
    for run, fails in rep.failures.items():
        for what, msg in fails.items():
            stream.write(f"FAILED {run}/{what}: {msg}\n")
    stream.write("\nEqual tuning effort: every controller tuned by `tlsmc tune` (300 trials, seed 0),\n")
    stream.write("on sim1 for sim1 and sim2, on experiment for experiment:\n")
    stream.write(format_table(tuned))
    stream.write(f"wrote table3.json, table3_tuned.json and {len(rep.figures)} figure files to {out_dir}/\n")
    stream.write(f"open {index} to see the table and every figure\n")
    return rep


#: Where the shipped equal-effort gains are: ``<training>_<controller>_tuned.toml``.
TUNED_DIR = Path(__file__).parent / "tuned"
#: The training scenario of each Table 3 run.
TRAINING = {"sim1": "sim1", "sim2": "sim1", "experiment": "experiment"}


def equal_effort_table(retune_into: Path | None = None) -> dict[str, dict[str, Any]]:
    """Table 3 with every controller on its equal-effort gains: read from :data:`TUNED_DIR`, or,
    with ``retune_into``, re-derived by :func:`tlsmc.study.tune.tune` (written there)."""
    from tlsmc.scenarios import load
    from tlsmc.study.batch import run_batch
    from tlsmc.study.tune import SEARCH_SPACES

    source = TUNED_DIR
    if retune_into is not None:
        from tlsmc.study.tune import tune, write

        for training in sorted(set(TRAINING.values())):
            sc = builtin(training)
            write(tune(sc, trials=300, seed=0), sc, retune_into, figure=True)
        source = retune_into
    runs = []
    for run, training in TRAINING.items():
        for c in CONTROLLERS:
            params = load(source / f"{training}_{c}_tuned.toml").raw.controller(c).params
            runs.append((builtin(run), c, {k: params[k] for k in SEARCH_SPACES[c]}))
    table = run_batch(runs, window=WINDOW, progress=False)
    out: dict[str, dict[str, Any]] = {run: {} for run in TRAINING}
    for i, (sc, c, _) in enumerate(runs):
        if table["error"][i] is not None:
            out[sc.name][c] = {"error": table["error"][i]}
        else:
            j = int(table["joints"][i])
            out[sc.name][c] = {m: [float(v) for v in table[m][i][:j]] for m in ("ma_deg", "rms_deg")}
    return out


def _caption(fig: FigureSpec, rep: Reproduction) -> str:
    text = f"{fig.paper}: {fig.caption}" if fig.paper else f"Not in the paper: {fig.caption}"
    if fig.name == "fig13b_experiment_boundary_layer" and rep.boundary_layer is not None:
        bl = rep.boundary_layer.metrics(WINDOW)
        plain = rep.table["experiment"].get("Proposed", {})
        if "ma_deg" in plain:
            text += (
                f" MA {format_value(plain['ma_deg'][0])}° → {format_value(bl.ma_deg[0])}°, "
                f"RMS {format_value(plain['rms_deg'][0])}° → {format_value(bl.rms_deg[0])}° "
                f"over {WINDOW[0]:g}–{WINDOW[1]:g} s."
            )
    return text


def table3_document(ours: Mapping[str, Mapping[str, Any]]) -> dict[str, Any]:
    """``table3.json``: per run and controller our MA/RMS and the paper's, with window and units.
    A run that failed has ``"error"`` in place of ``"ours"``'s numbers."""
    runs: dict[str, Any] = {}
    for run, by_ctrl in PAPER_TABLE3.items():
        mine = ours.get(run, {})
        runs[run] = {
            "joints": len(next(iter(by_ctrl.values()))["ma_deg"]),
            "controllers": {
                c: {"ours": mine.get(c, {"error": "not run"}), "paper": paper} for c, paper in by_ctrl.items()
            },
        }
    return {
        "description": "Table 3 of the paper beside ours: maximum absolute (MA) and root-mean-square (RMS) "
        "tracking error per joint over the window (docs/model.md §6.2, §8).",
        "window_s": list(WINDOW),
        "units": {"ma_deg": "degree", "rms_deg": "degree", "window_s": "second"},
        "tlsmc_version": __version__,
        "runs": runs,
    }


def _ranks(values: Mapping[str, float]) -> dict[str, int]:
    order = sorted(values, key=lambda c: values[c])
    return {c: i + 1 for i, c in enumerate(order)}


def _best(ranks: Mapping[str, int]) -> str:
    return min(ranks, key=lambda c: ranks[c])


@dataclass(frozen=True)
class _Column:
    """One column of Table 3 (a metric of a joint) of one run: values and ranks, paper and ours."""

    metric: str
    joint: int
    paper: dict[str, float]
    ours: dict[str, float]
    paper_rank: dict[str, int]
    ours_rank: dict[str, int]


def _columns(run: str, ours: Mapping[str, Mapping[str, Any]]) -> list[_Column]:
    by_ctrl = PAPER_TABLE3[run]
    mine = ours.get(run, {})
    joints = len(next(iter(by_ctrl.values()))["ma_deg"])
    cols = []
    for metric in ("ma_deg", "rms_deg"):
        for j in range(joints):
            paper = {c: v[metric][j] for c, v in by_ctrl.items()}
            got = {c: float(v[metric][j]) for c, v in mine.items() if isinstance(v, dict) and metric in v}
            ranks = _ranks(got) if len(got) == len(paper) else {}
            cols.append(_Column(metric, j, paper, got, _ranks(paper), ranks))
    return cols


def _agreement(cols: Sequence[_Column]) -> tuple[int, int, str, str]:
    whole = sum(1 for k in cols if k.ours_rank and k.ours_rank == k.paper_rank)
    best = sum(1 for k in cols if k.ours_rank and _best(k.ours_rank) == _best(k.paper_rank))
    paper_best = ", ".join(sorted({_best(k.paper_rank) for k in cols}))
    ours_best = ", ".join(sorted({_best(k.ours_rank) for k in cols if k.ours_rank})) or "-"
    return whole, best, paper_best, ours_best


def format_table(ours: Mapping[str, Mapping[str, Any]]) -> str:
    """Table 3 as text at most 100 columns wide: per run one row per controller and joint, MA and
    RMS, each as the paper's value and ours with each one's rank among the four (1 = smallest
    error) and a mark saying whether our rank is the paper's. After each run, how many columns
    agree on the whole ranking and on the best controller."""
    enc = (getattr(sys.stdout, "encoding", None) or "ascii").lower()
    agree, differ = ("✓", "✗") if "utf" in enc else ("=", "x")
    lines = [
        f"Table 3: tracking error in degrees over {WINDOW[0]:g}-{WINDOW[1]:g} s. "
        "Each cell: value (rank among the four,",
        f"1 = smallest error); {agree} our rank is the paper's, {differ} it is not.",
    ]
    for run in PAPER_TABLE3:
        cols = _columns(run, ours)
        by_metric = {m: [k for k in cols if k.metric == m] for m in ("ma_deg", "rms_deg")}
        joints = len(by_metric["ma_deg"])
        head = f"{run:<12}{'':<6}{'MA paper':>13}{'MA ours':>16}   {'RMS paper':>13}{'RMS ours':>16}"
        lines += ["", head, "-" * len(head)]
        for c in PAPER_TABLE3[run]:
            for j in range(joints):
                row = f"{(c if j == 0 else ''):<12}{('J' + str(j + 1)) if joints > 1 else '':<6}"
                for m in ("ma_deg", "rms_deg"):
                    k = by_metric[m][j]
                    row += f"{format_value(k.paper[c]):>9} ({k.paper_rank[c]})"
                    if c in k.ours:
                        rank = k.ours_rank.get(c)
                        mark = "" if rank is None else (agree if rank == k.paper_rank[c] else differ)
                        row += f"{format_value(k.ours[c]):>10} ({rank or '-'}) {mark}"
                    else:
                        row += f"{'failed':>16}"
                    row += "  " if m == "ma_deg" else ""
                lines.append(row.rstrip())
        whole, best, paper_best, ours_best = _agreement(cols)
        lines.append(f"ranking as the paper's in {whole} of {len(cols)} columns; best controller as the paper's")
        lines.append(f"in {best} of {len(cols)} (paper's best: {paper_best}; ours: {ours_best})")
    return "\n".join(lines) + "\n"


def _html_table3(ours: Mapping[str, Mapping[str, Any]]) -> str:
    parts = []
    for run in PAPER_TABLE3:
        cols = _columns(run, ours)
        head = "".join(
            f"<th>J{k.joint + 1} {'MA' if k.metric == 'ma_deg' else 'RMS'}<br>paper</th>"
            f"<th>J{k.joint + 1} {'MA' if k.metric == 'ma_deg' else 'RMS'}<br>ours</th>"
            for k in cols
        )
        rows = []
        for c in PAPER_TABLE3[run]:
            cells = []
            for k in cols:
                cells.append(f"<td>{format_value(k.paper[c])} ({k.paper_rank[c]})</td>")
                if c in k.ours:
                    rank = k.ours_rank.get(c)
                    shown = f"<b>{rank}</b>" if rank == k.paper_rank[c] else str(rank or "-")
                    cells.append(f"<td>{format_value(k.ours[c])} ({shown})</td>")
                else:
                    cells.append("<td>failed</td>")
            rows.append(f"<tr><th>{html.escape(c)}</th>{''.join(cells)}</tr>")
        whole, best, paper_best, ours_best = _agreement(cols)
        parts.append(
            f"<h3>{html.escape(run)}</h3>\n<table>\n<tr><th>controller</th>{head}</tr>\n"
            + "\n".join(rows)
            + f"\n</table>\n<p>Ranking as the paper's in {whole} of {len(cols)} columns; best controller as the "
            f"paper's in {best} of {len(cols)} (paper's best: {html.escape(paper_best)}; ours: "
            f"{html.escape(ours_best)}).</p>"
        )
    return "\n".join(parts)
