"""The Ray engine of :func:`tlsmc.run_batch`: chunks of runs as Ray core tasks, on one machine or a cluster.

Needs the ``ray`` extra (``pip install tlsmc[ray]``); Ray is imported only here. The engine
sets ``RAY_USAGE_STATS_ENABLED=0`` before importing Ray, starts a local Ray (dashboard off, on
127.0.0.1) unless Ray is already initialised or an ``address`` is given, and checks that an
address answers before any run is sent.

Each task carries :data:`CHUNK` runs (Ray's per-task overhead is about a millisecond; a sim1 run
is about 5 ms, so a chunk of hundreds keeps the overhead well under 1 %), or
:data:`CHUNK_RECORDS` with ``keep="records"`` (a 10 s sim1 record is about 2 MiB). Scenarios
travel as scenario-file text, which reads back to a scenario that runs bit for bit the same;
every worker runs its chunk with the local engine on one thread, so the numbers equal the
local engine's exactly. Records come back as their signal arrays and are rebuilt on the driver
(with the controller's name and gains and the loop's sample time and actuator limit).

Workers need tlsmc importable. Either install it on every node (the same version as the
driver: ``pip install tlsmc`` into the nodes' Python, or a shared environment as on a single
machine), or let Ray ship it: call ``ray.init(address=..., runtime_env={"pip": ["tlsmc==X.Y.Z"]})``
(or ``{"py_modules": [...]}`` with a built wheel) yourself before ``run_batch(..., engine="ray")``;
the engine then uses that connection as it is.
"""

from __future__ import annotations

import logging
import os
import socket
from collections.abc import Callable, Sequence
from typing import Any

from tlsmc._tlsmc import SIGNALS, ParameterError, Record
from tlsmc.controller_names import CANONICAL, CLASSES
from tlsmc.progress import Progress
from tlsmc.result import Result
from tlsmc.scenarios import Scenario
from tlsmc.study.local import check_runs, concat, run_local

__all__ = ["CHUNK", "CHUNK_RECORDS", "connect", "run_batch_ray"]

CHUNK = 500
"""Runs per Ray task (metrics only)."""
CHUNK_RECORDS = 16
"""Runs per Ray task with ``keep="records"``: a task's result stays tens of MiB, not a GiB,
while its runs (16 × about 5 ms for sim1) still dwarf Ray's millisecond per task."""
CONNECT_TIMEOUT = 5.0
"""Seconds an address has to accept a TCP connection before it is declared not answering."""


def _check_address(address: str) -> None:
    """Raises ParameterError unless ``host:port`` (optionally ``ray://``) accepts a connection."""
    target = address.removeprefix("ray://")
    host, sep, port = target.rpartition(":")
    if not sep or not port.isdigit() or not host:
        raise ParameterError(f"parameter `address` = {address!r}: must be HOST:PORT (or ray://HOST:PORT)")
    try:
        with socket.create_connection((host, int(port)), timeout=CONNECT_TIMEOUT):
            pass
    except OSError as e:
        raise ParameterError(
            f"parameter `address` = {address!r}: no Ray cluster answers there ({e.strerror or e}); start one with "
            "`ray start --head` or leave the address out for a local one"
        ) from e


def connect(address: str | None = None) -> Any:
    """The ``ray`` module, initialised: an existing connection, the cluster at ``address``, or a
    new local Ray on 127.0.0.1 with the dashboard off.

    Raises
    ------
    ParameterError
        If Ray is not installed, or ``address`` is given and does not accept a connection
        within :data:`CONNECT_TIMEOUT` (checked even when Ray is already initialised).
    """
    os.environ["RAY_USAGE_STATS_ENABLED"] = "0"
    try:
        import ray
    except ImportError as e:
        raise ParameterError("engine 'ray' needs Ray: pip install 'tlsmc[ray]'") from e
    if address is not None:
        # Even with Ray already initialised: an address given must answer.
        _check_address(address)
    if ray.is_initialized():
        return ray
    if address is not None:
        ray.init(address=address, include_dashboard=False, log_to_driver=False, logging_level=logging.WARNING)
    else:
        ray.init(
            include_dashboard=False, _node_ip_address="127.0.0.1", log_to_driver=False, logging_level=logging.WARNING
        )
    return ray


def _run_chunk(texts: list[str], chunk: list[tuple[int, str, Any]], keep: str, window: tuple[float, float]) -> Any:
    """A Ray task: rebuilds the chunk's scenarios from their file text and runs it locally."""
    scenarios = {i: Scenario.from_toml_string(texts[i], source=f"scenario {i}") for i in {c[0] for c in chunk}}
    runs = [(scenarios[i], c, o) for i, c, o in chunk]
    check_runs(runs)
    columns = run_local(runs, workers=1, keep=keep, window=window, progress=False)
    if "records" in columns:
        # A record crosses as its signal arrays (what Record.from_signals reads back).
        columns["records"] = [
            None if r is None else _signals(Result(r, s))
            for r, s in zip(columns["records"], columns["scenario"], strict=True)
        ]
    return columns


def _signals(result: Any) -> dict[str, Any]:
    return {"t": result.t, **{n: getattr(result, n) for n in SIGNALS if n != "t"}, **result.gains}


def _controller(run: Any) -> Any:
    """A controller carrying what a run's record holds besides its signals: the controller's name,
    gain names and joint count, and the loop's sample time and actuator limit (which overrides
    cannot change, and which the torque metrics of the record use)."""
    raw = run[0].raw if isinstance(run[0], Scenario) else run[0]
    name = CANONICAL[run[1].lower()]
    params = {**raw.controller(name).params, "ts": raw.ts, "tau_max": raw.tau_max}
    return CLASSES[name](**params)


def _records(runs: Sequence[Any], signals: list[dict[str, Any] | None]) -> list[Any]:
    return [
        None if s is None else Record.from_signals(_controller(run), s) for run, s in zip(runs, signals, strict=True)
    ]


def run_batch_ray(
    runs: Sequence[Any],
    *,
    keep: str,
    window: tuple[float, float],
    address: str | None,
    progress: bool | Callable[[int, int], object] | None,
) -> dict[str, Any]:
    """Runs ``runs`` as Ray tasks of :data:`CHUNK` runs (:data:`CHUNK_RECORDS` with records);
    returns the table's columns in order, with the records rebuilt when ``keep="records"``."""
    texts: list[str] = []
    index: dict[int, int] = {}
    items: list[tuple[int, str, Any]] = []
    for run in runs:
        sc = run[0]
        key = id(sc)
        if key not in index:
            wrapped = sc if isinstance(sc, Scenario) else Scenario(sc)
            index[key] = len(texts)
            texts.append(wrapped.to_toml())
        items.append((index[key], run[1], run[2] if len(run) == 3 else None))
    ray = connect(address)
    task = ray.remote(num_cpus=1)(_run_chunk)
    texts_ref = ray.put(texts)
    size = CHUNK_RECORDS if keep == "records" else CHUNK
    chunks = [items[i : i + size] for i in range(0, len(items), size)]
    refs = [task.remote(texts_ref, c, keep, window) for c in chunks]
    shown = Progress(progress, len(items), f"batch of {len(items)} runs on Ray")
    sizes = {ref: len(c) for ref, c in zip(refs, chunks, strict=True)}
    pending = list(refs)
    done = 0
    try:
        while pending:
            ready, pending = ray.wait(pending, num_returns=1, timeout=0.5)
            done += sum(sizes[r] for r in ready)
            shown.update(done)
        parts = ray.get(refs)
    except BaseException:
        for r in pending:
            ray.cancel(r)
        shown.close(failed=True)
        raise
    shown.close()
    columns = concat(parts)
    if "records" in columns:
        columns["records"] = _records(runs, columns["records"])
    return columns
