"""rosbag2 logs: a run written as a rosbag2 folder (``metadata.yaml`` + one MCAP file, ROS 2 message
definitions as ``ros2msg`` schemas, CDR messages) that ``ros2 bag info`` / ``ros2 bag play``,
Foxglove and PlotJuggler read. The writer is ``rosbags`` (its type store serialises the standard
messages); install it with ``pip install 'tlsmc[ros2]'``. ``import tlsmc`` does not import it.

Topics (docs/ros2.md): ``sensor_msgs/msg/JointState`` for joint states and the reference (the type
``joint_state_broadcaster`` publishes; the reference leaves ``velocity``/``effort`` empty),
``std_msgs/msg/Float64MultiArray`` for the efforts (the type ros2_control's effort controller
takes) and for the other per-joint signals (no standard stamped per-joint array exists; the bag's
log time is the sample time, and the layout's one dimension is labelled ``joint``).
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "BAG_VERSION",
    "LOOP_COUNTERS",
    "QOS",
    "BagData",
    "check_bag_path",
    "loop_bag_data",
    "write_bag",
    "write_loop_bag",
]

FloatArray = NDArray[np.float64]

#: rosbag2 metadata version written: 8 keeps ``offered_qos_profiles`` a YAML string (what Humble
#: and Iron parse); Jazzy reads 8 and 9.
BAG_VERSION: Final = 8

JOINT_STATE = "sensor_msgs/msg/JointState"
ARRAY = "std_msgs/msg/Float64MultiArray"


def _qos() -> Any:
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

    zero = QosTime(0, 0)  # rmw's "unspecified": no deadline, lifespan or lease
    return Qos(
        QosHistory.KEEP_LAST,
        10,
        QosReliability.RELIABLE,
        QosDurability.VOLATILE,
        zero,
        zero,
        QosLiveliness.AUTOMATIC,
        zero,
        False,
    )


#: The offered QoS recorded for every topic: rclcpp's default / SystemDefaultsQoS as
#: joint_state_broadcaster and the forward-command controllers use it (reliable, volatile, keep
#: last 10), so ``ros2 bag play`` offers what a ros2_control subscriber asks for.
QOS = "reliable, volatile, keep_last 10, automatic liveliness"


@dataclass
class BagData:
    """What one bag holds: sample times ``t`` (s, shape ``(n,)``) and per-joint arrays of shape
    ``(n, joints)``.

    ``joint_states``: topic -> (position, velocity or None, effort or None) as JointState;
    ``arrays``: topic -> values as Float64MultiArray (``/gains/<name>`` for each gain), its one
    layout dimension labelled ``joint``, or ``labels[topic]`` for a topic that is not per joint
    (any width; the label names its fields).
    """

    t: FloatArray
    joint_names: Sequence[str]
    joint_states: Mapping[str, tuple[FloatArray, FloatArray | None, FloatArray | None]]
    arrays: Mapping[str, FloatArray]
    custom_data: Mapping[str, str] = field(default_factory=dict)
    labels: Mapping[str, str] = field(default_factory=dict)

    def check(self) -> None:
        n = len(self.t)
        j = next(iter(self.joint_states.values()))[0].shape[-1] if self.joint_states else len(self.joint_names)
        if n == 0:
            raise ValueError("save_bag: the run has no samples: nothing to write")
        if not np.all(np.isfinite(self.t)) or np.any(np.diff(self.t) < 0):
            raise ValueError("save_bag: sample times `t` must be finite and non-decreasing")
        if (
            len(self.joint_names) != j
            or len(set(self.joint_names)) != j
            or any(not isinstance(s, str) or not s for s in self.joint_names)
        ):
            raise ValueError(
                f"save_bag: `joint_names` = {list(self.joint_names)!r}: must be {j} distinct non-empty names"
            )
        shapes = [(t, a.shape, (n, a.shape[-1] if t in self.labels else j)) for t, a in self.arrays.items()]
        for topic, parts in self.joint_states.items():
            shapes += [(topic, a.shape, (n, j)) for a in parts if a is not None]
        for topic, got, want in shapes:
            if got != want:
                raise ValueError(f"save_bag: topic {topic}: shape {got}, expected {want}")


def check_bag_path(path: str | os.PathLike[str], name: str = "save_bag: `path`") -> Path:
    """Checks, changing nothing, that ``path`` can become a bag folder: absent (not below a file)
    or an empty folder. Raises one line starting with ``name`` otherwise."""
    p = Path(path)
    shown = f"{name} = {os.fspath(path)!r}"
    if p.exists() and not p.is_dir():
        raise FileExistsError(f"{shown} is a file: a bag is a folder; give a new one")
    if p.is_dir() and any(p.iterdir()):
        raise FileExistsError(f"{shown} is a folder that is not empty: give a new or empty one")
    for parent in p.parents:
        if parent.exists():
            if not parent.is_dir():
                raise NotADirectoryError(f"{shown} lies below {os.fspath(parent)!r}, which is a file")
            break
    return p


def prepare_dir(path: str | os.PathLike[str]) -> Path:
    """The bag folder ``path`` checked (:func:`check_bag_path`), its parents made, an empty folder
    removed (the writer makes it again)."""
    p = check_bag_path(path)
    if p.is_dir():
        p.rmdir()
    p.parent.mkdir(parents=True, exist_ok=True)
    return p


def _stamp(ns: int) -> tuple[int, int]:
    return ns // 1_000_000_000, ns % 1_000_000_000


def write_bag(path: str | os.PathLike[str], data: BagData) -> Path:
    """Writes ``data`` as a rosbag2 folder at ``path`` (MCAP storage, CDR, metadata version
    :data:`BAG_VERSION`): one message per sample and topic, logged at the sample time; JointState
    headers carry the same stamp. Returns the folder.

    Raises
    ------
    ImportError
        If ``rosbags`` is not installed.
    FileExistsError, NotADirectoryError, ValueError
        A ``path`` that is a file, a non-empty folder or below a file; arrays of the wrong shape.
    """
    try:
        from rosbags.rosbag2 import StoragePlugin, Writer
        from rosbags.typesys import Stores, get_typestore
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError("save_bag needs the optional `rosbags` package: pip install 'tlsmc[ros2]'") from e
    data.check()
    bag = prepare_dir(path)
    store = get_typestore(Stores.ROS2_JAZZY)
    types: Any = store.types
    time_t, header_t, joint_state_t = (
        types["builtin_interfaces/msg/Time"],
        types["std_msgs/msg/Header"],
        types[JOINT_STATE],
    )
    array_t, layout_t, dim_t = (
        types[ARRAY],
        types["std_msgs/msg/MultiArrayLayout"],
        types["std_msgs/msg/MultiArrayDimension"],
    )
    names = list(data.joint_names)
    layouts = {
        topic: layout_t(
            dim=[dim_t(label=data.labels.get(topic, "joint"), size=a.shape[1], stride=a.shape[1])], data_offset=0
        )
        for topic, a in data.arrays.items()
    }
    empty = np.empty(0, dtype=np.float64)
    stamps = [round(float(t) * 1e9) for t in data.t]
    if stamps and stamps[0] < 0:
        raise ValueError("save_bag: sample times `t` must not be negative (a bag's stamps are unsigned)")
    qos = [_qos()]
    with Writer(bag, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP) as w:
        for key, value in data.custom_data.items():
            w.set_custom_data(key, value)
        conns = {}
        for topic in data.joint_states:
            conns[topic] = w.add_connection(topic, JOINT_STATE, typestore=store, offered_qos_profiles=qos)
        for topic in data.arrays:
            conns[topic] = w.add_connection(topic, ARRAY, typestore=store, offered_qos_profiles=qos)
        js = {
            topic: [np.ascontiguousarray(a, dtype=np.float64) if a is not None else None for a in parts]
            for topic, parts in data.joint_states.items()
        }
        arr = {topic: np.ascontiguousarray(a, dtype=np.float64) for topic, a in data.arrays.items()}
        for k, ns in enumerate(stamps):
            sec, nsec = _stamp(ns)
            header = header_t(stamp=time_t(sec=sec, nanosec=nsec), frame_id="")
            for topic, parts in js.items():
                pos, vel, eff = (a[k] if a is not None else empty for a in parts)
                msg = joint_state_t(header=header, name=names, position=pos, velocity=vel, effort=eff)
                w.write(conns[topic], ns, store.serialize_cdr(msg, JOINT_STATE))
            for topic, a in arr.items():
                w.write(conns[topic], ns, store.serialize_cdr(array_t(layout=layouts[topic], data=a[k]), ARRAY))
    return bag


#: The loop log's columns that are not per joint, on ``/loop/counters`` in this order.
LOOP_COUNTERS: tuple[str, ...] = ("state_seq", "cycle", "status", "arrival_vs_deadline_us", "rtt_us")


def loop_bag_data(log: FloatArray, report: Mapping[str, Any], joint_names: Sequence[str] | None = None) -> BagData:
    """A real-time loop's log (rows of ``_tlsmc.log_columns(joints)``, the report's ``joints``) as a
    bag: ``/joint_states`` (``theta``, ``theta_dot``, ``tau_applied``: what the robot reports),
    ``/reference`` (``theta_d``), ``/effort_controller/commands`` (``tau_cmd``),
    ``/tracking_error`` (``e_deg`` in rad), ``/sliding``, ``/tde``, ``/gains/<name>`` (the report's
    ``log.gains``) and ``/loop/counters`` (:data:`LOOP_COUNTERS`; an empty value is NaN)."""
    from tlsmc import _tlsmc

    joints = int(report.get("joints", 1))
    columns = _tlsmc.log_columns(joints)
    log = np.asarray(log, dtype=np.float64)
    if log.ndim != 2 or log.shape[1] != len(columns):
        raise ValueError(
            f"save_bag: the log has shape {log.shape}, expected (steps, {len(columns)}) for {joints} joints"
        )

    def per_joint(name: str) -> FloatArray:
        idx = [columns.index(name if joints == 1 else f"{name}_{j + 1}") for j in range(joints)]
        return log[:, idx]

    gains = list(report.get("log", {}).get("gains", []))
    arrays = {
        "/effort_controller/commands": per_joint("tau_cmd"),
        "/tracking_error": np.deg2rad(per_joint("e_deg")),
        "/sliding": per_joint("s"),
        "/tde": per_joint("tde"),
        **{f"/gains/{g}": per_joint(f"gain{i + 1}") for i, g in enumerate(gains)},
        "/loop/counters": log[:, [columns.index(c) for c in LOOP_COUNTERS]],
    }
    custom = {
        "controller": str(report.get("controller", "")),
        "scenario": str(report.get("scenario") or ""),
        "joints": str(joints),
        "gains": ",".join(gains),
        "counters": ",".join(LOOP_COUNTERS),
        "controller_params": json.dumps(report.get("controller_params")),
    }
    names = list(joint_names) if joint_names is not None else [f"joint_{j + 1}" for j in range(joints)]
    return BagData(
        t=log[:, columns.index("t")],
        joint_names=names,
        joint_states={
            "/joint_states": (per_joint("theta"), per_joint("theta_dot"), per_joint("tau_applied")),
            "/reference": (per_joint("theta_d"), None, None),
        },
        arrays=arrays,
        custom_data=custom,
        labels={"/loop/counters": ",".join(LOOP_COUNTERS)},
    )


def write_loop_bag(path: str | os.PathLike[str], log: FloatArray, report: Mapping[str, Any]) -> Path:
    """``tlsmc bridge --bag DIR``: the loop's log and report as a bag (:func:`loop_bag_data`)."""
    return write_bag(path, loop_bag_data(log, report))
