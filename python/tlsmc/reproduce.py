"""`tlsmc reproduce`: the paper's Table 3 and Figs. 3–9, 11–15 from this project's scenarios.

The scenarios are SPEC §7's readings of a paper that gives no formulas for them, so the numbers
differ from the paper's; what is compared is the ranking of the four controllers.
"""

from __future__ import annotations

import json
import os
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from tlsmc._tlsmc import TlsmcError
from tlsmc.progress import ProgressBar
from tlsmc.result import Result
from tlsmc.scenarios import CONTROLLERS, builtin

__all__ = ["FIGURES", "PAPER_TABLE3", "Reproduction", "format_table", "reproduce"]

#: The paper's Table 3 (SPEC §8): degrees over 5–8 s, per run, controller and joint.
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
WINDOW = (5.0, 8.0)
LONG_RUN_SECONDS = 120.0


@dataclass
class Reproduction:
    """Everything `reproduce` computed: results by run and controller, our Table 3, errors of
    runs that failed, the long run and the figure files."""

    results: dict[str, dict[str, Result]] = field(default_factory=dict)
    table: dict[str, dict[str, Any]] = field(default_factory=dict)
    failures: dict[str, dict[str, str]] = field(default_factory=dict)
    long_run: Result | None = None
    figures: list[Path] = field(default_factory=list)


FigureBuilder = Callable[[Reproduction], Any]


def _fig_builders() -> list[tuple[str, str, FigureBuilder]]:
    from tlsmc import plotting as p

    def res(rep: Reproduction, run: str) -> dict[str, Result]:
        if not rep.results[run]:
            raise RuntimeError(f"no {run} run completed")
        return dict(rep.results[run])

    def first(rep: Reproduction, run: str) -> Result:
        return next(iter(res(rep, run).values()))

    def learners(rep: Reproduction, run: str, names: tuple[str, ...]) -> dict[str, Result]:
        chosen = {c: r for c, r in res(rep, run).items() if c in names}
        if not chosen:
            raise RuntimeError(f"none of {names} completed {run}")
        return chosen

    sim1_learners = ("RLTDE", "MLTDE", "Proposed")
    return [
        (
            "fig03_sim1_references.png",
            "Fig. 3",
            lambda r: p.plot_references(first(r, "sim1"), title="Fig. 3 — sim1 references"),
        ),
        (
            "fig04_sim1_errors.png",
            "Fig. 4",
            lambda r: p.plot_errors(res(r, "sim1"), title="Fig. 4 — sim1 control errors"),
        ),
        (
            "fig05_sim1_gains.png",
            "Fig. 5",
            lambda r: p.plot_gains(learners(r, "sim1", sim1_learners), title="Fig. 5 — sim1 gain learning"),
        ),
        (
            "fig06_sim2_disturbance.png",
            "Fig. 6",
            lambda r: p.plot_disturbance(first(r, "sim2"), title="Fig. 6 — sim2 disturbance on joint 2"),
        ),
        (
            "fig07_sim2_errors.png",
            "Fig. 7",
            lambda r: p.plot_errors(
                res(r, "sim2"), steady=(5.5, 8.0), title="Fig. 7 — sim2 control errors (disturbance at 6.0–6.2 s)"
            ),
        ),
        (
            "fig08_sim2_gains.png",
            "Fig. 8",
            lambda r: p.plot_gains(learners(r, "sim2", sim1_learners), title="Fig. 8 — sim2 gain variation"),
        ),
        (
            "fig09_sim2_torques.png",
            "Fig. 9",
            lambda r: p.plot_torques(res(r, "sim2"), title="Fig. 9 — sim2 control torques"),
        ),
        (
            "fig11_experiment_errors.png",
            "Fig. 11",
            lambda r: p.plot_errors(res(r, "experiment"), title="Fig. 11 — experiment (joint-1 target) control errors"),
        ),
        (
            "fig12_experiment_gains.png",
            "Fig. 12",
            lambda r: p.plot_gains(
                learners(r, "experiment", ("RLTDE", "Proposed")), title="Fig. 12 — experiment gain learning"
            ),
        ),
        (
            "fig13_experiment_torques.png",
            "Fig. 13",
            lambda r: p.plot_torques(res(r, "experiment"), title="Fig. 13 — experiment control torques"),
        ),
        (
            "fig14_long_run_error.png",
            "Fig. 14",
            lambda r: p.plot_long_run_error(_long(r), title="Fig. 14 — long-run control error"),
        ),
        (
            "fig15_long_run_gains.png",
            "Fig. 15",
            lambda r: p.plot_long_run_gains(_long(r), title="Fig. 15 — long-run gains"),
        ),
    ]


def _long(rep: Reproduction) -> Result:
    if rep.long_run is None:
        raise RuntimeError("the long run did not complete")
    return rep.long_run


#: The figure files `reproduce` writes, with the paper figure each stands for.
FIGURES: tuple[tuple[str, str], ...] = (
    ("fig03_sim1_references.png", "Fig. 3"),
    ("fig04_sim1_errors.png", "Fig. 4"),
    ("fig05_sim1_gains.png", "Fig. 5"),
    ("fig06_sim2_disturbance.png", "Fig. 6"),
    ("fig07_sim2_errors.png", "Fig. 7"),
    ("fig08_sim2_gains.png", "Fig. 8"),
    ("fig09_sim2_torques.png", "Fig. 9"),
    ("fig11_experiment_errors.png", "Fig. 11"),
    ("fig12_experiment_gains.png", "Fig. 12"),
    ("fig13_experiment_torques.png", "Fig. 13"),
    ("fig14_long_run_error.png", "Fig. 14"),
    ("fig15_long_run_gains.png", "Fig. 15"),
)


def reproduce(
    out: str | os.PathLike[str] = "tlsmc-out",
    *,
    long_run_seconds: float = LONG_RUN_SECONDS,
    figures: bool = True,
    stream: TextIO | None = None,
    progress: bool = True,
    tune: bool = False,
) -> Reproduction:
    """Runs sim1, sim2 and experiment with all four controllers and a long run of the proposed
    controller; prints Table 3 beside the paper's; writes ``table3.json`` and the figures.

    Parameters
    ----------
    out : path
        Output folder (created if missing).
    long_run_seconds : float
        Length of the long run of Figs. 14–15.
    figures : bool
        Whether to write the PNG figures.
    stream : TextIO, optional
        Where the table is printed (stdout by default); the progress bar goes to stderr.
    tune : bool
        Re-derive the equal-effort gains (``tlsmc tune``, 300 trials per controller, seed 0, on
        sim1 and on experiment) instead of reading the shipped ones (``tlsmc/tuned/``).
    """
    stream = stream if stream is not None else sys.stdout
    out_dir = Path(out)
    out_dir.mkdir(parents=True, exist_ok=True)
    rep = Reproduction()
    builders = _fig_builders() if figures else []
    total = len(RUNS) * len(CONTROLLERS) + 1 + len(builders)
    bar = ProgressBar(total, "tlsmc reproduce", stream=sys.stderr) if progress else None
    try:
        for run in RUNS:
            sc = builtin(run)
            rep.results[run] = {}
            rep.table[run] = {}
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
                    bar.advance(note=f"{run}/{c}")
        try:
            rep.long_run = builtin("long-run", duration=long_run_seconds).run("Proposed", progress=False)
        except TlsmcError as e:
            rep.failures.setdefault("long-run", {})["Proposed"] = str(e)
        if bar:
            bar.advance(note="long-run")
        (out_dir / "table3.json").write_text(json.dumps(rep.table, indent=2) + "\n", encoding="utf-8")
        if builders:
            import matplotlib

            matplotlib.use("Agg")
        for name, _paper, build in builders:
            try:
                fig = build(rep)
            except RuntimeError as e:
                rep.failures.setdefault("figures", {})[name] = f"not drawn: a run it needs failed ({e!r})"
            else:
                path = out_dir / name
                fig.savefig(path, dpi=100)
                rep.figures.append(path)
            if bar:
                bar.advance(note=name)
    finally:
        if bar:
            bar.close()
    stream.write(format_table(rep.table))
    for run, fails in rep.failures.items():
        for what, msg in fails.items():
            stream.write(f"FAILED {run}/{what}: {msg}\n")
    tuned = equal_effort_table(out_dir / "tuned" if tune else None)
    (out_dir / "table3_tuned.json").write_text(json.dumps(tuned, indent=2) + "\n", encoding="utf-8")
    stream.write("\nEqual tuning effort (every controller tuned by `tlsmc tune`, 300 trials, seed 0, on sim1 for ")
    stream.write("sim1/sim2 and on experiment):\n")
    stream.write(format_table(tuned))
    stream.write(f"wrote {out_dir / 'table3.json'}, table3_tuned.json and {len(rep.figures)} figures to {out_dir}/\n")
    return rep


#: Where the shipped equal-effort gains are: ``<training>_<controller>_tuned.toml``.
TUNED_DIR = Path(__file__).parent / "tuned"
#: The training scenario of each Table 3 run.
TRAINING = {"sim1": "sim1", "sim2": "sim1", "experiment": "experiment"}


def equal_effort_table(retune_into: Path | None = None) -> dict[str, dict[str, Any]]:
    """Table 3 with every controller on its equal-effort gains: read from :data:`TUNED_DIR`, or,
    with ``retune_into``, re-derived by :func:`tlsmc.tune.tune` (written there)."""
    from tlsmc.batch import run_batch
    from tlsmc.scenarios import load
    from tlsmc.tune import SEARCH_SPACES

    source = TUNED_DIR
    if retune_into is not None:
        from tlsmc.tune import tune, write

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


def _ranks(values: dict[str, float]) -> dict[str, int]:
    order = sorted(values, key=lambda c: values[c])
    return {c: i + 1 for i, c in enumerate(order)}


def format_table(
    ours: dict[str, dict[str, Any]], paper: dict[str, dict[str, dict[str, list[float]]]] = PAPER_TABLE3
) -> str:
    """Table 3 as text: per run, controller and column, the paper's value and ours with each
    one's rank among the four (1 = smallest error); ``=`` marks a column cell whose rank agrees.
    After each run, how many columns agree on the whole ranking and on the best controller."""
    enc = (getattr(sys.stdout, "encoding", None) or "ascii").lower()
    agree_mark, differ_mark = ("✓", "✗") if "utf" in enc else ("=", "x")
    lines = [
        "Table 3: tracking error in degrees over 5-8 s. Each cell: paper (rank) | ours (rank); "
        f"{agree_mark} = same rank as the paper, {differ_mark} = different.",
    ]
    for run, by_ctrl in paper.items():
        mine = ours.get(run, {})
        joints = len(next(iter(by_ctrl.values()))["ma_deg"])
        cols = [(metric, j) for j in range(joints) for metric in ("ma_deg", "rms_deg")]
        header = f"{run:<11}{'controller':<10}" + "".join(
            f"{('J' + str(j + 1) + (' MA' if m == 'ma_deg' else ' RMS')):^31}" for m, j in cols
        )
        lines += ["", header, "-" * len(header)]
        ranks_p: dict[tuple[str, int], dict[str, int]] = {}
        ranks_o: dict[tuple[str, int], dict[str, int]] = {}
        for m, j in cols:
            ranks_p[(m, j)] = _ranks({c: v[m][j] for c, v in by_ctrl.items()})
            ok = {c: v[m][j] for c, v in mine.items() if isinstance(v, dict) and m in v}
            ranks_o[(m, j)] = _ranks(ok) if len(ok) == len(by_ctrl) else {}
        for c in by_ctrl:
            row = f"{'':<11}{c:<10}"
            for m, j in cols:
                pv = by_ctrl[c][m][j]
                pr = ranks_p[(m, j)][c]
                mv = mine.get(c, {})
                if isinstance(mv, dict) and m in mv:
                    orank = ranks_o[(m, j)].get(c)
                    mark = "" if orank is None else (agree_mark if orank == pr else differ_mark)
                    cell = f"{pv:>9.4f} ({pr}) | {mv[m][j]:>9.4f} ({orank or '-'}) {mark}"
                else:
                    cell = f"{pv:>9.4f} ({pr}) | {'failed':>13}"
                row += f"{cell:<31}"
            lines.append(row)
        whole = sum(1 for k in cols if ranks_o[k] and ranks_o[k] == ranks_p[k])
        best = sum(1 for k in cols if ranks_o[k] and _best(ranks_o[k]) == _best(ranks_p[k]))
        lines.append(
            f"{'':<11}ranking agrees with the paper in {whole} of {len(cols)} columns; "
            f"the best controller agrees in {best} of {len(cols)} "
            f"(paper's best: {', '.join(sorted({_best(ranks_p[k]) for k in cols}))}; "
            f"ours: {', '.join(sorted({_best(ranks_o[k]) for k in cols if ranks_o[k]})) or '-'})"
        )
    return "\n".join(lines) + "\n"


def _best(ranks: dict[str, int]) -> str:
    return min(ranks, key=lambda c: ranks[c])
