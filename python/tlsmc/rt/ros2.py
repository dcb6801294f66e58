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

import os
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import float64, int32, sequence, uint32

__all__ = [
    "COMMANDS_TOPIC",
    "LOCALHOST_CONFIG",
    "STATES_TOPIC",
    "Float64MultiArray",
    "Header",
    "JointState",
    "MultiArrayDimension",
    "MultiArrayLayout",
    "Time",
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


#: Cyclone DDS configuration for discovery on this host only (the loopback interface; ROS 2's
#: ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` in spirit). ``localhost_only=False`` leaves Cyclone's
#: own configuration (``CYCLONEDDS_URI``) in charge.
LOCALHOST_CONFIG = (
    "<CycloneDDS><Domain Id='any'><General><Interfaces><NetworkInterface name='lo'/></Interfaces>"
    "</General></Domain></CycloneDDS>"
)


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
    startup_s: float = 10.0,
    localhost_only: bool = True,
) -> dict[str, Any]:
    """Runs ``state`` (a :class:`tlsmc._tlsmc.LoopState` over ``len(joint_names)`` joints) on ROS 2
    topics: each JointState taken (the newest) is one ``on_sample``, its joints picked by name in
    ``joint_names``' order, and ``torque()`` is published at once as Float64MultiArray. The robot
    is the clock: a state's index is its header stamp over Ts from the first (states skipped count
    as lost; a stamp not after the previous one ends the run, rule ``stamp``). Ends when the run is
    complete, on Ctrl-C (``signal``), when no state came for ``stale_s`` after the first
    (``link_stop`` rule ``stale``) or within ``startup_s`` (``no_state``), or when a state lacks a
    joint (``joint_names``). Zero efforts are published on every exit (forward-command controllers
    hold the last command). ``domain_id``: ``ROS_DOMAIN_ID`` when None. Returns the report (role ``ros2``)."""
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
    domain = Domain(domain_id, LOCALHOST_CONFIG) if localhost_only else None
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
            lost = 0 if k == 0 else index - previous - 1
            state.on_sample(index, time.monotonic_ns(), q, theta_dot=dq, tau=tau, lost=lost)
            previous = index
            k += 1
            last = now
            writer.write(_efforts(state.torque()))
            state.on_torque_sent(True)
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
    return report
