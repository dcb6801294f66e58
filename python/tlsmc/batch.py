"""Batch runs: many (scenario, controller, overrides) runs on every core, as one table of metrics.

The runs execute in Rust (rayon) with the interpreter released; this module feeds them in
chunks, so a batch of a million runs given as a generator keeps only one chunk of inputs and
the table of metrics in memory.
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence, Sized
from dataclasses import dataclass, field
from itertools import islice
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from tlsmc import _tlsmc
from tlsmc._tlsmc import ParameterError
from tlsmc.progress import ProgressBar
from tlsmc.result import Result

__all__ = ["MAX_WORKERS", "METRIC_NAMES", "SCENARIO_OPTIONS", "BatchResult", "Run", "check_runs", "run_batch"]

#: Per-joint metrics of every run, in column order (formulas: docs/metrics.md).
METRIC_NAMES: tuple[str, ...] = tuple(_tlsmc.METRIC_NAMES)
#: Scenario options a run may override, by their dotted scenario-file keys.
SCENARIO_OPTIONS: tuple[str, ...] = tuple(_tlsmc.SCENARIO_OPTIONS)

#: One run: ``(scenario, controller)`` or ``(scenario, controller, overrides)``.
Run = tuple[Any, str] | tuple[Any, str, Mapping[str, Any] | None]

_CHUNK = {"metrics": 4096, "records": 64}
"""Runs handed to Rust at a time: large enough that the pool never idles long at a chunk's end
(one run's worth per core), small enough that a chunk's inputs and records stay small."""

#: The most threads ``workers`` may ask for (the runs are CPU-bound: more only share the cores).
MAX_WORKERS: int = _tlsmc.MAX_WORKERS

_CANONICAL = {c.lower(): c for c in _tlsmc.CONTROLLERS}
_PARAMS: dict[str, frozenset[str]] = {c: frozenset(cls.parameter_names) for c, cls in _tlsmc.CONTROLLER_CLASSES.items()}

FloatArray = NDArray[np.float64]
ProgressArg = bool | Callable[[int, int], object] | None


def _check_key(i: int, controller: str, key: Any) -> None:
    if not isinstance(key, str):
        raise ParameterError(f"run {i}: override key {key!r}: must be a string")
    if key in SCENARIO_OPTIONS or key in _PARAMS[controller]:
        return
    parts = key.split(".")
    if (
        len(parts) == 3
        and parts[0] == "controller"
        and parts[1].lower() in _CANONICAL
        and parts[2] in _PARAMS[_CANONICAL[parts[1].lower()]]
    ):
        return
    raise ParameterError(
        f"run {i}: override `{key}`: unknown; must be a scenario option ({', '.join(SCENARIO_OPTIONS)}) "
        f"or a parameter of {controller} ({', '.join(sorted(_PARAMS[controller]))})"
    )


def check_runs(runs: Iterable[Run], start: int = 0) -> None:
    """Checks every run's controller and override names, raising :class:`ParameterError` for
    the first unknown one (values are checked by their rules when the run starts). Runs are
    numbered from ``start`` (a generator's chunk names its runs by their place in the batch)."""
    for i, run in enumerate(runs, start):
        if not isinstance(run, tuple | list) or len(run) not in (2, 3):
            raise ParameterError(f"run {i}: must be (scenario, controller) or (scenario, controller, overrides)")
        name = run[1]
        controller = _CANONICAL.get(name.lower()) if isinstance(name, str) else None
        if controller is None:
            raise ParameterError(f"run {i}: controller {name!r}: must be one of {', '.join(_tlsmc.CONTROLLERS)}")
        overrides = run[2] if len(run) == 3 else None
        if overrides is None:
            continue
        if not isinstance(overrides, Mapping):
            raise ParameterError(f"run {i}: overrides must be a dict, not {type(overrides).__name__}")
        for key in overrides:
            _check_key(i, controller, key)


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


def _chunks(runs: Iterable[Run], size: int) -> Iterator[list[Run]]:
    it = iter(runs)
    while chunk := list(islice(it, size)):
        yield chunk


def _concat(parts: list[dict[str, Any]]) -> dict[str, Any]:
    """Joins chunk tables, padding per-joint arrays to the widest joint count with NaN."""
    if not parts:
        empty: dict[str, Any] = {"scenario": [], "controller": [], "error_type": [], "error": []}
        empty["joints"] = np.zeros(0, dtype=np.uint64)
        empty["samples"] = np.zeros(0, dtype=np.uint64)
        for m in METRIC_NAMES:
            empty[m] = np.zeros((0, 1))
        return empty
    width = max(p[METRIC_NAMES[0]].shape[1] for p in parts)
    out: dict[str, Any] = {}
    for key, first in parts[0].items():
        if key in METRIC_NAMES:
            padded = [np.pad(p[key], ((0, 0), (0, width - p[key].shape[1])), constant_values=np.nan) for p in parts]
            out[key] = np.concatenate(padded) if len(padded) > 1 else padded[0]
        elif isinstance(first, np.ndarray):
            out[key] = np.concatenate([p[key] for p in parts]) if len(parts) > 1 else first
        else:
            out[key] = [x for p in parts for x in p[key]]
    return out


def run_batch(
    runs: Iterable[Run],
    *,
    workers: int | None = None,
    progress: ProgressArg = None,
    keep: str = "metrics",
    window: tuple[float, float] = (5.0, 8.0),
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
        The metrics window in s (Table 3: 5 to 8 s).
    engine : {"local", "ray"}
        ``"ray"`` spreads chunks of runs over a Ray cluster (see :mod:`tlsmc.engine_ray`).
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
    if keep not in _CHUNK:
        raise ParameterError(f'parameter `keep` = {keep!r}: must be "metrics" or "records"')
    lo, hi = float(window[0]), float(window[1])
    if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
        raise ParameterError(f"parameter `window` = {window!r}: must be finite with start <= end")
    check_workers(workers)
    if engine not in ("local", "ray"):
        raise ParameterError(f'parameter `engine` = {engine!r}: must be "local" or "ray"')
    if address is not None and engine != "ray":
        raise ParameterError("parameter `address` applies only to engine='ray'")
    if isinstance(runs, Sequence):
        check_runs(runs)
    total = len(runs) if isinstance(runs, Sized) else 0
    if engine == "ray":
        from tlsmc.engine_ray import run_batch_ray

        if not isinstance(runs, Sequence):
            runs = list(runs)
            check_runs(runs)
        if keep == "records":  # every record comes back to this process
            _check_memory(runs)
        columns = run_batch_ray(runs, keep=keep, window=(lo, hi), address=address, progress=progress)
        return _result(columns, (lo, hi))

    if keep == "records" and isinstance(runs, Sequence):
        _check_memory(runs)
    show = progress if isinstance(progress, bool) else progress is None and total >= 100
    bar = ProgressBar(total, f"batch of {total} runs") if show and not callable(progress) else None
    parts: list[dict[str, Any]] = []
    done = 0
    try:
        for chunk in _chunks(runs, _CHUNK[keep]):
            offset = done
            if not isinstance(runs, Sequence):
                check_runs(chunk, start=offset)
                if keep == "records":
                    _check_memory(chunk)

            def tick(n: int, _total: int, offset: int = offset) -> None:
                if bar is not None:
                    bar.update(offset + n)
                elif callable(progress):
                    progress(offset + n, total)

            parts.append(
                _tlsmc.run_batch(chunk, workers=workers, keep=keep, window=(lo, hi), progress=tick, first=offset)
            )
            done += len(chunk)
            if bar is not None:
                bar.update(done)
            elif callable(progress):
                progress(done, total)
    except BaseException as e:
        if bar is not None:
            bar.close(failed=True)
        if parts:
            # Nothing computed is lost: the rows of the chunks that finished ride on the error.
            e.partial = _result(_concat(parts), (lo, hi))  # type: ignore[attr-defined]
            e.add_note(f"the {done} runs that finished are in this exception's `partial` (a BatchResult)")
        raise
    if bar is not None:
        bar.close()
    return _result(_concat(parts), (lo, hi))


def check_workers(workers: object) -> None:
    """Refuses a ``workers`` that is not an integer in 1 to :data:`MAX_WORKERS` (``None``: every core)."""
    if workers is not None and (
        isinstance(workers, bool) or not isinstance(workers, int) or not 1 <= workers <= MAX_WORKERS
    ):
        raise ParameterError(
            f"parameter `workers` = {workers!r}: must be an integer from 1 to {MAX_WORKERS} (None: every core)"
        )


def available_memory() -> float:
    """Bytes this process may still allocate: the system's available memory, or less under an
    address-space limit (``ulimit -v``). ``inf`` where neither can be read."""
    room = math.inf
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    room = float(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        import resource

        soft, _ = resource.getrlimit(resource.RLIMIT_AS)
        if soft != resource.RLIM_INFINITY:
            with open("/proc/self/statm", encoding="ascii") as f:
                used = float(f.read().split()[0]) * os.sysconf("SC_PAGE_SIZE")
            room = min(room, soft - used)
    except (ImportError, OSError, ValueError):
        pass
    return room


def _check_memory(runs: Sequence[Run]) -> None:
    """Checks the records of ``runs`` fit in the memory there is now (records kept from earlier
    chunks already took theirs): past it the process would abort (SIGABRT) mid-batch."""
    need = _tlsmc.records_bytes(runs)
    room = available_memory()
    if need > room:
        raise MemoryError(
            f"parameter `keep` = 'records': the batch's records would take {need / 1e9:.3g} GB, more than the "
            f"{max(room, 0.0) / 1e9:.3g} GB this process can allocate: keep only metrics, or run fewer or shorter runs"
        )


def _result(columns: dict[str, Any], window: tuple[float, float]) -> BatchResult:
    records = columns.pop("records", None)
    results = None
    if records is not None:
        results = [None if r is None else Result(r, s) for r, s in zip(records, columns["scenario"], strict=True)]
    return BatchResult(columns=columns, window=window, records=results)
