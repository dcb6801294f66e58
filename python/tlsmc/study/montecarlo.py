"""Monte Carlo robustness: every controller on the same randomly varied plants, sensors and loops.

A scenario file's ``[montecarlo]`` table says what varies (read and checked by
:mod:`tlsmc.scenario_file.montecarlo_table`; the keys: docs/scenario-file.md). Variant ``i`` is
drawn from NumPy's PCG64 seeded with ``seed`` in a fixed order, so the same file and seed give
the same variants on every machine and engine; every controller runs the same variants (paired
comparison).
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from tlsmc._tlsmc import ParameterError
from tlsmc.scenario_file.montecarlo_table import (
    DISTRIBUTIONS,
    MAX_RUNS,
    OTHER_KEYS,
    check_distributions,
    check_range,
    read_montecarlo,
)
from tlsmc.study.batch import METRIC_NAMES, BatchResult, Run, add_engine_options, run_batch
from tlsmc.windows import default_window

if TYPE_CHECKING:
    from tlsmc.scenarios import Scenario

__all__ = [
    "DISTRIBUTIONS",
    "MonteCarlo",
    "check_distributions",
    "draw_variants",
    "montecarlo",
    "read_montecarlo",
    "summarise",
]


def draw_variants(spec: Mapping[str, Any], runs: int, seed: int) -> list[dict[str, Any]]:
    """The overrides of ``runs`` variants, drawn in a fixed order from PCG64(``seed``)."""
    rng = np.random.Generator(np.random.PCG64(seed))
    keys = [k for k in DISTRIBUTIONS if k in spec]
    # A variant with sensor noise draws its own noise seed too.
    noisy = any(DISTRIBUTIONS[k][0].startswith("sensor.noise_") for k in keys)
    variants = []
    for _ in range(runs):
        v: dict[str, Any] = {}
        for key in keys:
            target, kind, _, _ = DISTRIBUTIONS[key]
            vals = spec[key]
            if kind == "uniform":
                v[target] = float(rng.uniform(vals[0], vals[1]))
            elif kind == "integers":
                v[target] = int(rng.integers(vals[0], vals[1], endpoint=True))
            else:
                v[target] = int(vals[int(rng.integers(0, len(vals)))])
        if noisy:
            v["sensor.noise_seed"] = int(rng.integers(0, 2**63))
        variants.append(v)
    return variants


@dataclass
class MonteCarlo:
    """A finished Monte Carlo study: the batch table (one row per variant and controller), the
    variants' overrides, and the summary per controller."""

    table: BatchResult
    variants: list[dict[str, Any]]
    summary: dict[str, Any]


def summarise(table: BatchResult, controllers: Sequence[str]) -> dict[str, Any]:
    """Median, 95th percentile and worst of every metric and joint, and the failures, per
    controller (failed runs are counted, not averaged in)."""
    out: dict[str, Any] = {}
    names = np.array(table["controller"])
    ok = table.ok
    for c in controllers:
        rows = names == c
        good = rows & ok
        entry: dict[str, Any] = {"runs": int(rows.sum()), "failures": int((rows & ~ok).sum())}
        for m in METRIC_NAMES:
            a = table[m][good]
            stats: list[dict[str, float | None]] = []
            for j in range(a.shape[1]):
                col = a[:, j]
                col = col[~np.isnan(col)]
                if col.size == 0:
                    stats.append({"median": None, "p95": None, "worst": None})
                    continue
                stats.append(
                    {
                        "median": float(np.median(col)),
                        "p95": float(np.percentile(col, 95)),
                        "worst": float(np.max(col)),
                    }
                )
            entry[m] = stats
        out[c] = entry
    return out


def montecarlo(
    scenario: Scenario,
    *,
    runs: int | None = None,
    seed: int | None = None,
    controllers: Sequence[str] | None = None,
    spec: Mapping[str, Any] | None = None,
    engine: str = "local",
    address: str | None = None,
    workers: int | None = None,
    progress: bool | None = None,
) -> MonteCarlo:
    """Runs every controller on ``runs`` random variants of ``scenario``.

    Parameters
    ----------
    scenario : Scenario
        The nominal scenario; its ``montecarlo`` table (or ``spec``) says what varies.
    runs, seed : int, optional
        Override the table's ``runs`` (default 100) and ``seed`` (default 0).
    controllers : sequence of str, optional
        Default: the scenario's list.
    engine, address, workers, progress
        As for :func:`tlsmc.run_batch`.
    """
    from tlsmc.scenarios import Scenario

    given = spec is not None  # a scenario file's table was checked when the file was read
    spec = dict(spec if spec is not None else (scenario.montecarlo or {}))
    n = int(runs if runs is not None else spec.get("runs", 100))
    if not 1 <= n <= MAX_RUNS:
        raise ParameterError(f"parameter `runs` = {n}: must be in 1..={MAX_RUNS}")
    s = int(seed if seed is not None else spec.get("seed", 0))
    if s < 0:
        raise ParameterError(f"parameter `seed` = {s}: must be >= 0")
    for key in spec:
        if key not in DISTRIBUTIONS and key not in OTHER_KEYS:
            raise ParameterError(
                f"parameter `spec`: `{key}` is unknown; must be one of {', '.join([*OTHER_KEYS, *DISTRIBUTIONS])}"
            )
    for key in DISTRIBUTIONS:
        if key in spec:
            check_range("montecarlo", key, list(spec[key]))
    if given:
        check_distributions(scenario.raw, spec, "montecarlo")
    if not any(key in spec for key in DISTRIBUTIONS):
        raise ParameterError(
            f"scenario {scenario.name!r} has no [montecarlo] distributions: nothing would vary "
            f"(give one of {', '.join(DISTRIBUTIONS)})"
        )
    names = Scenario(scenario.raw, controllers=controllers).controllers if controllers else scenario.controllers
    window = tuple(spec.get("window", default_window(scenario.duration)))
    if engine == "ray":
        from tlsmc.study.engine_ray import connect

        connect(address)  # a Ray address that does not answer fails here, before any run
    variants = draw_variants(spec, n, s)
    batch: list[Run] = [(scenario, c, v) for v in variants for c in names]
    table = run_batch(
        batch,
        workers=workers,
        progress=progress,
        window=(float(window[0]), float(window[1])),
        engine=engine,
        address=address,
    )
    # Each row also says which variant it ran and what that variant drew.
    table.columns["variant"] = np.repeat(np.arange(n), len(names))
    for key in sorted({k for v in variants for k in v}):
        table.columns[key] = [v[key] for v in variants for _ in names]
    return MonteCarlo(table=table, variants=variants, summary=summarise(table, names))


def _markdown(mc: MonteCarlo, name: str) -> str:
    lines = [f"# Monte Carlo: {name}", "", f"{len(mc.variants)} variants per controller.", ""]
    lines += ["| controller | metric | joint | median | p95 | worst | failures |", "|---|---|---|---|---|---|---|"]
    for c, entry in mc.summary.items():
        for m in METRIC_NAMES:
            for j, st in enumerate(entry[m]):
                cells = ["—" if st[k] is None else f"{st[k]:.4g}" for k in ("median", "p95", "worst")]
                lines.append(f"| {c} | {m} | {j + 1} | {' | '.join(cells)} | {entry['failures']}/{entry['runs']} |")
    return "\n".join(lines) + "\n"


def box_plots(mc: MonteCarlo, out: Path, name: str) -> list[Path]:
    """One PNG per metric: a box per controller, one panel per joint (failed runs left out)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    table = mc.table
    controllers = list(mc.summary)
    names = np.array(table["controller"])
    ok = table.ok
    paths = []
    for m in METRIC_NAMES:
        a = table[m]
        joints = a.shape[1]
        fig, axes = plt.subplots(1, joints, figsize=(4 * joints + 1, 3.5), squeeze=False)
        for j in range(joints):
            data = []
            for c in controllers:
                col = a[(names == c) & ok, j]
                data.append(col[np.isfinite(col)])
            ax = axes[0][j]
            if any(d.size for d in data):
                ax.boxplot([d if d.size else np.array([np.nan]) for d in data], tick_labels=controllers)
            ax.set_title(f"{m}, joint {j + 1}")
            ax.grid(alpha=0.3)
        fig.suptitle(f"{name}: {m} over {len(mc.variants)} variants")
        fig.tight_layout()
        path = out / f"{name}_montecarlo_{m}.png"
        fig.savefig(path, dpi=90)
        plt.close(fig)
        paths.append(path)
    return paths


def write(mc: MonteCarlo, out: Path, name: str, *, figures: bool = True) -> list[Path]:
    """Writes DIR/NAME_montecarlo.csv (+ .parquet with pyarrow), the summary as JSON and
    Markdown, and the box plots."""
    out.mkdir(parents=True, exist_ok=True)
    written = []
    csv_path = out / f"{name}_montecarlo.csv"
    mc.table.save_csv(csv_path)
    written.append(csv_path)
    try:
        import pyarrow  # type: ignore[import-not-found, unused-ignore]  # noqa: F401
    except ImportError:
        pass
    else:
        pq_path = out / f"{name}_montecarlo.parquet"
        mc.table.save_parquet(pq_path)
        written.append(pq_path)
    js = out / f"{name}_montecarlo_summary.json"
    js.write_text(json.dumps({"scenario": name, "variants": len(mc.variants), "summary": mc.summary}, indent=2) + "\n")
    md = out / f"{name}_montecarlo_summary.md"
    md.write_text(_markdown(mc, name), encoding="utf-8")
    written += [js, md]
    if figures:
        written += box_plots(mc, out, name)
    return written


def add_montecarlo(sub: Any) -> None:
    """Registers `tlsmc montecarlo` (see :mod:`tlsmc.cli`)."""
    p = sub.add_parser(
        "montecarlo",
        help="Monte Carlo robustness of every controller over a scenario file's [montecarlo] table",
        description="Runs every controller on the same random variants of a scenario (plant scale, friction, "
        "payload, delays, noise, encoder resolution as its [montecarlo] table says); writes one row per run "
        "(CSV, and Parquet with pyarrow), a summary (median, p95, worst, failures) and box plots to DIR.",
    )
    p.add_argument("scenario", metavar="SCENARIO", help="scenario file (.toml) or built-in name")
    p.add_argument("--runs", type=int, help="variants (default: the table's `runs`, else 100)")
    p.add_argument("--seed", type=int, help="seed of the variants (default: the table's `seed`, else 0)")
    p.add_argument("--out", default="tlsmc-montecarlo", metavar="DIR", help="output folder")
    p.add_argument("--controller", action="append", metavar="NAME", help="only this controller (repeatable)")
    add_engine_options(p)
    p.add_argument("--workers", type=int, help="threads of the local engine (default: every core)")
    p.add_argument("--no-figures", action="store_true", help="skip the box plots")
    p.set_defaults(handler=_montecarlo_cli)


def load_scenario(name: str) -> Scenario:
    """A scenario file, or a built-in scenario by name."""
    from tlsmc.scenarios import BUILTIN, builtin, load

    if name.replace("_", "-").lower() in BUILTIN and not Path(name).exists():
        return builtin(name)
    return load(name)


def _montecarlo_cli(args: argparse.Namespace) -> int:
    from tlsmc.outputs import check_output_dir
    from tlsmc.study.batch import check_workers

    # Before any work: a bad --out or --workers must not lose the finished runs.
    check_output_dir(args.out)
    check_workers(args.workers)
    sc = load_scenario(args.scenario)
    mc = montecarlo(
        sc,
        runs=args.runs,
        seed=args.seed,
        controllers=args.controller,
        engine=args.engine,
        address=args.address,
        workers=args.workers,
        progress=True,
    )
    written = write(mc, Path(args.out), sc.name, figures=not args.no_figures)
    print(f"{sc.name}: {len(mc.variants)} variants x {len(mc.summary)} controllers")
    for c, entry in mc.summary.items():
        rms = ", ".join(
            "—" if st["median"] is None else f"J{j + 1} {st['median']:.4g} / {st['p95']:.4g} / {st['worst']:.4g}"
            for j, st in enumerate(entry["rms_deg"])
        )
        print(f"  {c:<9} RMS deg median / p95 / worst: {rms}; failures {entry['failures']}/{entry['runs']}")
    print(f"wrote {len(written)} files to {args.out}/")
    return 0
