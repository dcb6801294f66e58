"""Bad input to the `tlsmc` command, from the outside (issue 12): the real command in a
subprocess, real files. A scenario's name never becomes a path outside ``--out``; a bad output
path is a one-line error (exit 2) before anything runs; a malformed scenario file is a one-line
error naming the key, never a traceback; a long run stops on Ctrl-C."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import tlsmc
from conftest import sigint_default

#: The installed console script when there is one (what a user types), else the module.
_SCRIPT = Path(sys.executable).with_name("tlsmc")
TLSMC = [str(_SCRIPT)] if _SCRIPT.exists() else [sys.executable, "-m", "tlsmc.cli"]


def _cap_memory() -> None:
    """Caps a child's address space at 3 GiB: a regression that allocates without bound then
    fails in the child instead of exhausting a shared machine."""
    import resource

    resource.setrlimit(resource.RLIMIT_AS, (3 << 30, 3 << 30))


def tlsmc_cmd(*args: str, cwd: Path, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [*TLSMC, *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
        preexec_fn=_cap_memory if os.name == "posix" else None,
    )


def short_scenario(path: Path, **replace: str) -> Path:
    """A 0.2 s sim1 file running only PPPD, with raw TOML lines replaced (key -> new line)."""
    text = tlsmc.builtin("sim1").to_toml()
    text = text.replace("duration = 10.0", "duration = 0.2")
    text = text.replace('controllers = ["RLTDE", "PPPD", "MLTDE", "Proposed"]', 'controllers = ["PPPD"]')
    for old, new in replace.items():
        assert old in text, old
        text = text.replace(old, new)
    path.write_text(text, encoding="utf-8")
    return path


def one_line_error(proc: subprocess.CompletedProcess[str], command: str, *needles: str) -> str:
    """Checks an exit-2 one-line error naming everything in ``needles``, and no traceback."""
    assert proc.returncode == 2, (proc.returncode, proc.stdout, proc.stderr)
    err = proc.stderr.strip()
    assert "Traceback" not in err, err
    assert len(err.splitlines()) == 1, err
    assert err.startswith(f"tlsmc {command}: error: "), err
    for n in needles:
        assert n in err, (n, err)
    return err


def files_under(root: Path) -> set[Path]:
    return {p.relative_to(root) for p in root.rglob("*")}


# --- item 1: a scenario's name is never a path ---------------------------------------------


@pytest.mark.parametrize(
    "name",
    [
        "../escaped-up",
        "../../escaped-up-twice",
        "sub/dir",
        "back\\\\slash",
        "ABSOLUTE",  # replaced by an absolute path below
        "nul\\u0000byte",
        "CON",
        "nul.txt",
        "..",
        ".hidden",
        "trailing.",
        "new\\nline",
    ],
)
def test_a_scenario_name_never_writes_outside_out(tmp_path: Path, name: str) -> None:
    work = tmp_path / "work"
    work.mkdir()
    absolute = tmp_path / "abs-target"
    toml_name = str(absolute) if name == "ABSOLUTE" else name
    f = short_scenario(work / "s.toml", **{'name = "sim1"': f'name = "{toml_name}"'})
    before = files_under(tmp_path)
    proc = tlsmc_cmd("run", str(f), "--out", "out", cwd=work)
    one_line_error(proc, "run", "`name`")
    assert proc.stdout == ""  # refused before anything ran
    assert files_under(tmp_path) == before  # nothing written anywhere, not even --out
    assert not absolute.with_name("abs-target_PPPD.npz").exists()


def test_a_file_stem_with_odd_characters_becomes_a_safe_default_name(tmp_path: Path) -> None:
    # No `name` key: the name comes from the file name, made safe rather than refused.
    text = tlsmc.builtin("sim1").to_toml().replace('name = "sim1"\n', "")
    f = tmp_path / "my run (v2).toml"
    f.write_text(text.replace("duration = 10.0", "duration = 0.2"), encoding="utf-8")
    sc = tlsmc.load(f)
    assert sc.name == "my_run_v2"


def test_a_good_name_still_writes_inside_out(tmp_path: Path) -> None:
    f = short_scenario(tmp_path / "s.toml", **{'name = "sim1"': 'name = "my-run_2.b"'})
    proc = tlsmc_cmd("run", str(f), "--out", "out", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    written = files_under(tmp_path / "out")
    # The run's folder is named after the file; its files after the controllers.
    assert Path("s/PPPD.npz") in written
    assert files_under(tmp_path) - {Path("s.toml"), Path("out")} == {Path("out") / p for p in written}


# --- item 9: output paths are checked before any work starts --------------------------------


def test_run_with_an_existing_file_as_out_is_refused_before_running(tmp_path: Path) -> None:
    f = short_scenario(tmp_path / "s.toml")
    existing = tmp_path / "taken"
    existing.write_text("keep me")
    proc = tlsmc_cmd("run", str(f), "--out", str(existing), cwd=tmp_path)
    one_line_error(proc, "run", "--out", str(existing), "not a directory")
    assert proc.stdout == ""
    assert existing.read_text() == "keep me"


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs /proc")
@pytest.mark.parametrize("out", ["/proc", "/proc/tlsmc-out", "/proc/self/tlsmc-out"])
def test_run_into_proc_is_refused_before_running(tmp_path: Path, out: str) -> None:
    f = short_scenario(tmp_path / "s.toml")
    proc = tlsmc_cmd("run", str(f), "--out", out, cwd=tmp_path)
    one_line_error(proc, "run", "--out", out)
    assert proc.stdout == ""


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0, reason="root can write to any folder")
def test_run_into_an_unwritable_folder_is_refused_before_running(tmp_path: Path) -> None:
    f = short_scenario(tmp_path / "s.toml")
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        proc = tlsmc_cmd("run", str(f), "--out", str(locked / "out"), cwd=tmp_path)
    finally:
        locked.chmod(0o700)
    one_line_error(proc, "run", "--out")
    assert proc.stdout == ""


def test_reproduce_with_a_bad_out_is_refused_before_running(tmp_path: Path) -> None:
    existing = tmp_path / "taken"
    existing.write_text("keep me")
    start = time.perf_counter()
    proc = tlsmc_cmd("reproduce", "--out", str(existing), "--no-figures", cwd=tmp_path)
    one_line_error(proc, "reproduce", "--out", "not a directory")
    assert proc.stdout == ""
    assert time.perf_counter() - start < 20  # nothing simulated (a reproduce takes much longer)
    assert existing.read_text() == "keep me"


@pytest.mark.parametrize("kind", ["dir", "no-parent", "proc"])
def test_export_to_a_bad_file_is_one_line(tmp_path: Path, kind: str) -> None:
    if kind == "proc" and not Path("/proc/self").is_dir():
        pytest.skip("needs /proc")
    target = {"dir": tmp_path, "no-parent": tmp_path / "missing" / "x.toml", "proc": Path("/proc/x.toml")}[kind]
    proc = tlsmc_cmd("export", "sim1", "--out", str(target), cwd=tmp_path)
    one_line_error(proc, "export", "--out", str(target))
    assert proc.stdout == ""


def test_export_may_replace_an_existing_scenario_file(tmp_path: Path) -> None:
    target = tmp_path / "old.toml"
    target.write_text("old")
    proc = tlsmc_cmd("export", "sim1", "--out", str(target), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert tlsmc.load(target).name == "sim1"


def test_export_long_run_with_an_absurd_duration_is_one_line(tmp_path: Path) -> None:
    # Used to build ~2e11 disturbance pulses (gigabytes, minutes) before any check.
    start = time.perf_counter()
    proc = tlsmc_cmd("export", "long-run", "--duration", "1e12", cwd=tmp_path, timeout=60)
    one_line_error(proc, "export", "`duration`")
    assert time.perf_counter() - start < 20


@pytest.mark.parametrize(("args", "key"), [(["--seed", "-1"], "`seed`"), (["--duration", "nan"], "`duration`")])
def test_export_long_run_with_a_bad_seed_or_duration_is_one_line(tmp_path: Path, args: list[str], key: str) -> None:
    proc = tlsmc_cmd("export", "long-run", *args, cwd=tmp_path)
    one_line_error(proc, "export", key)


# --- scenario files: one-line errors naming the key ------------------------------------------


@pytest.mark.parametrize(
    ("old", "new", "key"),
    [
        ('model = "two-link"', 'model = ["two-link"]', "plant.model"),
        ('model = "two-link"', "model = { a = 1 }", "plant.model"),
        ('model = "two-link"', "model = 1979-05-27", "plant.model"),
        ('model = "ideal"', 'model = ["ideal"]', "sensor.model"),
        ('model = "ideal"', "model = {}", "sensor.model"),
        ('name = "sim1"', "name = 12", "name"),
        ('name = "sim1"', 'name = ["sim1"]', "name"),
        ("substeps = 5", "substeps = 5.0", "loop.substeps"),
        ("substeps = 5", "substeps = 1000000000", "loop.substeps"),
        ("duration = 0.2", "duration = 1e12", "loop.duration"),
    ],
)
def test_wrong_types_in_a_file_are_one_line_errors(tmp_path: Path, old: str, new: str, key: str) -> None:
    f = short_scenario(tmp_path / "s.toml", **{old: new})
    proc = tlsmc_cmd("run", str(f), "--out", "out", cwd=tmp_path)
    one_line_error(proc, "run", f"`{key}`", "s.toml")
    assert not (tmp_path / "out").exists()


def test_a_file_with_a_utf8_bom_is_read(tmp_path: Path) -> None:
    f = short_scenario(tmp_path / "s.toml")
    f.write_bytes(b"\xef\xbb\xbf" + f.read_bytes())
    proc = tlsmc_cmd("run", str(f), "--out", "out", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "out" / "s" / "PPPD.npz").exists()


@pytest.mark.parametrize(
    "data",
    [b'name = "\xff\xfe"\n', b"\xff\xfename = 1", b"\xef\xbb\xbf\xef\xbb\xbfname = 1", b"\x00" * 64],
)
def test_non_utf8_and_binary_files_are_one_line_errors(tmp_path: Path, data: bytes) -> None:
    f = tmp_path / "s.toml"
    f.write_bytes(data)
    proc = tlsmc_cmd("run", str(f), "--out", "out", cwd=tmp_path)
    one_line_error(proc, "run", "s.toml")


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")
def test_a_fifo_or_a_folder_as_the_scenario_file_is_a_one_line_error(tmp_path: Path) -> None:
    # Reading a FIFO with nobody writing would wait for ever (the timeout below fails the test).
    os.mkfifo(tmp_path / "pipe.toml")
    proc = tlsmc_cmd("run", str(tmp_path / "pipe.toml"), "--out", "out", cwd=tmp_path, timeout=30)
    one_line_error(proc, "run", "pipe.toml", "not a regular file")
    (tmp_path / "dir.toml").mkdir()
    proc = tlsmc_cmd("run", str(tmp_path / "dir.toml"), "--out", "out", cwd=tmp_path, timeout=30)
    one_line_error(proc, "run", "dir.toml")


# --- item 8: Ctrl-C stops the heaviest run a file may ask for -------------------------------


@pytest.mark.skipif(os.name != "posix", reason="needs POSIX signals")
def test_ctrl_c_stops_a_run_at_the_substep_cap(tmp_path: Path) -> None:
    f = short_scenario(
        tmp_path / "s.toml",
        **{"substeps = 5": "substeps = 1000", "duration = 0.2": "duration = 10000.0"},
    )
    p = subprocess.Popen(
        [*TLSMC, "run", str(f), "--out", "out"],
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=sigint_default,
    )
    try:
        # Wait until the run has started (its header line), then interrupt it.
        assert p.stdout is not None
        header = p.stdout.readline()
        assert "sim1" in header, header
        time.sleep(0.5)
        p.send_signal(signal.SIGINT)
        start = time.perf_counter()
        _, err = p.communicate(timeout=30)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    assert time.perf_counter() - start < 5.0, "Ctrl-C was not honoured promptly"
    assert p.returncode == 130, err
    assert "interrupted" in err
