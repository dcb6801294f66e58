"""A tiny progress bar on stderr, for anything that runs longer than a few seconds."""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from types import TracebackType
from typing import TextIO

__all__ = ["Progress", "ProgressArg", "ProgressBar"]

#: What a ``progress`` argument may be: ``True`` (a bar), ``False`` (none), a callable called as
#: ``progress(done, total)``, or ``None`` (a bar only for large jobs).
ProgressArg = bool | Callable[[int, int], object] | None


class ProgressBar:
    """A one-line progress bar.

    On a terminal the line is redrawn in place (at most every ``min_interval`` seconds); on
    anything else (a log file, a pipe, a test's captured stderr) it prints one line when it
    starts and one when it ends, so logs stay readable.

    Parameters
    ----------
    total : int
        The count that means done.
    label : str
        What is being done, printed before the bar.
    stream : TextIO, optional
        Where to draw; ``sys.stderr`` by default.
    min_interval : float
        Seconds between redraws on a terminal.
    """

    width = 30

    def __init__(self, total: int, label: str, *, stream: TextIO | None = None, min_interval: float = 0.1) -> None:
        if total < 0:
            raise ValueError(f"parameter `total` = {total}: must be >= 0")
        self.total = total
        self.label = label
        self.stream = stream if stream is not None else sys.stderr
        self.min_interval = min_interval
        self.done = 0
        self._start = time.perf_counter()
        self._last_draw = -float("inf")
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._closed = False
        if not self._tty:
            self.stream.write(f"{label}: started ({total} steps)\n")
            self.stream.flush()

    def __enter__(self) -> ProgressBar:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close(failed=exc_type is not None)

    def update(self, done: int, note: str = "") -> None:
        """Sets how much is done (clamped to ``total``) and redraws if it is time to."""
        self.done = max(0, min(done, self.total))
        now = time.perf_counter()
        if self._tty and (now - self._last_draw >= self.min_interval or self.done == self.total):
            self._last_draw = now
            self._draw(note)

    def advance(self, steps: int = 1, note: str = "") -> None:
        """Adds ``steps`` to what is done."""
        self.update(self.done + steps, note)

    def _draw(self, note: str) -> None:
        frac = self.done / self.total if self.total else 1.0
        filled = round(frac * self.width)
        bar = "#" * filled + "-" * (self.width - filled)
        elapsed = time.perf_counter() - self._start
        text = f"\r{self.label} [{bar}] {100 * frac:5.1f}% {elapsed:6.1f}s {note}"
        self.stream.write(text[:160].ljust(80))
        self.stream.flush()

    def close(self, *, failed: bool = False) -> None:
        """Ends the line; idempotent."""
        if self._closed:
            return
        self._closed = True
        elapsed = time.perf_counter() - self._start
        status = "stopped" if failed else "done"
        if self._tty:
            self._draw(status)
            self.stream.write("\n")
        else:
            self.stream.write(f"{self.label}: {status} ({self.done}/{self.total}) in {elapsed:.1f} s\n")
        self.stream.flush()


class Progress:
    """A ``progress`` argument put to work, for a run (its samples) or a batch (its runs): draws a
    :class:`ProgressBar` (``True``, or ``None`` with a ``total`` of at least ``auto_from``), or
    calls the user's ``progress(done, total)``. As a context manager it closes the bar, as
    stopped when the block raised."""

    def __init__(self, progress: ProgressArg, total: int, label: str, *, auto_from: int = 100) -> None:
        show = progress if isinstance(progress, bool) else progress is None and total >= auto_from
        self.total = total
        self.bar = ProgressBar(total, label) if show else None
        self.callback = progress if callable(progress) and not isinstance(progress, bool) else None

    def __enter__(self) -> Progress:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close(failed=exc_type is not None)

    def update(self, done: int) -> None:
        if self.bar is not None:
            self.bar.update(done)
        elif self.callback is not None:
            self.callback(done, self.total)

    @property
    def hook(self) -> Callable[[int, int], object] | None:
        """What a loop calls as ``hook(done, total)``: ``None`` when nothing is shown, so that a
        Rust loop does not call into Python for nothing."""
        if self.bar is None and self.callback is None:
            return None
        return lambda done, _total: self.update(done)

    def finish(self, done: int) -> None:
        """The bar at the count reached (a loop reports every so many steps, not its last); the
        user's callable is not called again."""
        if self.bar is not None:
            self.bar.update(done)

    def close(self, *, failed: bool = False) -> None:
        if self.bar is not None:
            self.bar.close(failed=failed)
