"""The ``tlsmc bridge`` command: its flags, the link they name, the run, the report on stdout."""

from __future__ import annotations

import dataclasses
import json
import signal
import socket
import sys
from typing import Any

from tlsmc._tlsmc import ParameterError, StartupError, run_loop
from tlsmc.bridge import BridgeConfig, BridgeResult, run_bridge
from tlsmc.links import Link, SerialLink, UdpLink, parse_udp_target
from tlsmc.target import int_arg, print_stdout

__all__ = ["add_bridge", "main_bridge"]


def add_bridge(sub: Any) -> None:
    """Registers ``tlsmc bridge`` (for :data:`tlsmc.cli.SUBCOMMANDS`)."""
    d = BridgeConfig()
    p = sub.add_parser(
        "bridge",
        help="run a controller at 1 kHz from Python against a target over UDP or a serial line",
        description="The Python bridge: runs one of the four controllers (experiment's joint-1 parameters) at "
        "1 kHz against a target (e.g. `tlsmc target`) and prints its JSON report: cycles, missed deadlines, "
        "period jitter, round trip, lost and invalid frames, watchdog trips, MA/RMS tracking error. Exit code 0 "
        "at the end of the run or on Ctrl-C/SIGTERM, 3 if the target went stale, 2 if it never answered, 4 if the "
        "target's watchdog was on for more than 5 % of the steps (it did not apply our commands).",
    )
    p.add_argument("--target", metavar="udp://HOST:PORT", help="the target's UDP address")
    p.add_argument("--bind", default="127.0.0.1:0", metavar="HOST:PORT", help="local UDP address (default 127.0.0.1:0)")
    p.add_argument("--serial", metavar="PATH", help="a serial device instead of UDP (needs tlsmc[serial])")
    p.add_argument("--baud", type=int_arg, default=921_600, help="serial baud rate (default 921600)")
    p.add_argument("--controller", default="proposed", help="proposed, rltde, mltde or pppd (default proposed)")
    p.add_argument(
        "--duration",
        type=float,
        default=d.duration,
        metavar="S",
        help="run length (s, default 10, at most 3600: every row is kept in memory)",
    )
    p.add_argument("--out", metavar="DIR", help="write DIR/report.json and DIR/samples.csv (every sample)")
    p.add_argument("--phase-us", type=float, default=d.phase_us, help="deadline after a state's arrival (µs)")
    p.add_argument("--spin-us", type=float, default=d.spin_us, help="spin before each deadline (µs)")
    p.add_argument(
        "--stale-periods",
        type=int_arg,
        default=d.stale_periods,
        help="periods without a state: target stale (1..100000)",
    )
    p.add_argument("--watchdog-us", type=int_arg, default=d.watchdog_us, help="watchdog timeout sent with commands")
    p.add_argument(
        "--startup-timeout", type=float, default=d.startup_timeout, help="wait for the first state (s, at most 3600)"
    )
    p.add_argument(
        "--engine",
        choices=("python", "rust"),
        default="python",
        help="which loop drives the link: this Python bridge (default) or tlsmc-rt's Rust loop; same report and log",
    )
    p.add_argument("--no-rt", action="store_true", help="do not ask for SCHED_FIFO and locked memory")
    p.add_argument("--priority", type=int_arg, default=80, help="SCHED_FIFO priority (default 80)")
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
    if (args.target is None) == (args.serial is None):
        print("tlsmc bridge: error: give one of --target udp://HOST:PORT or --serial PATH", file=sys.stderr)
        return 2
    if args.out:
        # Checked (made and probed for writing) before any work: a bad --out must not lose the run.
        from tlsmc.cli import output_dir

        output_dir(args.out)
    config = BridgeConfig(
        controller=args.controller,
        duration=args.duration,
        phase_us=args.phase_us,
        spin_us=args.spin_us,
        stale_periods=args.stale_periods,
        watchdog_us=args.watchdog_us,
        startup_timeout=args.startup_timeout,
    )
    if args.engine == "rust":
        return _report(args, _run_rust(args, config))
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
    return _report(args, result)


def _run_rust(args: Any, config: BridgeConfig) -> BridgeResult | int:
    """The same run by tlsmc-rt's Rust loop (its own thread, timing and I/O), through the bindings."""
    where: dict[str, Any]
    if args.target is not None:
        host, port = parse_udp_target(args.target)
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
    previous = signal.signal(signal.SIGTERM, _sigterm_as_interrupt)
    try:
        print(f"tlsmc bridge: {config.controller} on {where} (Rust loop)", file=sys.stderr, flush=True)
        report, log = run_loop(**where, **dataclasses.asdict(config), realtime=not args.no_rt, priority=args.priority)
    except (StartupError, OSError) as e:
        print(f"tlsmc bridge: error: {e}", file=sys.stderr)
        return 2
    finally:
        signal.signal(signal.SIGTERM, previous)
    return BridgeResult(report, log)


def _report(args: Any, result: BridgeResult | int) -> int:
    """Writes the files, prints the report; the exit code."""
    if isinstance(result, int):
        return result
    if args.out:
        result.save(args.out)
    print_stdout(json.dumps(result.report, indent=2))
    report = result.report
    if report["exit_reason"] == "stale_target":
        return 3
    if not report["in_control"]:
        print(
            f"tlsmc bridge: the target did not follow our run in {report['states_not_ours']} states of "
            f"{report['steps']} steps (its watchdog on in {report['watchdog_states']}): it did not apply "
            f"our commands ({report['in_control_rule']})",
            file=sys.stderr,
        )
        return 4
    return 0
