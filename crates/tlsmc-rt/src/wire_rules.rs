//! The wire link's rules below the loop (docs/protocol.md): which received frame is a state of this
//! run's target, its sequence (stale, wild jumps, losses), the target's boot id, the check of each
//! state against the commands this run sent, round trips, watchdog edges, and the command frames.
//! The loop's own rules (crate::loop_state) see only the [`Sample`] made of a state and hand back a
//! torque, so another link (a robot that is the clock, a link over topics) feeds the loop the same
//! way, with its own rules and counters beside these.

use tlsmc_wire::{encode, next_seq, seq_delta, CommandPayload, Frame, Kind, Payload, SeqGate, StatePayload, Status, FRAME_LEN, MAX_JOINTS};

use crate::counters::{classify, plausible, Dropped};
use crate::report::{ExitReason, Foreign, LoopReport};
use crate::sample::Sample;
use crate::transport::Event;

/// Commands kept (by `seq`) to check what the target says it applied: more than a watchdog of
/// 1 s can hold one at 1 kHz (crate::options::WATCHDOG_US), so a command the target may
/// still apply is kept.
pub const SENT_KEPT: usize = 1024;

/// A command as sent, for round trips and for checking the states that acknowledge it.
#[derive(Clone, Copy, Debug, Default)]
struct SentCommand {
    seq: u32,
    at_ns: u64,
    tau: [f64; MAX_JOINTS],
}

/// A fresh run id: random (std's per-process random hash keys, no clock), never 0, which a state
/// uses for "no run".
fn fresh_run_id() -> u32 {
    use std::hash::BuildHasher;
    let h = std::collections::hash_map::RandomState::new().hash_one(0x746c_736d_u32);
    match (h ^ (h >> 32)) as u32 {
        0 => 1,
        r => r,
    }
}

/// One run's side of the wire: its id, the states' sequence and the commands it sent.
pub struct WireRules {
    /// This run's id, in every command; the target's states name the run they follow.
    run_id: u32,
    joints: u8,
    /// Sequence number of the last command sent.
    seq_out: u32,
    /// Sequence number of the first state (sample 0); `None` until it came.
    seq0: Option<u32>,
    /// The states' sequence rule (stale, wild jumps, losses).
    seq_in: SeqGate,
    last_seq: u32,
    last_ack: u32,
    /// The last [`SENT_KEPT`] commands by `seq % SENT_KEPT` (allocated once, in `new`).
    sent: Box<[SentCommand]>,
    /// This run has sent a command that ends it.
    end_sent: bool,
    /// The target's boot id, from its first state.
    boot: Option<u64>,
    watchdog_on: bool,
    /// The target has acknowledged one of this run's commands.
    commanded: bool,
}

impl WireRules {
    /// The rules of a fresh run (a new random run id) over `joints` joints.
    pub fn new(joints: u8) -> Self {
        Self {
            run_id: fresh_run_id(),
            joints,
            seq_out: 0,
            seq0: None,
            seq_in: SeqGate::default(),
            last_seq: 0,
            last_ack: 0,
            sent: vec![SentCommand::default(); SENT_KEPT].into_boxed_slice(),
            end_sent: false,
            boot: None,
            watchdog_on: false,
            commanded: false,
        }
    }

    /// This run's id (never 0).
    pub fn run_id(&self) -> u32 {
        self.run_id
    }

    /// One received event: the [`Sample`] of a state of this run's target, or `None` (the reason
    /// counted in `rep`, or a fault of the target noted as `rep.exit_reason`). `complete`: the run
    /// has all its steps, so a state is classified and counted, not taken.
    pub fn on_event(&mut self, ev: Event, rep: &mut LoopReport, complete: bool) -> Option<Sample> {
        let (f, at) = match classify(ev, Kind::State, self.joints) {
            Ok(x) => x,
            Err(why) => {
                rep.drops.note(why);
                return None;
            }
        };
        let Payload::State(p) = f.payload else {
            return None;
        };
        if complete {
            // States still in flight are not part of the run.
            return None;
        }
        if !plausible(&p, usize::from(self.joints)) {
            // Garbage that passed the CRC: nothing of it may reach the filter or the controller.
            rep.drops.note(Dropped::OutOfRange);
            return None;
        }
        if self.boot.is_some_and(|b| b != f.boot) {
            // Another process start: its plant began again, whatever its seq says. The run ends.
            rep.target_boot_new = Some(f.boot);
            rep.exit_reason = ExitReason::TargetRestarted;
            return None;
        }
        if rep.exit_reason.is_fault() {
            return None;
        }
        // Stale and wild jumps refused (one wild frame must not lock out the real target's).
        let lost = match self.seq_in.admit(f.seq) {
            Ok(lost) => lost,
            Err(why) => {
                rep.drops.note(why.into());
                return None;
            }
        };
        let seq0 = *self.seq0.get_or_insert(f.seq);
        if self.boot.is_none() {
            self.boot = Some(f.boot);
            rep.target_boot = Some(f.boot);
        }
        let wd = p.status.contains(Status::WATCHDOG);
        self.note_watchdog(f.run, wd, rep);
        rep.last_target_status = Some(p.status);
        if f.run == self.run_id {
            if let Some(why) = self.foreign(f.seq, f.ack, &p) {
                // Someone else's command acts under our run id: stop, do not step on it.
                rep.foreign = Some(why);
                rep.exit_reason = ExitReason::ForeignCommand;
                return None;
            }
        }
        let rtt_us = self.note_round_trip(&f, at, rep);
        self.last_seq = f.seq;
        Some(Sample {
            index: u64::from(f.seq.wrapping_sub(seq0)),
            lost,
            at_ns: at,
            seq: f.seq,
            theta: p.theta,
            theta_dot: p.theta_dot,
            tau: p.tau,
            status: p.status,
            // The target applied our command only if it names our run and one of our commands
            // (run 0 is none, another is another controller's; `applied` 0 is none, as before
            // our first command takes effect or while its watchdog ramps).
            ours: f.run == self.run_id && !wd && p.applied != 0 && !p.status.contains(Status::ENDED),
            rtt_us,
        })
    }

    /// Whether a state naming our run shows a command this run did not send (docs/protocol.md,
    /// "Checking the target"): an `ack` past the last one sent, an `applied` command not among
    /// those sent, an applied torque that is neither the command's nor its clamp towards zero, or
    /// the run ended without our END.
    fn foreign(&self, state_seq: u32, ack: u32, p: &StatePayload) -> Option<Foreign> {
        let last_sent = self.seq_out;
        let unsent = |s: u32| last_sent == 0 || seq_delta(s, last_sent) > 0;
        if ack != 0 && unsent(ack) {
            return Some(Foreign::AckUnsent { state_seq, ack, last_sent });
        }
        if p.status.contains(Status::ENDED) && !self.end_sent {
            return Some(Foreign::Ended { state_seq });
        }
        if p.applied == 0 {
            return None;
        }
        let cmd = self.sent[p.applied as usize % SENT_KEPT];
        if unsent(p.applied) || cmd.seq != p.applied {
            return Some(Foreign::AppliedUnsent {
                state_seq,
                applied: p.applied,
                last_sent,
            });
        }
        let limited = p.status.contains(Status::TORQUE_LIMITED);
        for j in 0..usize::from(self.joints).min(MAX_JOINTS) {
            let (sent, reported) = (cmd.tau[j], p.tau[j]);
            // The target applies the torque it got, or clamps it to its limit (TORQUE_LIMITED).
            let clamped = limited && sent.signum() == reported.signum() && reported.abs() < sent.abs();
            if reported != sent && !clamped {
                return Some(Foreign::Torque {
                    state_seq,
                    applied: p.applied,
                    joint: j as u8,
                    sent,
                    reported,
                });
            }
        }
        None
    }

    /// The round trip of a state that acknowledges a new command of ours (µs; NaN: none).
    fn note_round_trip(&mut self, f: &Frame, at: u64, rep: &mut LoopReport) -> f64 {
        let mut rtt = f64::NAN;
        if f.run == self.run_id && f.ack != 0 && f.ack != self.last_ack {
            let sent = self.sent[f.ack as usize % SENT_KEPT];
            if sent.seq == f.ack && at > sent.at_ns {
                rtt = (at - sent.at_ns) as f64 / 1000.0 - f64::from(f.ack_delay_us);
                rep.rtt_us.record(rtt);
            }
            self.last_ack = f.ack;
        }
        rtt
    }

    /// Counts a state with the target's watchdog on, and each rising edge of it: a trip once the
    /// target has applied a command of this run (a state named our run id), else one left from
    /// before it (start-up).
    fn note_watchdog(&mut self, run: u32, wd: bool, rep: &mut LoopReport) {
        self.commanded |= run == self.run_id;
        if wd {
            rep.watchdog_states += 1;
            if !self.watchdog_on {
                if self.commanded {
                    rep.watchdog_trips += 1;
                } else {
                    rep.watchdog_trips_startup += 1;
                }
            }
        }
        self.watchdog_on = wd;
    }

    /// The command frame for torques `tau` (one per joint), stamped `now` (ns), remembered by its
    /// `seq`. `end`: the run's last, with zero torque.
    pub fn command(&mut self, tau: &[f64], ack_delay_us: u32, now: u64, end: bool, watchdog_us: u32) -> [u8; FRAME_LEN] {
        self.seq_out = next_seq(self.seq_out);
        let mut c = CommandPayload {
            tau: [0.0; MAX_JOINTS],
            watchdog_us,
            end,
        };
        // A refused step sends 0 (crate::loop_state), so τ is finite here; the guard keeps it
        // encodable whatever happens. An END carries none.
        for (out, &t) in c.tau.iter_mut().zip(tau).take(usize::from(self.joints)) {
            *out = if t.is_finite() && !end { t } else { 0.0 };
        }
        self.end_sent |= end;
        self.sent[self.seq_out as usize % SENT_KEPT] = SentCommand {
            seq: self.seq_out,
            at_ns: now,
            tau: c.tau,
        };
        let f = Frame {
            seq: self.seq_out,
            ack: if self.seq0.is_some() { self.last_seq } else { 0 },
            ack_delay_us,
            timestamp_us: now / 1000,
            run: self.run_id,
            boot: self.boot.unwrap_or(0),
            joints: self.joints,
            payload: Payload::Command(c),
        };
        let mut buf = [0u8; FRAME_LEN];
        // Cannot fail: a joint count in range, finite values, a run id (never 0), an END without torque.
        let _ = encode(&f, &mut buf);
        buf
    }
}
