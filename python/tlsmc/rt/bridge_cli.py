"""The ``tlsmc bridge`` command: its flags, the link they name, the run, the report on stdout."""

from __future__ import annotations

import dataclasses
import socket
import sys
from typing import Any

from tlsmc import _tlsmc
from tlsmc._tlsmc import ParameterError, StartupError, run_loop
from tlsmc.rt.bridge import BridgeConfig, BridgeResult, run_bridge, run_duration
from tlsmc.rt.bridge_outputs import bridge_outputs, exit_status_help, report
from tlsmc.rt.cli_options import add_deprecated, add_options, deprecation
from tlsmc.rt.franka import add_franka_options, main_franka
from tlsmc.rt.links import Link, SerialLink, UdpLink, parse_udp_target
from tlsmc.rt.live import add_live_options, finish_live, start_live
from tlsmc.rt.ros2_cli import add_ros2_options, main_ros2
from tlsmc.rt.sigterm import sigterm_as_interrupt
from tlsmc.rt.target import rt_mode, say_rt

__all__ = ["add_bridge", "main_bridge"]


def add_bridge(sub: Any) -> None:
    """Registers ``tlsmc bridge`` (for :data:`tlsmc.cli.SUBCOMMANDS`).

    Its options are tlsmc-rt's, from its one spec (:data:`tlsmc._tlsmc.LOOP_OPTIONS`, the old
    spellings :data:`tlsmc._tlsmc.LOOP_DEPRECATED`); ``--engine`` and the Python links' are its own.
    """
    p = sub.add_parser(
        "bridge",
        help="run a controller at 1 kHz from Python against a target over UDP or a serial line",
        description="The Python bridge: runs one of the four controllers (a --scenario's parameters, reference and "
        "sensor model over its 1 to 7 joints; without one, experiment's joint 1) at 1 kHz against a target "
        "(e.g. `tlsmc target`) and prints its JSON report: cycles, missed deadlines, "
        "period jitter, round trip, lost and invalid frames, watchdog trips, MA/RMS tracking error. "
        "The same options, names, defaults and help as tlsmc-rt (docs/bridge.md). A serial link needs the extra "
        f"tlsmc[serial]. {exit_status_help()}.",
    )
    add_options(p, _tlsmc.LOOP_OPTIONS)
    # No --duration: the scenario's, else the table's (BridgeConfig decides).
    p.set_defaults(duration=None)
    p.add_argument(
        "--engine",
        choices=("python", "rust"),
        default="python",
        help="which loop drives the link: this Python bridge or tlsmc-rt's Rust loop; same report and log "
        "(default: %(default)s)",
    )
    # Python's only (both engines): the log as a rosbag2 folder, tlsmc.rosbag (docs/ros2.md).
    p.add_argument("--bag", metavar="DIR", help="also write the log as a rosbag2 folder (MCAP, CDR); needs tlsmc[ros2]")
    add_ros2_options(p)  # --ros2 and its flags (tlsmc/rt/ros2_cli.py)
    add_live_options(p)  # --foxglove (tlsmc/rt/live.py)
    add_deprecated(p, _tlsmc.LOOP_DEPRECATED)
    add_franka_options(p)
    p.set_defaults(handler=main_bridge)


def _host_port(flag: str, text: str, peer: bool = False) -> tuple[str, int]:
    """``HOST:PORT``; a peer's port must be in 1..65535 (every send to port 0 would fail)."""
    host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit() or not int(peer) <= int(port) < 65536:
        rule = "must be HOST:PORT" + (" with a port in 1..65535" if peer else "")
        raise ParameterError(f"{flag} {text!r}: {rule}")
    return host, int(port)


def _target_address(args: Any) -> str | None:
    """``--udp HOST:PORT``, or the deprecated ``--target udp://HOST:PORT`` (a warning)."""
    if args.target is None:
        return str(args.udp) if args.udp is not None else None
    print(f"tlsmc bridge: warning: {deprecation(_tlsmc.LOOP_DEPRECATED, 'target')}", file=sys.stderr)
    if args.udp is not None:
        raise ParameterError("--target: give --udp HOST:PORT only (--target is its deprecated spelling)")
    host, port = parse_udp_target(args.target)
    return f"{host}:{port}"


def main_bridge(args: Any) -> int:
    """Runs the bridge as the CLI asks; returns the exit code. A value the bindings refuse names
    their keyword (``phase_us``) and carries the same error naming the flag (``cli_message``,
    ``--phase-us``), which :func:`tlsmc.cli.main` prints, as tlsmc-rt says it."""
    if args.franka is not None and getattr(args, "ros2", False):
        print("tlsmc bridge: error: give one of --franka HOST or --ros2, not both", file=sys.stderr)
        return 2
    if args.franka is not None:
        return main_franka(args)
    if getattr(args, "ros2", False):
        return main_ros2(args, bridge_outputs, report)
    udp = _target_address(args)
    if (udp is None) == (args.serial is None):
        print("tlsmc bridge: error: give one of --udp HOST:PORT or --serial PATH", file=sys.stderr)
        return 2
    files = bridge_outputs(args)
    # An infinite bound of --window is the run's own (`-inf,inf`: the whole run).
    args.window = _tlsmc.window_bounds(
        args.window[0], args.window[1], run_duration(args.scenario, args.duration), loop_run=True
    )
    # Every field is an option of the table (`phase_us` is `--phase-us`, `params` the repeated `--param`).
    fields = {f.name: getattr(args, f.name) for f in dataclasses.fields(BridgeConfig)}
    config = BridgeConfig(**{**fields, "params": tuple(fields["params"])})
    warning = config.loop_state().window_warning
    if warning is not None:
        print(f"tlsmc bridge: warning: {warning}", file=sys.stderr)
    mode = rt_mode(args, "tlsmc bridge")
    say_rt(mode, args.priority, "tlsmc bridge")
    realtime = mode == "auto"
    if args.engine == "rust":
        if args.foxglove is not None:
            raise ParameterError("--foxglove: the live view runs on the Python loop (--engine python), not tlsmc-rt's")
        return report(files, _run_rust(args, udp, config, realtime))
    link: Link
    try:
        if udp is not None:
            link = UdpLink(_host_port("--udp", udp, peer=True), _host_port("--bind", args.bind), key=args.key)
        else:
            link = SerialLink(args.serial, args.baud, key=args.key)
    except (OSError, ImportError) as e:
        print(f"tlsmc bridge: error: {e}", file=sys.stderr)
        return 2
    try:
        live = start_live(args, config.loop_state())
    except (OSError, ImportError) as e:
        link.close()
        print(f"tlsmc bridge: error: {e}", file=sys.stderr)
        return 2
    result: BridgeResult | None = None
    try:
        with sigterm_as_interrupt():
            print(f"tlsmc bridge: {config.controller} on {link.describe()}{_what(config)}", file=sys.stderr, flush=True)
            try:
                result = run_bridge(link, config, realtime=realtime, priority=args.priority, live=live)
            except StartupError as e:
                print(f"tlsmc bridge: error: {e}", file=sys.stderr)
                return 2
    finally:
        link.close()
        if live is not None and result is None:
            live.close(0.0)
    assert result is not None  # run_bridge returned, or this returned or raised above
    finish_live(live, result.report)
    return report(files, result)


def _what(config: BridgeConfig) -> str:
    """`` (NAME, N joints)`` for a run of a scenario."""
    if config.scenario is None:
        return ""
    sc = config.loop_kwargs()["scenario"]
    return f" ({sc.name}, {sc.joints} joint{'s' if sc.joints > 1 else ''})"


def _run_rust(args: Any, udp: str | None, config: BridgeConfig, realtime: bool) -> BridgeResult | int:
    """The same run by tlsmc-rt's Rust loop (its own thread, timing and I/O), through the bindings."""
    where: dict[str, Any]
    if udp is not None:
        host, port = _host_port("--udp", udp, peer=True)
        bind_host, bind_port = _host_port("--bind", args.bind)
        try:
            where = {
                "udp": f"{socket.gethostbyname(host)}:{port}",
                "bind": f"{socket.gethostbyname(bind_host)}:{bind_port}",
            }
        except OSError as e:
            print(f"tlsmc bridge: error: {e}", file=sys.stderr)
            return 2
    else:
        where = {"serial": args.serial, "baud_rate": args.baud}
    try:
        with sigterm_as_interrupt():
            print(
                f"tlsmc bridge: {config.controller} on {where}{_what(config)} (Rust loop)", file=sys.stderr, flush=True
            )
            report, log = run_loop(
                **where, **config.loop_kwargs(), realtime=realtime, priority=args.priority, key=args.key
            )
    except (StartupError, OSError) as e:
        print(f"tlsmc bridge: error: {e}", file=sys.stderr)
        return 2
    return BridgeResult(report, log)
