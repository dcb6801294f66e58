"""franky-sim (a MuJoCo FR3 that speaks libfranka's protocol) driven by pylibfranka's torque
interface: the groundwork for tlsmc's Franka link (issue 17; docs/franka.md, "Testing against
franky-sim").

Starts ``franky-sim -s mujoco --hostname 127.0.0.1`` as a child process, connects
``pylibfranka.Robot("127.0.0.1")``, runs ``start_torque_control()`` / ``readOnce()`` /
``writeOnce(Torques)`` for the given robot time with a joint PD about the start pose (the robot,
simulated or real, adds gravity itself), and reports per tick: our own work between
``readOnce`` returning and ``writeOnce`` being called, the wall-clock period between two
``readOnce`` returns, and the robot's own clock (the ``Duration`` each ``readOnce`` returns).
Then what franky-sim does when the client stops without finishing the motion.

Run: python benches/franka_sim.py [--seconds 5] [--kp 30]   (needs tlsmc[franka] and franky-sim)
     python benches/franka_sim.py --link [--rounds 2] [--seconds 5]: tlsmc's Franka link
     (tlsmc.rt.franka.run_franka, dry runs) on fr3-track, each controller in turn, alternating with the bare PD
     above in every round: our work per tick (p50, p99, max) beside franky-sim, and its ratio to
     the PD's.

Everything stays on 127.0.0.1; the child is stopped (SIGTERM, then SIGKILL) by this process.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

HOST = "127.0.0.1"
#: libfranka's command port (TCP); the state stream is UDP to the port the client names.
COMMAND_PORT = 1337


def missing() -> str | None:
    """Why franky-sim cannot be run here, or ``None`` when it can."""
    try:
        import pylibfranka  # noqa: F401
    except ImportError:
        return "pylibfranka is not installed (pip install 'tlsmc[franka]')"
    if shutil.which("franky-sim", path=os.path.dirname(sys.executable)) is None and shutil.which("franky-sim") is None:
        return "franky-sim is not installed (pip install franky-sim)"
    return None


def _port_open(host: str, port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.settimeout(0.2)
        return s.connect_ex((host, port)) == 0


def _child_signals() -> None:
    # The child stops on SIGTERM/SIGINT even when this process was started with them ignored.
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@contextlib.contextmanager
def franky_sim(timeout: float = 120.0, fault: str | None = None) -> Iterator[subprocess.Popen[bytes]]:
    """franky-sim (MuJoCo) listening on 127.0.0.1:1337 while the block runs; stopped after it.
    ``fault``: one of benches/franky_sim_faults.py's, a fault a real robot can have (franky-sim's
    own process, patched before it starts)."""
    if _port_open(HOST, COMMAND_PORT):
        raise RuntimeError(f"{HOST}:{COMMAND_PORT} is already in use: another franky-sim or robot server runs")
    exe = shutil.which("franky-sim", path=os.path.dirname(sys.executable)) or shutil.which("franky-sim")
    if exe is None:
        raise RuntimeError("franky-sim is not installed")
    faults = Path(__file__).with_name("franky_sim_faults.py")
    cmd = [exe] if fault is None else [sys.executable, str(faults), fault]
    proc = subprocess.Popen(
        [*cmd, "-s", "mujoco", "--hostname", HOST],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        preexec_fn=_child_signals,
    )
    try:
        deadline = time.monotonic() + timeout
        while not _port_open(HOST, COMMAND_PORT):
            if proc.poll() is not None:
                out = proc.stdout.read().decode(errors="replace") if proc.stdout else ""
                raise RuntimeError(f"franky-sim exited with {proc.returncode} before listening: {out[-2000:]}")
            if time.monotonic() > deadline:
                raise RuntimeError(f"franky-sim did not listen on {HOST}:{COMMAND_PORT} within {timeout:g} s")
            time.sleep(0.1)
        yield proc
    finally:
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=10)
        if proc.stdout:
            proc.stdout.close()


@dataclass
class Ticks:
    """One torque-control run, per tick (seconds)."""

    work: list[float] = field(default_factory=list)
    period: list[float] = field(default_factory=list)
    robot_dt: list[float] = field(default_factory=list)
    q: list[list[float]] = field(default_factory=list)
    tau: list[list[float]] = field(default_factory=list)
    success_rate: list[float] = field(default_factory=list)
    wall: float = 0.0

    def percentiles(self, name: str) -> tuple[float, float, float]:
        v = np.asarray(getattr(self, name))
        return float(np.percentile(v, 50)), float(np.percentile(v, 99)), float(v.max())


def torque_loop(
    robot: Any, seconds: float, kp: float, kd: float, finish: bool = True, stall: tuple[int, float] | None = None
) -> Ticks:
    """``seconds`` of robot time of a joint PD about the start pose through ``start_torque_control``;
    ``stall = (tick, s)``: at that tick, wait ``s`` seconds before answering (a late command)."""
    import pylibfranka as plf

    ctl = robot.start_torque_control()
    ticks = Ticks()
    q0: np.ndarray | None = None
    robot_t = 0.0
    start = last = time.perf_counter()
    state = None
    while robot_t < seconds:
        state, dt = ctl.readOnce()
        now = time.perf_counter()
        q = np.asarray(state.q)
        if q0 is None:
            q0 = q
        tau = kp * (q0 - q) - kd * np.asarray(state.dq)
        cmd = plf.Torques(tau.tolist())
        done = time.perf_counter()
        ticks.period.append(now - last)
        ticks.work.append(done - now)
        ticks.robot_dt.append(dt.to_sec())
        ticks.q.append(list(state.q))
        ticks.tau.append(list(state.tau_J))
        ticks.success_rate.append(state.control_command_success_rate)
        last = now
        robot_t += dt.to_sec()
        if stall is not None and len(ticks.work) == stall[0]:
            time.sleep(stall[1])
        ctl.writeOnce(cmd)
    ticks.wall = time.perf_counter() - start
    ticks.period = ticks.period[1:]  # the first "period" is the start-up
    if finish and state is not None:
        cmd = plf.Torques([0.0] * 7)
        cmd.motion_finished = True
        ctl.writeOnce(cmd)
    return ticks


def probe(robot: Any) -> dict[str, Any]:
    """What one state holds (the fields a link would read)."""
    s = robot.read_once()
    model = robot.load_model()
    return {
        "robot_mode": str(s.robot_mode),
        "q": list(s.q),
        "dq": list(s.dq),
        "tau_J": list(s.tau_J),
        "control_command_success_rate": s.control_command_success_rate,
        "time": s.time.to_sec(),
        "current_errors": str(s.current_errors),
        "gravity (model)": list(model.gravity(s)),
    }


def link_rounds(rounds: int, seconds: float) -> None:
    """tlsmc's Franka link against the bare PD, alternating, ``rounds`` times (one franky-sim)."""
    import pylibfranka as plf

    from tlsmc.rt.franka import run_franka

    print(f"load before: {Path('/proc/loadavg').read_text().strip()}")
    rows: dict[str, list[tuple[float, float, float]]] = {}
    with franky_sim():
        for r in range(rounds):
            for name in ("bare PD", "Proposed", "RLTDE", "MLTDE", "PPPD"):
                if name == "bare PD":
                    robot = plf.Robot(HOST, plf.RealtimeConfig.kIgnore)
                    p50, p99, mx = (v * 1e6 for v in torque_loop(robot, seconds, 30.0, 3.0).percentiles("work"))
                    del robot
                else:
                    # A dry run: every step computed and logged as in a run, zero sent, so that no
                    # stop ends it early (fr3-track's gains lose a joint on franky-sim, docs/franka.md).
                    # The watchdog's wait is longer than the link's 75 ms: franky-sim stalls under load.
                    rep = run_franka(
                        HOST,
                        scenario="fr3-track",
                        controller=name,
                        duration=seconds,
                        rt="ignore",
                        dry_run=True,
                        state_timeout=0.5,
                    ).report
                    w = rep["franka"]["work_us"]
                    p50, p99, mx = w["p50"], w["p99"], w["max"]
                    why = rep["franka"]["stop"] or rep["franka"]["error"] or ""
                    print(f"  {name}: exit {rep['exit_reason']}, {rep['steps']} steps {why}")
                rows.setdefault(name, []).append((p50, p99, mx))
                print(f"round {r + 1} {name}: work p50 {p50:.1f} us, p99 {p99:.1f} us, max {mx:.1f} us", flush=True)
    print(f"load after: {Path('/proc/loadavg').read_text().strip()}")
    bare = np.median([p[1] for p in rows["bare PD"]])
    for name, v in rows.items():
        a = np.asarray(v)
        print(
            f"{name}: median over rounds p50 {np.median(a[:, 0]):.1f} us, p99 {np.median(a[:, 1]):.1f} us, "
            f"max {a[:, 2].max():.1f} us; p99 / bare PD's {np.median(a[:, 1]) / bare:.2f}"
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=5.0, help="robot time of the torque loop [s]")
    ap.add_argument("--kp", type=float, default=30.0, help="PD stiffness about the start pose [N·m/rad]")
    ap.add_argument("--kd", type=float, default=3.0, help="PD damping [N·m·s/rad]")
    ap.add_argument("--link", action="store_true", help="tlsmc's Franka link per controller against the bare PD")
    ap.add_argument("--rounds", type=int, default=2, help="with --link: alternating rounds")
    args = ap.parse_args()
    why = missing()
    if why:
        sys.exit(why)
    if args.link:
        link_rounds(args.rounds, args.seconds)
        return
    import pylibfranka as plf

    print(f"load before: {Path('/proc/loadavg').read_text().strip()}")
    with franky_sim():
        robot = plf.Robot(HOST, plf.RealtimeConfig.kIgnore)
        for k, v in probe(robot).items():
            print(f"{k}: {v}")
        ticks = torque_loop(robot, args.seconds, args.kp, args.kd)
        n = len(ticks.robot_dt)
        print(
            f"\n{n} ticks, robot time {sum(ticks.robot_dt):.3f} s, wall {ticks.wall:.2f} s "
            f"(x{ticks.wall / sum(ticks.robot_dt):.2f} of real time)"
        )
        for name in ("work", "period", "robot_dt"):
            p50, p99, mx = ticks.percentiles(name)
            print(f"{name}: p50 {p50 * 1e6:.1f} us, p99 {p99 * 1e6:.1f} us, max {mx * 1e6:.1f} us")
        drift = np.max(np.abs(np.asarray(ticks.q) - np.asarray(ticks.q[0])))
        print(
            f"largest joint drift from the start pose: {drift:.2e} rad; success rate min {min(ticks.success_rate):.3f}"
        )
        # A command 100 ms late: does the robot clock wait, or count lost commands?
        late = torque_loop(robot, 0.5, args.kp, args.kd, stall=(200, 0.1))
        k = int(np.argmax(late.robot_dt))
        print(
            f"a command 100 ms late: largest robot dt {max(late.robot_dt) * 1e3:.1f} ms (tick {k}), "
            f"success rate min {min(late.success_rate):.3f}, {len(late.robot_dt)} ticks for 0.5 s"
        )
        # The client stops without finishing the motion: what does the server do?
        ctl = robot.start_torque_control()
        for _ in range(50):
            ctl.readOnce()
            ctl.writeOnce(plf.Torques([0.0] * 7))
        del ctl
        del robot
        time.sleep(1.0)
        try:
            again = plf.Robot(HOST, plf.RealtimeConfig.kIgnore)
            s = again.read_once()
            print(f"after an unfinished stop: reconnect ok, mode {s.robot_mode}, errors {s.current_errors}")
            again.automatic_error_recovery()
            t2 = torque_loop(again, 0.2, args.kp, args.kd)
            print(f"and a new torque loop runs: {len(t2.robot_dt)} ticks")
        except Exception as e:  # what the server does is what we report
            print(f"after an unfinished stop: {type(e).__name__}: {e}")
    print(f"load after: {Path('/proc/loadavg').read_text().strip()}")


if __name__ == "__main__":
    main()
