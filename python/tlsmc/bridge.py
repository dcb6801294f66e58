"""The Python bridge: a 1 kHz loop in Python that drives a joint target over UDP or a serial line.

It does what the Rust loop ``tlsmc-rt`` does (docs/protocol.md), with the bindings: deadlines on
an absolute grid phase-locked to the target's state frames (sleep, then spin), one controller step
per received state, with the velocity differenced from the encoder positions and filtered at 50 Hz
by the bindings' :class:`~tlsmc.Sensor` exactly as the offline ``experiment`` scenario does, a
command back every period, every sample in a preallocated NumPy log, the garbage collector frozen
and disabled during the loop, a stale target detected, and zero torque sent on every way out
(end of the run, Ctrl-C/SIGTERM, stale target, exception).

Frames are encoded and decoded only by the Rust codec (:func:`tlsmc._tlsmc.decode`,
:func:`tlsmc._tlsmc.encode_command`, :class:`tlsmc._tlsmc.StreamDecoder`).

>>> from tlsmc.bridge import UdpLink, run_bridge          # doctest: +SKIP
>>> link = UdpLink(("127.0.0.1", 9000))                  # doctest: +SKIP
>>> result = run_bridge(link, controller="Proposed", duration=10.0)  # doctest: +SKIP
>>> result.report["tracking"]["rms_deg"]                 # doctest: +SKIP
"""

from __future__ import annotations

import gc
import json
import math
import os
import platform
import select
import socket
import termios
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from tlsmc import _tlsmc
from tlsmc._tlsmc import FRAME_LEN, STATUS_WATCHDOG, Frame, FrameError, ParameterError, TlsmcError

__all__ = [
    "DECODE_REASONS",
    "LOG_COLUMNS",
    "BridgeConfig",
    "BridgeResult",
    "Link",
    "SerialLink",
    "StartupError",
    "UdpLink",
    "add_bridge",
    "main_bridge",
    "parse_udp_target",
    "run_bridge",
]

#: Columns of the sample log, one row per controller step: the Rust loop's, from the bindings.
LOG_COLUMNS: tuple[str, ...] = _tlsmc.LOG_COLUMNS
#: Decode checks, in the codec's order; each is its own drop counter.
DECODE_REASONS: tuple[str, ...] = (
    "length",
    "magic",
    "crc",
    "version",
    "kind",
    "joints",
    "flags",
    "non_finite",
    "padding",
)
_OTHER_DROPS = ("wrong_peer", "wrong_kind", "joints_mismatch", "stale")
_CONTROLLERS = {"proposed": "Proposed", "rltde": "RLTDE", "mltde": "MLTDE", "pppd": "PPPD"}
_SEQ_MOD = 1 << 32


class StartupError(TlsmcError, TimeoutError):
    """The target sent no valid state frame within the start-up timeout."""


#: What a link's ``recv`` returns: a decoded frame or the name of the drop counter, with the
#: arrival time (``time.monotonic_ns``).
Event = tuple[Frame | str, int]


class Link(Protocol):
    """A frame link to one target. ``recv`` never blocks; ``wait`` blocks until readable or the deadline."""

    def send(self, frame: bytes) -> bool: ...
    def recv(self) -> Event | None: ...
    def wait(self, deadline_ns: int) -> None: ...
    def describe(self) -> str: ...
    def skipped_bytes(self) -> int: ...
    def close(self) -> None: ...


def _wait_fd(fd: int, deadline_ns: int) -> None:
    timeout = (deadline_ns - time.monotonic_ns()) / 1e9
    if timeout > 0:
        select.select([fd], [], [], timeout)


class UdpLink:
    """UDP to one target: the socket is bound to ``bind`` (127.0.0.1 unless told otherwise) and
    not connected, so a datagram from any address but ``target`` is seen, dropped and counted
    (``wrong_peer``) without being decoded.

    Parameters
    ----------
    target : (host, port)
        The target's address; the only one frames are accepted from and commands sent to.
    bind : (host, port)
        The local address (port 0: any free port).
    """

    def __init__(self, target: tuple[str, int], bind: tuple[str, int] = ("127.0.0.1", 0)) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.bind(bind)
            self.sock.setblocking(False)
            # Resolve once: datagrams are compared with this exact (ip, port) pair.
            self.target = (socket.gethostbyname(target[0]), int(target[1]))
        except OSError:
            self.sock.close()
            raise
        self._fd = self.sock.fileno()

    @property
    def address(self) -> tuple[str, int]:
        host, port = self.sock.getsockname()
        return str(host), int(port)

    def send(self, frame: bytes) -> bool:
        try:
            self.sock.sendto(frame, self.target)
        except (BlockingIOError, ConnectionRefusedError):
            # A full buffer, or an ICMP port-unreachable left by an earlier send: counted by the caller.
            return False
        return True

    def recv(self) -> Event | None:
        while True:
            try:
                data, addr = self.sock.recvfrom(FRAME_LEN + 1)
            except BlockingIOError:
                return None
            except ConnectionRefusedError:
                # Linux reports an ICMP port-unreachable for an earlier send here: not a frame.
                continue
            at = time.monotonic_ns()
            if addr != self.target:
                return ("wrong_peer", at)
            try:
                return (_tlsmc.decode(data), at)
            except FrameError as e:
                return (e.reason, at)

    def wait(self, deadline_ns: int) -> None:
        _wait_fd(self._fd, deadline_ns)

    def describe(self) -> str:
        host, port = self.address
        return f"udp {host}:{port} <-> {self.target[0]}:{self.target[1]}"

    def skipped_bytes(self) -> int:
        return 0

    def close(self) -> None:
        self.sock.close()


class SerialLink:
    """A serial line (a tty or one side of a pseudo-terminal) opened raw with pyserial (the
    optional extra ``tlsmc[serial]``); frames are found in the byte stream by the Rust
    :class:`~tlsmc._tlsmc.StreamDecoder`, which resynchronises by itself.

    The port is opened and configured by pyserial (8N1, no flow control, non-blocking); the loop
    reads and writes its file descriptor directly, so a full line never blocks it.
    """

    def __init__(self, path: str, baudrate: int = 921_600) -> None:
        try:
            import serial
        except ImportError as e:
            raise ImportError("the serial link needs pyserial: pip install 'tlsmc[serial]'") from e
        try:
            self.port = serial.Serial(path, baudrate=baudrate, timeout=0, write_timeout=0, exclusive=True)
        except serial.SerialException as e:
            raise OSError(f"cannot open serial device {path}: {e}") from e
        self.path = path
        self._fd: int = self.port.fileno()
        # pyserial's timeout=0 sets VMIN = 0, where a read with nothing to read returns b"" as at
        # end of file; VMIN = 1 on the non-blocking fd makes it EAGAIN, and b"" a closed line.
        attrs = termios.tcgetattr(self._fd)
        attrs[6][termios.VMIN] = 1
        attrs[6][termios.VTIME] = 0
        termios.tcsetattr(self._fd, termios.TCSANOW, attrs)
        self.port.reset_input_buffer()
        self.decoder = _tlsmc.StreamDecoder()
        self._pending: deque[Frame | FrameError] = deque()
        self._at = 0

    def send(self, frame: bytes) -> bool:
        try:
            n = os.write(self._fd, frame)
        except BlockingIOError:
            return False
        # A partial write leaves a torn frame; the far end's stream decoder skips it.
        return n == len(frame)

    def recv(self) -> Event | None:
        while not self._pending:
            try:
                data = os.read(self._fd, 4 * FRAME_LEN)
            except BlockingIOError:
                return None
            if not data:
                raise OSError("serial line closed")
            self._at = time.monotonic_ns()
            self._pending.extend(self.decoder.feed(data))
        item = self._pending.popleft()
        if isinstance(item, FrameError):
            return (item.reason, self._at)
        return (item, self._at)

    def wait(self, deadline_ns: int) -> None:
        if not self._pending:
            _wait_fd(self._fd, deadline_ns)

    def describe(self) -> str:
        return f"serial {self.path}"

    def skipped_bytes(self) -> int:
        return self.decoder.skipped_bytes

    def close(self) -> None:
        self.port.close()


def parse_udp_target(url: str) -> tuple[str, int]:
    """``udp://HOST:PORT`` → ``(HOST, PORT)``; a clear error naming what is wrong otherwise."""
    rest = url.removeprefix("udp://")
    if rest == url:
        raise ParameterError(f"--target {url!r}: must be udp://HOST:PORT")
    host, sep, port = rest.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ParameterError(f"--target {url!r}: must be udp://HOST:PORT with a port in 1..65535")
    return host, int(port)


@dataclass(frozen=True)
class BridgeConfig:
    """How the bridge runs. Times in µs unless named otherwise.

    Attributes
    ----------
    controller : str
        ``"Proposed"``, ``"RLTDE"``, ``"MLTDE"`` or ``"PPPD"`` (any case), with ``experiment``'s
        joint-1 parameters.
    duration : float
        Run length (s) in target samples: the loop stops after ``duration / Ts`` steps.
    phase_us : float
        The deadline sits this long after a state frame's expected arrival.
    spin_us : float
        Spin (instead of sleeping) this long before each deadline.
    stale_periods : int
        No new state for this many periods: the target is stale; zero torque and stop.
    watchdog_us : int
        Watchdog timeout sent with every command.
    startup_timeout : float
        How long to wait for the target's first state (s).
    window : (float, float)
        Window of the MA/RMS tracking statistics (s), docs/model.md §6.
    """

    controller: str = "Proposed"
    duration: float = 10.0
    phase_us: float = 150.0
    spin_us: float = 200.0
    stale_periods: int = 10
    watchdog_us: int = 3000
    startup_timeout: float = 5.0
    window: tuple[float, float] = (5.0, 8.0)

    def __post_init__(self) -> None:
        if self.controller.lower() not in _CONTROLLERS:
            raise ParameterError(f"controller {self.controller!r}: must be one of Proposed, RLTDE, MLTDE, PPPD")
        if not (math.isfinite(self.duration) and 0 < self.duration <= 86_400):
            raise ParameterError(f"duration = {self.duration}: must be in (0, 86400] s")
        if not (math.isfinite(self.phase_us) and 0 <= self.phase_us < 1000):
            raise ParameterError(f"phase_us = {self.phase_us}: must be in [0, 1000)")
        if not (math.isfinite(self.spin_us) and 0 <= self.spin_us <= 1000):
            raise ParameterError(f"spin_us = {self.spin_us}: must be in [0, 1000]")
        if not 1 <= self.stale_periods <= 100_000:
            raise ParameterError(f"stale_periods = {self.stale_periods}: must be in 1..=100000")
        if not 0 <= self.watchdog_us <= 1_000_000:
            raise ParameterError(f"watchdog_us = {self.watchdog_us}: must be in 0..=1000000")
        if not (math.isfinite(self.startup_timeout) and self.startup_timeout > 0):
            raise ParameterError(f"startup_timeout = {self.startup_timeout}: must be > 0 s")


@dataclass
class BridgeResult:
    """What a bridge run produced: the JSON report and every sample (``log[k]`` is step ``k``,
    columns :data:`LOG_COLUMNS`)."""

    report: dict[str, Any]
    log: NDArray[np.float64]

    def column(self, name: str) -> NDArray[np.float64]:
        return self.log[:, LOG_COLUMNS.index(name)]

    def save(self, out: str | os.PathLike[str]) -> None:
        """Writes ``report.json`` and ``samples.csv`` (header :data:`LOG_COLUMNS`) into ``out``."""
        d = Path(out)
        d.mkdir(parents=True, exist_ok=True)
        (d / "report.json").write_text(json.dumps(self.report, indent=2) + "\n", encoding="utf-8")
        fmt = ["%.17g"] * len(LOG_COLUMNS)
        for i in (1, 2, 9):
            fmt[i] = "%d"
        with (d / "samples.csv").open("w", encoding="utf-8") as f:
            f.write(",".join(LOG_COLUMNS) + "\n")
            for row in self.log:
                f.write(",".join("" if math.isnan(v) else (fm % v) for fm, v in zip(fmt, row, strict=True)) + "\n")


def _summary(values: NDArray[np.float64]) -> dict[str, Any]:
    """``{"count", "p50", "p99", "p99_9", "max", "mean"}`` in µs, as tlsmc-rt reports."""
    if values.size == 0:
        return {"count": 0, "p50": None, "p99": None, "p99_9": None, "max": None, "mean": 0.0}
    p = np.percentile(values, [50.0, 99.0, 99.9])
    return {
        "count": int(values.size),
        "p50": float(p[0]),
        "p99": float(p[1]),
        "p99_9": float(p[2]),
        "max": float(values.max()),
        "mean": float(values.mean()),
    }


def _seq_delta(new: int, old: int) -> int:
    """How far ``new`` is ahead of ``old`` modulo 2³² (negative: behind)."""
    d = (new - old) % _SEQ_MOD
    return d - _SEQ_MOD if d >= 1 << 31 else d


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
        How to run; alternatively give its fields as keyword arguments (``controller=``,
        ``duration=``, ...). Unknown keywords are refused.
    realtime : bool
        Ask for SCHED_FIFO at ``priority``, locked memory and 1 ns timer slack for this thread
        (each refusal is a warning on stderr and noted in the report).
    on_start : callable, optional
        Called once the first state has arrived, just before the loop starts (tests use it).

    Returns
    -------
    BridgeResult
        ``report["exit_reason"]`` is ``"duration"``, ``"signal"`` (Ctrl-C or SIGTERM turned into
        ``KeyboardInterrupt``: the run stops, zero torque is sent and the report returned) or
        ``"stale_target"``.

    Raises
    ------
    StartupError
        If no valid state arrived within ``startup_timeout``.
    Exception
        Anything else that goes wrong in the loop propagates, after zero torque was sent.
    """
    if config is None:
        fields = set(BridgeConfig.__dataclass_fields__)
        unknown = sorted(set(kwargs) - fields)
        if unknown:
            raise TypeError(f"run_bridge() got unknown keyword arguments {unknown} (known: {sorted(fields)})")
        config = BridgeConfig(**kwargs)
    elif kwargs:
        raise TypeError("give either `config` or its fields as keywords, not both")
    rt: Any = _tlsmc.make_realtime(priority, "tlsmc bridge") if realtime else "not requested (realtime=False)"
    return _Loop(link, config, rt).run(on_start)


class _Loop:
    """One run's state: everything the handler of a state frame touches."""

    def __init__(self, link: Link, cfg: BridgeConfig, rt: Any) -> None:
        self.link = link
        self.cfg = cfg
        self.rt = rt
        scenario = _tlsmc.experiment()
        self.kind = _CONTROLLERS[cfg.controller.lower()]
        self.ctrl = scenario.controller(self.kind)
        self.sensor = scenario.sensor()
        self.reference = scenario.reference
        self.ts = scenario.ts
        self.period_ns = round(self.ts * 1e9)
        self.n_steps = round(cfg.duration / self.ts)
        # Every sample has its row before the loop starts; step k writes row k.
        self.log = np.full((self.n_steps, len(LOG_COLUMNS)), np.nan)
        # Timing samples: one per cycle; cycles beyond this (a run with many empty periods) are counted.
        self.cap = 2 * self.n_steps + 1000
        self.jitter = np.empty(self.cap)
        self.wake_late = np.empty(self.cap)
        self.rtt = np.empty(self.cap)
        self.n_jitter = self.n_wake = self.n_rtt = 0
        self.timing_overflow = 0
        self.drops = dict.fromkeys((*DECODE_REASONS, *_OTHER_DROPS), 0)
        self.counts = dict.fromkeys(
            (
                "cycles",
                "steps",
                "missed_deadlines",
                "skipped_cycles",
                "cycles_without_state",
                "startup_discarded",
                "states_lost",
                "watchdog_trips",
                "controller_errors",
                "commands_sent",
                "commands_not_sent",
                "zero_commands_attempted",
                "zero_commands_sent",
                "io_errors",
            ),
            0,
        )
        self.last_io_error: str | None = None
        self.seq = 0
        self.seq0 = 0
        self.last_seq: int | None = None
        self.last_theta = 0.0
        self.last_ack = 0
        self.cmd_sent_at = [0] * 256
        self.tau = 0.0
        self.watchdog_on = False
        self.last_state_at = 0
        self.sq_sum = 0.0
        self.window_samples = 0
        self.ma_deg = 0.0
        self.last_tau_sent: float | None = None
        self.exit_reason = "duration"

    # --- frames ------------------------------------------------------------------------------

    def next_seq(self) -> int:
        self.seq = self.seq % (_SEQ_MOD - 1) + 1
        return self.seq

    def send_command(self, tau: float) -> bool:
        s = self.next_seq()
        ack = self.last_seq or 0
        now = time.monotonic_ns()
        ack_delay = min((now - self.last_state_at) // 1000, 0xFFFF_FFFF) if self.last_seq is not None else 0
        frame = _tlsmc.encode_command(
            seq=s,
            tau=(tau,),
            watchdog_us=self.cfg.watchdog_us,
            ack=ack,
            ack_delay_us=max(ack_delay, 0),
            timestamp_us=now // 1000,
        )
        self.cmd_sent_at[s % 256] = time.monotonic_ns()
        try:
            ok = self.link.send(frame)
        except OSError as e:
            self.counts["io_errors"] += 1
            self.last_io_error = self.last_io_error or str(e)
            ok = False
        if ok:
            self.last_tau_sent = tau
        return ok

    def on_event(self, ev: Event, deadline: int, cycle: int) -> int:
        """One received event: a state is stepped (returns 1), anything else counted."""
        item, at = ev
        if isinstance(item, str):
            self.drops[item] += 1
            return 0
        theta = item.theta
        if theta is None:
            self.drops["wrong_kind"] += 1
            return 0
        if item.joints != 1:
            self.drops["joints_mismatch"] += 1
            return 0
        return self.on_state(item, theta[0], at, deadline, cycle)

    def on_state(self, f: Frame, theta: float, at: int, deadline: int, cycle: int) -> int:
        """A state: dropped if not newer; a gap bridged for the filter; one step; one log row."""
        c = self.counts
        k = c["steps"]
        if k >= self.n_steps:
            return 0  # the run is complete; states still in flight are not part of it
        if self.last_seq is not None:
            d = _seq_delta(f.seq, self.last_seq)
            if d <= 0:
                self.drops["stale"] += 1
                return 0
            if d > 1:
                c["states_lost"] += d - 1
                # The filter expects one position per period: give it the straight line between
                # the two it has for the samples that never came (a long gap restarts it).
                if d <= 1000:
                    for i in range(1, d):
                        self.sensor.from_position((self.last_theta + (theta - self.last_theta) * i / d,))
                else:
                    self.sensor.reset()
        t = ((f.seq - self.seq0) % _SEQ_MOD) * self.ts
        status = f.status or 0
        applied = f.tau[0]
        wd = bool(status & STATUS_WATCHDOG)
        if wd and not self.watchdog_on:
            c["watchdog_trips"] += 1
        self.watchdog_on = wd
        if wd:
            # The target did not apply what we sent; the TDE must know what it did apply.
            self.ctrl.set_applied_torque((applied,))
        y, y_dot = self.sensor.from_position((theta,))
        rd, rd_dot, rd_ddot = self.reference.at(t)
        try:
            self.tau = float(self.ctrl.step(t, y, y_dot, rd, rd_dot, rd_ddot)[0])
        except TlsmcError:
            # A refused step (non-finite input or output): a safe command, counted.
            c["controller_errors"] += 1
            self.tau = 0.0
        e_deg = math.degrees(theta - float(rd[0]))
        lo, hi = self.cfg.window
        slack = 1e-9 * (1.0 + abs(hi))
        if lo - slack <= t <= hi + slack:
            self.window_samples += 1
            self.ma_deg = max(self.ma_deg, abs(e_deg))
            self.sq_sum += e_deg * e_deg
        rtt = math.nan
        if f.ack != 0 and f.ack != self.last_ack:
            sent = self.cmd_sent_at[f.ack % 256]
            if sent and at > sent:
                rtt = (at - sent) / 1000.0 - f.ack_delay_us
                if self.n_rtt < self.cap:
                    self.rtt[self.n_rtt] = rtt
                    self.n_rtt += 1
            self.last_ack = f.ack
        self.log[k] = (
            t,
            f.seq,
            cycle,
            theta,
            float(y_dot[0]),
            float(rd[0]),
            e_deg,
            self.tau,
            applied,
            status,
            (at - deadline) / 1000.0,
            rtt,
        )
        c["steps"] = k + 1
        self.last_seq = f.seq
        self.last_theta = theta
        self.last_state_at = at
        return 1

    # --- the loop ----------------------------------------------------------------------------

    def first_state(self) -> tuple[Frame, float, int]:
        """Discards what queued before the loop was ready, then waits for a fresh valid state."""
        link = self.link
        while link.recv() is not None:
            self.counts["startup_discarded"] += 1
            if self.counts["startup_discarded"] > 100_000:
                break
        give_up = time.monotonic_ns() + round(self.cfg.startup_timeout * 1e9)
        while True:
            now = time.monotonic_ns()
            if now >= give_up:
                raise StartupError(
                    f"no valid state from the target ({link.describe()}) within {self.cfg.startup_timeout:g} s"
                )
            try:
                ev = link.recv()
            except OSError as e:
                self.counts["io_errors"] += 1
                self.last_io_error = self.last_io_error or str(e)
                time.sleep(self.ts)
                continue
            if ev is None:
                link.wait(give_up)
                continue
            item, at = ev
            if isinstance(item, str):
                self.drops[item] += 1
            elif item.theta is None:
                self.drops["wrong_kind"] += 1
            elif item.joints != 1:
                self.drops["joints_mismatch"] += 1
            else:
                return item, item.theta[0], at

    def run(self, on_start: Callable[[], object] | None) -> BridgeResult:
        gc_was_enabled = gc.isenabled()
        try:
            # The run allocates no long-lived objects: collect once, freeze what exists, and keep
            # the collector out of the loop (before the first state, which fixes the deadline grid).
            gc.collect()
            gc.freeze()
            gc.disable()
            first, theta0, first_at = self.first_state()
            if on_start is not None:
                on_start()
            try:
                self.loop(first, theta0, first_at)
            except KeyboardInterrupt:
                self.exit_reason = "signal"
        finally:
            try:
                self.zero_torque()
            finally:
                if gc_was_enabled:
                    gc.enable()
                gc.unfreeze()
        return BridgeResult(self.report(), self.log[: self.counts["steps"]].copy())

    def loop(self, first: Frame, theta0: float, first_at: int) -> None:
        cfg, c, link = self.cfg, self.counts, self.link
        period = self.period_ns
        phase = round(cfg.phase_us * 1000)
        spin = round(cfg.spin_us * 1000)
        late_limit = period - min(phase, period)
        mono = time.monotonic_ns
        self.seq0 = first.seq
        self.last_state_at = first_at
        deadline = first_at + phase
        prev_wake = 0
        no_state_run = 0
        new_states = self.on_state(first, theta0, first_at, deadline, c["cycles"] + 1)
        while True:
            # Until just before the deadline: sleep in select for frames, each stepped as it
            # arrives (so its arrival time is exact); then spin to the deadline, still taking frames.
            spin_from = deadline - spin
            cycle = c["cycles"] + 1
            while True:
                now = mono()
                if now >= deadline:
                    break
                try:
                    ev = link.recv()
                except OSError as e:
                    c["io_errors"] += 1
                    self.last_io_error = self.last_io_error or str(e)
                    # A dead line must not become a busy loop: wait out this period.
                    time.sleep(max(spin_from - now, 0) / 1e9)
                    break
                if ev is not None:
                    new_states += self.on_event(ev, deadline, cycle)
                elif now < spin_from:
                    link.wait(spin_from)
            while True:
                wake = mono()
                if wake >= deadline:
                    break
            c["cycles"] = cycle
            n = self.n_wake
            if n < self.cap:
                self.wake_late[n] = (wake - deadline) / 1000.0
                self.n_wake = n + 1
                if prev_wake:
                    self.jitter[self.n_jitter] = abs(wake - prev_wake - period) / 1000.0
                    self.n_jitter += 1
            else:
                self.timing_overflow += 1
            prev_wake = wake

            if new_states:
                new_states = 0
                no_state_run = 0
                if self.send_command(self.tau):
                    c["commands_sent"] += 1
                else:
                    c["commands_not_sent"] += 1
                if mono() > deadline + late_limit:
                    c["missed_deadlines"] += 1
            else:
                c["cycles_without_state"] += 1
                no_state_run += 1
                if no_state_run >= cfg.stale_periods:
                    self.exit_reason = "stale_target"
                    return
            if c["steps"] >= self.n_steps:
                self.exit_reason = "duration"
                return
            deadline += period
            # Woken so late that whole periods went by: skip their deadlines rather than burst.
            now = mono()
            while deadline + period <= now:
                deadline += period
                c["skipped_cycles"] += 1
                c["missed_deadlines"] += 1

    def zero_torque(self) -> None:
        """Zero torque, sent three times 200 µs apart over a lossy link, whatever ended the run."""
        for _ in range(3):
            self.counts["zero_commands_attempted"] += 1
            if self.send_command(0.0):
                self.counts["zero_commands_sent"] += 1
            time.sleep(200e-6)

    def report(self) -> dict[str, Any]:
        c = self.counts
        drops: dict[str, Any] = dict(self.drops)
        invalid = sum(self.drops[r] for r in DECODE_REASONS)
        drops = {
            "total": invalid + sum(self.drops[r] for r in _OTHER_DROPS),
            "invalid": invalid,
            **drops,
            "serial_skipped_bytes": self.link.skipped_bytes(),
        }
        rms = math.sqrt(self.sq_sum / self.window_samples) if self.window_samples else None
        return {
            "role": "bridge",
            "controller": self.kind,
            "link": self.link.describe(),
            "exit_reason": self.exit_reason,
            **{k: c[k] for k in ("cycles", "steps", "missed_deadlines", "skipped_cycles", "cycles_without_state")},
            "startup_discarded": c["startup_discarded"],
            "period_jitter_us": _summary(self.jitter[: self.n_jitter]),
            "wake_late_us": _summary(self.wake_late[: self.n_wake]),
            "round_trip_us": _summary(self.rtt[: self.n_rtt]),
            "timing_samples_not_recorded": self.timing_overflow,
            "states_lost": c["states_lost"],
            "dropped": drops,
            **{
                k: c[k]
                for k in (
                    "watchdog_trips",
                    "controller_errors",
                    "commands_sent",
                    "commands_not_sent",
                    "zero_commands_attempted",
                    "zero_commands_sent",
                    "io_errors",
                )
            },
            "last_io_error": self.last_io_error,
            "log": {"rows_expected": self.n_steps, "rows_pushed": c["steps"]},
            "tracking": {
                "basis": "encoder position minus reference",
                "window_s": list(self.cfg.window),
                "samples": self.window_samples,
                "ma_deg": self.ma_deg if self.window_samples else None,
                "rms_deg": rms,
            },
            "last_tau": self.last_tau_sent,
            "realtime": self.rt,
            "python": {
                "implementation": platform.python_implementation(),
                "version": platform.python_version(),
                "gc": "collected, frozen and disabled during the loop",
            },
        }


# --- the `tlsmc bridge` command -------------------------------------------------------------------


def add_bridge(sub: Any) -> None:
    """Registers ``tlsmc bridge`` (for :data:`tlsmc.cli.SUBCOMMANDS`)."""
    d = BridgeConfig()
    p = sub.add_parser(
        "bridge",
        help="run a controller at 1 kHz from Python against a target over UDP or a serial line",
        description="The Python bridge: runs one of the four controllers (experiment's joint-1 parameters) at "
        "1 kHz against a target (e.g. `tlsmc target`) and prints its JSON report: cycles, missed deadlines, "
        "period jitter, round trip, lost and invalid frames, watchdog trips, MA/RMS tracking error. Exit code 0 "
        "at the end of the run or on Ctrl-C/SIGTERM, 3 if the target went stale, 2 if it never answered.",
    )
    p.add_argument("--target", metavar="udp://HOST:PORT", help="the target's UDP address")
    p.add_argument("--bind", default="127.0.0.1:0", metavar="HOST:PORT", help="local UDP address (default 127.0.0.1:0)")
    p.add_argument("--serial", metavar="PATH", help="a serial device instead of UDP (needs tlsmc[serial])")
    p.add_argument("--baud", type=int, default=921_600, help="serial baud rate (default 921600)")
    p.add_argument("--controller", default="proposed", help="proposed, rltde, mltde or pppd (default proposed)")
    p.add_argument("--duration", type=float, default=d.duration, metavar="S", help="run length (s, default 10)")
    p.add_argument("--out", metavar="DIR", help="write DIR/report.json and DIR/samples.csv (every sample)")
    p.add_argument("--phase-us", type=float, default=d.phase_us, help="deadline after a state's arrival (µs)")
    p.add_argument("--spin-us", type=float, default=d.spin_us, help="spin before each deadline (µs)")
    p.add_argument("--stale-periods", type=int, default=d.stale_periods, help="periods without a state: target stale")
    p.add_argument("--watchdog-us", type=int, default=d.watchdog_us, help="watchdog timeout sent with commands")
    p.add_argument("--startup-timeout", type=float, default=d.startup_timeout, help="wait for the first state (s)")
    p.add_argument("--no-rt", action="store_true", help="do not ask for SCHED_FIFO and locked memory")
    p.add_argument("--priority", type=int, default=80, help="SCHED_FIFO priority (default 80)")
    p.set_defaults(handler=main_bridge)


def _sigterm_as_interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


def _host_port(flag: str, text: str) -> tuple[str, int]:
    host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 <= int(port) < 65536:
        raise ParameterError(f"{flag} {text!r}: must be HOST:PORT")
    return host, int(port)


def main_bridge(args: Any) -> int:
    """Runs the bridge as the CLI asks; returns the exit code."""
    import signal
    import sys

    if (args.target is None) == (args.serial is None):
        print("tlsmc bridge: error: give one of --target udp://HOST:PORT or --serial PATH", file=sys.stderr)
        return 2
    config = BridgeConfig(
        controller=args.controller,
        duration=args.duration,
        phase_us=args.phase_us,
        spin_us=args.spin_us,
        stale_periods=args.stale_periods,
        watchdog_us=args.watchdog_us,
        startup_timeout=args.startup_timeout,
    )
    link: Link
    try:
        if args.target is not None:
            link = UdpLink(parse_udp_target(args.target), _host_port("--bind", args.bind))
        else:
            link = SerialLink(args.serial, args.baud)
    except (OSError, ImportError) as e:
        print(f"tlsmc bridge: error: {e}", file=sys.stderr)
        return 2
    previous = signal.signal(signal.SIGTERM, _sigterm_as_interrupt)
    try:
        print(f"tlsmc bridge: {config.controller} on {link.describe()}", file=sys.stderr, flush=True)
        try:
            result = run_bridge(link, config, realtime=not args.no_rt, priority=args.priority)
        except StartupError as e:
            print(f"tlsmc bridge: error: {e}", file=sys.stderr)
            return 2
    finally:
        signal.signal(signal.SIGTERM, previous)
        link.close()
    if args.out:
        result.save(args.out)
    print(json.dumps(result.report, indent=2), flush=True)
    return 3 if result.report["exit_reason"] == "stale_target" else 0
