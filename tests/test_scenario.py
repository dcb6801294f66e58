"""Whole runs (crates/tlsmc-py/src/scenario.rs and tlsmc.scenarios): built-ins, records, the
Python one-sample loop against the Rust run, progress, Ctrl-C, threads."""

from __future__ import annotations

import os
import signal
import threading
import time

import numpy as np
import pytest

import tlsmc
from conftest import python_loop
from tlsmc import DivergedError, ParameterError, PulseTrain, Sinusoid, TwoLink, _tlsmc


def test_builtins_are_the_core_scenarios():
    s1 = tlsmc.builtin("sim1")
    assert (s1.name, s1.joints, s1.duration, s1.ts, s1.samples) == ("sim1", 2, 10.0, 1e-3, 10_000)
    np.testing.assert_array_equal(s1.raw.theta0, [0.1, 0.4])
    assert s1.raw.quantum is None
    s2 = tlsmc.builtin("sim2")
    assert s2.raw.disturbance.pulses == [(1, 6.0, 0.2, 100.0)]
    ex = tlsmc.builtin("experiment")
    assert ex.joints == 1
    assert ex.raw.quantum == pytest.approx(2 * np.pi / 5760)
    assert ex.raw.cutoff_hz == 50.0
    np.testing.assert_array_equal(ex.controller("Proposed").params["m_bar"], [0.02])
    lr = tlsmc.builtin("long-run", duration=30.0, seed=3)
    assert lr.duration == 30.0
    assert len(lr.raw.disturbance) > 0
    assert tlsmc.builtin("long_run", duration=30.0, seed=3).raw.disturbance.pulses == lr.raw.disturbance.pulses
    assert tlsmc.sim2().to_dict() == s2.to_dict()
    assert tlsmc.experiment().to_dict() == ex.to_dict()
    assert tlsmc.long_run(30.0, 3).to_dict() == lr.to_dict()
    assert tlsmc.sim1().name == "sim1"
    with pytest.raises(ParameterError, match="must be one of sim1, sim2, experiment, long-run"):
        tlsmc.builtin("sim3")
    with pytest.raises(ParameterError, match="apply only to long-run"):
        tlsmc.builtin("sim1", seed=2)
    with pytest.raises(ParameterError, match="`duration` = -1"):
        tlsmc.builtin("long-run", duration=-1.0)


def test_a_run_records_every_signal(sim1):
    r = sim1.run("Proposed")
    assert isinstance(r, tlsmc.Result)
    assert len(r) == 10_000
    assert r.t.shape == (10_000,)
    for name in (
        "theta",
        "theta_dot",
        "theta_measured",
        "theta_dot_measured",
        "theta_d",
        "e",
        "tau",
        "tau_d",
        "s",
        "tde",
    ):
        assert getattr(r, name).shape == (10_000, 2), name
    assert list(r.gains) == ["K0", "K1", "K2"]
    np.testing.assert_allclose(r.e, r.theta - r.theta_d, atol=0)
    np.testing.assert_array_equal(r.t[:3], [0.0, 1e-3, 2e-3])
    np.testing.assert_array_equal(r.gains["K0"][0], [5.0, 5.0])
    m = r.metrics()
    assert m.samples == 3001
    assert m.ma_deg.shape == (2,)
    assert np.all(m.rms_deg <= m.ma_deg)
    e_deg = np.rad2deg(r.e[(r.t >= 5.0 - 1e-9) & (r.t <= 8.0 + 1e-9)])
    np.testing.assert_allclose(m.ma_deg, np.abs(e_deg).max(axis=0), rtol=1e-12)
    np.testing.assert_allclose(m.rms_deg, np.sqrt((e_deg**2).mean(axis=0)), rtol=1e-10)
    with pytest.raises(ParameterError, match="contains no samples"):
        r.metrics((20.0, 30.0))
    with pytest.raises(ParameterError, match='`controller` = "LQR"'):
        sim1.run("LQR")


@pytest.mark.parametrize(
    ("name", "kind"),
    [("sim1", "Proposed"), ("sim2", "RLTDE"), ("sim2", "Proposed"), ("experiment", "MLTDE"), ("experiment", "PPPD")],
)
def test_python_loop_matches_the_rust_run_sample_for_sample(name, kind):
    sc = tlsmc.builtin(name)
    rust = sc.run(kind)
    py = python_loop(sc, kind)
    for signal_name in ("theta", "theta_dot", "e", "tau", "s"):
        np.testing.assert_array_equal(py[signal_name], getattr(rust, signal_name), err_msg=signal_name)
    for g in rust.gain_names:
        np.testing.assert_array_equal(py[g], rust.gains[g], err_msg=g)


def test_a_scenario_built_from_parts():
    sc = _tlsmc.RawScenario(
        "mine",
        TwoLink(m2=4.0),
        Sinusoid([0.3, 0.2], 1.0),
        theta0=[0.0, 0.0],
        duration=2.0,
        tau_max=150.0,
        disturbance=PulseTrain([(0, 1.0, 0.1, 5.0)], joints=2),
        proposed=tlsmc.Proposed(k1_bar=40.0, tau_max=150.0),
    )
    assert sc.samples == 2000
    np.testing.assert_array_equal(sc.controller("proposed").params["k1_bar"], [40.0, 40.0])
    np.testing.assert_array_equal(sc.controller("rltde").params["tau_max"], [150.0, 150.0])
    r = tlsmc.Scenario(sc).run("Proposed")
    assert r.tau_d[1000, 0] == 5.0
    with pytest.raises(ParameterError, match="`reference` has 1 joint: must match the plant's 2"):
        _tlsmc.RawScenario("x", TwoLink(), Sinusoid(1.0, 1.0, joints=1), theta0=0.0, duration=1.0, tau_max=1.0)
    with pytest.raises(ParameterError, match="`Proposed` has 3 joints"):
        _tlsmc.RawScenario(
            "x", TwoLink(), Sinusoid(1.0, 1.0), theta0=0.0, duration=1.0, tau_max=1.0, proposed=tlsmc.Proposed(joints=3)
        )
    with pytest.raises(TypeError, match="parameter `rltde`: expected a RLTDE controller, got Proposed"):
        _tlsmc.RawScenario(
            "x", TwoLink(), Sinusoid(1.0, 1.0), theta0=0.0, duration=1.0, tau_max=1.0, rltde=tlsmc.Proposed()
        )
    with pytest.raises(TypeError, match="parameter `plant`: expected a TwoLink, a JointOne or an Arm"):
        _tlsmc.RawScenario("x", "arm", Sinusoid(1.0, 1.0), theta0=0.0, duration=1.0, tau_max=1.0)
    with pytest.raises(ParameterError, match="`duration` = 1000000000000: must give at most 100 million samples"):
        _tlsmc.RawScenario("x", TwoLink(), Sinusoid(1.0, 1.0), theta0=0.0, duration=1e12, tau_max=1.0)
    with pytest.raises(ParameterError, match="`substeps` = 0"):
        _tlsmc.RawScenario("x", TwoLink(), Sinusoid(1.0, 1.0), theta0=0.0, duration=1.0, tau_max=1.0, substeps=0)
    mismatched = _tlsmc.RawScenario(
        "x", TwoLink(), Sinusoid(1.0, 1.0), theta0=0.0, duration=1.0, tau_max=1.0, proposed=tlsmc.Proposed(ts=2e-3)
    )
    with pytest.raises(ParameterError, match="controller sample time must equal"):
        mismatched.run("Proposed")


def test_a_diverging_run_raises_diverged_error():
    # An absurd gain with no real torque limit throws the arm out of the finite numbers.
    sc = _tlsmc.RawScenario(
        "unstable",
        TwoLink(),
        Sinusoid(0.5, 1.0),
        theta0=0.0,
        duration=5.0,
        tau_max=1e12,
        pppd=tlsmc.PPPD(kp=1e12, tau_max=1e12),
    )
    with pytest.raises(
        DivergedError, match=r"simulation diverged at t = 0.002 s: plant state `theta\[0\]` is not finite"
    ) as info:
        sc.run("PPPD")
    assert isinstance(info.value, ArithmeticError)
    assert (info.value.parameter, info.value.joint, info.value.t) == ("theta", 0, 0.002)
    # A law that overflows is refused at the step, naming the state that blew up.
    sc = _tlsmc.RawScenario(
        "overflow",
        tlsmc.JointOne(),
        Sinusoid(0.5, 1.0, joints=1),
        theta0=0.0,
        duration=5.0,
        tau_max=1e12,
        proposed=tlsmc.Proposed(joints=1, m_bar=50.0, tau_max=1e12),
    )
    with pytest.raises(tlsmc.NumericalError, match=r"`k0_var\[0\]` came out not finite; the step was refused"):
        sc.run("Proposed")


def test_progress_callback_and_its_errors(sim1):
    calls = []
    rec = sim1.raw.run("Proposed", lambda done, total: calls.append((done, total)))
    assert len(rec) == 10_000
    assert calls[0] == (1000, 10_000)
    assert calls[-1] == (10_000, 10_000)

    def stop(done, total):
        if done >= 3000:
            raise RuntimeError("stop here")

    with pytest.raises(RuntimeError, match="stop here"):
        sim1.raw.run("Proposed", stop)


def test_the_scenario_wrapper_passes_a_callback_through(sim1, capsys):
    seen = []
    r = sim1.run("MLTDE", progress=lambda done, total: seen.append(done))
    assert len(r) == 10_000
    assert seen == list(range(1000, 10_001, 1000))
    assert capsys.readouterr().err == ""


def test_progress_bar_goes_to_stderr(sim1, capsys):
    sim1.run("RLTDE", progress=True)
    err = capsys.readouterr().err
    assert "sim1/RLTDE: started (10000 steps)" in err
    assert "sim1/RLTDE: done (10000/10000)" in err
    sim1.run("RLTDE", progress=False)
    sim1.run("RLTDE")  # short: no bar by default
    assert capsys.readouterr().err == ""


@pytest.mark.skipif(not hasattr(signal, "SIGINT") or os.name != "posix", reason="needs POSIX signals")
def test_ctrl_c_stops_a_long_run(sigint_raises):
    sc = tlsmc.builtin("long-run", duration=3000.0)
    timer = threading.Timer(0.2, os.kill, (os.getpid(), signal.SIGINT))
    start = time.perf_counter()
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            sc.raw.run("Proposed")
    finally:
        timer.cancel()
    assert time.perf_counter() - start < 1.5  # stopped well before the 3000 s run's end


def test_runs_release_the_interpreter_and_are_thread_safe():
    sc = tlsmc.builtin("long-run", duration=300.0)
    ticks = 0
    done = threading.Event()

    def count():
        nonlocal ticks
        while not done.is_set():
            ticks += 1
            time.sleep(0)

    counter = threading.Thread(target=count)
    counter.start()
    try:
        results = []
        workers = [threading.Thread(target=lambda: results.append(sc.raw.run("Proposed"))) for _ in range(2)]
        for w in workers:
            w.start()
        for w in workers:
            w.join()
    finally:
        done.set()
        counter.join()
    assert ticks > 1000  # the counting thread kept running while Rust ran
    a, b = (np.asarray(r.signal("tau")) for r in results)
    np.testing.assert_array_equal(a, b)


def test_a_run_that_fails_keeps_the_samples_recorded_before_it():
    """Nothing logged is lost: a diverging run raises with `.record` holding every sample before it."""
    d = tlsmc.builtin("sim1").to_dict()
    d["loop"]["tau_max"] = [1e12, 1e12]  # an unlimited actuator, and a TDE inertia 500× Table 2's
    d["controller"] = {"proposed": {"m_bar": 5.0}}
    sc = tlsmc.Scenario.from_dict(d)
    with pytest.raises(tlsmc.DivergedError, match="diverged") as info:
        sc.run("Proposed", progress=False)
    rec = info.value.record
    assert rec is not None
    assert 0 < len(rec) < sc.samples
    assert np.all(np.isfinite(np.asarray(rec.signal("e"))))
    assert tlsmc.ParameterError("x").record is None  # other errors carry no record
