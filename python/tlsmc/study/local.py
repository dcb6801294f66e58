"""The local engine: a batch's runs fed to Rust (rayon) in chunks on this machine's cores, with
the checks and the column joining that the Ray engine (which runs it on each node) shares.

A batch of a million runs given as a generator keeps only one chunk of inputs and the table of
metrics in memory.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable, Iterator, Mapping, Sequence, Sized
from itertools import islice
from typing import Any

import numpy as np

from tlsmc import _tlsmc
from tlsmc._tlsmc import ParameterError
from tlsmc.controller_names import CONTROLLERS, PARAMETERS, canonical
from tlsmc.progress import Progress, ProgressArg

#: Per-joint metrics of every run, in column order (formulas: docs/metrics.md).
METRIC_NAMES: tuple[str, ...] = tuple(_tlsmc.METRIC_NAMES)
#: Scenario options a run may override, by their dotted scenario-file keys.
SCENARIO_OPTIONS: tuple[str, ...] = tuple(_tlsmc.SCENARIO_OPTIONS)

#: One run: ``(scenario, controller)`` or ``(scenario, controller, overrides)``.
Run = tuple[Any, str] | tuple[Any, str, Mapping[str, Any] | None]

CHUNK = {"metrics": 4096, "records": 64}
"""Runs handed to Rust at a time: large enough that the pool never idles long at a chunk's end
(one run's worth per core), small enough that a chunk's inputs and records stay small."""


def _check_key(i: int, controller: str, key: Any) -> None:
    if not isinstance(key, str):
        raise ParameterError(f"run {i}: override key {key!r}: must be a string")
    if key in SCENARIO_OPTIONS or key in PARAMETERS[controller]:
        return
    parts = key.split(".")
    named = canonical(parts[1]) if len(parts) == 3 and parts[0] == "controller" else None
    if named is not None and parts[2] in PARAMETERS[named]:
        return
    raise ParameterError(
        f"run {i}: override `{key}`: unknown; must be a scenario option ({', '.join(SCENARIO_OPTIONS)}) "
        f"or a parameter of {controller} ({', '.join(sorted(PARAMETERS[controller]))})"
    )


def check_runs(runs: Iterable[Run], start: int = 0) -> None:
    """Checks every run's controller and override names, raising :class:`ParameterError` for
    the first unknown one (values are checked by their rules when the run starts). Runs are
    numbered from ``start`` (a generator's chunk names its runs by their place in the batch)."""
    for i, run in enumerate(runs, start):
        if not isinstance(run, tuple | list) or len(run) not in (2, 3):
            raise ParameterError(f"run {i}: must be (scenario, controller) or (scenario, controller, overrides)")
        name = run[1]
        controller = canonical(name)
        if controller is None:
            raise ParameterError(f"run {i}: controller {name!r}: must be one of {', '.join(CONTROLLERS)}")
        overrides = run[2] if len(run) == 3 else None
        if overrides is None:
            continue
        if not isinstance(overrides, Mapping):
            raise ParameterError(f"run {i}: overrides must be a dict, not {type(overrides).__name__}")
        for key in overrides:
            _check_key(i, controller, key)


def chunks(runs: Iterable[Run], size: int) -> Iterator[list[Run]]:
    it = iter(runs)
    while chunk := list(islice(it, size)):
        yield chunk


def concat(parts: list[dict[str, Any]]) -> dict[str, Any]:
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


def run_local(
    runs: Iterable[Run], *, workers: int | None, keep: str, window: tuple[float, float], progress: ProgressArg
) -> dict[str, Any]:
    """Runs ``runs`` (checked when a sequence; a generator is checked chunk by chunk) and returns
    the table's columns. On any exception the columns of the chunks that finished ride on it as
    ``partial_columns``."""
    total = len(runs) if isinstance(runs, Sized) else 0
    shown = Progress(progress, total, f"batch of {total} runs")
    parts: list[dict[str, Any]] = []
    done = 0
    try:
        for chunk in chunks(runs, CHUNK[keep]):
            offset = done
            if not isinstance(runs, Sequence):
                check_runs(chunk, start=offset)
                if keep == "records":
                    check_memory(chunk)

            def tick(n: int, _total: int, offset: int = offset) -> None:
                shown.update(offset + n)

            parts.append(
                _tlsmc.run_batch(chunk, workers=workers, keep=keep, window=window, progress=tick, first=offset)
            )
            done += len(chunk)
            shown.update(done)
    except BaseException as e:
        shown.close(failed=True)
        if parts:
            e.partial_columns = concat(parts)  # type: ignore[attr-defined]
            e.partial_runs = done  # type: ignore[attr-defined]
        raise
    shown.close()
    return concat(parts)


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


def check_memory(runs: Sequence[Run]) -> None:
    """Checks the records of ``runs`` fit in the memory there is now (records kept from earlier
    chunks already took theirs): past it the process would abort (SIGABRT) mid-batch."""
    need = _tlsmc.records_bytes(runs)
    room = available_memory()
    if need > room:
        raise MemoryError(
            f"parameter `keep` = 'records': the batch's records would take {need / 1e9:.3g} GB, more than the "
            f"{max(room, 0.0) / 1e9:.3g} GB this process can allocate: keep only metrics, or run fewer or shorter runs"
        )
