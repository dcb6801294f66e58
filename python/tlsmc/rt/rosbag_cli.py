"""``--bag DIR`` for the loops' CLIs: checked before the run (the folder and the ``rosbags``
package), written after it from the loop's log and report (tlsmc.rosbag)."""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path
from typing import TYPE_CHECKING

from tlsmc._tlsmc import ParameterError

if TYPE_CHECKING:
    from tlsmc.rt.bridge import BridgeResult

__all__ = ["check_bag", "save_bag"]


def check_bag(path: str) -> Path:
    """``--bag DIR`` as a Path, refused in one line before any work: a file, a non-empty folder, a
    path below a file, or no ``rosbags`` installed."""
    from tlsmc.rosbag import check_bag_path

    if importlib.util.find_spec("rosbags") is None:
        raise ParameterError("--bag needs the optional `rosbags` package: pip install 'tlsmc[ros2]'")
    try:
        return check_bag_path(path, "--bag")
    except OSError as e:
        raise ParameterError(str(e)) from None


def save_bag(path: str | os.PathLike[str], result: BridgeResult) -> None:
    """Writes the run's log and report as the bag at ``path``."""
    from tlsmc.rosbag import write_loop_bag

    write_loop_bag(path, result.log, result.report)
