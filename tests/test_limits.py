"""What a torque-controlled arm demands, as a Python link uses it (tlsmc._tlsmc.Limits, Stop,
LinkWatchdog; the rules are the core's limits.rs, tested there): the FR3's torque and rate
limits with each clip counted, the stops named, bad input refused by name, and the watchdog that
ends a receive blocked on a socket."""

from __future__ import annotations

import select
import socket
import time

import numpy as np
import pytest

import tlsmc
from tlsmc._tlsmc import InputError, Limits, LinkWatchdog, ParameterError
from tlsmc.rt.franka import FR3_TAU_MAX, FRANKA_RATE_MAX, fr3_limits

FR3 = tlsmc.Arm.from_urdf(tlsmc.scenarios.MODELS / "fr3/fr3.urdf", tip="fr3_hand")
HOME = np.array([0.0, 0.0, 0.0, -1.57, 0.0, 1.57, 0.785])


def test_the_fr3s_limits_come_from_its_model_and_libfranka():
    lim = fr3_limits(FR3)
    assert lim.joints == 7
    assert lim.tau_max == list(FR3_TAU_MAX)
    assert lim.step_max == pytest.approx([FRANKA_RATE_MAX * 1e-3] * 7)
    lo, hi = FR3.position_limits
    assert lim.position_limits == (list(lo), list(hi))
    assert lim.velocity_limits == list(FR3.velocity_limits)
    assert (lim.horizon, lim.min_success_rate) == (2e-3, 0.9)
    assert lim.decel == pytest.approx(10.0 - 1e-3)
    assert Limits.STOP_RULES == ["joint_position_limit", "joint_velocity_limit", "command_success_rate"]


def test_a_torque_step_past_the_rate_limit_is_clipped_counted_and_flagged():
    lim = fr3_limits(FR3)
    last = [0.0] * 7
    out, mask = lim.apply(0.0, [5.0, -0.5, 0, 0, 0, 0, 20.0], last)
    s = FRANKA_RATE_MAX * 1e-3
    assert out == pytest.approx([s, -0.5, 0, 0, 0, 0, s])
    # Joint 7 met its torque limit (12) and then the rate limit; joint 1 the rate limit only.
    assert mask == (1 << 6) | (1 << 8) | (1 << 14)
    assert (lim.torque_clips, lim.rate_clips) == ([0, 0, 0, 0, 0, 0, 1], [1, 0, 0, 0, 0, 0, 1])
    # However far the wish, no step exceeds 1 N·m per ms and no torque its limit.
    prev = np.zeros(7)
    for k in range(300):
        out, _ = lim.apply(k * 1e-3, np.full(7, 1e3 if k < 150 else -1e3), prev)
        assert np.max(np.abs(np.asarray(out) - prev)) <= 1.0
        assert np.all(np.abs(out) <= np.asarray(FR3_TAU_MAX))
        prev = np.asarray(out)


def test_each_stop_names_its_rule_joint_limit_and_value():
    lim = fr3_limits(FR3)
    assert lim.check(0.0, HOME, np.zeros(7)) is None
    q = HOME.copy()
    q[2] = 2.9
    dq = np.zeros(7)
    dq[2] = 0.5
    stop = lim.check(0.001, q, dq)
    assert stop is not None
    assert (stop.rule, stop.joint, stop.limit, stop.value) == ("joint_position_limit", 3, 2.9007, 2.9)
    assert stop.to_dict()["message"] == stop.message
    assert stop.message.startswith("joint 3 at 2.9 rad would pass its position limit 2.9007 rad")
    fast = np.zeros(7)
    fast[4] = -5.3
    stop = lim.check(0.002, HOME, fast)
    assert stop is not None
    assert (stop.rule, stop.joint, stop.limit) == ("joint_velocity_limit", 5, -5.26)
    stop = lim.check_success_rate(0.5, 0.85)
    assert stop is not None
    assert (stop.rule, stop.joint, stop.value) == ("command_success_rate", None, 0.85)
    assert lim.check_success_rate(0.5, 0.95) is None


def test_bad_limits_and_states_are_refused_by_name():
    with pytest.raises(ParameterError, match=r"`limits\.upper\[1\]` = -1: must be above `lower`"):
        Limits(87.0, 1e3, [-1.0, 0.0], [1.0, -1.0], 2.0)
    with pytest.raises(ParameterError, match="`lower` has 2 values but `tau_max` says 3 joints"):
        Limits([1.0, 1.0, 1.0], 1e3, [-1.0] * 2, [1.0] * 2, [2.0] * 2)
    with pytest.raises(ParameterError, match=r"`limits\.min_success_rate` = 2"):
        Limits(87.0, 1e3, -1.0, 1.0, 2.0, min_success_rate=2.0)
    lim = fr3_limits(FR3)
    with pytest.raises(InputError, match=r"input `dq\[3\]` = NaN"):
        lim.check(0.0, HOME, [0, 0, 0, float("nan"), 0, 0, 0])
    with pytest.raises(InputError, match="input `q` has 6 values"):
        lim.check(0.0, HOME[:6], np.zeros(7))
    with pytest.raises(InputError, match=r"input `tau\[0\]` = inf"):
        lim.apply(0.0, [float("inf")] + [0.0] * 6, [0.0] * 7)


def test_a_model_that_does_not_fit_an_fr3_is_refused_naming_the_joint():
    panda = tlsmc.builtin("panda-track").raw.plant
    with pytest.raises(ParameterError, match="scenario: joint "):
        fr3_limits(panda)
    ur5 = tlsmc.builtin("ur5-track").raw.plant
    with pytest.raises(ParameterError, match="scenario: the arm has 6 joints: an FR3 has 7"):
        fr3_limits(ur5)


def test_the_watchdog_ends_a_blocked_receive_once_no_state_came_for_its_timeout():
    # A connected UDP socket: its blocked receiver wakes at the shutdown. (libfranka's own state
    # socket answers the shutdown with ENOTCONN and its readOnce raises at once: docs/franka.md.)
    with (
        socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as peer,
        socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s,
    ):
        peer.bind(("127.0.0.1", 0))
        s.bind(("127.0.0.1", 0))
        s.connect(peer.getsockname())
        wd = LinkWatchdog(s.fileno(), 0.05)
        try:
            wd.feed()
            t0 = time.monotonic()
            readable, _, _ = select.select([s], [], [], 2.0)
            waited = time.monotonic() - t0
            assert wd.fired
            assert readable == [s]
            assert s.recv(64) == b""  # shut down: no datagram, the end
            assert 0.04 < waited < 0.5, waited
        finally:
            wd.close()
    # Not fed (never armed) or disarmed: it stays quiet.
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        s.settimeout(0.15)
        wd = LinkWatchdog(s.fileno(), 0.01)
        wd.feed()
        wd.disarm()
        with pytest.raises(TimeoutError):
            s.recv(64)
        assert not wd.fired
        wd.close()
    with pytest.raises(ParameterError, match="`timeout` = 0: must be within"):
        LinkWatchdog(0, 0.0)
    with pytest.raises(ParameterError, match="`fd` = -1"):
        LinkWatchdog(-1, 0.1)
