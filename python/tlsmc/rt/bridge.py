"""The Python bridge: a 1 kHz loop in Python that drives a joint target over UDP or a serial line.

Python's part is the timing and the I/O: deadlines on an absolute grid phase-locked to the
target's state frames (sleep in ``select``, then spin), the garbage collector frozen and disabled
during the loop, zero torque sent on every way out (end of the run, Ctrl-C/SIGTERM, stale target,
exception). What each received frame means and what to send — sequence numbers, lost and stale
states, the controller step with the velocity filtered as the offline ``experiment`` does,
watchdog and fault counters, every log row, the report — is decided by the same state machine the
Rust loop ``tlsmc-rt`` runs (:class:`tlsmc._tlsmc.LoopState`, docs/bridge.md).

>>> from tlsmc.rt.bridge import UdpLink, run_bridge          # doctest: +SKIP
>>> link = UdpLink(("127.0.0.1", 9000))                  # doctest: +SKIP
>>> result = run_bridge(link, controller="Proposed", duration=10.0)  # doctest: +SKIP
>>> result.report["tracking"]["rms_deg"]                 # doctest: +SKIP

With ``scenario=`` (a built-in's name, a TOML file, or a :class:`tlsmc.Scenario`) the loop runs
that scenario's controller parameters, reference and sensor model over its 1 to 7 joints
(docs/bridge.md, "Scenarios"); the plant is the target's.
"""

from __future__ import annotations

import dataclasses
import gc
import json
import math
import os
import platform
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from tlsmc import _tlsmc
from tlsmc._tlsmc import LOOP_OPTIONS, LoopState, StartupError
from tlsmc.rt.cli_options import option_default
from tlsmc.rt.links import Link, SerialLink, UdpLink, parse_udp_target
from tlsmc.rt.target import rt_report

if TYPE_CHECKING:
    from tlsmc.scenarios import Scenario

__all__ = [
    "LOG_COLUMNS",
    "BridgeConfig",
    "BridgeResult",
    "Link",
    "SerialLink",
    "StartupError",
    "UdpLink",
    "parse_udp_target",
    "resolve_scenario",
    "run_bridge",
]

#: Columns of the sample log of a 1-joint run, one row per controller step: the Rust loop's, from
#: the bindings (a run of more joints has ``_tlsmc.log_columns(joints)``: ``theta_1``, ...).
LOG_COLUMNS: tuple[str, ...] = _tlsmc.LOG_COLUMNS


def resolve_scenario(scenario: str | os.PathLike[str] | Scenario) -> Scenario:
    """The scenario ``scenario`` names: a :class:`tlsmc.Scenario` as it is, a path to a TOML file
    (one that exists, or any name ending in ``.toml``), else a built-in's name (``panda-track``)."""
    from tlsmc.scenarios import BUILTIN, Scenario, builtin, load

    if isinstance(scenario, Scenario):
        return scenario
    text = os.fspath(scenario)
    path = Path(text)
    key = text.replace("_", "-").lower()
    if path.exists() or (key not in BUILTIN and text.endswith(".toml")):
        return load(path)
    if key not in BUILTIN:
        known = ", ".join(BUILTIN)
        raise _tlsmc.ScenarioError(f"scenario {text!r}: no such file, and not a built-in scenario ({known})")
    return builtin(key)


@dataclass(frozen=True)
class BridgeConfig:
    """How the bridge runs: the options of ``tlsmc bridge``, with their defaults. Times in µs unless
    named otherwise; each value is checked by the loop's state machine (a
    :class:`~tlsmc.ParameterError` naming it; a value of the wrong type, such as a float for a
    whole number of µs, is a ``TypeError`` whose note names the argument).

    Attributes
    ----------
    scenario : str, path or tlsmc.Scenario, optional
        The scenario whose controller parameters, reference (with its start move, planned again
        from the measured position) and sensor model the loop runs, over its 1 to 7 joints: a
        built-in's name, a TOML file or a :class:`tlsmc.Scenario` (:func:`resolve_scenario`).
        ``None``: the paper's joint-1 experiment.
    controller : str
        ``"Proposed"``, ``"RLTDE"``, ``"MLTDE"`` or ``"PPPD"`` (any case), with the scenario's
        parameters (without one, ``experiment``'s joint-1 parameters).
    duration : float
        Run length (s) in target samples: the loop stops after ``duration / Ts`` steps. ``None``
        (the default): the scenario's own, else the option table's (10 s).
    phase_us : int
        The deadline sits this long after a state frame's expected arrival.
    spin_us : int
        Spin (instead of sleeping) this long before each deadline.
    stale_periods : int
        No new state for this many periods: the target is stale; zero torque and stop.
    watchdog_us : int
        Watchdog timeout sent with every command.
    startup_timeout : float
        How long to wait for the target's first state (s).
    window : (float, float)
        Window of the MA/RMS tracking statistics (s), docs/model.md §6.
    params : tuple of str
        ``"NAME=VALUE"`` settings of the controller's parameters over ``experiment``'s (as
        ``--param``; names: the controller class's ``parameter_names``), each checked by the
        controller's rules before any run. The report's ``controller_params`` lists those run.
    """

    # Each default is tlsmc-rt's option table's (`--phase-us` for `phase_us`), read as its CLI reads it.
    scenario: str | os.PathLike[str] | Scenario | None = None
    controller: str = option_default(LOOP_OPTIONS, "controller")
    # None: the scenario's, else the table's (set in __post_init__, so a built config has one).
    duration: float | None = None
    phase_us: int = option_default(LOOP_OPTIONS, "phase-us")
    spin_us: int = option_default(LOOP_OPTIONS, "spin-us")
    stale_periods: int = option_default(LOOP_OPTIONS, "stale-periods")
    watchdog_us: int = option_default(LOOP_OPTIONS, "watchdog-us")
    startup_timeout: float = option_default(LOOP_OPTIONS, "startup-timeout")
    window: tuple[float, float] = option_default(LOOP_OPTIONS, "window")
    # `--param`, repeatable: none by default.
    params: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "duration", run_duration(self.scenario, self.duration))
        self.loop_state()

    def loop_kwargs(self) -> dict[str, Any]:
        """The configuration as the bindings' keywords (``LoopState``, ``run_loop``), the scenario
        read."""
        kw = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        if self.scenario is not None:
            kw["scenario"] = resolve_scenario(self.scenario)
        return kw

    def loop_state(self, link: str = "") -> LoopState:
        """A fresh state machine for one run with this configuration."""
        return LoopState(**self.loop_kwargs(), link=link)


def run_duration(scenario: str | os.PathLike[str] | Scenario | None, duration: float | None) -> float:
    """A run's length (s): ``duration`` if given, else the scenario's ``[loop]`` duration, else the
    option table's default."""
    if duration is not None:
        return duration
    if scenario is not None:
        return float(resolve_scenario(scenario).duration)
    return float(option_default(LOOP_OPTIONS, "duration"))


@dataclass
class BridgeResult:
    """What a bridge run produced: the JSON report and every sample (``log[k]`` is step ``k``,
    columns :attr:`columns`: :data:`LOG_COLUMNS` for one joint)."""

    report: dict[str, Any]
    log: NDArray[np.float64]

    @property
    def columns(self) -> tuple[str, ...]:
        """The log's column names (``theta_1``, ... for a run of more than one joint)."""
        return tuple(_tlsmc.log_columns(int(self.report.get("joints", 1))))

    def column(self, name: str) -> NDArray[np.float64]:
        return self.log[:, self.columns.index(name)]

    def save(self, out: str | os.PathLike[str]) -> None:
        """Writes ``report.json`` and ``samples.csv`` (header :data:`LOG_COLUMNS`) into ``out``."""
        d = Path(out)
        d.mkdir(parents=True, exist_ok=True)
        self.save_report(d / "report.json")
        self.save_csv(d / "samples.csv")

    def save_report(self, path: str | os.PathLike[str]) -> None:
        """Writes the JSON report to ``path``."""
        Path(path).write_text(json.dumps(self.report, indent=2) + "\n", encoding="utf-8")

    def save_csv(self, path: str | os.PathLike[str]) -> None:
        """Writes every step to ``path`` as CSV, header :attr:`columns` (an empty field: no
        value that step), as ``tlsmc-rt --log`` does."""
        columns = self.columns
        fmt = ["%.17g"] * len(columns)
        for name in ("state_seq", "cycle", "status"):
            fmt[columns.index(name)] = "%d"
        with Path(path).open("w", encoding="utf-8") as f:
            f.write(",".join(columns) + "\n")
            for row in self.log:
                f.write(",".join("" if math.isnan(v) else (fm % v) for fm, v in zip(fmt, row, strict=True)) + "\n")

    def save_mcap(self, path: str | os.PathLike[str]) -> None:
        """Writes every step to ``path`` as MCAP, the file ``tlsmc-rt --mcap`` writes (tlsmc-rt's
        writer, through the bindings): channels ``/state``, ``/reference``, ``/command``,
        ``/sliding``, ``/gains`` (named after the controller's gains) and ``/counters``, JSON
        messages with JSON schemas (a per-joint field once per joint, ``theta_1``, ...), stamped with
        the sample time, and the controller's parameters (the report's ``controller_params``) in
        its metadata. PlotJuggler and Foxglove open it."""
        params = json.dumps(self.report["controller_params"])
        _tlsmc.write_loop_mcap(Path(path), self.log, self.report["controller"], params)


def run_bridge(
    link: Link,
    config: BridgeConfig | None = None,
    *,
    realtime: bool = True,
    priority: int = 80,
    on_start: Callable[[], object] | None = None,
    **kwargs: Any,
) -> BridgeResult:
    """Runs a controller at 1 kHz against the target on ``link`` and returns the report and log.

    Parameters
    ----------
    link : UdpLink or SerialLink
        The link to the target (not closed here).
    config : BridgeConfig, optional
        How to run; alternatively give its fields as keyword arguments (``scenario=``,
        ``controller=``, ``duration=``, ...). Unknown keywords are refused.
    realtime : bool
        Ask for SCHED_FIFO at ``priority``, locked memory and 1 ns timer slack for this thread
        (each refusal is a warning on stderr and noted in the report).
    on_start : callable, optional
        Called once the first state has arrived, just before the loop starts (tests use it).

    Returns
    -------
    BridgeResult
        ``report["exit_reason"]`` is ``"duration"``, ``"signal"`` (Ctrl-C or SIGTERM turned into
        ``KeyboardInterrupt``: the run stops, zero torque is sent and the report returned),
        ``"stale_target"``, ``"foreign_command"`` (a state of our run acknowledged or applied a
        command this run never sent: ``report["foreign_command"]`` says which) or
        ``"target_restarted"`` (the target's ``boot`` id changed under the run).

    Raises
    ------
    StartupError
        If no valid state arrived within ``startup_timeout`` (after zero torque was sent).
    Exception
        Anything else that goes wrong in the loop propagates, after zero torque was sent.
    """
    if config is None:
        fields = {f.name for f in dataclasses.fields(BridgeConfig)}
        unknown = sorted(set(kwargs) - fields)
        if unknown:
            raise TypeError(f"run_bridge() got unknown keyword arguments {unknown} (known: {sorted(fields)})")
        config = BridgeConfig(**kwargs)
    elif kwargs:
        raise TypeError("give either `config` or its fields as keywords, not both")
    # Checked even when real time is not asked for: a bad value is refused, not ignored.
    _tlsmc.check_priority(priority)
    granted = _tlsmc.make_realtime(priority, "tlsmc bridge") if realtime else None
    rt = rt_report("auto" if realtime else "off", priority, granted)
    st = config.loop_state(link.describe())
    gc_was_enabled = gc.isenabled()
    try:
        # The run allocates no long-lived objects: collect once, freeze what exists, and keep the
        # collector out of the loop (before the first state, which fixes the deadline grid).
        gc.collect()
        gc.freeze()
        gc.disable()
        try:
            _wait_first_state(link, st)
            if on_start is not None:
                on_start()
            _run_cycles(link, st)
        except KeyboardInterrupt:
            st.stop_by_signal()
    finally:
        try:
            _send_zero_torque(link, st)
        finally:
            if gc_was_enabled:
                gc.enable()
            gc.unfreeze()
    report = st.report("bridge")
    report["realtime"] = rt
    report["python"] = {
        "implementation": platform.python_implementation(),
        "version": platform.python_version(),
        "gc": "collected, frozen and disabled during the loop",
    }
    return BridgeResult(report, st.log())


def _wait_first_state(link: Link, st: LoopState) -> None:
    """Discards what queued before the loop was ready (old states must not fix the deadline
    grid), then waits for a fresh valid state; ``StartupError`` when the timeout passes."""
    mono = time.monotonic_ns
    st.discard(link.drain(100_000))
    give_up = st.begin_startup(mono())
    while not st.started:
        st.check_startup(mono())
        try:
            if not link.pump(st):
                link.wait(min(mono() + 1_000_000, give_up))
        except OSError as e:
            st.on_io_error(e)
            time.sleep(1e-3)


def _run_cycles(link: Link, st: LoopState) -> None:
    """Until just before each deadline: sleep in select for frames, each handed over as it
    arrives (so its arrival time is exact); spin to the deadline; send; repeat."""
    mono = time.monotonic_ns
    spin = st.spin_ns
    while True:
        deadline = st.deadline
        spin_from = deadline - spin
        while True:
            now = mono()
            if now >= deadline:
                break
            try:
                got = link.pump(st)
            except OSError as e:
                st.on_io_error(e)
                # A dead line must not become a busy loop: wait out this period.
                time.sleep(max(spin_from - now, 0) / 1e9)
                break
            if not got and now < spin_from:
                link.wait(spin_from)
        wake = mono()
        while wake < deadline:
            wake = mono()
        frame = st.on_deadline(wake)
        if frame is not None:
            st.on_sent(_send(link, st, frame), mono())
        if st.after_cycle(mono()) is not None:
            return


def _send(link: Link, st: LoopState, frame: bytes) -> bool:
    try:
        return link.send(frame)
    except OSError as e:
        st.on_io_error(e)
        return False


def _send_zero_torque(link: Link, st: LoopState) -> None:
    """Zero torque, sent three times 200 µs apart over a lossy link, whatever ended the run."""
    for _ in range(3):
        st.on_zero_sent(_send(link, st, st.zero_command(time.monotonic_ns())))
        time.sleep(200e-6)
