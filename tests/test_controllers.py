"""The controller classes (crates/tlsmc-py/src/controllers.rs): construction, joint counts,
stepping, state, and every error path."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import tlsmc
from tlsmc import MLTDE, PPPD, RLTDE, InputError, ParameterError, Proposed, TlsmcError

CLASSES = [Proposed, RLTDE, MLTDE, PPPD]


def zeros(n: int) -> np.ndarray:
    return np.zeros(n)


def proposed_step_numpy(p: dict, state: dict, e: np.ndarray, e_dot: np.ndarray, acc_prev: np.ndarray, tdd: np.ndarray):
    """docs/model.md §4, compact form, for checking the bindings hand the right inputs to the right law."""
    r1 = p["p1"] / p["q1"]
    r2 = p["p2"] / p["q2"]
    k0v, k1v, k2v, tau_prev = state["k0v"], state["k1v"], state["k2v"], state["tau_prev"]
    sig = np.sign(e) * np.abs(e) ** r1
    K0 = p["k0_bar"] + k0v**2
    K1 = p["k1_bar"] + k1v
    K2 = p["k2_bar"] + k2v
    s = e_dot + K0 * (e + sig)
    v_hat = acc_prev - tau_prev / p["m_bar"]
    e_pow = np.abs(e) ** (r1 - 1)
    dk0v = -p["eta0"] * k0v + p["xi_e"] * e_pow - p["xi_0"] * np.abs(s)
    dK0 = 2 * k0v * dk0v
    sw = np.sign(s)
    tau_mod = (
        -v_hat
        + tdd
        - K0 * (1 + r1 * e_pow) * e_dot
        - dK0 * (e + sig)
        - (e * K0 - e**2 * k0v * p["xi_0"] * sw) * np.abs(s) ** (1 - r2)
    )
    tau = p["m_bar"] * (tau_mod - K1 * s - K2 * sw)
    tau = np.clip(tau, -p["tau_max"], p["tau_max"])
    ts = p["ts"]
    new = {
        "k0v": k0v + ts * dk0v,
        "k1v": k1v + ts * (-p["eta1"] * k1v + p["xi_s"] * np.abs(s) ** (1 + r2)),
        "k2v": k2v + ts * (-p["eta2"] * k2v + p["xi_s"] * np.abs(s) ** r2),
        "tau_prev": tau,
    }
    return tau, s, new


def test_defaults_are_table_2():
    c = Proposed()
    assert c.joints == 2
    assert c.name == "Proposed"
    p = c.params
    np.testing.assert_array_equal(p["m_bar"], [0.01, 0.01])
    np.testing.assert_array_equal(p["xi_s"], [1500.0, 500.0])
    assert (p["p1"], p["q1"], p["p2"], p["q2"]) == (5, 3, 1, 3)
    assert p["boundary_layer"] is None
    assert c.ts == 1e-3
    np.testing.assert_array_equal(c.tau_max, [200.0, 200.0])
    r = RLTDE().params
    assert r["chi"] == 0.015
    np.testing.assert_array_equal(r["alpha"], [0.6, 1.57])
    np.testing.assert_array_equal(MLTDE().params["alpha"], [0.005, 0.001])
    np.testing.assert_allclose(PPPD().params["rho0"], np.deg2rad([60.0, 60.0]))


@pytest.mark.parametrize("cls", CLASSES)
@pytest.mark.parametrize("n", range(1, 7))
def test_every_joint_count_steps(cls, n):
    c = cls(joints=n)
    assert c.joints == n
    assert isinstance(c, tlsmc.Controller)
    theta = np.linspace(0.1, 0.2, n)
    tau = c.step(0.0, theta, zeros(n), zeros(n), zeros(n), zeros(n))
    assert tau.shape == (n,)
    assert tau.dtype == np.float64
    assert np.all(np.isfinite(tau))
    assert set(c.gains) == set(c.gain_names)
    assert all(v.shape == (n,) for v in c.gains.values())


def test_joint_count_is_inferred_from_lengths():
    assert Proposed(m_bar=[0.01, 0.02, 0.03]).joints == 3
    assert Proposed(xi_s=np.array([1.0])).joints == 1
    assert Proposed(m_bar=0.05).joints == 2  # a number broadcasts; the default count is 2
    c = Proposed(m_bar=[0.01, 0.02, 0.03], tau_max=[1.0, 2.0, 3.0], joints=3)
    np.testing.assert_array_equal(c.tau_max, [1.0, 2.0, 3.0])


def test_mismatched_lengths_name_the_parameter():
    with pytest.raises(ParameterError, match=r"`xi_s` has 3 values but `m_bar` says 2 joints") as info:
        Proposed(m_bar=[0.01, 0.01], xi_s=[1.0, 2.0, 3.0])
    assert isinstance(info.value, ValueError)
    assert info.value.parameter == "xi_s"
    with pytest.raises(ParameterError, match="`m_bar` has 2 values but `joints` says 3"):
        Proposed(m_bar=[0.01, 0.01], joints=3)
    with pytest.raises(ParameterError, match=r"`joints` = 8: must be 1 to 7"):
        Proposed(joints=8)
    with pytest.raises(ParameterError, match=r"`joints` = 0"):
        RLTDE(joints=0)
    with pytest.raises(ParameterError, match=r"`m_bar` has 8 values"):
        Proposed(m_bar=[0.01] * 8)


def test_bad_values_name_parameter_value_and_rule():
    with pytest.raises(ParameterError) as info:
        Proposed(m_bar=[0.01, -1.0])
    e = info.value
    assert str(e) == "parameter `m_bar[1]` = -1: must be finite and > 0"
    assert (e.parameter, e.joint, e.value, e.rule) == ("m_bar", 1, -1.0, "must be finite and > 0")
    with pytest.raises(ParameterError, match=r"`p1` = 4"):
        Proposed(p1=4)
    with pytest.raises(ParameterError, match=r"`k0_bar\[0\]` = NaN"):
        Proposed(k0_bar=math.nan)
    with pytest.raises(ParameterError, match=r"`kappa` = 2: must be in \(0, 1\]"):
        PPPD(kappa=2.0)
    with pytest.raises(ParameterError, match=r"`p1` = -5: must be an integer"):
        Proposed(p1=-5)


def test_wrong_types_and_unknown_keywords():
    with pytest.raises(TypeError, match=r"Proposed\(\) got an unexpected keyword argument 'mbar'"):
        Proposed(mbar=0.01)
    with pytest.raises(TypeError, match=r"parameter `m_bar`: expected a number or a sequence of numbers, got str"):
        Proposed(m_bar="0.01")
    with pytest.raises(TypeError, match=r"parameter `p1`: expected an integer, got float"):
        Proposed(p1=5.0)
    with pytest.raises(TypeError, match="got bool"):
        RLTDE(chi=True)
    with pytest.raises(TypeError):
        Proposed(0.01)  # keyword-only
    with pytest.raises(TypeError, match="cannot create"):
        tlsmc.Controller()


def test_params_round_trip_through_the_constructor():
    for cls in CLASSES:
        c = cls(joints=3)
        again = cls(**c.params)
        for k, v in c.params.items():
            w = again.params[k]
            if v is None:
                assert w is None
            else:
                np.testing.assert_array_equal(v, w)
    assert sorted(Proposed.parameter_names) == sorted(Proposed().params)


def test_step_matches_spec_section_4_written_in_numpy():
    c = Proposed()
    p = {k: (np.asarray(v) if isinstance(v, np.ndarray) else v) for k, v in c.params.items()}
    state = {"k0v": zeros(2), "k1v": zeros(2), "k2v": zeros(2), "tau_prev": zeros(2)}
    rng = np.random.default_rng(1)
    theta_dot_prev = None
    for k in range(50):
        t = k * 1e-3
        theta, theta_dot = rng.normal(0, 0.3, 2), rng.normal(0, 0.5, 2)
        td, tdd, tddd = rng.normal(0, 0.3, 2), rng.normal(0, 0.3, 2), rng.normal(0, 1, 2)
        acc = zeros(2) if theta_dot_prev is None else (theta_dot - theta_dot_prev) / 1e-3
        k_used = {
            g: p[f"{g.lower()}_bar"] + (state["k0v"] ** 2 if g == "K0" else state[f"{g.lower()}v"])
            for g in ("K0", "K1", "K2")
        }
        want, s, state = proposed_step_numpy(p, state, theta - td, theta_dot - tdd, acc, tddd)
        got = c.step(t, theta, theta_dot, td, tdd, tddd)
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(c.s, s, rtol=1e-9, atol=1e-12)
        for g, v in k_used.items():
            np.testing.assert_allclose(c.gains[g], v, rtol=1e-12)
        theta_dot_prev = theta_dot


def test_inputs_accept_lists_and_scalars_for_one_joint():
    c = Proposed(joints=1)
    a = c.step(0.0, 0.1, 0.0, 0.0, 0.0, 0.0)
    c.reset()
    b = c.step(0.0, [0.1], [0.0], np.zeros(1), (0.0,), np.zeros(1, dtype=np.float32))
    np.testing.assert_array_equal(a, b)


def test_step_input_errors():
    c = Proposed()
    z = zeros(2)
    with pytest.raises(InputError, match=r"input `theta_d_dot` has 3 values: must have one per joint \(2\)") as info:
        c.step(0.0, z, z, z, zeros(3), z)
    assert info.value.parameter == "theta_d_dot"
    with pytest.raises(InputError, match="input `theta` is one number"):
        c.step(0.0, 0.1, z, z, z, z)
    with pytest.raises(InputError, match=r"input `theta_dot\[1\]` = NaN at t = 0 s: must be finite"):
        c.step(0.0, z, np.array([0.0, np.nan]), z, z, z)
    with pytest.raises(InputError, match=r"input `t` = NaN"):
        c.step(math.nan, z, z, z, z, z)
    with pytest.raises(TypeError, match="input `theta_d`: expected a sequence of numbers, got str"):
        c.step(0.0, z, z, "ab", z, z)
    with pytest.raises(InputError, match="input `theta_d_ddot` is a 2-D array"):
        c.step(0.0, z, z, z, z, np.zeros((2, 2)))
    with pytest.raises(ParameterError, match="parameter `m_bar` is a 2-D array"):
        Proposed(m_bar=np.zeros((2, 2)))
    c.step(1.0, z, z, z, z, z)
    with pytest.raises(
        InputError, match=r"input `t` = 0.5 s: must be finite and not before the previous step's t = 1 s"
    ):
        c.step(0.5, z, z, z, z, z)
    # A refused step leaves the controller as it was: the same next step gives the same torque.
    d = Proposed()
    d.step(1.0, z, z, z, z, z)
    np.testing.assert_array_equal(c.step(1.001, z + 0.1, z, z, z, z), d.step(1.001, z + 0.1, z, z, z, z))


def test_reset_and_set_applied_torque():
    c = Proposed()
    th = np.array([0.1, 0.4])
    z = zeros(2)
    first = c.step(0.0, th, z, z, z, z)
    for k in range(1, 100):
        c.step(k * 1e-3, th, z + 0.01 * k, z, z, z)
    assert not np.array_equal(c.gains["K1"], [30.0, 30.0])
    c.reset()
    np.testing.assert_array_equal(c.step(0.0, th, z, z, z, z), first)
    # The TDE term of the next step uses the torque the actuator reports.
    a, b = Proposed(), Proposed()
    a.step(0.0, th, z, z, z, z)
    b.step(0.0, th, z, z, z, z)
    b.set_applied_torque([0.0, 0.0])
    ta = a.step(1e-3, th, z, z, z, z)
    tb = b.step(1e-3, th, z, z, z, z)
    assert not np.array_equal(ta, tb)
    np.testing.assert_allclose(b.tde, [0.0, 0.0])
    with pytest.raises(InputError, match=r"`tau\[0\]` = inf"):
        b.set_applied_torque([math.inf, 0.0])
    with pytest.raises(InputError, match="has 1 values"):
        b.set_applied_torque([0.0])


def test_telemetry_and_repr():
    c = RLTDE(joints=1)
    c.step(0.0, [0.1], [0.0], [0.0], [0.0], [0.0])
    tel = c.telemetry
    assert set(tel) == {"s", "tde", "gains"}
    assert list(tel["gains"]) == ["Kc2"]
    np.testing.assert_array_equal(tel["s"], c.s)
    assert "RLTDE controller, 1 joint," in repr(c)
    assert MLTDE().gain_names == ["M_bar"]
    assert PPPD().gain_names == ["rho"]


def test_torque_is_clamped_to_the_limit():
    c = Proposed(tau_max=5.0)
    tau = c.step(0.0, [3.0, -3.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0])
    np.testing.assert_array_equal(np.abs(tau), [5.0, 5.0])


finite = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False)
anything = st.floats(allow_nan=True, allow_infinity=True)


@settings(max_examples=150, deadline=None)
@given(
    cls=st.sampled_from(CLASSES),
    values=st.lists(st.one_of(finite, anything), min_size=10, max_size=10),
    t=st.one_of(st.floats(min_value=0, max_value=1e6), anything),
)
def test_any_input_gives_a_finite_torque_or_a_tlsmc_error(cls, values, t):
    c = cls()
    v = np.array(values).reshape(5, 2)
    try:
        tau = c.step(t, *v)
    except TlsmcError:
        return
    assert np.all(np.isfinite(tau))
    assert np.all(np.abs(tau) <= 200.0)
