"""What a bridge run leaves: its output files (checked before any work, written after it) and its
report on stdout with the exit status. One module below every link's command (`tlsmc bridge` over
the wire, `--franka`, `--ros2`), so that none of them imports another."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

from tlsmc import _tlsmc
from tlsmc.outputs import check_distinct, check_output_file, output_dir, print_stdout
from tlsmc.rt.bridge import BridgeResult
from tlsmc.rt.rosbag_cli import check_bag, save_bag

__all__ = ["bridge_outputs", "exit_status_help", "report", "save_outputs"]


def exit_status_help() -> str:
    """The exit statuses for ``--help``, read from tlsmc-rt's table (``_tlsmc.EXIT_STATUS``, by the
    report's ``exit_reason``; ``EXIT_NOT_IN_CONTROL``, ``EXIT_OUTPUT_FAILED``): no status is written
    here but argparse's 2."""
    words: dict[int, list[str]] = {
        2: ["bad usage, a refused option or no target (before any torque)"],
        _tlsmc.EXIT_NOT_IN_CONTROL: [
            "the target did not apply our commands (the report's in_control false, by its in_control_rule)"
        ],
        _tlsmc.EXIT_OUTPUT_FAILED: ["an output file not written (after the report)"],
    }
    for reason, status in _tlsmc.EXIT_STATUS.items():
        words.setdefault(status, []).append(reason)
    return "Exit status (the report's exit_reason): " + ", ".join(
        f"{status} {' or '.join(words[status])}" for status in sorted(words)
    )


def bridge_outputs(args: Any) -> dict[str, Path]:
    """The files to write, checked before any work: ``--report``, ``--log``, ``--mcap``, and
    ``--out DIR``'s report.json and samples.csv where those are not given."""
    files: dict[str, Path] = {}
    if args.out:
        # Made and probed for writing before any work: a bad --out must not lose the run.
        d = output_dir(args.out)
        files = {"report": d / "report.json", "log": d / "samples.csv"}
    for flag in ("report", "log", "mcap"):
        path = getattr(args, flag)
        if path:
            check_output_file(f"--{flag}", Path(path))
            files[flag] = Path(path)
    if getattr(args, "bag", None):
        files["bag"] = check_bag(args.bag)
    check_distinct({f"--{flag}": path for flag, path in files.items()})
    return files


def save_outputs(files: dict[str, Path], result: BridgeResult) -> int:
    """Writes every output file asked for, each tried even when another fails (a full disk):
    0, or the exit code of a lost output (``EXIT_OUTPUT_FAILED``, tlsmc-rt's) after one line
    per failure on stderr; the report still goes to stdout."""
    failed = 0
    savers = {"report": result.save_report, "log": result.save_csv, "mcap": result.save_mcap}
    savers["bag"] = lambda path: save_bag(path, result)
    for flag, path in files.items():
        try:
            savers[flag](path)
        except (OSError, ValueError) as e:
            print(
                f"tlsmc bridge: error: --{flag} {path}: cannot write ({getattr(e, 'strerror', None) or e})",
                file=sys.stderr,
            )
            failed = _tlsmc.EXIT_OUTPUT_FAILED
    return failed


def report(files: dict[str, Path], result: BridgeResult | int) -> int:
    """Writes the files, prints the report; the exit code."""
    if isinstance(result, int):
        return result
    failed = save_outputs(files, result)
    print_stdout(json.dumps(result.report, indent=2))
    if failed:
        return failed
    report = result.report
    status = _tlsmc.EXIT_STATUS[report["exit_reason"]]
    if report["exit_reason"] == "foreign_command":
        why = report["foreign_command"]["what"]
        print(
            f"tlsmc bridge: the target applies a command we did not send ({why}); zero torque sent, run ended",
            file=sys.stderr,
        )
    if report["exit_reason"] == "link_stop":
        what = report["link_stop"]["what"]
        print(f"tlsmc bridge: the link stopped the run ({what}); zero torque sent", file=sys.stderr)
    if report["exit_reason"] == "target_restarted":
        print(
            f"tlsmc bridge: the target restarted under the run (boot id {report['target_boot']:#x}, "
            f"now {report['target_boot_new']:#x}); zero torque sent, run ended",
            file=sys.stderr,
        )
    if status == 0 and not report["in_control"]:
        print(
            f"tlsmc bridge: the target did not follow our run in {report['states_not_ours']} states of "
            f"{report['steps']} steps (its watchdog on in {report['watchdog_states']}): it did not apply "
            f"our commands ({report['in_control_rule']})",
            file=sys.stderr,
        )
        return _tlsmc.EXIT_NOT_IN_CONTROL
    return status
