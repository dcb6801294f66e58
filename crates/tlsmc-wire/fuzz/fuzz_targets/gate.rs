//! The sequence and run rules under arbitrary event streams: each 6-byte chunk is one frame as a
//! receiver meets it (a run out of 16, so old, current and new runs recur; whether the target is
//! idle; a sequence step). Every step is checked against the rules written once in
//! tests/gate_rules (jumps over 1000 refused, stale refused, a new run only when idle and from
//! its own seq, an ended run refused, a refused frame changing nothing).
#![no_main]

use libfuzzer_sys::fuzz_target;
use tlsmc_wire::{RunGate, SeqGate};

#[path = "../../tests/gate_rules/mod.rs"]
mod gate_rules;

fuzz_target!(|data: &[u8]| {
    let mut run_gate = RunGate::default();
    let mut seq_gate = SeqGate::default();
    let mut seqs = [0u32; 16];
    let mut state_seq = 0u32;
    for c in data.chunks_exact(6) {
        let run = usize::from(c[0] & 0x0F);
        let idle = c[0] & 0x10 != 0;
        let step = u32::from_le_bytes([c[2], c[3], c[4], c[5]]);
        // Most steps small (losses, reorders), the rest anything (wild jumps, wrap-around).
        let step = if c[1] & 0x80 == 0 { step % 4 } else { step };
        seqs[run] = seqs[run].wrapping_add(step);
        gate_rules::run_step(&mut run_gate, run as u32, seqs[run], idle);
        state_seq = state_seq.wrapping_add(step);
        gate_rules::seq_step(&mut seq_gate, state_seq);
    }
});
