"""Bad input to the Python API (issue 12): values that are not real numbers of the right shape
are refused by name; parameters that would make the first step (or a component) overflow are
refused at construction naming the parameter; absurd run lengths are refused before any work."""

from __future__ import annotations

import math
import os
import resource
import subprocess
import sys
import textwrap
import time
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import tlsmc
from tlsmc import MLTDE, PPPD, RLTDE, JointOne, ParameterError, Proposed, PulseTrain, Sensor, Sinusoid, TwoLink, _tlsmc

CONTROLLERS = [Proposed, RLTDE, MLTDE, PPPD]

# Values that are not a real number or a 1-D sequence of real numbers, each once used with a
# silent wrong meaning (a dict's keys, a set's arbitrary order, bytes as integers, a masked
# array's hidden values, booleans as 0/1, a complex number's dropped imaginary part).
NOT_REAL_VECTORS: list[tuple[str, Any]] = [
    ("dict", {0: 1.0, 1: 2.0}),
    ("set", {1.0, 2.0}),
    ("frozenset", frozenset({1.0, 2.0})),
    ("bytes", b"\x01\x02"),
    ("bytearray", bytearray(b"\x01\x02")),
    ("bool list", [True, False]),
    ("bool array", np.array([True, False])),
    ("numpy bool list", [np.True_, np.False_]),
    ("complex list", [1 + 0j, 2 + 0j]),
    ("complex array", np.array([1 + 1j, 2 + 0j])),
    ("numpy complex list", [np.complex128(1), np.complex128(2)]),
    ("masked array", np.ma.array([1.0, 2.0], mask=[False, True])),
    ("string", "12"),
    ("string array", np.array(["1", "2"])),
    ("object array", np.array([1.0, 2.0], dtype=object)),
    ("datetime array", np.array(["2020-01-01", "2020-01-02"], dtype="datetime64[D]")),
    ("nested", [[1.0], [2.0]]),
]
NOT_REAL_SCALARS: list[tuple[str, Any]] = [
    ("bool", True),
    ("numpy bool", np.True_),
    ("complex", 1 + 0j),
    ("numpy complex", np.complex128(1.0)),
    ("string", "1.0"),
    ("bytes", b"1"),
]


@pytest.mark.parametrize("cls", CONTROLLERS, ids=lambda c: c.__name__)
@pytest.mark.parametrize("joints", [True, False, 1.0, "2"])
def test_joints_must_be_an_integer_not_a_bool(cls: type, joints: Any) -> None:
    with pytest.raises((TypeError, ParameterError), match="joints"):
        cls(joints=joints)
    with pytest.raises((TypeError, ParameterError), match="joints"):
        Sinusoid(0.1, 1.0, joints=joints)
    with pytest.raises((TypeError, ParameterError), match="joints"):
        Sensor(joints=joints)
    with pytest.raises((TypeError, ParameterError), match="joints"):
        PulseTrain([], joints=joints)


@pytest.mark.parametrize(("what", "value"), NOT_REAL_VECTORS, ids=[w for w, _ in NOT_REAL_VECTORS])
def test_a_parameter_that_is_not_real_numbers_is_refused_by_name(what: str, value: Any) -> None:
    with pytest.raises((TypeError, ParameterError), match="`tau_max`"):
        Proposed(joints=2, tau_max=value)
    with pytest.raises((TypeError, ParameterError), match="`amplitude`"):
        Sinusoid(value, 1.0, joints=2)
    with pytest.raises((TypeError, ParameterError), match="`theta0`"):
        _tlsmc.RawScenario("x", TwoLink(), Sinusoid(0.1, 1.0), theta0=value, duration=1.0, tau_max=1.0)


@pytest.mark.parametrize(("what", "value"), NOT_REAL_VECTORS, ids=[w for w, _ in NOT_REAL_VECTORS])
def test_a_step_input_that_is_not_real_numbers_is_refused_by_name(what: str, value: Any) -> None:
    c = Proposed(joints=2)
    z = np.zeros(2)
    with pytest.raises((TypeError, ValueError), match="`theta`"):
        c.step(0.0, value, z, z, z, z)
    assert c.s.tolist() == [0.0, 0.0]  # nothing was stepped
    s = Sensor(joints=2)
    with pytest.raises((TypeError, ValueError), match="`theta`"):
        s.measure(value, z)
    with pytest.raises((TypeError, ValueError), match="`theta`"):
        TwoLink().acceleration(value, z, z)


@pytest.mark.parametrize(("what", "value"), NOT_REAL_SCALARS, ids=[w for w, _ in NOT_REAL_SCALARS])
def test_a_scalar_parameter_that_is_not_a_real_number_is_refused(what: str, value: Any) -> None:
    with pytest.raises((TypeError, ParameterError), match="`k1_bar`"):
        Proposed(k1_bar=value)
    with pytest.raises((TypeError, ParameterError), match="`chi`"):
        RLTDE(chi=value)
    with pytest.raises((TypeError, ParameterError), match="`m2`"):
        TwoLink(m2=value)
    c = Proposed(joints=1)
    with pytest.raises((TypeError, ValueError), match="`theta`"):
        c.step(0.0, value, 0.0, 0.0, 0.0, 0.0)


def test_real_numbers_of_every_usual_kind_are_still_accepted() -> None:
    for v in ([1, 2], (1.0, 2.0), np.array([1, 2]), np.array([1.0, 2.0], dtype=np.float32), [np.int64(1), 2.5]):
        np.testing.assert_array_equal(Proposed(tau_max=v).tau_max, np.asarray(v, dtype=float))
    assert Proposed(joints=np.int64(1)).joints == 1
    assert Proposed(k1_bar=np.float32(3.0)).params["k1_bar"].tolist() == [3.0, 3.0]


# Parameters that used to be accepted and then failed at the first step naming `tau[0]`,
# `kc2[0]`, `eps[0]` or a plant state, or made a component return inf/NaN.
ABSURD: list[tuple[Any, dict[str, Any], str]] = [
    (Proposed, {"m_bar": 5e-324}, "m_bar"),
    (Proposed, {"k0_bar": 1e300}, "k0_bar"),
    (Proposed, {"xi_s": 1e300}, "xi_s"),
    (Proposed, {"ts": 1e-300}, "ts"),
    (Proposed, {"tau_max": 1e300}, "tau_max"),
    (RLTDE, {"alpha": 5e-324}, "alpha"),
    (RLTDE, {"m_bar": 1e-320}, "m_bar"),
    (RLTDE, {"kc0": 1e300}, "kc0"),
    (MLTDE, {"k0": 1e300}, "k0"),
    (MLTDE, {"m_bar_min": 1e300}, "m_bar_min"),
    (PPPD, {"rho_inf": 5e-324, "rho0": 1.0}, "rho_inf"),
    (PPPD, {"kappa": 1e-300}, "kappa"),
    (PPPD, {"gamma": 1e300}, "gamma"),
]


@pytest.mark.parametrize(("cls", "kw", "name"), ABSURD, ids=[f"{c.__name__}-{n}" for c, _, n in ABSURD])
def test_parameters_that_would_overflow_are_refused_at_construction(cls: type, kw: dict[str, Any], name: str) -> None:
    with pytest.raises(ParameterError, match=f"`{name}") as e:
        cls(**kw)
    assert e.value.parameter == name


def test_components_that_would_return_inf_or_nan_are_refused_at_construction() -> None:
    with pytest.raises(ParameterError, match="`quantum`"):
        Sensor(quantum=5e-324, joints=1)
    with pytest.raises(ParameterError, match="`amplitude"):
        Sinusoid(1e300, 1.0, joints=1)
    with pytest.raises(ParameterError, match="`omega"):
        Sinusoid(1.0, 1e300, joints=1)
    with pytest.raises(ParameterError, match=r"`pulse\.amplitude"):
        PulseTrain([(0, 0.0, 1.0, 1e300)], joints=1)
    for kw, name in (({"m1": 5e-324}, "m1"), ({"l2": 1e300}, "l2"), ({"g": 1e300}, "g")):
        with pytest.raises(ParameterError, match=f"`{name}`"):
            TwoLink(**kw)
    with pytest.raises(ParameterError, match="`j`"):
        JointOne(j=5e-324)


# Every float parameter of each controller, with values from tiny to huge; a controller that is
# built must give a finite torque within its limit for plausible inputs at its first steps.
EXTREMES = [0.0, 5e-324, 1e-300, 1e-12, 1e-3, 1.0, 1e3, 1e12, 1e300]
FLOAT_PARAMS = {
    Proposed: ["m_bar", "k0_bar", "k1_bar", "k2_bar", "eta0", "eta1", "eta2", "xi_s", "xi_e", "xi_0", "tau_max"],
    RLTDE: ["m_bar", "kc0", "kc1", "kc2_init", "chi", "phi", "alpha", "tau_max"],
    MLTDE: ["m_bar_min", "k0", "alpha", "delta", "tau_max"],
    PPPD: ["rho0", "rho_inf", "gamma", "kappa", "kv", "kp", "k_eps", "tau_max"],
}


@st.composite
def controller_and_params(draw: st.DrawFn) -> tuple[type, dict[str, float]]:
    cls = draw(st.sampled_from(CONTROLLERS))
    names = draw(st.lists(st.sampled_from(FLOAT_PARAMS[cls]), min_size=1, max_size=4, unique=True))
    return cls, {n: draw(st.sampled_from(EXTREMES)) for n in names}


plausible = st.floats(-10.0, 10.0)


@settings(max_examples=300, deadline=None)
@given(
    cp=controller_and_params(),
    ts=st.sampled_from([1e-4, 1e-3, 1e-2]),
    inputs=st.lists(st.tuples(plausible, plausible, plausible, plausible, plausible), min_size=3, max_size=3),
)
def test_a_controller_that_is_built_steps_finitely(
    cp: tuple[type, dict[str, float]], ts: float, inputs: list[tuple[float, ...]]
) -> None:
    cls, kw = cp
    try:
        c = cls(joints=1, ts=ts, **kw)
    except ParameterError as e:
        refused: str = e.parameter
    else:
        refused = ""
    if refused:
        # Refused naming a parameter given, or the one a relation ties it to (rho0 > rho_inf,
        # Ts*eta < 1).
        related = {"ts", "rho0"} if "rho_inf" in kw else {"ts"}
        assert refused in kw or refused in related, (refused, kw)
        return
    for k, (th, th_dot, thd, thd_dot, thd_ddot) in enumerate(inputs):
        tau = c.step(k * ts, th, 10 * th_dot, thd, 10 * thd_dot, 100 * thd_ddot)
        assert np.all(np.isfinite(tau)), (cls.__name__, kw, k, tau)
        assert np.all(np.abs(tau) <= c.tau_max), (cls.__name__, kw, k, tau)


# --- item 8: no unbounded work from small inputs --------------------------------------------


def run_limited(code: str, timeout: float = 60) -> subprocess.CompletedProcess[str]:
    """Runs ``code`` in a fresh interpreter whose address space is capped at 3 GiB."""

    def limit() -> None:
        cap = 3 << 30
        resource.setrlimit(resource.RLIMIT_AS, (cap, cap))

    return subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)],
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
        preexec_fn=limit if os.name == "posix" else None,
    )


def test_long_run_with_an_absurd_duration_is_refused_at_once() -> None:
    start = time.perf_counter()
    proc = run_limited(
        """
        import tlsmc
        try:
            tlsmc.long_run(1e12)
        except tlsmc.ParameterError as e:
            print("refused:", e)
        """
    )
    assert proc.returncode == 0, proc.stderr
    assert "refused: parameter `duration` = 1000000000000" in proc.stdout, proc.stdout
    assert time.perf_counter() - start < 30


@pytest.mark.parametrize("substeps", [1001, 10**9, 2**32 - 1])
def test_absurd_substeps_are_refused_naming_the_rule(substeps: int) -> None:
    with pytest.raises(ParameterError, match=r"`substeps` = \d+: must be in 1\.\.=1000"):
        _tlsmc.RawScenario(
            "x", TwoLink(), Sinusoid(0.1, 1.0), theta0=0.0, duration=10.0, tau_max=1.0, substeps=substeps
        )


def test_a_run_whose_record_would_not_fit_in_memory_is_refused() -> None:
    # 9e7 samples of a 2-joint record: ~19 GB preallocated before the first step. A run that
    # keeps only metrics needs no record, so the scenario itself is accepted.
    sc = _tlsmc.RawScenario("x", TwoLink(), Sinusoid(0.1, 1.0), theta0=0.0, duration=9e4, tau_max=1.0)
    start = time.perf_counter()
    with pytest.raises(ParameterError, match=r"`duration` = 90000: the run's record would take more than 4 GB"):
        sc.run("PPPD")
    assert time.perf_counter() - start < 5
    with pytest.raises(ParameterError, match="`duration`"):
        tlsmc.long_run(2e5)


def test_the_longest_allowed_run_is_still_accepted() -> None:
    sc = _tlsmc.RawScenario("x", TwoLink(), Sinusoid(0.1, 1.0), theta0=0.0, duration=1e4, tau_max=1.0, substeps=1000)
    assert sc.samples == 10_000_000
    assert math.isclose(tlsmc.long_run(3600.0).duration, 3600.0)


@pytest.mark.parametrize(
    ("key", "value"), [("duration", True), ("ts", np.True_), ("substeps", True), ("cutoff_hz", 1j)]
)
def test_scalar_arguments_of_a_scenario_are_real_numbers(key: str, value: Any) -> None:
    kw: dict[str, Any] = {"theta0": 0.0, "duration": 1.0, "tau_max": 1.0, key: value}
    with pytest.raises(TypeError, match=f"'{key}'"):
        _tlsmc.RawScenario("x", TwoLink(), Sinusoid(0.1, 1.0), **kw)
    if key != "duration" and key != "substeps":
        with pytest.raises(TypeError, match=f"'{key}'"):
            Sensor(**{key: value, "joints": 1})
    with pytest.raises(TypeError, match="'quantum'"):
        Sensor(quantum=True, joints=1)


@pytest.mark.parametrize("value", [True, np.True_, 1j, "0.5"])
def test_the_time_and_step_of_a_call_are_real_numbers(value: Any) -> None:
    # PyO3's own float conversion takes True as 1.0: a time of `True` is a typo, not a second.
    z2, z1 = np.zeros(2), np.zeros(1)
    with pytest.raises(TypeError, match="'t'"):
        tlsmc.Proposed().step(value, z2, z2, z2, z2, z2)
    with pytest.raises(TypeError, match="'t'"):
        TwoLink().step(z2, z2, z2, value, 1e-4)
    with pytest.raises(TypeError, match="'h'"):
        TwoLink().step(z2, z2, z2, 0.0, value)
    with pytest.raises(TypeError, match="'t'"):
        Sinusoid(0.1, 1.0).at(value)
    with pytest.raises(TypeError, match="'t'"):
        tlsmc.PulseTrain([(0, 0.0, 0.1, 1.0)], joints=1).at(value)
    with pytest.raises(TypeError, match="'substeps'"):
        TwoLink().step(z2, z2, z2, 0.0, 1e-4, True)
    assert tlsmc.JointOne().step(z1, z1, z1, np.float32(0.5), 1e-3)[0].shape == (1,)


def test_a_plant_step_caps_its_substeps() -> None:
    z = np.zeros(2)
    with pytest.raises(ParameterError, match=r"`substeps` = 1000000000: must be in 1\.\.=1000"):
        TwoLink().step(z, z, z, 0.0, 1e-4, 10**9)
