//! The virtual target in real time: integrates a plant (the paper's joint 1, docs/model.md §3, or
//! any scenario's: [`run_scenario_target`]) at its period with RK4 substeps, sends its encoder
//! position every period, applies each command from the first substep after it arrived, and
//! guards itself with a watchdog that ramps torque to zero.

use std::sync::atomic::AtomicBool;

use nalgebra::SVector;
use tlsmc_core::any_scenario::AnyScenario;
use tlsmc_core::disturbance::{Disturbance, PulseTrain};
use tlsmc_core::plant::{rk4_step, JointOne, Plant, State};
use tlsmc_core::scenario::{JOINT1_TAU_MAX, SUBSTEPS, TS};
use tlsmc_core::sensor::SensorModel;
use tlsmc_core::sensor::PAPER_ENCODER_PPR;
use tlsmc_core::{on_any_scenario, Scenario};
use tlsmc_wire::{encode, next_seq, Frame, Kind, Payload, RunGate, StatePayload, Status, FRAME_LEN};

use crate::clock::{now_ns, wait_until};
use crate::counters::{classify, DropCounters, Dropped, IoErrors};
use crate::options::{TargetOptions, CMD_SPIN_US, RAMP_MS, TARGET_DURATION, TARGET_SPIN_US, WATCHDOG_PERIODS};
use crate::rtsys::stopped;
use crate::stats::Histogram;
use crate::transport::{receive, Received, Transport};

/// How the target runs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TargetConfig {
    /// Period (ns).
    pub period_ns: u64,
    /// RK4 substeps per period.
    pub substeps: u32,
    /// Torque limit (N·m).
    pub tau_max: f64,
    /// Encoder quantum (rad).
    pub quantum: f64,
    /// Watchdog timeout when a command asks for none (`watchdog_us = 0`), in periods.
    pub watchdog_periods: u32,
    /// Longest watchdog timeout a command may ask for (µs).
    pub watchdog_max_us: u32,
    /// Time for the watchdog ramp from the tripped torque to zero (ns).
    pub ramp_ns: u64,
    /// Stop after this long (s); `None`: until SIGINT/SIGTERM.
    pub duration: Option<f64>,
    /// Spin this long before each tick instead of sleeping (ns).
    pub spin_ns: u64,
    /// Also spin ± this long around the time in the period commands have been arriving (ns; 0: off),
    /// so a command is taken by a running thread instead of waking a sleeping one.
    pub cmd_spin_ns: u64,
}

impl Default for TargetConfig {
    /// The paper's joint-1 target with its options at their spec's defaults (crate::options: the
    /// one definition of those).
    fn default() -> Self {
        Self::from_options(&TargetOptions::default()).expect("the spec's defaults keep to its limits (a test checks it)")
    }
}

impl TargetConfig {
    /// The paper's joint-1 target (1 kHz, RK4 substeps, its torque limit and 5760 ppr encoder,
    /// a command's watchdog timeout at most 1 s) with the options' values.
    pub fn joint1(duration: Option<f64>, watchdog_periods: u32, ramp_ns: u64, spin_ns: u64, cmd_spin_ns: u64) -> Self {
        Self {
            period_ns: (TS * 1e9).round() as u64,
            substeps: SUBSTEPS,
            tau_max: JOINT1_TAU_MAX,
            quantum: 2.0 * core::f64::consts::PI / PAPER_ENCODER_PPR,
            watchdog_periods,
            watchdog_max_us: 1_000_000,
            ramp_ns,
            duration,
            spin_ns,
            cmd_spin_ns,
        }
    }
}

/// The most substeps a period may have: the core's one maximum.
pub const MAX_SUBSTEPS: usize = tlsmc_core::sim::MAX_SUBSTEPS as usize;

/// No valid command for this long (ns): no controller is sending, the target is idle. It stops
/// spinning (sleeps to each tick), and a watchdog trip that no command followed within it is
/// counted as the controller leaving (`watchdog_trips_controller_left`), not as a dropout.
pub const IDLE_NS: u64 = 1_000_000_000;
impl TargetConfig {
    /// The paper's joint-1 target with the options `o`, each checked against its spec (the error
    /// names it) and converted to the target's units.
    pub fn from_options(o: &TargetOptions) -> crate::Result<Self> {
        let us = |opt: &'static crate::options::Opt, v: i64| opt.int(v).map(|v| v as u64 * 1000);
        let cfg = Self::joint1(
            o.duration.map(|d| TARGET_DURATION.num(d)).transpose()?,
            WATCHDOG_PERIODS.int(o.watchdog_periods)? as u32,
            (RAMP_MS.num(o.ramp_ms)? * 1e6).round() as u64,
            us(&TARGET_SPIN_US, o.spin_us)?,
            us(&CMD_SPIN_US, o.cmd_spin_us)?,
        );
        cfg.check()?;
        Ok(cfg)
    }

    /// Checks every value a user can set against its spec (crate::options); the error names the
    /// option.
    pub fn check(&self) -> crate::Result<()> {
        let us = |ns: u64| ns as f64 / 1e3;
        for (opt, v) in [
            (&TARGET_DURATION, self.duration),
            (&WATCHDOG_PERIODS, Some(f64::from(self.watchdog_periods))),
            (&RAMP_MS, Some(self.ramp_ns as f64 / 1e6)),
            (&TARGET_SPIN_US, Some(us(self.spin_ns))),
            (&CMD_SPIN_US, Some(us(self.cmd_spin_ns))),
        ] {
            if let Some(v) = v.filter(|v| !opt.admits(*v)) {
                return Err(opt.refuse(tlsmc_core::error::Num(v)));
            }
        }
        Ok(())
    }
}

/// Why the target stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TargetExit {
    /// Its `duration` passed.
    Duration,
    /// Stopped from outside (SIGINT, SIGTERM, `Target.stop()`, Ctrl-C).
    Signal,
    /// The plant's state left the finite numbers (cannot happen with bounded torque; checked anyway).
    PlantNonFinite,
}

impl TargetExit {
    pub fn name(self) -> &'static str {
        match self {
            Self::Duration => "duration",
            Self::Signal => "signal",
            Self::PlantNonFinite => "plant_non_finite",
        }
    }
}

/// What the target counted; printed as JSON on exit.
#[derive(Clone, Debug)]
pub struct TargetReport {
    pub link: String,
    /// The scenario whose plant it integrates (`None`: the paper's joint-1 target).
    pub scenario: Option<String>,
    pub joints: usize,
    pub ticks: u64,
    pub states_sent: u64,
    pub states_not_sent: u64,
    pub commands_applied: u64,
    /// Gaps in the accepted commands' sequence numbers (commands lost or rejected on the way).
    pub commands_lost: u64,
    /// Sequence number of the last accepted command.
    pub last_command_seq: Option<u32>,
    /// The run whose commands the target follows (docs/protocol.md), if any.
    pub run_id: Option<u32>,
    /// This target's identity of its process start, in every state (docs/protocol.md).
    pub boot: u64,
    /// Runs the target has followed, one after the other.
    pub runs: u64,
    pub drops: DropCounters,
    /// Trips after which commands resumed within [`IDLE_NS`]: dropouts of a running controller.
    pub watchdog_trips: u64,
    /// Trips no command followed within [`IDLE_NS`]: the controller stopped sending (the end of a
    /// run), not a fault.
    pub watchdog_trips_controller_left: u64,
    /// Longest time from the last valid command to torque at zero, over all trips (µs).
    pub zero_torque_after_us_max: Option<f64>,
    pub late_ticks: u64,
    pub tick_late_us: Histogram,
    /// A tick's work (µs): from waking at the tick through integrating the period to sending its
    /// state; what must fit in the period.
    pub tick_work_us: Histogram,
    /// Transport round trip seen from the target: command arrival − state send − loop's ack delay (µs).
    pub rtt_us: Histogram,
    /// State send to arrival of the command computed from it (µs): what the actuator waits.
    pub response_us: Histogram,
    pub io: IoErrors,
    pub exit_reason: TargetExit,
    /// The plant's state and applied torque at exit, per joint.
    pub final_theta: Vec<f64>,
    pub final_theta_dot: Vec<f64>,
    pub final_tau: Vec<f64>,
    /// Torque of the last valid command received (N·m), per joint, if any.
    pub last_command_tau: Option<Vec<f64>>,
    pub watchdog_tripped_at_exit: bool,
    pub rt: serde_json::Value,
    /// The spin settings used (`spin_us`, `cmd_spin_us`, idle behaviour).
    pub spin: serde_json::Value,
}

/// A per-joint value of the report: a number for a 1-joint target (as the joint-1 target has
/// always written it), a list for more joints.
fn per_joint(v: &[f64]) -> serde_json::Value {
    match v {
        [x] => serde_json::json!(x),
        v => serde_json::json!(v),
    }
}

impl TargetReport {
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::json!({
            "role": "target",
            "link": self.link,
            "scenario": self.scenario,
            "joints": self.joints,
            "ticks": self.ticks,
            "states_sent": self.states_sent,
            "states_not_sent": self.states_not_sent,
            "commands_applied": self.commands_applied,
            "commands_lost": self.commands_lost,
            "last_command_seq": self.last_command_seq,
            "run_id": self.run_id,
            "boot": self.boot,
            "runs": self.runs,
            "dropped": self.drops.to_json(),
            "watchdog_trips": self.watchdog_trips,
            "watchdog_trips_controller_left": self.watchdog_trips_controller_left,
            "zero_torque_after_us_max": self.zero_torque_after_us_max,
            "late_ticks": self.late_ticks,
            "tick_late_us": self.tick_late_us.summary(),
            "tick_work_us": self.tick_work_us.summary(),
            "round_trip_us": self.rtt_us.summary(),
            "response_us": self.response_us.summary(),
            "exit_reason": self.exit_reason.name(),
            "io_errors": self.io.count,
            "first_io_error": self.io.first_kind_name(),
            "final": {
                "theta": per_joint(&self.final_theta),
                "theta_dot": per_joint(&self.final_theta_dot),
                "tau": per_joint(&self.final_tau),
                "last_command_tau": self.last_command_tau.as_deref().map(per_joint),
                "watchdog_tripped": self.watchdog_tripped_at_exit,
            },
            "realtime": self.rt,
            "spin": self.spin,
        })
    }
}

/// A command as it arrived.
#[derive(Clone, Copy, Debug)]
struct Arrived<const N: usize> {
    tau: SVector<f64, N>,
    at_ns: u64,
    timeout_ns: u64,
    /// Its run and `seq`, which the states name while its torque is applied.
    run: u32,
    seq: u32,
}

/// What a target integrates and how it reads it: a plant of `N` joints with the parts of a
/// scenario a target uses.
struct TargetPlant<'a, const N: usize, P> {
    plant: &'a P,
    disturbance: &'a PulseTrain<N>,
    initial: State<N>,
    tau_max: SVector<f64, N>,
    /// Encoder resolution (rad); `None`: positions as they are (an ideal sensor).
    quantum: Option<f64>,
    /// The controller's sample time `ts` (s): run time `k·ts + j·h`, as a simulation counts it.
    ts: f64,
    /// A scenario's target: held still (brakes on) until a run's first command, every run from
    /// the scenario's initial state at its `t = 0`, and held again once a watchdog ramp has
    /// brought torque to zero. The joint-1 target keeps its behaviour: it coasts.
    runs: bool,
    /// The scenario's name, for the report.
    name: Option<String>,
}
/// A fresh boot id: random (std's per-process random hash keys), never 0, which a command uses
/// for "no target seen yet".
pub fn fresh_boot_id() -> u64 {
    use std::hash::BuildHasher;
    match std::collections::hash_map::RandomState::new().hash_one(0x626f_6f74_u32) {
        0 => 1,
        b => b,
    }
}

/// Runs the paper's joint-1 target until `stop` is set or the duration has passed.
pub fn run_target(cfg: &TargetConfig, link: &mut dyn Transport, stop: &AtomicBool, rt: serde_json::Value) -> TargetReport {
    let none = PulseTrain::none();
    let tp = TargetPlant {
        plant: &JointOne::default(),
        disturbance: &none,
        initial: State::new(SVector::zeros(), SVector::zeros()),
        tau_max: SVector::<f64, 1>::new(cfg.tau_max),
        quantum: Some(cfg.quantum),
        ts: cfg.period_ns as f64 * 1e-9,
        runs: false,
        name: None,
    };
    run_plant(cfg, &tp, link, stop, rt)
}

/// The shortest sample time a scenario's target runs at (s): 10 kHz.
pub const MIN_TARGET_TS: f64 = 1e-4;

/// Checks that a target can integrate `r`'s plant in real time; errors are one line naming
/// the scenario (`flag` and its value) and the key.
pub fn check_scenario(r: &crate::scenario::Resolved, flag: &str) -> crate::Result<()> {
    let at = |key: &str| format!("{flag} {}: {key}", r.source);
    if r.plant_model == "mujoco" {
        return Err(crate::Error::config(
            at("plant.model"),
            "\"mujoco\"",
            "the virtual target integrates the core's plants (joint-one, two-link, an arm from a URDF); \
             MuJoCo steps this one: give the same model as plant.model = \"urdf\"",
        ));
    }
    let ts = on_any_scenario!(&r.scenario, s => s.config.ts);
    if ts < MIN_TARGET_TS {
        return Err(crate::Error::config(
            at("loop.ts"),
            tlsmc_core::error::Num(ts),
            format!("must be at least {MIN_TARGET_TS} s for the real-time target"),
        ));
    }
    Ok(())
}

/// Runs a scenario's target (its plant, disturbance, initial state, `ts`, substeps, `tau_max`
/// and encoder; see [`TargetPlant::runs`]) until `stop` is set or the duration has passed.
/// `cfg` gives the watchdog, spin and duration; its period, substeps, torque limit and encoder
/// are the scenario's. Check the scenario first ([`check_scenario`]).
pub fn run_scenario_target(
    cfg: &TargetConfig,
    scenario: &AnyScenario,
    link: &mut dyn Transport,
    stop: &AtomicBool,
    rt: serde_json::Value,
) -> TargetReport {
    on_any_scenario!(scenario, s => run_of(cfg, s, link, stop, rt))
}

fn run_of<const N: usize, P: Plant<N>>(
    cfg: &TargetConfig,
    s: &Scenario<N, P>,
    link: &mut dyn Transport,
    stop: &AtomicBool,
    rt: serde_json::Value,
) -> TargetReport {
    let c = &s.config;
    let cfg = TargetConfig {
        period_ns: (c.ts * 1e9).round() as u64,
        substeps: c.substeps,
        ..*cfg
    };
    let tp = TargetPlant {
        plant: &s.plant,
        disturbance: &s.disturbance,
        initial: c.initial,
        tau_max: c.tau_max,
        quantum: match c.sensor {
            SensorModel::Ideal => None,
            SensorModel::Encoder { quantum, .. } => Some(quantum),
        },
        ts: c.ts,
        runs: true,
        name: Some(s.name.clone()),
    };
    run_plant(&cfg, &tp, link, stop, rt)
}

/// The target's loop, for any plant: each tick, the commands received until it
/// ([`TargetRun::receive_until`]), the period that just ended integrated substep by substep
/// ([`TargetRun::integrate_period`]), the state sent ([`TargetRun::send_state`]); the report at the end.
fn run_plant<const N: usize, P: Plant<N>>(
    cfg: &TargetConfig,
    tp: &TargetPlant<'_, N, P>,
    link: &mut dyn Transport,
    stop: &AtomicBool,
    rt: serde_json::Value,
) -> TargetReport {
    let mut run = TargetRun::new(cfg, tp, TargetReport::new(cfg, link.describe(), tp.name.clone(), N, rt));
    let ticks_limit = cfg.duration.map(|d| (d / (cfg.period_ns as f64 * 1e-9)).round() as u64);
    loop {
        let tick = run.t0 + run.rep.ticks * cfg.period_ns;
        run.receive_until(link, tick);
        let woke = wait_until(tick, 0);
        let late_us = (woke - tick) as f64 / 1000.0;
        run.rep.tick_late_us.record(late_us);
        if woke - tick > cfg.period_ns / 2 {
            run.rep.late_ticks += 1;
        }
        let limited = run.integrate_period();
        if !run.x.is_finite() {
            // Cannot happen with |τ| ≤ τ_max and this plant; if it does, stop rather than send garbage.
            run.rep.exit_reason = TargetExit::PlantNonFinite;
            break;
        }
        run.tick_start = tick;
        run.rep.ticks += 1;
        run.send_state(link, limited);
        run.rep.tick_work_us.record(now_ns().saturating_sub(woke) as f64 / 1000.0);
        if stopped(stop) {
            run.rep.exit_reason = TargetExit::Signal;
            break;
        }
        if ticks_limit.is_some_and(|n| run.rep.ticks >= n) {
            run.rep.exit_reason = TargetExit::Duration;
            break;
        }
    }
    run.finish(link)
}

impl TargetReport {
    /// The counters of a target that has not run yet (`joints` on the wire, `link` described).
    fn new(cfg: &TargetConfig, link: String, scenario: Option<String>, joints: usize, rt: serde_json::Value) -> Self {
        Self {
            link,
            scenario,
            joints,
            ticks: 0,
            states_sent: 0,
            states_not_sent: 0,
            commands_applied: 0,
            commands_lost: 0,
            last_command_seq: None,
            run_id: None,
            boot: fresh_boot_id(),
            runs: 0,
            drops: DropCounters::default(),
            watchdog_trips: 0,
            watchdog_trips_controller_left: 0,
            zero_torque_after_us_max: None,
            late_ticks: 0,
            tick_late_us: Histogram::new(20_000),
            tick_work_us: Histogram::new(20_000),
            rtt_us: Histogram::new(20_000),
            response_us: Histogram::new(20_000),
            io: IoErrors::default(),
            exit_reason: TargetExit::Signal,
            final_theta: Vec::new(),
            final_theta_dot: Vec::new(),
            final_tau: Vec::new(),
            last_command_tau: None,
            watchdog_tripped_at_exit: false,
            rt,
            spin: serde_json::json!({
                "spin_us": cfg.spin_ns / 1000,
                "cmd_spin_us": cfg.cmd_spin_ns / 1000,
                "idle": format!("no command for {} s: no spinning, sleeps to each tick", IDLE_NS / 1_000_000_000),
            }),
        }
    }
}

/// One target run's state between ticks: the plant, the commands waiting for their substep, the
/// watchdog, the run followed, and the counters. Everything is allocated in [`TargetRun::new`], before
/// the first period.
// The flags are the target's independent conditions (held, tripped, released, ...), read each substep.
#[allow(clippy::struct_excessive_bools)]
struct TargetRun<'a, 'p, const N: usize, P> {
    cfg: &'a TargetConfig,
    tp: &'a TargetPlant<'p, N, P>,
    rep: TargetReport,
    substeps: usize,
    /// Substep length on the clock (ns) and in plant time (s).
    h_ns: u64,
    h: f64,
    default_timeout_ns: u64,
    x: State<N>,
    /// A scenario's target: brakes on until a run's first torque; the period its run started in.
    held: bool,
    run_tick0: u64,
    last_tau: Option<SVector<f64, N>>,
    /// Commands by the substep index they take effect at; index `substeps` is the next period's 0.
    pending: Vec<Option<Arrived<N>>>,
    current: Option<Arrived<N>>,
    applied: SVector<f64, N>,
    tripped: bool,
    ramp_step: SVector<f64, N>,
    zero_noted: bool,
    last_cmd_seq: u32,
    /// Which run's commands are followed, and their sequence (one run at a time; a new one only
    /// once no run is in control).
    gate: RunGate,
    /// The current run sent its last command (`end`): a new run may start without the watchdog.
    released: bool,
    last_cmd_at: u64,
    any_cmd: bool,
    dropped_since_state: bool,
    /// Send times of recent states, by seq, for round trips.
    sent_at: [u64; 256],
    seq: u32,
    buf: [u8; FRAME_LEN],
    t0: u64,
    tick_start: u64,
    cmd_offset_ns: Option<u64>,
    /// When the last trip happened, until a command or the idle time settles what it was.
    trip_at: Option<u64>,
}

impl<'a, 'p, const N: usize, P: Plant<N>> TargetRun<'a, 'p, N, P> {
    fn new(cfg: &'a TargetConfig, tp: &'a TargetPlant<'p, N, P>, rep: TargetReport) -> Self {
        let substeps = (cfg.substeps as usize).clamp(1, MAX_SUBSTEPS);
        // A scenario's substep is its simulation's (`ts / substeps`); the joint-1 target's as it was.
        let h = if tp.runs {
            tp.ts / substeps as f64
        } else {
            cfg.period_ns as f64 * 1e-9 / substeps as f64
        };
        let t0 = now_ns() + cfg.period_ns;
        Self {
            cfg,
            tp,
            rep,
            substeps,
            h_ns: cfg.period_ns / substeps as u64,
            h,
            default_timeout_ns: u64::from(cfg.watchdog_periods) * cfg.period_ns,
            x: tp.initial,
            held: tp.runs,
            run_tick0: 0,
            last_tau: None,
            pending: vec![None; substeps + 1],
            current: None,
            applied: SVector::zeros(),
            tripped: false,
            ramp_step: SVector::zeros(),
            zero_noted: true,
            last_cmd_seq: 0,
            gate: RunGate::default(),
            released: false,
            last_cmd_at: 0,
            any_cmd: false,
            dropped_since_state: false,
            sent_at: [0; 256],
            seq: 0,
            buf: [0; FRAME_LEN],
            t0,
            tick_start: t0 - cfg.period_ns,
            cmd_offset_ns: None,
            trip_at: None,
        }
    }

    /// Receives until `tick`, noting arrival times: blocks until just before it, then spins with
    /// non-blocking receives so a command arriving at the last moment is stamped exactly. Spins
    /// only while a controller is sending: idle, a spinning target only burns a core.
    fn receive_until(&mut self, link: &mut dyn Transport, tick: u64) {
        let cfg = self.cfg;
        let active = self.any_cmd && tick.saturating_sub(self.last_cmd_at) < IDLE_NS;
        let spin_from = if active { tick.saturating_sub(cfg.spin_ns) } else { tick };
        let window = match (cfg.cmd_spin_ns, self.cmd_offset_ns) {
            (0, _) | (_, None) => None,
            _ if !active => None,
            (w, Some(off)) => Some((self.tick_start + off.saturating_sub(w), self.tick_start + off + w)),
        };
        loop {
            let now = now_ns();
            if now >= tick {
                break;
            }
            let wait = match window {
                _ if now >= spin_from => None,
                Some((a, b)) if now >= a && now < b => None,
                Some((a, _)) if now < a => Some(a.min(spin_from)),
                _ => Some(spin_from),
            };
            match receive(link, wait, spin_from.max(now)) {
                Received::Event(ev) => self.admit(ev),
                Received::Nothing => {
                    if wait.is_none() {
                        std::hint::spin_loop();
                    }
                }
                Received::Failed(kind) => {
                    self.rep.io.note(kind);
                    break;
                }
            }
        }
    }

    /// One received event. Only a newer command of the run in control counts (stale, wild
    /// jumps, ended runs and a second controller refused); a new run once none is in control. A
    /// command must answer this target's states: one of a controller that saw this target's
    /// predecessor (a restart) is refused before it can start a run.
    fn admit(&mut self, ev: crate::transport::Event) {
        let free = !self.any_cmd || self.tripped || self.released;
        let accepted = classify(ev, Kind::Command, N as u8)
            .and_then(|(f, at)| {
                if f.boot == self.rep.boot {
                    Ok((f, at))
                } else {
                    Err(Dropped::WrongBoot)
                }
            })
            .and_then(|(f, at)| self.gate.admit(f.run, f.seq, free).map(|a| (f, at, a)).map_err(Into::into));
        let (frame, at_ns, admitted) = match accepted {
            Ok(a) => a,
            Err(why) => {
                self.rep.drops.note(why);
                self.dropped_since_state = true;
                return;
            }
        };
        let Payload::Command(c) = frame.payload else {
            return;
        };
        let timeout_ns = if c.watchdog_us == 0 {
            self.default_timeout_ns
        } else {
            u64::from(c.watchdog_us.min(self.cfg.watchdog_max_us)) * 1000
        };
        let idx = self.substep_of(at_ns);
        self.pending[idx] = Some(Arrived {
            tau: SVector::from_fn(|i, _| c.tau[i]),
            at_ns,
            timeout_ns,
            run: frame.run,
            seq: frame.seq,
        });
        let rep = &mut self.rep;
        rep.commands_lost += u64::from(admitted.lost);
        self.released = c.end;
        if admitted.new_run {
            // A new run starts as any command after a trip does: applied from its arrival.
            rep.runs = self.gate.runs();
            rep.run_id = self.gate.run();
            if self.tp.runs {
                // A scenario's run: from its initial state, its t = 0 at this period's start.
                self.x = self.tp.initial;
                self.held = true;
                self.run_tick0 = rep.ticks;
            }
        }
        if let Some(at) = self.trip_at.take() {
            if at_ns.saturating_sub(at) < IDLE_NS {
                rep.watchdog_trips += 1;
            } else {
                rep.watchdog_trips_controller_left += 1;
            }
        }
        rep.last_command_seq = Some(frame.seq);
        self.any_cmd = true;
        self.last_cmd_seq = frame.seq;
        self.last_cmd_at = at_ns;
        if at_ns > self.tick_start && at_ns - self.tick_start < self.cfg.period_ns {
            // Where in the period commands arrive: a slow average, for the spin window.
            let off = at_ns - self.tick_start;
            self.cmd_offset_ns = Some(self.cmd_offset_ns.map_or(off, |o| (7 * o + off) / 8));
        }
        rep.commands_applied += 1;
        self.last_tau = Some(SVector::from_fn(|i, _| c.tau[i]));
        if frame.ack != 0 {
            let sent = self.sent_at[(frame.ack % 256) as usize];
            if sent != 0 && sent <= at_ns {
                let resp = (at_ns - sent) as f64 / 1000.0;
                rep.response_us.record(resp);
                rep.rtt_us.record(resp - f64::from(frame.ack_delay_us));
            }
        }
    }

    /// The substep a command arriving at `at_ns` takes effect from: the first that starts after
    /// it (`substeps`: the next period's first).
    fn substep_of(&self, at_ns: u64) -> usize {
        if at_ns <= self.tick_start {
            0
        } else {
            (at_ns - self.tick_start).div_ceil(self.h_ns).min(self.substeps as u64) as usize
        }
    }

    /// Integrates the period that just ended, substep by substep; whether a torque was limited.
    fn integrate_period(&mut self) -> bool {
        let mut limited = false;
        for j in 0..self.substeps {
            if let Some(a) = self.pending[j].take() {
                self.current = Some(a);
                self.tripped = false;
                self.held = false;
            }
            limited |= self.torque_at(j);
            self.step_plant(j);
        }
        // Commands that arrived in the last substep act from the next period's start.
        self.pending[0] = self.pending[self.substeps].take();
        limited
    }

    /// The torque over substep `j`: the current command's (clamped to the limit; whether it was
    /// is returned), or, once it is older than its timeout, the watchdog's ramp to zero.
    fn torque_at(&mut self, j: usize) -> bool {
        let Some(a) = self.current else {
            return false;
        };
        let sub_start = self.tick_start + j as u64 * self.h_ns;
        if !self.tripped && sub_start > a.at_ns && sub_start - a.at_ns > a.timeout_ns {
            self.tripped = true;
            self.trip_at = Some(sub_start);
            let (h_ns, ramp_ns) = (self.h_ns as f64, self.cfg.ramp_ns.max(1) as f64);
            self.ramp_step = self.applied.map(|u| u.abs() * h_ns / ramp_ns);
            self.zero_noted = false;
        }
        if self.tripped {
            self.applied = self
                .applied
                .zip_map(&self.ramp_step, |u, r| if u.abs() <= r { 0.0 } else { u - r * u.signum() });
            if self.applied.iter().all(|&u| u == 0.0) && !self.zero_noted {
                self.zero_noted = true;
                let after = (sub_start + self.h_ns).saturating_sub(a.at_ns) as f64 / 1000.0;
                let m = &mut self.rep.zero_torque_after_us_max;
                *m = Some(m.map_or(after, |m: f64| m.max(after)));
                // A scenario's plant is braked once its torque is off, as a robot's is.
                self.held |= self.tp.runs;
            }
            false
        } else {
            let clamped = a.tau.zip_map(&self.tp.tau_max, |t, m| t.clamp(-m, m));
            self.applied = clamped;
            clamped != a.tau
        }
    }

    /// One RK4 substep `j` of the plant under the applied torque (held still while braked).
    fn step_plant(&mut self, j: usize) {
        if self.held {
            self.x.theta_dot = SVector::zeros();
            return;
        }
        let (tp, h) = (self.tp, self.h);
        let t = if tp.runs {
            (self.rep.ticks - self.run_tick0) as f64 * tp.ts + j as f64 * h
        } else {
            (self.rep.ticks as f64) * self.cfg.period_ns as f64 * 1e-9 + j as f64 * h
        };
        self.x = rk4_step(tp.plant, &self.x, &self.applied, &mut |t| tp.disturbance.at(t), t, h);
    }

    /// Sends the state at this tick: the encoder's position, the torque applied and whose it is.
    fn send_state(&mut self, link: &mut dyn Transport, limited: bool) {
        self.seq = next_seq(self.seq);
        let mut status = Status::empty();
        status.set(Status::WATCHDOG, self.tripped);
        status.set(Status::TORQUE_LIMITED, limited);
        status.set(Status::NO_COMMAND, !self.any_cmd);
        status.set(Status::DROPPED, self.dropped_since_state);
        status.set(Status::ENDED, self.released);
        let mut p = StatePayload {
            status,
            ..StatePayload::default()
        };
        for i in 0..N {
            // Quantised like a real encoder; the loop's sensor model filters.
            p.theta[i] = self.tp.quantum.map_or(self.x.theta[i], |q| (self.x.theta[i] / q).round() * q);
            p.theta_dot[i] = self.x.theta_dot[i];
            p.tau[i] = self.applied[i];
        }
        // Whose torque `tau` is: a command of the run followed, unless the watchdog ramps.
        p.applied = match self.current {
            Some(a) if !self.tripped && self.gate.run() == Some(a.run) => a.seq,
            _ => 0,
        };
        let now = now_ns();
        let frame = Frame {
            seq: self.seq,
            ack: self.last_cmd_seq,
            ack_delay_us: if self.any_cmd {
                ((now.saturating_sub(self.last_cmd_at)) / 1000).min(u64::from(u32::MAX)) as u32
            } else {
                0
            },
            timestamp_us: now / 1000,
            // The run followed; WATCHDOG, ENDED and `applied` say whether its command acts now.
            run: self.gate.run().unwrap_or(0),
            boot: self.rep.boot,
            joints: N as u8,
            payload: Payload::State(p),
        };
        if encode(&frame, &mut self.buf).is_ok() {
            self.sent_at[(self.seq % 256) as usize] = now;
            match link.send(&self.buf) {
                Ok(true) => self.rep.states_sent += 1,
                Ok(false) => self.rep.states_not_sent += 1,
                Err(e) => {
                    self.rep.states_not_sent += 1;
                    self.rep.io.note(e.kind());
                }
            }
        }
        self.dropped_since_state = false;
    }

    /// The report: the counters and the plant's state at exit.
    fn finish(self, link: &mut dyn Transport) -> TargetReport {
        let mut rep = self.rep;
        rep.final_theta = self.x.theta.iter().copied().collect();
        rep.final_theta_dot = self.x.theta_dot.iter().copied().collect();
        rep.final_tau = self.applied.iter().copied().collect();
        rep.last_command_tau = self.last_tau.map(|t| t.iter().copied().collect());
        rep.watchdog_tripped_at_exit = self.tripped;
        if self.trip_at.is_some() {
            // No command came after the last trip: the controller had stopped sending.
            rep.watchdog_trips_controller_left += 1;
        }
        rep.drops.serial_skipped_bytes = link.skipped_bytes();
        rep
    }
}
