"""Frames authenticated with a pre-shared key (``--key FILE``, docs/safety.md), with real processes
on 127.0.0.1: a keyed run controls as an unkeyed one does; a forger on the path without the key is
refused and counted while the run stays in control; a replayed command is refused; key files that
others can read, or of the wrong size, are refused by every command; a keyed side and an unkeyed
one each name the other's frames; the key is in no output."""

from __future__ import annotations

import json
import os
import pickle
import secrets
import signal
import socket
import sys
import time
from pathlib import Path
from typing import Any

import pytest
from test_loops import LO, PROXY, TLSMC, finish, free_port, popen, reap, wait_line

import tlsmc._tlsmc as w

# The binaries `cargo test` (scripts/test.sh) or `cargo build --release` left: the newer build.
_BUILT = [d for d in (Path(__file__).resolve().parents[1] / "target" / p for p in ("release", "debug"))
          if (d / "tlsmc-rt").exists() and (d / "tlsmc-target").exists()]  # fmt: skip
# As test_bridge.py's clean runs: a loaded machine's stall is not what these tests are about.
SLACK = ("--stale-periods", "1000", "--watchdog-us", "20000")
RT_BIN = max(_BUILT, key=lambda d: (d / "tlsmc-rt").stat().st_mtime) if _BUILT else Path("/nonexistent")


def make_key(d: Path, mode: int = 0o600, text: str | None = None, name: str = "tlsmc.key") -> tuple[Path, str]:
    """A key file as docs/safety.md says to make one: 64 hex characters, mode 600."""
    hexkey = secrets.token_hex(32) if text is None else text
    p = d / name
    fd = os.open(p, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w") as f:
        f.write(hexkey + "\n")
    os.chmod(p, mode)
    return p, hexkey


def keyed_run(engine: str, key: Path, faults: dict, *bridge_args: str) -> tuple[int, str, str, str, str]:
    """A keyed bridge run through fault_proxy.py (a forger on the path, without the key) to a keyed
    target: (exit code, stdout, stderr, the target's stdout, the proxy's stdout)."""
    tp, lp = free_port(), free_port()
    proxy = popen(sys.executable, str(PROXY), str(lp), str(tp), json.dumps(faults))
    front, back = wait_line(proxy, "stdout", "ports").split()[1:]
    target = popen(
        *TLSMC, "target", "--udp", f"{LO}:{tp}", "--peer", f"{LO}:{back}", "--duration", "60", "--key", str(key)
    )
    procs = [proxy, target]
    try:
        wait_line(target, "stderr", "ready")
        loop = popen(
            *TLSMC, "bridge", "--engine", engine, "--udp", f"{LO}:{front}", "--bind", f"{LO}:{lp}", "--key", str(key),
            *bridge_args,
        )  # fmt: skip
        procs.append(loop)
        code, out, err = finish(loop)
        _, tout, terr = finish(target, signal.SIGTERM)
        _, pout, _ = finish(proxy, signal.SIGTERM)
    finally:
        reap(*procs)
    return code, out, err + terr, tout, pout


@pytest.mark.parametrize("engine", ["python", "rust"])
def test_a_forger_without_the_key_is_refused_counted_and_the_run_stays_in_control(engine, tmp_path):
    key, hexkey = make_key(tmp_path)
    # The same forger as test_loops.py's (commands of the loop's own run, 500 ahead, +20 N·m, from
    # the loop's address), now copying the auth byte and tag of the loop's real frames.
    faults = {"to_loop": [], "to_target": [["forge", 500, 500, 20.0]]}
    for attempt in range(2):
        out_dir, mcap = tmp_path / f"out{attempt}", tmp_path / f"run{attempt}.mcap"
        code, out, err, tout, pout = keyed_run(
            engine, key, faults, "--duration", "3", "--window", "1,3", *SLACK, "--out", str(out_dir),
            "--mcap", str(mcap),
        )  # fmt: skip
        rep, tgt = json.loads(out), json.loads(tout)
        if not (attempt == 0 and stalled(rep)):
            break
    forged = json.loads(pout.strip().splitlines()[-1])["to_target"]["forged"]
    assert forged >= 1000, forged
    assert code == 0, (err, rep)
    assert (rep["exit_reason"], rep["in_control"], rep["foreign_command"]) == ("duration", True, None), rep
    assert rep["link"].endswith("authenticated (HMAC-SHA-256-128)")
    assert tgt["link"].endswith("(HMAC-SHA-256-128)")
    # Every forged command refused by its tag and counted by name; none applied.
    td = tgt["dropped"]
    assert td["auth_failed"] == forged, td
    assert td["stale"] == td["seq_jump"] == td["unauthenticated"] == 0, td
    assert tgt["commands_applied"] <= rep["commands_sent"] + rep["zero_commands_sent"]
    # Tracking as an unkeyed run's (the experiment's joint-1 bound of test_loops.py's runs).
    assert rep["tracking"]["ma_deg"] < 1.0, rep["tracking"]
    # The key is in no output: report, log, MCAP, stderr of either side.
    outputs = [out, err, tout, *(p.read_bytes().decode("latin-1") for p in [*out_dir.iterdir(), mcap])]
    raw = bytes.fromhex(hexkey).decode("latin-1")
    for text in outputs:
        assert hexkey not in text.lower()
        assert raw not in text


@pytest.mark.parametrize("engine", ["python", "rust"])
def test_the_keyed_experiment_runs_as_the_unkeyed_one(engine, tmp_path):
    key, _ = make_key(tmp_path)
    for attempt in range(2):
        code, out, err, tout, _ = keyed_run(
            engine, key, {"to_loop": [], "to_target": []}, "--duration", "3", "--window", "1,3", *SLACK
        )
        rep, tgt = json.loads(out), json.loads(tout)
        if not (attempt == 0 and stalled(rep)):
            break
    assert code == 0, err
    assert (rep["exit_reason"], rep["in_control"], rep["steps"]) == ("duration", True, 3000), rep
    assert (rep["dropped"]["total"], tgt["dropped"]["total"]) == (0, 0), (rep["dropped"], tgt["dropped"])
    assert rep["tracking"]["ma_deg"] < 1.0, rep["tracking"]


def stalled(rep: dict[str, Any]) -> bool:
    """The machine stopped the run longer than the 20 ms watchdog or 10 periods (test_bridge.py's
    rule): such a run is tried once more, and that one must pass."""
    return bool(rep["watchdog_trips"] > 0 or rep["period_jitter_us"]["max"] > 10_000)


def target_cmd(kind: str, port: int, peer: int, *extra: str) -> list[str]:
    if kind == "rust":
        return [str(RT_BIN / "tlsmc-target"), "--udp", f"{LO}:{port}", "--peer", f"{LO}:{peer}", *extra]
    return [*TLSMC, "target", "--udp", f"{LO}:{port}", "--peer", f"{LO}:{peer}", *extra]


def loop_cmd(kind: str, port: int, *extra: str) -> list[str]:
    if kind == "rt":
        return [str(RT_BIN / "tlsmc-rt"), "--udp", f"{LO}:{port}", *extra]
    return [*TLSMC, "bridge", "--engine", kind, "--udp", f"{LO}:{port}", *extra]


needs_bins = pytest.mark.skipif(
    not (RT_BIN / "tlsmc-rt").exists(),
    reason="tlsmc-rt and tlsmc-target are not built (scripts/test.sh's cargo test builds them)",
)


@needs_bins
@pytest.mark.parametrize("which", ["tlsmc-rt", "tlsmc-target", "bridge-python", "bridge-rust", "tlsmc target"])
def test_key_files_that_others_can_read_or_of_the_wrong_size_are_refused(which, tmp_path):
    port = free_port()
    cmd = {
        "tlsmc-rt": loop_cmd("rt", port),
        "tlsmc-target": target_cmd("rust", port, free_port()),
        "bridge-python": loop_cmd("python", port),
        "bridge-rust": loop_cmd("rust", port),
        "tlsmc target": target_cmd("python", port, free_port()),
    }[which]
    cases = [
        (make_key(tmp_path, 0o644, name="shared")[0], "mode 0644"),
        (make_key(tmp_path, 0o600, "ab" * 31, name="short")[0], "63 bytes"),
        (make_key(tmp_path, 0o600, "zz" * 32, name="text")[0], "not hexadecimal"),
        (tmp_path, "a directory"),
    ]
    for path, said in cases:
        p = popen(*cmd, "--key", str(path), "--duration", "1")
        code, out, err = finish(p)
        assert code == 2, (which, said, err)
        # One line names the flag and the rule (a loop may warn about its window first).
        lines = [line for line in err.splitlines() if "--key" in line]
        assert len(lines) == 1, (which, err)
        assert said in lines[0], (which, err)
        assert out == ""


@needs_bins
@pytest.mark.parametrize(
    ("loop", "keyed"), [("rt", "target"), ("rt", "loop"), ("python", "target"), ("python", "loop")]
)
def test_one_side_keyed_the_other_not_is_named_not_a_hang(loop, keyed, tmp_path):
    key, _ = make_key(tmp_path)
    tp, lp = free_port(), free_port()
    tkey = ["--key", str(key)] if keyed == "target" else []
    lkey = ["--key", str(key)] if keyed == "loop" else []
    target = popen(*target_cmd("rust", tp, lp, "--duration", "20", *tkey))
    procs = [target]
    try:
        wait_line(target, "stderr", "ready")
        t0 = time.monotonic()
        p = popen(*loop_cmd(loop, tp, "--bind", f"{LO}:{lp}", "--startup-timeout", "1", "--duration", "2", *lkey))
        procs.append(p)
        code, _, err = finish(p)
        assert time.monotonic() - t0 < 15
    finally:
        reap(*procs)
    assert code == 2, err
    if keyed == "target":
        assert "were authenticated and this side has no key: give --key FILE" in err, err
    else:
        assert "had no authentication tag and this side has a key: the peer runs without --key" in err, err


def recv_state(sock: socket.socket, key: w.FrameKey | None) -> w.Frame:
    sock.settimeout(5)
    while True:
        data, _ = sock.recvfrom(2048)
        if key is not None:
            opened = key.open(data)
            assert isinstance(opened, bytes), opened
            data = opened
        f = w.decode(data)
        if f.kind == "state":
            return f


@needs_bins
@pytest.mark.parametrize("target_kind", ["rust", "python"])
def test_the_target_refuses_unkeyed_forged_and_replayed_commands_by_name(target_kind, tmp_path):
    key, _ = make_key(tmp_path)
    me = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    me.bind((LO, 0))
    tp = free_port()
    target = popen(*target_cmd(target_kind, tp, me.getsockname()[1], "--duration", "20", "--key", str(key)))
    try:
        wait_line(target, "stderr", "ready")
        fk = w.FrameKey(str(key))
        st = recv_state(me, fk)

        def command(seq: int, ack: int, tau: float = 1.0) -> bytes:
            return w.encode_command(seq=seq, tau=[tau], run=0x1234, boot=st.boot, ack=ack, watchdog_us=1_000_000)

        # A sealed command that answers the state just received: applied.
        good = fk.seal(command(1, st.seq))
        me.sendto(good, (LO, tp))
        # Unsealed, and sealed with the tag of another frame: refused by name.
        me.sendto(command(2, st.seq), (LO, tp))
        altered = bytearray(fk.seal(command(3, st.seq)))
        altered[55] ^= 0x01  # the torque's last byte, CRC resealed: only the tag can tell
        me.sendto(w.reseal(bytes(altered)), (LO, tp))
        # The accepted command again after more than REPLAY_WINDOW (1000) states: a recording.
        time.sleep(1.3)
        me.sendto(good, (LO, tp))
        time.sleep(0.2)
        _, tout, _ = finish(target, signal.SIGTERM)
    finally:
        reap(target)
        me.close()
    tgt = json.loads(tout)
    d = tgt["dropped"]
    assert (d["unauthenticated"], d["auth_failed"], d["replayed"]) == (1, 1, 1), d
    assert tgt["commands_applied"] >= 1, tgt


def test_frame_key_binding_never_shows_the_key(tmp_path):
    key, hexkey = make_key(tmp_path)
    fk = w.FrameKey(str(key))
    assert hexkey not in repr(fk).lower()
    assert "not shown" in repr(fk)
    assert not [a for a in dir(fk) if "key" in a.lower() and not a.startswith("__")]
    with pytest.raises(TypeError):
        pickle.dumps(fk)
    st = w.encode_state(seq=5, theta=[0.1], theta_dot=[0.0], tau=[0.0], boot=9)
    sealed = fk.seal(st)
    assert sealed[44] == 1
    assert sealed != st
    assert fk.open(sealed) == st
    assert fk.open(st) == "unauthenticated"
    with pytest.raises(w.FrameError, match="auth 1"):
        w.decode(sealed)
    # A stream: noise, a sealed frame, an unsealed one.
    items = fk.open_stream(b"\x00\x01TL" + sealed + st)
    assert items == [st, "unauthenticated"]
    # The noise, and the refused candidate past its first byte (as a CRC-failed one is skipped).
    assert fk.skipped_bytes == 4 + w.FRAME_LEN - 1
    with pytest.raises(w.ParameterError, match=r"key .*owner only"):
        w.FrameKey(str(make_key(tmp_path, 0o640)[0]))


def serial_run(engine: str, key: Path) -> tuple[int, str, str, str, str]:
    """A keyed bridge over the pseudo-terminal a keyed `tlsmc target` creates: (exit code, stdout,
    stderr, the target's stdout, the line's path)."""
    target = popen(*TLSMC, "target", "--serial", "pty", "--duration", "30", "--key", str(key))
    procs = [target]
    try:
        path = wait_line(target, "stderr", "serial-pty:").removeprefix("serial-pty: ")
        wait_line(target, "stderr", "ready")
        loop = popen(
            *TLSMC, "bridge", "--engine", engine, "--serial", path, "--key", str(key), "--duration", "3",
            "--window", "1,inf", *SLACK,
        )  # fmt: skip
        procs.append(loop)
        code, out, err = finish(loop)
        _, tout, _ = finish(target, signal.SIGTERM)
    finally:
        reap(*procs)
    return code, out, err, tout, path


@pytest.mark.parametrize("engine", ["python", "rust"])
def test_a_keyed_serial_line_runs_on_both_engines(engine, tmp_path):
    pytest.importorskip("serial", reason="the Python serial link needs pyserial (tlsmc[serial])")
    key, hexkey = make_key(tmp_path)
    for attempt in range(2):
        code, out, err, tout, path = serial_run(engine, key)
        rep, tgt = json.loads(out), json.loads(tout)
        if not (attempt == 0 and stalled(rep)):
            break
    assert code == 0, err
    assert rep["link"] == f"serial {path}, authenticated (HMAC-SHA-256-128)"
    assert (rep["exit_reason"], rep["in_control"]) == ("duration", True), rep
    assert rep["tracking"]["ma_deg"] < 1.0, rep["tracking"]
    # At most the frame torn when the bridge opened the line; nothing refused by the key.
    for d in (rep["dropped"], tgt["dropped"]):
        assert (d["auth_failed"], d["unauthenticated"], d["replayed"]) == (0, 0, 0), d
    assert hexkey not in out + err + tout
