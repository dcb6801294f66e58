# mypy: disable-error-code="type-arg,assignment"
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

from dataclasses import dataclass, field

from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import float64, int32, sequence, uint32

__all__ = [
    "COMMANDS_TOPIC",
    "STATES_TOPIC",
    "Float64MultiArray",
    "Header",
    "JointState",
    "MultiArrayDimension",
    "MultiArrayLayout",
    "Time",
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
