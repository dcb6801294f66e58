"""SIGTERM stops a real-time command as Ctrl-C does, in one place for every one of them
(``tlsmc bridge`` on either engine or ``--ros2``, ``tlsmc target``): a run stopped by ``kill PID``
sends zero torque and prints its report. SIGINT keeps the disposition the process inherited (a
background job's is ignored, POSIX); docs/bridge.md, "Stopping a run". The Franka link stops on
both signals by a flag of its own instead (an exception must not leave libfranka's loop)."""

from __future__ import annotations

import signal
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType

__all__ = ["sigterm_as_interrupt"]


def _raise_interrupt(signum: int, frame: FrameType | None) -> None:
    raise KeyboardInterrupt


@contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """SIGTERM raises :class:`KeyboardInterrupt` inside the block (from the main thread, where
    Python runs signal handlers); the handler before it is back after the block."""
    previous = signal.signal(signal.SIGTERM, _raise_interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
