"""``tlsmc bridge --ros2``: the bridge's loop (its scenario, controller, duration, outputs) run on
ROS 2 topics through :func:`tlsmc.rt.ros2.run_link` instead of a UDP or serial target (docs/ros2.md).
The flags live here; bridge_cli.py only registers them and hands the run over."""

from __future__ import annotations

import dataclasses
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from tlsmc import _tlsmc
from tlsmc.rt.sigterm import sigterm_as_interrupt

__all__ = ["add_ros2_options", "joint_names", "main_ros2"]


def add_ros2_options(p: Any) -> None:
    g = p.add_argument_group("ROS 2 (tlsmc[ros2]; docs/ros2.md)")
    g.add_argument(
        "--ros2",
        action="store_true",
        help="run on ROS 2 topics (JointState in, Float64MultiArray efforts out; Cyclone DDS) instead of "
        "--udp/--serial; ROS_DOMAIN_ID is read",
    )
    g.add_argument("--ros2-states", default="/joint_states", metavar="TOPIC", help="(default: %(default)s)")
    g.add_argument(
        "--ros2-commands", default="/effort_controller/commands", metavar="TOPIC", help="(default: %(default)s)"
    )
    g.add_argument(
        "--ros2-joints",
        metavar="NAMES",
        help="comma-separated joint names in the scenario's order (default: the model's, else joint_1,...)",
    )
    g.add_argument(
        "--ros2-stale-ms",
        type=float,
        default=50.0,
        metavar="MS",
        help="end the run when no joint state came for this long (default: %(default)s)",
    )
    g.add_argument(
        "--ros2-open-discovery",
        action="store_true",
        help="discover peers beyond this host (Cyclone's own configuration); default: this host only",
    )


def _wire(flag: str, topic: str) -> str:
    """A ROS 2 topic's DDS name (rmw's ``rt/`` prefix)."""
    if not topic.startswith("/") or topic == "/" or "//" in topic:
        raise _tlsmc.ParameterError(f"{flag} = {topic!r}: a ROS 2 topic must be absolute, like /joint_states")
    return "rt" + topic


def joint_names(scenario: Any, joints: int, given: str | None) -> list[str]:
    """``--ros2-joints`` split, else the scenario's model's joint names (a URDF plant), else
    ``joint_1``…; refused in one line unless one distinct name per joint."""
    if given:
        names = [n.strip() for n in given.split(",")]
    else:
        names = [f"joint_{j + 1}" for j in range(joints)]
        plant = scenario.to_dict().get("plant", {}) if hasattr(scenario, "to_dict") else {}
        if plant.get("model") == "urdf":
            kw = {k: plant[k] for k in ("base", "tip", "locked") if k in plant}
            names = list(_tlsmc.Arm.from_urdf(plant["path"], **kw).joint_names)
    if len(names) != joints or len(set(names)) != joints or not all(names):
        raise _tlsmc.ParameterError(f"--ros2-joints = {given!r}: must name each of the {joints} joints once")
    return names


def main_ros2(args: Any, outputs: Callable[[Any], dict[str, Path]], report: Callable[..., int]) -> int:
    """Runs the bridge's configuration on ROS 2; the exit code (the bridge's)."""
    try:
        from tlsmc.rt.ros2 import run_link
    except ImportError:
        print(
            "tlsmc bridge: error: --ros2 needs the optional `cyclonedds` package: pip install 'tlsmc[ros2]'",
            file=sys.stderr,
        )
        return 2
    from tlsmc.rt.bridge import BridgeConfig, BridgeResult

    files = outputs(args)
    fields = {f.name: getattr(args, f.name) for f in dataclasses.fields(BridgeConfig)}
    config = BridgeConfig(**{**fields, "params": tuple(fields["params"])})
    states, commands = _wire("--ros2-states", args.ros2_states), _wire("--ros2-commands", args.ros2_commands)
    if not args.ros2_stale_ms > 0:
        raise _tlsmc.ParameterError(f"--ros2-stale-ms = {args.ros2_stale_ms}: must be > 0")
    scenario = config.loop_kwargs()["scenario"]
    state = config.loop_state(link=f"ros2 {args.ros2_states} -> {args.ros2_commands}")
    names = joint_names(scenario, state.joints, args.ros2_joints)
    print(
        f"tlsmc bridge: {config.controller} on ROS 2 {args.ros2_states} -> {args.ros2_commands}",
        file=sys.stderr,
        flush=True,
    )
    with sigterm_as_interrupt():
        rep = run_link(
            state,
            names,
            states_topic=states,
            commands_topic=commands,
            stale_s=args.ros2_stale_ms / 1000.0,
            localhost_only=not args.ros2_open_discovery,
        )
    return report(files, BridgeResult(rep, state.log()))
