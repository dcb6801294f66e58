//! The sequence and run rules as checked properties, shared by the property tests
//! (tests/properties.rs) and the `gate` fuzz target (fuzz/fuzz_targets/gate.rs): one definition.

use tlsmc_wire::{seq_delta, Refused, RunGate, SeqGate, MAX_SEQ_JUMP};

/// Admits `seq` to `g` and asserts the sequence rule: a taken frame is newer by at most
/// [`MAX_SEQ_JUMP`] and reports the frames between as lost; a refused one changes nothing.
pub fn seq_step(g: &mut SeqGate, seq: u32) {
    let before = *g;
    match (g.admit(seq), before.last()) {
        (Ok(lost), None) => assert_eq!(lost, 0),
        (Ok(lost), Some(last)) => {
            let d = seq_delta(seq, last);
            assert!((1..=MAX_SEQ_JUMP).contains(&d), "took a step of {d}");
            assert_eq!(i64::from(lost), d - 1 - i64::from(seq < last && seq != 0));
            assert_eq!(g.last(), Some(seq));
        }
        (Err(why), last) => {
            let d = seq_delta(seq, last.expect("the first frame is always taken"));
            assert_eq!(why, if d <= 0 { Refused::Stale } else { Refused::SeqJump });
            assert!(d <= 0 || d > MAX_SEQ_JUMP);
            assert_eq!(*g, before, "a refused frame changed the gate");
        }
    }
}

/// Admits a command of `run` numbered `seq` to `g` (`idle`: no run in control) and asserts the
/// run rule: a run's frames follow the sequence rule; a run never seen starts, with a fresh
/// sequence, only when idle; the run it replaced is refused from then on; an ended run's frames
/// are refused; a refused command changes nothing.
pub fn run_step(g: &mut RunGate, run: u32, seq: u32, idle: bool) {
    let before = *g;
    let got = g.admit(run, seq, idle);
    if before.run() == Some(run) {
        let mut s = SeqGate::default();
        if let Some(last) = before.last_seq() {
            s.admit(last).unwrap();
        }
        let want = s.admit(seq);
        assert_eq!(got.map(|a| a.lost), want);
        assert!(got.map_or(true, |a| !a.new_run));
    } else if before.is_retired(run) {
        assert_eq!(got, Err(Refused::OldRun));
    } else if before.run().is_some() && !idle {
        assert_eq!(got, Err(Refused::OtherRun));
    } else {
        let a = got.expect("a new run is taken when none is in control");
        assert!(a.new_run && a.lost == 0);
        assert_eq!(g.runs(), before.runs() + 1);
        if let Some(old) = before.run() {
            assert!(g.is_retired(old), "the replaced run {old} is not retired");
            assert_eq!(g.clone().admit(old, seq.wrapping_add(1), true), Err(Refused::OldRun));
        }
    }
    match got {
        Ok(_) => assert_eq!((g.run(), g.last_seq()), (Some(run), Some(seq))),
        Err(_) => assert_eq!(*g, before, "a refused command changed the gate"),
    }
}
