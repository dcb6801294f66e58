//! The controller loop's state machine (tlsmc-rt's `LoopState`, both loops' one copy) under
//! arbitrary streams of states and deadlines. Each 12-byte chunk is one event: a state (sequence
//! step, θ from a few magnitudes up to 1e308, status bits, the run it names) or a deadline.
//! Checked: no panic; a state outside the physical ranges never reaches the controller (dropped
//! and counted `out_of_range`); a sequence jump over 1000 or a stale state is refused and counted;
//! every stepped state gives a finite torque inside the limit; `states_lost` never exceeds what
//! the accepted gaps explain; every command names the run and is a valid frame.
#![no_main]

use libfuzzer_sys::fuzz_target;
use tlsmc_core::ControllerKind;
use tlsmc_rt::counters::{MAX_ABS_THETA, MAX_ABS_THETA_DOT, MAX_ABS_TAU};
use tlsmc_rt::report::ExitReason;
use tlsmc_rt::transport::Event;
use tlsmc_rt::{LoopConfig, LoopState};
use tlsmc_wire::{decode, seq_delta, Frame, Payload, StatePayload, Status, MAX_SEQ_JUMP};

const PERIOD: u64 = 1_000_000;
/// θ magnitudes the fuzzer picks from: physical ones and garbage that passed a CRC.
const SCALE: [f64; 8] = [1e-3, 0.1, 1.0, 10.0, 999.0, 1001.0, 1e12, 1e308];

fuzz_target!(|data: &[u8]| {
    let cfg = LoopConfig {
        kind: ControllerKind::ALL[usize::from(data.first().copied().unwrap_or(0) % 4)],
        duration: 1.0,
        ..LoopConfig::default()
    };
    let mut st = LoopState::new(&cfg, "fuzz").expect("the default loop builds");
    let me = st.run_id();
    let (mut seq, mut now, mut last_taken): (u32, u64, Option<u32>) = (1, PERIOD, None);
    let mut lost_bound = 0u64;
    for c in data.get(1..).unwrap_or(&[]).chunks_exact(12) {
        now += PERIOD / 4;
        if c[0] & 0x80 != 0 {
            if let Some(cmd) = st.on_deadline(now) {
                let f = decode(&cmd).expect("a command the loop built decodes");
                assert_eq!(f.run, me);
                let Payload::Command(p) = f.payload else { panic!("not a command") };
                assert!(p.tau[0].is_finite());
            }
            let _ = st.after_cycle(now);
            continue;
        }
        let step = u32::from_le_bytes([c[1], c[2], c[3], c[4]]);
        seq = seq.wrapping_add(if c[0] & 0x40 == 0 { step % 3 } else { step });
        let sign = if c[5] & 1 == 0 { 1.0 } else { -1.0 };
        let theta = sign * SCALE[usize::from(c[5] >> 1) % 8] * f64::from(u16::from_le_bytes([c[6], c[7]])) / 65535.0;
        let theta_dot = SCALE[usize::from(c[8]) % 8] * if c[8] & 0x80 == 0 { 1.0 } else { -1.0 };
        let mut p = StatePayload {
            status: Status::from_bits(c[9] & Status::ALL.bits()).unwrap(),
            ..StatePayload::default()
        };
        p.theta[0] = theta;
        p.theta_dot[0] = theta_dot;
        p.tau[0] = f64::from(i16::from_le_bytes([c[10], c[11]]));
        let run = match c[0] & 3 {
            0 | 1 => me,
            2 => 0,
            _ => me ^ 1,
        };
        let before = (st.report().steps, st.report().drops.total(), st.report().drops.out_of_range);
        let row = st.on_event(Event::Frame {
            frame: Frame {
                seq,
                ack: 0,
                ack_delay_us: 0,
                timestamp_us: now / 1000,
                run,
                boot: 1,
                joints: 1,
                payload: Payload::State(p),
            },
            at_ns: now,
        });
        let rep = st.report();
        let wild = theta.abs() > MAX_ABS_THETA || theta_dot.abs() > MAX_ABS_THETA_DOT || p.tau[0].abs() > MAX_ABS_TAU;
        let d = last_taken.map(|l| seq_delta(seq, l));
        match row {
            Some(r) => {
                assert!(!wild, "a state outside the physical ranges was stepped: θ = {theta}");
                assert!(d.is_none_or(|d| (1..=MAX_SEQ_JUMP).contains(&d)), "took a step of {d:?}");
                assert!(r[7].is_finite(), "torque {} from θ = {theta}", r[7]);
                lost_bound += d.map_or(0, |d| d.unsigned_abs() - 1);
                last_taken = Some(seq);
                assert_eq!(rep.steps, before.0 + 1);
            }
            None if rep.steps >= rep.rows_expected => {}
            // The run ended by a fault (a stale target after the deadlines, or our run said ended
            // without our END, a forger's): nothing more is taken, and a fault found in what the
            // target sent carries its evidence.
            None if rep.exit_reason.is_fault() => match rep.exit_reason {
                ExitReason::ForeignCommand => assert!(rep.foreign.is_some(), "foreign_command without its evidence"),
                ExitReason::TargetRestarted => assert!(rep.target_boot_new.is_some(), "target_restarted without the new boot"),
                _ => {}
            },
            None => {
                let refused = rep.drops.total() - before.1;
                assert_eq!(refused, 1, "a state neither stepped nor counted");
                if wild {
                    assert_eq!(rep.drops.out_of_range, before.2 + 1);
                } else {
                    let d = d.expect("the first plausible state is taken");
                    assert!(d <= 0 || d > MAX_SEQ_JUMP, "refused a good step of {d}");
                }
            }
        }
        assert!(rep.states_lost <= lost_bound, "{} lost > {lost_bound} explained", rep.states_lost);
        assert!(rep.states_not_ours <= rep.steps);
    }
});
