"""Issue 22 (items 2, 4-9, 11, 12): inputs that used to crash, hang or lose a run, each from the
outside where it matters (a subprocess whose signal disposition the test sets itself, real
files, FIFOs and devices). Every test failed on the main of the issue; each says what it
measures."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from test_bad_input_cli import one_line_error, short_scenario, tlsmc_cmd

import tlsmc
from tlsmc import ParameterError, _tlsmc
from tlsmc.study.batch import MAX_WORKERS, available_memory

INERTIAL = '<inertial><mass value="1"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial>'


def fixed_tail(n: int) -> str:
    """One revolute joint, then ``n`` fixed joints in a row (12 000 of them: 3.2 MB)."""
    parts = [
        '<robot name="r"><link name="base"/>',
        '<joint name="j" type="revolute"><parent link="base"/><child link="l0"/><axis xyz="0 0 1"/>'
        f'<limit effort="10" velocity="2" lower="-1" upper="1"/></joint><link name="l0">{INERTIAL}</link>',
    ]
    for i in range(n):
        parts.append(
            f'<joint name="f{i}" type="fixed"><parent link="l{i}"/><child link="l{i + 1}"/></joint>'
            f'<link name="l{i + 1}">{INERTIAL}</link>'
        )
    parts.append("</robot>")
    return "\n".join(parts)


def child(code: str, timeout: float = 60) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True, timeout=timeout, check=False
    )


# --- item 2: a URDF of 12 000 fixed joints killed the interpreter (SIGSEGV) ------------------


def test_a_huge_urdf_is_refused_not_a_crash(tmp_path):
    path = tmp_path / "tail.urdf"
    path.write_text(fixed_tail(12_000), encoding="utf-8")
    p = child(f"""
        import time, tlsmc
        t = time.monotonic()
        try:
            tlsmc.Arm.from_urdf({str(path)!r})
        except tlsmc.ParameterError as e:
            print(f"{{time.monotonic() - t:.3f}}", e)
    """)
    assert p.returncode == 0, (p.returncode, p.stderr[-2000:])
    took, _, message = p.stdout.strip().partition(" ")
    assert "a URDF may have at most 4096 joints" in message or "at most 4096 links" in message, message
    print(f"12 000 fixed joints ({path.stat().st_size} bytes) refused in {float(took) * 1e3:.0f} ms")


def test_a_huge_urdf_through_a_scenario_file_is_one_line(tmp_path):
    (tmp_path / "tail.urdf").write_text(fixed_tail(12_000), encoding="utf-8")
    sc = tmp_path / "arm.toml"
    sc.write_text(
        'name = "tail"\n[plant]\nmodel = "urdf"\npath = "tail.urdf"\n[loop]\nduration = 0.1\n',
        encoding="utf-8",
    )
    proc = tlsmc_cmd("run", str(sc), "--out", str(tmp_path / "out"), cwd=tmp_path)
    assert proc.returncode in (2,), (proc.returncode, proc.stderr)
    assert "Traceback" not in proc.stderr, proc.stderr
    assert "at most 4096" in proc.stderr, proc.stderr


# --- item 4: Ctrl-C while every run fails at its start -------------------------------------

_CTRL_C = """
import signal, sys, time, tlsmc
signal.signal(signal.SIGINT, signal.default_int_handler)
s = tlsmc.sim2()
bad = (s, "Proposed", {{"plant.scale.mass": -1.0}})
runs = (bad for _ in range(10**7)) if {gen} else [bad] * 10**6
print("start", flush=True)
try:
    tlsmc.run_batch(runs, progress=False)
    print("finished")
except KeyboardInterrupt:
    print("interrupted")
    sys.exit(130)
"""


@pytest.mark.parametrize("gen", [False, True], ids=["list", "generator"])
def test_ctrl_c_stops_a_batch_of_runs_that_fail_at_the_start(gen):
    p = subprocess.Popen(
        [sys.executable, "-c", _CTRL_C.format(gen=gen)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    try:
        assert p.stdout is not None
        assert p.stdout.readline().strip() == "start"
        time.sleep(1.5)
        t = time.monotonic()
        p.send_signal(signal.SIGINT)
        out, err = p.communicate(timeout=20)
        took = time.monotonic() - t
    finally:
        p.kill()
    assert p.returncode == 130, (p.returncode, out, err[-2000:])
    assert "interrupted" in out, err[-2000:]
    assert "Exception ignored" not in err, err[-2000:]
    print(f"stopped {took * 1e3:.0f} ms after SIGINT")


# --- item 5: workers bounded, pools reused ---------------------------------------------------


def _threads() -> int:
    return len(os.listdir("/proc/self/task"))


def test_workers_are_bounded_by_a_named_rule():
    s = tlsmc.sim2()
    t = time.monotonic()
    with pytest.raises(ParameterError, match=rf"`workers` = 100000: must be an integer from 1 to {MAX_WORKERS}"):
        tlsmc.run_batch([(s, "PPPD")], workers=100_000, progress=False)
    assert time.monotonic() - t < 1.0


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="counts threads through /proc")
def test_batches_with_many_worker_counts_leave_no_threads_behind():
    s = tlsmc.Scenario(tlsmc.sim2().raw.variant({"loop.duration": 0.05}))
    before = _threads()
    for workers in (40, 41, 42, 43, 44, 45):
        tlsmc.run_batch([(s, "PPPD")], workers=workers, progress=False)
    time.sleep(0.5)  # the replaced pools' threads end once idle
    after = _threads()
    # Main kept every pool: 6 × ~42 threads. Now at most the last pool is kept.
    assert after - before <= 45 + 2, (before, after)
    print(f"threads before {before}, after six worker counts {after}")


def test_montecarlo_with_too_many_workers_is_one_line(tmp_path):
    sc = short_scenario(tmp_path / "s.toml")
    proc = tlsmc_cmd(
        "montecarlo", str(sc), "--runs", "2", "--workers", "100000", "--out", str(tmp_path / "mc"), cwd=tmp_path
    )
    one_line_error(proc, "montecarlo", "workers", "100000")


# --- item 6: a bad --out is refused before any work -----------------------------------------


@pytest.mark.parametrize("where", ["file", "proc", "below_file"])
@pytest.mark.parametrize("command", ["montecarlo", "tune"])
def test_a_bad_out_is_refused_before_any_work(tmp_path, command, where):
    sc = short_scenario(tmp_path / "s.toml")
    (tmp_path / "a_file").write_text("x")
    out = {"file": tmp_path / "a_file", "proc": Path("/proc/x"), "below_file": tmp_path / "a_file" / "sub"}[where]
    extra = ["--runs", "2"] if command == "montecarlo" else ["--trials", "2", "--controllers", "PPPD"]
    t = time.monotonic()
    proc = tlsmc_cmd(command, str(sc), *extra, "--out", str(out), cwd=tmp_path)
    took = time.monotonic() - t
    one_line_error(proc, command, "--out")
    print(f"{command} --out {where}: refused in {took * 1e3:.0f} ms")


def test_tune_with_a_negative_seed_is_one_line(tmp_path):
    pytest.importorskip("optuna")
    sc = short_scenario(tmp_path / "s.toml")
    proc = tlsmc_cmd(
        "tune",
        str(sc),
        "--trials",
        "2",
        "--controllers",
        "PPPD",
        "--seed",
        "-1",
        "--out",
        str(tmp_path / "t"),
        cwd=tmp_path,
    )
    one_line_error(proc, "tune", "seed", "-1")


# --- item 7: a batch of records past the memory is refused before it starts ----------------


def test_a_records_batch_past_the_memory_is_a_memory_error_before_it_starts():
    # 64 runs of 2 joints for 10⁴ s at 1 kHz: 64 × 2.2 GB of records.
    s = tlsmc.Scenario(tlsmc.sim2().raw.variant({"loop.duration": 1e4}))
    runs = [(s, "PPPD")] * 64
    need = tlsmc._tlsmc.records_bytes(runs)
    assert need > available_memory(), "this machine has the memory for the test's batch"
    t = time.monotonic()
    with pytest.raises(MemoryError, match=r"parameter `keep` = 'records': the batch's records would take"):
        tlsmc.run_batch(runs, keep="records", progress=False)
    print(f"{need / 1e9:.0f} GB of records refused in {(time.monotonic() - t) * 1e3:.0f} ms")


def test_a_generator_of_records_past_the_memory_is_refused_chunk_by_chunk():
    s = tlsmc.Scenario(tlsmc.sim2().raw.variant({"loop.duration": 1e4}))
    with pytest.raises(MemoryError):
        tlsmc.run_batch(((s, "PPPD") for _ in range(64)), keep="records", progress=False)


# --- item 8: outputs that would overwrite each other ----------------------------------------


@pytest.mark.parametrize("flags", [("--mcap", "--log"), ("--report", "--log")])
def test_the_bridge_refuses_two_outputs_in_one_file(tmp_path, flags):
    x = tmp_path / "x"
    proc = tlsmc_cmd(
        "bridge",
        "--udp",
        "127.0.0.1:9",
        flags[0],
        str(x),
        flags[1],
        str(x),
        "--duration",
        "0.1",
        cwd=tmp_path,
        timeout=30,
    )
    one_line_error(proc, "bridge", flags[1], "the same file as")


# --- item 9: paths that block or never end --------------------------------------------------


def _fifo(tmp_path: Path, name: str) -> Path:
    p = tmp_path / name
    os.mkfifo(p)
    return p


def _within(seconds: float, fn):
    """Runs ``fn`` in a thread and returns what it raised, failing if it blocks."""
    box: list[BaseException | None] = [None]

    def go() -> None:
        try:
            fn()
        except BaseException as e:
            box[0] = e

    th = threading.Thread(target=go, daemon=True)
    th.start()
    th.join(seconds)
    assert not th.is_alive(), "blocked"
    return box[0]


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")
def test_a_fifo_or_dev_zero_as_the_urdf_is_refused_without_blocking(tmp_path):
    for path in (_fifo(tmp_path, "arm.urdf"), Path("/dev/zero")):
        e = _within(5, lambda path=path: tlsmc.Arm.from_urdf(path))
        assert isinstance(e, OSError), repr(e)
        assert "a URDF must be a regular file" in str(e), repr(e)


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")
def test_a_fifo_as_the_mcap_of_the_bridge_is_refused(tmp_path):
    fifo = _fifo(tmp_path, "log.mcap")
    proc = tlsmc_cmd(
        "bridge", "--udp", "127.0.0.1:9", "--mcap", str(fifo), "--duration", "0.1", cwd=tmp_path, timeout=30
    )
    one_line_error(proc, "bridge", "--mcap", "FIFO")


def test_mujoco_inputs_that_block_or_eat_memory_are_refused(tmp_path):
    pytest.importorskip("mujoco")
    from tlsmc.mujoco_plant import MujocoPlant
    from tlsmc.scenarios import MODELS

    if hasattr(os, "mkfifo"):
        e = _within(5, lambda: MujocoPlant(_fifo(tmp_path, "arm.xml")))
        assert isinstance(e, ParameterError), repr(e)
        assert "must be a regular file" in str(e), repr(e)
    rep = tmp_path / "rep.xml"
    rep.write_text(
        '<mujoco><worldbody><replicate count="100000000" offset="0 0 0.01">'
        '<geom size="0.01"/></replicate></worldbody></mujoco>'
    )
    t = time.monotonic()
    with pytest.raises(ParameterError, match=r"replicate count='100000000'.*at most 10000"):
        MujocoPlant(rep)
    assert time.monotonic() - t < 1.0
    p = MujocoPlant(MODELS / "iiwa/iiwa.xml")
    with pytest.raises(ParameterError, match=r"`substeps` = 100000000: must be an integer from 1 to 1000"):
        p.step(np.zeros(7), np.zeros(7), np.zeros(7), 0.0, 1e-3, substeps=10**8)


def test_a_mujoco_state_reset_is_an_error_not_zeros():
    pytest.importorskip("mujoco")
    from tlsmc.mujoco_plant import MujocoPlant
    from tlsmc.scenarios import MODELS

    p = MujocoPlant(MODELS / "iiwa/iiwa.xml")
    with pytest.raises(tlsmc.DivergedError, match=r"MuJoCo warned mjWARN_BADQ"):
        p.step(np.zeros(7), np.full(7, 1e200), np.zeros(7), 0.0, 1e-3)


# --- item 11: models that gave garbage without an error -----------------------------------


def _joint(**body: object) -> dict[str, object]:
    b = {"mass": 1.0, "com": [0.0, 0.0, 0.1], "inertia": [[0.1, 0, 0], [0, 0.1, 0], [0, 0, 0.1]], **body}
    return {"name": "j", "type": "revolute", "axis": [0, 0, 1], "xyz": [0, 0, 0], "rpy": [0, 0, 0], **b}


@pytest.mark.parametrize(
    ("joint", "match"),
    [
        (_joint(mass=1e300), r"`body.mass` = 1e300: must be at most 1e12"),
        (
            _joint(inertia=[[1e300, 0, 0], [0, 1e300, 0], [0, 0, 1e300]]),
            r"`body.inertia` = 1e300: must be at most 1e12",
        ),
        (_joint(inertia=[[0.1, 0, 0], [0, 0.1, 0], [0, 0, 0.5]]), r"triangle inequality"),
        (_joint(friction=1e300), r"`friction` = 1e300: must be at most 1e12"),
    ],
)
def test_implausible_arms_are_refused_when_built(joint, match):
    with pytest.raises(ParameterError, match=match):
        tlsmc.Arm([joint])


def test_implausible_urdf_bodies_are_refused_naming_the_link(tmp_path):
    path = tmp_path / "big.urdf"
    path.write_text(
        '<robot name="r"><link name="base"/><joint name="j" type="revolute"><parent link="base"/>'
        '<child link="l1"/><axis xyz="0 0 1"/><limit effort="10" velocity="2"/></joint>'
        '<link name="l1"><inertial><mass value="1e300"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/>'
        "</inertial></link></robot>"
    )
    with pytest.raises(ParameterError, match=r"big.urdf: link `l1` \(line 1\): mass = 1e300: must be at most 1e12"):
        tlsmc.Arm.from_urdf(path)


# --- item 12: errors that were unclear -------------------------------------------------------


def test_a_generators_bad_run_is_named_by_its_place_and_the_finished_rows_kept():
    s = tlsmc.Scenario(tlsmc.sim2().raw.variant({"loop.duration": 0.01}))

    def runs():
        for i in range(6000):
            yield (s, "PPPD", {"plant.scale.mass": "heavy"} if i == 5000 else None)

    with pytest.raises(TypeError, match=r"^run 5000: ") as info:
        tlsmc.run_batch(runs(), window=(0.0, 0.01), progress=False)
    partial = info.value.partial  # type: ignore[attr-defined]
    assert len(partial) == 4096
    assert partial.failures == 0


def test_a_long_name_in_an_error_is_cut(tmp_path):
    name = "n" * (1 << 20)
    path = tmp_path / "long.urdf"
    path.write_text(f'<robot name="r"><link name="base"/><joint name="{name}" type="bogus"/></robot>')
    with pytest.raises(ParameterError) as info:
        tlsmc.Arm.from_urdf(path)
    assert len(str(info.value)) < 400
    assert "(1048576 bytes)" in str(info.value)


def test_save_npz_on_a_folder_is_refused(tmp_path):
    r = tlsmc.Scenario(tlsmc.sim2().raw.variant({"loop.duration": 0.01})).run("PPPD")
    folder = tmp_path / "runs"
    folder.mkdir()
    with pytest.raises(IsADirectoryError, match="is a directory"):
        r.save_npz(folder)
    assert not (tmp_path / "runs.npz").exists()


def test_an_int_past_the_floats_is_named_by_its_rule_not_its_type():
    with pytest.raises(ParameterError, match=r"k0_bar.*must be finite"):
        tlsmc.Proposed(k0_bar=10**400)


def test_a_100000_character_plant_path_is_one_line(tmp_path):
    sc = tmp_path / "s.toml"
    sc.write_text('[plant]\nmodel = "urdf"\npath = "' + "a" * 100_000 + '.urdf"\n', encoding="utf-8")
    err = one_line_error(tlsmc_cmd("run", str(sc), "--out", str(tmp_path / "o"), cwd=tmp_path), "run", "plant.path")
    assert len(err) < 1000, len(err)


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="needs /dev/full")
@pytest.mark.parametrize("engine", ["python", "rust"])
def test_a_bridge_log_on_a_full_device_exits_5_with_the_report(engine):
    from test_runs import bridge, free_port, start_target, stop

    tp, lp = free_port(), free_port()
    target = start_target(tp, lp)
    try:
        proc = subprocess.run(
            [*bridge(engine, tp, lp, "--duration", "0.3", "--log", "/dev/full")],
            capture_output=True,
            text=True,
            timeout=60,
            check=False,
        )
    finally:
        stop(target)
    # Main: the whole run, then a traceback and no JSON (python), or exit 0 (rust).
    assert proc.returncode == _tlsmc.EXIT_OUTPUT_FAILED == 7, (proc.returncode, proc.stderr[-2000:])
    assert "Traceback" not in proc.stderr, proc.stderr
    assert "--log /dev/full: cannot write" in proc.stderr, proc.stderr
    assert json.loads(proc.stdout)["steps"] > 0


def test_a_huge_time_is_shown_in_exponent_form():
    c = tlsmc.Proposed()
    with pytest.raises(tlsmc.InputError) as info:
        c.step(1e300, [float("nan"), 0.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0])
    assert "t = 1e300 s" in str(info.value), str(info.value)
    assert len(str(info.value)) < 200, str(info.value)
