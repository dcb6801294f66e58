"""A deterministic model of the fault-injection run (not a test): why RLTDE's worst error under
frame loss is bimodal, and what the candidate loop changes do to it (docs/bridge.md, "Lost frames
and the TDE").

The model is the real-time loop without its timing noise: the bindings' JointOne plant (5 RK4
substeps per 1 ms period), the 5760 ppr encoder, the loop's velocity filter and controller; the
command computed from state k takes effect from substep ``lag`` of period k (0.2 ms each; the
target applies a command from the first substep boundary after it arrives); every 10th state and
every 10th command are lost, the two patterns starting at the offsets the run's start-up happened
to give. For each case it prints the worst |e| over 2.5 s and the largest adapted gain.

Strategies for a lost frame: ``loop`` (what both loops do: step on received states only; the
filter is fed the straight line across a gap; the TDE takes the target's torque only on WATCHDOG),
``applied`` (the TDE always takes the torque the target reports it applied), ``bridge`` (the
controller is also stepped through each lost state's sample), ``both``, ``skip`` (a state whose
ack says the target did not get our last command is not stepped: the TDE would pair its
acceleration with a torque that was not applied; the previous command is sent again) and
``skiphold`` (the same, nothing sent: the target keeps what it holds), ``resend`` (such a state is
stepped, so the filter's and the TDE's memory move on, but its torque is not sent: the previous
command is sent again, and the TDE told so) and ``resend_applied`` (the same, and the TDE first
told the torque the target applied instead of the lost command).

Run: python benches/loss_model.py [--controller RLTDE] [--lags 1,2] [--kc2-max 70]
[--strategies loop,applied,bridge,both,skip,skiphold,resend,resend_applied] [--loss-off-above 150]
"""

from __future__ import annotations

import argparse
import math

import numpy as np

import tlsmc

QUANTUM = 2 * math.pi / 5760
TS = 1e-3
SUBSTEPS = 5


def run(
    controller: str,
    strategy: str,
    off_states: int,
    off_commands: int,
    lag: int,
    loss: bool = True,
    kc2_max: float | None = None,
    loss_off_above: float | None = None,
) -> tuple[float, float]:
    """One 2.5 s run of the model: (worst |e| in degrees, largest first adapted gain).
    ``kc2_max``: RLTDE's optional bound on its switching gain (none in the experiment's set).
    ``loss_off_above``: no more loss once the first adapted gain has passed this."""
    sc = tlsmc.experiment().raw
    ctrl, sensor, ref = sc.controller(controller), sc.sensor(), sc.reference
    if kc2_max is not None:
        ctrl = type(ctrl)(**{**ctrl.params, "kc2_max": kc2_max})
    plant = tlsmc.JointOne()
    theta, theta_dot = np.zeros(1), np.zeros(1)
    held = 0.0
    last: tuple[int, float] | None = None
    n_cmd = 0
    # The last command sent was lost (the next state's ack says so) and the torque it carried.
    cmd_lost = False
    tau = 0.0
    worst = gain_max = 0.0
    for k in range(int(2.5 / TS)):
        t = k * TS
        applied = held
        theta_q = round(float(theta[0]) / QUANTUM) * QUANTUM
        new_tau = None
        if not (loss and (k + off_states) % 10 == 9):
            if last is not None and k - last[0] > 1:
                d = k - last[0]
                for i in range(1, d):
                    y, y_dot = sensor.from_position((last[1] + (theta_q - last[1]) * i / d,))
                    if strategy in ("bridge", "both"):
                        ti = (last[0] + i) * TS
                        ctrl.set_applied_torque((applied,))
                        ctrl.step(ti, y, y_dot, *ref.at(ti))
                if strategy == "bridge":
                    ctrl.set_applied_torque((applied,))
            if strategy in ("applied", "both") or (strategy == "resend_applied" and cmd_lost):
                ctrl.set_applied_torque((applied,))
            y, y_dot = sensor.from_position((theta_q,))
            r = ref.at(t)
            if not (strategy in ("skip", "skiphold") and cmd_lost):
                stepped = float(ctrl.step(t, y, y_dot, *r)[0])
                if strategy in ("resend", "resend_applied") and cmd_lost:
                    ctrl.set_applied_torque((tau,))
                else:
                    tau = stepped
            worst = max(worst, abs(math.degrees(theta_q - float(r[0][0]))))
            gains = ctrl.gains
            if gains:
                gain_max = max(gain_max, float(next(iter(gains.values()))[0]))
            if loss_off_above is not None and gain_max > loss_off_above:
                loss = False
            skipped = strategy in ("skip", "skiphold", "resend", "resend_applied") and cmd_lost
            cmd_lost = loss and (n_cmd + off_commands) % 10 == 9
            if not cmd_lost and not (skipped and strategy == "skiphold"):
                new_tau = tau
            n_cmd += 1
            last = (k, theta_q)
        for j in range(SUBSTEPS):
            if j == lag and new_tau is not None:
                held = max(-30.0, min(30.0, new_tau))
            theta, theta_dot = plant.step(theta, theta_dot, (held,), t + j * TS / SUBSTEPS, TS / SUBSTEPS)
    return worst, gain_max


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--controller", default="RLTDE")
    ap.add_argument("--strategies", default="loop,applied,bridge,both")
    ap.add_argument("--lags", default="1,2", help="substeps before a command takes effect (0.2 ms each)")
    ap.add_argument("--kc2-max", type=float, default=None, help="RLTDE only: bound its switching gain k̂c2")
    ap.add_argument(
        "--loss-off-above",
        type=float,
        default=None,
        help="no more loss once the adapted gain has passed this (does the runaway go on by itself?)",
    )
    args = ap.parse_args()
    lags = [int(x) for x in args.lags.split(",")]
    base = run(args.controller, "loop", 0, 0, 2, loss=False, kc2_max=args.kc2_max)[0]
    bound = 2 * base + 0.2
    print(f"{args.controller}: no loss, worst |e| {base:.3f} deg; the fault test's bound {bound:.3f} deg")
    for strategy in args.strategies.split(","):
        grid = [(s, c, lag) for lag in lags for s in range(10) for c in (0, 2, 4, 6, 8)]
        cases = [
            run(args.controller, strategy, s, c, lag, kc2_max=args.kc2_max, loss_off_above=args.loss_off_above)
            for s, c, lag in grid
        ]
        over = sum(e > bound for e, _ in cases)
        worst = max(e for e, _ in cases)
        print(
            f"  {strategy:8s} {len(cases)} cases: over the bound in {over}, worst {worst:.2f} deg, "
            f"largest gain {max(g for _, g in cases):.0f}"
        )


if __name__ == "__main__":
    main()
