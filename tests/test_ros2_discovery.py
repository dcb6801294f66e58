"""ROS 2's discovery range and static peers as Cyclone DDS configuration (tlsmc.rt.ros2.discovery_config),
and the stamp-age clock (tlsmc.rt.ros2._StampAge), without a network: what each setting writes, what
is refused. The runs with them are in tests/test_ros2_link.py (a network namespace)."""

from __future__ import annotations

import pytest

pytest.importorskip("cyclonedds")
from tlsmc._tlsmc import ParameterError
from tlsmc.rt import ros2


@pytest.fixture(autouse=True)
def _no_ros_env(monkeypatch):
    monkeypatch.delenv("ROS_AUTOMATIC_DISCOVERY_RANGE", raising=False)
    monkeypatch.delenv("ROS_STATIC_PEERS", raising=False)


HEAD = "<CycloneDDS><Domain Id='any'>"
INDEX = "<Discovery><ParticipantIndex>auto</ParticipantIndex><MaxAutoParticipantIndex>32</MaxAutoParticipantIndex>"
TAIL = "</Discovery></Domain></CycloneDDS>"


def test_unset_is_this_host_only_as_ros_2_makes_it():
    # rmw_cyclonedds_cpp's LOCALHOST: no multicast, this host as a unicast peer.
    assert ros2.discovery_config() == (
        HEAD + "<General><AllowMulticast>false</AllowMulticast></General>" + INDEX
        + "<Peers><Peer address='localhost'/></Peers>" + TAIL
    )  # fmt: skip


def test_the_environment_is_read_as_ros_2_reads_it(monkeypatch):
    monkeypatch.setenv("ROS_STATIC_PEERS", "127.0.0.2; robot-1.lab")
    assert ros2.discovery_config().endswith(
        "<Peers><Peer address='localhost'/><Peer address='127.0.0.2'/><Peer address='robot-1.lab'/></Peers>" + TAIL
    )
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "subnet")
    assert ros2.discovery_config() == (
        HEAD + INDEX + "<Peers><Peer address='127.0.0.2'/><Peer address='robot-1.lab'/></Peers>" + TAIL
    )
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "SYSTEM_DEFAULT")
    assert ros2.discovery_config() is None
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "OFF")
    cfg = ros2.discovery_config()
    assert cfg is not None
    assert "<AllowMulticast>false</AllowMulticast>" in cfg
    assert "<ParticipantIndex>none</ParticipantIndex><Tag>ros_discovery_off_" in cfg
    assert "Peer" not in cfg  # static peers are ignored with discovery off
    # An argument wins over the variable; CYCLONEDDS_URI follows, as rmw_cyclonedds_cpp appends it.
    monkeypatch.setenv("CYCLONEDDS_URI", "file:///etc/cyclone.xml")
    assert ros2.discovery_config("SUBNET", "").endswith(TAIL + ",file:///etc/cyclone.xml")


@pytest.mark.parametrize(
    ("range_", "peers", "words"),
    [
        ("WIDE", "", "ROS_AUTOMATIC_DISCOVERY_RANGE = 'WIDE': must be one of LOCALHOST, SUBNET, OFF, SYSTEM_DEFAULT"),
        ("LOCALHOST", "127.0.0.1;<x/>", "ROS_STATIC_PEERS = '127.0.0.1;<x/>': '<x/>' is not an address or host name"),
        ("OFF", "a' b", "is not an address or host name"),
    ],
)
def test_bad_settings_are_refused_in_one_line(range_, peers, words):
    with pytest.raises(ParameterError) as e:
        ros2.discovery_config(range_, peers)
    assert words in str(e.value)
    assert "\n" not in str(e.value)


def test_stamp_age_follows_the_robot_clock_not_ours():
    a = ros2._StampAge()
    offset = 7_000_000_000_123  # another host's clock: any offset cancels
    # 1 kHz states, 50-300 µs of delay: ages are the delay beyond the least (under 0.3 ms).
    delays = [200_000, 50_000, 300_000, 120_000] * 500
    for k, d in enumerate(delays):
        age = a.age(offset + k * 1_000_000 + d, k * 1_000_000)
        assert 0.0 <= age <= 0.25e-3
    # Then a state held up 80 ms is 80 ms old, and states that fall behind age as they go.
    k = len(delays)
    assert a.age(offset + k * 1_000_000 + 80_050_000, k * 1_000_000) == pytest.approx(0.080, abs=1e-6)
    # A clock 10 ppm fast (2 s of states): the drift the windowed least leaves is under 20 µs.
    b = ros2._StampAge()
    ages = [b.age(round(k * 1_000_000 * (1 + 1e-5)) + 50_000, k * 1_000_000) for k in range(4000)]
    assert max(ages) < 20e-6 + 1e-9
