"""tlsmc.run_batch (crates/tlsmc-py/src/batch.rs and overrides.rs, python/tlsmc/study/batch.py): rows,
errors, overrides, determinism across worker counts, records, progress and the metrics of every Result."""

import math

import numpy as np
import pytest

import tlsmc
from conftest import sigint_default
from tlsmc import ParameterError
from tlsmc.study.batch import METRIC_NAMES, SCENARIO_OPTIONS


@pytest.fixture(scope="module")
def short():
    """sim2 cut to 7 s (the pulse at 6.0-6.2 s stays in) with a 5-7 s window: quick runs."""
    return tlsmc.Scenario(tlsmc.sim2().raw.variant({"loop.duration": 7.0}))


WINDOW = (5.0, 7.0)


def test_rows_match_lone_runs_exactly(short):
    table = tlsmc.run_batch([(short, c) for c in tlsmc.CONTROLLERS], window=WINDOW, progress=False)
    assert len(table) == 4
    assert table.failures == 0
    assert list(table["controller"]) == list(tlsmc.CONTROLLERS)
    for i, c in enumerate(tlsmc.CONTROLLERS):
        m = short.run(c).metrics(WINDOW)
        for name in METRIC_NAMES:
            np.testing.assert_array_equal(table[name][i], getattr(m, name), err_msg=f"{c} {name}")
        assert table["samples"][i] == m.samples


def test_same_numbers_whatever_the_worker_count(short):
    runs = [(short, c, {"plant.scale.mass": f}) for f in (0.9, 1.1, 1.3) for c in ("Proposed", "PPPD")]
    one = tlsmc.run_batch(runs, workers=1, window=WINDOW, progress=False)
    two = tlsmc.run_batch(runs, workers=2, window=WINDOW, progress=False)
    every = tlsmc.run_batch(runs, window=WINDOW, progress=False)
    for name in METRIC_NAMES:
        np.testing.assert_array_equal(one[name], two[name])
        np.testing.assert_array_equal(one[name], every[name])


def test_a_failed_run_is_a_row_with_its_error(short):
    runs = [
        (short, "Proposed", {"k0_bar": -1.0}),
        (short, "PPPD", {"plant.scale.mass": -1.0}),
        (short, "RLTDE", {"sensor.delay": 99}),
        (short, "MLTDE", {"k0": 1e12, "plant.scale.mass": 0.01}),
        (short, "Proposed"),
    ]
    t = tlsmc.run_batch(runs, window=WINDOW, progress=False)
    assert t["error_type"][:3] == ["ParameterError"] * 3
    assert "k0_bar" in t["error"][0]
    assert "plant.scale.mass" in t["error"][1]
    assert "sensor.delay" in t["error"][2]
    assert t["error"][4] is None
    assert t.ok[4]
    assert np.isnan(t["rms_deg"][0]).all()
    # The batch went on after the failures and the last run is the lone run.
    np.testing.assert_array_equal(t["rms_deg"][4], short.run("Proposed").metrics(WINDOW).rms_deg)


def test_runs_sharing_a_pack_are_each_their_lone_run(short):
    # Consecutive 2-DOF runs go side by side in SIMD lanes (a pack of tlsmc_core::sim::LANES = 4,
    # then a pair, then one alone): different plants, controllers and references, a neighbour
    # that diverges, and a pair whose runs differ in length.
    shorter = tlsmc.Scenario(short.raw.variant({"loop.duration": 6.5}))
    d = short.to_dict()
    d["reference"]["amplitude"] = [0.5, 0.4]
    other_path = tlsmc.Scenario.from_dict(d)
    runs = [
        (short, "PPPD", {"plant.scale.mass": 0.8}),
        (short, "Proposed", {"plant.scale.mass": 1.2, "sensor.noise_theta": 1e-5}),
        (short, "MLTDE", {"k0": 1e12, "plant.scale.mass": 0.01}),
        (other_path, "RLTDE", {"plant.scale.friction": 1.5}),
        (shorter, "MLTDE"),
        (short, "Proposed", {"actuator.delay": 2}),
        (short, "PPPD"),
    ]
    t = tlsmc.run_batch(runs, window=(5.0, 6.5), progress=False)
    for i, (s, c, *o) in enumerate(runs):
        given = o[0] if o else {}
        keys = {k if k in SCENARIO_OPTIONS else f"controller.{c.lower()}.{k}": v for k, v in given.items()}
        lone = tlsmc.Scenario(s.raw.variant(keys))
        if t["error"][i] is not None:
            with pytest.raises(tlsmc.TlsmcError):
                lone.run(c)
            continue
        m = lone.run(c).metrics((5.0, 6.5))
        for name in METRIC_NAMES:
            np.testing.assert_array_equal(t[name][i], getattr(m, name), err_msg=f"run {i} {c} {name}")
    assert t["error_type"][2] is not None
    assert t.failures == 1


def test_unknown_names_raise_before_any_run(short):
    with pytest.raises(ParameterError, match=r"run 1: override `k0_barr`: unknown"):
        tlsmc.run_batch([(short, "Proposed"), (short, "Proposed", {"k0_barr": 1.0})], progress=False)
    with pytest.raises(ParameterError, match=r"run 0: controller 'LQR'"):
        tlsmc.run_batch([(short, "LQR")], progress=False)
    with pytest.raises(ParameterError, match="keep"):
        tlsmc.run_batch([(short, "Proposed")], keep="all")
    with pytest.raises(ParameterError, match="workers"):
        tlsmc.run_batch([(short, "Proposed")], workers=0)
    with pytest.raises(ParameterError, match="window"):
        tlsmc.run_batch([(short, "Proposed")], window=(8.0, 5.0))
    # The Rust side names unknown keys on its own too (a generator skips the Python check).
    with pytest.raises(ParameterError, match="unknown"):
        tlsmc.run_batch(((short, "PPPD", {"kp2": 1.0}) for _ in range(2)), progress=False)
    with pytest.raises(TypeError, match=r"sensor\.delay"):
        tlsmc.run_batch([(short, "PPPD", {"sensor.delay": 1.5})], progress=False)
    # Pulses per revolution are a count.
    with pytest.raises(TypeError, match=r"sensor\.ppr"):
        tlsmc.run_batch([(short, "PPPD", {"sensor.ppr": 2048.5})], progress=False)
    with pytest.raises(ParameterError, match=r"`sensor\.ppr` = 0: must be an integer in 1\.\."):
        tlsmc.run_batch([(short, "PPPD", {"sensor.ppr": 0})], progress=False)


def test_controller_parameters_by_full_key_and_scenario_options(short):
    runs = [
        (short, "Proposed", {"controller.proposed.k1_bar": 60.0}),
        (short, "Proposed", {"k1_bar": 60.0}),
        (short, "Proposed", {"sensor.noise_theta": 1e-4, "sensor.noise_seed": 5, "actuator.delay": 1}),
    ]
    t = tlsmc.run_batch(runs, window=WINDOW, progress=False)
    np.testing.assert_array_equal(t["rms_deg"][0], t["rms_deg"][1])
    base = short.run("Proposed").metrics(WINDOW).rms_deg
    assert not np.array_equal(t["rms_deg"][0], base)
    variant = short.raw.variant({"sensor.noise_theta": 1e-4, "sensor.noise_seed": 5, "actuator.delay": 1})
    np.testing.assert_array_equal(t["rms_deg"][2], tlsmc.Scenario(variant).run("Proposed").metrics(WINDOW).rms_deg)
    assert set(SCENARIO_OPTIONS) >= {"plant.scale.mass", "plant.payload.mass", "sensor.delay", "actuator.delay"}


def test_records_are_kept_when_asked_and_match(short):
    t = tlsmc.run_batch([(short, "RLTDE"), (short, "RLTDE", {"kc0": 1.0})], keep="records", progress=False)
    assert t.records is not None
    assert len(t.records) == 2
    rec = t.records[0]
    assert isinstance(rec, tlsmc.Result)
    assert len(rec) == short.samples
    np.testing.assert_array_equal(rec.e, short.run("RLTDE").e)


def test_mixed_joint_counts_pad_with_nan(short):
    t = tlsmc.run_batch([(short, "PPPD"), (tlsmc.experiment(), "PPPD")], progress=False)
    assert list(t["joints"]) == [2, 1]
    assert t["rms_deg"].shape == (2, 2)
    assert math.isnan(t["rms_deg"][1, 1])


def test_progress_is_one_count_for_the_batch(short):
    seen = []
    tlsmc.run_batch([(short, "PPPD")] * 3, window=WINDOW, progress=lambda d, n: seen.append((d, n)))
    assert seen[-1] == (3, 3)
    assert all(n == 3 for _, n in seen)


def test_csv_has_a_row_per_run(short, tmp_path):
    t = tlsmc.run_batch([(short, "PPPD"), (short, "PPPD", {"kp": -1.0})], window=WINDOW, progress=False)
    path = tmp_path / "t.csv"
    t.save_csv(path)
    lines = path.read_text().splitlines()
    assert lines[0].startswith("scenario,controller,joints,samples,ma_deg_1,ma_deg_2")
    assert len(lines) == 3
    assert "ParameterError" in lines[2]


def test_result_metrics_have_every_field_with_a_recovery_after_the_pulse():
    m = tlsmc.sim2().run("Proposed").metrics()
    for name in METRIC_NAMES:
        assert getattr(m, name).shape == (2,)
    assert np.all(np.isfinite(m.recovery_s))
    assert np.all(m.recovery_s >= 0)
    assert np.all(np.isnan(tlsmc.sim1().run("Proposed").metrics().recovery_s))
    assert np.all(m.saturation >= 0)
    assert np.all(m.saturation <= 1)


def test_scenario_file_options_round_trip(tmp_path):
    d = tlsmc.sim1().to_dict()
    d["plant"]["scale"] = {"mass": 1.2, "friction": 0.5}
    d["plant"]["payload"] = {"mass": 0.5}
    d["sensor"].update(delay=2, noise_theta=1e-4, noise_seed=3)
    d["actuator"] = {"delay": 1}
    s = tlsmc.Scenario.from_dict(d)
    assert (s.raw.measurement_delay, s.raw.torque_delay, s.raw.noise_seed) == (2, 1, 3)
    assert s.raw.plant.params["m2"] == pytest.approx(5.0 * 1.2 + 0.5)
    again = tlsmc.Scenario.from_toml_string(s.to_toml())
    np.testing.assert_array_equal(again.run("PPPD").e, s.run("PPPD").e)
    d["plant"]["scale"] = {"mass": -1.0}
    with pytest.raises(tlsmc.ScenarioError, match=r"plant.scale.mass"):
        tlsmc.Scenario.from_dict(d)


def test_ctrl_c_stops_a_batch(tmp_path):
    """A real SIGINT to a process in the middle of a long batch ends it with KeyboardInterrupt."""
    import signal
    import subprocess
    import sys
    import time

    code = (
        "import sys, tlsmc\n"
        "s = tlsmc.sim1()\n"
        "print('started', flush=True)\n"
        "tlsmc.run_batch([(s, 'Proposed')] * 4000, progress=False)\n"
        "print('finished', flush=True)\n"
    )
    p = subprocess.Popen(
        [sys.executable, "-c", code],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=sigint_default,
    )
    try:
        assert p.stdout is not None
        assert p.stdout.readline().strip() == "started"
        time.sleep(1.0)
        p.send_signal(signal.SIGINT)
        out, err = p.communicate(timeout=30)
    finally:
        if p.poll() is None:
            p.kill()
    assert "finished" not in out
    assert "KeyboardInterrupt" in err
