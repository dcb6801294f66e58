//! Property tests of the codec: encode/decode round-trips, and no byte string makes decode panic
//! or hand back a frame whose CRC does not check.

use proptest::prelude::*;
use tlsmc_wire::{
    crc32, decode, encode, CommandPayload, DecodeError, Frame, Payload, StatePayload, Status, StreamDecoder, CRC_OFFSET, FRAME_LEN,
    MAX_JOINTS,
};

fn finite() -> impl Strategy<Value = f64> {
    prop_oneof![
        -1e6f64..1e6,
        any::<f64>().prop_filter("finite", |x| x.is_finite()),
        Just(0.0),
        Just(-0.0),
        Just(f64::MIN_POSITIVE),
        Just(f64::MAX),
    ]
}

fn joints_vec(n: usize) -> impl Strategy<Value = [f64; MAX_JOINTS]> {
    proptest::collection::vec(finite(), n).prop_map(move |v| {
        let mut a = [0.0; MAX_JOINTS];
        a[..v.len()].copy_from_slice(&v);
        a
    })
}

fn frame() -> impl Strategy<Value = Frame> {
    (
        1usize..=MAX_JOINTS,
        any::<u32>(),
        any::<u32>(),
        any::<u32>(),
        any::<u64>(),
        any::<bool>(),
        any::<u32>(),
        any::<u64>(),
    )
        .prop_flat_map(|(n, seq, ack, ack_delay_us, timestamp_us, is_state, run, boot)| {
            let payload = if is_state {
                (joints_vec(n), joints_vec(n), joints_vec(n), any::<u32>(), 0u8..=Status::ALL.bits())
                    .prop_map(|(theta, theta_dot, tau, applied, bits)| {
                        Payload::State(StatePayload {
                            theta,
                            theta_dot,
                            tau,
                            applied,
                            status: Status::from_bits(bits).unwrap(),
                        })
                    })
                    .boxed()
            } else {
                // A command's own rules: a run id, and an END with zero torque.
                (joints_vec(n), any::<u32>(), any::<bool>())
                    .prop_map(|(tau, watchdog_us, end)| {
                        let tau = if end { [0.0; MAX_JOINTS] } else { tau };
                        Payload::Command(CommandPayload { tau, watchdog_us, end })
                    })
                    .boxed()
            };
            let is_command = !is_state;
            payload.prop_map(move |payload| Frame {
                seq,
                ack,
                ack_delay_us,
                timestamp_us,
                run: if is_command && run == 0 { 1 } else { run },
                boot,
                joints: n as u8,
                payload,
            })
        })
}

fn crc_ok(bytes: &[u8]) -> bool {
    bytes.len() == FRAME_LEN && crc32(&bytes[..CRC_OFFSET]).to_le_bytes() == bytes[CRC_OFFSET..]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn encode_decode_round_trips(f in frame()) {
        let mut b = [0u8; FRAME_LEN];
        encode(&f, &mut b).unwrap();
        prop_assert!(crc_ok(&b));
        let back = decode(&b).unwrap();
        prop_assert_eq!(back, f);
        // Bit-exact, not just ==: -0.0 stays -0.0.
        let mut again = [0u8; FRAME_LEN];
        encode(&back, &mut again).unwrap();
        prop_assert_eq!(b, again);
    }

    #[test]
    fn arbitrary_bytes_never_panic_nor_pass_a_bad_crc(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
        if decode(&bytes).is_ok() {
            prop_assert!(crc_ok(&bytes));
        }
    }

    #[test]
    fn frame_sized_noise_is_rejected(mut bytes in proptest::collection::vec(any::<u8>(), FRAME_LEN), keep_magic in any::<bool>()) {
        // Noise with the right length and (half the time) the right magic: it must fail the CRC
        // unless, against all odds, the CRC matches; then the frame must check.
        if keep_magic {
            bytes[..4].copy_from_slice(b"TLSM");
        }
        match decode(&bytes) {
            Ok(_) => prop_assert!(crc_ok(&bytes)),
            Err(DecodeError::Crc { .. } | DecodeError::Magic { .. }) => {}
            Err(e) => prop_assert!(crc_ok(&bytes), "non-CRC error {e} on bytes whose CRC fails"),
        }
    }

    #[test]
    fn any_single_bit_flip_is_caught(f in frame(), bit in 0usize..FRAME_LEN * 8) {
        let mut b = [0u8; FRAME_LEN];
        encode(&f, &mut b).unwrap();
        b[bit / 8] ^= 1 << (bit % 8);
        prop_assert!(decode(&b).is_err());
    }

    #[test]
    fn stream_finds_every_frame_between_noise(
        frames in proptest::collection::vec(frame(), 1..6),
        noise in proptest::collection::vec(proptest::collection::vec(any::<u8>(), 0..40), 6),
    ) {
        // Noise that itself contains no magic, so every frame must come out, in order.
        let mut stream = Vec::new();
        for (f, n) in frames.iter().zip(&noise) {
            stream.extend(n.iter().map(|&x| if x == b'T' { 0 } else { x }));
            let mut b = [0u8; FRAME_LEN];
            encode(f, &mut b).unwrap();
            stream.extend_from_slice(&b);
        }
        let mut d = StreamDecoder::new();
        let mut got = Vec::new();
        d.push_slice(&stream, |r| if let Ok(f) = r { got.push(f) });
        prop_assert_eq!(got, frames);
    }

    #[test]
    fn stream_never_panics_and_only_yields_checked_frames(bytes in proptest::collection::vec(any::<u8>(), 0..2000)) {
        let mut d = StreamDecoder::new();
        d.push_slice(&bytes, |r| {
            if let Ok(f) = r {
                let mut b = [0u8; FRAME_LEN];
                assert!(encode(&f, &mut b).is_ok());
            }
        });
        prop_assert!(d.buffered() < FRAME_LEN);
    }
}

mod gate_rules;

/// A sequence step as a receiver meets them: mostly small, sometimes reordered or wild.
fn seq_step() -> impl Strategy<Value = u32> {
    prop_oneof![
        4 => 1u32..3,
        1 => 990u32..1010,
        1 => Just(0u32),
        1 => (1u32 << 31) - 2..(1u32 << 31) + 2,
        1 => any::<u32>(),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(500))]

    #[test]
    fn a_sequence_refuses_stale_frames_and_wild_jumps(start in any::<u32>(), steps in proptest::collection::vec(seq_step(), 1..200)) {
        let mut g = tlsmc_wire::SeqGate::default();
        let mut seq = start;
        for s in steps {
            seq = seq.wrapping_add(s);
            gate_rules::seq_step(&mut g, seq);
        }
    }

    #[test]
    fn a_target_follows_one_run_at_a_time(events in proptest::collection::vec((0u32..12, seq_step(), any::<bool>()), 1..300)) {
        // Few run ids, so old, current and new runs all come back often.
        let mut g = tlsmc_wire::RunGate::default();
        let mut seq = [1u32; 12];
        for (run, step, idle) in events {
            let r = run as usize;
            seq[r] = seq[r].wrapping_add(step);
            gate_rules::run_step(&mut g, run, seq[r], idle);
        }
    }
}
