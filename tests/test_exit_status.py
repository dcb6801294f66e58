"""The real-time commands' exit statuses and their stop on SIGTERM, each defined once: the
statuses in tlsmc-rt's table (``_tlsmc.EXIT_STATUS``, which ``tlsmc bridge --help`` reads), SIGTERM
as Ctrl-C in :mod:`tlsmc.rt.sigterm` (``tlsmc bridge``, ``--ros2``, ``tlsmc target``)."""

from __future__ import annotations

import signal

import pytest

from tlsmc import _tlsmc
from tlsmc.cli import main
from tlsmc.rt.sigterm import sigterm_as_interrupt


def test_the_bridge_help_gives_each_exit_status_of_tlsmc_rts_table(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["bridge", "--help"])
    text = " ".join(capsys.readouterr().out.split())  # argparse wraps the description
    listed = text[text.index("Exit status") :]
    for reason, status in _tlsmc.EXIT_STATUS.items():
        if status:
            assert f"{status} {reason}" in listed, (reason, status, listed)
    assert f"0 {' or '.join(r for r, s in _tlsmc.EXIT_STATUS.items() if s == 0)}" in listed
    assert f"{_tlsmc.EXIT_NOT_IN_CONTROL} the target did not apply our commands" in listed
    assert f"{_tlsmc.EXIT_OUTPUT_FAILED} an output file not written" in listed


def test_sigterm_raises_keyboard_interrupt_inside_the_block_only() -> None:
    before = signal.getsignal(signal.SIGTERM)
    with pytest.raises(KeyboardInterrupt), sigterm_as_interrupt():
        signal.raise_signal(signal.SIGTERM)
    assert signal.getsignal(signal.SIGTERM) is before
