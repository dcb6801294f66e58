"""The Result object (tlsmc.result): arrays, metrics, saving, plotting; and the progress bar."""

from __future__ import annotations

import gc
import io
import json

import numpy as np
import pytest
from matplotlib.figure import Figure

import tlsmc
from tlsmc import ParameterError
from tlsmc.progress import ProgressBar


@pytest.fixture(scope="module")
def result() -> tlsmc.Result:
    return tlsmc.builtin("sim2").run("Proposed")


def test_signal_lookup(result):
    np.testing.assert_array_equal(result.signal("K1"), result.gains["K1"])
    np.testing.assert_array_equal(result.signal("tau_d"), result.tau_d)
    assert set(result.signals()) == {"t", *tlsmc.result.SIGNALS, "K0", "K1", "K2"}
    with pytest.raises(ParameterError, match="`name` = 'torque'"):
        result.signal("torque")
    assert repr(result) == "<Result sim2/Proposed: 10000 samples, 2 joints>"


def test_arrays_are_read_only_views_of_the_record(result):
    # Zero-copy: every array of a Result is the record's own memory, not a copy of it ...
    for name, arr in result.signals().items():
        again = result.record.signal(name)
        assert np.shares_memory(arr, again), name
        assert arr.__array_interface__["data"][0] == again.__array_interface__["data"][0], name
        assert arr.dtype == np.float64, name
        assert arr.flags.c_contiguous, name
        # ... and NumPy refuses to write to it, or to make it writeable again.
        assert not arr.flags.writeable, name
        with pytest.raises(ValueError, match="read-only"):
            arr[0] = 1.0
        with pytest.raises(ValueError, match="WRITEABLE"):
            arr.flags.writeable = True
    assert result.theta.shape == (len(result), 2)
    assert result.t.shape == (len(result),)
    # The memory outlives the Result and its record while an array points into it.
    run = tlsmc.builtin("sim2").run("PPPD")
    tau, want = run.tau, run.tau.copy()
    del run
    gc.collect()
    np.testing.assert_array_equal(tau, want)
    # A copy is an ordinary writeable array.
    mine = result.e.copy()
    mine[0, 0] += 1.0
    assert mine.flags.writeable
    assert mine[0, 0] != result.e[0, 0]


def test_metrics(result):
    m = result.metrics((6.0, 6.5))
    assert m.window == (6.0, 6.5)
    assert m.samples == 501
    d = m.to_dict()
    assert json.loads(json.dumps(d)) == d
    assert all(isinstance(v, float) for v in d["ma_deg"])
    with pytest.raises(ParameterError, match="window"):
        result.metrics((8.0, 5.0))
    with pytest.raises(ParameterError, match="window"):
        result.metrics((float("nan"), 5.0))


def test_save_npz(result, tmp_path):
    path = tmp_path / "r.npz"
    result.save_npz(path)
    with np.load(path) as f:
        assert str(f["scenario"]) == "sim2"
        assert str(f["controller"]) == "Proposed"
        np.testing.assert_array_equal(f["e"], result.e)
        np.testing.assert_array_equal(f["gain_K2"], result.gains["K2"])
        np.testing.assert_array_equal(f["t"], result.t)


def test_save_csv(result, tmp_path):
    path = tmp_path / "r.csv"
    result.save_csv(path)
    header = path.read_text().splitlines()[0].split(",")
    assert header[:3] == ["t", "theta_1", "theta_2"]
    assert header[-2:] == ["K2_1", "K2_2"]
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    assert data.shape == (10_000, len(header))
    np.testing.assert_array_equal(data[:, header.index("tau_2")], result.tau[:, 1])  # %.17g is exact
    np.testing.assert_array_equal(data[:, 0], result.t)


def test_plot_returns_the_figure(result, tmp_path):
    fig = result.plot()
    assert isinstance(fig, Figure)
    # tracking, peak error, torque, sliding variable and each gain (K0, K1, K2), per joint.
    assert len(fig.axes) == 7 * 2
    assert fig.legends, "one legend for the figure"
    labels = [ax.get_ylabel() for ax in fig.axes]
    assert all("(" in label for label in labels), labels  # every axis has its unit
    path = tmp_path / "r.png"
    fig.savefig(path)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_progress_bar_on_a_terminal_redraws_in_place():
    class Tty(io.StringIO):
        def isatty(self) -> bool:
            return True

    out = Tty()
    with ProgressBar(10, "work", stream=out, min_interval=0.0) as bar:
        for _ in range(10):
            bar.advance()
    text = out.getvalue()
    assert text.count("\r") >= 10
    assert "100.0%" in text
    assert text.endswith("\n")
    plain = io.StringIO()
    bar = ProgressBar(5, "job", stream=plain)
    bar.advance(2)
    bar.__exit__(KeyboardInterrupt, KeyboardInterrupt(), None)
    bar.close()  # idempotent
    lines = plain.getvalue().splitlines()
    assert lines[0] == "job: started (5 steps)"
    assert len(lines) == 2
    assert lines[1].startswith("job: stopped (2/5)")
    with pytest.raises(ValueError, match="total"):
        ProgressBar(-1, "x", stream=plain)


def test_save_mcap_reads_back_every_row(result, tmp_path):
    mcap_reader = pytest.importorskip("mcap.reader")
    path = tmp_path / "r.mcap"
    result.save_mcap(path)
    channels = {**tlsmc.result.MCAP_CHANNELS, tlsmc.result.MCAP_GAINS: result.gain_names}
    # Every recorded signal and gain is on exactly one channel.
    on_channels = sorted(n for names in channels.values() for n in names)
    assert on_channels == sorted([*tlsmc.result.SIGNALS, *result.gain_names])
    rows: dict[str, list[dict]] = {topic: [] for topic in channels}
    with path.open("rb") as f:
        reader = mcap_reader.make_reader(f)
        summary = reader.get_summary()
        assert {c.topic for c in summary.channels.values()} == set(channels)
        for schema in summary.schemas.values():
            assert schema.encoding == "jsonschema"
            assert json.loads(schema.data)["type"] == "object"
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        assert meta["tlsmc"]["scenario"] == "sim2"
        assert meta["tlsmc"]["controller"] == "Proposed"
        for _schema, channel, message in reader.iter_messages(log_time_order=True):
            assert channel.message_encoding == "json"
            msg = json.loads(message.data)
            assert message.log_time == round(msg["t"] * 1e9)
            rows[channel.topic].append(msg)
    for topic, names in channels.items():
        got = rows[topic]
        assert len(got) == len(result), topic
        np.testing.assert_array_equal([m["t"] for m in got], result.t)
        for n in names:
            np.testing.assert_array_equal(np.array([m[n] for m in got]), result.signal(n), err_msg=f"{topic} {n}")
