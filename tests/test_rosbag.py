"""rosbag2 logs (tlsmc.rosbag, Result.save_bag): the folder read back message for message by two
independent readers, `rosbags` (its type store decodes the standard ROS 2 types) and `mcap` with
`mcap-ros2-support` (decodes from the ros2msg schemas in the file); metadata.yaml as rosbag2's
`ros2 bag info` reads it; bad paths refused in one line."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

import tlsmc
import tlsmc.rosbag

rosbags_rosbag2 = pytest.importorskip("rosbags.rosbag2")
rosbags_typesys = pytest.importorskip("rosbags.typesys")
mcap_ros2_reader = pytest.importorskip("mcap_ros2.reader")
yaml = pytest.importorskip("ruamel.yaml")  # a dependency of rosbags


@pytest.fixture(scope="module")
def result() -> tlsmc.Result:
    return tlsmc.builtin("sim2").run("Proposed")


@pytest.fixture(scope="module")
def bag(result, tmp_path_factory):
    path = tmp_path_factory.mktemp("bags") / "sim2"
    result.save_bag(path, joint_names=["shoulder", "elbow"])
    return path


def expected(result: tlsmc.Result) -> tuple[dict[str, tuple], dict[str, np.ndarray]]:
    states = {
        "/joint_states": (result.theta, result.theta_dot, result.tau),
        "/joint_states_measured": (result.theta_measured, result.theta_dot_measured, None),
        "/reference": (result.theta_d, None, None),
    }
    arrays = {
        "/effort_controller/commands": result.tau,
        "/tracking_error": result.e,
        "/disturbance": result.tau_d,
        "/sliding": result.s,
        "/tde": result.tde,
        **{f"/gains/{g}": v for g, v in result.gains.items()},
    }
    return states, arrays


def test_rosbags_reads_every_message(result, bag):
    states, arrays = expected(result)
    store = rosbags_typesys.get_typestore(rosbags_typesys.Stores.ROS2_HUMBLE)
    stamps = np.round(result.t * 1e9).astype(np.int64)
    with rosbags_rosbag2.Reader(bag) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        assert types == {
            **dict.fromkeys(states, "sensor_msgs/msg/JointState"),
            **dict.fromkeys(arrays, "std_msgs/msg/Float64MultiArray"),
        }
        assert reader.message_count == len(result) * len(types)
        got: dict[str, list] = {t: [] for t in types}
        times: dict[str, list[int]] = {t: [] for t in types}
        for conn, ts, raw in reader.messages():
            # Decoded by a type store of another distribution than the writer's: same definitions.
            got[conn.topic].append(store.deserialize_cdr(raw, conn.msgtype))
            times[conn.topic].append(ts)
    for topic in types:
        assert len(got[topic]) == len(result), topic
        np.testing.assert_array_equal(times[topic], stamps, err_msg=topic)
    for topic, parts in states.items():
        msgs = got[topic]
        assert all(m.name == ["shoulder", "elbow"] for m in msgs)
        np.testing.assert_array_equal([m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in msgs], stamps)
        for field, want in zip(("position", "velocity", "effort"), parts, strict=True):
            values = [getattr(m, field) for m in msgs]
            if want is None:
                assert all(len(v) == 0 for v in values), (topic, field)
            else:
                np.testing.assert_array_equal(np.array(values), want, err_msg=f"{topic} {field}")
    for topic, want in arrays.items():
        msgs = got[topic]
        dims = {(d.label, d.size, d.stride) for m in msgs for d in m.layout.dim}
        assert dims == {("joint", 2, 2)}, topic
        np.testing.assert_array_equal(np.array([m.data for m in msgs]), want, err_msg=topic)


def test_mcap_ros2_reads_every_message(result, bag):
    states, arrays = expected(result)
    files = list(bag.glob("*.mcap"))
    assert len(files) == 1
    got: dict[str, list] = {}
    from mcap.reader import make_reader

    with files[0].open("rb") as f:
        summary = make_reader(f).get_summary()
        assert summary is not None
        assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
        assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
        for ch in summary.channels.values():
            assert "offered_qos_profiles" in ch.metadata
    for m in mcap_ros2_reader.read_ros2_messages(files[0]):
        got.setdefault(m.channel.topic, []).append(m)
    assert set(got) == set(states) | set(arrays)
    stamps = np.round(result.t * 1e9).astype(np.int64)
    for topic, parts in states.items():
        msgs = got[topic]
        np.testing.assert_array_equal([m.log_time_ns for m in msgs], stamps)
        for field, want in zip(("position", "velocity", "effort"), parts, strict=True):
            if want is not None:
                np.testing.assert_array_equal(
                    np.array([getattr(m.ros_msg, field) for m in msgs]), want, err_msg=f"{topic} {field}"
                )
        assert msgs[-1].ros_msg.name == ["shoulder", "elbow"]
    for topic, want in arrays.items():
        np.testing.assert_array_equal(np.array([m.ros_msg.data for m in got[topic]]), want, err_msg=topic)
        assert got[topic][0].ros_msg.layout.dim[0].label == "joint"


def test_metadata_has_what_ros2_bag_info_reads(result, bag):
    meta = yaml.YAML(typ="safe").load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == tlsmc.rosbag.BAG_VERSION
    assert meta["storage_identifier"] == "mcap"
    files = meta["relative_file_paths"]
    assert len(files) == 1
    assert (bag / files[0]).is_file()
    n = len(result)
    topics = meta["topics_with_message_count"]
    assert meta["message_count"] == n * len(topics) == sum(t["message_count"] for t in topics)
    assert meta["starting_time"]["nanoseconds_since_epoch"] == round(result.t[0] * 1e9)
    assert meta["duration"]["nanoseconds"] == round(result.t[-1] * 1e9) - round(result.t[0] * 1e9)
    for t in topics:
        tm = t["topic_metadata"]
        assert t["message_count"] == n
        assert tm["serialization_format"] == "cdr"
        assert tm["type"] in {"sensor_msgs/msg/JointState", "std_msgs/msg/Float64MultiArray"}
        assert tm["type_description_hash"].startswith("RIHS01_")
        # Version 8: the offered QoS profiles as a YAML string, reliable (1) and volatile (2).
        qos = yaml.YAML(typ="safe").load(tm["offered_qos_profiles"])
        assert [(q["reliability"], q["durability"], q["history"], q["depth"]) for q in qos] == [(1, 2, 1, 10)]
    custom = meta["custom_data"]
    assert custom["scenario"] == "sim2"
    assert custom["controller"] == "Proposed"
    assert custom["gains"] == ",".join(result.gain_names)
    assert json.loads(custom["units"])["effort"] == "N·m"
    assert meta["compression_mode"] == ""
    assert meta["compression_format"] == ""
    assert [f["path"] for f in meta["files"]] == files


def test_default_joint_names_and_an_empty_folder(tmp_path):
    r = tlsmc.builtin("sim1").run("PPPD")
    out = tmp_path / "empty"
    out.mkdir()
    r.save_bag(out)  # an empty folder is taken
    with rosbags_rosbag2.Reader(out) as reader:
        conn = next(c for c in reader.connections if c.topic == "/joint_states")
        store = rosbags_typesys.get_typestore(rosbags_typesys.Stores.ROS2_JAZZY)
        _, _, raw = next(reader.messages(connections=[conn]))
        assert store.deserialize_cdr(raw, conn.msgtype).name == [f"joint_{j + 1}" for j in range(r.joints)]
        assert {c.topic for c in reader.connections} >= {f"/gains/{g}" for g in r.gain_names}


def test_bad_paths_are_one_line(result, tmp_path):
    full = tmp_path / "full"
    full.mkdir()
    (full / "x").write_text("")
    with pytest.raises(FileExistsError, match=r"`path` = .*full.* not empty") as e:
        result.save_bag(full)
    assert "\n" not in str(e.value)
    afile = tmp_path / "afile"
    afile.write_text("")
    with pytest.raises(NotADirectoryError, match=r"lies below .*afile.*, which is a file") as e2:
        result.save_bag(afile / "deeper" / "bag")
    assert "\n" not in str(e2.value)
    with pytest.raises(FileExistsError, match="is a file"):
        result.save_bag(afile)
    with pytest.raises(ValueError, match="`joint_names`"):
        result.save_bag(tmp_path / "names", joint_names=["a"])
    assert not (tmp_path / "names").exists()


def test_import_tlsmc_does_not_import_the_ros2_libraries():
    roots = "{'rosbags', 'mcap_ros2', 'cyclonedds'}"
    code = f"import sys, tlsmc, tlsmc.result; print(sorted(m for m in sys.modules if m.split('.')[0] in {roots}))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def read_rosbags(path) -> dict[str, list]:
    store = rosbags_typesys.get_typestore(rosbags_typesys.Stores.ROS2_HUMBLE)
    got: dict[str, list] = {}
    with rosbags_rosbag2.Reader(path) as reader:
        for conn, ts, raw in reader.messages():
            got.setdefault(conn.topic, []).append((ts, store.deserialize_cdr(raw, conn.msgtype)))
    return got


def loop_columns(log: np.ndarray, joints: int, name: str) -> np.ndarray:
    cols = tlsmc._tlsmc.log_columns(joints)
    return log[:, [cols.index(name if joints == 1 else f"{name}_{j + 1}") for j in range(joints)]]


def check_loop_bag(path, log: np.ndarray, report: dict) -> None:
    """The loop's bag holds every row of ``log`` on its topics, for both readers."""
    joints = int(report["joints"])
    cols = tlsmc._tlsmc.log_columns(joints)
    stamps = np.round(log[:, cols.index("t")] * 1e9).astype(np.int64)
    want_states = {
        "/joint_states": ("theta", "theta_dot", "tau_applied"),
        "/reference": ("theta_d", None, None),
    }
    gains = report["log"]["gains"]
    want_arrays = {
        "/effort_controller/commands": loop_columns(log, joints, "tau_cmd"),
        "/tracking_error": np.deg2rad(loop_columns(log, joints, "e_deg")),
        "/sliding": loop_columns(log, joints, "s"),
        "/tde": loop_columns(log, joints, "tde"),
        **{f"/gains/{g}": loop_columns(log, joints, f"gain{i + 1}") for i, g in enumerate(gains)},
        "/loop/counters": log[:, [cols.index(c) for c in tlsmc.rosbag.LOOP_COUNTERS]],
    }
    via_rosbags = read_rosbags(path)
    via_mcap: dict[str, list] = {}
    for m in mcap_ros2_reader.read_ros2_messages(next(path.glob("*.mcap"))):
        via_mcap.setdefault(m.channel.topic, []).append((m.log_time_ns, m.ros_msg))
    for got in (via_rosbags, via_mcap):
        assert set(got) == set(want_states) | set(want_arrays)
        for topic, fields in want_states.items():
            msgs = got[topic]
            np.testing.assert_array_equal([ts for ts, _ in msgs], stamps)
            for field, col in zip(("position", "velocity", "effort"), fields, strict=True):
                values = np.array([getattr(m, field) for _, m in msgs])
                if col is None:
                    assert values.size == 0, (topic, field)
                else:
                    np.testing.assert_array_equal(values, loop_columns(log, joints, col), err_msg=f"{topic} {field}")
        for topic, want in want_arrays.items():
            np.testing.assert_array_equal(np.array([m.data for _, m in got[topic]]), want, err_msg=topic)
        labels = {d.label for _, m in got["/loop/counters"] for d in m.layout.dim}
        assert labels == {",".join(tlsmc.rosbag.LOOP_COUNTERS)}


@pytest.mark.parametrize(("scenario", "controller"), [(None, "proposed"), ("panda-track", "pppd")])
def test_a_loop_log_by_the_link_level_api_as_a_bag(scenario, controller, tmp_path):
    # The loop's own log (no clock needed: the link-level API of tlsmc-rt's LoopState), 1 and 7 joints.
    sc = tlsmc.builtin(scenario) if scenario else None
    st = tlsmc._tlsmc.LoopState(scenario=sc, controller=controller, duration=0.2, link="test")
    q = [float(v) for v in sc.raw.theta0] if sc else [0.0]
    tau = [0.0] * st.joints
    for k in range(st.steps_expected):
        q = [v + 1e-4 * k for v in q]
        st.on_sample(k, k * 1_000_000, q, theta_dot=[1e-1] * st.joints, tau=tau)
        tau = st.torque()
        st.on_torque_sent(True)
    st.on_zero_torque(True)
    report, log = st.report("bridge"), st.log()
    assert log.shape[0] == st.steps_expected
    out = tlsmc.rosbag.write_loop_bag(tmp_path / "loop", log, report)
    check_loop_bag(out, log, report)
    meta = yaml.YAML(typ="safe").load((out / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["custom_data"]["joints"] == str(st.joints)
    assert meta["custom_data"]["controller"] == report["controller"]
    with pytest.raises(ValueError, match="the log has shape"):
        tlsmc.rosbag.write_loop_bag(tmp_path / "bad", log[:, :-1], report)
