"""Frame links of the Python bridge: UDP to one target, and a serial line opened with pyserial.

A link only moves bytes: it hands whatever arrived, stamped with its arrival time, to the loop's
state machine (:class:`tlsmc._tlsmc.LoopState`, which decodes, classifies and counts it) and
sends the frames the state machine gives it. With a key (``key=FILE``, ``--key FILE``;
docs/safety.md) a link seals what it sends and opens what it receives (:class:`tlsmc._tlsmc.FrameKey`,
the Rust links' own code): the state machine gets each frame as an unkeyed peer would send it,
and what the key refuses by its name (``LoopState.on_refused``), so its rules and counters are the
same with a key and without one.
"""

from __future__ import annotations

import errno
import os
import select
import socket
import termios
import time
from typing import Protocol

from tlsmc._tlsmc import FRAME_LEN, LOOP_OPTIONS, FrameKey, LoopState, ParameterError, check_baud
from tlsmc.rt.cli_options import option_default

__all__ = ["Link", "SerialLink", "UdpLink", "parse_udp_target"]


class Link(Protocol):
    """A frame link to one target. ``pump`` never blocks; ``wait`` blocks until readable or the deadline."""

    def send(self, frame: bytes) -> bool: ...
    def pump(self, loop: LoopState) -> bool: ...
    def drain(self, limit: int) -> int: ...
    def wait(self, deadline_ns: int) -> None: ...
    def describe(self) -> str: ...
    def close(self) -> None: ...


def _wait_fd(fd: int, deadline_ns: int) -> None:
    timeout = (deadline_ns - time.monotonic_ns()) / 1e9
    if timeout > 0:
        select.select([fd], [], [], timeout)


class UdpLink:
    """UDP to one target: the socket is bound to ``bind`` (127.0.0.1 unless told otherwise) and
    not connected, so a datagram from any address but ``target`` is seen, dropped and counted
    (``wrong_peer``) without being decoded.

    Parameters
    ----------
    target : (host, port)
        The target's address; the only one frames are accepted from and commands sent to.
    bind : (host, port)
        The local address (port 0: any free port).
    key : str, optional
        A key file (docs/safety.md): every frame is authenticated with it.
    """

    def __init__(
        self, target: tuple[str, int], bind: tuple[str, int] = ("127.0.0.1", 0), key: str | None = None
    ) -> None:
        # Read before the socket is made: a bad key file is refused with nothing opened.
        self._key = FrameKey(key) if key is not None else None
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.bind(bind)
            self.sock.setblocking(False)
            # Resolve once: datagrams are compared with this exact (ip, port) pair.
            self.target = (socket.gethostbyname(target[0]), int(target[1]))
        except OSError:
            self.sock.close()
            raise
        self._fd = self.sock.fileno()

    @property
    def address(self) -> tuple[str, int]:
        host, port = self.sock.getsockname()
        return str(host), int(port)

    def send(self, frame: bytes) -> bool:
        if self._key is not None:
            frame = self._key.seal(frame)
        try:
            self.sock.sendto(frame, self.target)
        except (BlockingIOError, ConnectionRefusedError):
            # A full buffer, or an ICMP port-unreachable left by an earlier send: counted by the loop.
            return False
        return True

    def pump(self, loop: LoopState) -> bool:
        """Hands the next waiting datagram to ``loop``; ``False`` if none was waiting."""
        while True:
            try:
                data, addr = self.sock.recvfrom(FRAME_LEN + 1)
            except BlockingIOError:
                return False
            except ConnectionRefusedError:
                # Linux reports an ICMP port-unreachable for an earlier send here: not a frame.
                continue
            at = time.monotonic_ns()
            if addr != self.target:
                loop.on_datagram(data, at, False)
            elif self._key is None:
                loop.on_datagram(data, at, True)
            else:
                opened = self._key.open(data)
                if isinstance(opened, str):
                    loop.on_refused(opened)
                else:
                    loop.on_datagram(opened, at, True)
            return True

    def drain(self, limit: int) -> int:
        """Reads and drops up to ``limit`` waiting datagrams (old ones, before a run); how many."""
        n = 0
        while n < limit:
            try:
                self.sock.recvfrom(FRAME_LEN + 1)
            except BlockingIOError:
                break
            except ConnectionRefusedError:
                continue
            n += 1
        return n

    def wait(self, deadline_ns: int) -> None:
        _wait_fd(self._fd, deadline_ns)

    def describe(self) -> str:
        host, port = self.address
        return f"udp {host}:{port} <-> {self.target[0]}:{self.target[1]}{_keyed(self._key)}"

    def close(self) -> None:
        self.sock.close()


class SerialLink:
    """A serial line (a tty or one side of a pseudo-terminal) opened raw with pyserial (the
    optional extra ``tlsmc[serial]``); the loop's state machine finds the frames in the byte
    stream and resynchronises by itself.

    The port is opened and configured by pyserial (8N1, no flow control, non-blocking); the loop
    reads and writes its file descriptor directly, so a full line never blocks it.
    """

    def __init__(self, path: str, baudrate: int = option_default(LOOP_OPTIONS, "baud"), key: str | None = None) -> None:
        # The rates the Rust links can set, so that both engines take the same ones.
        check_baud(baudrate, "baudrate")
        self._key = FrameKey(key) if key is not None else None
        try:
            import serial
        except ImportError as e:
            raise ImportError("the serial link needs pyserial: pip install 'tlsmc[serial]'") from e
        try:
            self.port = serial.Serial(path, baudrate=baudrate, timeout=0, write_timeout=0, exclusive=True)
        except serial.SerialException as e:
            raise OSError(f"cannot open serial device {path}: {e}") from e
        self.path = path
        self._fd: int = self.port.fileno()
        # pyserial's timeout=0 sets VMIN = 0, where a read with nothing to read returns b"" as at
        # end of file; VMIN = 1 on the non-blocking fd makes it EAGAIN, and b"" a closed line.
        attrs = termios.tcgetattr(self._fd)
        attrs[6][termios.VMIN] = 1
        attrs[6][termios.VTIME] = 0
        termios.tcsetattr(self._fd, termios.TCSANOW, attrs)
        self.port.reset_input_buffer()

    def send(self, frame: bytes) -> bool:
        if self._key is not None:
            frame = self._key.seal(frame)
        try:
            n = os.write(self._fd, frame)
        except BlockingIOError:
            return False
        # A partial write leaves a torn frame; the far end's stream decoder skips it.
        return n == len(frame)

    def pump(self, loop: LoopState) -> bool:
        """Hands what the line holds to ``loop``; ``False`` if nothing was waiting."""
        try:
            data = os.read(self._fd, 4 * FRAME_LEN)
        except BlockingIOError:
            return False
        if not data:
            raise OSError(errno.EIO, "serial line closed")
        at = time.monotonic_ns()
        if self._key is None:
            loop.on_stream(data, at)
            return True
        # The key's stream finds the frames itself; each goes on as a datagram would.
        for item in self._key.open_stream(data):
            if isinstance(item, str):
                loop.on_refused(item)
            else:
                loop.on_datagram(item, at, True)
        loop.link_skipped_bytes(self._key.skipped_bytes)
        return True

    def drain(self, limit: int) -> int:
        """Reads and drops what the line holds (old frames, before a run); how many frames' worth."""
        dropped = 0
        while dropped < limit * FRAME_LEN:
            try:
                data = os.read(self._fd, 4 * FRAME_LEN)
            except BlockingIOError:
                break
            if not data:
                break
            dropped += len(data)
        return dropped // FRAME_LEN

    def wait(self, deadline_ns: int) -> None:
        _wait_fd(self._fd, deadline_ns)

    def describe(self) -> str:
        return f"serial {self.path}{_keyed(self._key)}"

    def close(self) -> None:
        self.port.close()


def _keyed(key: FrameKey | None) -> str:
    """What a keyed link's description ends with (as tlsmc-rt's links say it; never the key)."""
    return "" if key is None else ", authenticated (HMAC-SHA-256-128)"


def parse_udp_target(url: str) -> tuple[str, int]:
    """``udp://HOST:PORT`` → ``(HOST, PORT)``; a clear error naming what is wrong otherwise."""
    rest = url.removeprefix("udp://")
    if rest == url:
        raise ParameterError(f"--target {url!r}: must be udp://HOST:PORT")
    host, sep, port = rest.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ParameterError(f"--target {url!r}: must be udp://HOST:PORT with a port in 1..65535")
    return host, int(port)
