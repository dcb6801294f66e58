"""The annotated scenario-file export: every key under a comment giving its meaning, unit and rule,
options that are off written commented out."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from tlsmc import _tlsmc
from tlsmc._toml import Commented, dumps
from tlsmc.controller_names import CANONICAL
from tlsmc.scenario_file.rules import MAX_DELAY, MAX_NAME, PLANTS, START_KEYS, ModelRule

_TOML_HEADER = """tlsmc scenario {name!r}: every key with its value, unit and rule. Edit it, then
  tlsmc run FILE.toml
The equations behind the keys are in docs/model.md (section numbers below). Per-joint values are
one number (every joint) or a list with one per joint. A commented-out key (# key = value) is an
option that is off: remove the "# " to switch it on. A controller key left out takes its Table 2
value, except on an arm from a model file, where the ones that scale with inertia come from its
mass matrix at the initial pose (docs/model.md §5.4). SI units: rad, rad/s, N·m, s."""


#: Comment above each key of an exported scenario: meaning [unit]; rule (docs/model.md section).
KEY_NOTES: dict[str, str] = {
    "name": f"scenario name, shown in tables and figures; 1 to {MAX_NAME} characters",
    "controllers": f"the controllers `tlsmc run` runs; any of {', '.join(_tlsmc.CONTROLLERS)}",
    "plant": "the plant (docs/model.md §2-3)",
    "plant.model": (
        '"two-link" (the 2-DOF arm of Appendix C), "joint-one" (the joint-1 target), "urdf" (any serial arm,\n'
        'our rigid-body dynamics) or "mujoco" (an MJCF model stepped by MuJoCo)'
    ),
    "plant.l1": "link 1 length [m]; > 0 (Table 1)",
    "plant.l2": "link 2 length [m]; > 0 (Table 1)",
    "plant.m1": "link 1 mass [kg]; > 0 (Table 1)",
    "plant.m2": "link 2 mass [kg]; > 0 (Table 1)",
    "plant.a1": "joint 1 viscous friction [N·m·s/rad]; >= 0 (Table 1)",
    "plant.a2": "joint 2 viscous friction [N·m·s/rad]; >= 0 (Table 1)",
    "plant.g": "gravitational acceleration [m/s²]; >= 0",
    "plant.j": "joint inertia J [kg·m²]; > 0",
    "plant.b": "viscous friction b [N·m·s/rad]; >= 0",
    "plant.fc": "Coulomb friction level Fc [N·m]; >= 0",
    "plant.omega_c": "velocity scale of the smoothed Coulomb friction Fc·tanh(θ̇/ω_c) [rad/s]; > 0",
    "loop": "the sampled-data loop (docs/model.md §6)",
    "loop.ts": "sample time Ts, also every controller's unless it sets its own [s]; 0 < ts <= 1",
    "loop.substeps": "RK4 steps per sample (h = ts/substeps); integer in 1..=1000",
    "loop.duration": "run length [s]; > 0, at most 10 million samples (duration/ts)",
    "loop.tau_max": "actuator limit |τ| <= tau_max, also every controller's output limit [N·m]; per joint, > 0",
    "initial": "the plant state at t = 0",
    "initial.theta": "joint angles θ(0) [rad]; per joint",
    "initial.theta_dot": "joint velocities θ̇(0) [rad/s]; per joint",
    "reference": "desired angle amplitude·sin(omega·t + phase) + offset, per joint (docs/model.md §7)",
    "reference.amplitude": "amplitude [rad]; per joint, finite",
    "reference.omega": "angular frequency [rad/s]; per joint, finite",
    "reference.phase": "phase [rad]; per joint, finite",
    "reference.offset": "offset [rad]; per joint, finite",
    "reference.start": (
        "a jerk-limited move (Ruckig) from [initial] to the sinusoid's first point (its angle, velocity and\n"
        "acceleration), before it: the sinusoid then runs from the move's end, θ_d(t) = sinusoid(t - T)"
    ),
    "reference.start.velocity": "the move's limit |θ̇_d| <= velocity [rad/s]; per joint, > 0, >= |θ̇_d(0)|",
    "reference.start.acceleration": "the move's limit |θ̈_d| <= acceleration [rad/s²]; per joint, > 0, >= |θ̈_d(0)|",
    "reference.start.jerk": "the move's limit on the jerk of θ_d [rad/s³]; per joint, > 0",
    "sensor": "what the controller measures (docs/model.md §6.1)",
    "sensor.quantum": "encoder resolution [rad]; > 0 (or ppr = pulses per revolution instead, an integer >= 1)",
    "sensor.cutoff_hz": "velocity low-pass cut-off f_c [Hz]; > 0, inf = no filter",
    "disturbance": "disturbance torque τ_d (enters as in eq. (1), opposing τ) (docs/model.md §7)",
    "disturbance.pulses": (
        "rectangular pulses: joint (0-based), start [s] >= 0, width [s] > 0, amplitude [N·m];\n"
        "each acts for start <= t < start + width; overlapping pulses add"
    ),
    "disturbance.poisson": "seeded random pulses (a Poisson process), added to `pulses`",
    "disturbance.poisson.joint": "the joint they act on (0-based)",
    "disturbance.poisson.rate": "mean arrivals per second [1/s]; > 0",
    "disturbance.poisson.amplitude": "each pulse's amplitude is uniform in ±amplitude [N·m]; >= 0",
    "disturbance.poisson.width": "each pulse's width is uniform in [min, max] [s]",
    "disturbance.poisson.seed": "seed of the generator (the same pulses on every platform); integer >= 0",
    "disturbance.poisson.duration": "pulses start within [0, duration) [s]; > 0; default: loop.duration",
    "controller": "controller parameters; a key left out takes the value of Table 2 (docs/model.md §4-5)",
    "controller.proposed": "the proposed controller, eqs. (3)-(17) (docs/model.md §4)",
    "controller.proposed.m_bar": "nominal inertia M̄ of the TDE, eq. (8) [kg·m²]; per joint, > 0",
    "controller.proposed.k0_bar": "nominal sliding gain k̄0, eq. (15) [1/s]; per joint, > 0",
    "controller.proposed.k1_bar": "nominal driving gain k̄1, eq. (10) [1/s]; per joint, >= 0",
    "controller.proposed.k2_bar": "nominal robust gain k̄2, eq. (11) [rad/s²]; per joint, >= 0",
    "controller.proposed.eta0": "leakage rate η0 of ǩ0, eq. (16) [1/s]; per joint, >= 0, ts·η0 < 1",
    "controller.proposed.eta1": "leakage rate η1 of ǩ1, eq. (14) [1/s]; per joint, >= 0, ts·η1 < 1",
    "controller.proposed.eta2": "leakage rate η2 of ǩ2, eq. (14) [1/s]; per joint, >= 0, ts·η2 < 1",
    "controller.proposed.xi_s": "excitation rate Ξs of ǩ1, ǩ2, eq. (14) [SI, as the law is written]; per joint, >= 0",
    "controller.proposed.xi_e": "excitation rate Ξe of ǩ0, eq. (16) [SI, as the law is written]; per joint, >= 0",
    "controller.proposed.xi_0": "damping rate Ξ0 of ǩ0, eq. (16) [SI, as the law is written]; per joint, >= 0",
    "controller.proposed.p1": "manifold exponent r1 = p1/q1, eq. (4); odd integers, q1 < p1 < 2·q1",
    "controller.proposed.q1": "manifold exponent r1 = p1/q1, eq. (4); odd integer",
    "controller.proposed.p2": "learning-law exponent r2 = p2/q2, eq. (14); odd integers, p2 < q2",
    "controller.proposed.q2": "learning-law exponent r2 = p2/q2, eq. (14); odd integer",
    "controller.proposed.boundary_layer": (
        "boundary layer φ: sgn(s) -> sat(s/φ) in (11) and (17) [rad/s]; per joint, > 0; off: sgn(s)"
    ),
    "controller.proposed.k0_var_max": "bound |ǩ0| <= k0_var_max [1/√s]; per joint, >= 0; off: unbounded",
    "controller.proposed.k1_var_max": "bound |ǩ1| <= k1_var_max [1/s]; per joint, >= 0; off: unbounded",
    "controller.proposed.k2_var_max": "bound |ǩ2| <= k2_var_max [rad/s²]; per joint, >= 0; off: unbounded",
    "controller.rltde": "RLTDE, eq. (29) (docs/model.md §5.1)",
    "controller.rltde.m_bar": "nominal inertia M̄ of the TDE [kg·m²]; per joint, > 0",
    "controller.rltde.kc0": "sliding gain Kc0 [1/s]; per joint, > 0",
    "controller.rltde.kc1": "driving gain Kc1 [1/s]; per joint, >= 0",
    "controller.rltde.kc2_init": "start value of the learned robust gain k̂c2 [rad/s²]; per joint, >= 0",
    "controller.rltde.chi": "sliding band χ of the switch sgn(max|s| - χ) [rad/s]; one number, > 0",
    "controller.rltde.phi": "learning rate φ (φ·|s|/α is in rad/s³); per joint, >= 0",
    "controller.rltde.alpha": "learning scale α [rad/s]; per joint, > 0",
    "controller.rltde.kc2_max": "bound k̂c2 <= kc2_max [rad/s²]; per joint, >= 0; off: unbounded",
    "controller.mltde": "MLTDE, eq. (30) (docs/model.md §5.2)",
    "controller.mltde.m_bar_min": "lower bound and start value M̄⁻ of the learned inertia [kg·m²]; per joint, > 0",
    "controller.mltde.k0": "error-dynamics gain K0 (ë + 2K0ė + K0²e = 0) [1/s]; per joint, > 0",
    "controller.mltde.alpha": "learning rate α of M̄ [kg·m²·s²/rad²]; per joint, >= 0",
    "controller.mltde.delta": "weight δ of s² in the learning law [1/s]; per joint, >= 0",
    "controller.mltde.m_bar_max": "bound M̄ <= m_bar_max [kg·m²]; per joint, >= m_bar_min; off: unbounded",
    "controller.pppd": "PPPD, eqs. (26)-(28) (docs/model.md §5.3)",
    "controller.pppd.rho0": "initial error bound ρ0 [rad]; per joint, > rho_inf (Table 2: 60°)",
    "controller.pppd.rho_inf": "final error bound ρ∞ [rad]; per joint, > 0 (Table 2: 0.287°)",
    "controller.pppd.gamma": "decay rate γ of the bound [1/s]; one number, >= 0",
    "controller.pppd.kappa": "undershoot κ; one number, 0 < kappa <= 1",
    "controller.pppd.kv": "velocity gain Kv [N·m·s/rad]; per joint, >= 0",
    "controller.pppd.kp": "position gain Kp [N·m/rad]; per joint, >= 0",
    "controller.pppd.k_eps": "transformed-error gain Kε [N·m·rad]; per joint, >= 0",
}
KEY_NOTES.update(
    {
        "plant.scale": "the plant varied from its nominal parameters (robustness studies, docs/tuning.md)",
        "plant.scale.mass": "factor on every mass and inertia; > 0 (1: nominal)",
        "plant.scale.length": "factor on every length; > 0 (1: nominal)",
        "plant.scale.friction": "factor on every friction coefficient; >= 0 (1: nominal)",
        "plant.payload": "a point mass the controllers are not told of, carried from t = 0",
        "plant.payload.mass": "payload mass [kg]; >= 0 (two-link: at the tip of link 2)",
        "plant.payload.radius": "joint-one only: the payload's distance from the axis [m]; >= 0",
        "sensor.delay": f"measurement delay [samples]; integer in 0..={MAX_DELAY}",
        "sensor.noise_theta": "standard deviation of white noise on the measured angle [rad]; >= 0",
        "sensor.noise_theta_dot": "standard deviation of white noise on the measured velocity [rad/s]; >= 0",
        "sensor.noise_seed": "seed of the measurement noise (the same noise on every platform); integer >= 0",
        "plant.path": "urdf/mujoco: the model file, relative to this file's folder (or absolute)",
        "plant.gravity": "urdf/mujoco: gravity in the base frame [m/s²]; 3 numbers",
        "plant.base": "urdf: the chain's base link; default: the root link",
        "plant.tip": "urdf: the chain's tip link; default: the end of the chain when it is unique",
        "plant.locked": "urdf: joints held fixed, name = position [rad or m]; joints off the chain are held at 0",
        "plant.armature": "urdf: each joint's rotor inertia [kg·m² or kg] on the mass matrix's diagonal, one "
        "per moving joint, each >= 0 (default 0: a URDF has none)",
        "plant.payload.com": "urdf: the payload's centre of mass in the tip frame [m]; 3 numbers",
        "plant.payload.inertia": "urdf: the payload's inertia about its centre of mass [kg·m²]; 3×3, symmetric",
        "plant.payload.t_on": "urdf: when the payload is switched on [s]; default: from the start",
        "actuator": "the actuator between controller and plant",
        "actuator.delay": f"torque (actuation) delay [samples]; integer in 0..={MAX_DELAY}",
    }
)


for _c in CANONICAL:
    KEY_NOTES[f"controller.{_c}.ts"] = "sample time [s]; > 0; default: loop.ts"
    KEY_NOTES[f"controller.{_c}.tau_max"] = "output limit [N·m]; per joint, > 0; default: loop.tau_max"


#: Example values of options that are off by default (written commented out).
_OPTION_EXAMPLES: dict[str, dict[str, float]] = {
    "proposed": {"boundary_layer": 0.2, "k0_var_max": 1.0, "k1_var_max": 15.0, "k2_var_max": 15.0},
    "rltde": {"kc2_max": 100.0},
    "mltde": {"m_bar_max": 0.1},
}
_POISSON_EXAMPLE: dict[str, Any] = {"joint": 0, "rate": 0.2, "amplitude": 10.0, "width": [0.05, 0.5], "seed": 0}


def _annotated(doc: dict[str, Any], n: int) -> dict[str, Any]:
    """``doc`` with the keys it leaves to defaults or to options written commented out."""
    out = dict(doc)
    loop = doc["loop"]
    ctrl: dict[str, Any] = {}
    for key, table in doc["controller"].items():
        t = dict(table)
        t.setdefault("ts", Commented(loop["ts"]))
        t.setdefault("tau_max", Commented(loop["tau_max"]))
        for opt, example in _OPTION_EXAMPLES.get(key, {}).items():
            if opt == "m_bar_max" and "m_bar_min" in t:
                # An example that is valid when switched on: ten times the floor where it is above.
                floor = np.broadcast_to(np.asarray(t["m_bar_min"], dtype=float), (n,))
                t.setdefault(opt, Commented([example if example >= x else 10.0 * float(x) for x in floor]))
            t.setdefault(opt, Commented([example] * n))
        ctrl[key] = t
    out["controller"] = ctrl
    if doc["plant"]["model"] == "urdf":
        plant = dict(doc["plant"])
        plant.setdefault("gravity", Commented([0.0, 0.0, -9.81]))
        plant.setdefault("base", Commented("base_link"))
        plant.setdefault("tip", Commented("tool0"))
        plant.setdefault("armature", Commented([0.0] * n))
        plant.setdefault("locked", {"joint_name": Commented(0.0)})
        payload_example: dict[str, Any] = {"mass": 2.5, "com": [0.0, 0.0, 0.1], "inertia": [[0.0] * 3] * 3, "t_on": 5.0}
        payload = dict(plant.get("payload", {}))
        for k, v in payload_example.items():
            payload.setdefault(k, Commented(v))
        plant["payload"] = payload
        out["plant"] = plant
    elif doc["plant"]["model"] in PLANTS:
        plant = dict(doc["plant"])
        plant.setdefault("scale", {k: Commented(1.0) for k in ("mass", "length", "friction")})
        payload = {"mass": Commented(0.0)}
        if doc["plant"]["model"] == "joint-one":
            payload["radius"] = Commented(0.0)
        plant.setdefault("payload", payload)
        out["plant"] = plant
    ref = dict(doc["reference"])
    ref.setdefault("start", {k: Commented([v] * n) for k, v in zip(START_KEYS, (1.0, 5.0, 2500.0), strict=True)})
    out["reference"] = ref
    sensor = dict(doc["sensor"])
    for k, v in (("delay", 0), ("noise_theta", 0.0), ("noise_theta_dot", 0.0), ("noise_seed", 0)):
        sensor.setdefault(k, Commented(v))
    out["sensor"] = sensor
    out.setdefault("actuator", {"delay": Commented(0)})
    dist = dict(doc["disturbance"])
    dist.setdefault("poisson", {k: Commented(v) for k, v in {**_POISSON_EXAMPLE, "duration": loop["duration"]}.items()})
    out["disturbance"] = dist
    return out


def _notes(doc: Mapping[str, Any]) -> dict[str, str]:
    notes = dict(KEY_NOTES)
    if doc["sensor"]["model"] == "ideal":
        notes["sensor.model"] = (
            '"ideal": the controller sees the plant state; for an encoder, write instead\n'
            '  model = "encoder", quantum = <rad> (or ppr = <pulses per revolution>), cutoff_hz = <Hz>'
        )
    else:
        notes["sensor.model"] = '"encoder": quantised angle, filtered difference velocity (or "ideal")'
    return notes


def _rule_notes(doc: Mapping[str, Any], rules: Mapping[str, ModelRule]) -> dict[str, str]:
    """The comments of the model-derived keys: the rule, and the numbers it gives."""
    notes = {}
    for key, rule in rules.items():
        _, ctrl, param = key.split(".")
        value = doc["controller"].get(ctrl, {}).get(param)
        shown = "[" + ", ".join(f"{x:.4g}" for x in rule.value) + "]"
        same = value is not None and np.allclose(np.asarray(value, dtype=float), rule.value, rtol=1e-12, atol=0.0)
        if same:
            how = f"from the model (docs/model.md §5.4): {rule.rule}\n  = {shown}"
        else:
            how = f"set by this file; the model's rule (docs/model.md §5.4), {rule.rule},\n  gives {shown}"
        notes[key] = f"{KEY_NOTES[key]}\n{how}"
    return notes


def annotated_toml(
    doc: dict[str, Any], joints: int, name: str, model_rules: Mapping[str, ModelRule] | None = None
) -> str:
    """The text of a scenario file for ``doc`` (:meth:`tlsmc.Scenario.to_dict`): every key under
    a comment giving its meaning, unit and rule, options that are off written commented out;
    a parameter an arm's model sets also shows the rule and the numbers it gives."""
    notes = _notes(doc)
    if model_rules:
        notes.update(_rule_notes(doc, model_rules))
        notes["loop.tau_max"] = KEY_NOTES["loop.tau_max"] + "\nthe model's effort limits unless the file sets its own"
    return dumps(_annotated(doc, joints), header=_TOML_HEADER.format(name=name), notes=notes)
