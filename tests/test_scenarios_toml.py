"""TOML scenario files (tlsmc.scenarios): round trip, and every refusal naming file, key and rule."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import tlsmc
from tlsmc import ScenarioError, _tlsmc
from tlsmc.scenario_file.rules import MAX_FILE_BYTES
from tlsmc.scenarios import Scenario


@pytest.mark.parametrize("name", ["sim1", "sim2", "experiment", "long-run"])
def test_round_trip_runs_identically(name, tmp_path):
    sc = tlsmc.builtin(name, duration=20.0) if name == "long-run" else tlsmc.builtin(name)
    path = tmp_path / f"{name}.toml"
    sc.save_toml(path)
    back = tlsmc.load(path)
    assert back.to_dict() == sc.to_dict()
    for kind in tlsmc.CONTROLLERS:
        a, b = sc.run(kind), back.run(kind)
        for sig, arr in a.signals().items():
            np.testing.assert_array_equal(arr, b.signals()[sig], err_msg=f"{name}/{kind}/{sig}")


def test_a_small_hand_written_file(tmp_path):
    path = tmp_path / "mine.toml"
    path.write_text(
        """
name = "hand"
controllers = ["proposed", "PPPD"]
[plant]
model = "joint-one"
j = 0.2
[loop]
duration = 2.0
tau_max = 30
[reference]
amplitude = 0.5
omega = 1.0
[sensor]
model = "encoder"
ppr = 4096
cutoff_hz = 40.0
[disturbance]
pulses = [{ joint = 0, start = 1.0, width = 0.1, amplitude = 2.0 }]
[disturbance.poisson]
rate = 1.0
amplitude = 1.0
width = [0.01, 0.02]
seed = 7
[controller.proposed]
m_bar = 0.03
k1_bar = [20.0]
"""
    )
    sc = tlsmc.load(path)
    assert sc.controllers == ("Proposed", "PPPD")
    assert sc.joints == 1
    assert sc.samples == 2000
    assert sc.raw.plant.params["j"] == 0.2
    assert sc.raw.quantum == pytest.approx(2 * np.pi / 4096)
    assert len(sc.raw.disturbance) > 1
    p = sc.controller("Proposed").params
    np.testing.assert_array_equal(p["m_bar"], [0.03])
    np.testing.assert_array_equal(p["tau_max"], [30.0])
    np.testing.assert_array_equal(sc.controller("RLTDE").params["m_bar"], [0.01])  # no table: Table 2
    results = sc.run_all()
    assert list(results) == ["Proposed", "PPPD"]


BASE = """
[plant]
model = "two-link"
[loop]
duration = 1.0
tau_max = 200.0
[reference]
amplitude = [0.6, 0.5]
omega = 1.0
"""


@pytest.mark.parametrize(
    ("extra", "pattern"),
    [
        ('colour = "red"', r"`colour`: unknown key \(allowed here: name, controllers, plant"),
        ("[initial]\ntheta = [0.1, 0.2, 0.3]", r"`initial.theta`: has 3 values: must be one number or 2"),
        ("[initial]\ntheta = [0.1, true]", r"`initial.theta\[1\]` = True: must be a number"),
        ('[initial]\ntheta = "up"', r"`initial.theta` = 'up': must be a number or a list of 2 numbers"),
        ("[initial]\nthetta = 0.0", r"`initial.thetta`: unknown key \(allowed here: theta, theta_dot\)"),
        (
            "[controller.proposed]\nm_bar = -1.0",
            r"\[controller.proposed\]: parameter `m_bar\[0\]` = -1: must be finite and > 0",
        ),
        ("[controller.proposed]\nmbar = 0.01", r"`controller.proposed.mbar`: unknown key"),
        ("[controller.lqr]\nk = 1", r"`controller.lqr`: unknown key \(allowed here: rltde, pppd, mltde, proposed\)"),
        ("[controller.proposed]\np1 = 1000001", r"`controller.proposed.p1` = 1000001: must be an integer in 1..=999"),
        ("[controller.proposed]\np1 = 5.0", r"`controller.proposed.p1` = 5.0: must be an integer"),
        ('[sensor]\nmodel = "camera"', r"`sensor.model` = 'camera': must be \"ideal\" or \"encoder\""),
        ('[sensor]\nmodel = "encoder"', r"`sensor`: an encoder needs exactly one of `quantum`"),
        ('[sensor]\nmodel = "ideal"\ncutoff_hz = 5.0', r"`sensor.cutoff_hz`: unknown key"),
        ('[sensor]\nmodel = "encoder"\nppr = 5760.5', r"`sensor.ppr` = 5760.5: must be an integer"),
        ('[sensor]\nmodel = "encoder"\nppr = 0', r"`sensor.ppr` = 0: must be an integer in 1..="),
        (
            "[disturbance]\npulses = [{ joint = 2, start = 0.0, width = 1.0, amplitude = 1.0 }]",
            r"`disturbance.pulses\[0\].joint` = 2: must be an integer in 0..=1",
        ),
        (
            "[disturbance]\npulses = [{ joint = 0, start = 0.0, width = 1.0 }]",
            r"`disturbance.pulses\[0\].amplitude`: is required",
        ),
        (
            "[disturbance.poisson]\nrate = 1e12\namplitude = 1.0\nwidth = [0.1, 0.2]",
            r"`disturbance.poisson.rate` = 1000000000000.0: rate × duration",
        ),
        (
            "[disturbance.poisson]\nrate = 1.0\namplitude = 1.0\nwidth = 0.1",
            r"`disturbance.poisson.width` = 0.1: must be \[min, max\]",
        ),
        ("[initial]\ntheta = " + "9" * 400, r"`initial.theta` = 9+\.\.\.: is too large for a floating-point number"),
        ("[controller.rltde]\nchi = -" + "9" * 400, r"`controller.rltde.chi` = -9+\.\.\.: is too large"),
        ("controllers = []", r"`controllers` = \[\]: must be a non-empty list"),
        ('controllers = ["LQR"]', r"`controllers\[0\]` = 'LQR': must be one of RLTDE, PPPD, MLTDE, Proposed"),
        ('name = "' + "x" * 300 + '"', r"`name` = 'x+\.\.\.: must be 1 to 200 letters, digits"),
    ],
)
def test_bad_files_name_the_file_key_and_rule(tmp_path, extra, pattern):
    path = tmp_path / "bad.toml"
    # Top-level keys must come before the first table.
    top = "\n".join(line for line in extra.splitlines() if not extra.startswith("["))
    tables = extra if extra.startswith("[") else ""
    path.write_text(top + "\n" + BASE + "\n" + tables + "\n")
    with pytest.raises(ScenarioError, match=pattern) as info:
        tlsmc.load(path)
    assert str(info.value).startswith(str(path) + ": ")
    assert isinstance(info.value, ValueError)


@pytest.mark.parametrize(
    ("text", "pattern"),
    [
        (
            "[loop]\nduration = 1.0\ntau_max = 1.0\n[reference]\namplitude=1\nomega=1",
            r"`plant`: this table is required",
        ),
        ('[plant]\nmodel = "scara"', r"`plant.model` = 'scara': must be one of two-link, joint-one"),
        ('[plant]\nmodel = "two-link"\nm9 = 1.0', r"`plant.m9`: unknown key"),
        ('[plant]\nmodel = "two-link"\nm2 = -5.0\n', r"\[plant\]: parameter `m2` = -5: must be finite and > 0"),
        (
            BASE.replace("duration = 1.0", "duration = 1e9"),
            r"`loop.duration` = 1000000000.0: duration / ts = 1e\+12 samples",
        ),
        (
            BASE.replace("duration = 1.0", "duration = 1.0\nsubsteps = 100000"),
            r"`loop.substeps` = 100000: must be an integer in 1..=1000",
        ),
        (BASE.replace("duration = 1.0", "duration = nan"), r"`loop.duration` = nan: must not be NaN"),
        (BASE.replace("duration = 1.0", "duration = inf"), r"`loop.duration` = inf: duration / ts"),
        (BASE.replace("tau_max = 200.0\n", ""), r"`loop.tau_max`: is required"),
        ("plant = 5", r"`plant`: this table is required"),
        ("[plant\nmodel=1", r"not valid TOML"),
        ("x = " + "9" * 5000, r"not valid TOML: Exceeds the limit"),
    ],
)
def test_more_bad_files(tmp_path, text, pattern):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ScenarioError, match=pattern):
        tlsmc.load(path)


def test_unreadable_huge_and_binary_files(tmp_path):
    with pytest.raises(ScenarioError, match=r"missing.toml: cannot read"):
        tlsmc.load(tmp_path / "missing.toml")
    big = tmp_path / "big.toml"
    big.write_bytes(b"#" * (MAX_FILE_BYTES + 10))
    with pytest.raises(ScenarioError, match="larger than"):
        tlsmc.load(big)
    binary = tmp_path / "bin.toml"
    binary.write_bytes(b"\xff\xfe\x00name")
    with pytest.raises(ScenarioError, match="not UTF-8"):
        tlsmc.load(binary)
    with pytest.raises(ScenarioError, match=r"<string>: `plant`"):
        Scenario.from_toml_string("")
    deep = tmp_path / "deep.toml"
    deep.write_text("x = " + "[" * 100_000)
    with pytest.raises(ScenarioError, match="nested too deeply"):
        tlsmc.load(deep)
    with pytest.raises(ScenarioError, match=r"`initial.theta\[0\]` = \[\[0.0\]\]: must be a number"):
        Scenario.from_toml_string(BASE + "[initial]\ntheta = [[[0.0]], 1.0]")


def test_toml_text_is_plain_data():
    text = tlsmc.builtin("sim2").to_toml()
    assert text.startswith("# tlsmc scenario 'sim2'")
    assert "[controller.proposed]" in text
    assert "pulses = [\n    { joint = 1, start = 6.0, width = 0.2, amplitude = 100.0 },\n]" in text
    import tomllib

    doc = tomllib.loads(text)
    assert doc["loop"] == {"ts": 0.001, "substeps": 5, "duration": 10.0, "tau_max": [200.0, 200.0]}


finite = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False, allow_infinity=False)
positive = st.floats(min_value=1e-6, max_value=1e3, allow_nan=False)


@settings(max_examples=40, deadline=None)
@given(
    amplitude=st.lists(finite, min_size=2, max_size=2),
    omega=positive,
    theta0=st.lists(finite, min_size=2, max_size=2),
    m2=positive,
    k1_bar=st.floats(min_value=0.0, max_value=1e4),
    boundary=st.one_of(st.none(), positive),
    pulses=st.lists(st.tuples(st.integers(0, 1), st.floats(0.0, 5.0), positive, finite), max_size=5),
    encoder=st.one_of(st.none(), st.tuples(positive, st.one_of(positive, st.just(float("inf"))))),
)
def test_any_valid_scenario_survives_the_round_trip(amplitude, omega, theta0, m2, k1_bar, boundary, pulses, encoder):
    quantum, cutoff = encoder if encoder else (None, float("inf"))
    raw = _tlsmc.RawScenario(
        "prop",
        _tlsmc.TwoLink(m2=m2),
        _tlsmc.Sinusoid(amplitude, omega),
        theta0=theta0,
        duration=1.0,
        tau_max=100.0,
        disturbance=_tlsmc.PulseTrain(pulses, joints=2),
        quantum=quantum,
        cutoff_hz=cutoff,
        proposed=tlsmc.Proposed(k1_bar=k1_bar, boundary_layer=boundary, tau_max=100.0),
    )
    sc = Scenario(raw)
    back = Scenario.from_toml_string(sc.to_toml())
    assert back.to_dict() == sc.to_dict()
    assert back.to_toml() == sc.to_toml()


def _leaves(d: object, path: tuple[object, ...] = ()) -> list[tuple[object, ...]]:
    """Every key path of a scenario document, tables and values alike."""
    out: list[tuple[object, ...]] = [path] if path else []
    if isinstance(d, dict):
        for k, v in d.items():
            out += _leaves(v, (*path, k))
    elif isinstance(d, list):
        for i, v in enumerate(d):
            out += _leaves(v, (*path, i))
    return out


def _replaced(doc: object, path: tuple[object, ...], value: object) -> object:
    import copy

    doc = copy.deepcopy(doc)
    target = doc
    for k in path[:-1]:
        target = target[k]  # type: ignore[index]
    target[path[-1]] = value  # type: ignore[index]
    return doc


WRONG_VALUES = [
    ["two-link"],
    {"a": 1},
    {},
    [],
    True,
    "text",
    1979,
    -1.5,
    float("nan"),
    float("inf"),
    10**30,
    [[1.0]],
    [{"x": 1}],
    __import__("datetime").datetime(1979, 5, 27),
    __import__("datetime").time(7, 32),
]


@pytest.mark.parametrize("name", ["sim2", "experiment"])
def test_a_wrong_type_anywhere_is_a_scenario_error_naming_the_file(name):
    """Every key of a full scenario, replaced by every kind of wrong value (what `tomllib` can
    give): the reader answers with a scenario or a ScenarioError naming the file — never another
    exception (issue 12: `model = ["two-link"]` used to be a TypeError traceback)."""
    d = tlsmc.builtin(name).to_dict()
    d["disturbance"]["poisson"] = {"joint": 0, "rate": 0.5, "amplitude": 1.0, "width": [0.1, 0.2], "seed": 3}
    d["sensor"] = {"model": "encoder", "ppr": 5760, "cutoff_hz": 50.0}
    checked = 0
    for path in _leaves(d):
        for value in WRONG_VALUES:
            message = ""
            try:
                Scenario.from_dict(_replaced(d, path, value), source="wrong.toml")
            except ScenarioError as e:
                message = str(e)
            if message:
                assert message.startswith("wrong.toml: "), (path, value, message)
                assert "\n" not in message, (path, value, message)
            checked += 1
    assert checked > 500
