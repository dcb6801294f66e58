"""What every command shares for its outputs, below all of them: printing on stdout
(:func:`print_stdout`), and the one check of output paths, made before any work starts so that a
bad path cannot lose a finished run: ``--out DIR`` folders, output files (``--json``, ``--report``, ``--log``,
``--mcap``) and two flags naming the same file. Used by every subcommand that writes
(cli.py, study/montecarlo.py, study/tune.py, rt/target.py, rt/bridge_cli.py); tlsmc-rt keeps the same rules in
crates/tlsmc-rt/src/outputs.rs.
"""

from __future__ import annotations

import os
import stat
import sys
import tempfile
from collections.abc import Mapping
from pathlib import Path

from tlsmc._tlsmc import ParameterError

__all__ = ["check_distinct", "check_output_dir", "check_output_file", "output_dir", "output_file", "print_stdout"]


def _probe(folder: Path, shown: str, flag: str) -> None:
    """Creates and removes a file in ``folder``: the only reliable test that it can be written
    (permissions, read-only or pseudo file systems such as /proc, running as root)."""
    try:
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".tlsmc-probe-"):
            pass
    except OSError as e:
        raise ParameterError(f"{flag} {shown}: cannot write there ({e.strerror or e})") from None


def output_dir(path: str | os.PathLike[str], flag: str = "--out") -> Path:
    """An output folder: made if missing, and probed for writing. A problem is a
    :class:`ParameterError`, which the CLI reports as one line with exit code 2."""
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise ParameterError(f"{flag} {path}: exists and is not a directory")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise ParameterError(f"{flag} {path}: cannot make the folder ({e.strerror or e})") from None
    _probe(out, str(path), flag)
    return out


def check_output_dir(path: str | os.PathLike[str], flag: str = "--out") -> None:
    """Checks an output folder can be made and written, leaving nothing behind (a job refused
    later for another reason makes no folder): an existing one is probed, else the nearest
    folder above it that exists, which must be a folder all the way up."""
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise ParameterError(f"{flag} {path}: exists and is not a directory")
    above = out
    while not above.exists():
        if above.parent == above:
            break
        above = above.parent
    if not above.is_dir():
        raise ParameterError(f"{flag} {path}: {above} is not a directory, so the folder cannot be made")
    _probe(above, str(path), flag)


def _unwritable(path: Path) -> str | None:
    """Why ``path`` cannot be an output file (``None`` if it can). A FIFO or socket is refused
    without opening it (an open would block until a reader comes); an existing file or device is
    opened to append, which changes nothing; a new file's folder is probed."""
    try:
        mode = path.stat().st_mode
    except FileNotFoundError:
        mode = None
    except OSError as e:
        return f"cannot write there ({e.strerror or e})"
    if mode is not None and stat.S_ISDIR(mode):
        return "is a directory: must be a file name"
    if mode is not None and (stat.S_ISFIFO(mode) or stat.S_ISSOCK(mode)):
        return "is a FIFO or socket: must be a file (an open would block)"
    if mode is None:
        if not path.parent.is_dir():
            return f"the folder {path.parent} does not exist"
        try:
            with tempfile.NamedTemporaryFile(dir=path.parent, prefix=".tlsmc-probe-"):
                pass
        except OSError as e:
            return f"cannot write there ({e.strerror or e})"
        return None
    try:
        with path.open("a", encoding="utf-8"):
            pass
    except OSError as e:
        return f"cannot write there ({e.strerror or e})"
    return None


def check_output_file(flag: str, path: Path) -> None:
    """An output file, checked before the run (a bad path must not lose it at the end)."""
    problem = _unwritable(path)
    if problem:
        raise ParameterError(f"{flag} {path}: {problem}")


def output_file(path: str | os.PathLike[str], flag: str = "--out") -> Path:
    """An output file, checked like :func:`check_output_file`; returns it as a Path."""
    out = Path(path)
    check_output_file(flag, out)
    return out


def check_distinct(files: Mapping[str, Path]) -> None:
    """Refuses two flags that name the same file (``--mcap X --log X``): the second would
    overwrite the first, and one of the outputs would be lost without a word."""
    seen: dict[str, str] = {}
    for flag, path in files.items():
        key = os.path.realpath(path)
        if key in seen:
            raise ParameterError(f"{flag} {path}: the same file as {seen[key]}: each output needs its own file")
        seen[key] = flag


def print_stdout(text: str) -> None:
    """Prints ``text`` on stdout; a reader that went away (``| head -c1``: EPIPE) is not an error.

    Files are written before this is called, so nothing is lost. stdout is pointed at /dev/null
    so that the interpreter's own flush at exit raises nothing either.
    """
    try:
        print(text, flush=True)
    except BrokenPipeError:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
