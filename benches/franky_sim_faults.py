"""franky-sim with a fault a real Franka can have and franky-sim never shows, for tests of what the
Franka link does then (tests/test_franka_link.py; docs/franka.md, "Testing against franky-sim").

    python benches/franky_sim_faults.py FAULT [franky-sim's own options]

FAULT is one of:

``refuse-torque``
    The robot answers the Move command that starts torque control (libfranka's
    ``kExternalController``) with ``kCommandRejectedDueToActivatedSafetyFunctions``, as an FR3
    does whose safety functions are active; every other command is franky-sim's own.
``success-rate-drop=T``
    From robot time T (s) on, every state reports a ``control_command_success_rate`` that falls by
    0.001 per ms from 1.0 (franky-sim always reports 1.0), as a robot does whose commands stop
    arriving in time: 0.9 is crossed 100 ms after T.

Everything else (the simulation, the wire protocol, the clock) is franky-sim's, unchanged; the
patches are made in this process before franky-sim's ``main`` starts.
"""

from __future__ import annotations

import dataclasses
import sys
from typing import Any

#: How fast the reported success rate falls once it starts to (per ms of robot time).
RATE_FALL_PER_MS = 0.001


def _refuse_torque() -> None:
    from franky_sim import franka_robot_protocol as proto

    original = proto.MoveCommand.handle

    def handle(self: Any, server: Any) -> None:
        if self.controller_mode == proto.MoveCommandControllerMode.kExternalController:
            self.reply(proto.MoveStatus.kCommandRejectedDueToActivatedSafetyFunctions)
            return
        original(self, server)

    proto.MoveCommand.handle = handle


def _success_rate_drop(t0: float) -> None:
    from franky_sim import base_simulator

    prop = base_simulator.BaseRobot.state

    def state(self: Any) -> Any:
        s = prop.fget(self)
        t = float(self._BaseRobot__prev_t)  # the robot time of this state (s)
        if t < t0:
            return s
        rate = max(0.0, 1.0 - RATE_FALL_PER_MS * round((t - t0) * 1e3))
        return dataclasses.replace(s, control_command_success_rate=rate)

    base_simulator.BaseRobot.state = property(state)


def main() -> int:
    if len(sys.argv) < 2:
        print(__doc__, file=sys.stderr)
        return 2
    fault = sys.argv.pop(1)
    if fault == "refuse-torque":
        _refuse_torque()
    elif fault.startswith("success-rate-drop="):
        _success_rate_drop(float(fault.split("=", 1)[1]))
    else:
        print(f"franky_sim_faults: unknown fault {fault!r}", file=sys.stderr)
        return 2
    from franky_sim.run_server import main as franky_main

    franky_main()
    return 0


if __name__ == "__main__":
    sys.exit(main())
