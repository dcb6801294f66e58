//! The controller loop's state machine, the one place that decides what a received frame means
//! and what to send: sequence numbers, stale and lost states, the bridge across a gap, the
//! controller step, watchdog and fault accounting, the log row and the report counters. Both
//! loops drive it: `tlsmc-rt` (crate::control::run_loop) and the Python bridge (through the
//! bindings). It does no I/O and reads no clock: the driver passes every time in (ns on
//! `CLOCK_MONOTONIC`), sends what it is given and says how the send went.

use std::io;

use nalgebra::SVector;
use tlsmc_core::plant::State;
use tlsmc_core::reference::{Planned, Trajectory};
use tlsmc_core::scenario::{experiment, ControllerKind, ControllerSet, Scenario, JOINT1_CUTOFF_HZ, TS};
use tlsmc_core::sensor::{Sensor, SensorModel, PAPER_ENCODER_PPR};
use tlsmc_core::{AnyController, Arm, Controller, JointOne, TwoLink};
use tlsmc_wire::{FRAME_LEN, MAX_JOINTS};

use crate::error::{Error, Name, Result};
use crate::log::{LogLayout, Row, ROW_MAX};
use crate::options::{LoopOptions, CONTROLLER, DURATION, PHASE_US, SPIN_US, STALE_PERIODS, STARTUP_TIMEOUT, WATCHDOG_US, WINDOW};
use crate::report::{ExitReason, LoopReport};
pub use crate::sample::Sample;
use crate::transport::Event;
use crate::wire_rules::WireRules;
use tlsmc_core::error::Num;

/// States in a row arriving more than half a period early that move the deadline grid (50 ms
/// at 1 kHz: longer than any stall this machine showed, far shorter than a run).
pub const RELOCK_STATES: u32 = 50;
/// How the loop runs: the options of the loop, whatever the scenario.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LoopConfig {
    pub kind: ControllerKind,
    /// Run length in target samples' time (s): the loop stops after `duration / Ts` steps.
    pub duration: f64,
    pub period_ns: u64,
    /// The loop's deadline sits this long after a state frame's expected arrival (ns).
    pub phase_ns: u64,
    /// Spin this long before each deadline instead of sleeping (ns).
    pub spin_ns: u64,
    /// No new state for this many periods: the target is stale; zero torque and stop.
    pub stale_periods: u32,
    /// Watchdog timeout sent with every command (µs; 0: the target's own default).
    pub watchdog_us: u32,
    /// How long to wait for the target's first state (ns).
    pub startup_timeout_ns: u64,
    /// Window of the MA/RMS statistics (s), as docs/model.md §6.
    pub window: (f64, f64),
    /// The experiment's joint-1 controller parameters, which a run without a scenario uses
    /// ([`LoopState::new`]; [`LoopConfig::set_param`] changes one by name). A run from a scenario
    /// takes its [`LoopPlan`]'s instead.
    pub controllers: ControllerSet<1>,
}

/// The parameters of controller `kind` in `set`, by name (`null`: a bound that is off; a list per
/// joint with more than one), as the report's `controller_params` and the MCAP log's metadata carry them.
pub fn params_json<const N: usize>(set: &ControllerSet<N>, kind: ControllerKind) -> serde_json::Value {
    let params = kind
        .param_names()
        .iter()
        .map(|&name| {
            let p = set.param(kind, name);
            let v = if N == 1 {
                serde_json::json!(p.and_then(|p| p.joint(0)))
            } else {
                match p {
                    Some(tlsmc_core::controller::ParamRef::Real(_) | tlsmc_core::controller::ParamRef::Count(_)) => {
                        serde_json::json!(p.and_then(|p| p.joint(0)))
                    }
                    Some(p) if p.joint(0).is_some() => serde_json::json!((0..N).map(|i| p.joint(i)).collect::<Vec<_>>()),
                    _ => serde_json::Value::Null,
                }
            };
            (name.to_owned(), v)
        })
        .collect();
    serde_json::Value::Object(params)
}

/// Sets one parameter of controller `kind` in `set` from `NAME=VALUE` (`option` names the flag or
/// keyword), refusing an unknown name, a value that is not one and a value the controller's rules
/// refuse (checked at once, with the other parameters as they are now).
fn set_param_in<const N: usize>(set: &mut ControllerSet<N>, kind: ControllerKind, ts: f64, option: &Name, item: &str) -> Result<()> {
    let Some((name, text)) = item.split_once('=') else {
        return Err(Error::config(option.clone(), item, "must be NAME=VALUE"));
    };
    let name = name.trim();
    let Some(target) = set.param_mut(kind, name) else {
        return Err(Error::config(
            option.clone(),
            item,
            format!(
                "`{name}` is not a parameter of {} (its parameters: {})",
                kind.name(),
                kind.param_names().join(", ")
            ),
        ));
    };
    target
        .set_text(text)
        .map_err(|rule| Error::config(option.clone(), item, format!("`{name}` {rule}")))?;
    match misfit(set, kind, ts) {
        Some(rule) => Err(Error::config(option.clone(), item, rule)),
        None => Ok(()),
    }
}

/// Why controller `kind` with the parameters in `set` cannot run a loop of period `ts`, if it
/// cannot: its own rules refuse them, or its sample time is not the loop's period.
fn misfit<const N: usize>(set: &ControllerSet<N>, kind: ControllerKind, ts: f64) -> Option<String> {
    match set.build(kind) {
        Err(e) => Some(format!("{} refuses it: {e}", kind.name())),
        Ok(c) if (c.sample_time() - ts).abs() > 1e-12 => Some(format!("the controller's ts must be the loop's period, {ts} s")),
        Ok(_) => None,
    }
}

impl LoopConfig {
    /// The parameters of the experiment's controller that runs ([`params_json`]).
    pub fn params_json(&self) -> serde_json::Value {
        params_json(&self.controllers, self.kind)
    }

    fn ts(&self) -> f64 {
        self.period_ns as f64 * 1e-9
    }
}

impl Default for LoopConfig {
    /// Every option at its spec's default (crate::options: the one definition of those).
    fn default() -> Self {
        Self::from_options(&LoopOptions::default()).expect("the spec's defaults keep to its limits (a test checks it)")
    }
}

impl LoopConfig {
    /// The configuration of `o`, each option checked against its spec (the error names it) and
    /// converted to the loop's units; the experiment's joint-1 controllers.
    pub fn from_options(o: &LoopOptions<'_>) -> Result<Self> {
        let kind = ControllerKind::parse(o.controller).ok_or_else(|| Error::config(&CONTROLLER, o.controller, ControllerKind::rule()))?;
        let us = |opt: &'static crate::options::Opt, v: i64| opt.int(v).map(|v| v as u64);
        let cfg = Self {
            kind,
            duration: DURATION.num(o.duration)?,
            period_ns: (TS * 1e9).round() as u64,
            phase_ns: us(&PHASE_US, o.phase_us)? * 1000,
            spin_ns: us(&SPIN_US, o.spin_us)? * 1000,
            stale_periods: STALE_PERIODS.int(o.stale_periods)? as u32,
            watchdog_us: WATCHDOG_US.int(o.watchdog_us)? as u32,
            startup_timeout_ns: (STARTUP_TIMEOUT.num(o.startup_timeout)? * 1e9).round() as u64,
            window: o.window,
            controllers: experiment().controllers,
        };
        cfg.check_options()?;
        Ok(cfg)
    }
}

impl LoopConfig {
    /// Sets one parameter of the experiment's controller `kind` from `NAME=VALUE` (`--param`,
    /// spelled `option`), refusing an unknown name, a value that is not one and a value the
    /// controller's rules refuse (checked at once, with the other parameters as they are now:
    /// set `kind` first).
    pub fn set_param(&mut self, option: &Name, item: &str) -> Result<()> {
        let ts = self.ts();
        set_param_in(&mut self.controllers, self.kind, ts, option, item)
    }

    /// Checks every value against its rule; the error names the option as the Python bridge
    /// spells it (the CLI checks its flags before they get here).
    pub fn check(&self) -> Result<()> {
        self.check_options()?;
        if let Some(rule) = misfit(&self.controllers, self.kind, self.ts()) {
            return Err(Error::config("params", self.kind.name(), rule));
        }
        Ok(())
    }

    /// [`check`](Self::check) without the experiment's controllers (a plan brings its own).
    fn check_options(&self) -> Result<()> {
        let ts = self.ts();
        if (ts - TS).abs() > 1e-12 {
            return Err(Error::config(
                "period",
                format!("{ts} s"),
                format!("the real-time loop runs at Ts = {TS} s"),
            ));
        }
        // The spec's limits, in its units (the fields are in ns).
        let us = |ns: u64| ns as f64 / 1e3;
        for (opt, v) in [
            (&DURATION, self.duration),
            (&PHASE_US, us(self.phase_ns)),
            (&SPIN_US, us(self.spin_ns)),
            (&STALE_PERIODS, f64::from(self.stale_periods)),
            (&WATCHDOG_US, f64::from(self.watchdog_us)),
            (&STARTUP_TIMEOUT, self.startup_timeout_ns as f64 * 1e-9),
        ] {
            if !opt.admits(v) {
                return Err(opt.refuse(Num(v)));
            }
        }
        let (lo, hi) = self.window;
        if !(lo.is_finite() && hi.is_finite() && 0.0 <= lo && lo <= hi) {
            return Err(WINDOW.refuse(format!("{lo},{hi}")));
        }
        Ok(())
    }
}

/// The part of a scenario the loop runs (docs/bridge.md, "Scenarios"): the controllers'
/// parameters, the reference with its start move, the sensor model and the sample time, and the
/// arm's position limits the reference must keep to. The scenario's plant, disturbance, initial
/// state and substeps are the target's (or the robot's), not the loop's.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LoopPlan<const N: usize> {
    pub controllers: ControllerSet<N>,
    /// The reference; its start move (if any) is planned again at the first sample, from the
    /// position measured there (a real robot is never exactly at the file's initial pose).
    pub reference: Planned<N>,
    pub sensor: SensorModel,
    pub ts: f64,
    /// `(lower, upper)` position limits per joint (rad), if the arm has them.
    pub position_limits: Option<(SVector<f64, N>, SVector<f64, N>)>,
}

impl LoopPlan<1> {
    /// The paper's joint-1 experiment with these controller parameters: what a run without a
    /// scenario runs.
    pub fn experiment(controllers: ControllerSet<1>) -> Self {
        let s = experiment();
        Self {
            controllers,
            reference: s.reference,
            sensor: SensorModel::encoder(PAPER_ENCODER_PPR, JOINT1_CUTOFF_HZ),
            ts: s.config.ts,
            position_limits: None,
        }
    }
}

impl<const N: usize> LoopPlan<N> {
    /// The loop's part of scenario `s`, whose arm keeps its joints within `position_limits` (if
    /// it has limits). A scenario the loop cannot honour is refused, naming the file's key: a
    /// sample time other than the loop's period (`loop.ts`), a measurement delay or noise
    /// (`sensor.delay`, `sensor.noise_theta`, `sensor.noise_theta_dot`: a real loop's are the
    /// link's and the encoder's), an actuation delay (`actuator.delay`: the link's), or a reference
    /// that leaves the position limits within `duration` s (`reference`).
    pub fn from_scenario<P>(
        s: &Scenario<N, P>,
        position_limits: Option<(SVector<f64, N>, SVector<f64, N>)>,
        duration: f64,
    ) -> Result<Self> {
        let c = &s.config;
        if (c.ts - TS).abs() > 1e-12 {
            return Err(Error::config(
                "loop.ts",
                Num(c.ts),
                format!("must be {TS} s for a real-time run: the loop and the targets run at 1 kHz"),
            ));
        }
        let imp = &c.imperfections;
        let cannot = "a real-time run cannot honour it (the loop's delays are the link's and its noise the encoder's; docs/bridge.md)";
        if imp.measurement_delay != 0 {
            return Err(Error::config("sensor.delay", imp.measurement_delay, cannot));
        }
        if imp.noise_theta != 0.0 {
            return Err(Error::config("sensor.noise_theta", Num(imp.noise_theta), cannot));
        }
        if imp.noise_theta_dot != 0.0 {
            return Err(Error::config("sensor.noise_theta_dot", Num(imp.noise_theta_dot), cannot));
        }
        if imp.torque_delay != 0 {
            return Err(Error::config("actuator.delay", imp.torque_delay, cannot));
        }
        let plan = Self {
            controllers: s.controllers,
            reference: s.reference,
            sensor: c.sensor,
            ts: c.ts,
            position_limits,
        };
        plan.check_limits(duration)?;
        Ok(plan)
    }

    /// Sets one parameter of controller `kind` from `NAME=VALUE` (as [`LoopConfig::set_param`]).
    pub fn set_param(&mut self, kind: ControllerKind, option: &Name, item: &str) -> Result<()> {
        set_param_in(&mut self.controllers, kind, self.ts, option, item)
    }

    /// The parameters of controller `kind` ([`params_json`]).
    pub fn params_json(&self, kind: ControllerKind) -> serde_json::Value {
        params_json(&self.controllers, kind)
    }

    /// `Err` naming `reference` if the reference (the file's start move, then its trajectory)
    /// leaves a joint's position limits at a sample within `duration` s.
    pub fn check_limits(&self, duration: f64) -> Result<()> {
        let Some((lo, hi)) = self.position_limits else {
            return Ok(());
        };
        let steps = (duration / self.ts).round() as u64;
        for k in 0..steps {
            let t = k as f64 * self.ts;
            let r = self.reference.at(t);
            for i in 0..N {
                let v = r.theta[i];
                if !(lo[i]..=hi[i]).contains(&v) {
                    return Err(Error::config(
                        "reference",
                        format!("θ_d[{i}] = {v:.4} rad at t = {t:.3} s"),
                        format!(
                            "must stay within joint {i}'s position limits [{:.4}, {:.4}] rad (the arm's), for the whole run",
                            lo[i], hi[i]
                        ),
                    ));
                }
            }
        }
        Ok(())
    }
}

/// The position limits a scenario's reference must keep to, for the plants that have them (an
/// arm's from its model; the paper's plants have none).
pub trait PositionLimits<const N: usize> {
    fn position_limits_of(&self) -> Option<(SVector<f64, N>, SVector<f64, N>)>;
}
impl PositionLimits<1> for JointOne {
    fn position_limits_of(&self) -> Option<(SVector<f64, 1>, SVector<f64, 1>)> {
        None
    }
}
impl PositionLimits<2> for TwoLink {
    fn position_limits_of(&self) -> Option<(SVector<f64, 2>, SVector<f64, 2>)> {
        None
    }
}
impl<const N: usize> PositionLimits<N> for Arm<N> {
    fn position_limits_of(&self) -> Option<(SVector<f64, N>, SVector<f64, N>)> {
        Some(self.position_limits())
    }
}

/// How a send went, as the driver saw it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Sent {
    /// The link took the whole frame.
    Yes,
    /// The link could not take it now (a full buffer, nobody listening yet).
    No,
    /// The send failed with this error.
    Failed(io::ErrorKind),
}

/// One run's state over `N` joints (1 to 7): everything a sample or a deadline touches.
///
/// Any link: [`on_sample`](Self::on_sample) steps one [`Sample`] and gives its log row,
/// [`torque`](Self::torque) is the command to apply, [`on_torque_sent`](Self::on_torque_sent) says
/// how it went out, [`complete`](Self::complete) says the run has all its steps. The wire link's
/// driver adds the rest: [`on_event`](Self::on_event) makes a sample of a frame
/// ([`WireRules`]), [`on_deadline`](Self::on_deadline) the command frame of the same torque, and the
/// deadline grid, stale-target and start-up rules.
pub struct LoopState<const N: usize = 1> {
    cfg: LoopConfig,
    plan: LoopPlan<N>,
    /// The wire link's rules: the states' sequence, the target's boot, the commands sent.
    wire: WireRules,
    ctrl: AnyController<N>,
    sensor: Sensor<N>,
    reference: Planned<N>,
    ts: f64,
    rep: LoopReport,
    /// A first sample has come (it fixed the deadline grid and t = 0).
    started: bool,
    last_theta: SVector<f64, N>,
    /// The torque of the last step, sent at the next deadline.
    tau: SVector<f64, N>,
    last_state_at: u64,
    deadline: u64,
    prev_wake: Option<u64>,
    /// States stepped since the last deadline.
    new_states: u32,
    /// Deadlines in a row without a new state.
    no_state_run: u32,
    /// States in a row that arrived more than half a period before they were expected.
    early_run: u32,
    give_up_at: Option<u64>,
}

impl LoopState<1> {
    /// The paper's experiment (one joint, `cfg.controllers`) on the link described by `link`
    /// (for the report).
    pub fn new(cfg: &LoopConfig, link: impl Into<String>) -> Result<Self> {
        cfg.check()?;
        Self::with_plan(cfg, LoopPlan::experiment(cfg.controllers), link)
    }
}

impl<const N: usize> LoopState<N> {
    /// A run of `plan` with the options `cfg` (whose `controllers` are not used) on the link
    /// described by `link`.
    pub fn with_plan(cfg: &LoopConfig, plan: LoopPlan<N>, link: impl Into<String>) -> Result<Self> {
        const { assert!(N >= 1 && N <= MAX_JOINTS, "a loop has 1 to 7 joints") };
        cfg.check_options()?;
        let ts = cfg.ts();
        if (plan.ts - ts).abs() > 1e-12 {
            return Err(Error::config("loop.ts", Num(plan.ts), format!("must be the loop's period, {ts} s")));
        }
        if let Some(rule) = misfit(&plan.controllers, cfg.kind, ts) {
            return Err(Error::config("params", cfg.kind.name(), rule));
        }
        plan.check_limits(cfg.duration)?;
        let ctrl = plan.controllers.build(cfg.kind)?;
        let sensor = Sensor::<N>::new(plan.sensor, ts)?;
        let rows_expected = (cfg.duration / ts).round() as u64;
        let wire = WireRules::new(N as u8);
        let gain_names = ctrl.gain_names();
        let mut rep = LoopReport::new(
            cfg.kind.name(),
            plan.params_json(cfg.kind),
            (cfg.duration, cfg.window),
            N,
            link.into(),
            rows_expected,
            gain_names,
        );
        rep.run_id = wire.run_id();
        Ok(Self {
            cfg: *cfg,
            plan,
            wire,
            ctrl,
            sensor,
            reference: plan.reference,
            ts,
            rep,
            started: false,
            last_theta: SVector::zeros(),
            tau: SVector::zeros(),
            last_state_at: 0,
            deadline: 0,
            prev_wake: None,
            new_states: 0,
            no_state_run: 0,
            early_run: 0,
            give_up_at: None,
        })
    }

    /// A run of scenario `s` (named in the report) with the options `cfg`, its arm's position
    /// limits if it has them, and `params` (`NAME=VALUE`, named `option` in an error) set on the
    /// scenario's parameters of `cfg.kind` ([`LoopPlan::from_scenario`] says what is refused).
    pub fn from_scenario<P: PositionLimits<N>>(
        cfg: &LoopConfig,
        s: &Scenario<N, P>,
        params: &[&str],
        option: impl Into<Name>,
        link: impl Into<String>,
    ) -> Result<Self> {
        let mut plan = LoopPlan::from_scenario(s, s.plant.position_limits_of(), cfg.duration)?;
        let option = option.into();
        for item in params {
            plan.set_param(cfg.kind, &option, item)?;
        }
        let mut st = Self::with_plan(cfg, plan, link)?;
        st.rep.scenario = serde_json::json!(s.name);
        Ok(st)
    }

    /// The joint count `N`.
    pub fn joints(&self) -> usize {
        N
    }

    /// Names of the controller's adapted gains, the log's `gain1`… in order.
    pub fn gain_names(&self) -> &'static [&'static str] {
        self.ctrl.gain_names()
    }

    pub fn config(&self) -> &LoopConfig {
        &self.cfg
    }

    /// What this run runs: the controllers' parameters, the reference as read (before the
    /// start move is planned again), the sensor model.
    pub fn plan(&self) -> &LoopPlan<N> {
        &self.plan
    }

    /// The log's column layout for this run's joints.
    pub fn layout(&self) -> LogLayout {
        LogLayout::new(N)
    }

    /// This run's id, sent in every command (never 0).
    pub fn run_id(&self) -> u32 {
        self.wire.run_id()
    }

    /// The first state has arrived (and fixed the deadline grid and t = 0).
    pub fn started(&self) -> bool {
        self.started
    }

    /// The next deadline (ns); meaningful once [`started`](Self::started).
    pub fn deadline(&self) -> u64 {
        self.deadline
    }

    /// Steps the run takes.
    pub fn steps_expected(&self) -> u64 {
        self.rep.rows_expected
    }

    /// The run has taken all its steps: later samples are not part of it.
    pub fn complete(&self) -> bool {
        self.rep.steps >= self.rep.rows_expected
    }

    /// The torque the last step computed (N·m per joint): what the link applies until the next
    /// step (zero before the first).
    pub fn torque(&self) -> [f64; N] {
        self.tau.into()
    }

    /// Counts a frame that queued before the loop was ready (it is old, not used). `false` once
    /// so many came that the driver should stop discarding.
    pub fn discard(&mut self) -> bool {
        self.rep.startup_discarded += 1;
        self.rep.startup_discarded <= 100_000
    }

    /// Starts the start-up timeout at `now`; returns when it gives up (ns).
    pub fn begin_startup(&mut self, now: u64) -> u64 {
        let at = now.saturating_add(self.cfg.startup_timeout_ns);
        self.give_up_at = Some(at);
        at
    }

    /// `Err(NoState)` once the start-up timeout has passed without a valid state.
    pub fn check_startup(&self, now: u64) -> Result<()> {
        match self.give_up_at {
            Some(at) if !self.started() && now >= at => Err(Error::NoState {
                link: self.rep.link.clone(),
                waited_s: self.cfg.startup_timeout_ns as f64 * 1e-9,
                refused: self.rep.drops.key_hint(),
            }),
            _ => Ok(()),
        }
    }

    /// One received event: a state is stepped and its log row returned; anything else is counted.
    pub fn on_event(&mut self, ev: Event) -> Option<Row> {
        let complete = self.complete();
        let sample = self.wire.on_event(ev, &mut self.rep, complete)?;
        if self.started {
            self.relock(sample.at_ns);
        }
        self.on_sample(&sample)
    }

    /// The deadline grid follows the target's: [`RELOCK_STATES`] states in a row, each arriving
    /// more than half a period before it was expected (`deadline − phase`), show the grid lagging
    /// the target's (the first state came late, or the target's period slipped), so every command
    /// waits most of a period; the deadline moves to `phase` after the last of them (from the next
    /// cycle on: a driver already waiting keeps this cycle's). One such state is no evidence: a
    /// state late by more than half a period looks the same, and late states never move the grid
    /// (they are the link's delays, counted as such).
    fn relock(&mut self, at: u64) {
        let expected = self.deadline.saturating_sub(self.cfg.phase_ns);
        if at + self.cfg.period_ns / 2 >= expected {
            self.early_run = 0;
            return;
        }
        self.early_run += 1;
        if self.early_run >= RELOCK_STATES {
            self.deadline = at + self.cfg.phase_ns;
            self.rep.grid_relocks += 1;
            self.early_run = 0;
        }
    }

    /// An I/O error of the link's receive or send.
    pub fn on_io_error(&mut self, kind: io::ErrorKind) {
        self.rep.io.note(kind);
    }

    /// One sample of the robot, from any link: a gap bridged for the filter, one controller step,
    /// one log row (`None` once the run has all its steps). The loop's rules, whatever the link.
    pub fn on_sample(&mut self, sm: &Sample) -> Option<Row> {
        if self.complete() {
            // The run is complete; samples still in flight are not part of it.
            return None;
        }
        let theta = SVector::<f64, N>::from_fn(|i, _| sm.theta[i]);
        if !self.started {
            // The first sample fixes the deadline grid's phase and t = 0, and where the start
            // move begins.
            self.started = true;
            self.deadline = sm.at_ns + self.cfg.phase_ns;
            self.plan_start(&theta);
        } else if sm.lost > 0 {
            self.rep.states_lost += u64::from(sm.lost);
            self.bridge_gap(i64::from(sm.lost) + 1, &theta);
        }
        let t = sm.index as f64 * self.ts;
        if !sm.ours {
            self.rep.states_not_ours += 1;
            // The robot did not apply what we sent; the TDE must know what it did apply.
            self.ctrl.set_applied_torque(&SVector::from_fn(|i, _| sm.tau[i]));
        }
        let mut y = self.sensor.from_position(&theta);
        if self.plan.sensor == SensorModel::Ideal {
            // An ideal sensor reads the velocity too, as a simulation's does.
            y.theta_dot = SVector::from_fn(|i, _| sm.theta_dot[i]);
        }
        let r = self.reference.at(t);
        self.tau = if let Ok(v) = self.ctrl.step(t, &y, &r) {
            v
        } else {
            // A refused step (non-finite input or output): a safe command, counted.
            self.rep.controller_errors += 1;
            SVector::zeros()
        };
        let e_deg: SVector<f64, N> = (theta - r.theta).map(f64::to_degrees);
        self.rep.note_tracking(t, e_deg.as_slice());
        let tel = self.ctrl.telemetry();
        let used = self.ctrl.gain_names().len();
        self.rep.steps += 1;
        self.new_states += 1;
        self.last_theta = theta;
        self.last_state_at = sm.at_ns;
        // The columns as crate::log::LogLayout places them (a test checks the two agree).
        let n = N;
        let mut row = [f64::NAN; ROW_MAX];
        row[0] = t;
        row[1] = f64::from(sm.seq);
        row[2] = (self.rep.cycles + 1) as f64;
        for j in 0..N {
            row[3 + j] = theta[j];
            row[3 + n + j] = y.theta_dot[j];
            row[3 + 2 * n + j] = r.theta[j];
            row[3 + 3 * n + j] = e_deg[j];
            row[3 + 4 * n + j] = self.tau[j];
            row[3 + 5 * n + j] = sm.tau[j];
            row[6 + 6 * n + j] = tel.s[j];
            row[6 + 7 * n + j] = tel.tde[j];
            for g in 0..used.min(3) {
                row[6 + (8 + g) * n + j] = tel.gains[g][j];
            }
        }
        row[3 + 6 * n] = f64::from(sm.status.bits());
        row[4 + 6 * n] = (sm.at_ns as f64 - self.deadline as f64) / 1000.0;
        row[5 + 6 * n] = sm.rtt_us;
        Some(row)
    }

    /// At the first sample: the start move, if the reference has one, planned again from the
    /// measured position `theta` at rest (Ruckig; it allocates, once, before the loop's cycles).
    fn plan_start(&mut self, theta: &SVector<f64, N>) {
        let Some(m) = self.plan.reference.start else {
            return;
        };
        let from = State::new(*theta, SVector::zeros());
        match Planned::with_start(self.plan.reference.trajectory, &from, m.limits) {
            Ok(p) => {
                self.reference = p;
                self.rep.start_move = serde_json::json!({
                    "from": "measured",
                    "theta0": theta.as_slice(),
                    "duration_s": p.start_duration(),
                });
            }
            Err(e) => {
                // The file's move stands (it starts at the file's initial pose): said in the report.
                self.rep.start_move = serde_json::json!({
                    "from": "file",
                    "duration_s": m.duration(),
                    "error": e.to_string(),
                });
            }
        }
    }

    /// `d − 1` states (at most [`tlsmc_wire::MAX_SEQ_JUMP`]) between the last one and this were lost. The
    /// velocity filter expects one position per period: it is given the straight line between the
    /// two it has for the samples that never came. (The controller is stepped on
    /// received states only. Stepping it through the gap, or telling its TDE the torque the target
    /// reports it applied after a lost command, was measured to make RLTDE's gain runaway under
    /// loss more likely, not less; skipping the step after a command the target did not get
    /// halves it but does not end it, and worsens the other three. RLTDE's gain bound ends it:
    /// docs/bridge.md, "Lost frames and the TDE".)
    fn bridge_gap(&mut self, d: i64, theta: &SVector<f64, N>) {
        for i in 1..d {
            let th = self.last_theta + (theta - self.last_theta) * (i as f64 / d as f64);
            self.sensor.from_position(&th);
        }
    }

    /// The deadline: the wake time `wake` is recorded; returns the command to send if a state
    /// came since the last deadline (stamped `wake`), else counts an empty period (and notes a
    /// stale target after `stale_periods` of them).
    pub fn on_deadline(&mut self, wake: u64) -> Option<[u8; FRAME_LEN]> {
        self.rep.cycles += 1;
        self.rep.wake_late_us.record(wake.saturating_sub(self.deadline) as f64 / 1000.0);
        if let Some(p) = self.prev_wake {
            self.rep
                .period_jitter_us
                .record(((wake.saturating_sub(p)) as f64 - self.cfg.period_ns as f64).abs() / 1000.0);
        }
        self.prev_wake = Some(wake);
        if self.rep.exit_reason.is_fault() {
            // The run ends at this cycle: nothing more is computed for the target.
            return None;
        }
        if self.new_states == 0 {
            self.rep.cycles_without_state += 1;
            self.no_state_run += 1;
            if self.no_state_run >= self.cfg.stale_periods {
                self.rep.exit_reason = ExitReason::StaleTarget;
            }
            return None;
        }
        self.new_states = 0;
        self.no_state_run = 0;
        let ack_delay = (wake.saturating_sub(self.last_state_at) / 1000).min(u64::from(u32::MAX)) as u32;
        Some(self.wire.command(self.tau.as_slice(), ack_delay, wake, false, self.cfg.watchdog_us))
    }

    /// How the command [`on_deadline`](Self::on_deadline) gave went out; `now` is after the send.
    pub fn on_sent(&mut self, sent: Sent, now: u64) {
        self.on_torque_sent(sent);
        if now > self.deadline + self.cfg.period_ns - self.cfg.phase_ns {
            self.rep.missed_deadlines += 1;
        }
    }

    /// How the link's command of [`torque`](Self::torque) went out (any link; the wire's
    /// [`on_sent`](Self::on_sent) calls it).
    pub fn on_torque_sent(&mut self, sent: Sent) {
        match sent {
            Sent::Yes => {
                self.rep.commands_sent += 1;
                self.rep.last_tau = Some(padded(self.tau.as_slice()));
            }
            Sent::No => self.rep.commands_not_sent += 1,
            Sent::Failed(kind) => {
                self.rep.commands_not_sent += 1;
                self.rep.io.note(kind);
            }
        }
    }

    /// After a deadline: why the run ends now, if it does; else the next deadline is set,
    /// skipping those whose time passed while the driver was held up (rather than bursting).
    pub fn after_cycle(&mut self, now: u64) -> Option<ExitReason> {
        if self.rep.exit_reason.is_fault() {
            return Some(self.rep.exit_reason);
        }
        if self.complete() {
            self.rep.exit_reason = ExitReason::Duration;
            return Some(ExitReason::Duration);
        }
        self.deadline += self.cfg.period_ns;
        while self.deadline + self.cfg.period_ns <= now {
            self.deadline += self.cfg.period_ns;
            self.rep.skipped_cycles += 1;
            self.rep.missed_deadlines += 1;
        }
        None
    }

    /// The run was stopped from outside (SIGINT, SIGTERM, Ctrl-C); a fault found first stays the reason.
    pub fn stop(&mut self, reason: ExitReason) {
        if !self.rep.exit_reason.is_fault() {
            self.rep.exit_reason = reason;
        }
    }

    /// The link stopped the run for a reason of its own (a robot's limit, its connection lost):
    /// `rule` is a short name, `what` one line (the report's `link_stop`); a fault found first
    /// stays the reason.
    pub fn stop_by_link(&mut self, rule: &str, what: &str) {
        if !self.rep.exit_reason.is_fault() {
            self.rep.exit_reason = ExitReason::LinkStop;
            self.rep.link_stop = serde_json::json!({"rule": rule, "what": what});
        }
    }

    /// A zero-torque command for the way out (stamped `now`), counted as attempted. It ends the
    /// run (`end`): the target applies it and is free for the next run at once.
    pub fn zero_command(&mut self, now: u64) -> [u8; FRAME_LEN] {
        self.note_zero_attempted();
        self.wire.command(&[0.0; N], 0, now, true, self.cfg.watchdog_us)
    }

    /// A link's zero torque for the way out is being sent (counted; say how with [`on_zero_sent`](Self::on_zero_sent)).
    pub fn note_zero_attempted(&mut self) {
        self.rep.zero_commands_attempted += 1;
    }

    /// How a zero-torque command went out.
    pub fn on_zero_sent(&mut self, sent: Sent) {
        match sent {
            Sent::Yes => {
                self.rep.zero_commands_sent += 1;
                self.rep.last_tau = Some(padded(&[0.0; N]));
            }
            Sent::No => {}
            Sent::Failed(kind) => self.rep.io.note(kind),
        }
    }

    /// Rows the log could not take (a full ring).
    pub fn note_log_dropped(&mut self, rows: u64) {
        self.rep.log_rows_dropped += rows;
    }

    /// The report so far (complete once the zero torque went out).
    pub fn report(&self) -> &LoopReport {
        &self.rep
    }

    /// The report, for the driver to add what only it knows (bytes its link skipped, allocations).
    pub fn report_mut(&mut self) -> &mut LoopReport {
        &mut self.rep
    }
}

/// `v` (one value per joint) in a 7-joint array, zeros past its joints.
fn padded(v: &[f64]) -> [f64; MAX_JOINTS] {
    let mut out = [0.0; MAX_JOINTS];
    out[..v.len()].copy_from_slice(v);
    out
}

/// A loop over 1 to 7 joints, for drivers that learn the joint count at run time (the binary,
/// the bindings, the links): [`on_loop!`](crate::on_loop) reaches the `LoopState<N>` inside.
// One per run, never moved in the loop: boxing the 7-joint variant would add an indirection per step.
#[allow(clippy::large_enum_variant)]
pub enum AnyLoop {
    J1(LoopState<1>),
    J2(LoopState<2>),
    J3(LoopState<3>),
    J4(LoopState<4>),
    J5(LoopState<5>),
    J6(LoopState<6>),
    J7(LoopState<7>),
}

/// `on_loop!(any, st => body)`: `body` with `st` the [`LoopState`] inside an [`AnyLoop`]
/// (`&`, `&mut` or by value, as `any` is), whatever its joint count.
#[macro_export]
macro_rules! on_loop {
    ($e:expr, $s:ident => $body:expr) => {
        match $e {
            $crate::loop_state::AnyLoop::J1($s) => $body,
            $crate::loop_state::AnyLoop::J2($s) => $body,
            $crate::loop_state::AnyLoop::J3($s) => $body,
            $crate::loop_state::AnyLoop::J4($s) => $body,
            $crate::loop_state::AnyLoop::J5($s) => $body,
            $crate::loop_state::AnyLoop::J6($s) => $body,
            $crate::loop_state::AnyLoop::J7($s) => $body,
        }
    };
}

macro_rules! any_loop_from {
    ($($n:literal => $v:ident),*) => {
        $(impl From<LoopState<$n>> for AnyLoop {
            fn from(s: LoopState<$n>) -> Self {
                Self::$v(s)
            }
        })*
    };
}
any_loop_from!(1 => J1, 2 => J2, 3 => J3, 4 => J4, 5 => J5, 6 => J6, 7 => J7);

impl AnyLoop {
    /// A run of any scenario ([`LoopState::from_scenario`]), whatever its plant and joint count.
    pub fn from_scenario(
        cfg: &LoopConfig,
        s: &tlsmc_core::AnyScenario,
        params: &[&str],
        option: impl Into<Name>,
        link: &str,
    ) -> Result<Self> {
        let option = option.into();
        Ok(tlsmc_core::on_any_scenario!(s, sc => LoopState::from_scenario(cfg, sc, params, option.clone(), link)?.into()))
    }

    /// The joint count.
    pub fn joints(&self) -> usize {
        on_loop!(self, s => s.joints())
    }

    pub fn report(&self) -> &LoopReport {
        on_loop!(self, s => s.report())
    }

    pub fn report_mut(&mut self) -> &mut LoopReport {
        on_loop!(self, s => s.report_mut())
    }

    pub fn config(&self) -> &LoopConfig {
        on_loop!(self, s => s.config())
    }

    pub fn gain_names(&self) -> &'static [&'static str] {
        on_loop!(self, s => s.gain_names())
    }

    pub fn layout(&self) -> LogLayout {
        LogLayout::new(self.joints())
    }

    /// The parameters of the controller that runs ([`params_json`]).
    pub fn params_json(&self) -> serde_json::Value {
        on_loop!(self, s => s.plan().params_json(s.config().kind))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tlsmc_wire::{decode, Frame, Payload, StatePayload, Status, MAX_SEQ_JUMP};

    const PERIOD: u64 = 1_000_000;
    const BOOT: u64 = 0xB007;

    fn state(seq: u32, theta: f64, status: Status, at_ns: u64) -> Event {
        state_of(0, seq, theta, status, at_ns)
    }

    /// A state of a target that follows run `run`.
    fn state_of(run: u32, seq: u32, theta: f64, status: Status, at_ns: u64) -> Event {
        let mut p = StatePayload {
            status,
            ..StatePayload::default()
        };
        p.theta[0] = theta;
        p.tau[0] = 0.25;
        Event::Frame {
            frame: Frame {
                seq,
                ack: 0,
                ack_delay_us: 0,
                timestamp_us: 0,
                run,
                boot: BOOT,
                joints: 1,
                payload: Payload::State(p),
            },
            at_ns,
        }
    }

    /// A state of our run `run` that applies command `applied` with torque `tau`, acknowledging `ack`.
    fn applying(run: u32, seq: u32, ack: u32, applied: u32, tau: f64, status: Status, at_ns: u64) -> Event {
        let Event::Frame { mut frame, at_ns } = state_of(run, seq, 0.0, status, at_ns) else {
            unreachable!()
        };
        frame.ack = ack;
        if let Payload::State(p) = &mut frame.payload {
            p.applied = applied;
            p.tau[0] = tau;
        }
        Event::Frame { frame, at_ns }
    }

    fn machine(duration: f64) -> LoopState {
        let cfg = LoopConfig {
            kind: ControllerKind::Pppd,
            duration,
            stale_periods: 3,
            ..LoopConfig::default()
        };
        LoopState::new(&cfg, "test").unwrap()
    }

    #[test]
    fn states_are_stepped_lost_ones_counted_and_old_ones_dropped() {
        let mut st = machine(1.0);
        assert!(!st.started());
        let at = 5 * PERIOD;
        let row = st.on_event(state(10, 0.0, Status::NO_COMMAND, at)).unwrap();
        assert!(st.started());
        // The first state fixes t = 0 and the deadline grid.
        assert_eq!((row[0], row[1], row[2]), (0.0, 10.0, 1.0));
        assert_eq!(st.deadline(), at + st.config().phase_ns);
        assert!(st.on_event(state(11, 1e-4, Status::empty(), at + PERIOD)).is_some());
        // Two lost, then one reordered (stale) and one duplicate.
        let row = st.on_event(state(14, 4e-4, Status::empty(), at + 4 * PERIOD)).unwrap();
        assert!((row[0] - 4e-3).abs() < 1e-12);
        assert!(st.on_event(state(12, 2e-4, Status::empty(), at + 4 * PERIOD)).is_none());
        assert!(st.on_event(state(14, 4e-4, Status::empty(), at + 4 * PERIOD)).is_none());
        let rep = st.report();
        assert_eq!((rep.steps, rep.states_lost, rep.drops.stale, rep.drops.total()), (3, 2, 2, 2));
        assert_eq!(rep.last_target_status, Some(Status::empty()));
    }

    #[test]
    fn a_deadline_sends_the_newest_command_and_empty_ones_end_in_a_stale_target() {
        let mut st = machine(1.0);
        st.on_event(state(7, 0.01, Status::empty(), PERIOD));
        let wake = st.deadline() + 2_000;
        let cmd = decode(&st.on_deadline(wake).unwrap()).unwrap();
        assert_eq!((cmd.seq, cmd.ack, cmd.timestamp_us), (1, 7, wake / 1000));
        let Payload::Command(c) = cmd.payload else {
            panic!("not a command")
        };
        assert_eq!(c.watchdog_us, 3000);
        st.on_sent(Sent::Yes, wake + 10_000);
        assert_eq!(st.after_cycle(wake + 10_000), None);
        assert_eq!(st.report().last_tau, Some(c.tau));
        // No state for stale_periods deadlines: the target is stale.
        for k in 0..3 {
            let d = st.deadline();
            assert!(st.on_deadline(d).is_none());
            let end = st.after_cycle(d);
            assert_eq!(end, (k == 2).then_some(ExitReason::StaleTarget));
        }
        let rep = st.report();
        assert_eq!((rep.cycles, rep.cycles_without_state, rep.commands_sent), (4, 3, 1));
        // The zero torque on the way out is counted and is the last word.
        let z = decode(&st.zero_command(0)).unwrap();
        st.on_zero_sent(Sent::Failed(io::ErrorKind::ConnectionRefused));
        assert!(matches!(z.payload, Payload::Command(c) if c.tau[0] == 0.0 && c.end));
        assert!(!c.end, "only the way out ends the run");
        let j = st.report().to_json("loop");
        assert_eq!(j["zero_commands_attempted"], 1);
        assert_eq!(j["zero_commands_sent"], 0);
        assert_eq!(j["io_errors"], 1);
        assert_eq!(j["first_io_error"], "connection refused");
        assert_eq!(j["exit_reason"], "stale_target");
    }

    #[test]
    fn a_run_ends_after_its_steps_and_a_late_wake_skips_deadlines() {
        let mut st = machine(0.003);
        let mut at = PERIOD;
        for seq in 1..=2 {
            st.on_event(state(seq, 0.0, Status::empty(), at));
            let d = st.deadline();
            st.on_deadline(d);
            st.on_sent(Sent::Yes, d);
            at += PERIOD;
            // Woken 2.5 periods late once: the deadline that passed meanwhile is skipped, not burst.
            let now = if seq == 1 { d + 5 * PERIOD / 2 } else { d };
            assert_eq!(st.after_cycle(now), None);
        }
        let rep = st.report();
        assert_eq!((rep.skipped_cycles, rep.missed_deadlines), (1, 1));
        st.on_event(state(3, 0.0, Status::empty(), at));
        // States past the run's length are not part of it.
        assert!(st.on_event(state(4, 0.0, Status::empty(), at + PERIOD)).is_none());
        let d = st.deadline();
        st.on_deadline(d);
        assert_eq!(st.after_cycle(d), Some(ExitReason::Duration));
        assert_eq!(st.report().to_json("loop")["log"]["rows_expected"], 3);
    }

    #[test]
    fn a_grid_that_lags_the_target_moves_to_its_states() {
        let mut st = machine(1.0);
        let phase = st.config().phase_ns;
        // The first state came 800 µs late: the next ones arrive 800 µs before they are expected.
        st.on_event(state(1, 0.0, Status::empty(), PERIOD + 800_000));
        assert_eq!(st.deadline(), PERIOD + 800_000 + phase);
        let cycle = |st: &mut LoopState| {
            let d = st.deadline();
            st.on_deadline(d);
            st.on_sent(Sent::Yes, d);
            st.after_cycle(d);
        };
        let mut seq = 1;
        let mut next = |st: &mut LoopState, late_ns: u64| {
            seq += 1;
            cycle(st);
            st.on_event(state(seq, 0.0, Status::empty(), u64::from(seq) * PERIOD + late_ns));
        };
        for _ in 1..RELOCK_STATES {
            next(&mut st, 0);
        }
        assert_eq!(st.report().grid_relocks, 0, "not before RELOCK_STATES of them");
        next(&mut st, 0);
        let at = u64::from(RELOCK_STATES + 1) * PERIOD;
        assert_eq!((st.deadline(), st.report().grid_relocks), (at + phase, 1));
        // On the grid, or late (the link's delay), or one state late by most of a period (it
        // looks early for the next): no move.
        next(&mut st, 0);
        next(&mut st, 300_000);
        next(&mut st, 0);
        let (d, at) = (st.deadline(), u64::from(RELOCK_STATES + 4) * PERIOD);
        assert_eq!((d, st.report().grid_relocks), (at + phase, 1));
        cycle(&mut st);
        st.on_event(state(RELOCK_STATES + 6, 0.0, Status::empty(), at + PERIOD + 700_000));
        next(&mut st, 0);
        assert_eq!(st.report().grid_relocks, 1);
        assert_eq!(st.report().to_json("loop")["grid_relocks"], 1);
    }

    #[test]
    fn the_watchdog_is_counted_per_trip_and_the_targets_last_status_kept() {
        let mut st = machine(1.0);
        // A watchdog left on from before this run (no command of ours applied yet): start-up.
        st.on_event(state(1, 0.0, Status::WATCHDOG, PERIOD));
        let d = st.deadline();
        st.on_deadline(d).unwrap();
        st.on_sent(Sent::Yes, d);
        st.after_cycle(d);
        let ours = st.report().run_id;
        for (seq, s) in [
            (2, Status::empty()),
            (3, Status::WATCHDOG),
            (4, Status::WATCHDOG),
            (5, Status::empty()),
            (6, Status::WATCHDOG),
        ] {
            // The target names our run while it applies our commands, and none once its watchdog is on.
            let run = if s.contains(Status::WATCHDOG) { 0 } else { ours };
            let Event::Frame { mut frame, at_ns } = state_of(run, seq, 0.0, s, u64::from(seq) * PERIOD) else {
                unreachable!()
            };
            frame.ack = 1; // the target applied our command 1
            st.on_event(Event::Frame { frame, at_ns });
        }
        assert_eq!(st.report().watchdog_trips, 2);
        assert_eq!(st.report().watchdog_trips_startup, 1);
        assert_eq!(st.report().watchdog_states, 4);
        let j = st.report().to_json("bridge");
        assert_eq!(j["role"], "bridge");
        assert_eq!(j["watchdog_trips_startup"], 1);
        assert_eq!(j["target_last_status"]["names"], serde_json::json!(["watchdog"]));
    }

    #[test]
    fn each_row_carries_the_sliding_variable_and_the_named_gains() {
        let cfg = LoopConfig {
            duration: 1.0,
            ..LoopConfig::default()
        };
        let mut st = LoopState::new(&cfg, "test").unwrap();
        assert_eq!(st.gain_names(), ["K0", "K1", "K2"]);
        let row = st.on_event(state(1, 0.01, Status::empty(), PERIOD)).unwrap();
        let col = |n: &str| row[crate::log::LOG_COLUMNS.iter().position(|c| *c == n).unwrap()];
        let tel = st.ctrl.telemetry();
        assert_eq!(col("s"), tel.s[0]);
        assert_eq!(
            (col("gain1"), col("gain2"), col("gain3")),
            (tel.gains[0][0], tel.gains[1][0], tel.gains[2][0])
        );
        assert!(col("s").is_finite() && col("s") != 0.0);
        // PPPD has one gain: the unused columns are empty.
        let mut st = machine(1.0);
        let row = st.on_event(state(1, 0.01, Status::empty(), PERIOD)).unwrap();
        assert!(row[14].is_finite() && row[15].is_nan() && row[16].is_nan());
    }

    #[test]
    fn the_tracking_statistics_are_the_window_rows_errors() {
        let cfg = LoopConfig {
            window: (0.001, 0.003),
            ..LoopConfig::default()
        };
        let mut st = LoopState::new(&cfg, "test").unwrap();
        let e = crate::log::LOG_COLUMNS.iter().position(|c| *c == "e_deg").unwrap();
        let rows: Vec<Row> = (0..5)
            .map(|k| {
                st.on_event(state(k + 1, 0.01 * f64::from(k), Status::empty(), u64::from(k + 1) * PERIOD))
                    .unwrap()
            })
            .collect();
        let inside: Vec<f64> = rows
            .iter()
            .filter(|r| (0.001 - 1e-12..=0.003 + 1e-12).contains(&r[0]))
            .map(|r| r[e])
            .collect();
        assert_eq!(inside.len(), 3);
        let rms = (inside.iter().map(|x| x * x).sum::<f64>() / 3.0).sqrt();
        let rep = st.report();
        assert_eq!(rep.window_samples, 3);
        assert_eq!(rep.ma_deg, inside.iter().fold(0.0_f64, |m, x| m.max(x.abs())));
        assert!((rep.rms_deg() - rms).abs() <= 1e-12 * rms, "{} {rms}", rep.rms_deg());
        assert!(rms > 0.1);
        let j = rep.to_json("test");
        assert_eq!(j["tracking"]["rms_deg"].as_f64(), Some(rep.rms_deg()));
    }

    #[test]
    fn a_run_shorter_than_the_window_is_warned_about() {
        use crate::report::window_warning;
        assert!(window_warning(5.0, (5.0, 8.0)).unwrap().contains("ends before the tracking window"));
        assert!(window_warning(6.0, (5.0, 8.0)).unwrap().contains("cover 5–5.999 s only"));
        assert_eq!(window_warning(8.001, (5.0, 8.0)), None);
        assert_eq!(window_warning(5.0, (1.0, 4.0)), None);
        let st = machine(5.0);
        assert!(st.report().to_json("loop")["tracking"]["warning"]
            .as_str()
            .unwrap()
            .contains("no MA/RMS"));
        assert!(machine(10.0).report().to_json("loop")["tracking"]["warning"].is_null());
    }

    #[test]
    fn garbage_and_wild_sequence_jumps_are_refused_and_control_goes_on() {
        let mut st = machine(1.0);
        st.on_event(state(100, 0.001, Status::empty(), PERIOD));
        // CRC-valid garbage: counted, skipped, the controller never sees it.
        assert!(st.on_event(state(101, 1e308, Status::empty(), 2 * PERIOD)).is_none());
        // A jump no burst explains: refused, and it does not lock out the real peer.
        assert!(st.on_event(state(100 + 0x7FFF_FFFF, 0.0, Status::empty(), 2 * PERIOD)).is_none());
        let row = st.on_event(state(102, 0.002, Status::empty(), 3 * PERIOD)).unwrap();
        assert!(row[7].is_finite());
        let rep = st.report();
        assert_eq!(
            (rep.drops.out_of_range, rep.drops.seq_jump, rep.states_lost, rep.steps),
            (1, 1, 1, 2)
        );
        assert_eq!(rep.controller_errors, 0);
        // Counters cannot exceed what they count: a maximal accepted gap adds at most MAX_SEQ_JUMP − 1.
        st.on_event(state(102 + MAX_SEQ_JUMP as u32, 0.0, Status::empty(), 4 * PERIOD))
            .unwrap();
        assert_eq!(st.report().states_lost, 1 + MAX_SEQ_JUMP as u64 - 1);
    }

    #[test]
    fn commands_carry_the_run_id_and_states_of_another_run_are_not_control() {
        let mut st = machine(1.0);
        let me = st.run_id();
        assert_ne!(me, 0);
        assert_ne!(me, machine(1.0).run_id(), "two runs, two ids");
        // Before our first command arrives the target follows no run (0): not ours, and counted
        // (a start costs a state or two of a run's 5 %).
        st.on_event(state_of(0, 1, 0.0, Status::NO_COMMAND, PERIOD));
        let cmd = decode(&st.on_deadline(st.deadline()).unwrap()).unwrap();
        assert_eq!((cmd.run, cmd.boot), (me, BOOT));
        let Payload::Command(c) = cmd.payload else { unreachable!() };
        for seq in 2..=40 {
            st.on_event(applying(me, seq, 1, 1, c.tau[0], Status::empty(), u64::from(seq) * PERIOD));
        }
        // A tripped watchdog names our run, and no command of it applied: not ours.
        st.on_event(applying(me, 41, 1, 0, 0.0, Status::WATCHDOG, 41 * PERIOD));
        let rep = st.report();
        assert_eq!((rep.states_not_ours, rep.watchdog_states, rep.in_control()), (2, 1, true));
        // The target now applies another run's commands: not ours, not control.
        for seq in 42..=60 {
            st.on_event(state_of(me ^ 1, seq, 0.0, Status::empty(), u64::from(seq) * PERIOD));
        }
        let j = st.report().to_json("loop");
        assert_eq!((j["states_not_ours"].as_u64(), j["in_control"].as_bool()), (Some(21), Some(false)));
        assert_eq!(j["run_id"].as_u64(), Some(u64::from(me)));
        assert_eq!(st.zero_command(0)[28..32], me.to_le_bytes());
    }

    /// A run that has sent one command (seq 1), acknowledged and applied; returns it and its torque.
    fn commanded() -> (LoopState, f64) {
        let mut st = machine(1.0);
        st.on_event(state(1, 0.001, Status::NO_COMMAND, PERIOD));
        let cmd = decode(&st.on_deadline(st.deadline()).unwrap()).unwrap();
        let Payload::Command(c) = cmd.payload else { unreachable!() };
        let me = st.run_id();
        assert!(st.on_event(applying(me, 2, 1, 1, c.tau[0], Status::empty(), 2 * PERIOD)).is_some());
        assert_eq!(st.after_cycle(st.deadline()), None);
        (st, c.tau[0])
    }

    #[test]
    fn a_state_that_answers_a_command_we_never_sent_ends_the_run() {
        type Forge = fn(u32, f64) -> Event;
        let cases: [(&str, Forge); 5] = [
            // A forger 500 ahead in our run's seq: the target acknowledges what we never sent.
            ("ack_unsent", |me, tau| applying(me, 3, 501, 1, tau, Status::empty(), 3 * PERIOD)),
            ("applied_unsent", |me, tau| applying(me, 3, 1, 2, tau, Status::empty(), 3 * PERIOD)),
            // A forger that won the race for seq 1's slot: the torque is not ours.
            ("torque", |me, tau| applying(me, 3, 1, 1, tau + 20.0, Status::empty(), 3 * PERIOD)),
            // A forged END retired our run.
            ("ended_unsent", |me, _| applying(me, 3, 1, 1, 0.0, Status::ENDED, 3 * PERIOD)),
            // Clamped towards zero is the target's limit, not a forger; past it is not.
            ("torque", |me, tau| {
                applying(me, 3, 1, 1, 3.0 * tau, Status::TORQUE_LIMITED, 3 * PERIOD)
            }),
        ];
        for (rule, ev) in cases {
            let (mut st, tau) = commanded();
            assert!(tau != 0.0);
            assert!(
                st.on_event(ev(st.run_id(), tau)).is_none(),
                "{rule}: a foreign state is not stepped"
            );
            assert!(st.on_deadline(st.deadline()).is_none(), "{rule}: nothing more is sent");
            assert_eq!(st.after_cycle(st.deadline()), Some(ExitReason::ForeignCommand), "{rule}");
            st.stop(ExitReason::Signal);
            let j = st.report().to_json("loop");
            assert_eq!(j["exit_reason"], "foreign_command");
            assert_eq!(j["foreign_command"]["rule"], rule);
            assert_eq!(j["foreign_command"]["what"], st.report().foreign.unwrap().describe());
            assert_eq!(ExitReason::ForeignCommand.exit_status(), 5);
        }
        // The target's own clamp (towards zero, same sign) and another run's states are no alarm.
        let (mut st, tau) = commanded();
        let me = st.run_id();
        assert!(st
            .on_event(applying(me, 3, 1, 1, tau / 2.0, Status::TORQUE_LIMITED, 3 * PERIOD))
            .is_some());
        assert!(st
            .on_event(applying(me ^ 1, 4, 900, 900, 5.0, Status::empty(), 4 * PERIOD))
            .is_some());
        assert_eq!(st.after_cycle(st.deadline()), None);
        // Our own END is ours.
        let z = decode(&st.zero_command(5 * PERIOD)).unwrap();
        assert!(st.on_event(applying(me, 5, z.seq, z.seq, 0.0, Status::ENDED, 5 * PERIOD)).is_some());
        assert_eq!(st.report().foreign, None);
    }

    #[test]
    fn a_restarted_target_ends_the_run() {
        let (mut st, _) = commanded();
        // A new process: its boot id differs, its seq starts again.
        let Event::Frame { mut frame, at_ns } = state(1, 0.0, Status::NO_COMMAND, 3 * PERIOD) else {
            unreachable!()
        };
        frame.boot = BOOT + 1;
        assert!(st.on_event(Event::Frame { frame, at_ns }).is_none());
        assert_eq!(st.after_cycle(st.deadline()), Some(ExitReason::TargetRestarted));
        st.stop(ExitReason::Signal);
        let j = st.report().to_json("loop");
        assert_eq!(
            (j["exit_reason"].as_str(), j["target_boot"].as_u64()),
            (Some("target_restarted"), Some(BOOT))
        );
        assert_eq!(j["target_boot_new"].as_u64(), Some(BOOT + 1));
        // The zero torque on the way out still names the target we ran against.
        assert_eq!(decode(&st.zero_command(0)).unwrap().boot, BOOT);
    }

    #[test]
    fn no_state_within_the_timeout_is_an_error_naming_the_link() {
        let mut st = machine(1.0);
        let give_up = st.begin_startup(10);
        assert!(st.check_startup(give_up - 1).is_ok());
        let e = st.check_startup(give_up).unwrap_err();
        assert!(matches!(e, Error::NoState { .. }));
        assert_eq!(e.to_string(), "no valid state from the target (test) within 5 s");
    }

    #[test]
    fn each_bad_option_is_named() {
        for (cfg, option) in [
            (
                LoopConfig {
                    duration: 0.0,
                    ..LoopConfig::default()
                },
                "duration",
            ),
            (
                LoopConfig {
                    duration: f64::NAN,
                    ..LoopConfig::default()
                },
                "duration",
            ),
            (
                LoopConfig {
                    phase_ns: 1_000_000,
                    ..LoopConfig::default()
                },
                "phase_us",
            ),
            (
                LoopConfig {
                    spin_ns: 2_000_000,
                    ..LoopConfig::default()
                },
                "spin_us",
            ),
            (
                LoopConfig {
                    stale_periods: 0,
                    ..LoopConfig::default()
                },
                "stale_periods",
            ),
            (
                LoopConfig {
                    watchdog_us: 2_000_000,
                    ..LoopConfig::default()
                },
                "watchdog_us",
            ),
            (
                LoopConfig {
                    startup_timeout_ns: 0,
                    ..LoopConfig::default()
                },
                "startup_timeout",
            ),
            (
                LoopConfig {
                    window: (8.0, 5.0),
                    ..LoopConfig::default()
                },
                "window",
            ),
            (
                LoopConfig {
                    period_ns: 2_000_000,
                    ..LoopConfig::default()
                },
                "period",
            ),
        ] {
            match LoopState::new(&cfg, "x") {
                Err(Error::Config { option: o, .. }) => assert_eq!(o.keyword(), option),
                Err(e) => panic!("{option}: wrong error {e}"),
                Ok(_) => panic!("{option}: accepted"),
            }
        }
    }
}
