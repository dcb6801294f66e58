"""Both sides of the ROS 2 link test, run inside a network namespace the test made (`unshare -n`):

    python ros2_peer.py netns OUT.json [robot|link|old|nostart]

brings the namespace's loopback up (multicast routed to it), starts the robot (`robot` mode, another
process: a ros2_control-like Panda on Cyclone DDS, integrated by the core's Arm.step in lockstep: it
publishes rt/joint_states, waits for the efforts answering it on rt/effort_controller/commands and
integrates one Ts of simulated time with them; it keeps to the wall clock, state k no sooner than
k ms after its start, so its stamps advance at the real rate as a real robot's do, as long as the
pair keeps up), runs tlsmc.rt.ros2.run_link against it and writes both sides' accounts to OUT.json.
`robot`/`link`: that side is SIGKILLed at the 500th state; `old`: from its 500th state on the robot
publishes each state 20 ms after the previous one but stamps it 1 ms later (its states grow old);
`nostart`: the link gives up after 3 s without a state. Both sides read ROS_AUTOMATIC_DISCOVERY_RANGE
and ROS_STATIC_PEERS (tlsmc.rt.ros2.discovery_config)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from typing import Any

import numpy as np

import tlsmc
from tlsmc import _tlsmc
from tlsmc.rt import ros2

LINK_DURATION = 1.0
ROBOT_MAX_S = 30.0
# The robot ends when no command came for this long after the first (the link has gone).
COMMANDS_STALE_S = 0.5
# A command not there this long after its state: the robot integrates with the previous one.
LATE_S = 0.02
FIRST_DRAIN_S = 0.01  # after the first command: the answers to earlier states arrive (a few DDS round trips)
# No command at all this long after the start: the robot gives up.
NO_COMMAND_S = 15.0


def panda() -> tuple[_tlsmc.Arm, list[float]]:
    sc = tlsmc.builtin("panda-track")
    plant = sc.to_dict()["plant"]
    arm = _tlsmc.Arm.from_urdf(plant["path"], tip=plant.get("tip"))
    return arm, [float(v) for v in sc.raw.theta0]


def robot(out: str, mode: str | None = None) -> None:
    from cyclonedds.domain import Domain, DomainParticipant
    from cyclonedds.pub import DataWriter
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic

    arm, theta0 = panda()
    names = arm.joint_names
    theta, dq = np.array(theta0), np.zeros(arm.joints)
    tau = np.zeros(arm.joints)
    config = ros2.discovery_config()
    _domain = Domain(0, config) if config is not None else None
    dp = DomainParticipant(0)
    writer = DataWriter(dp, Topic(dp, ros2.STATES_TOPIC, ros2.JointState), qos=ros2._qos())
    reader = DataReader(dp, Topic(dp, ros2.COMMANDS_TOPIC, ros2.Float64MultiArray), qos=ros2._qos())
    received, late, last_cmd, first_cmd_at, last_cmd_at = 0, 0, None, None, None
    rtt_us: list[float] = []
    reason = "max_duration"
    start = time.monotonic()
    t, k = 0.0, 0
    stopped = []
    signal.signal(signal.SIGTERM, lambda *_: stopped.append(1))
    old_from: int | None = None  # `old`: the state from which each is older than the last
    while time.monotonic() - start < ROBOT_MAX_S:
        if stopped:
            reason = "sigterm"
            break
        # A robot's clock: state k no sooner than k ms after the start (late ones catch up).
        ahead = start + k * 1e-3 - time.monotonic()
        if old_from is not None and k >= old_from:
            ahead = 20e-3  # 20 ms a state, stamped 1 ms apart: each state older than the last
        if ahead > 0:
            time.sleep(ahead)
        sec, nsec = divmod(k * 1_000_000, 1_000_000_000)
        sent = time.monotonic()
        writer.write(
            ros2.JointState(ros2.Header(ros2.Time(sec, nsec), ""), names, theta.tolist(), dq.tolist(), tau.tolist())
        )
        # Lockstep: wait (up to LATE_S) for the command answering this state, then integrate one
        # Ts of simulated time with it (the stamps are simulated time, not the wall clock).
        cmds = []
        waited = time.monotonic()
        # At rest before the first command: the next state is due in a millisecond, not LATE_S.
        wait_s = LATE_S if first_cmd_at is not None else max(start + (k + 1) * 1e-3 - waited, 0.0)
        while not cmds and time.monotonic() - waited < wait_s:
            cmds = [c for c in reader.take(N=64) if isinstance(c, ros2.Float64MultiArray)]  # not disposal notes
            if not cmds:
                time.sleep(5e-5)
        if cmds and first_cmd_at is None:
            # The first command may answer an older state than this one, with the answers to the
            # states between still in flight: take them all before the lockstep starts, else the
            # robot applies each command one state late for the whole run (two samples of delay).
            time.sleep(FIRST_DRAIN_S)
            cmds += [c for c in reader.take(N=64) if isinstance(c, ros2.Float64MultiArray)]
        now = time.monotonic()
        if cmds:
            if first_cmd_at is not None:  # state published -> its efforts taken (DDS round trip)
                rtt_us.append((now - sent) * 1e6)
            received += len(cmds)
            last_cmd = list(cmds[-1].data)
            tau = np.array(last_cmd)
            first_cmd_at = first_cmd_at or now
            if mode == "old" and old_from is None:
                old_from = k + 500
            last_cmd_at = now
        else:
            late += first_cmd_at is not None
            if first_cmd_at is None and now - start > NO_COMMAND_S:
                reason = "no_commands"
                break
            if last_cmd_at is not None and now - last_cmd_at > COMMANDS_STALE_S:
                reason = "commands_stale"
                break
        if first_cmd_at is not None:  # held at rest at the initial state until the first command
            theta, dq = arm.step(theta, dq, tau, t, 1e-3, substeps=5)
        t += 1e-3
        k += 1
    with open(out, "w") as f:
        json.dump(
            {
                "reason": reason,
                "states_published": k,
                "commands_received": received,
                "late": late,
                "last_command": last_cmd,
                "rtt_us": rtt_us,
            },
            f,
        )


def up() -> None:
    """The namespace's loopback up, multicast routed to it (DDS discovery). Refused outside a
    fresh namespace (any interface but `lo`): the host's routes are never touched."""
    # /proc/self/net is this process's namespace (sysfs would still show the host's).
    with open("/proc/self/net/dev") as f:
        others = sorted({line.split(":")[0].strip() for line in f.readlines()[2:]} - {"lo"})
    if others:
        raise SystemExit(f"ros2_peer: not in a fresh network namespace (interfaces {others}): run it under unshare -n")
    for cmd in (
        ["ip", "link", "set", "lo", "up"],
        ["ip", "link", "set", "lo", "multicast", "on"],
        ["ip", "route", "add", "224.0.0.0/4", "dev", "lo"],
    ):
        subprocess.run(cmd, check=True)


class KillAt:
    """The loop state, passed through, that SIGKILLs ``victim`` (this process: the link; or the
    robot) at its ``steps``-th sample: one side dies without a word mid-run."""

    def __init__(self, state: Any, steps: int, victim: int) -> None:
        self.state, self.steps, self.victim, self.seen = state, steps, victim, 0

    def on_sample(self, *args: Any, **kw: Any) -> bool:
        self.seen += 1
        if self.seen == self.steps:
            os.kill(self.victim, signal.SIGKILL)
        return bool(self.state.on_sample(*args, **kw))

    def __getattr__(self, name: str) -> Any:
        return getattr(self.state, name)


def netns(out: str, kill: str | None) -> None:
    up()
    robot_out = out + ".robot.json"
    mode = ["old"] if kill == "old" else []
    peer = subprocess.Popen([sys.executable, __file__, "robot", robot_out, *mode], preexec_fn=os.setpgrp)
    arm, _ = panda()
    sc = tlsmc.builtin("panda-track")
    duration = LINK_DURATION if kill in (None, "nostart") else ROBOT_MAX_S
    st = _tlsmc.LoopState(
        scenario=sc, controller="pppd", duration=duration, window=(0.0, LINK_DURATION), link="ros2 test"
    )
    loop: Any = st
    if kill in ("robot", "link"):
        victim = os.getpid() if kill == "link" else peer.pid
        loop = KillAt(st, 500, victim)
    # A loaded 2-core machine stalls either side now and then: 200 ms without a state. The robot
    # is a simulation in lockstep with the link: when the pair runs slower than real time its
    # stamps fall behind the wall clock and its states age (136 ms seen at load 7): 1 s of age.
    startup_s = 3.0 if kill == "nostart" else 20.0
    report = ros2.run_link(loop, arm.joint_names, stale_s=0.2, stamp_age_s=1.0, startup_s=startup_s)
    if kill == "nostart":
        peer.terminate()  # it would wait NO_COMMAND_S for a command
    peer.wait(60)
    robot_side = None
    if kill not in ("robot", "nostart"):
        with open(robot_out) as f:
            robot_side = json.load(f)
    with open(out, "w") as f:
        json.dump({"report": report, "robot": robot_side, "log": st.log().tolist()}, f)


def netns_cli(out: str) -> None:
    """`tlsmc bridge --ros2` against the robot; the CLI's exit code, report and files in OUT."""
    up()
    robot_out = out + ".robot.json"
    peer = subprocess.Popen([sys.executable, __file__, "robot", robot_out], preexec_fn=os.setpgrp)
    cli = subprocess.run(
        [
            sys.executable, "-m", "tlsmc.cli", "bridge", "--ros2", "--scenario", "panda-track",
            "--controller", "pppd", "--duration", str(LINK_DURATION), "--window", f"0,{LINK_DURATION}",
            "--out", out + ".run", "--bag", out + ".run/bag", "--ros2-stale-ms", "200",
            "--ros2-stamp-age-ms", "1000", *sys.argv[3:],
        ],
        capture_output=True, text=True, timeout=90, check=False,
    )  # fmt: skip
    peer.wait(60)
    with open(robot_out) as f:
        robot_side = json.load(f)
    with open(out, "w") as f:
        json.dump({"code": cli.returncode, "stdout": cli.stdout, "stderr": cli.stderr, "robot": robot_side}, f)


if __name__ == "__main__":
    if sys.argv[1] == "robot":
        robot(sys.argv[2], sys.argv[3] if len(sys.argv) > 3 else None)
    elif sys.argv[1] == "cli":
        netns_cli(sys.argv[2])
    else:
        netns(sys.argv[2], sys.argv[3] if len(sys.argv) > 3 else None)
