//! Sequence numbers and runs: 32-bit wrapping sequence numbers (0 reserved for "none", an `ack`
//! before any frame was seen), and the one rule by which a receiver takes or refuses a frame's
//! `(run, seq)` ([`SeqGate`] for states, [`RunGate`] for a target's commands; docs/protocol.md).

/// The largest sequence step accepted as "frames lost on the way": one second at 1 kHz. A larger
/// one is no loss burst but a confused or hostile peer; taken, it would lock out the real one.
pub const MAX_SEQ_JUMP: i64 = 1000;
/// Run ids a target remembers as ended, so their late frames are refused.
pub const RETIRED_RUNS: usize = 8;

/// How far sequence number `new` is ahead of `old`, modulo 2³² (negative: behind).
pub fn seq_delta(new: u32, old: u32) -> i64 {
    let d = new.wrapping_sub(old);
    if d < 0x8000_0000 {
        i64::from(d)
    } else {
        i64::from(d) - (1i64 << 32)
    }
}

/// The sequence number after `seq`, skipping the reserved 0.
pub const fn next_seq(seq: u32) -> u32 {
    match seq.wrapping_add(1) {
        0 => 1,
        s => s,
    }
}

/// Why a frame's `(run, seq)` is refused. Each is its own counter on the receiving side.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Refused {
    /// Not newer than the last accepted frame (duplicate or reordered).
    Stale,
    /// More than [`MAX_SEQ_JUMP`] ahead of the last accepted frame.
    SeqJump,
    /// From a run that has ended (a newer run took over).
    OldRun,
    /// From another run while the current one is still in control (its watchdog has not tripped).
    OtherRun,
}

/// One sender's sequence: the first frame is taken, then only a newer one no more than
/// [`MAX_SEQ_JUMP`] ahead.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SeqGate {
    last: Option<u32>,
}

impl SeqGate {
    /// The last accepted `seq`, if any.
    pub fn last(&self) -> Option<u32> {
        self.last
    }

    /// Takes `seq` (returning how many frames were lost before it, at most
    /// `MAX_SEQ_JUMP − 1`, the skipped 0 not counted) or refuses it; a refused frame leaves the gate as it was.
    pub fn admit(&mut self, seq: u32) -> Result<u32, Refused> {
        let lost = match self.last {
            None => 0,
            Some(last) => {
                let d = seq_delta(seq, last);
                if d <= 0 {
                    return Err(Refused::Stale);
                }
                if d > MAX_SEQ_JUMP {
                    return Err(Refused::SeqJump);
                }
                // Numbers skip 0 on wrapping: it is no lost frame.
                (d - 1) as u32 - u32::from(seq < last && seq != 0)
            }
        };
        self.last = Some(seq);
        Ok(lost)
    }
}

/// A command accepted by [`RunGate::admit`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Admitted {
    /// Commands of this run lost before this one.
    pub lost: u32,
    /// The first command of a run the target had not followed before.
    pub new_run: bool,
}

/// A target's rule for commands: it follows one run at a time. A command of a run it has not seen
/// starts that run, with a fresh sequence, if no run is in control (`idle`: none yet, or the
/// current one's watchdog has tripped); the run it replaces is retired and its late commands are
/// refused. A controller that starts while another is in control is refused, not obeyed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RunGate {
    run: Option<u32>,
    seq: SeqGate,
    retired: [Option<u32>; RETIRED_RUNS],
    next_retired: usize,
    runs: u64,
}

impl RunGate {
    /// The run being followed, if any.
    pub fn run(&self) -> Option<u32> {
        self.run
    }

    /// The last accepted command's `seq` (of the current run), if any.
    pub fn last_seq(&self) -> Option<u32> {
        self.seq.last()
    }

    /// Runs started so far.
    pub fn runs(&self) -> u64 {
        self.runs
    }

    /// Whether `run` is one of the last [`RETIRED_RUNS`] runs that ended.
    pub fn is_retired(&self, run: u32) -> bool {
        self.retired.contains(&Some(run))
    }

    /// Takes a command of `run` numbered `seq`, or refuses it (a refused command changes nothing).
    pub fn admit(&mut self, run: u32, seq: u32, idle: bool) -> Result<Admitted, Refused> {
        if self.run == Some(run) {
            return self.seq.admit(seq).map(|lost| Admitted { lost, new_run: false });
        }
        if self.is_retired(run) {
            return Err(Refused::OldRun);
        }
        if self.run.is_some() && !idle {
            return Err(Refused::OtherRun);
        }
        if let Some(old) = self.run {
            self.retired[self.next_retired] = Some(old);
            self.next_retired = (self.next_retired + 1) % RETIRED_RUNS;
        }
        self.run = Some(run);
        self.seq = SeqGate::default();
        self.runs += 1;
        let lost = self.seq.admit(seq)?;
        Ok(Admitted { lost, new_run: true })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sequence_numbers_wrap() {
        assert_eq!(seq_delta(5, 3), 2);
        assert_eq!(seq_delta(3, 5), -2);
        assert_eq!(seq_delta(1, u32::MAX), 2);
        assert_eq!(seq_delta(u32::MAX, 1), -2);
        assert_eq!(seq_delta(7, 7), 0);
        assert_eq!(seq_delta(0x8000_0000, 0), -(1i64 << 31));
        assert_eq!(seq_delta(0x7FFF_FFFF, 0), (1i64 << 31) - 1);
    }

    #[test]
    fn the_next_number_skips_zero() {
        assert_eq!(next_seq(0), 1);
        assert_eq!(next_seq(41), 42);
        assert_eq!(next_seq(u32::MAX), 1);
    }

    #[test]
    fn a_sequence_takes_newer_frames_within_the_jump_limit() {
        let mut g = SeqGate::default();
        assert_eq!(g.admit(u32::MAX - 1), Ok(0));
        assert_eq!(g.admit(2), Ok(2), "wrapping past 2^32 - 1 to 1: 0 is never sent");
        assert_eq!(g.admit(2), Err(Refused::Stale));
        assert_eq!(g.admit(1), Err(Refused::Stale));
        assert_eq!(g.admit(2 + 1001), Err(Refused::SeqJump));
        assert_eq!(g.admit(2 + 0x7FFF_FFFF), Err(Refused::SeqJump));
        assert_eq!(g.last(), Some(2), "a refused frame changes nothing");
        assert_eq!(g.admit(1002), Ok(999));
    }

    #[test]
    fn a_new_run_starts_only_when_none_is_in_control_and_old_ones_stay_out() {
        let mut g = RunGate::default();
        assert_eq!(g.admit(7, 500, true), Ok(Admitted { lost: 0, new_run: true }));
        assert_eq!(g.admit(7, 502, false), Ok(Admitted { lost: 1, new_run: false }));
        // Another controller while run 7 is in control: refused, run 7 untouched.
        assert_eq!(g.admit(8, 1, false), Err(Refused::OtherRun));
        assert_eq!((g.run(), g.last_seq()), (Some(7), Some(502)));
        // Run 7's watchdog tripped: run 8 starts at its own seq 1, though 1 < 502.
        assert_eq!(g.admit(8, 1, true), Ok(Admitted { lost: 0, new_run: true }));
        assert_eq!(g.admit(7, 503, true), Err(Refused::OldRun));
        assert_eq!(g.admit(8, 2, false), Ok(Admitted { lost: 0, new_run: false }));
        assert_eq!(g.runs(), 2);
        // The last RETIRED_RUNS runs are remembered, older ones forgotten.
        for r in 100..100 + RETIRED_RUNS as u32 {
            assert!(g.admit(r, 1, true).unwrap().new_run);
        }
        assert!(!g.is_retired(7));
        assert!(g.is_retired(8));
        assert_eq!(g.admit(8, 3, true), Err(Refused::OldRun));
    }
}
