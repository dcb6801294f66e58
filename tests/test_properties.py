"""Property tests from Python (issue 5), mirroring crates/tlsmc-core/tests/properties.rs: over
sequences of finite measurements and references in a wide plausible range (±10 rad with a tracking
error within ±1 rad, ±100 rad/s, ±10³ rad/s²; a larger held error can make law (16) run away,
docs/safety.md) every controller's torque is finite and within its limit and every adapted gain is
finite; with gain bounds set, the proposed controller's gains stay inside them."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from tlsmc import MLTDE, PPPD, RLTDE, Proposed

CLASSES = [Proposed, RLTDE, MLTDE, PPPD]


def sample(p: float = 10.0, v: float = 100.0, a: float = 1e3) -> st.SearchStrategy[np.ndarray]:
    """(θ, θ̇, θ_d, θ̇_d, θ̈_d) for two joints as a 5×2 array."""
    pos = st.floats(-p, p)
    vel = st.floats(-v, v)
    acc = st.floats(-a, a)

    def row(s: st.SearchStrategy[float]) -> st.SearchStrategy[list[float]]:
        return st.tuples(s, s).map(list)

    return st.tuples(row(pos), row(vel), row(pos), row(vel), row(acc)).map(np.array)


def within_1_rad(v: np.ndarray) -> np.ndarray:
    """The measured position moved to within ±1 rad of the reference (θ ± 20 rad apart become ± 1)."""
    v = v.copy()
    v[0] = v[2] + (v[0] - v[2]) / 20.0
    return v


sequences = st.lists(sample().map(within_1_rad), min_size=1, max_size=40)


@settings(max_examples=60, deadline=None)
@given(seq=sequences)
def test_torque_finite_and_limited_and_gains_finite(seq: list[np.ndarray]) -> None:
    for cls in CLASSES:
        c = cls()
        for k, v in enumerate(seq):
            tau = c.step(k * 1e-3, *v)
            assert np.all(np.isfinite(tau)), (cls.__name__, k, tau)
            assert np.all(np.abs(tau) <= 200.0), (cls.__name__, k, tau)
            for name, g in c.gains.items():
                assert np.all(np.isfinite(g)), (cls.__name__, k, name, g)
            assert np.all(np.isfinite(c.s))


@settings(max_examples=60, deadline=None)
@given(
    seq=st.lists(sample(1e3, 1e4, 1e6), min_size=1, max_size=40),
    b0=st.floats(0.0, 3.0),
    b1=st.floats(0.0, 50.0),
    b2=st.floats(0.0, 50.0),
)
def test_bounded_gains_stay_inside_their_bounds_at_any_range(
    seq: list[np.ndarray], b0: float, b1: float, b2: float
) -> None:
    c = Proposed(k0_var_max=b0, k1_var_max=b1, k2_var_max=b2)
    for k, v in enumerate(seq):
        tau = c.step(k * 1e-3, *v)
        assert np.all(np.isfinite(tau))
        g = c.gains
        # Each step reports the gains it used: K0 = k̄0 + ǩ0², K1 = k̄1 + ǩ1, K2 = k̄2 + ǩ2.
        assert np.all(g["K0"] <= 5.0 + b0 * b0 + 1e-12)
        assert np.all(g["K1"] <= 30.0 + b1 + 1e-12)
        assert np.all(g["K2"] <= 5.0 + b2 + 1e-12)


# Issue 12: any Python value given as a per-joint vector is either refused naming the parameter
# or read as exactly the real numbers it holds — never with another meaning (a dict's keys, a
# bool's 0/1, a complex number's real part, a masked array's hidden values).
scalars = st.one_of(
    st.floats(1.0, 100.0),
    st.integers(1, 100),
    st.booleans(),
    st.complex_numbers(max_magnitude=10.0),
    st.text(max_size=3),
    st.binary(max_size=3),
    st.none(),
)
containers = st.one_of(
    st.lists(scalars, min_size=2, max_size=2),
    st.lists(scalars, min_size=2, max_size=2).map(tuple),
    st.dictionaries(st.integers(0, 1), st.floats(1.0, 100.0), min_size=2, max_size=2),
    st.frozensets(st.floats(1.0, 100.0), min_size=2, max_size=2),
    st.lists(st.floats(1.0, 100.0), min_size=2, max_size=2).map(np.array),
    st.lists(st.floats(1.0, 100.0), min_size=2, max_size=2).map(lambda v: np.array(v, dtype=object)),
    st.lists(st.booleans(), min_size=2, max_size=2).map(np.array),
    st.lists(st.floats(1.0, 100.0), min_size=2, max_size=2).map(lambda v: np.ma.array(v, mask=[False, True])),
    scalars,
)


def _real(x: object) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool)


@settings(max_examples=300, deadline=None)
@given(value=containers)
def test_a_vector_is_its_real_numbers_or_refused(value: object) -> None:
    try:
        c = Proposed(joints=2, tau_max=value)
    except (TypeError, ValueError) as e:
        refusal = str(e)
    else:
        refusal = ""
    if refusal:
        assert "`tau_max`" in refusal, refusal
        return
    # Accepted: only a real scalar, or a plain sequence / numeric array of two reals.
    if _real(value):
        expected = [float(value), float(value)]  # type: ignore[arg-type]
    else:
        assert isinstance(value, list | tuple | np.ndarray), type(value)
        assert not isinstance(value, np.ma.MaskedArray)
        items = list(value)
        assert all(_real(x) or (isinstance(x, np.floating | np.integer)) for x in items), items
        expected = [float(x) for x in items]
    assert c.tau_max.tolist() == expected
