"""The Franka link: tlsmc's loop on a Franka arm (FR3, Panda) through libfranka's torque interface.

The robot is the clock. Every tick: ``readOnce`` gives the state (q, dq, the torque the robot
got last, the share of commands it received in time); tlsmc's stops look at it first (a joint
about to pass its position or velocity limit, a link that loses commands: zero torque and the
motion finished); the loop's state machine (:class:`tlsmc._tlsmc.LoopState`, the same rules, log,
report and exit reasons as the wire loops) steps the scenario's controller on it; the torque is
clipped to the arm's torque limits and libfranka's torque-rate limit (each clip counted); and
``writeOnce(Torques)`` sends it (zero in a dry run). The robot adds gravity itself.

Needs ``tlsmc[franka]`` (pylibfranka); docs/franka.md says how to set up a real arm and how this
is tested against franky-sim.

>>> from tlsmc.rt.franka import run_franka                                # doctest: +SKIP
>>> result = run_franka("172.16.0.2", scenario="fr3-track", controller="Proposed", dry_run=True)  # doctest: +SKIP
>>> result.report["exit_reason"], result.report["franka"]["work_us"]  # doctest: +SKIP
"""

from __future__ import annotations

import gc
import math
import os
import signal
import socket
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from tlsmc import _tlsmc
from tlsmc._tlsmc import Limits, LinkWatchdog, ParameterError
from tlsmc.outputs import print_stdout
from tlsmc.rt.bridge import BridgeResult
from tlsmc.rt.bridge_outputs import bridge_outputs, save_outputs

if TYPE_CHECKING:
    from tlsmc.scenarios import Scenario

__all__ = [
    "FR3_TAU_MAX",
    "FRANKA_RATE_MAX",
    "FrankaError",
    "FrankaResult",
    "fr3_limits",
    "run_franka",
]

#: The FR3's joint torque limits (N·m; core ``limits::FR3_TAU_MAX``).
FR3_TAU_MAX: tuple[float, ...] = (87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0)
#: libfranka's ``kMaxTorqueRate`` less its ``kLimitEps`` (N·m/s; core ``FRANKA_TORQUE_RATE_MAX``).
FRANKA_RATE_MAX: float = 1000.0 - 1e-3
#: The robot's period (s): every state is 1 ms of its time after the last.
TS: float = 1e-3
#: No state for this long (wall clock, s) and the robot is gone: the watchdog ends libfranka's
#: wait for one (a second, its UDP timeout). A real Franka stops itself after 20 lost commands;
#: franky-sim stalled more than 60 ms once in a dry run at load 7.5 (docs/franka.md).
STATE_TIMEOUT: float = 0.075


class FrankaError(RuntimeError):
    """The robot could not be driven: no robot answers, it refuses torque control, or the
    scenario does not fit it. Raised before any torque is sent; the message is one line."""


def _plf() -> Any:
    try:
        import pylibfranka
    except ImportError:
        raise FrankaError("the Franka link needs pylibfranka: pip install 'tlsmc[franka]'") from None
    return pylibfranka


def fr3_limits(arm: Any, *, min_success_rate: float | None = None) -> Limits:
    """The limits and stops of an FR3 whose model is ``arm`` (a 7-joint :class:`tlsmc.Arm`): its
    position and velocity limits, the FR3's torque limits (or the model's where lower) and
    libfranka's rate limit. Refuses, naming the joint, a model whose limits do not fit an FR3."""
    lower, upper = (np.asarray(v, dtype=float) for v in arm.position_limits)
    velocity = np.asarray(arm.velocity_limits, dtype=float)
    n = len(velocity)
    if n != 7:
        raise ParameterError(f"scenario: the arm has {n} joints: an FR3 has 7")
    tau = np.minimum(np.asarray(arm.tau_max, dtype=float), FR3_TAU_MAX)
    fr3 = _fr3_model_limits()
    for i in range(7):
        j = i + 1
        if not (np.isfinite(lower[i]) and np.isfinite(upper[i])):
            raise ParameterError(f"scenario: joint {j} has no position limit: an FR3's joints all have one")
        if lower[i] < fr3[0][i] - 1e-9 or upper[i] > fr3[1][i] + 1e-9:
            raise ParameterError(
                f"scenario: joint {j}'s position limits [{lower[i]:g}, {upper[i]:g}] rad are outside the FR3's "
                f"[{fr3[0][i]:g}, {fr3[1][i]:g}] rad"
            )
        if not np.isfinite(velocity[i]) or velocity[i] > fr3[2][i] + 1e-9:
            raise ParameterError(
                f"scenario: joint {j}'s velocity limit {velocity[i]:g} rad/s is above the FR3's {fr3[2][i]:g} rad/s"
            )
    kw = {} if min_success_rate is None else {"min_success_rate": min_success_rate}
    return Limits(tau, FRANKA_RATE_MAX, lower, upper, velocity, ts=TS, **kw)


def _check_within(limits: Limits, model: Limits) -> None:
    """Limits of a caller's that a run may use: the FR3's joints, none wider than the model's."""
    if limits.joints != 7:
        raise ParameterError(f"limits: {limits.joints} joints: an FR3 has 7")
    (lo, hi), (mlo, mhi) = limits.position_limits, model.position_limits
    for i in range(7):
        j = i + 1
        if lo[i] < mlo[i] or hi[i] > mhi[i]:
            raise ParameterError(
                f"limits: joint {j}'s position limits are wider than the model's [{mlo[i]:g}, {mhi[i]:g}] rad"
            )
        if limits.velocity_limits[i] > model.velocity_limits[i]:
            raise ParameterError(
                f"limits: joint {j}'s velocity limit is above the model's {model.velocity_limits[i]:g} rad/s"
            )
        if limits.tau_max[i] > model.tau_max[i] or limits.step_max[i] > model.step_max[i] + 1e-12:
            raise ParameterError(f"limits: joint {j}'s torque or rate limit is above the FR3's")


def _fr3_model_limits() -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """The shipped FR3 model's (python/tlsmc/models/fr3/fr3.urdf) position and velocity limits."""
    from tlsmc.scenarios import MODELS

    arm = _tlsmc.Arm.from_urdf(MODELS / "fr3/fr3.urdf", tip="fr3_hand")
    lo, hi = arm.position_limits
    return np.asarray(lo), np.asarray(hi), np.asarray(arm.velocity_limits)


@dataclass
class FrankaResult(BridgeResult):
    """A Franka run: the loop's report (``report["franka"]``: the link's own part) and log, as
    every loop's, and per tick the link's columns (``link_columns``: the torque sent, what the robot
    got last, the clips, the success rate, our work)."""

    link: NDArray[np.float64] = field(default_factory=lambda: np.empty((0, 0)))
    link_columns: tuple[str, ...] = ()

    def column(self, name: str) -> NDArray[np.float64]:
        if name in self.link_columns:
            return self.link[:, self.link_columns.index(name)]
        return super().column(name)

    def save_csv(self, path: str | os.PathLike[str]) -> None:
        """The loop's log at ``path``, as every loop writes it, and the link's columns beside it
        (``samples.franka.csv`` for ``samples.csv``: ``t``, then :attr:`link_columns`)."""
        super().save_csv(path)
        p = Path(path)
        rows = np.column_stack([self.log[:, 0], self.link[: len(self.log)]]) if len(self.log) else np.empty((0, 1))
        with p.with_name(f"{p.stem}.franka{p.suffix or '.csv'}").open("w", encoding="utf-8") as f:
            f.write(",".join(("t", *self.link_columns)) + "\n")
            for row in rows:
                f.write(",".join("" if math.isnan(v) else f"{v:.17g}" for v in row) + "\n")


def _percentiles_us(ns: NDArray[np.int64]) -> dict[str, float | None]:
    if len(ns) == 0:
        return {"p50": None, "p99": None, "max": None}
    us = ns.astype(float) / 1e3
    return {"p50": float(np.percentile(us, 50)), "p99": float(np.percentile(us, 99)), "max": float(us.max())}


def _udp_fds() -> set[int]:
    """This process's UDP sockets (libfranka's state socket is the one a connection adds)."""
    out: set[int] = set()
    for name in os.listdir("/proc/self/fd"):
        try:
            if not os.readlink(f"/proc/self/fd/{name}").startswith("socket:"):
                continue
            dup = os.dup(int(name))
        except OSError:
            continue
        try:
            s = socket.socket(fileno=dup)
        except OSError:
            os.close(dup)
            continue
        with s:
            if s.type == socket.SOCK_DGRAM and s.family in (socket.AF_INET, socket.AF_INET6):
                out.add(int(name))
    return out


@contextmanager
def _stop_on_signals(flag: list[str]) -> Iterator[None]:
    """SIGINT (where Python handles it) and SIGTERM set ``flag`` instead of raising: the tick
    that sees it sends zero torque and finishes the motion (an exception inside libfranka's
    calls could leave the torque loop without a last command)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: Any) -> None:
        flag.append(signal.Signals(signum).name)

    previous = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        old = signal.getsignal(sig)
        # A SIGINT ignored by whoever started us (a background job) stays ignored.
        if sig == signal.SIGINT and old is signal.SIG_IGN:
            continue
        previous[sig] = old
        signal.signal(sig, handler)
    try:
        yield
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)


def run_franka(
    host: str,
    *,
    scenario: str | Scenario = "fr3-track",
    controller: str = "Proposed",
    duration: float | None = None,
    params: tuple[str, ...] = (),
    window: tuple[float, float] | None = None,
    rt: str = "enforce",
    dry_run: bool = False,
    state_timeout: float = STATE_TIMEOUT,
    min_success_rate: float | None = None,
    limits: Limits | None = None,
    on_tick: Callable[[int, Any], None] | None = None,
) -> FrankaResult:
    """Runs ``controller`` on ``scenario`` on the Franka arm at ``host`` and returns the report
    and logs (the robot is the clock: one step per state it sends).

    Parameters
    ----------
    host : str
        The robot's (or franky-sim's) address.
    scenario : str or Scenario
        A built-in name, a scenario file, or a :class:`tlsmc.Scenario`; a 7-joint arm whose limits
        fit an FR3. Its start move is re-planned from the pose the robot is in.
    controller, params, duration, window
        As ``tlsmc bridge``: the controller (the scenario's gains), ``NAME=VALUE`` settings, the
        run's length (default: the scenario's) and the tracking window.
    rt : "enforce" or "ignore"
        libfranka's ``RealtimeConfig`` (enforce: refuse a kernel without real-time scheduling).
    dry_run : bool
        Read every state, compute and log every torque, command zero (the arm floats in the
        robot's gravity compensation).
    state_timeout : float
        No state for this long (s, wall clock): the robot is gone; the run ends (``robot_lost``).
    min_success_rate : float, optional
        The lowest ``control_command_success_rate`` run on (default 0.9, docs/franka.md).
    limits : Limits, optional
        Limits and stops of the caller's instead of the model's (:func:`fr3_limits`): a tighter
        range a run must keep to, say. They must be 7 joints and within the FR3's.
    on_tick : callable, optional
        Called as ``on_tick(k, state)`` after each state (tests use it); not timed.

    Raises
    ------
    FrankaError
        Before any torque: no robot answers, it refuses torque control, the scenario does not fit.
    """
    plf = _plf()
    configs = {"enforce": plf.RealtimeConfig.kEnforce, "ignore": plf.RealtimeConfig.kIgnore}
    if rt not in configs:
        raise ParameterError(f"rt {rt!r}: must be 'enforce' or 'ignore' (libfranka's RealtimeConfig)")
    from tlsmc.rt.bridge import resolve_scenario

    sc = resolve_scenario(scenario)
    arm = sc.raw.plant
    if not hasattr(arm, "position_limits"):
        raise ParameterError(f"scenario {sc.name!r}: its plant is not an arm model: a Franka link needs a 7-joint arm")
    model_limits = fr3_limits(arm, min_success_rate=min_success_rate)
    if limits is None:
        limits = model_limits
    else:
        _check_within(limits, model_limits)
    loop = _loop_state(sc, controller, duration, params, window, f"franka {host}")

    udp_before = _udp_fds()
    robot = _connect(plf, host, configs[rt])
    try:
        first = robot.read_once()
        errors = str(first.current_errors)
        if bool(first.current_errors):
            raise FrankaError(f"--franka {host}: the robot reports errors ({errors}); recover them first")
        udp = sorted(_udp_fds() - udp_before)
        return _run(plf, robot, loop, limits, host, rt, dry_run, state_timeout, udp, on_tick)
    finally:
        del robot


def _connect(plf: Any, host: str, config: Any) -> Any:
    """``Robot(host)``, tried three times within a second: a robot server that has just let its
    last client go may refuse the next for a moment (franky-sim did, once in a test run)."""
    for attempt in range(3):
        try:
            return plf.Robot(host, config)
        except plf.RealtimeException as e:
            raise FrankaError(
                f"--franka {host}: libfranka refuses this kernel ({e}); --rt ignore runs anyway"
            ) from None
        except Exception as e:
            if attempt == 2:
                raise FrankaError(f"--franka {host}: no robot answers ({type(e).__name__}: {e})") from None
            time.sleep(0.5)
    raise AssertionError("unreachable")


def _loop_state(
    sc: Scenario,
    controller: str,
    duration: float | None,
    params: tuple[str, ...],
    window: tuple[float, float] | None,
    link: str,
) -> Any:
    """The loop's state machine for the scenario (the same as the wire loops')."""
    kw: dict[str, Any] = {
        "scenario": sc,
        "controller": controller,
        "duration": duration,
        "params": params,
        "link": link,
    }
    if window is not None:
        kw["window"] = window
    return _tlsmc.LoopState(**kw)


LINK_COLUMNS_PREFIX = ("tau_sent", "tau_cmd_last")


def _link_columns(n: int) -> tuple[str, ...]:
    return (
        *(f"tau_sent_{j}" for j in range(1, n + 1)),
        *(f"tau_J_d_{j}" for j in range(1, n + 1)),
        "clipped",
        "success_rate",
        "work_us",
    )


def _run(
    plf: Any,
    robot: Any,
    loop: Any,
    limits: Limits,
    host: str,
    rt: str,
    dry_run: bool,
    state_timeout: float,
    udp: list[int],
    on_tick: Callable[[int, Any], None] | None,
) -> FrankaResult:
    n = limits.joints
    steps = int(loop.steps_expected)
    link_cols = _link_columns(n)
    # Preallocated: the loop appends nothing per tick but the loop's own row.
    link = np.full((steps, len(link_cols)), np.nan)
    work = np.zeros(steps, dtype=np.int64)
    period = np.zeros(steps, dtype=np.int64)
    robot_ms = np.zeros(steps, dtype=np.int64)
    zeros = [0.0] * n
    signals: list[str] = []
    stop: Any = None
    how = "duration"
    error: str | None = None
    finished = False
    watchdog = LinkWatchdog(udp[0], state_timeout) if len(udp) == 1 else None
    try:
        ctl = robot.start_torque_control()
    except Exception as e:
        if watchdog is not None:
            watchdog.close()
        raise FrankaError(f"--franka {host}: the robot refuses torque control ({type(e).__name__}: {e})") from None
    mono = time.monotonic_ns
    clock = time.perf_counter_ns
    index = 0
    k = 0
    last_sent = zeros
    last_mask = 0
    gc_was_enabled = gc.isenabled()
    gc.collect()
    gc.freeze()
    gc.disable()
    try:
        with _stop_on_signals(signals):
            prev = 0
            while True:
                try:
                    state, dt = ctl.readOnce()
                except Exception as e:
                    # The connection is gone (the watchdog shut it, or libfranka found it closed),
                    # or the robot stopped the motion itself (a reflex: ControlException).
                    gone = isinstance(e, plf.NetworkException) or (watchdog is not None and watchdog.fired)
                    how = "robot_lost" if gone else "robot_error"
                    error = f"{type(e).__name__}: {e}"
                    break
                t0 = clock()
                if watchdog is not None:
                    watchdog.feed()
                ms = round(dt.to_sec() * 1e3)
                lost = max(ms - 1, 0) if k else 0
                index += ms if k else 0
                t = index * TS
                if signals:
                    how = "signal"
                    _finish(plf, ctl, zeros)
                    finished = True
                    break
                q, dq, tau_d = state.q, state.dq, state.tau_J_d
                try:
                    stop = limits.check(t, q, dq) or limits.check_success_rate(t, state.control_command_success_rate)
                except ValueError as e:
                    how, error = "bad_state", str(e)
                    _finish(plf, ctl, zeros)
                    finished = True
                    break
                if stop is not None:
                    how = stop.rule
                    _finish(plf, ctl, zeros)
                    finished = True
                    break
                # The torque the robot got last: the controller's, or clipped, or zero in a dry
                # run; where it is not the controller's, the TDE is told what was applied.
                ours = last_mask == 0 and not dry_run
                if not loop.on_sample(index, mono(), q, dq, last_sent, lost=lost, ours=ours):
                    how = "duration"
                    _finish(plf, ctl, zeros)
                    finished = True
                    break
                want = loop.torque()
                cmd, mask = limits.apply(t, want, last_sent)
                send = zeros if dry_run else cmd
                torques = plf.Torques(send)
                done = clock()
                if k < steps:
                    row = link[k]
                    row[:n] = send
                    row[n : 2 * n] = tau_d
                    row[2 * n] = mask
                    row[2 * n + 1] = state.control_command_success_rate
                    row[2 * n + 2] = (done - t0) / 1e3
                    work[k] = done - t0
                    period[k] = t0 - prev
                    robot_ms[k] = ms
                prev = t0
                ctl.writeOnce(torques)
                loop.on_torque_sent(True)
                last_sent = send
                last_mask = mask
                k += 1
                if on_tick is not None:
                    on_tick(k, state)
    finally:
        if gc_was_enabled:
            gc.enable()
        gc.unfreeze()
        if watchdog is not None:
            watchdog.close()
        del ctl
    if how != "duration":
        what = stop.message if stop is not None else (error or f"stopped by {', '.join(signals)}")
        if how == "signal":
            loop.stop_by_signal()
        else:
            loop.stop_by_link(how, what)
    loop.on_zero_torque(finished)
    report = loop.report("franka")
    steps_done = min(k, steps)
    report["franka"] = {
        "host": host,
        "realtime_config": rt,
        "dry_run": dry_run,
        "reason": how,
        "stop": stop.to_dict() if stop is not None else None,
        "error": error,
        "signal": signals[0] if signals else None,
        "motion_finished": finished,
        "last_command": zeros if finished else None,
        "work_us": _percentiles_us(work[:steps_done]),
        "period_us": _percentiles_us(period[1:steps_done]),
        "robot_ms_lost": int(np.maximum(robot_ms[1:steps_done] - 1, 0).sum()),
        "torque_clips": limits.torque_clips,
        "rate_clips": limits.rate_clips,
        "limits": {
            "tau_max": limits.tau_max,
            "step_max": limits.step_max,
            "position": limits.position_limits,
            "velocity": limits.velocity_limits,
            "horizon_s": limits.horizon,
            "decel": limits.decel,
            "min_success_rate": limits.min_success_rate,
        },
        "watchdog": {
            "timeout_s": state_timeout,
            "fired": bool(watchdog and watchdog.fired),
            "armed": watchdog is not None,
        },
        "pylibfranka": getattr(plf, "__version__", None),
    }
    return FrankaResult(report, loop.log(), link[:steps_done], link_cols)


def _finish(plf: Any, ctl: Any, zeros: list[float]) -> None:
    """Zero torque with the motion finished: the robot leaves torque control and holds."""
    cmd = plf.Torques(zeros)
    cmd.motion_finished = True
    ctl.writeOnce(cmd)


def add_franka_options(p: Any) -> None:
    """``tlsmc bridge``'s Franka flags: ``--franka HOST`` and ``--dry-run`` (the scenario is the
    bridge's ``--scenario``)."""
    p.add_argument(
        "--franka",
        metavar="HOST",
        help="run on the Franka arm (or franky-sim) at HOST through libfranka's torque interface instead of a "
        "target: the robot is the clock; --rt enforce|ignore is libfranka's RealtimeConfig (default: enforce); "
        "needs tlsmc[franka] (docs/franka.md)",
    )
    # --rt takes libfranka's words too (enforce, ignore): with --franka they are its RealtimeConfig.
    rt = p._option_string_actions.get("--rt")
    if rt is not None and rt.choices is not None:
        rt.choices = (*rt.choices, "enforce", "ignore")
    p.add_argument(
        "--dry-run",
        action="store_true",
        help="with --franka: read every state, compute and log every torque, command zero",
    )


def main_franka(args: Any) -> int:
    """``tlsmc bridge --franka HOST``: the run as the CLI asks; prints the report; the exit code."""
    import json

    if args.udp is not None or args.serial is not None or args.target is not None:
        print(
            "tlsmc bridge: error: --franka HOST drives the robot itself: no --udp, --serial or --target",
            file=sys.stderr,
        )
        return 2
    rt = {"auto": "enforce", "enforce": "enforce", "off": "ignore", "ignore": "ignore"}.get(str(args.rt))
    if rt is None:
        print(f"tlsmc bridge: error: --rt {args.rt}: with --franka must be enforce or ignore", file=sys.stderr)
        return 2
    files = bridge_outputs(args)
    print(
        f"tlsmc bridge: {args.controller} on the Franka at {args.franka} (libfranka {rt})", file=sys.stderr, flush=True
    )
    try:
        result = run_franka(
            args.franka,
            scenario=getattr(args, "scenario", None) or "fr3-track",
            controller=args.controller,
            duration=args.duration,
            params=tuple(args.params or ()),
            window=tuple(args.window),
            rt=rt,
            dry_run=bool(args.dry_run),
        )
    except (FrankaError, ParameterError, _tlsmc.ScenarioError) as e:
        print(f"tlsmc bridge: error: {e}", file=sys.stderr)
        return 2
    failed = save_outputs(files, result)
    print_stdout(json.dumps(result.report, indent=2))
    return failed or int(_tlsmc.EXIT_STATUS[result.report["exit_reason"]])
