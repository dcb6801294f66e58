//! What a controller loop measured and why it stopped: one struct and one JSON shape for the Rust
//! loop and the Python bridge alike (`role` says which).

use tlsmc_wire::Status;

use tlsmc_wire::MAX_JOINTS;

use crate::counters::{DropCounters, IoErrors};
use crate::stats::Histogram;

/// Exit status of a run that ended by its duration or a signal while the target did not apply
/// our commands ([`LoopReport::in_control`] false).
pub const EXIT_NOT_IN_CONTROL: u8 = 4;

/// Why the loop stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ExitReason {
    Duration,
    Signal,
    StaleTarget,
    /// A state of our run acknowledged, applied or ended with a command this run never sent:
    /// someone else drives the plant under our run id (docs/protocol.md, "Checking the target").
    ForeignCommand,
    /// The target's `boot` changed: it restarted (its plant from its start) under the run.
    TargetRestarted,
    /// The link stopped the run for a reason of its own (a robot's limit, its connection lost):
    /// [`LoopReport::link_stop`] says which.
    LinkStop,
}

impl ExitReason {
    pub const ALL: [Self; 6] = [
        Self::Duration,
        Self::Signal,
        Self::StaleTarget,
        Self::ForeignCommand,
        Self::TargetRestarted,
        Self::LinkStop,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Self::Duration => "duration",
            Self::Signal => "signal",
            Self::StaleTarget => "stale_target",
            Self::ForeignCommand => "foreign_command",
            Self::TargetRestarted => "target_restarted",
            Self::LinkStop => "link_stop",
        }
    }

    /// A reason the loop finds by itself in what the target sends (the run ends at once).
    pub fn is_fault(self) -> bool {
        matches!(
            self,
            Self::StaleTarget | Self::ForeignCommand | Self::TargetRestarted | Self::LinkStop
        )
    }

    /// The process exit status of the CLIs for a run that ended this way (0: see
    /// [`LoopReport::in_control`]).
    pub fn exit_status(self) -> u8 {
        match self {
            Self::Duration | Self::Signal => 0,
            Self::StaleTarget => 3,
            Self::ForeignCommand => 5,
            Self::TargetRestarted => 6,
            // 7 is a lost output (crate::outputs::EXIT_OUTPUT_FAILED).
            Self::LinkStop => 8,
        }
    }
}

/// What showed that a state answered a command this run did not send (the report's `foreign_command`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Foreign {
    /// The state acknowledges `ack`, and the last command sent was `last_sent`.
    AckUnsent { state_seq: u32, ack: u32, last_sent: u32 },
    /// The state says the torque of command `applied` is applied, which this run did not send
    /// (or not in the last [`crate::wire_rules::SENT_KEPT`]).
    AppliedUnsent { state_seq: u32, applied: u32, last_sent: u32 },
    /// Joint `joint`'s applied torque is not the one command `applied` carried (nor its clamp).
    Torque {
        state_seq: u32,
        applied: u32,
        joint: u8,
        sent: f64,
        reported: f64,
    },
    /// The state says our run ended (`ENDED`), and this run sent no END.
    Ended { state_seq: u32 },
}

impl Foreign {
    /// The evidence by name, and `what`: the same words both CLIs print.
    pub fn to_json(&self) -> serde_json::Value {
        let mut j = self.fields();
        j["what"] = self.describe().into();
        j
    }

    fn fields(&self) -> serde_json::Value {
        match *self {
            Self::AckUnsent { state_seq, ack, last_sent } => serde_json::json!({
                "rule": "ack_unsent", "state_seq": state_seq, "ack": ack, "last_sent": last_sent,
            }),
            Self::AppliedUnsent {
                state_seq,
                applied,
                last_sent,
            } => serde_json::json!({
                "rule": "applied_unsent", "state_seq": state_seq, "applied": applied, "last_sent": last_sent,
            }),
            Self::Torque {
                state_seq,
                applied,
                joint,
                sent,
                reported,
            } => serde_json::json!({
                "rule": "torque", "state_seq": state_seq, "applied": applied, "joint": joint,
                "sent": sent, "reported": reported,
            }),
            Self::Ended { state_seq } => serde_json::json!({"rule": "ended_unsent", "state_seq": state_seq}),
        }
    }

    /// One line for stderr.
    pub fn describe(&self) -> String {
        match *self {
            Self::AckUnsent { state_seq, ack, last_sent } => {
                format!("state {state_seq} acknowledges command {ack} of our run, and the last we sent is {last_sent}")
            }
            Self::AppliedUnsent {
                state_seq,
                applied,
                last_sent,
            } => format!("state {state_seq} applies command {applied} of our run, which we did not send (last sent {last_sent})"),
            Self::Torque {
                state_seq,
                applied,
                joint,
                sent,
                reported,
            } => format!("state {state_seq} applies {reported} N·m on joint {joint} for command {applied}, which carried {sent} N·m"),
            Self::Ended { state_seq } => format!("state {state_seq} says our run ended, and we sent no END"),
        }
    }
}

/// Names of the status bits set in `s`, in bit order (docs/protocol.md).
pub fn status_names(s: Status) -> Vec<&'static str> {
    [
        (Status::WATCHDOG, "watchdog"),
        (Status::TORQUE_LIMITED, "torque_limited"),
        (Status::NO_COMMAND, "no_command"),
        (Status::DROPPED, "dropped"),
        (Status::ENDED, "ended"),
    ]
    .into_iter()
    .filter(|(bit, _)| s.contains(*bit))
    .map(|(_, name)| name)
    .collect()
}

/// Largest fraction of the steps during which the target may not follow our run (its watchdog
/// on, or its states naming no run or another: it did not apply our commands) for a run to count
/// as in control; above it the CLIs exit 4.
pub const MAX_WATCHDOG_FRACTION: f64 = 0.05;

/// Why the tracking statistics will be missing or partial for a run of `duration` s with the
/// MA/RMS `window` (s), if they will: printed at the start of the run and kept in the report.
pub fn window_warning(duration: f64, window: (f64, f64)) -> Option<String> {
    // The last sample is at duration − Ts.
    let last = duration - tlsmc_core::scenario::TS;
    let slack = 1e-9 * (1.0 + window.1.abs());
    let (lo, hi) = window;
    if last < lo - slack {
        Some(format!(
            "the run ({duration} s) ends before the tracking window ({lo}–{hi} s) starts: no MA/RMS \
             (a longer --duration, or --window START,END inside the run)"
        ))
    } else if last < hi - slack {
        Some(format!(
            "the run ({duration} s) ends inside the tracking window ({lo}–{hi} s): MA/RMS cover {lo}–{last} s only"
        ))
    } else {
        None
    }
}

/// What the loop measured; written as JSON by [`LoopReport::to_json`].
#[derive(Clone, Debug)]
pub struct LoopReport {
    pub controller: &'static str,
    /// The controller's parameters as run, `{name: value}` (`null`: an optional bound that is off).
    pub controller_params: serde_json::Value,
    /// This run's id, in every command it sent (docs/protocol.md).
    pub run_id: u32,
    pub link: String,
    pub exit_reason: ExitReason,
    pub cycles: u64,
    pub steps: u64,
    pub missed_deadlines: u64,
    pub skipped_cycles: u64,
    /// Times the deadline grid was moved earlier to a state that arrived more than half a period
    /// before it was expected (the grid lagged the target's: crate::loop_state::LoopState::on_event).
    pub grid_relocks: u64,
    pub cycles_without_state: u64,
    pub startup_discarded: u64,
    pub period_jitter_us: Histogram,
    pub wake_late_us: Histogram,
    pub rtt_us: Histogram,
    pub states_lost: u64,
    pub drops: DropCounters,
    /// Rising edges of the target's watchdog after it applied a command of this run.
    pub watchdog_trips: u64,
    /// Rising edges seen before the target applied any command of this run (a watchdog left
    /// tripped by an earlier run): not a fault of this one.
    pub watchdog_trips_startup: u64,
    /// Valid states received while the target reported its watchdog (our commands not applied).
    pub watchdog_states: u64,
    /// Valid states that did not name our run (the target followed no run or another one, or
    /// its watchdog was on): our command was not what it applied.
    pub states_not_ours: u64,
    /// The status of the last state the target sent (its watchdog, limit, no-command bits).
    pub last_target_status: Option<Status>,
    /// The target's boot id, from its first state.
    pub target_boot: Option<u64>,
    /// The boot id of a state that named another (a restart; the run ended on it).
    pub target_boot_new: Option<u64>,
    /// Why the run ended as [`ExitReason::ForeignCommand`].
    pub foreign: Option<Foreign>,
    pub controller_errors: u64,
    pub commands_sent: u64,
    pub commands_not_sent: u64,
    pub zero_commands_attempted: u64,
    pub zero_commands_sent: u64,
    pub io: IoErrors,
    /// Rows the run would have at its full duration (one per step).
    pub rows_expected: u64,
    /// Rows the sample log could not take.
    pub log_rows_dropped: u64,
    /// Rows the log writer wrote, when there is one.
    pub log_rows_written: Option<u64>,
    /// `None` when the process allocator does not count (see [`crate::rtsys::alloc_count`]).
    pub allocations_in_loop: Option<u64>,
    pub window: (f64, f64),
    /// Run length (s), for the window warning.
    pub duration: f64,
    /// Names of the controller's adapted gains (the log's `gain1`… in order).
    pub gain_names: &'static [&'static str],
    /// Joints of the run.
    pub joints: usize,
    pub window_samples: u64,
    /// Largest in-window |e| over every joint (deg).
    pub ma_deg: f64,
    /// Sum of the squared in-window errors over every joint (deg²); the RMS is derived from it
    /// when the report is read ([`LoopReport::rms_deg`]), not at every sample.
    pub sq_sum_deg2: f64,
    /// [`ma_deg`](Self::ma_deg) per joint (entries past `joints` unused).
    pub ma_deg_joint: [f64; MAX_JOINTS],
    /// [`sq_sum_deg2`](Self::sq_sum_deg2) per joint.
    pub sq_sum_deg2_joint: [f64; MAX_JOINTS],
    /// Torques of the last command the link took, if any (entries past `joints` zero).
    pub last_tau: Option<[f64; MAX_JOINTS]>,
    /// The start move as run: planned again from the measured position at the first sample, or
    /// the file's (with why); `null` without one.
    pub start_move: serde_json::Value,
    /// Why the link stopped the run ([`ExitReason::LinkStop`]): `{rule, what}`; `null` otherwise.
    pub link_stop: serde_json::Value,
    /// The scenario run (its name), `null` for the experiment without `--scenario`.
    pub scenario: serde_json::Value,
    /// What the OS granted (SCHED_FIFO, locked memory), as [`crate::rtsys::RtStatus::to_json`].
    pub rt: serde_json::Value,
}

impl LoopReport {
    /// RMS tracking error over the window's samples so far, over every joint (deg; 0 before the
    /// window).
    pub fn rms_deg(&self) -> f64 {
        if self.window_samples == 0 {
            0.0
        } else {
            (self.sq_sum_deg2 / (self.window_samples as f64 * self.joints as f64)).sqrt()
        }
    }

    /// RMS tracking error of joint `j` over the window's samples so far (deg).
    pub fn rms_deg_joint(&self, j: usize) -> f64 {
        if self.window_samples == 0 {
            0.0
        } else {
            (self.sq_sum_deg2_joint[j] / self.window_samples as f64).sqrt()
        }
    }

    /// One sample's errors `e_deg` (one per joint) at `t`: counted if inside the window
    /// (docs/model.md §6).
    pub fn note_tracking(&mut self, t: f64, e_deg: &[f64]) {
        let (lo, hi) = self.window;
        let slack = 1e-9 * (1.0 + hi.abs());
        if t >= lo - slack && t <= hi + slack {
            self.window_samples += 1;
            for (j, &e) in e_deg.iter().enumerate() {
                self.ma_deg = self.ma_deg.max(e.abs());
                self.sq_sum_deg2 += e * e;
                self.ma_deg_joint[j] = self.ma_deg_joint[j].max(e.abs());
                self.sq_sum_deg2_joint[j] += e * e;
            }
        }
    }

    /// The report of a fresh run over `joints` joints of `controller` with the parameters
    /// `controller_params`, for `duration` s with the tracking `window`.
    pub fn new(
        controller: &'static str,
        controller_params: serde_json::Value,
        (duration, window): (f64, (f64, f64)),
        joints: usize,
        link: String,
        rows_expected: u64,
        gain_names: &'static [&'static str],
    ) -> Self {
        Self {
            controller,
            controller_params,
            run_id: 0,
            link,
            exit_reason: ExitReason::Duration,
            cycles: 0,
            steps: 0,
            missed_deadlines: 0,
            skipped_cycles: 0,
            grid_relocks: 0,
            cycles_without_state: 0,
            startup_discarded: 0,
            period_jitter_us: Histogram::new(20_000),
            wake_late_us: Histogram::new(20_000),
            rtt_us: Histogram::new(20_000),
            states_lost: 0,
            drops: DropCounters::default(),
            watchdog_trips: 0,
            watchdog_trips_startup: 0,
            watchdog_states: 0,
            states_not_ours: 0,
            last_target_status: None,
            target_boot: None,
            target_boot_new: None,
            foreign: None,
            controller_errors: 0,
            commands_sent: 0,
            commands_not_sent: 0,
            zero_commands_attempted: 0,
            zero_commands_sent: 0,
            io: IoErrors::default(),
            rows_expected,
            log_rows_dropped: 0,
            log_rows_written: None,
            allocations_in_loop: None,
            window,
            duration,
            gain_names,
            joints,
            window_samples: 0,
            ma_deg: 0.0,
            sq_sum_deg2: 0.0,
            ma_deg_joint: [0.0; MAX_JOINTS],
            sq_sum_deg2_joint: [0.0; MAX_JOINTS],
            last_tau: None,
            start_move: serde_json::Value::Null,
            link_stop: serde_json::Value::Null,
            scenario: serde_json::Value::Null,
            rt: serde_json::Value::Null,
        }
    }

    /// Whether the target applied our commands for all but at most [`MAX_WATCHDOG_FRACTION`] of
    /// the steps (a run whose commands the target dropped, or ignored for another run's, is not
    /// a success).
    pub fn in_control(&self) -> bool {
        self.states_not_ours as f64 <= MAX_WATCHDOG_FRACTION * self.steps as f64
    }

    /// The JSON report; `role` is `"loop"` (tlsmc-rt) or `"bridge"` (Python).
    pub fn to_json(&self, role: &str) -> serde_json::Value {
        let tracked = self.window_samples > 0;
        let n = self.joints.clamp(1, MAX_JOINTS);
        // One joint: a number, as before there were more; more: one per joint.
        let last_tau = self.last_tau.map(|t| {
            if n == 1 {
                serde_json::json!(t[0])
            } else {
                serde_json::json!(&t[..n])
            }
        });
        let per_joint = tracked.then(|| {
            serde_json::json!({
                "ma_deg": &self.ma_deg_joint[..n],
                "rms_deg": (0..n).map(|j| self.rms_deg_joint(j)).collect::<Vec<_>>(),
            })
        });
        serde_json::json!({
            "role": role,
            "scenario": self.scenario,
            "joints": n,
            "controller": self.controller,
            "controller_params": self.controller_params,
            "run_id": self.run_id,
            "link": self.link,
            "exit_reason": self.exit_reason.name(),
            "cycles": self.cycles,
            "steps": self.steps,
            "missed_deadlines": self.missed_deadlines,
            "skipped_cycles": self.skipped_cycles,
            "grid_relocks": self.grid_relocks,
            "cycles_without_state": self.cycles_without_state,
            "startup_discarded": self.startup_discarded,
            "period_jitter_us": self.period_jitter_us.summary(),
            "wake_late_us": self.wake_late_us.summary(),
            "round_trip_us": self.rtt_us.summary(),
            "states_lost": self.states_lost,
            "dropped": self.drops.to_json(),
            "watchdog_trips": self.watchdog_trips,
            "watchdog_trips_startup": self.watchdog_trips_startup,
            "watchdog_states": self.watchdog_states,
            "states_not_ours": self.states_not_ours,
            "in_control": self.in_control(),
            "in_control_rule": format!(
                "the target following our run (its run id ours, its watchdog off) in all but at most {} % of the steps",
                MAX_WATCHDOG_FRACTION * 100.0
            ),
            "target_last_status": self.last_target_status.map(|s| serde_json::json!({
                "bits": s.bits(),
                "names": status_names(s),
            })),
            "target_boot": self.target_boot,
            "target_boot_new": self.target_boot_new,
            "foreign_command": self.foreign.map(|f| f.to_json()),
            "link_stop": self.link_stop,
            "start_move": self.start_move,
            "controller_errors": self.controller_errors,
            "commands_sent": self.commands_sent,
            "commands_not_sent": self.commands_not_sent,
            "zero_commands_attempted": self.zero_commands_attempted,
            "zero_commands_sent": self.zero_commands_sent,
            "io_errors": self.io.count,
            "first_io_error": self.io.first_kind_name(),
            "log": {
                "rows_expected": self.rows_expected,
                "rows_pushed": self.steps - self.log_rows_dropped.min(self.steps),
                "rows_dropped": self.log_rows_dropped,
                "rows_written": self.log_rows_written,
                "gains": self.gain_names,
            },
            "allocations_in_loop": self.allocations_in_loop,
            "tracking": {
                "basis": "encoder position minus reference",
                "window_s": [self.window.0, self.window.1],
                "samples": self.window_samples,
                "ma_deg": tracked.then_some(self.ma_deg),
                "rms_deg": tracked.then_some(self.rms_deg()),
                "per_joint": per_joint,
                "overall": "MA: the largest |e| of any joint; RMS: over every joint's samples",
                "warning": window_warning(self.duration, self.window),
            },
            "last_tau": last_tau,
            "realtime": self.rt,
        })
    }
}
