//! The fuzz seed frames were written by a separate Python script (fuzz/seeds.py) from
//! docs/protocol.md's layout and zlib's CRC-32: decoding them checks the codec against an
//! independent implementation.

use std::path::PathBuf;

use tlsmc_wire::{decode, encode, DecodeError, Payload, Status, FRAME_LEN};

fn seed(name: &str) -> Vec<u8> {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("fuzz/corpus/decode_sealed")
        .join(name);
    std::fs::read(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

#[test]
fn python_built_frames_decode_to_what_was_written() {
    let b = seed("state_1joint");
    let f = decode(&b).unwrap();
    assert_eq!(
        (f.seq, f.ack, f.ack_delay_us, f.timestamp_us, f.run, f.boot, f.joints),
        (7, 6, 120, 1_234_567_890_123, 0xA1B2_C3D4, 0x0123_4567_89AB_CDEF, 1)
    );
    let Payload::State(s) = f.payload else { panic!("not a state") };
    assert_eq!((s.theta[0], s.theta_dot[0], s.tau[0], s.applied), (0.5, -1.25, 3.0, 5));
    assert_eq!(s.status, Status::TORQUE_LIMITED);

    let Payload::State(s) = decode(&seed("state_ended")).unwrap().payload else {
        panic!("not a state")
    };
    assert_eq!((s.status, s.applied), (Status::ENDED, 3001));

    let f = decode(&seed("command_7joint")).unwrap();
    assert_eq!((f.seq, f.timestamp_us, f.run, f.joints), (u32::MAX, 1 << 63, u32::MAX, 7));
    let Payload::Command(c) = f.payload else { panic!("not a command") };
    assert_eq!(c.tau, [30.0, -30.0, 1e-9, -1e9, 0.0, 7.0, -0.5]);
    assert_eq!(c.watchdog_us, 0);

    for name in [
        "state_1joint",
        "state_7joint_watchdog",
        "state_no_command",
        "state_ended",
        "command_1joint",
        "command_end",
        "command_7joint",
    ] {
        let b = seed(name);
        let f = decode(&b).unwrap_or_else(|e| panic!("{name}: {e}"));
        let mut again = [0u8; FRAME_LEN];
        encode(&f, &mut again).unwrap();
        assert_eq!(&again[..], &b[..], "{name}: Rust's encoding differs from the Python-built bytes");
    }
}

#[test]
fn python_built_refusals_are_refused_by_name() {
    for (name, want) in [
        ("refused_version_2", DecodeError::Version { found: 2 }),
        ("refused_run_zero", DecodeError::RunZero),
        ("refused_end_torque", DecodeError::EndTorque { joint: 0 }),
        ("refused_auth", DecodeError::Auth { found: 1 }),
    ] {
        assert_eq!(decode(&seed(name)), Err(want), "{name}");
    }
}
