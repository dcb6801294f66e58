"""Reference, disturbance and sensor classes (crates/tlsmc-py/src/signals.rs)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tlsmc import InputError, ParameterError, PulseTrain, Sensor, Sinusoid


def test_sinusoid_and_its_exact_derivatives():
    r = Sinusoid([0.6, 0.5], 0.5 * math.pi, [0.0, 0.5 * math.pi], offset=[0.1, -0.2])
    assert r.joints == 2
    t = 0.37
    th, thd, thdd = r.at(t)
    w = 0.5 * math.pi
    np.testing.assert_allclose(th, [0.6 * math.sin(w * t) + 0.1, 0.5 * math.cos(w * t) - 0.2], rtol=1e-14)
    np.testing.assert_allclose(thd, [0.6 * w * math.cos(w * t), -0.5 * w * math.sin(w * t)], rtol=1e-12)
    np.testing.assert_allclose(thdd, [-0.6 * w * w * math.sin(w * t), -0.5 * w * w * math.cos(w * t)], rtol=1e-12)
    np.testing.assert_array_equal(r.omega, [w, w])
    assert Sinusoid(1.0, 1.0, joints=4).joints == 4
    with pytest.raises(ParameterError, match=r"`amplitude\[1\]` = inf: must be finite"):
        Sinusoid([1.0, math.inf], 1.0)
    with pytest.raises(ParameterError, match="`omega` has 3 values but `amplitude` says 2"):
        Sinusoid([1.0, 1.0], [1.0, 1.0, 1.0])


def test_pulse_train():
    d = PulseTrain([(1, 6.0, 0.2, 100.0), (0, 1.0, 0.5, -3.0)], joints=2)
    assert len(d) == 2
    assert d.pulses[0] == (0, 1.0, 0.5, -3.0)  # sorted by start
    np.testing.assert_array_equal(d.at(6.1), [0.0, 100.0])
    np.testing.assert_array_equal(d.at(6.2), [0.0, 0.0])
    np.testing.assert_array_equal(d.at(1.2), [-3.0, 0.0])
    with pytest.raises(ParameterError, match=r"`pulse.joint` = 2: must name an existing joint"):
        PulseTrain([(2, 0.0, 1.0, 1.0)], joints=2)
    with pytest.raises(ParameterError, match=r"`pulse.width\[0\]` = 0"):
        PulseTrain([(0, 0.0, 0.0, 1.0)], joints=1)
    with pytest.raises(ValueError, match="expected tuple of length 4"):
        PulseTrain([(0, 0.0)], joints=1)
    with pytest.raises(TypeError):
        PulseTrain([])  # joints is required


def test_poisson_train_is_seeded():
    a = PulseTrain.poisson(joint=0, rate=0.2, amplitude=10.0, width=(0.05, 0.5), duration=600.0, seed=0, joints=1)
    b = PulseTrain.poisson(joint=0, rate=0.2, amplitude=10.0, width=(0.05, 0.5), duration=600.0, seed=0, joints=1)
    c = PulseTrain.poisson(joint=0, rate=0.2, amplitude=10.0, width=(0.05, 0.5), duration=600.0, seed=1, joints=1)
    assert a.pulses == b.pulses != c.pulses
    assert 60 < len(a) < 200
    assert all(abs(p[3]) <= 10.0 and 0.05 <= p[2] <= 0.5 for p in a.pulses)
    with pytest.raises(ParameterError, match="`joint` = 1"):
        PulseTrain.poisson(joint=1, rate=0.2, amplitude=1.0, width=(0.1, 0.2), duration=10.0, joints=1)
    with pytest.raises(ParameterError, match="rate × duration"):
        PulseTrain.poisson(joint=0, rate=1e9, amplitude=1.0, width=(0.1, 0.2), duration=1e3, joints=1)
    with pytest.raises(ParameterError, match="`rate` = -1"):
        PulseTrain.poisson(joint=0, rate=-1.0, amplitude=1.0, width=(0.1, 0.2), duration=10.0, joints=1)


def test_encoder_sensor_quantises_and_filters():
    ts, fc = 1e-3, 50.0
    q = 2 * math.pi / 5760
    s = Sensor(q, fc, ts=ts, joints=1)
    assert (s.quantum, s.cutoff_hz, s.joints) == (q, fc, 1)
    th0, v0 = s.measure([0.4 * q], [9.0])
    assert (th0[0], v0[0]) == (0.0, 0.0)
    th1, v1 = s.measure([2.6 * q], [9.0])
    a = 1 - math.exp(-2 * math.pi * fc * ts)
    assert th1[0] == pytest.approx(3 * q, rel=1e-14)
    assert v1[0] == pytest.approx(a * 3 * q / ts, rel=1e-12)
    s.reset()
    assert s.measure([2.6 * q], [9.0])[1][0] == 0.0
    ideal = Sensor(joints=2)
    assert ideal.quantum is None
    assert ideal.cutoff_hz == math.inf
    _th, v = ideal.measure([0.1, 0.2], [0.3, 0.4])
    np.testing.assert_array_equal(v, [0.3, 0.4])
    with pytest.raises(ParameterError, match="`quantum` = 0"):
        Sensor(0.0, joints=1)
    with pytest.raises(ParameterError, match="`cutoff_hz` = -1"):
        Sensor(0.01, -1.0, joints=1)
    with pytest.raises(InputError, match="has 1 values"):
        ideal.measure([0.1], [0.1, 0.2])
