"""The live view (``tlsmc bridge --foxglove [HOST:PORT]``, docs/bridge.md "Live view"): the log's
channels served while a run goes, through the Foxglove SDK's WebSocket server (``pip install
'tlsmc[foxglove]'``), for the Foxglove app and anything else that speaks its protocol
(subprotocol ``foxglove.sdk.v1``).

The channels are the MCAP log's (``/state``, ``/reference``, ``/command``, ``/sliding``,
``/gains``, ``/counters``: JSON messages with JSON schemas, from :class:`tlsmc._tlsmc.LogChannels`,
the one definition tlsmc-rt's MCAP writer uses). A tick never waits for the view: it hands its
new rows to a bounded queue (:data:`QUEUE_ROWS`) and goes on; a thread of this module encodes them
and logs them to the SDK, whose own send is non-blocking (each client has an outbox of
:data:`CLIENT_BACKLOG` messages; when a client falls that far behind the SDK drops its oldest).
What the queue could not take is counted (the report's ``live.rows_dropped``); what the SDK drops
for a slow client it does not count, and docs/bridge.md says so.

``import tlsmc`` does not import this module or ``foxglove``.
"""

from __future__ import annotations

import contextlib
import ipaddress
import os
import threading
import time
from collections import deque
from typing import Any

from tlsmc import _tlsmc

__all__ = ["CLIENT_BACKLOG", "DEFAULT_ADDRESS", "QUEUE_ROWS", "LiveView", "parse_address"]

#: Where ``--foxglove`` without a value serves: this host only, Foxglove's usual port.
DEFAULT_ADDRESS = "127.0.0.1:8765"
#: Rows the tick may hand over before the publishing thread takes them (4 s at 1 kHz); past that
#: a row is dropped and counted.
QUEUE_ROWS = 4096
#: Messages the SDK keeps per client (``message_backlog_size``): about 1.4 s of the six channels
#: at 1 kHz; a client further behind loses its oldest (the SDK's rule).
CLIENT_BACKLOG = 8192


def parse_address(text: str, *, open_host: bool = False, flag: str = "--foxglove") -> tuple[str, int]:
    """``HOST:PORT`` (``localhost`` is 127.0.0.1; port 0: any free one) checked: HOST an IPv4
    address in 127.0.0.0/8 (this host only) unless ``open_host`` (``--foxglove-open``), which
    allows any. A bad one is a :class:`tlsmc.ParameterError` naming ``flag`` and the rule."""
    host, sep, port_text = text.rpartition(":")
    if not sep or not host:
        raise _tlsmc.ParameterError(f"{flag} = {text!r}: must be HOST:PORT, like {DEFAULT_ADDRESS}")
    if not port_text.isdigit() or not 0 <= int(port_text) <= 65535:
        raise _tlsmc.ParameterError(f"{flag} = {text!r}: the port must be a whole number 0..65535")
    host = "127.0.0.1" if host == "localhost" else host
    try:
        addr = ipaddress.IPv4Address(host)
    except ValueError:
        raise _tlsmc.ParameterError(f"{flag} = {text!r}: the host must be an IPv4 address (or localhost)") from None
    if not addr.is_loopback and not open_host:
        raise _tlsmc.ParameterError(
            f"{flag} = {text!r}: serves only on this host (127.0.0.0/8) unless --foxglove-open is given"
        )
    return str(addr), int(port_text)


class LiveView:
    """A Foxglove WebSocket server at ``host:port`` serving the log's channels of a run over
    ``joints`` joints whose adapted gains are ``gains`` (``LoopState.gain_names``). Call
    :meth:`tick` with the loop state after each tick (it takes the rows stepped since the last
    call), :meth:`close` at the end; :meth:`report` is the report's ``live`` section."""

    def __init__(
        self,
        host: str,
        port: int,
        *,
        joints: int,
        gains: list[str],
        name: str = "tlsmc",
        queue_rows: int = QUEUE_ROWS,
    ) -> None:
        try:
            import foxglove
        except ImportError as e:
            need = "--foxglove needs the optional `foxglove-sdk` package: pip install 'tlsmc[foxglove]'"
            raise ImportError(need) from e
        if not 1 <= queue_rows <= 1_000_000:
            raise _tlsmc.ParameterError(f"queue_rows = {queue_rows}: must be 1..1000000")
        self._enc = _tlsmc.LogChannels(list(gains), joints)
        self._context = foxglove.Context()
        self._channels = []
        for k, topic in enumerate(self._enc.topics):
            schema_name, schema = self._enc.schema(k)
            self._channels.append(
                foxglove.Channel(
                    topic,
                    schema=foxglove.Schema(name=schema_name, encoding="jsonschema", data=schema.encode()),
                    message_encoding="json",
                    context=self._context,
                )
            )
        try:
            self._server = foxglove.start_server(
                name=name, host=host, port=port, context=self._context, message_backlog_size=CLIENT_BACKLOG
            )
        except Exception as e:  # the SDK's error for a port in use or an address it cannot bind
            raise OSError(f"--foxglove {host}:{port}: cannot serve there ({e})") from None
        self.host, self.port = host, int(self._server.port)
        self._queue: deque[list[float]] = deque()
        self._cap = queue_rows
        self._taken = 0  # rows taken from the loop state so far
        self.rows_dropped = 0
        self.rows_published = 0
        self._wall0: int | None = None  # wall-clock ns of the run's t = 0 (the messages' log time)
        self._loop_sched: tuple[int, int] | None = None  # the ticking thread's policy and priority
        self._wake = threading.Event()
        self._stop = False
        self._thread = threading.Thread(target=self._publish, name="tlsmc-foxglove", daemon=True)
        self._thread.start()

    @property
    def url(self) -> str:
        return f"ws://{self.host}:{self.port}"

    def tick(self, state: Any) -> None:
        """Takes the rows ``state`` (a :class:`tlsmc._tlsmc.LoopState`) stepped since the last call
        into the queue (those it has no room for are counted as dropped). Never waits."""
        if self._loop_sched is None:
            self._loop_sched = (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)
        rows = state.rows_from(self._taken)
        if not rows:
            return
        self._taken += len(rows)
        room = self._cap - len(self._queue)
        if len(rows) > room:
            self.rows_dropped += len(rows) - max(room, 0)
            rows = rows[: max(room, 0)]
        self._queue.extend(rows)
        self._wake.set()

    def _publish(self) -> None:
        queue, channels, encode = self._queue, self._channels, self._enc.encode
        scheduled = False
        while True:
            self._wake.wait(0.05)
            self._wake.clear()
            if not scheduled and self._loop_sched is not None:
                scheduled = True
                _below(*self._loop_sched)
            while queue:
                row = queue.popleft()
                if self._wall0 is None:
                    self._wall0 = time.time_ns() - round(row[0] * 1e9)
                at = self._wall0 + round(row[0] * 1e9)
                for ch, msg in zip(channels, encode(row), strict=True):
                    ch.log(msg, log_time=at)
                self.rows_published += 1
                time.sleep(0)  # lets a waiting tick have the GIL between rows
            if self._stop:
                return

    def close(self, linger_s: float = 0.3) -> None:
        """Publishes what is queued, gives the clients ``linger_s`` to take it, stops the server."""
        self._stop = True
        self._wake.set()
        self._thread.join(5.0)
        time.sleep(linger_s)
        self._server.stop()

    def report(self) -> dict[str, Any]:
        """The report's ``live`` section: where it served, rows published and dropped."""
        return {
            "url": self.url,
            "channels": list(self._enc.topics),
            "rows_published": self.rows_published,
            "rows_dropped": self.rows_dropped,
            "queue_rows": self._cap,
            "client_backlog_messages": CLIENT_BACKLOG,
        }


def _below(policy: int, priority: int) -> None:
    """This thread at real-time ``priority - 1`` when the ticking thread is real time: the GIL is
    shared, and a thread that holds it when an ordinary one preempts it would hold up the tick for
    a time slice (measured: period jitter p99 1–1.8 ms with the view, 12–43 µs without, load 7–8).
    One step below the tick's, it still yields to the tick; a refusal leaves it as it is."""
    if policy in (os.SCHED_FIFO, os.SCHED_RR) and priority > 1:
        with contextlib.suppress(OSError):  # not ours to have: stays as it is
            os.sched_setscheduler(0, policy, os.sched_param(priority - 1))


def add_live_options(p: Any) -> None:
    """``tlsmc bridge``'s ``--foxglove [HOST:PORT]`` and ``--foxglove-open``."""
    g = p.add_argument_group("live view (tlsmc[foxglove]; docs/bridge.md)")
    g.add_argument(
        "--foxglove",
        nargs="?",
        const=DEFAULT_ADDRESS,
        metavar="HOST:PORT",
        help=f"serve the log's channels live to Foxglove (WebSocket; default {DEFAULT_ADDRESS}; port 0: any free "
        "one); the Python loop only (not --engine rust)",
    )
    g.add_argument(
        "--foxglove-open",
        action="store_true",
        help="let --foxglove serve on an address outside 127.0.0.0/8 (anyone who reaches it sees the run)",
    )


def start_live(args: Any, state: Any, prog: str = "tlsmc bridge") -> LiveView | None:
    """The live view ``args.foxglove`` asks for (``None`` without the flag) for runs like
    ``state``'s (its joints and gains); where it serves is said on stderr."""
    import sys

    if getattr(args, "foxglove", None) is None:
        if getattr(args, "foxglove_open", False):
            raise _tlsmc.ParameterError("--foxglove-open: only with --foxglove HOST:PORT")
        return None
    host, port = parse_address(args.foxglove, open_host=bool(args.foxglove_open))
    live = LiveView(host, port, joints=int(state.joints), gains=list(state.gain_names))
    print(f"{prog}: live view on {live.url} (Foxglove: open a WebSocket connection)", file=sys.stderr, flush=True)
    return live


def finish_live(live: LiveView | None, report: dict[str, Any]) -> None:
    """Closes ``live`` (if any) and puts its account in ``report["live"]``."""
    if live is not None:
        live.close()
        report["live"] = live.report()


def _plot(title: str, paths: list[tuple[str, str]]) -> dict[str, Any]:
    return {
        "title": title,
        "paths": [
            {"value": value, "label": label, "enabled": True, "timestampMethod": "receiveTime"}
            for value, label in paths
        ],
        "showLegend": True,
        "legendDisplay": "floating",
        "showXAxisLabels": True,
        "showYAxisLabels": True,
        "isSynced": True,
        "xAxisVal": "timestamp",
        "followingViewWidth": 10,
    }


def _grid(ids: list[str]) -> dict[str, Any]:
    """Four panels two by two."""
    return {
        "direction": "column",
        "first": {"direction": "row", "first": ids[0], "second": ids[1]},
        "second": {"direction": "row", "first": ids[2], "second": ids[3]},
    }


def layout(joints: int, gains: list[str]) -> dict[str, Any]:
    """A Foxglove layout (import it in the app: Layouts, Import from file) for the live view of a
    run over ``joints`` joints whose adapted gains are ``gains``: a tab with every joint's tracking
    error, commanded torque, sliding variable and gains, and a tab per joint with its own (torque
    commanded and applied). docs/foxglove/ holds two; ``python -m tlsmc.rt.live JOINTS GAIN...``
    prints another."""
    enc = _tlsmc.LogChannels(list(gains), joints)  # checks joints and gains
    del enc

    def field(name: str, j: int) -> str:
        return name if joints == 1 else f"{name}_{j + 1}"

    js = range(joints)
    configs: dict[str, Any] = {}
    tabs = []
    groups = [("all joints", list(js))] + ([(f"joint {j + 1}", [j]) for j in js] if joints > 1 else [])
    for t, (title, which) in enumerate(groups):
        one = len(which) == 1
        plots = [
            ("tracking error e (deg)", [(f"/reference.{field('e_deg', j)}", f"e {j + 1}") for j in which]),
            (
                "torque τ (N·m)",
                [(f"/command.{field('tau_cmd', j)}", f"τ cmd {j + 1}") for j in which]
                + ([(f"/command.{field('tau_applied', j)}", f"τ applied {j + 1}") for j in which] if one else []),
            ),
            ("sliding variable s", [(f"/sliding.{field('s', j)}", f"s {j + 1}") for j in which]),
            ("adapted gains", [(f"/gains.{field(g, j)}", f"{g} {j + 1}") for j in which for g in gains]),
        ]
        ids = []
        for k, (name, paths) in enumerate(plots):
            pid = f"Plot!t{t}p{k}"
            configs[pid] = _plot(name, paths)
            ids.append(pid)
        tabs.append({"title": title, "layout": _grid(ids)})
    configs["Tab!tlsmc"] = {"activeTabIdx": 0, "tabs": tabs}
    return {
        "configById": configs,
        "layout": "Tab!tlsmc",
        "globalVariables": {},
        "userNodes": {},
        "playbackConfig": {"speed": 1},
    }


if __name__ == "__main__":
    import json
    import sys

    if len(sys.argv) < 2 or not sys.argv[1].isdigit():
        raise SystemExit("usage: python -m tlsmc.rt.live JOINTS [GAIN ...]  (gains: LoopState.gain_names)")
    print(json.dumps(layout(int(sys.argv[1]), sys.argv[2:]), indent=2, ensure_ascii=False))
