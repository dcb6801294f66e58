# mypy: disable-error-code="type-arg,assignment,arg-type"
# (cyclonedds reads its IDL types from these annotations: `sequence[float64]` is its idiom, not typing's.)
"""The ROS 2 link (issue 18, first part): ROS 2's wire names and message types for Eclipse Cyclone
DDS (``pip install 'tlsmc[ros2]'``), and a loop that runs a :class:`tlsmc._tlsmc.LoopState` on
``rt/joint_states`` (``sensor_msgs::msg::dds_::JointState_``) in and
``rt/effort_controller/commands`` (``std_msgs::msg::dds_::Float64MultiArray_``) out — what
ros2_control's ``joint_state_broadcaster`` and ``effort_controllers/JointGroupEffortController``
speak. ``import tlsmc`` does not import this module or ``cyclonedds``.

The types are written from ROS 2's message definitions; tests/test_ros2_types.py checks their CDR
bytes against rosbags' serialisation of the same messages.
"""

import math
import os
import re
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import float64, int32, sequence, uint32

__all__ = [
    "COMMANDS_TOPIC",
    "DISCOVERY_RANGES",
    "STATES_TOPIC",
    "Float64MultiArray",
    "Header",
    "JointState",
    "MultiArrayDimension",
    "MultiArrayLayout",
    "Time",
    "discovery_config",
    "run_link",
]

#: ROS 2 topic ``/joint_states`` on the wire (rmw's ``rt/`` prefix for topics).
STATES_TOPIC = "rt/joint_states"
#: ROS 2 topic ``/effort_controller/commands`` on the wire.
COMMANDS_TOPIC = "rt/effort_controller/commands"


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32 = 0
    nanosec: uint32 = 0


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time = field(default_factory=Time)
    frame_id: str = ""


@dataclass
class JointState(IdlStruct, typename="sensor_msgs::msg::dds_::JointState_"):
    header: Header = field(default_factory=Header)
    name: sequence[str] = field(default_factory=list)
    position: sequence[float64] = field(default_factory=list)
    velocity: sequence[float64] = field(default_factory=list)
    effort: sequence[float64] = field(default_factory=list)


@dataclass
class MultiArrayDimension(IdlStruct, typename="std_msgs::msg::dds_::MultiArrayDimension_"):
    label: str = ""
    size: uint32 = 0
    stride: uint32 = 0


@dataclass
class MultiArrayLayout(IdlStruct, typename="std_msgs::msg::dds_::MultiArrayLayout_"):
    dim: sequence[MultiArrayDimension] = field(default_factory=list)
    data_offset: uint32 = 0


@dataclass
class Float64MultiArray(IdlStruct, typename="std_msgs::msg::dds_::Float64MultiArray_"):
    layout: MultiArrayLayout = field(default_factory=MultiArrayLayout)
    data: sequence[float64] = field(default_factory=list)


#: ``ROS_AUTOMATIC_DISCOVERY_RANGE``'s values (ROS 2 Iron and later), ours first: LOCALHOST is
#: the default here (ROS 2's own is SUBNET).
DISCOVERY_RANGES = ("LOCALHOST", "SUBNET", "OFF", "SYSTEM_DEFAULT")
# A peer as ROS_STATIC_PEERS names one: an address or host name (nothing XML could read as markup).
_PEER = re.compile(r"[A-Za-z0-9][A-Za-z0-9.:_-]*")


def discovery_config(range_: str | None = None, static_peers: str | None = None) -> str | None:
    """The Cyclone DDS configuration a ROS 2 node on rmw_cyclonedds_cpp (Jazzy) makes of its
    discovery range and static peers, read as ROS 2 reads them: ``range_`` (``None``:
    ``ROS_AUTOMATIC_DISCOVERY_RANGE``; unset or empty: LOCALHOST, as ROS 2's own default) and
    ``static_peers`` (``None``: ``ROS_STATIC_PEERS``, addresses or host names separated by ``;``):

    - LOCALHOST: no multicast; this host (``localhost``) and the static peers by unicast;
    - SUBNET: multicast as Cyclone configures it, and the static peers by unicast;
    - OFF: no discovery at all, not even on this host (a domain tag of this process's own);
      static peers ignored;
    - SYSTEM_DEFAULT: Cyclone's own configuration, static peers ignored.

    ``CYCLONEDDS_URI``, when set, follows (as rmw_cyclonedds_cpp appends it). ``None``: nothing to
    change. A value outside these is a :class:`tlsmc.ParameterError` naming the variable."""
    if range_ is None:
        range_ = os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "")
    if static_peers is None:
        static_peers = os.environ.get("ROS_STATIC_PEERS", "")
    key = range_.strip().upper() or "LOCALHOST"
    if key not in DISCOVERY_RANGES:
        from tlsmc._tlsmc import ParameterError

        rule = f"must be one of {', '.join(DISCOVERY_RANGES)}"
        raise ParameterError(f"ROS_AUTOMATIC_DISCOVERY_RANGE = {range_!r}: {rule}")
    peers = [p.strip() for p in static_peers.split(";") if p.strip()]
    bad = [p for p in peers if not _PEER.fullmatch(p)]
    if bad:
        from tlsmc._tlsmc import ParameterError

        raise ParameterError(f"ROS_STATIC_PEERS = {static_peers!r}: {bad[0]!r} is not an address or host name")
    if key == "SYSTEM_DEFAULT":
        return None
    parts = ["<CycloneDDS><Domain Id='any'>"]
    if key in ("LOCALHOST", "OFF"):
        parts.append("<General><AllowMulticast>false</AllowMulticast></General>")
    if key == "OFF":
        # A tag no other process has: nobody is discovered (rmw_cyclonedds_cpp's way).
        parts.append(f"<Discovery><ParticipantIndex>none</ParticipantIndex><Tag>ros_discovery_off_{os.getpid()}</Tag>")
    else:
        # Unicast discovery needs each participant on a port its peers can guess: an index.
        parts.append(
            "<Discovery><ParticipantIndex>auto</ParticipantIndex><MaxAutoParticipantIndex>32</MaxAutoParticipantIndex>"
        )
        listed = (["localhost"] if key == "LOCALHOST" else []) + peers
        if listed:
            parts.append("<Peers>" + "".join(f"<Peer address='{p}'/>" for p in listed) + "</Peers>")
    parts.append("</Discovery></Domain></CycloneDDS>")
    uri = os.environ.get("CYCLONEDDS_URI", "")
    return "".join(parts) + (f",{uri}" if uri else "")


def _qos() -> Any:
    from cyclonedds.core import Policy, Qos
    from cyclonedds.util import duration

    # rclcpp's default / SystemDefaultsQoS as ros2_control uses it: reliable, volatile, keep last 10.
    return Qos(
        Policy.Reliability.Reliable(duration(milliseconds=100)),
        Policy.Durability.Volatile,
        Policy.History.KeepLast(10),
    )


def _efforts(values: Sequence[float]) -> Float64MultiArray:
    n = len(values)
    return Float64MultiArray(MultiArrayLayout([MultiArrayDimension("joint", n, n)], 0), [float(v) for v in values])


def run_link(
    state: Any,
    joint_names: Sequence[str],
    *,
    domain_id: int | None = None,
    states_topic: str = STATES_TOPIC,
    commands_topic: str = COMMANDS_TOPIC,
    stale_s: float = 0.05,
    stamp_age_s: float | None = 0.1,
    startup_s: float = 10.0,
    discovery: str | None = None,
    static_peers: str | None = None,
    live: Any = None,
) -> dict[str, Any]:
    """Runs ``state`` (a :class:`tlsmc._tlsmc.LoopState` over ``len(joint_names)`` joints) on ROS 2
    topics: each JointState taken (the newest) is one ``on_sample``, its joints picked by name in
    ``joint_names``' order, and ``torque()`` is published at once as Float64MultiArray. The robot
    is the clock: a state's index is its header stamp over Ts from the first (states skipped count
    as lost; a stamp not after the previous one ends the run, rule ``stamp``). Ends when the run is
    complete, on Ctrl-C (``signal``), when no state came for ``stale_s`` after the first
    (``link_stop`` rule ``stale``) or within ``startup_s`` (``no_state``), or when a state lacks a
    joint (``joint_names``), or when a state's stamp is more than ``stamp_age_s`` old by the robot's
    clock (``stamp_age``; ``None``: not checked; see :class:`_StampAge`). Zero efforts are published
    on every exit (forward-command controllers hold the last command). ``domain_id``:
    ``ROS_DOMAIN_ID`` when None; ``discovery``, ``static_peers``: :func:`discovery_config`'s (None:
    the environment's). ``live``: a :class:`tlsmc.rt.live.LiveView` handed each step's row. Returns
    the report (role ``ros2``; its ``ros2`` section: the discovery range and the oldest stamp seen)."""
    from cyclonedds.core import InstanceState, ReadCondition, SampleState, ViewState, WaitSet
    from cyclonedds.domain import Domain, DomainParticipant
    from cyclonedds.pub import DataWriter
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic
    from cyclonedds.util import duration

    if domain_id is None:
        # ROS 2's own variable, as every node reads it (0 when unset).
        text = os.environ.get("ROS_DOMAIN_ID", "0") or "0"
        if not text.isdigit() or not 0 <= int(text) <= 232:
            raise ValueError(f"run_link: ROS_DOMAIN_ID = {text!r}: must be an integer 0..232")
        domain_id = int(text)
    names = list(joint_names)
    if len(names) != state.joints:
        raise ValueError(f"run_link: `joint_names` has {len(names)} names for a loop over {state.joints} joints")
    if stamp_age_s is not None and not stamp_age_s > 0:
        raise ValueError(f"run_link: `stamp_age_s` = {stamp_age_s}: must be > 0 (or None: not checked)")
    config = discovery_config(discovery, static_peers)
    domain = Domain(domain_id, config) if config is not None else None
    ages = _StampAge()
    dp = DomainParticipant(domain_id)
    qos = _qos()
    reader = DataReader(dp, Topic(dp, states_topic, JointState), qos=qos)
    writer = DataWriter(dp, Topic(dp, commands_topic, Float64MultiArray), qos=qos)
    waitset = WaitSet(dp)
    waitset.attach(ReadCondition(reader, SampleState.NotRead | ViewState.Any | InstanceState.Any))
    order: list[int] | None = None
    k, previous, first_ns, ts_ns = 0, 0, None, 1_000_000  # the loop's Ts (LoopPlan refuses any other)
    started = last = time.monotonic()
    try:
        while not state.complete:
            waitset.wait(duration(milliseconds=10))
            samples = [s for s in reader.take(N=64) if isinstance(s, JointState)]  # not a disposal note
            now = time.monotonic()
            if not samples:
                if k == 0 and now - started > startup_s:
                    state.stop_by_link("no_state", f"no JointState on {states_topic} within {startup_s} s")
                    break
                if k > 0 and now - last > stale_s:
                    state.stop_by_link("stale", f"no JointState on {states_topic} for {now - last:.3f} s")
                    break
                continue
            msg: Any = samples[-1]
            if order is None:
                missing = [n for n in names if n not in msg.name]
                if missing:
                    state.stop_by_link("joint_names", f"{states_topic} has no joint {', '.join(missing)}")
                    break
                order = [list(msg.name).index(n) for n in names]
            q = [msg.position[i] for i in order]
            dq = [msg.velocity[i] for i in order] if len(msg.velocity) == len(msg.name) else None
            tau = [msg.effort[i] for i in order] if len(msg.effort) == len(msg.name) else None
            # The robot is the clock: the sample's index from its stamp (t = index * ts), so states
            # that came together or never count as lost rather than slowing the loop's time.
            stamp_ns = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
            first_ns = stamp_ns if first_ns is None else first_ns
            index = round((stamp_ns - first_ns) / ts_ns)
            if k > 0 and index <= previous:
                state.stop_by_link("stamp", f"{states_topic}: stamp {stamp_ns} ns not after the previous state's")
                break
            age = ages.age(time.monotonic_ns(), stamp_ns)
            if stamp_age_s is not None and age > stamp_age_s:
                state.stop_by_link(
                    "stamp_age",
                    f"{states_topic}: a state {age * 1e3:.1f} ms old by the robot's clock "
                    f"(limit {stamp_age_s * 1e3:g} ms)",
                )
                break
            lost = 0 if k == 0 else index - previous - 1
            state.on_sample(index, time.monotonic_ns(), q, theta_dot=dq, tau=tau, lost=lost)
            previous = index
            k += 1
            last = now
            writer.write(_efforts(state.torque()))
            state.on_torque_sent(True)
            if live is not None:  # after the publish: the view never delays a command
                live.tick(state)
    except KeyboardInterrupt:
        state.stop_by_signal()
    finally:
        # The forward-command controller holds the last command: zero it on every exit.
        ok = True
        try:
            writer.write(_efforts([0.0] * len(names)))
        except Exception:  # a DDS error: counted (zero_commands_sent), the loop is ending anyway
            ok = False
        state.on_zero_torque(ok)
        del domain
    report: dict[str, Any] = state.report("ros2")
    report["ros2"] = {
        "discovery": (discovery or os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "") or "LOCALHOST").upper(),
        "cyclone_config": config,
        "stamp_age_max_ms": ages.max_s * 1e3,
        "stamp_age_limit_ms": None if stamp_age_s is None else stamp_age_s * 1e3,
    }
    return report


class _StampAge:
    """A state's age by the robot's clock, as its stamps show it. The robot's clock and ours differ
    by an unknown offset (two hosts) and drift apart by parts per million: arrival (our monotonic
    clock) minus stamp is that offset plus this state's delay, and its least over the last
    :data:`WINDOW_S` to 2 x :data:`WINDOW_S` (two windows, rotated) is the offset plus the least
    recent delay. A state's age is how much later than that it came: 0 for the promptest, the
    extra delay for one held up, and growing for states whose stamps fall behind. Drift of d ppm
    adds at most 2 x WINDOW_S x d (20 µs at 10 ppm). It assumes the stamps advance at the real rate
    (a robot's clock; a simulator at real-time factor 1); a slower simulation ages (docs/ros2.md)."""

    WINDOW_S = 1.0

    def __init__(self) -> None:
        self.previous = self.current = math.inf
        self.rotated_at: int | None = None
        self.max_s = 0.0

    def age(self, arrival_ns: int, stamp_ns: int) -> float:
        d = arrival_ns - stamp_ns
        if self.rotated_at is None:
            self.rotated_at = arrival_ns
        elif arrival_ns - self.rotated_at > self.WINDOW_S * 1e9:
            self.previous, self.current, self.rotated_at = self.current, math.inf, arrival_ns
        self.current = min(self.current, d)
        age = (d - min(self.previous, self.current)) / 1e9
        self.max_s = max(self.max_s, age)
        return age
