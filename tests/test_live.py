"""The live view (`tlsmc bridge --foxglove`, tlsmc.rt.live): a WebSocket client speaking the Foxglove
SDK's protocol (subprotocol `foxglove.sdk.v1`, the `websockets` package) subscribes to every
channel the bridge advertises while it runs against `tlsmc target` over loopback UDP, and receives
each at the loop rate with the MCAP log's content; the address rules. Everything binds 127.0.0.1.
The jitter with and without the view is a benchmark (benches/live_jitter.py, BENCHMARKS.md §28):
a ratio measured on a shared machine is noise here, what is checked is what cannot be."""

from __future__ import annotations

import json
import signal
import subprocess
from pathlib import Path

import numpy as np
import pytest
from live_client import TOPICS, Client
from test_bridge import CLEAN_RUN_SLACK, LO, TLSMC, free_port, spawn  # noqa: F401  (spawn: a fixture)

from tlsmc._tlsmc import ParameterError
from tlsmc.rt.live import parse_address

pytest.importorskip("websockets")
pytest.importorskip("foxglove")


def test_the_live_view_serves_every_log_channel_at_the_loop_rate(spawn, tmp_path):  # noqa: F811
    tp, bp = free_port(), free_port()
    out = tmp_path / "run"
    bridge = subprocess.Popen(
        [
            *TLSMC, "bridge", "--udp", f"{LO}:{tp}", "--bind", f"{LO}:{bp}", "--controller", "proposed",
            "--duration", "2", "--startup-timeout", "60", "--out", str(out), "--foxglove", f"{LO}:0",
            *CLEAN_RUN_SLACK,
        ],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, stdin=subprocess.DEVNULL,
    )  # fmt: skip
    try:
        assert bridge.stderr is not None
        line = bridge.stderr.readline()
        while "live view on" not in line:
            assert line, "the bridge ended before serving its live view"
            line = bridge.stderr.readline()
        url = line.split("live view on ")[1].split()[0]
        assert url.startswith(f"ws://{LO}:")
        client = Client(url)
        assert client.subscribed.wait(30), "no advertise of the six channels"
        assert client.error is None, client.error
        # The run starts once the target answers: after every channel was subscribed.
        target = spawn("target", "--udp", f"{LO}:{tp}", "--peer", f"{LO}:{bp}", "--duration", "60")
        stdout, stderr = bridge.communicate(timeout=90)
        target.finish(signal.SIGTERM)
    finally:
        if bridge.poll() is None:
            bridge.kill()
            bridge.wait(10)
    assert bridge.returncode == 0, stderr
    client.thread.join(10)
    assert client.error is None, client.error
    rep = json.loads(stdout)
    steps = rep["steps"]
    live = rep["live"]
    assert live["url"] == url
    assert live["channels"] == TOPICS
    # Every stepped row was queued or counted as dropped, and none is unaccounted for.
    assert live["rows_published"] + live["rows_dropped"] == steps
    assert sorted(ch["topic"] for ch in client.channels.values()) == sorted(TOPICS)
    for ch in client.channels.values():
        assert ch["encoding"] == "json"
        assert ch["schemaEncoding"] == "jsonschema"
        assert json.loads(ch["schema"])["title"] == "tlsmc" + ch["topic"].replace("/", ".")
    # Each channel at the loop rate: (nearly) every published row, 1 ms apart in the run's time.
    # Tolerance: 2 % missing (the SDK drops a slow client's oldest and does not count them).
    log = np.genfromtxt(out / "samples.csv", delimiter=",", names=True)
    for topic in TOPICS:
        got = client.messages.get(topic, [])
        assert len(got) >= 0.98 * live["rows_published"], (topic, len(got), live)
        t = np.array([m["t"] for _, m in got])
        assert np.all(np.diff(t) > 0)
        assert np.median(np.diff(t)) == pytest.approx(1e-3, abs=1e-9)
        stamps = np.array([at for at, _ in got])
        assert np.all(np.diff(stamps) > 0)  # log time: the run's start on the wall clock + t
    # The messages carry the log's values (one definition: the MCAP writer's channels).
    k = {round(v, 6): i for i, v in enumerate(log["t"])}
    for _, m in client.messages["/state"][::97]:
        row = log[k[round(m["t"], 6)]]
        assert m["theta"] == pytest.approx(row["theta"], rel=0, abs=1e-12)
        assert m["theta_dot"] == pytest.approx(row["theta_dot"], rel=0, abs=1e-12)
    assert set(client.messages["/gains"][-1][1]) == {"t", "K0", "K1", "K2"}


@pytest.mark.parametrize(
    ("text", "open_host", "want"),
    [
        ("127.0.0.1:8765", False, ("127.0.0.1", 8765)),
        ("localhost:0", False, ("127.0.0.1", 0)),
        ("127.3.2.1:9000", False, ("127.3.2.1", 9000)),
        ("192.0.2.10:8765", True, ("192.0.2.10", 8765)),
    ],
)
def test_live_addresses_this_host_unless_opened(text, open_host, want):
    assert parse_address(text, open_host=open_host) == want


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ("192.0.2.10:8765", "only on this host (127.0.0.0/8) unless --foxglove-open"),
        ("10.1.2.3:8765", "only on this host (127.0.0.0/8) unless --foxglove-open"),
        ("example.org:8765", "the host must be an IPv4 address"),
        ("127.0.0.1", "must be HOST:PORT"),
        ("127.0.0.1:70000", "the port must be a whole number 0..65535"),
        ("127.0.0.1:-1", "the port must be a whole number 0..65535"),
    ],
)
def test_a_live_address_outside_the_rules_is_refused_in_one_line(text, words):
    with pytest.raises(ParameterError) as e:
        parse_address(text)
    assert str(e.value).startswith(f"--foxglove = {text!r}: ")
    assert words in str(e.value)
    assert "\n" not in str(e.value)


def _bridge(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [*TLSMC, "bridge", "--udp", f"{LO}:9", "--startup-timeout", "0.1", *args],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )


def test_the_cli_refuses_an_open_address_and_the_rust_engine_before_any_work(tmp_path: Path):
    p = _bridge("--foxglove", "192.0.2.10:8765")
    assert p.returncode == 2
    assert "--foxglove = '192.0.2.10:8765': serves only on this host" in p.stderr
    p = _bridge("--engine", "rust", "--foxglove")
    assert p.returncode == 2
    assert "--foxglove: the live view runs on the Python loop" in p.stderr
    p = _bridge("--foxglove-open")
    assert p.returncode == 2
    assert "--foxglove-open: only with --foxglove" in p.stderr


@pytest.mark.parametrize(
    ("name", "joints", "gains"),
    [("experiment-proposed", 1, ["K0", "K1", "K2"]), ("panda-track-pppd", 7, ["rho"])],
)
def test_the_shipped_layouts_plot_only_fields_the_live_view_serves(name, joints, gains):
    from tlsmc._tlsmc import LogChannels
    from tlsmc.rt.live import layout

    docs = Path(__file__).resolve().parent.parent / "docs" / "foxglove" / f"{name}.json"
    shipped = json.loads(docs.read_text(encoding="utf-8"))
    assert shipped == layout(joints, gains)  # written by `python -m tlsmc.rt.live`, not by hand
    channels = LogChannels(gains, joints)
    fields = {topic: set(json.loads(channels.schema(k)[1])["properties"]) for k, topic in enumerate(channels.topics)}
    paths = [p["value"] for c in shipped["configById"].values() for p in c.get("paths", [])]
    # All joints: e, τ commanded, s, each gain (and τ applied with one joint); a tab per joint: e,
    # τ commanded and applied, s, each gain.
    n, g = joints, len(gains)
    assert len(paths) == 3 * n + n * g + (1 if n == 1 else n * (4 + g))
    for path in paths:
        topic, field = path.split(".", 1)
        assert field in fields[topic], path
    tabs = shipped["configById"]["Tab!tlsmc"]["tabs"]
    assert [t["title"] for t in tabs] == ["all joints"] + [f"joint {j + 1}" for j in range(joints) if joints > 1]


def test_the_channels_binding_refuses_bad_input_in_one_line():
    from tlsmc._tlsmc import LogChannels

    for args, words in [
        ((["K0"], 0), "joints"),
        ((["K0"], 8), "joints"),
        ((["a", "b", "c", "d"], 1), "gains"),
    ]:
        with pytest.raises(ParameterError) as e:
            LogChannels(*args)
        assert words in str(e.value)
        assert "\n" not in str(e.value)
    ch = LogChannels(["rho"], 2)
    with pytest.raises(ParameterError, match=r"row.*must have the log's 28 columns"):
        ch.encode([0.0] * 17)
    with pytest.raises(ParameterError, match="must be 0 to 5"):
        ch.schema(6)
    # An empty value is null, not NaN (JSON has no NaN).
    msg = json.loads(ch.encode([0.5] + [float("nan")] * 27)[0])
    assert msg == {"t": 0.5, "theta_1": None, "theta_2": None, "theta_dot_1": None, "theta_dot_2": None}
