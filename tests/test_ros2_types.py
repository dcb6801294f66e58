"""The ROS 2 link's message types (tlsmc.rt.ros2, written from ROS 2's definitions for Cyclone DDS):
their CDR bytes equal rosbags' serialisation of the same messages, and each decodes what rosbags
encodes; the DDS type names are ROS 2's (`pkg::msg::dds_::Type_`)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as hs

pytest.importorskip("cyclonedds")
typesys = pytest.importorskip("rosbags.typesys")

from tlsmc.rt import ros2  # noqa: E402  (after the skips: needs cyclonedds)

STORE = typesys.get_typestore(typesys.Stores.ROS2_HUMBLE)
T = STORE.types

floats = hs.lists(hs.floats(allow_nan=False), max_size=9)
names = hs.lists(hs.text(hs.characters(codec="utf-8", exclude_characters="\x00"), max_size=12), max_size=9)


def rosbags_joint_state(sec, nanosec, frame, name, pos, vel, eff):
    header = T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec), frame_id=frame)
    arr = [np.array(v, dtype=np.float64) for v in (pos, vel, eff)]
    return T["sensor_msgs/msg/JointState"](header=header, name=name, position=arr[0], velocity=arr[1], effort=arr[2])


@settings(max_examples=200, deadline=None)
@given(
    sec=hs.integers(-(2**31), 2**31 - 1),
    nanosec=hs.integers(0, 2**32 - 1),
    frame=hs.text(hs.characters(codec="utf-8", exclude_characters="\x00"), max_size=8),
    name=names,
    pos=floats,
    vel=floats,
    eff=floats,
)
def test_joint_state_bytes_are_rosbags(sec, nanosec, frame, name, pos, vel, eff):
    ours = ros2.JointState(ros2.Header(ros2.Time(sec, nanosec), frame), name, pos, vel, eff)
    theirs = bytes(
        STORE.serialize_cdr(rosbags_joint_state(sec, nanosec, frame, name, pos, vel, eff), "sensor_msgs/msg/JointState")
    )
    assert ours.serialize() == theirs
    back = ros2.JointState.deserialize(theirs)
    assert back == ours


@settings(max_examples=200, deadline=None)
@given(
    data=floats,
    label=hs.text(hs.characters(codec="utf-8", exclude_characters="\x00"), max_size=8),
    offset=hs.integers(0, 2**32 - 1),
)
def test_float64_multi_array_bytes_are_rosbags(data, label, offset):
    dim = ros2.MultiArrayDimension(label, len(data), len(data))
    ours = ros2.Float64MultiArray(ros2.MultiArrayLayout([dim], offset), data)
    layout = T["std_msgs/msg/MultiArrayLayout"](
        dim=[T["std_msgs/msg/MultiArrayDimension"](label=label, size=len(data), stride=len(data))], data_offset=offset
    )
    msg = T["std_msgs/msg/Float64MultiArray"](layout=layout, data=np.array(data, dtype=np.float64))
    theirs = bytes(STORE.serialize_cdr(msg, "std_msgs/msg/Float64MultiArray"))
    assert ours.serialize() == theirs
    assert ros2.Float64MultiArray.deserialize(theirs) == ours


def test_dds_names_are_ros2s():
    assert ros2.JointState.__idl_typename__ == "sensor_msgs::msg::dds_::JointState_"
    assert ros2.Float64MultiArray.__idl_typename__ == "std_msgs::msg::dds_::Float64MultiArray_"
    assert ros2.STATES_TOPIC == "rt/joint_states"
    assert ros2.COMMANDS_TOPIC == "rt/effort_controller/commands"
