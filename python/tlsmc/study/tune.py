"""Equal-effort tuning: every controller tuned by Optuna with the same sampler, seed and trial
budget on a training scenario, then judged on held-out scenarios it was not tuned on.

Needs the ``tune`` extra (``pip install tlsmc[tune]``); Optuna is imported only when tuning.
Trials are evaluated in batches through :func:`tlsmc.run_batch` (ask-and-tell), so every core
works. The search spaces are :data:`SEARCH_SPACES` (declared in the Rust core beside each
controller's parameters); the objectives :data:`OBJECTIVES`, optionally taken over Monte Carlo
variants of the training scenario (:data:`VARIANT_STATS`).
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from tlsmc import _tlsmc
from tlsmc._tlsmc import ParameterError, search_space
from tlsmc._toml import dumps
from tlsmc.scenarios import CONTROLLERS
from tlsmc.study.batch import BatchResult, Run, add_engine_options, check_engine, run_batch
from tlsmc.windows import default_window

if TYPE_CHECKING:
    from tlsmc.scenarios import Scenario

__all__ = [
    "FAILED",
    "OBJECTIVES",
    "SEARCH_SPACES",
    "VARIANT_STATS",
    "TuneReport",
    "check_search_space",
    "held_out",
    "objective_values",
    "tune",
]

#: Each controller's search space: parameter -> (low, high) factor on the scenario's value of
#: that parameter, sampled log-uniformly (a per-joint parameter keeps its ratio between joints).
#: Declared once, in the Rust core beside each controller's parameters (``*_SEARCH_SPACE`` in
#: ``tlsmc_core::controller``, with why each range is what it is); read here through
#: :func:`tlsmc._tlsmc.search_space`.
SEARCH_SPACES: dict[str, dict[str, tuple[float, float]]] = {c: search_space(c) for c in CONTROLLERS}

FAILED = 1e3
"""Objective of a failed run (diverged, refused): far above any run that finished (degrees)."""
CHATTER_WEIGHT = 1e-3
"""λ of the default objective, degree-seconds: the torque's total variation per second,
relative to the actuator limit, costs λ degrees per 1/s. A torque flipping between the limits
every millisecond costs 2 degrees; sim1's default Proposed (≈ 0.5/s) costs 0.0005 degrees."""


def _mean_rms(t: BatchResult, tau_max: np.ndarray) -> np.ndarray:
    return np.nanmean(t["rms_deg"], axis=1)  # type: ignore[no-any-return]


def _rms_chatter(t: BatchResult, tau_max: np.ndarray) -> np.ndarray:
    j = tau_max.size
    chatter = np.nanmean(t["chattering"][:, :j] / tau_max, axis=1)
    return np.nanmean(t["rms_deg"], axis=1) + CHATTER_WEIGHT * chatter  # type: ignore[no-any-return]


def _mean_ma(t: BatchResult, tau_max: np.ndarray) -> np.ndarray:
    return np.nanmean(t["ma_deg"], axis=1)  # type: ignore[no-any-return]


def _mean_iae(t: BatchResult, tau_max: np.ndarray) -> np.ndarray:
    return np.nanmean(t["iae_deg_s"], axis=1)  # type: ignore[no-any-return]


#: Objectives by name (lower is better), over the metrics window, mean over joints:
#: ``rms+chattering`` (default) = mean RMS error (deg) + ``CHATTER_WEIGHT`` × mean(chattering /
#: tau_max); ``rms`` = mean RMS error; ``ma`` = mean max |e|; ``iae`` = mean integral of |e|.
#: A failed run scores :data:`FAILED`.
OBJECTIVES: dict[str, Callable[[BatchResult, np.ndarray], np.ndarray]] = {
    "rms+chattering": _rms_chatter,
    "rms": _mean_rms,
    "ma": _mean_ma,
    "iae": _mean_iae,
}


def objective_values(table: BatchResult, objective: str, tau_max: np.ndarray) -> np.ndarray:
    """The objective of every row of a batch table; failed or non-finite rows score FAILED."""
    with warnings.catch_warnings():
        # A failed row is all NaN ("mean of empty slice"); it is scored FAILED just below.
        warnings.simplefilter("ignore", RuntimeWarning)
        v = OBJECTIVES[objective](table, np.asarray(tau_max, dtype=float))
    out: np.ndarray = np.where(table.ok & np.isfinite(v), v, FAILED)
    return out


#: How a trial's objective is taken over Monte Carlo variants (``variants`` > 0): the median,
#: 95th percentile (linear interpolation), mean or worst of the per-variant objectives, a failed
#: variant counting as :data:`FAILED`.
VARIANT_STATS: dict[str, Callable[[np.ndarray], float]] = {
    "median": lambda v: float(np.median(v)),
    "p95": lambda v: float(np.percentile(v, 95)),
    "mean": lambda v: float(np.mean(v)),
    "worst": lambda v: float(np.max(v)),
}
MAX_VARIANTS = 10_000


def _over_variants(values: np.ndarray, n: int, stat: str) -> np.ndarray:
    """Per-run objectives, ``n`` consecutive variants per trial, reduced to one per trial."""
    return np.array([VARIANT_STATS[stat](row) for row in values.reshape(-1, n)])


def _defaults(scenario: Scenario, controller: str) -> dict[str, Any]:
    return dict(scenario.raw.controller(controller).params)


def check_search_space(
    scenario: Scenario, controller: str, space: Mapping[str, tuple[float, float]]
) -> dict[str, tuple[float, float]]:
    """Checks a search space against the controller's parameters and validation rules: every
    name must be a parameter, every range finite with 0 < low <= high, and the controller must
    build at each end of each range. Raises :class:`ParameterError` naming the key and rule."""
    from tlsmc.scenarios import CONTROLLERS

    if controller not in SEARCH_SPACES and controller not in CONTROLLERS:
        raise ParameterError(f"controller {controller!r}: must be one of {', '.join(CONTROLLERS)}")
    defaults = _defaults(scenario, controller)
    if not space:
        raise ParameterError(f"search space of {controller}: empty; every trial would run the same gains")
    out = {}
    for name, rng in space.items():
        if name not in defaults:
            raise ParameterError(
                f"search space of {controller}: `{name}` is not one of its parameters ({', '.join(defaults)})"
            )
        if not (
            isinstance(rng, tuple | list)
            and len(rng) == 2
            and all(isinstance(x, int | float) and not isinstance(x, bool) for x in rng)
        ):
            raise ParameterError(f"search space of {controller}: `{name}` = {rng!r}: must be (low, high) factors")
        lo, hi = float(rng[0]), float(rng[1])
        if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo <= hi):
            raise ParameterError(f"search space of {controller}: `{name}` = {rng}: must be finite with 0 < low <= high")
        base = defaults[name]
        if base is None or isinstance(base, int):
            raise ParameterError(f"search space of {controller}: `{name}` is not a tunable number")
        for factor in (lo, hi):
            try:
                key = f"controller.{controller.lower()}.{name}"
                value = _overrides({name: base}, {name: factor})[name]
                scenario.raw.variant({key: value}).controller(controller)
            except ValueError as e:
                raise ParameterError(
                    f"search space of {controller}: `{name}` × {factor:g} breaks a validation rule: {e}"
                ) from e
        out[name] = (lo, hi)
    return out


ARM_HELD_OUT_PAYLOAD = 1.0
"""The unknown load [kg] at the tip of an arm from a model file in the `perturbed` held-out
scenario, in place of the masses × 1.2 an arm's model cannot take (it is built from its file)."""


def _heavier(scenario: Scenario) -> dict[str, float]:
    """The heavier plant of the `perturbed` held-out scenario: every mass × 1.2, or on an arm
    from a model file (whose bodies cannot be scaled) a point load at its tip."""
    if isinstance(scenario.raw.plant, _tlsmc.Arm):
        return {"plant.payload.mass": ARM_HELD_OUT_PAYLOAD}
    return {"plant.scale.mass": 1.2}


def held_out(scenario: Scenario) -> list[tuple[str, Scenario]]:
    """Scenarios a tuned controller is judged on besides its training one: a faster trajectory,
    a disturbance pulse, and a perturbed plant (heavier, :func:`_heavier`; friction × 1.5) with a
    one-sample measurement delay."""
    from tlsmc.scenarios import Scenario

    base = scenario.to_dict()
    fast = copy.deepcopy(base)
    fast["name"] = f"{scenario.name}-fast"
    fast["reference"]["omega"] = [1.5 * w for w in fast["reference"]["omega"]]
    fast["reference"]["amplitude"] = [0.8 * a for a in fast["reference"]["amplitude"]]
    pulse = copy.deepcopy(base)
    pulse["name"] = f"{scenario.name}-pulse"
    joint = scenario.joints - 1
    amp = 0.5 * float(np.asarray(scenario.raw.tau_max)[joint])
    start = min(6.0, 0.6 * scenario.duration)
    pulse["disturbance"] = {"pulses": [{"joint": joint, "start": start, "width": 0.2, "amplitude": amp}]}
    perturbed = scenario.raw.variant({**_heavier(scenario), "plant.scale.friction": 1.5, "sensor.delay": 1})
    return [
        ("fast", Scenario.from_dict(fast, source=fast["name"])),
        ("pulse", Scenario.from_dict(pulse, source=pulse["name"])),
        ("perturbed", Scenario(perturbed)),
    ]


@dataclass
class TuneResult:
    """One controller's tuning: the best parameters, the objective per trial, and the scores."""

    controller: str
    params: dict[str, Any]
    factors: dict[str, float]
    history: list[float]
    default_score: float
    tuned_score: float
    held_out: dict[str, dict[str, float]] = field(default_factory=dict)


@dataclass
class TuneReport:
    scenario: str
    trials: int
    seed: int
    objective: str
    results: dict[str, TuneResult]
    variants: int = 0
    variant_stat: str = "median"

    def objective_text(self) -> str:
        """The objective as the report states it (with its Monte Carlo reduction, if any)."""
        if not self.variants:
            return f"`{self.objective}`"
        return f"{self.variant_stat} of `{self.objective}` over {self.variants} Monte Carlo variants"

    def to_dict(self) -> dict[str, Any]:
        return {
            "scenario": self.scenario,
            "trials": self.trials,
            "seed": self.seed,
            "objective": self.objective,
            "variants": self.variants,
            "variant_stat": self.variant_stat if self.variants else None,
            "sampler": "optuna TPESampler(seed, constant_liar=True), batches evaluated by run_batch",
            "controllers": {
                c: {
                    "default": r.default_score,
                    "tuned": r.tuned_score,
                    "factors": r.factors,
                    "params": {k: _plain(v) for k, v in r.params.items()},
                    "held_out": r.held_out,
                    "history": r.history,
                }
                for c, r in self.results.items()
            },
        }

    def markdown(self) -> str:
        lines = [
            f"# Equal-effort tuning on {self.scenario}",
            "",
            f"{self.trials} trials per controller, seed {self.seed}, objective {self.objective_text()} "
            "(lower is better; held-out scenarios: one nominal run each).",
            "",
        ]
        held = sorted({h for r in self.results.values() for h in r.held_out})
        head = ["controller", "train default", "train tuned", *[f"{h} default / tuned" for h in held]]
        lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for c, r in self.results.items():
            cells = [c, f"{r.default_score:.4g}", f"{r.tuned_score:.4g}"]
            cells += [f"{r.held_out[h]['default']:.4g} / {r.held_out[h]['tuned']:.4g}" for h in held]
            lines.append("| " + " | ".join(cells) + " |")
        return "\n".join(lines) + "\n"


def _plain(v: Any) -> Any:
    if isinstance(v, np.ndarray):
        return [float(x) for x in v]
    return v


def _score(runs: list[Run], objective: str, tau_max: np.ndarray, **kw: Any) -> np.ndarray:
    return objective_values(run_batch(runs, progress=False, **kw), objective, tau_max)


def _overrides(defaults: Mapping[str, Any], factors: Mapping[str, float]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, f in factors.items():
        base = np.asarray(defaults[k], dtype=float)
        out[k] = float(base) * f if base.ndim == 0 else base * f
    return out


def tune(
    scenario: Scenario,
    *,
    controllers: Sequence[str] | None = None,
    trials: int = 300,
    seed: int = 0,
    objective: str = "rms+chattering",
    batch: int = 16,
    spaces: Mapping[str, Mapping[str, tuple[float, float]]] | None = None,
    held: Sequence[tuple[str, Scenario]] | None = None,
    variants: int = 0,
    variant_stat: str = "median",
    engine: str = "local",
    address: str | None = None,
    workers: int | None = None,
) -> TuneReport:
    """Tunes each controller with the same Optuna sampler, seed and trial budget.

    Parameters
    ----------
    scenario : Scenario
        The training scenario (its metrics window: :func:`tlsmc.windows.default_window`).
    controllers : sequence of str, optional
        Default: all four.
    trials : int
        Trials per controller (the same for each). The first is the scenario's own gains when
        every range holds factor 1 (true of :data:`SEARCH_SPACES`).
    seed : int
        Seed of every controller's sampler (and of the Monte Carlo variants).
    objective : str
        A key of :data:`OBJECTIVES`.
    batch : int
        Trials asked at a time and evaluated in one :func:`run_batch`.
    spaces : mapping, optional
        Search spaces replacing :data:`SEARCH_SPACES` (checked by :func:`check_search_space`).
    held : sequence of (label, Scenario), optional
        Held-out scenarios (default: :func:`held_out`).
    variants : int
        0 (default): a trial is one run of the training scenario. N > 0: a trial is N runs, on N
        variants drawn with ``seed`` from the scenario's ``[montecarlo]`` table (the same
        variants for every trial and controller), scored by ``variant_stat`` of their
        objectives. The default and tuned training scores are taken the same way; held-out
        scenarios are one nominal run each.
    variant_stat : str
        A key of :data:`VARIANT_STATS`: ``median`` (default), ``p95``, ``mean`` or ``worst``.
    engine, address, workers
        As for :func:`tlsmc.run_batch`.

    Raises
    ------
    ParameterError
        Before any run: an unknown controller, objective, statistic or search-space parameter,
        a range its validation rule refuses, bad ``trials``/``batch``/``variants``, variants
        without a ``[montecarlo]`` table, or a Ray address that does not answer.
    """
    from tlsmc.scenarios import Scenario
    from tlsmc.study.montecarlo import DISTRIBUTIONS, draw_variants

    if objective not in OBJECTIVES:
        raise ParameterError(f"parameter `objective` = {objective!r}: must be one of {', '.join(OBJECTIVES)}")
    if isinstance(trials, bool) or not isinstance(trials, int) or trials < 1:
        raise ParameterError(f"parameter `trials` = {trials!r}: must be an integer >= 1")
    if not 1 <= batch <= 4096:
        raise ParameterError(f"parameter `batch` = {batch}: must be in 1..=4096")
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**32:
        raise ParameterError(f"parameter `seed` = {seed!r}: must be an integer in 0..=2**32-1 (Optuna's sampler seed)")
    if isinstance(variants, bool) or not isinstance(variants, int) or not 0 <= variants <= MAX_VARIANTS:
        raise ParameterError(f"parameter `variants` = {variants!r}: must be an integer in 0..={MAX_VARIANTS}")
    if variant_stat not in VARIANT_STATS:
        raise ParameterError(f"parameter `variant_stat` = {variant_stat!r}: must be one of {', '.join(VARIANT_STATS)}")
    check_engine(engine)
    names = Scenario(scenario.raw, controllers=controllers).controllers if controllers else CONTROLLERS
    all_spaces = dict(SEARCH_SPACES)
    if spaces is not None:
        for c in spaces:
            if c not in SEARCH_SPACES:
                raise ParameterError(
                    f"parameter `spaces`: unknown controller {c!r}: must be one of {', '.join(SEARCH_SPACES)}"
                )
        all_spaces.update({c: dict(v) for c, v in spaces.items()})
    checked = {c: check_search_space(scenario, c, all_spaces[c]) for c in names}
    draws: list[dict[str, Any]] = [{}]
    if variants:
        spec = scenario.montecarlo or {}
        if not any(k in spec for k in DISTRIBUTIONS):
            raise ParameterError(
                f"parameter `variants` = {variants}: scenario {scenario.name!r} has no [montecarlo] distributions "
                f"to draw variants from (give one of {', '.join(DISTRIBUTIONS)})"
            )
        draws = draw_variants(spec, variants, seed)
    held = list(held) if held is not None else held_out(scenario)
    window = default_window(scenario.duration)
    kw: dict[str, Any] = {"window": window, "engine": engine, "address": address}
    if engine == "local":
        kw["workers"] = workers
    else:
        from tlsmc.study.engine_ray import connect

        connect(address)  # a Ray address that does not answer fails here, before any run
    tau_max = np.asarray(scenario.raw.tau_max, dtype=float)

    def score(params: list[dict[str, Any] | None]) -> np.ndarray:
        # Each trial's runs are its variants, consecutive; with no variants, one nominal run.
        runs: list[Run] = [(scenario, c, {**(p or {}), **d}) for p in params for d in draws]
        values = _score(runs, objective, tau_max, **kw)
        return _over_variants(values, len(draws), variant_stat) if variants else values

    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    results: dict[str, TuneResult] = {}
    for c in names:
        space = checked[c]
        defaults = _defaults(scenario, c)
        sampler = optuna.samplers.TPESampler(seed=seed, constant_liar=True)
        study = optuna.create_study(direction="minimize", sampler=sampler)
        # Trial 0 is the scenario's own gains (every factor 1) wherever the space holds them, so
        # a tuned result is never worse than the defaults on the training objective.
        if all(lo <= 1.0 <= hi for lo, hi in space.values()):
            study.enqueue_trial(dict.fromkeys(space, 1.0))
        history: list[float] = []
        while len(history) < trials:
            asked = [study.ask() for _ in range(min(batch, trials - len(history)))]
            factors = [{p: t.suggest_float(p, lo, hi, log=True) for p, (lo, hi) in space.items()} for t in asked]
            for t, v in zip(asked, score([_overrides(defaults, f) for f in factors]), strict=True):
                study.tell(t, float(v))
                history.append(float(v))
        best = dict(study.best_params)
        tuned = _overrides(defaults, best)
        scores = score([None, tuned])
        held_scores: dict[str, dict[str, float]] = {}
        for label, h in held:
            h_tau = np.asarray(h.raw.tau_max, dtype=float)
            hw = default_window(h.duration)
            hv = _score([(h, c, None), (h, c, tuned)], objective, h_tau, **{**kw, "window": hw})
            held_scores[label] = {"default": float(hv[0]), "tuned": float(hv[1])}
        params = {**defaults, **{k: v for k, v in tuned.items()}}
        results[c] = TuneResult(c, params, best, history, float(scores[0]), float(scores[1]), held_scores)
    return TuneReport(scenario.name, trials, seed, objective, results, variants, variant_stat)


def tuned_scenario(scenario: Scenario, result: TuneResult) -> Scenario:
    """The training scenario with one controller's tuned parameters."""
    key = f"controller.{result.controller.lower()}."
    return type(scenario)(
        scenario.raw.variant({key + k: v for k, v in result.params.items() if k in result.factors}),
        controllers=[result.controller],
        # An arm from a model file keeps its [plant] table, so the tuned file names the model.
        plant=scenario.plant,
        plant_table=scenario._plant_table,
        model_rules=scenario.model_rules,
    )


def write(report: TuneReport, scenario: Scenario, out: Path, *, figure: bool = True) -> list[Path]:
    """DIR/<scenario>_<controller>_tuned.toml per controller, tune_report.json and .md, and
    tune_convergence.png (best objective against trial, one line per controller)."""
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for c, r in report.results.items():
        path = out / f"{scenario.name}_{c}_tuned.toml"
        doc = tuned_scenario(scenario, r).to_dict()
        path.write_text(dumps(doc, header=f"{scenario.name} with {c} tuned by `tlsmc tune` ({report.trials} trials)"))
        written.append(path)
    js = out / "tune_report.json"
    js.write_text(json.dumps(report.to_dict(), indent=2) + "\n", encoding="utf-8")
    md = out / "tune_report.md"
    md.write_text(report.markdown(), encoding="utf-8")
    written += [js, md]
    if figure:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(7, 4))
        for c, r in report.results.items():
            ax.plot(np.arange(1, len(r.history) + 1), np.minimum.accumulate(r.history), label=c)
        ax.set_yscale("log")
        ax.set_xlabel("trial")
        ax.set_ylabel(f"best objective ({report.objective})")
        ax.set_title(f"{report.scenario}: equal-effort tuning, seed {report.seed}")
        ax.grid(alpha=0.3, which="both")
        ax.legend()
        fig.tight_layout()
        png = out / "tune_convergence.png"
        fig.savefig(png, dpi=100)
        plt.close(fig)
        written.append(png)
    return written


def add_tune(sub: Any) -> None:
    """Registers `tlsmc tune` (see :mod:`tlsmc.cli`)."""
    p = sub.add_parser(
        "tune",
        help="tune every controller with the same Optuna budget; judge on held-out scenarios",
        description="Tunes each controller's parameters "
        "(search spaces: tlsmc.study.tune.SEARCH_SPACES, docs/tuning.md) "
        "with the same Optuna sampler, seed and number of trials on SCENARIO (each trial one nominal run, or "
        "a statistic over --variants Monte Carlo variants of SCENARIO's [montecarlo] table), then scores "
        "default and tuned gains on held-out scenarios. Needs tlsmc[tune].",
    )
    p.add_argument("scenario", metavar="SCENARIO", help="training scenario: a .toml file or a built-in name")
    p.add_argument("--controllers", default="all", help="comma-separated names, or all (default)")
    p.add_argument("--trials", type=int, default=300, help="trials per controller (default 300)")
    p.add_argument("--seed", type=int, default=0, help="seed of every sampler and of the variants (default 0)")
    p.add_argument("--objective", default="rms+chattering", choices=list(OBJECTIVES), help="what is minimised")
    p.add_argument(
        "--variants",
        type=int,
        default=0,
        metavar="N",
        help="score each trial over N Monte Carlo variants drawn (with --seed) from SCENARIO's [montecarlo] "
        "table instead of one nominal run (default 0: nominal)",
    )
    p.add_argument(
        "--variant-stat",
        default="median",
        choices=list(VARIANT_STATS),
        help="with --variants: the statistic of the per-variant objectives that is minimised (default median)",
    )
    p.add_argument("--batch", type=int, default=16, help="trials evaluated per batch (default 16)")
    p.add_argument("--out", default="tlsmc-tune", metavar="DIR", help="output folder")
    add_engine_options(p)
    p.add_argument("--no-figure", action="store_true", help="skip the convergence figure")
    p.set_defaults(handler=_tune_cli)


def _tune_cli(args: argparse.Namespace) -> int:
    from tlsmc.outputs import check_output_dir
    from tlsmc.study.montecarlo import load_scenario

    # Before any work: a bad --out must not lose the tuning at its end.
    check_output_dir(args.out)
    sc = load_scenario(args.scenario)
    controllers = (
        None if args.controllers.strip().lower() == "all" else [c.strip() for c in args.controllers.split(",")]
    )
    report = tune(
        sc,
        controllers=controllers,
        trials=args.trials,
        seed=args.seed,
        objective=args.objective,
        batch=args.batch,
        variants=args.variants,
        variant_stat=args.variant_stat,
        engine=args.engine,
        address=args.address,
    )
    written = write(report, sc, Path(args.out), figure=not args.no_figure)
    print(report.markdown())
    print(f"wrote {len(written)} files to {args.out}/")
    return 0
