"""Batch runs: many (scenario, controller, overrides) runs on every core, as one table of metrics.

:func:`run_batch` checks its arguments and hands the runs to an engine: the local one
(:mod:`tlsmc.study.local`, rayon on this machine's cores) or Ray (:mod:`tlsmc.study.engine_ray`).
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from tlsmc import _tlsmc
from tlsmc._tlsmc import ParameterError
from tlsmc.progress import ProgressArg
from tlsmc.result import Result
from tlsmc.study.engine_ray import run_batch_ray
from tlsmc.study.local import (
    CHUNK,
    METRIC_NAMES,
    SCENARIO_OPTIONS,
    Run,
    available_memory,
    check_memory,
    check_runs,
    run_local,
)
from tlsmc.windows import TABLE3_WINDOW

__all__ = [
    "ENGINES",
    "MAX_WORKERS",
    "METRIC_NAMES",
    "SCENARIO_OPTIONS",
    "BatchResult",
    "Run",
    "add_engine_options",
    "available_memory",
    "check_engine",
    "check_runs",
    "run_batch",
]

#: The most threads ``workers`` may ask for (the runs are CPU-bound: more only share the cores).
MAX_WORKERS: int = _tlsmc.MAX_WORKERS

#: Where :func:`run_batch` runs: this machine's cores (:mod:`tlsmc.study.local`) or a Ray cluster.
ENGINES: tuple[str, ...] = ("local", "ray")

FloatArray = NDArray[np.float64]


def check_engine(engine: str) -> None:
    """Refuses an ``engine`` that is not one of :data:`ENGINES`."""
    if engine not in ENGINES:
        names = " or ".join(f'"{e}"' for e in ENGINES)
        raise ParameterError(f"parameter `engine` = {engine!r}: must be {names}")


def add_engine_options(p: Any) -> None:
    """``--engine`` and ``--address`` of the study commands (``tlsmc montecarlo``, ``tlsmc tune``):
    :func:`run_batch`'s ``engine`` and ``address``."""
    p.add_argument("--engine", choices=ENGINES, default=ENGINES[0], help="where the runs execute")
    p.add_argument("--address", metavar="ADDR", help="Ray cluster address (default: a local one)")


@dataclass
class BatchResult:
    """The table of a batch: one row per run, in the order the runs were given.

    Per-joint metrics are arrays of shape ``(runs, joints)`` (NaN past a run's own joint count,
    and for a failed run); ``error`` is ``None`` for a run that finished, else the message of
    its error, whose class name is in ``error_type``.
    """

    columns: dict[str, Any]
    window: tuple[float, float]
    records: list[Result | None] | None = field(default=None)

    def __len__(self) -> int:
        return len(self.columns["controller"])

    def __getitem__(self, name: str) -> Any:
        return self.columns[name]

    @property
    def ok(self) -> NDArray[np.bool_]:
        """Which runs finished without an error."""
        return np.array([e is None for e in self.columns["error"]], dtype=bool)

    @property
    def failures(self) -> int:
        return int(len(self) - self.ok.sum())

    def flat_columns(self) -> dict[str, Any]:
        """Every column one-dimensional: per-joint metrics as ``<metric>_<joint>`` (1-based)."""
        out: dict[str, Any] = {k: self.columns[k] for k in ("scenario", "controller", "joints", "samples")}
        extra = {k: v for k, v in self.columns.items() if k not in out and k not in METRIC_NAMES}
        for name in METRIC_NAMES:
            a = self.columns[name]
            for j in range(a.shape[1]):
                out[f"{name}_{j + 1}"] = a[:, j]
        for k, v in extra.items():
            if k not in ("error_type", "error"):
                out[k] = v
        out["error_type"] = self.columns["error_type"]
        out["error"] = self.columns["error"]
        return out

    def save_csv(self, path: str | os.PathLike[str]) -> None:
        """One row per run, one column per metric and joint; empty cells for no error."""
        cols = self.flat_columns()
        names = list(cols)
        with Path(path).open("w", newline="", encoding="utf-8") as f:
            w = csv.writer(f)
            w.writerow(names)
            for i in range(len(self)):
                w.writerow(_cell(cols[n][i]) for n in names)

    def save_parquet(self, path: str | os.PathLike[str]) -> None:
        """As :meth:`save_csv`, as Parquet (needs ``pyarrow``)."""
        import pyarrow as pa  # type: ignore[import-not-found, unused-ignore]
        import pyarrow.parquet as pq  # type: ignore[import-not-found, unused-ignore]

        cols = self.flat_columns()
        pq.write_table(pa.table({k: list(v) if isinstance(v, list) else np.asarray(v) for k, v in cols.items()}), path)


def _cell(v: Any) -> Any:
    if v is None:
        return ""
    if isinstance(v, float | np.floating):
        return repr(float(v))
    return v


def run_batch(
    runs: Iterable[Run],
    *,
    workers: int | None = None,
    progress: ProgressArg = None,
    keep: str = "metrics",
    window: tuple[float, float] = TABLE3_WINDOW,
    engine: str = "local",
    address: str | None = None,
) -> BatchResult:
    """Runs many (scenario, controller, overrides) triples on every core and returns one row of
    metrics per run.

    Parameters
    ----------
    runs : iterable of tuples
        ``(scenario, controller)`` or ``(scenario, controller, overrides)``. ``scenario`` is a
        :class:`tlsmc.Scenario`; ``controller`` a name (any case); ``overrides`` a dict of
        scenario options by dotted file key (``"plant.scale.mass"``, ``"sensor.delay"``, … see
        :data:`SCENARIO_OPTIONS`) and parameters of the run's controller (``"k0_bar"``).
        A generator keeps memory flat: only one chunk of runs is held at a time.
    workers : int, optional
        Threads (default: every core). The numbers do not depend on it.
    progress : bool or callable, optional
        ``True``: one progress bar for the batch; ``False``: none; a callable is called as
        ``progress(done, total)``; ``None``: a bar for batches of at least 100 runs.
    keep : {"metrics", "records"}
        ``"metrics"``: no sample records are made (constant memory per run); ``"records"``:
        every run's :class:`tlsmc.Result` as well, in ``BatchResult.records``.
    window : (float, float)
        The metrics window in s (default: Table 3's, :data:`tlsmc.windows.TABLE3_WINDOW`).
    engine : {"local", "ray"}
        ``"ray"`` spreads chunks of runs over a Ray cluster (see :mod:`tlsmc.study.engine_ray`).
    address : str, optional
        Ray only: the cluster to join (default: start a local one).

    Returns
    -------
    BatchResult
        One row per run, in order; a failed run (diverged, refused parameters) is a row with
        its error, never the end of the batch.

    Raises
    ------
    ParameterError
        For an unknown controller or override name (before any run starts when ``runs`` is a
        sequence), or bad ``keep``, ``window`` or ``workers``.
    KeyboardInterrupt
        On Ctrl-C, within about a tenth of a second.
    """
    if keep not in CHUNK:
        raise ParameterError(f'parameter `keep` = {keep!r}: must be "metrics" or "records"')
    lo, hi = float(window[0]), float(window[1])
    if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
        raise ParameterError(f"parameter `window` = {window!r}: must be finite with start <= end")
    check_workers(workers)
    check_engine(engine)
    if address is not None and engine != "ray":
        raise ParameterError("parameter `address` applies only to engine='ray'")
    if isinstance(runs, Sequence):
        check_runs(runs)
    if engine == "ray":
        if not isinstance(runs, Sequence):
            runs = list(runs)
            check_runs(runs)
        if keep == "records":  # every record comes back to this process
            check_memory(runs)
        columns = run_batch_ray(runs, keep=keep, window=(lo, hi), address=address, progress=progress)
        return _result(columns, (lo, hi))

    if keep == "records" and isinstance(runs, Sequence):
        check_memory(runs)
    try:
        columns = run_local(runs, workers=workers, keep=keep, window=(lo, hi), progress=progress)
    except BaseException as e:
        partial = getattr(e, "partial_columns", None)
        if partial is not None:
            # Nothing computed is lost: the rows of the chunks that finished ride on the error.
            e.partial = _result(partial, (lo, hi))  # type: ignore[attr-defined]
            e.add_note(f"the {e.partial_runs} runs that finished are in this exception's `partial` (a BatchResult)")  # type: ignore[attr-defined]
        raise
    return _result(columns, (lo, hi))


def check_workers(workers: object) -> None:
    """Refuses a ``workers`` that is not an integer in 1 to :data:`MAX_WORKERS` (``None``: every core)."""
    if workers is not None and (
        isinstance(workers, bool) or not isinstance(workers, int) or not 1 <= workers <= MAX_WORKERS
    ):
        raise ParameterError(
            f"parameter `workers` = {workers!r}: must be an integer from 1 to {MAX_WORKERS} (None: every core)"
        )


def _result(columns: dict[str, Any], window: tuple[float, float]) -> BatchResult:
    records = columns.pop("records", None)
    results = None
    if records is not None:
        results = [None if r is None else Result(r, s) for r, s in zip(records, columns["scenario"], strict=True)]
    return BatchResult(columns=columns, window=window, records=results)
