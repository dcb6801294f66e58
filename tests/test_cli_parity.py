"""One command line for both loops and both targets: `tlsmc bridge --help` against `tlsmc-rt --help`
and `tlsmc target --help` against `tlsmc-target --help` (names, order, defaults); and what a run
of either engine says and writes: no real watchdog trip on a clean run, the window warning, the
real-time mode used, and an MCAP log read back with the `mcap` reader, row for row the CSV log."""

from __future__ import annotations

import json
import math
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import tlsmc._tlsmc as w
from conftest import sigint_default
from target_peer import free_port
from tlsmc.rt.bridge import LOG_COLUMNS, BridgeConfig

TLSMC = [sys.executable, "-m", "tlsmc.cli"]
LO = "127.0.0.1"
# Options only one side has, each with its reason: the bridge chooses its engine; it drives a
# Franka arm through pylibfranka and a ROS 2 robot through Cyclone DDS (Python libraries) in the
# wire's place, writes rosbag2 logs with rosbags and serves a live view with the Foxglove SDK
# (Python libraries; tlsmc-rt's live view is not built).
ONLY_PYTHON = {
    "engine",
    "franka",
    "dry-run",
    "bag",
    "ros2",
    "ros2-states",
    "ros2-commands",
    "ros2-joints",
    "ros2-stale-ms",
    "ros2-stamp-age-ms",
    "ros2-open-discovery",
    "foxglove",
    "foxglove-open",
}


def parse_help(text: str) -> dict[str, tuple[str | None, bool, str]]:
    """``{name: (default or None, deprecated, help text)}`` from a --help text, in the order listed: one
    entry per option line (`  --name VALUE  help (default: X)`; argparse may put the help on the next
    lines). An option is deprecated if it is listed under `deprecated:` or its help says so."""
    entries: dict[str, list] = {}
    in_deprecated = False
    current: str | None = None
    for line in text.splitlines():
        m = re.match(r"^  (?:-\w, )?--([a-z][a-z0-9-]*)", line)
        if m:
            current = m.group(1)
            entries[current] = [line, in_deprecated]
        elif current is not None and line.startswith("    "):
            entries[current][0] += " " + line.strip()
        else:
            current = None
            if line and not line.startswith(" "):
                in_deprecated = line.startswith("deprecated:")
    out: dict[str, tuple[str | None, bool, str]] = {}
    for name, (entry, dep) in entries.items():
        d = re.search(r"\(default: ([^)]*)\)$", entry)
        # The text after `--name VALUE` (two spaces or more, or a wrapped line, part them).
        words = re.split(r"\s{2,}", entry.strip(), maxsplit=1)
        help_text = " ".join(words[1].split()) if len(words) > 1 else ""
        help_text = re.sub(r" ?\(default: [^)]*\)$", "", help_text)
        out[name] = (d.group(1) if d else None, dep or "deprecated: same as" in entry, help_text)
    return out


def same_default(a: str | None, b: str | None) -> bool:
    if a is None or b is None:
        return a == b
    try:
        return [float(x) for x in a.split(",")] == [float(x) for x in b.split(",")]
    except ValueError:
        return a == b


def python_help(cmd: str) -> str:
    env = {**os.environ, "COLUMNS": "250"}  # one option a line where it fits: nothing to unwrap
    out = subprocess.run([*TLSMC, cmd, "--help"], capture_output=True, text=True, env=env, timeout=60, check=True)
    return out.stdout


@pytest.mark.parametrize(("cmd", "rust"), [("bridge", "loop"), ("target", "target")])
def test_python_and_rust_help_list_the_same_options_and_defaults(cmd, rust):
    py = parse_help(python_help(cmd))
    rs = parse_help(w.cli_help(rust))
    assert len(rs) >= 10, rs
    assert len(py) >= 10, py
    current_py = [n for n, (_, dep, _) in py.items() if not dep and n not in ONLY_PYTHON]
    current_rs = [n for n, (_, dep, _) in rs.items() if not dep]
    # argparse lists its own --help first; the rest in the same order.
    assert sorted(current_py) == sorted(current_rs)
    assert [n for n in current_py if n != "help"] == [n for n in current_rs if n != "help"]
    for name in current_rs:
        if name == "help":
            continue
        # Written the same, character for character ("10", not "10.0"), and the same help text.
        assert py[name][0] == rs[name][0], (name, py[name][0], rs[name][0])
        assert py[name][2] == rs[name][2], (name, py[name][2], rs[name][2])
        assert len(rs[name][2]) > 10, (name, rs[name])
    # Old spellings: every one the Rust side keeps, the Python side keeps, listed as deprecated.
    for name, (_, dep, _) in rs.items():
        if dep:
            assert py.get(name, (None, False, ""))[1], name


def test_the_option_tables_are_the_binaries_help():
    # The tables the Python CLI is built from are the ones the binaries print (and parse with).
    for table, which in [(w.LOOP_OPTIONS, "loop"), (w.TARGET_OPTIONS, "target")]:
        rs = parse_help(w.cli_help(which))
        assert [name for name, *_ in table] == [n for n, (_, dep, _) in rs.items() if not dep]
        for name, _value, default, text in table:
            assert rs[name][0] == (default or None), name
            assert rs[name][2] == text, name


DOCS = Path(__file__).resolve().parent.parent / "docs" / "bridge.md"


@pytest.mark.parametrize(
    ("table", "heading"), [(w.LOOP_OPTIONS, "option (loops)"), (w.TARGET_OPTIONS, "option (targets)")]
)
def test_the_docs_option_tables_list_every_option_with_its_default(table, heading):
    # docs/bridge.md's tables are written for readers; each row's options and defaults are the table's.
    text = DOCS.read_text(encoding="utf-8")
    rows = text[text.index(f"| {heading} |") :].split("\n\n")[0].splitlines()[2:]
    documented: dict[str, str] = {}
    for row in rows:
        options, defaults, _meaning = (c.strip() for c in re.split(r"(?<!\\)\|", row.strip().strip("|"), maxsplit=2))
        for name in re.findall(r"`--([a-z-]+)", options):
            documented[name] = defaults
    assert [n for n, *_ in table if n != "help"] == list(documented)
    for name, _value, default, _help in table:
        if default:
            assert f"`{default}`" in documented[name], (name, default, documented[name])


@pytest.mark.parametrize(("table", "cmd"), [(w.LOOP_OPTIONS, "tlsmc bridge"), (w.TARGET_OPTIONS, "tlsmc target")])
def test_the_docs_synopses_spell_the_tables_defaults(table, cmd):
    # A synopsis writes an option's default as its example value (`[--spin-us 400]`); a placeholder
    # (`S`, `PATH`, `auto|off`) is not a value. Every spelled value must be the table's default.
    text = DOCS.read_text(encoding="utf-8")
    block = text[text.index(f"```\n{cmd} ") :].split("```")[1]
    defaults = {name: default for name, _value, default, _ in table}
    spelled = re.findall(r"\[--([a-z-]+) ([^]\s]+)\]", block)
    values = [(n, v) for n, v in spelled if not re.search(r"[A-Z|]", v)]
    assert len(values) >= 5, spelled
    for name, value in values:
        assert same_default(value, defaults[name]), (name, value, defaults[name])


def test_the_defaults_are_the_documented_values():
    # Everything else derives the defaults from the one table; these literals are what a change to it
    # must also change (docs/bridge.md's option tables hold the same values, checked above).
    assert BridgeConfig() == BridgeConfig(
        controller="proposed",
        duration=10.0,
        phase_us=150,
        spin_us=400,
        stale_periods=10,
        watchdog_us=3000,
        startup_timeout=5.0,
        window=(5.0, 8.0),
        params=(),
    )
    target = {name: default for name, _value, default, _help in w.TARGET_OPTIONS}
    assert [target[n] for n in ("baud", "watchdog-periods", "ramp-ms", "spin-us", "cmd-spin-us", "rt", "priority")] == [
        "921600",
        "3",
        "2",
        "50",
        "100",
        "auto",
        "80",
    ]
    assert w.rt_mode(None) == ("auto", [])
    assert w.rt_mode(None, True) == ("off", ["--no-rt is deprecated: use --rt off"])


def test_the_bridge_config_defaults_are_the_loops():
    # The dataclass the bridge and `--engine rust` run with is tlsmc-rt's LoopConfig::default.
    rs = parse_help(w.cli_help("loop"))
    d = BridgeConfig()
    for name, value in [
        ("duration", d.duration),
        ("phase-us", d.phase_us),
        ("spin-us", d.spin_us),
        ("stale-periods", d.stale_periods),
        ("watchdog-us", d.watchdog_us),
        ("startup-timeout", d.startup_timeout),
    ]:
        assert same_default(rs[name][0], str(value)), name
    assert same_default(rs["window"][0], ",".join(map(str, d.window)))
    # The bindings' own defaults (LoopState's signature) are the same table's.
    st = w.LoopState()
    assert (st.spin_ns, st.steps_expected) == (1000 * d.spin_us, round(d.duration * 1000))
    assert st.gain_names == w.LoopState(controller=d.controller).gain_names


def test_a_run_shorter_than_the_window_is_warned_about_before_it_starts():
    assert "ends before the tracking window (5–8 s)" in BridgeConfig(duration=5.0).loop_state().window_warning
    assert "cover 5–5.999 s only" in BridgeConfig(duration=6.0).loop_state().window_warning
    assert BridgeConfig(duration=10.0).loop_state().window_warning is None
    assert BridgeConfig(duration=3.0, window=(1.0, 2.5)).loop_state().window_warning is None
    # No target: the run fails at start-up, but the warning was said first.
    r = subprocess.run(
        [
            *TLSMC,
            "bridge",
            "--udp",
            f"{LO}:{free_port()}",
            "--duration",
            "5",
            "--startup-timeout",
            "0.3",
            "--rt",
            "off",
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2, r.stderr
    assert "tlsmc bridge: warning: the run (5 s) ends before the tracking window (5–8 s) starts: no MA/RMS" in r.stderr


def test_old_spellings_still_work_and_say_they_are_deprecated():
    r = subprocess.run(
        [*TLSMC, "bridge", "--target", f"udp://{LO}:{free_port()}", "--startup-timeout", "0.2", "--no-rt"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2, r.stderr
    assert "--target udp://HOST:PORT is deprecated: use --udp HOST:PORT" in r.stderr
    assert "--no-rt is deprecated: use --rt off" in r.stderr
    assert "no valid state from the target" in r.stderr
    # Both spellings at once: refused, as tlsmc-rt refuses them (crates/tlsmc-rt/src/cli.rs).
    for cmd, link in (("bridge", ["--udp", f"{LO}:9"]), ("target", ["--udp", f"{LO}:0", "--peer", f"{LO}:9"])):
        r = subprocess.run(
            [*TLSMC, cmd, *link, "--no-rt", "--rt", "auto"],
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert r.returncode == 2, r.stderr
        assert f"tlsmc {cmd}: error: --no-rt: give --rt MODE only (--no-rt is its deprecated spelling)" in r.stderr
    r = subprocess.run(
        [*TLSMC, "bridge", "--udp", f"{LO}:0", "--rt", "off"], capture_output=True, text=True, timeout=60
    )
    assert r.returncode == 2
    assert "--udp '127.0.0.1:0': must be HOST:PORT with a port in 1..65535" in r.stderr


def read_csv(path: Path) -> np.ndarray:
    lines = path.read_text().splitlines()
    assert lines[0].split(",") == list(LOG_COLUMNS)
    return np.array([[float(x) if x else math.nan for x in line.split(",")] for line in lines[1:]])


def read_mcap(path: Path) -> tuple[dict[str, list[dict]], dict[str, dict[str, str]]]:
    reader_mod = pytest.importorskip("mcap.reader")
    by_topic: dict[str, list[dict]] = {}
    with path.open("rb") as f:
        reader = reader_mod.make_reader(f)
        for schema in reader.get_summary().schemas.values():
            assert schema.encoding == "jsonschema"
            assert json.loads(schema.data)["type"] == "object"
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        for _schema, channel, message in reader.iter_messages(log_time_order=False):
            assert channel.message_encoding == "json"
            msg = json.loads(message.data)
            assert message.log_time == round(msg["t"] * 1e9)
            by_topic.setdefault(channel.topic, []).append(msg)
    return by_topic, meta


# The channel layout both loops write (tlsmc-rt's log::MCAP_CHANNELS), as a user reads it.
CHANNELS = {
    "/state": ["theta", "theta_dot"],
    "/reference": ["theta_d", "e_deg"],
    "/command": ["tau_cmd", "tau_applied"],
    "/sliding": ["s", "tde"],
    "/gains": ["gain1", "gain2", "gain3"],
    "/counters": ["state_seq", "cycle", "status", "arrival_vs_deadline_us", "rtt_us"],
}


def check_mcap_against_csv(mcap: Path, csv: Path, gains: list[str], params: dict[str, Any]) -> None:
    log = read_csv(csv)
    by_topic, meta = read_mcap(mcap)
    assert set(by_topic) == set(CHANNELS)
    assert meta["tlsmc"]["gains"] == ",".join(gains)
    assert meta["tlsmc"]["columns"] == ",".join(LOG_COLUMNS)
    assert json.loads(meta["tlsmc"]["controller_params"]) == params
    for topic, cols in CHANNELS.items():
        msgs = by_topic[topic]
        assert len(msgs) == len(log), topic
        np.testing.assert_array_equal([m["t"] for m in msgs], log[:, 0])
        fields = gains if topic == "/gains" else cols
        for field, col in zip(fields, cols, strict=False):
            got = np.array([math.nan if m[field] is None else m[field] for m in msgs], dtype=float)
            np.testing.assert_array_equal(got, log[:, LOG_COLUMNS.index(col)], err_msg=f"{topic} {field}")
        assert all(len(m) == len(fields) + 1 for m in msgs), topic


@pytest.mark.parametrize("engine", ["python", "rust"])
def test_a_clean_run_of_each_engine_counts_no_real_trip_and_writes_mcap_row_for_row(engine, tmp_path):
    tp, lp = free_port(), free_port()
    target = subprocess.Popen(
        [*TLSMC, "target", "--udp", f"{LO}:{tp}", "--peer", f"{LO}:{lp}", "--duration", "60"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=sigint_default,
    )
    try:
        assert target.stderr is not None
        # Read up to the real-time line, which follows "ready" (communicate() below reads the pipe
        # itself, past whatever readline buffered).
        head = []
        for _ in range(20):
            head.append(target.stderr.readline())
            if "real time" in head[-1]:
                break
        run = subprocess.run(
            [
                *TLSMC,
                "bridge",
                "--engine",
                engine,
                "--udp",
                f"{LO}:{tp}",
                "--bind",
                f"{LO}:{lp}",
                "--controller",
                "rltde",
                "--duration",
                "3",
                "--window",
                "1,2.5",
                # Generous, so that a stall of this shared VM is no trip: the clean run is the point.
                "--watchdog-us",
                "200000",
                "--stale-periods",
                "1000",
                "--log",
                str(tmp_path / "s.csv"),
                "--mcap",
                str(tmp_path / "s.mcap"),
                "--report",
                str(tmp_path / "r.json"),
            ],
            capture_output=True,
            text=True,
            timeout=60,
        )
        # Past the target's 1 s idle time: its trip after the bridge left is settled as that.
        time.sleep(1.3)
        target.send_signal(signal.SIGINT)
        tout, terr = target.communicate(timeout=20)
        terr = "".join(head) + terr
    finally:
        if target.poll() is None:
            target.kill()
            target.wait()
    assert run.returncode == 0, run.stderr
    rep = json.loads(run.stdout)
    tgt = json.loads(tout)
    assert json.loads((tmp_path / "r.json").read_text()) == rep
    assert rep["exit_reason"] == "duration"
    assert (rep["watchdog_trips"], rep["watchdog_trips_startup"]) == (0, 0), rep
    assert tgt["watchdog_trips"] == 0, tgt
    assert tgt["watchdog_trips_controller_left"] == 1, tgt
    # The window option: 1–2.5 s, no warning.
    tr = rep["tracking"]
    assert (tr["window_s"], tr["samples"], tr["warning"]) == ([1.0, 2.5], 1501, None)
    assert "warning: the run" not in run.stderr
    # Real time: what was asked for and what was granted, in both reports and on stderr.
    for r in (rep, tgt):
        assert r["realtime"]["requested"] == "auto", r["realtime"]
        assert r["realtime"]["priority"] == 80
        assert "sched_fifo" in r["realtime"], r["realtime"]
    assert "real time (--rt auto)" in run.stderr
    assert "real time (--rt auto)" in terr
    assert tgt["spin"]["spin_us"] == 50
    assert tgt["spin"]["cmd_spin_us"] == 100
    assert rep["log"]["gains"] == ["Kc2"]
    assert len(read_csv(tmp_path / "s.csv")) == rep["steps"] == 3000
    check_mcap_against_csv(tmp_path / "s.mcap", tmp_path / "s.csv", ["Kc2"], rep["controller_params"])


def test_bad_window_rt_and_mcap_input_is_refused_naming_it(tmp_path):
    for args, expect in [
        (["--window", "8,5"], "argument --window: '8,5': END = 5 s is before START = 8 s: must be ≥ 8 s"),
        (["--window", "x"], "argument --window: 'x': must be START,END"),
        (["--rt", "on"], "argument --rt: invalid choice: 'on'"),
    ]:
        r = subprocess.run([*TLSMC, "bridge", "--udp", f"{LO}:9", *args], capture_output=True, text=True, timeout=60)
        assert r.returncode == 2, r.stderr
        assert expect in r.stderr, r.stderr
    missing = tmp_path / "no" / "x.mcap"
    r = subprocess.run(
        [*TLSMC, "bridge", "--udp", f"{LO}:9", "--mcap", str(missing)], capture_output=True, text=True, timeout=60
    )
    assert r.returncode == 2, r.stderr
    assert f"--mcap {missing}: the folder" in r.stderr, r.stderr
    with pytest.raises(w.ParameterError, match="log 3 columns: must have the 17 LOG_COLUMNS"):
        w.write_loop_mcap(tmp_path / "a.mcap", np.zeros((2, 3)), "Proposed")
    with pytest.raises(w.ParameterError, match='controller "PID": must be one of'):
        w.write_loop_mcap(tmp_path / "a.mcap", np.zeros((2, len(LOG_COLUMNS))), "PID")
    with pytest.raises(w.ParameterError, match="which"):
        w.cli_help("bridge")


@pytest.mark.parametrize(
    ("cmd", "args", "expect"),
    [
        # Each as tlsmc-rt and tlsmc-target say it (their tests in crates/tlsmc-rt/src/cli.rs): the flag
        # the user typed, not the keyword the bindings take.
        (
            "bridge",
            ["--controller", "rltde", "--param", "kc2_max=-1"],
            "--param kc2_max=-1: RLTDE refuses it: parameter `kc2_max[0]` = -1: must be finite and ≥ 0",
        ),
        (
            "bridge",
            ["--controller", "pppd", "--param", "kp=1,2"],
            "--param kp=1,2: `kp` must be a number (the controller has one joint)",
        ),
        ("bridge", ["--phase-us", "2000"], "--phase-us 2000: must be an integer in 0..=900 µs"),
        ("bridge", ["--watchdog-us", "5"], "--watchdog-us 5: must be an integer in 1000..=1000000 µs"),
        ("bridge", ["--startup-timeout", "-1"], "--startup-timeout -1: must be a number of seconds in (0, 3600]"),
        ("target", ["--ramp-ms", "-1"], "--ramp-ms -1: must be a number of milliseconds in [0, 100]"),
        ("target", ["--cmd-spin-us", "99999"], "--cmd-spin-us 99999: must be an integer in 0..=500 µs"),
        ("target", ["--priority", "100"], "--priority 100: must be an integer in 1..=99"),
        ("bridge", ["--priority", "0"], "--priority 0: must be an integer in 1..=99"),
        ("bridge", ["--engine", "rust", "--priority", "0"], "--priority 0: must be an integer in 1..=99"),
    ],
)
def test_a_bad_value_is_named_by_its_flag_as_the_binaries_name_it(cmd, args, expect):
    link = ["--udp", f"{LO}:9"] if cmd == "bridge" else ["--udp", f"{LO}:0", "--peer", f"{LO}:9"]
    r = subprocess.run([*TLSMC, cmd, *link, *args, "--duration", "1"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2, r.stderr
    assert r.stderr.strip().splitlines()[-1] == f"tlsmc {cmd}: error: {expect}", r.stderr


@pytest.mark.parametrize(
    "cmd", [["target"], ["bridge", "--engine", "python"], ["bridge", "--engine", "rust"]], ids=" ".join
)
def test_a_bad_baud_rate_is_named_by_its_flag_before_the_line_is_opened(cmd, tmp_path):
    # Both bridge engines take the rates the Rust links can set (the Python one opens the line with pyserial).
    r = subprocess.run(
        [*TLSMC, *cmd, "--serial", str(tmp_path / "tty"), "--baud", "7"], capture_output=True, text=True, timeout=60
    )
    assert r.returncode == 2, r.stderr
    assert r.stderr.strip().splitlines()[-1] == (
        f"tlsmc {cmd[0]}: error: --baud 7: must be a standard rate such as 115200 or 921600"
    ), r.stderr


def test_the_bindings_name_their_keyword_and_keep_the_details():
    with pytest.raises(w.ParameterError, match="baud_rate 7: must be a standard rate") as e:
        w.Target(serial="/nonexistent/tty", baud_rate=7)
    assert e.value.parameter == "baud_rate"
    # The same error as the CLIs say it, naming the flag: from the spec, not a rewritten message.
    assert e.value.cli_message == "--baud 7: must be a standard rate such as 115200 or 921600"
    from tlsmc.rt.links import SerialLink

    with pytest.raises(w.ParameterError, match="baudrate 7: must be a standard rate") as e2:
        SerialLink("/nonexistent/tty", 7)
    assert (e2.value.parameter, e2.value.cli_message) == (
        "baudrate",
        "--baud 7: must be a standard rate such as 115200 or 921600",
    )
    with pytest.raises(w.ParameterError, match=r"^phase_us 2000: must be an integer in 0\.\.=900 µs$") as e3:
        w.LoopState(phase_us=2000)
    assert e3.value.cli_message == "--phase-us 2000: must be an integer in 0..=900 µs"
    # An error about no option (a scenario's key) has no flag to name.
    with pytest.raises(w.ParameterError) as e4:
        w.Target(udp="127.0.0.1:0", peer="127.0.0.1:9", scenario_json="{")
    assert not hasattr(e4.value, "cli_message"), str(e4.value)
    # A start before 0 s is refused as the CLIs' --window refuses it.
    with pytest.raises(w.ParameterError, match=r"window -1,2: must be START,END: two times in seconds, 0 ≤ START"):
        w.LoopState(window=(-1.0, 2.0))
    with pytest.raises(w.ParameterError, match=r"priority 100: must be an integer in 1\.\.=99"):
        w.check_priority(100)
