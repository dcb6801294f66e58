"""The wire codec from Python (crates/tlsmc-py/src/wire.rs over crates/tlsmc-wire): round trips,
the documented layout checked independently (struct, zlib), every decode error by name, and
arbitrary bytes that never raise anything but FrameError."""

from __future__ import annotations

import math
import struct
import zlib

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import tlsmc._tlsmc as w
from tlsmc._tlsmc import FrameError, TlsmcError

# magic, version, kind, joints, flags, seq, ack, ack_delay_us, timestamp_us, run, boot, applied, auth
HEADER = struct.Struct("<4sBBBBIIIQIQIB3x")
BOOT = 0x0123456789ABCDEF


def state(**kw: object) -> bytes:
    args: dict[str, object] = {
        "seq": 7,
        "theta": [0.5],
        "theta_dot": [-1.25],
        "tau": [3.0],
        "status": w.STATUS_TORQUE_LIMITED,
        "ack": 6,
        "ack_delay_us": 120,
        "timestamp_us": 1_234_567_890_123,
        "run": 0xA1B2C3D4,
        "boot": BOOT,
        "applied": 5,
    }
    args.update(kw)
    return w.encode_state(**args)  # type: ignore[arg-type]


def edit(data: bytes, at: int, value: bytes, *, seal: bool = True) -> bytes:
    b = bytearray(data)
    b[at : at + len(value)] = value
    return w.reseal(bytes(b)) if seal else bytes(b)


def reason_of(data: bytes) -> str:
    with pytest.raises(FrameError) as e:
        w.decode(data)
    return e.value.reason


def test_constants_are_the_protocol_documents():
    assert w.FRAME_LEN == 236
    assert w.PROTOCOL_VERSION == 3
    bits = (w.STATUS_WATCHDOG, w.STATUS_TORQUE_LIMITED, w.STATUS_NO_COMMAND, w.STATUS_DROPPED, w.STATUS_ENDED)
    assert bits == (1, 2, 4, 8, 16)
    assert w.crc32(b"123456789") == 0xCBF43926


def test_state_bytes_follow_the_documented_layout():
    b = state()
    assert len(b) == 236
    magic, version, kind, joints, flags, seq, ack, delay, ts, run, boot, applied, auth = HEADER.unpack_from(b)
    assert (magic, version, kind, joints, flags) == (b"TLSM", 3, 1, 1, w.STATUS_TORQUE_LIMITED)
    assert (seq, ack, delay, ts, run) == (7, 6, 120, 1_234_567_890_123, 0xA1B2C3D4)
    assert (boot, applied, auth) == (BOOT, 5, 0)
    assert struct.unpack_from("<d", b, 48) == (0.5,)
    assert struct.unpack_from("<d", b, 104) == (-1.25,)
    assert struct.unpack_from("<d", b, 160) == (3.0,)
    # Unused joint slots and the tag room are zero; the CRC is zlib's CRC-32 of the bytes before it.
    assert b[56:104] == bytes(48)
    assert b[112:160] == bytes(48)
    assert b[168:232] == bytes(64)
    assert struct.unpack_from("<I", b, 232) == (zlib.crc32(b[:232]),)


def test_command_bytes_follow_the_documented_layout():
    tau = [1.0, -2.0, 3.0, -4.0, 5.0, -6.0, 7.0]
    b = w.encode_command(seq=1, tau=tau, watchdog_us=3000, timestamp_us=5, run=9, boot=BOOT)
    _, _, kind, joints, flags, seq, ack, _, ts, run, boot, applied, auth = HEADER.unpack_from(b)
    assert (kind, joints, flags, seq, ack, ts, run, boot, applied, auth) == (2, 7, 0, 1, 0, 5, 9, BOOT, 0, 0)
    assert struct.unpack_from("<7d", b, 48) == tuple(tau)
    assert struct.unpack_from("<I", b, 104) == (3000,)
    assert b[108:232] == bytes(124)


def test_round_trip_of_both_kinds():
    f = w.decode(state())
    assert (f.kind, f.seq, f.ack, f.ack_delay_us, f.joints) == ("state", 7, 6, 120, 1)
    assert (f.timestamp_us, f.run, f.boot, f.applied) == (1_234_567_890_123, 0xA1B2C3D4, BOOT, 5)
    assert (f.theta, f.theta_dot, f.tau, f.status, f.watchdog_us) == ((0.5,), (-1.25,), (3.0,), 2, None)
    assert f.to_bytes() == state()
    assert f == w.decode(state())
    assert f != w.decode(state(seq=8))
    c = w.decode(w.encode_command(seq=9, tau=[0.25, -0.5], watchdog_us=0, ack=3))
    assert (c.kind, c.joints, c.tau, c.watchdog_us, c.theta, c.theta_dot, c.status) == (
        "command",
        2,
        (0.25, -0.5),
        0,
        None,
        None,
        None,
    )
    assert "command seq=9" in repr(c)
    assert c.run == 1, "a command's run id defaults to 1 (0 is what a state says for none)"
    assert (c.boot, c.applied) == (0, None)


def test_every_decode_error_is_named():
    good = state()
    cases = {
        "length": [good[:235], b"", good + b"\x00", bytes(1000), good[:232]],
        "magic": [edit(good, 0, b"X", seal=False)],
        "crc": [
            edit(good, 30, bytes([good[30] ^ 0x40]), seal=False),
            edit(good, 235, bytes([good[235] ^ 1]), seal=False),
        ],
        # A version-2 peer's 180-byte frame is named by its version, not by its length.
        "version": [edit(good, 4, b"\x02"), edit(good, 4, b"\x04"), edit(good, 4, b"\x00"), v2_frame()],
        "kind": [edit(good, 5, b"\x03"), edit(good, 5, b"\x00")],
        "joints": [edit(good, 6, b"\x00"), edit(good, 6, b"\x08")],
        "flags": [edit(good, 7, b"\x20")],
        "auth": [edit(good, 44, b"\x01")],
        "non_finite": [edit(good, 48, struct.pack("<d", math.nan)), edit(good, 160, struct.pack("<d", -math.inf))],
        "padding": [edit(good, 56, b"\x01"), edit(good, 46, b"\x01"), edit(good, 220, b"\x01")],
    }
    for reason, frames in cases.items():
        for data in frames:
            assert reason_of(data) == reason, (reason, data[:8])
    cmd = w.encode_command(seq=1, tau=[1.0])
    assert reason_of(edit(cmd, 7, b"\x02")) == "flags"
    # The end-of-run bit is a command's one flag, and such a command carries no torque.
    assert reason_of(edit(cmd, 7, b"\x01")) == "end_torque"
    assert w.decode(w.encode_command(seq=2, tau=[0.0], end=True)).to_bytes()[7] == 1
    assert reason_of(edit(cmd, 231, b"\x09")) == "padding"
    assert reason_of(edit(cmd, 40, b"\x01")) == "padding", "a command has no `applied`"
    # Run id 0 is "no run": no command carries it.
    assert reason_of(edit(cmd, 28, bytes(4))) == "run_zero"


def v2_frame() -> bytes:
    """A version-2 state as docs/protocol.md's history describes it: 180 bytes, a 32-byte header."""
    head = struct.pack("<4sBBBBIIIQI", b"TLSM", 2, 1, 1, 0, 1, 0, 0, 0, 0) + bytes(144)
    return head + struct.pack("<I", zlib.crc32(head))


def test_decode_errors_are_value_errors_with_the_codecs_message():
    with pytest.raises(ValueError, match="frame is 3 bytes, must be exactly 236") as e:
        w.decode(b"abc")
    assert isinstance(e.value, TlsmcError)
    assert isinstance(e.value, FrameError)
    with pytest.raises(FrameError, match="protocol version 2, this side speaks 3"):
        w.decode(v2_frame())
    with pytest.raises(FrameError, match=r"bad CRC: frame says 0x[0-9a-f]{8}, bytes give 0x[0-9a-f]{8}"):
        w.decode(edit(state(), 40, b"\x01", seal=False))
    with pytest.raises(FrameError, match=r"theta_dot\[0\] is not a finite number"):
        w.decode(edit(state(), 104, struct.pack("<d", math.inf)))
    with pytest.raises(FrameError, match="frame is 10 bytes"):
        w.reseal(bytes(10))


def test_encode_refuses_what_decode_would_reject():
    for kw, reason in (
        ({"theta": [], "theta_dot": [], "tau": []}, "joints"),
        ({"theta": [0.0] * 8, "theta_dot": [0.0] * 8, "tau": [0.0] * 8}, "joints"),
        ({"theta": [0.0, 1.0]}, "joints"),
        ({"theta": [math.nan]}, "non_finite"),
        ({"tau": [math.inf]}, "non_finite"),
        ({"status": 0x20}, "flags"),
    ):
        with pytest.raises(FrameError) as e:
            state(**kw)
        assert e.value.reason == reason, kw
    with pytest.raises(FrameError, match="tau") as e:
        w.encode_command(seq=1, tau=[1.0, math.nan])
    assert e.value.reason == "non_finite"
    with pytest.raises(FrameError, match=r"1\.\.=7 joints"):
        w.encode_command(seq=1, tau=[])
    with pytest.raises(FrameError, match="run id must not be 0") as e:
        w.encode_command(seq=1, tau=[25.0], run=0)
    assert e.value.reason == "run_zero"
    with pytest.raises(FrameError, match=r"END command must carry zero torque, tau\[0\]") as e:
        w.encode_command(seq=1, tau=[17.0], end=True)
    assert e.value.reason == "end_torque"
    with pytest.raises(OverflowError):
        w.encode_command(seq=2**32, tau=[0.0])
    with pytest.raises(TypeError):
        w.encode_command(seq=1, tau=[0.0], bogus=1)  # type: ignore[call-arg]


finite = st.floats(allow_nan=False, allow_infinity=False)
u32 = st.integers(0, 2**32 - 1)


@given(
    n=st.integers(1, 7),
    data=st.data(),
    seq=u32,
    ack=u32,
    delay=u32,
    ts=st.integers(0, 2**64 - 1),
    status=st.integers(0, 31),
    run=u32,
    boot=st.integers(0, 2**64 - 1),
    applied=u32,
)
def test_state_round_trip_property(n, data, seq, ack, delay, ts, status, run, boot, applied):
    vecs = [data.draw(st.lists(finite, min_size=n, max_size=n)) for _ in range(3)]
    theta, theta_dot, tau = vecs
    b = w.encode_state(
        seq=seq,
        theta=theta,
        theta_dot=theta_dot,
        tau=tau,
        status=status,
        ack=ack,
        ack_delay_us=delay,
        timestamp_us=ts,
        run=run,
        boot=boot,
        applied=applied,
    )
    f = w.decode(b)
    assert (f.seq, f.ack, f.ack_delay_us, f.timestamp_us, f.run) == (seq, ack, delay, ts, run)
    assert (f.boot, f.applied) == (boot, applied)
    assert (f.status, f.joints) == (status, n)
    assert [f.theta, f.theta_dot, f.tau] == [tuple(v) for v in vecs]
    assert f.to_bytes() == b


@given(
    tau=st.lists(finite, min_size=1, max_size=7),
    seq=u32,
    wd=u32,
    run=st.integers(1, 2**32 - 1),
    boot=st.integers(0, 2**64 - 1),
)
def test_command_round_trip_property(tau, seq, wd, run, boot):
    f = w.decode(w.encode_command(seq=seq, tau=tau, watchdog_us=wd, run=run, boot=boot))
    assert (f.seq, f.tau, f.watchdog_us, f.run, f.boot) == (seq, tuple(tau), wd, run, boot)


def frames_like(draw_bytes: st.SearchStrategy[bytes]) -> st.SearchStrategy[bytes]:
    """Arbitrary bytes, and bytes that get past the early checks (right length, magic, CRC)."""
    frame_sized = st.binary(min_size=236, max_size=236)
    with_magic = frame_sized.map(lambda b: b"TLSM" + b[4:])
    sealed = with_magic.map(w.reseal)
    sealed_v3 = sealed.map(lambda b: w.reseal(b[:4] + b"\x03" + b[5:]))
    return st.one_of(draw_bytes, frame_sized, with_magic, sealed, sealed_v3)


@settings(max_examples=500)
@given(data=frames_like(st.binary(max_size=600)))
def test_arbitrary_bytes_raise_nothing_but_frame_error(data):
    reason = None
    try:
        f = w.decode(data)
    except FrameError as e:
        reason = e.reason
    if reason is not None:
        assert reason in {
            "length",
            "magic",
            "crc",
            "version",
            "kind",
            "joints",
            "flags",
            "auth",
            "non_finite",
            "padding",
            "run_zero",
            "end_torque",
        }
    else:
        # A frame that decodes is canonical: it encodes back to the same bytes, CRC included.
        assert f.to_bytes() == data
        assert struct.unpack_from("<I", data, 232) == (zlib.crc32(data[:232]),)


@settings(max_examples=200)
@given(chunks=st.lists(frames_like(st.binary(max_size=300)), max_size=8))
def test_the_stream_decoder_takes_any_bytes(chunks):
    d = w.StreamDecoder()
    for c in chunks:
        for item in d.feed(c):
            assert isinstance(item, w.Frame | FrameError)
    assert 0 <= d.buffered < w.FRAME_LEN


@given(
    seqs=st.lists(st.integers(1, 1000), min_size=1, max_size=6),
    noise=st.lists(st.binary(max_size=50), min_size=7, max_size=7),
    split=st.integers(1, 235),
)
def test_the_stream_decoder_finds_frames_between_noise(seqs, noise, split):
    # Noise without the magic in it: every frame must be found, in order, whatever the chunking.
    noise = [n.replace(b"T", b"t") for n in noise]
    stream = noise[0] + b"".join(state(seq=s) + noise[i + 1] for i, s in enumerate(seqs))
    d = w.StreamDecoder()
    got = []
    for at in range(0, len(stream), split):
        got += d.feed(stream[at : at + split])
    assert [f.seq for f in got if isinstance(f, w.Frame)] == seqs
    assert d.skipped_bytes == sum(len(n) for n in noise[: len(seqs) + 1]) - d.buffered


def test_the_stream_decoder_resynchronises_after_a_torn_and_a_corrupted_frame():
    d = w.StreamDecoder()
    bad = edit(state(seq=2), 50, b"\x08", seal=False)
    items = d.feed(b"\x00TLS\xff" + state(seq=1)[:100] + state(seq=3) + bad + state(seq=4))
    frames = [i.seq for i in items if isinstance(i, w.Frame)]
    errors = [i.reason for i in items if isinstance(i, FrameError)]
    assert frames == [3, 4]
    assert errors[-1] == "crc"
    assert "crc" in errors[:-1]
    assert d.skipped_bytes > 0
    assert d.buffered == 0
    d.feed(state(seq=5)[:50])
    assert d.buffered == 50
    d.clear()
    assert d.buffered == 0
    assert "StreamDecoder" in repr(d)
