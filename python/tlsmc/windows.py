"""The metrics window every command and study uses unless told otherwise: Table 3's 5–8 s (the
bindings' one definition, ``_tlsmc.TABLE3_WINDOW``), or the whole of a run too short for it."""

from __future__ import annotations

from tlsmc import _tlsmc

__all__ = ["DEFAULT_WINDOW_TEXT", "TABLE3_WINDOW", "default_window"]

#: The paper's Table 3 window (s).
TABLE3_WINDOW: tuple[float, float] = (float(_tlsmc.TABLE3_WINDOW[0]), float(_tlsmc.TABLE3_WINDOW[1]))
#: :func:`default_window` in words, for help texts and docstrings.
DEFAULT_WINDOW_TEXT = (
    f"{TABLE3_WINDOW[0]:g} {TABLE3_WINDOW[1]:g}, or the whole run if shorter than {TABLE3_WINDOW[1]:g} s"
)


def default_window(duration: float) -> tuple[float, float]:
    """Table 3's window for a run that reaches its end, else the whole run ``(0, duration)``."""
    return TABLE3_WINDOW if duration >= TABLE3_WINDOW[1] else (0.0, duration)
