//! What a peer counts about the frames it receives, shared by the target and the loop: why each
//! dropped frame was dropped, the one classification of a received event, and I/O errors.

use std::io;

pub use tlsmc_wire::MAX_SEQ_JUMP;
use tlsmc_wire::{DecodeError, Frame, Kind, Refused};

use crate::transport::Event;

/// Why a received frame is not used.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dropped {
    /// Bytes that failed a decode check.
    Invalid(DecodeError),
    /// From an address other than the configured peer.
    WrongPeer,
    /// A valid frame of the wrong type for this side (a state sent to the target, a command to the loop).
    WrongKind,
    /// A valid frame for another number of joints than this link's.
    JointsMismatch,
    /// Not newer than the last accepted frame (duplicate or reordered).
    Stale,
    /// So far ahead of the last accepted frame that no loss burst explains it
    /// ([`MAX_SEQ_JUMP`]): a confused or hostile peer, not a frame of this run.
    SeqJump,
    /// A well-formed state whose values no joint can have ([`plausible`]).
    OutOfRange,
    /// Target only: a command of a run that has ended (a newer run took over).
    OldRun,
    /// Target only: a command of another run while the current one is in control.
    OtherRun,
    /// Target only: a command that answers another target's states (its `boot` is not this
    /// target's): a controller of a target that has since restarted.
    WrongBoot,
}

impl From<Refused> for Dropped {
    fn from(r: Refused) -> Self {
        match r {
            Refused::Stale => Self::Stale,
            Refused::SeqJump => Self::SeqJump,
            Refused::OldRun => Self::OldRun,
            Refused::OtherRun => Self::OtherRun,
        }
    }
}

/// Physical ranges a state must lie in (|θ| rad, |θ̇| rad/s, |τ| N·m): far beyond any joint,
/// so only garbage that passed the CRC fails them.
pub const MAX_ABS_THETA: f64 = 1e3;
pub const MAX_ABS_THETA_DOT: f64 = 1e3;
pub const MAX_ABS_TAU: f64 = 1e4;

/// Whether a state's first `joints` values lie in the physical ranges.
pub fn plausible(p: &tlsmc_wire::StatePayload, joints: usize) -> bool {
    (0..joints.min(p.theta.len()))
        .all(|i| p.theta[i].abs() <= MAX_ABS_THETA && p.theta_dot[i].abs() <= MAX_ABS_THETA_DOT && p.tau[i].abs() <= MAX_ABS_TAU)
}

/// The one classification of a received event: a frame of the kind and joint count this side
/// takes, with its arrival time, or the reason it is dropped.
pub fn classify(ev: Event, want: Kind, joints: u8) -> Result<(Frame, u64), Dropped> {
    match ev {
        Event::Frame { frame, .. } if frame.payload.kind() != want => Err(Dropped::WrongKind),
        Event::Frame { frame, .. } if frame.joints != joints => Err(Dropped::JointsMismatch),
        Event::Frame { frame, at_ns } => Ok((frame, at_ns)),
        Event::Invalid(e) => Err(Dropped::Invalid(e)),
        Event::WrongPeer(_) => Err(Dropped::WrongPeer),
    }
}

/// Every reason a received frame is not used, counted separately.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct DropCounters {
    pub length: u64,
    pub magic: u64,
    pub crc: u64,
    pub version: u64,
    pub kind: u64,
    pub joints: u64,
    pub flags: u64,
    pub non_finite: u64,
    pub padding: u64,
    pub auth: u64,
    /// With a key: a frame without a tag (an unkeyed peer, or a forger).
    pub unauthenticated: u64,
    /// With a key: a tag that is not the key's (forged, altered, another key).
    pub auth_failed: u64,
    /// With a key: an authentic command that answers no recent state (a replayed recording).
    pub replayed: u64,
    pub run_zero: u64,
    pub end_torque: u64,
    /// From an address other than the configured peer.
    pub wrong_peer: u64,
    /// A valid frame of the wrong type for this side (a state sent to the target, a command to the loop).
    pub wrong_kind: u64,
    /// A valid frame for another number of joints than this link's.
    pub joints_mismatch: u64,
    /// Not newer than the last accepted frame (duplicate or reordered).
    pub stale: u64,
    /// More than [`MAX_SEQ_JUMP`] ahead of the last accepted frame.
    pub seq_jump: u64,
    /// A state outside the physical ranges ([`plausible`]).
    pub out_of_range: u64,
    /// A command of a run that has ended.
    pub old_run: u64,
    /// A command of another run while the current one is in control.
    pub other_run: u64,
    /// A command answering another target's states (its `boot`).
    pub wrong_boot: u64,
    /// Bytes a serial link skipped while looking for a frame start.
    pub serial_skipped_bytes: u64,
}

impl DropCounters {
    /// Counts one dropped frame under its reason.
    pub fn note(&mut self, why: Dropped) {
        let c = match why {
            Dropped::Invalid(e) => match e {
                DecodeError::Length { .. } => &mut self.length,
                DecodeError::Magic { .. } => &mut self.magic,
                DecodeError::Crc { .. } => &mut self.crc,
                DecodeError::Version { .. } => &mut self.version,
                DecodeError::Kind { .. } => &mut self.kind,
                DecodeError::Joints { .. } => &mut self.joints,
                DecodeError::Flags { .. } => &mut self.flags,
                DecodeError::NonFinite { .. } => &mut self.non_finite,
                DecodeError::Padding { .. } => &mut self.padding,
                DecodeError::Auth { .. } => &mut self.auth,
                DecodeError::Unauthenticated => &mut self.unauthenticated,
                DecodeError::AuthFailed => &mut self.auth_failed,
                DecodeError::Replayed => &mut self.replayed,
                DecodeError::RunZero => &mut self.run_zero,
                DecodeError::EndTorque { .. } => &mut self.end_torque,
            },
            Dropped::WrongPeer => &mut self.wrong_peer,
            Dropped::WrongKind => &mut self.wrong_kind,
            Dropped::JointsMismatch => &mut self.joints_mismatch,
            Dropped::Stale => &mut self.stale,
            Dropped::SeqJump => &mut self.seq_jump,
            Dropped::OutOfRange => &mut self.out_of_range,
            Dropped::OldRun => &mut self.old_run,
            Dropped::OtherRun => &mut self.other_run,
            Dropped::WrongBoot => &mut self.wrong_boot,
        };
        *c += 1;
    }

    /// What a link's refusals say about the peer's key, for an error that would otherwise only
    /// say "no valid state" (empty when no frame was refused for its authentication).
    pub fn key_hint(&self) -> String {
        let said = [
            (
                self.auth,
                "were authenticated and this side has no key: give --key FILE, the target's key",
            ),
            (
                self.unauthenticated,
                "had no authentication tag and this side has a key: the peer runs without --key",
            ),
            (
                self.auth_failed,
                "failed authentication: the peer has another key, or they were forged",
            ),
        ];
        match said.iter().find(|(n, _)| *n > 0) {
            Some((n, what)) => format!("; {n} frames {what}"),
            None => String::new(),
        }
    }

    /// Frames that failed to decode.
    pub fn invalid(&self) -> u64 {
        self.length
            + self.magic
            + self.crc
            + self.version
            + self.kind
            + self.joints
            + self.flags
            + self.non_finite
            + self.padding
            + self.auth
            + self.unauthenticated
            + self.auth_failed
            + self.replayed
            + self.run_zero
            + self.end_torque
    }

    /// Every dropped frame (not the skipped bytes).
    pub fn total(&self) -> u64 {
        self.invalid()
            + self.wrong_peer
            + self.wrong_kind
            + self.joints_mismatch
            + self.stale
            + self.seq_jump
            + self.out_of_range
            + self.old_run
            + self.other_run
            + self.wrong_boot
    }

    pub fn to_json(&self) -> serde_json::Value {
        serde_json::json!({
            "total": self.total(),
            "invalid": self.invalid(),
            "length": self.length,
            "magic": self.magic,
            "crc": self.crc,
            "version": self.version,
            "kind": self.kind,
            "joints": self.joints,
            "flags": self.flags,
            "non_finite": self.non_finite,
            "padding": self.padding,
            "auth": self.auth,
            "unauthenticated": self.unauthenticated,
            "auth_failed": self.auth_failed,
            "replayed": self.replayed,
            "run_zero": self.run_zero,
            "end_torque": self.end_torque,
            "wrong_peer": self.wrong_peer,
            "wrong_kind": self.wrong_kind,
            "joints_mismatch": self.joints_mismatch,
            "stale": self.stale,
            "seq_jump": self.seq_jump,
            "out_of_range": self.out_of_range,
            "old_run": self.old_run,
            "other_run": self.other_run,
            "wrong_boot": self.wrong_boot,
            "serial_skipped_bytes": self.serial_skipped_bytes,
        })
    }
}

/// I/O errors of a link: how many, and the kind of the first (the one that explains the rest).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct IoErrors {
    pub count: u64,
    pub first_kind: Option<io::ErrorKind>,
}

impl IoErrors {
    pub fn note(&mut self, kind: io::ErrorKind) {
        self.count += 1;
        self.first_kind.get_or_insert(kind);
    }

    /// The kind as the report writes it (`"connection refused"`, …), if any error happened.
    pub fn first_kind_name(&self) -> Option<String> {
        self.first_kind.map(|k| k.to_string())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tlsmc_wire::{CommandPayload, Payload, StatePayload};

    fn frame(payload: Payload, joints: u8) -> Event {
        Event::Frame {
            frame: Frame {
                seq: 1,
                ack: 0,
                ack_delay_us: 0,
                timestamp_us: 0,
                run: 0,
                boot: 0,
                joints,
                payload,
            },
            at_ns: 7,
        }
    }

    #[test]
    fn each_event_lands_in_one_counter() {
        let state = Payload::State(StatePayload::default());
        let cmd = Payload::Command(CommandPayload::default());
        assert!(matches!(classify(frame(state, 1), Kind::State, 1), Ok((_, 7))));
        let mut c = DropCounters::default();
        for (ev, want) in [
            (frame(cmd, 1), Dropped::WrongKind),
            (frame(state, 2), Dropped::JointsMismatch),
            (
                Event::Invalid(DecodeError::Length { len: 3 }),
                Dropped::Invalid(DecodeError::Length { len: 3 }),
            ),
            (Event::WrongPeer("127.0.0.1:9".parse().unwrap()), Dropped::WrongPeer),
        ] {
            let why = classify(ev, Kind::State, 1).unwrap_err();
            assert_eq!(why, want);
            c.note(why);
        }
        c.note(Dropped::Stale);
        c.note(Dropped::SeqJump);
        c.note(Dropped::OutOfRange);
        c.note(Refused::OldRun.into());
        c.note(Refused::OtherRun.into());
        c.note(Dropped::WrongBoot);
        c.note(Dropped::Invalid(DecodeError::RunZero));
        c.note(Dropped::Invalid(DecodeError::EndTorque { joint: 0 }));
        c.note(Dropped::Invalid(DecodeError::Auth { found: 1 }));
        c.note(Dropped::Invalid(DecodeError::Unauthenticated));
        c.note(Dropped::Invalid(DecodeError::AuthFailed));
        c.note(Dropped::Invalid(DecodeError::Replayed));
        assert_eq!((c.unauthenticated, c.auth_failed, c.replayed), (1, 1, 1));
        assert!(c.key_hint().contains("1 frames were authenticated and this side has no key"));
        assert_eq!(DropCounters::default().key_hint(), "");
        assert_eq!((c.wrong_kind, c.joints_mismatch, c.length, c.wrong_peer, c.stale), (1, 1, 1, 1, 1));
        assert_eq!((c.seq_jump, c.out_of_range, c.old_run, c.other_run, c.wrong_boot), (1, 1, 1, 1, 1));
        assert_eq!((c.run_zero, c.end_torque, c.auth), (1, 1, 1));
        assert_eq!((c.invalid(), c.total()), (7, 16));
    }

    #[test]
    fn garbage_that_passed_the_crc_is_out_of_range() {
        let mut p = StatePayload::default();
        assert!(plausible(&p, 1));
        p.theta[0] = 1e308;
        assert!(!plausible(&p, 1));
        p.theta[0] = 0.5;
        p.tau[0] = -2e4;
        assert!(!plausible(&p, 1));
        // Only the joints the link has are looked at.
        p.tau[0] = 0.0;
        p.theta_dot[3] = 1e9;
        assert!(plausible(&p, 1));
    }
}
