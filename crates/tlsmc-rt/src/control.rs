//! The 1 kHz controller loop: absolute deadlines phase-locked to the target's state frames, one
//! controller step per received state (velocity from encoder positions, docs/model.md §6), a command back
//! every period, every step logged through a ring, zero torque on the way out.

use std::io::{self, BufWriter, Write};
use std::path::Path;
use std::sync::atomic::AtomicBool;
use std::thread::JoinHandle;

use nalgebra::Vector1;
use tlsmc_core::reference::Trajectory;
use tlsmc_core::scenario::{experiment, ControllerKind, JOINT1_CUTOFF_HZ, TS};
use tlsmc_core::sensor::{Sensor, SensorModel, PAPER_ENCODER_PPR};
use tlsmc_core::Controller;
use tlsmc_wire::{encode, CommandPayload, Frame, Payload, Status, FRAME_LEN};

use crate::clock::{now_ns, wait_until};
use crate::counters::DropCounters;
use crate::ring::{Consumer, Producer};
use crate::rtsys::{alloc_count, stopped};
use crate::stats::Histogram;
use crate::transport::{Event, Transport};

/// Columns of the sample log, one row per controller step.
pub const LOG_COLUMNS: [&str; LOG_WIDTH] = [
    "t",
    "state_seq",
    "cycle",
    "theta",
    "theta_dot",
    "theta_d",
    "e_deg",
    "tau_cmd",
    "tau_applied",
    "status",
    "arrival_vs_deadline_us",
    "rtt_us",
];
pub const LOG_WIDTH: usize = 12;

/// How the loop runs.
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
    /// Watchdog timeout sent with every command (µs).
    pub watchdog_us: u32,
    /// How long to wait for the target's first state (ns).
    pub startup_timeout_ns: u64,
    /// Window of the MA/RMS statistics (s), as docs/model.md §6.
    pub window: (f64, f64),
}

impl Default for LoopConfig {
    fn default() -> Self {
        Self {
            kind: ControllerKind::Proposed,
            duration: 10.0,
            period_ns: (TS * 1e9).round() as u64,
            phase_ns: 150_000,
            spin_ns: 400_000,
            stale_periods: 10,
            watchdog_us: 3000,
            startup_timeout_ns: 5_000_000_000,
            window: (5.0, 8.0),
        }
    }
}

/// Why the loop stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ExitReason {
    Duration,
    Signal,
    StaleTarget,
}

impl ExitReason {
    pub fn name(self) -> &'static str {
        match self {
            Self::Duration => "duration",
            Self::Signal => "signal",
            Self::StaleTarget => "stale_target",
        }
    }
}

/// What the loop measured; written as JSON.
#[derive(Clone, Debug)]
pub struct LoopReport {
    pub controller: &'static str,
    pub link: String,
    pub exit_reason: ExitReason,
    pub cycles: u64,
    pub steps: u64,
    pub missed_deadlines: u64,
    pub skipped_cycles: u64,
    pub cycles_without_state: u64,
    pub startup_discarded: u64,
    pub period_jitter_us: Histogram,
    pub wake_late_us: Histogram,
    pub rtt_us: Histogram,
    pub states_lost: u64,
    pub drops: DropCounters,
    pub watchdog_trips: u64,
    pub controller_errors: u64,
    pub commands_sent: u64,
    pub commands_not_sent: u64,
    pub zero_commands_attempted: u64,
    pub zero_commands_sent: u64,
    pub io_errors: u64,
    pub last_io_error: Option<String>,
    pub log_rows_pushed: u64,
    pub log_rows_dropped: u64,
    /// `None` when the process allocator does not count (see [`alloc_count`]).
    pub allocations_in_loop: Option<u64>,
    pub window: (f64, f64),
    pub window_samples: u64,
    pub ma_deg: f64,
    pub rms_deg: f64,
    pub last_tau: f64,
    pub rt: serde_json::Value,
}

impl LoopReport {
    pub fn to_json(&self, log_rows_written: Option<u64>) -> serde_json::Value {
        serde_json::json!({
            "role": "loop",
            "controller": self.controller,
            "link": self.link,
            "exit_reason": self.exit_reason.name(),
            "cycles": self.cycles,
            "steps": self.steps,
            "missed_deadlines": self.missed_deadlines,
            "skipped_cycles": self.skipped_cycles,
            "cycles_without_state": self.cycles_without_state,
            "startup_discarded": self.startup_discarded,
            "period_jitter_us": self.period_jitter_us.summary(),
            "wake_late_us": self.wake_late_us.summary(),
            "round_trip_us": self.rtt_us.summary(),
            "states_lost": self.states_lost,
            "dropped": self.drops.to_json(),
            "watchdog_trips": self.watchdog_trips,
            "controller_errors": self.controller_errors,
            "commands_sent": self.commands_sent,
            "commands_not_sent": self.commands_not_sent,
            "zero_commands_attempted": self.zero_commands_attempted,
            "zero_commands_sent": self.zero_commands_sent,
            "io_errors": self.io_errors,
            "last_io_error": self.last_io_error,
            "log": { "rows_pushed": self.log_rows_pushed, "rows_dropped": self.log_rows_dropped, "rows_written": log_rows_written },
            "allocations_in_loop": self.allocations_in_loop,
            "tracking": {
                "basis": "encoder position minus reference",
                "window_s": [self.window.0, self.window.1],
                "samples": self.window_samples,
                "ma_deg": if self.window_samples > 0 { Some(self.ma_deg) } else { None },
                "rms_deg": if self.window_samples > 0 { Some(self.rms_deg) } else { None },
            },
            "last_tau": self.last_tau,
            "realtime": self.rt,
        })
    }
}

fn command_frame(seq: u32, ack: u32, ack_delay_us: u32, tau: f64, watchdog_us: u32, buf: &mut [u8; FRAME_LEN]) -> bool {
    let mut c = CommandPayload {
        tau: [0.0; 6],
        watchdog_us,
    };
    c.tau[0] = tau;
    let f = Frame {
        seq,
        ack,
        ack_delay_us,
        timestamp_us: now_ns() / 1000,
        joints: 1,
        payload: Payload::Command(c),
    };
    encode(&f, buf).is_ok()
}

/// Per-step state of the loop (everything the handler of one state frame touches).
struct Stepper<'a> {
    cfg: &'a LoopConfig,
    ctrl: tlsmc_core::AnyController<1>,
    sensor: Sensor<1>,
    reference: tlsmc_core::reference::Sinusoid<1>,
    seq0: u32,
    last_seq: Option<u32>,
    last_theta: f64,
    last_ack: u32,
    cmd_sent_at: [u64; 256],
    tau: f64,
    watchdog_on: bool,
    sq_sum: f64,
    last_state_at_ns: u64,
    /// Steps in the run.
    limit: u64,
}

/// Runs the loop. `Err` only if the target never sent a valid state within the start-up timeout.
#[allow(clippy::too_many_lines)]
pub fn run_loop(
    cfg: &LoopConfig,
    link: &mut dyn Transport,
    stop: &AtomicBool,
    log: &mut Producer<LOG_WIDTH>,
    rt: serde_json::Value,
) -> Result<LoopReport, String> {
    let scenario = experiment();
    let ctrl = scenario.controllers.build(cfg.kind).map_err(|e| e.to_string())?;
    let ts = cfg.period_ns as f64 * 1e-9;
    if (ts - TS).abs() > 1e-12 {
        return Err(format!("period {ts} s: the joint-1 controllers are tuned for Ts = {TS} s"));
    }
    let sensor = Sensor::<1>::new(SensorModel::encoder(PAPER_ENCODER_PPR, JOINT1_CUTOFF_HZ), ts).map_err(|e| e.to_string())?;
    let mut rep = LoopReport {
        controller: cfg.kind.name(),
        link: link.describe(),
        exit_reason: ExitReason::Duration,
        cycles: 0,
        steps: 0,
        missed_deadlines: 0,
        skipped_cycles: 0,
        cycles_without_state: 0,
        startup_discarded: 0,
        period_jitter_us: Histogram::new(20_000),
        wake_late_us: Histogram::new(20_000),
        rtt_us: Histogram::new(20_000),
        states_lost: 0,
        drops: DropCounters::default(),
        watchdog_trips: 0,
        controller_errors: 0,
        commands_sent: 0,
        commands_not_sent: 0,
        zero_commands_attempted: 0,
        zero_commands_sent: 0,
        io_errors: 0,
        last_io_error: None,
        log_rows_pushed: 0,
        log_rows_dropped: 0,
        allocations_in_loop: None,
        window: cfg.window,
        window_samples: 0,
        ma_deg: 0.0,
        rms_deg: 0.0,
        last_tau: 0.0,
        rt,
    };
    let mut buf = [0u8; FRAME_LEN];
    let mut seq: u32 = 0;
    let mut next_seq = || {
        seq = seq.wrapping_add(1).max(1);
        seq
    };

    // Start-up: the first valid state fixes the phase of the deadline grid and t = 0.
    // States queued before the loop was ready are old: discard them, so that the deadline grid
    // locks onto the arrival time of a fresh one.
    while let Ok(Some(_)) = link.recv(None) {
        rep.startup_discarded += 1;
        if rep.startup_discarded > 100_000 {
            break;
        }
    }
    let startup_deadline = now_ns() + cfg.startup_timeout_ns;
    let (first, first_at) = loop {
        match link.recv(Some(startup_deadline)) {
            Ok(Some(Event::Frame { frame, at_ns })) => match frame.payload {
                Payload::State(_) if frame.joints == 1 => break (frame, at_ns),
                Payload::State(_) => rep.drops.joints_mismatch += 1,
                Payload::Command(_) => rep.drops.wrong_kind += 1,
            },
            Ok(Some(Event::Invalid(e))) => rep.drops.count(&e),
            Ok(Some(Event::WrongPeer(_))) => rep.drops.wrong_peer += 1,
            Ok(None) => {
                return Err(format!(
                    "no valid state from the target ({}) within {:.1} s",
                    link.describe(),
                    cfg.startup_timeout_ns as f64 * 1e-9
                ))
            }
            Err(e) => {
                rep.io_errors += 1;
                if now_ns() >= startup_deadline {
                    return Err(format!("no valid state from the target ({}): {e}", link.describe()));
                }
                crate::clock::sleep_until((now_ns() + cfg.period_ns).min(startup_deadline));
            }
        }
    };
    let n_steps = (cfg.duration / ts).round() as u64;
    let mut st = Stepper {
        cfg,
        ctrl,
        sensor,
        reference: scenario.reference,
        seq0: first.seq,
        last_seq: None,
        last_theta: 0.0,
        last_ack: 0,
        cmd_sent_at: [0; 256],
        tau: 0.0,
        watchdog_on: false,
        sq_sum: 0.0,
        last_state_at_ns: first_at,
        limit: n_steps,
    };
    let mut deadline = first_at + cfg.phase_ns;
    let mut prev_wake: Option<u64> = None;
    let mut no_state_run = 0u32;
    let counting = alloc_count::installed();
    let allocs_before = alloc_count::count();
    alloc_count::arm(true);
    let mut new_states = st.on_state(&first, first_at, deadline, rep.cycles + 1, &mut rep, log);

    loop {
        // Until just before the deadline: block for frames, each stepped as it arrives (so its
        // arrival time is exact); then spin to the deadline, still taking what comes.
        let spin_from = deadline.saturating_sub(cfg.spin_ns);
        loop {
            let now = now_ns();
            if now >= deadline {
                break;
            }
            let wait = if now < spin_from { Some(spin_from) } else { None };
            match link.recv(wait) {
                Ok(Some(ev)) => new_states += st.on_event(ev, deadline, rep.cycles + 1, &mut rep, log),
                Ok(None) => {
                    if wait.is_none() {
                        std::hint::spin_loop();
                    }
                }
                Err(e) => {
                    rep.io_errors += 1;
                    if rep.last_io_error.is_none() {
                        rep.last_io_error = Some(e.kind().to_string());
                    }
                    // A dead line must not become a busy loop.
                    crate::clock::sleep_until(spin_from.max(now));
                    break;
                }
            }
        }
        let wake = wait_until(deadline, 0);
        rep.cycles += 1;
        rep.wake_late_us.record((wake - deadline) as f64 / 1000.0);
        if let Some(p) = prev_wake {
            rep.period_jitter_us
                .record(((wake - p) as f64 - cfg.period_ns as f64).abs() / 1000.0);
        }
        prev_wake = Some(wake);

        if new_states > 0 {
            new_states = 0;
            no_state_run = 0;
            let ack = st.last_seq.unwrap_or(0);
            let s = next_seq();
            let ack_delay = ((now_ns().saturating_sub(st.last_state_at_ns)) / 1000) as u32;
            if command_frame(s, ack, ack_delay, st.tau, cfg.watchdog_us, &mut buf) {
                let t_send = now_ns();
                st.cmd_sent_at[(s % 256) as usize] = t_send;
                match link.send(&buf) {
                    Ok(true) => rep.commands_sent += 1,
                    Ok(false) => rep.commands_not_sent += 1,
                    Err(_) => {
                        rep.commands_not_sent += 1;
                        rep.io_errors += 1;
                    }
                }
                if now_ns() > deadline + cfg.period_ns - cfg.phase_ns.min(cfg.period_ns) {
                    rep.missed_deadlines += 1;
                }
            }
        } else {
            rep.cycles_without_state += 1;
            no_state_run += 1;
            if no_state_run >= cfg.stale_periods {
                rep.exit_reason = ExitReason::StaleTarget;
                break;
            }
        }
        if rep.steps >= n_steps {
            rep.exit_reason = ExitReason::Duration;
            break;
        }
        if stopped(stop) {
            rep.exit_reason = ExitReason::Signal;
            break;
        }
        deadline += cfg.period_ns;
        // Woken so late that whole periods went by: skip their deadlines rather than burst.
        let now = now_ns();
        while deadline + cfg.period_ns <= now {
            deadline += cfg.period_ns;
            rep.skipped_cycles += 1;
            rep.missed_deadlines += 1;
        }
    }
    alloc_count::arm(false);
    rep.allocations_in_loop = counting.then(|| alloc_count::count() - allocs_before);

    // Zero torque before leaving, sent a few times over a lossy link.
    for _ in 0..3 {
        let s = next_seq();
        if command_frame(s, st.last_seq.unwrap_or(0), 0, 0.0, cfg.watchdog_us, &mut buf) {
            rep.zero_commands_attempted += 1;
            if matches!(link.send(&buf), Ok(true)) {
                rep.zero_commands_sent += 1;
            }
        }
        crate::clock::sleep_until(now_ns() + 200_000);
    }
    rep.last_tau = 0.0;
    rep.log_rows_dropped = log.dropped();
    if rep.window_samples > 0 {
        rep.rms_deg = (st.sq_sum / rep.window_samples as f64).sqrt();
    }
    rep.drops.serial_skipped_bytes = link.skipped_bytes();
    Ok(rep)
}

impl Stepper<'_> {
    /// One received event: a state is stepped, anything else counted.
    fn on_event(&mut self, ev: Event, deadline: u64, cycle: u64, rep: &mut LoopReport, log: &mut Producer<LOG_WIDTH>) -> u32 {
        match ev {
            Event::Frame { frame, at_ns } => match frame.payload {
                Payload::State(_) if frame.joints == 1 => return self.on_state(&frame, at_ns, deadline, cycle, rep, log),
                Payload::State(_) => rep.drops.joints_mismatch += 1,
                Payload::Command(_) => rep.drops.wrong_kind += 1,
            },
            Event::Invalid(e) => rep.drops.count(&e),
            Event::WrongPeer(_) => rep.drops.wrong_peer += 1,
        }
        0
    }

    /// One received state: drop it if not newer, bridge a gap, step the controller, log the row.
    /// Returns 1 if the state was used.
    fn on_state(&mut self, f: &Frame, at: u64, deadline: u64, cycle: u64, rep: &mut LoopReport, log: &mut Producer<LOG_WIDTH>) -> u32 {
        let Payload::State(p) = f.payload else {
            return 0;
        };
        if rep.steps >= self.limit {
            // The run is complete; states still in flight are not part of it.
            return 0;
        }
        let ts = self.cfg.period_ns as f64 * 1e-9;
        let theta = p.theta[0];
        if let Some(last) = self.last_seq {
            let d = crate::clock::seq_delta(f.seq, last);
            if d <= 0 {
                rep.drops.stale += 1;
                return 0;
            }
            if d > 1 {
                rep.states_lost += d.unsigned_abs() - 1;
                // The velocity filter expects one position per period: give it the straight line
                // between the two it has for the samples that never came (a long gap restarts it).
                if d <= 1000 {
                    for i in 1..d {
                        let th = self.last_theta + (theta - self.last_theta) * i as f64 / d as f64;
                        self.sensor.from_position(&Vector1::new(th));
                    }
                } else {
                    self.sensor.reset();
                }
            }
        }
        let t = f64::from(f.seq.wrapping_sub(self.seq0)) * ts;
        let wd = p.status.contains(Status::WATCHDOG);
        if wd && !self.watchdog_on {
            rep.watchdog_trips += 1;
        }
        self.watchdog_on = wd;
        if wd {
            // The target did not apply what we sent; the TDE must know what it did apply.
            self.ctrl.set_applied_torque(&Vector1::new(p.tau[0]));
        }
        let y = self.sensor.from_position(&Vector1::new(theta));
        let r = self.reference.at(t);
        self.tau = if let Ok(v) = self.ctrl.step(t, &y, &r) {
            v[0]
        } else {
            // A refused step (non-finite input or output): a safe command, counted.
            rep.controller_errors += 1;
            0.0
        };
        let e_deg = (theta - r.theta[0]).to_degrees();
        let (lo, hi) = self.cfg.window;
        let slack = 1e-9 * (1.0 + hi.abs());
        if t >= lo - slack && t <= hi + slack {
            rep.window_samples += 1;
            rep.ma_deg = rep.ma_deg.max(e_deg.abs());
            self.sq_sum += e_deg * e_deg;
        }
        let mut rtt = f64::NAN;
        if f.ack != 0 && f.ack != self.last_ack {
            let sent = self.cmd_sent_at[(f.ack % 256) as usize];
            if sent != 0 && at > sent {
                rtt = (at - sent) as f64 / 1000.0 - f64::from(f.ack_delay_us);
                rep.rtt_us.record(rtt);
            }
            self.last_ack = f.ack;
        }
        let row = [
            t,
            f64::from(f.seq),
            cycle as f64,
            theta,
            y.theta_dot[0],
            r.theta[0],
            e_deg,
            self.tau,
            p.tau[0],
            f64::from(p.status.bits()),
            (at as f64 - deadline as f64) / 1000.0,
            rtt,
        ];
        if log.push(&row) {
            rep.log_rows_pushed += 1;
        }
        rep.steps += 1;
        self.last_seq = Some(f.seq);
        self.last_theta = theta;
        self.last_state_at_ns = at;
        1
    }
}

/// Starts the thread that drains the ring to a CSV file (header [`LOG_COLUMNS`]); it returns the rows written.
pub fn spawn_logger(mut rx: Consumer<LOG_WIDTH>, path: Option<&Path>) -> io::Result<JoinHandle<io::Result<u64>>> {
    let mut out: Option<BufWriter<std::fs::File>> = match path {
        Some(p) => {
            Some(BufWriter::new(std::fs::File::create(p).map_err(|e| {
                io::Error::new(e.kind(), format!("cannot create log {}: {e}", p.display()))
            })?))
        }
        None => None,
    };
    std::thread::Builder::new().name("tlsmc-log".into()).spawn(move || {
        if let Some(w) = out.as_mut() {
            writeln!(w, "{}", LOG_COLUMNS.join(","))?;
        }
        let mut rows = 0u64;
        loop {
            let gone = rx.producer_gone();
            let mut any = false;
            while let Some(row) = rx.pop() {
                any = true;
                rows += 1;
                if let Some(w) = out.as_mut() {
                    for (i, v) in row.iter().enumerate() {
                        if i > 0 {
                            w.write_all(b",")?;
                        }
                        if v.is_nan() {
                            // An empty field: no value this row (e.g. no new round trip).
                        } else if matches!(i, 1 | 2 | 9) {
                            write!(w, "{}", *v as u64)?;
                        } else {
                            write!(w, "{v}")?;
                        }
                    }
                    w.write_all(b"\n")?;
                }
            }
            if gone {
                break;
            }
            if !any {
                std::thread::sleep(std::time::Duration::from_millis(5));
            }
        }
        if let Some(w) = out.as_mut() {
            w.flush()?;
        }
        Ok(rows)
    })
}
