"""The plant classes (crates/tlsmc-py/src/plants.rs): Table 1 dynamics, the RK4 step, errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tlsmc import InputError, JointOne, ParameterError, PulseTrain, TwoLink


def two_link_accel(p: dict, th: np.ndarray, w: np.ndarray, tau: np.ndarray, d: np.ndarray) -> np.ndarray:
    """docs/model.md §2 written out."""
    l1, l2, m1, m2, a1, a2, g = (p[k] for k in ("l1", "l2", "m1", "m2", "a1", "a2", "g"))
    c2, s2 = math.cos(th[1]), math.sin(th[1])
    m11 = m2 * l2**2 + 2 * l1 * l2 * m2 * c2 + (m1 + m2) * l1**2
    m12 = m2 * l2**2 + l1 * l2 * m2 * c2
    m22 = m2 * l2**2
    cor = np.array([-m2 * l1 * l2 * s2 * w[1] * (w[1] + 2 * w[0]), m2 * l1 * l2 * s2 * w[0] ** 2])
    c12 = math.cos(th[0] + th[1])
    grav = np.array([m2 * l2 * g * c12 + (m1 + m2) * l1 * g * math.cos(th[0]), m2 * l2 * g * c12])
    fr = np.array([a1 * w[0], a2 * w[1]])
    return np.linalg.solve(np.array([[m11, m12], [m12, m22]]), tau - d - cor - grav - fr)


def test_two_link_is_table_1_and_matches_spec():
    arm = TwoLink()
    assert arm.params == {"l1": 0.2, "l2": 0.1, "m1": 10.0, "m2": 5.0, "a1": 50.0, "a2": 50.0, "g": 9.81}
    assert arm.joints == 2
    rng = np.random.default_rng(0)
    for _ in range(20):
        th, w, tau, d = (rng.normal(size=2) for _ in range(4))
        np.testing.assert_allclose(
            arm.acceleration(th, w, tau, d), two_link_accel(arm.params, th, w, tau, d), rtol=1e-10
        )
    light = TwoLink(m2=1.0, g=0.0)
    assert light.params["m2"] == 1.0
    np.testing.assert_allclose(light.acceleration([0, 0], [0, 0], [0, 0]), [0.0, 0.0])


def test_joint_one_is_spec_section_3():
    p = JointOne()
    assert p.params == {"j": 0.1, "b": 1.0, "fc": 2.0, "omega_c": 0.01}
    got = p.acceleration([0.0], [0.5], [3.0], [1.0])
    want = (3.0 - 1.0 - 1.0 * 0.5 - 2.0 * math.tanh(0.5 / 0.01)) / 0.1
    np.testing.assert_allclose(got, [want], rtol=1e-12)


def rk4(f, x, v, h):
    k1v, k1a = v, f(x, v)
    k2v, k2a = v + 0.5 * h * k1a, f(x + 0.5 * h * k1v, v + 0.5 * h * k1a)
    k3v, k3a = v + 0.5 * h * k2a, f(x + 0.5 * h * k2v, v + 0.5 * h * k2a)
    k4v, k4a = v + h * k3a, f(x + h * k3v, v + h * k3a)
    return x + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v), v + h / 6 * (k1a + 2 * k2a + 2 * k3a + k4a)


def test_step_is_classical_rk4_with_the_disturbance_at_each_stage():
    arm = TwoLink()
    tau = np.array([5.0, -2.0])
    th, w = np.array([0.1, 0.4]), np.zeros(2)
    got = arm.step(th, w, tau, 0.0, 2e-4, 5)
    x, v = th, w
    for _ in range(5):
        x, v = rk4(lambda a, b: arm.acceleration(a, b, tau), x, v, 2e-4)
    np.testing.assert_allclose(got[0], x, rtol=1e-13)
    np.testing.assert_allclose(got[1], v, rtol=1e-13)
    # A pulse on joint 2 changes only what it should, and only while it is on.
    pulse = PulseTrain([(1, 0.0, 1.0, 50.0)], joints=2)
    on = arm.step(th, w, tau, 0.5, 2e-4, 5, pulse)
    off = arm.step(th, w, tau, 2.0, 2e-4, 5, pulse)
    np.testing.assert_array_equal(off[1], got[1])
    assert not np.array_equal(on[1], got[1])


def test_plant_errors():
    with pytest.raises(ParameterError, match=r"parameter `m2` = -1: must be finite and > 0"):
        TwoLink(m2=-1.0)
    with pytest.raises(ParameterError, match=r"`omega_c` = 0"):
        JointOne(omega_c=0.0)
    with pytest.raises(TypeError, match="unexpected keyword argument 'mass'"):
        TwoLink(mass=1.0)
    with pytest.raises(TypeError, match="parameter `j`: expected a number"):
        JointOne(j="big")
    arm = TwoLink()
    with pytest.raises(InputError, match="input `theta` has 3 values"):
        arm.acceleration([0, 0, 0], [0, 0], [0, 0])
    with pytest.raises(InputError, match=r"`tau\[0\]` = NaN"):
        arm.step([0, 0], [0, 0], [math.nan, 0], 0.0, 1e-3)
    with pytest.raises(ParameterError, match="`h` = 0"):
        arm.step([0, 0], [0, 0], [0, 0], 0.0, 0.0)
    with pytest.raises(ParameterError, match="`disturbance` has 1 joint: must match the plant's 2"):
        arm.step([0, 0], [0, 0], [0, 0], 0.0, 1e-3, 1, PulseTrain(joints=1))
    assert "TwoLink(l1=0.2" in repr(arm)
