"""The tests that send SIGINT pass however the suite is started: here they run again from a shell's
background job, which starts with SIGINT ignored (POSIX, Shell Command Language 2.11), as
`bash scripts/test.sh &` in a script would run them. conftest.py marks them `sigint`."""

from __future__ import annotations

import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve()


@pytest.mark.skipif(sys.platform == "win32", reason="needs a POSIX shell")
def test_the_sigint_tests_pass_when_started_from_a_background_job():
    py = shlex.quote(sys.executable)
    job = (
        # A check that the job really starts with SIGINT ignored: else this test would prove nothing.
        f"{py} -c 'import signal, sys; sys.exit(signal.getsignal(signal.SIGINT) is not signal.SIG_IGN)' &\n"
        "wait $! || { echo 'the background job did not start with SIGINT ignored'; exit 90; }\n"
        f"{py} -m pytest -q -p no:cacheprovider -p no:xdist -m sigint --ignore={shlex.quote(HERE.name)} &\n"
        "wait $!\n"
    )
    r = subprocess.run(
        ["bash", "-c", job], cwd=HERE.parent, capture_output=True, text=True, timeout=600, stdin=subprocess.DEVNULL
    )
    assert r.returncode == 0, f"exit {r.returncode}\n{r.stdout[-6000:]}\n{r.stderr[-3000:]}"
    summary = r.stdout.strip().splitlines()[-1]
    passed = re.search(r"(\d+) passed", summary)
    assert passed is not None, summary
    # Every selected test ran and passed: none skipped, failed or in error.
    assert not re.search(r"skipped|failed|error", summary), summary
    assert int(passed.group(1)) >= 10, summary
