"""Monte Carlo robustness: every controller on the same randomly varied plants, sensors and loops.

A scenario file's ``[montecarlo]`` table says what varies; each entry is optional::

    [montecarlo]
    runs = 1000                 # variants (each run by every controller); `--runs` overrides
    seed = 0
    window = [5.0, 8.0]         # metrics window (s)
    mass = [0.8, 1.2]           # uniform factor on every mass      -> plant.scale.mass
    length = [0.8, 1.2]         # uniform factor on every length    -> plant.scale.length
    friction = [0.5, 1.5]       # uniform factor on friction        -> plant.scale.friction
    payload = [0.0, 1.0]        # uniform payload mass (kg)         -> plant.payload.mass
    payload_radius = [0.1, 0.1] # single joint: payload distance (m)-> plant.payload.radius
    delay = [0, 2]              # uniform integer measurement delay -> sensor.delay
    torque_delay = [0, 1]       # uniform integer torque delay      -> actuator.delay
    noise_theta = [0.0, 1e-4]   # uniform std of position noise     -> sensor.noise_theta
    noise_theta_dot = [0.0, 1e-3]
    ppr = [1024, 2048, 5760]    # encoder resolution, one of these  -> sensor.ppr

Variant ``i`` is drawn from NumPy's PCG64 seeded with ``seed`` in a fixed order, so the same
file and seed give the same variants on every machine and engine; every controller runs the
same variants (paired comparison).
"""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from tlsmc._tlsmc import ParameterError, ScenarioError
from tlsmc.batch import METRIC_NAMES, BatchResult, Run, run_batch

if TYPE_CHECKING:
    from tlsmc.scenario_file import Reader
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

#: ``[montecarlo]`` key -> (override key, kind, lowest allowed, lowest exclusive?).
DISTRIBUTIONS: dict[str, tuple[str, str, float, bool]] = {
    "mass": ("plant.scale.mass", "uniform", 0.0, True),
    "length": ("plant.scale.length", "uniform", 0.0, True),
    "friction": ("plant.scale.friction", "uniform", 0.0, False),
    "payload": ("plant.payload.mass", "uniform", 0.0, False),
    "payload_radius": ("plant.payload.radius", "uniform", 0.0, False),
    "delay": ("sensor.delay", "integers", 0, False),
    "torque_delay": ("actuator.delay", "integers", 0, False),
    "noise_theta": ("sensor.noise_theta", "uniform", 0.0, False),
    "noise_theta_dot": ("sensor.noise_theta_dot", "uniform", 0.0, False),
    "ppr": ("sensor.ppr", "counts", 0.0, True),
}
_OTHER_KEYS = ("runs", "seed", "window")
MAX_RUNS = 10_000_000
MAX_DELAY = 64


def _check_range(source: str, key: str, value: Any) -> list[float] | list[int]:
    _, kind, lowest, exclusive = DISTRIBUTIONS[key]
    where = f"{source}: `montecarlo.{key}`"
    if not isinstance(value, list) or not value:
        raise ScenarioError(f"{where} = {value!r}: must be a list ({'choices' if kind == 'counts' else '[lo, hi]'})")
    if any(isinstance(v, bool) or not isinstance(v, int | float) for v in value):
        raise ScenarioError(f"{where} = {value!r}: must hold numbers only")
    if kind == "integers" and any(not isinstance(v, int) for v in value):
        raise ScenarioError(f"{where} = {value!r}: must be integers (samples)")
    if kind == "counts" and any(not isinstance(v, int) for v in value):
        raise ScenarioError(f"{where} = {value!r}: must be integers (pulses per revolution)")
    if kind != "counts" and len(value) != 2:
        raise ScenarioError(f"{where} = {value!r}: must be [lo, hi]")
    vals = [float(v) for v in value]
    if not all(math.isfinite(v) for v in vals):
        raise ScenarioError(f"{where} = {value!r}: must be finite")
    if kind != "counts" and vals[0] > vals[1]:
        raise ScenarioError(f"{where} = {value!r}: lo must be <= hi")
    low = min(vals)
    if low < lowest or (exclusive and low <= lowest):
        rule = f"> {lowest:g}" if exclusive else f">= {lowest:g}"
        what = "an impossible plant" if key in ("mass", "length") else "a value its rule refuses"
        raise ScenarioError(f"{where} = {value!r}: every value must be {rule} (lower values make {what})")
    if kind == "integers" and max(vals) > MAX_DELAY:
        raise ScenarioError(f"{where} = {value!r}: at most {MAX_DELAY} samples")
    return [int(v) for v in value] if kind == "counts" else vals


_PLANT_KEYS = ("mass", "length", "friction", "payload", "payload_radius")


def check_distributions(raw: Any, spec: Mapping[str, Any], source: str) -> None:
    """Builds the scenario at the ends of every distribution, and at every corner of the plant's
    (a plant's rules bound products: a mass times a payload), so a range the scenario's rules
    refuse (a mass beyond the plant's envelope, an encoder resolution the sensor refuses) is an
    error naming the key and the rule before any run. Raises :class:`ScenarioError`."""
    checks: list[tuple[list[str], dict[str, Any]]] = []
    for key in DISTRIBUTIONS:  # each key alone first, so an error names just that key
        if key in spec:
            values = spec[key] if DISTRIBUTIONS[key][1] == "counts" else sorted({spec[key][0], spec[key][1]})
            checks += [([key], {key: v}) for v in values]
    plant = [k for k in _PLANT_KEYS if k in spec]
    corners: list[dict[str, Any]] = [{}]
    for key in plant:
        corners = [{**c, key: e} for c in corners for e in sorted({min(spec[key]), max(spec[key])})]
    if len(plant) > 1:
        checks += [(plant, c) for c in corners]
    for keys, at in checks:
        overrides = {DISTRIBUTIONS[k][0]: at[k] for k in at}
        try:
            raw.variant(overrides)
        except ValueError as e:
            shown = ", ".join(f"`montecarlo.{k}` = {spec[k]!r}" for k in keys)
            point = ", ".join(f"{k} = {at[k]!r}" for k in at)
            raise ScenarioError(f"{source}: {shown}: the scenario at {point} breaks a rule: {e}") from e


def read_montecarlo(r: Reader, table: Any, joints: int, raw: Any) -> dict[str, Any]:
    """Checks a ``[montecarlo]`` table (for :meth:`Scenario.from_dict`); returns it as plain data."""
    if not isinstance(table, dict):
        r.fail("montecarlo", "must be a table", table)
    r.known(table, "montecarlo", [*_OTHER_KEYS, *DISTRIBUTIONS])
    out: dict[str, Any] = {}
    if "runs" in table:
        out["runs"] = r.integer(table, "runs", "montecarlo", default=None, lo=1, hi=MAX_RUNS)
    if "seed" in table:
        out["seed"] = r.integer(table, "seed", "montecarlo", default=None, lo=0, hi=2**63 - 1)
    if "window" in table:
        w = table["window"]
        if not (isinstance(w, list) and len(w) == 2 and all(isinstance(x, int | float) for x in w) and w[0] <= w[1]):
            r.fail("montecarlo.window", "must be [lo, hi] in seconds with lo <= hi", w)
        out["window"] = [float(w[0]), float(w[1])]
    for key in DISTRIBUTIONS:
        if key in table:
            vals = _check_range(r.source, key, table[key])
            out[key] = [int(v) for v in vals] if DISTRIBUTIONS[key][1] == "integers" else vals
    if "payload" in out and joints == 1 and "payload_radius" not in out:
        r.fail("montecarlo.payload", "a single joint's payload needs `payload_radius` (m) too")
    check_distributions(raw, out, r.source)
    return out


def draw_variants(spec: Mapping[str, Any], runs: int, seed: int) -> list[dict[str, Any]]:
    """The overrides of ``runs`` variants, drawn in a fixed order from PCG64(``seed``)."""
    rng = np.random.Generator(np.random.PCG64(seed))
    keys = [k for k in DISTRIBUTIONS if k in spec]
    noisy = any(k in spec for k in ("noise_theta", "noise_theta_dot"))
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
        if key not in DISTRIBUTIONS and key not in _OTHER_KEYS:
            raise ParameterError(
                f"parameter `spec`: `{key}` is unknown; must be one of {', '.join([*_OTHER_KEYS, *DISTRIBUTIONS])}"
            )
    for key in DISTRIBUTIONS:
        if key in spec:
            _check_range("montecarlo", key, list(spec[key]))
    if given:
        check_distributions(scenario.raw, spec, "montecarlo")
    if not any(key in spec for key in DISTRIBUTIONS):
        raise ParameterError(
            f"scenario {scenario.name!r} has no [montecarlo] distributions: nothing would vary "
            f"(give one of {', '.join(DISTRIBUTIONS)})"
        )
    names = Scenario(scenario.raw, controllers=controllers).controllers if controllers else scenario.controllers
    window = tuple(spec.get("window", (5.0, 8.0) if scenario.duration >= 8.0 else (0.0, scenario.duration)))
    if engine == "ray":
        from tlsmc.engine_ray import connect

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
    p.add_argument("--engine", choices=("local", "ray"), default="local", help="where the runs execute")
    p.add_argument("--address", metavar="ADDR", help="Ray cluster address (default: a local one)")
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
    from tlsmc.batch import check_workers
    from tlsmc.outputs import check_output_dir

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
