//! The frame: its byte layout, `encode` and the `decode` that never panics (docs/protocol.md).

use core::fmt;

use crate::crc::crc32;

/// First four bytes of every frame.
pub const MAGIC: [u8; 4] = *b"TLSM";
/// Protocol version this crate speaks.
pub const VERSION: u8 = 3;
/// Joints a frame can carry (a 7-DOF arm such as the Panda).
pub const MAX_JOINTS: usize = 7;
/// Bytes before the payload.
pub const HEADER_LEN: usize = 48;
/// Payload bytes: three `f64` per joint slot.
pub const PAYLOAD_LEN: usize = 3 * 8 * MAX_JOINTS;
/// Bytes kept for an authentication tag (a keyed MAC of every byte before it, [`crate::auth`]);
/// zero while a frame's `auth` is 0.
pub const TAG_LEN: usize = 16;
/// Offset of the tag room.
pub const TAG_OFFSET: usize = HEADER_LEN + PAYLOAD_LEN;
/// Offset of the CRC, which covers every byte before it.
pub const CRC_OFFSET: usize = TAG_OFFSET + TAG_LEN;
/// Every frame is exactly this long.
pub const FRAME_LEN: usize = CRC_OFFSET + 4;

pub(crate) const OFF_VERSION: usize = 4;
pub(crate) const OFF_KIND: usize = 5;
const OFF_JOINTS: usize = 6;
const OFF_FLAGS: usize = 7;
pub(crate) const OFF_SEQ: usize = 8;
pub(crate) const OFF_ACK: usize = 12;
const OFF_ACK_DELAY: usize = 16;
const OFF_TIMESTAMP: usize = 20;
const OFF_RUN: usize = 28;
const OFF_BOOT: usize = 32;
const OFF_APPLIED: usize = 40;
pub(crate) const OFF_AUTH: usize = 44;
/// Three reserved zero bytes follow `auth`.
const OFF_RESERVED: usize = 45;
const OFF_A: usize = HEADER_LEN;
const OFF_B: usize = HEADER_LEN + 8 * MAX_JOINTS;
const OFF_C: usize = HEADER_LEN + 16 * MAX_JOINTS;
/// A command's watchdog timeout sits where a state's velocities start.
const OFF_WATCHDOG: usize = OFF_B;

/// What a frame is: a target's state or a controller's command.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum Kind {
    State = 1,
    Command = 2,
}

/// Status bits of a state frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct Status(u8);

impl Status {
    /// The watchdog has tripped: torque is ramping to, or held at, zero until a valid command arrives.
    pub const WATCHDOG: Self = Self(0x01);
    /// The commanded torque was clamped to the target's limit during the last period.
    pub const TORQUE_LIMITED: Self = Self(0x02);
    /// No valid command has been received since the target started.
    pub const NO_COMMAND: Self = Self(0x04);
    /// At least one received frame was dropped (invalid, stale or from another peer) since the previous state.
    pub const DROPPED: Self = Self(0x08);
    /// The run in `run` has ended: its last command carried [`COMMAND_END`], and a new run may
    /// take over at once.
    pub const ENDED: Self = Self(0x10);
    /// Every bit this version defines.
    pub const ALL: Self = Self(0x1F);

    pub const fn empty() -> Self {
        Self(0)
    }

    /// The flags of `bits`, or `None` if it sets a bit this version does not define.
    pub const fn from_bits(bits: u8) -> Option<Self> {
        if bits & !Self::ALL.0 == 0 {
            Some(Self(bits))
        } else {
            None
        }
    }

    pub const fn bits(self) -> u8 {
        self.0
    }

    pub const fn contains(self, other: Self) -> bool {
        self.0 & other.0 == other.0
    }

    pub fn insert(&mut self, other: Self) {
        self.0 |= other.0;
    }

    pub fn remove(&mut self, other: Self) {
        self.0 &= !other.0;
    }

    pub fn set(&mut self, other: Self, on: bool) {
        if on {
            self.insert(other);
        } else {
            self.remove(other);
        }
    }
}

/// What a target reports every period. Entries past `Frame::joints` are zero on the wire.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StatePayload {
    /// Joint positions (rad), as the encoder reads them.
    pub theta: [f64; MAX_JOINTS],
    /// Joint velocities (rad/s) as the target estimates them (the reference loop ignores them and
    /// differentiates `theta` itself, as docs/model.md §6 does).
    pub theta_dot: [f64; MAX_JOINTS],
    /// Torque actually applied over the last period (N·m), after limit and watchdog.
    pub tau: [f64; MAX_JOINTS],
    /// `seq` of the command of `Frame::run` whose torque `tau` is (0: none, as before that run's
    /// first command takes effect, or while the watchdog ramps), so the controller can check it
    /// against what it sent.
    pub applied: u32,
    pub status: Status,
}

/// Flag bit of a command: the last command of its run (the target applies it and is then free
/// for a new run at once, without waiting for its watchdog).
pub const COMMAND_END: u8 = 0x01;

/// What a controller sends every period.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CommandPayload {
    /// Joint torques (N·m).
    pub tau: [f64; MAX_JOINTS],
    /// How long the target may hold this command without a newer valid one (µs); 0: the target's default.
    pub watchdog_us: u32,
    /// The run ends with this command ([`COMMAND_END`] in `flags`).
    pub end: bool,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Payload {
    State(StatePayload),
    Command(CommandPayload),
}

impl Payload {
    pub fn kind(&self) -> Kind {
        match self {
            Self::State(_) => Kind::State,
            Self::Command(_) => Kind::Command,
        }
    }
}

/// One decoded frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Frame {
    /// The sender's sequence number, +1 per frame it sends (wrapping).
    pub seq: u32,
    /// The last valid `seq` the sender received from its peer (0: none yet).
    pub ack: u32,
    /// Time between the sender receiving frame `ack` and sending this one (µs), so the peer can
    /// take it out of the round trip it measures.
    pub ack_delay_us: u32,
    /// The sender's monotonic clock when it sent this frame (µs).
    pub timestamp_us: u64,
    /// Which run the frame belongs to. Command: the controller's run id, drawn at random when its
    /// run starts (never 0). State: the run whose commands the target follows (0: none yet).
    pub run: u32,
    /// The target's identity of its process start. State: drawn at random when the target starts
    /// (never 0), the same in all its states, so a restarted target is noticed. Command: the
    /// `boot` of the target whose states it answers (0: none came yet).
    pub boot: u64,
    /// Joints in use, `1..=MAX_JOINTS`.
    pub joints: u8,
    pub payload: Payload,
}

/// Which float of a payload an error is about.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Field {
    Theta,
    ThetaDot,
    Tau,
}

impl Field {
    pub fn name(self) -> &'static str {
        match self {
            Self::Theta => "theta",
            Self::ThetaDot => "theta_dot",
            Self::Tau => "tau",
        }
    }
}

/// Why bytes are not a frame. Each variant is a separate counter in the target and the loop.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DecodeError {
    /// Not exactly [`FRAME_LEN`] bytes.
    Length { len: usize },
    /// The first four bytes are not [`MAGIC`].
    Magic { found: [u8; 4] },
    /// The CRC stored in the frame is not the CRC of the bytes before it.
    Crc { stored: u32, computed: u32 },
    /// A protocol version other than [`VERSION`].
    Version { found: u8 },
    /// A message type other than State (1) or Command (2).
    Kind { found: u8 },
    /// A joint count outside `1..=MAX_JOINTS`.
    Joints { found: u8 },
    /// A flag bit this version does not define (in a command, any but [`COMMAND_END`]).
    Flags { found: u8 },
    /// A used joint's value is NaN or infinite.
    NonFinite { field: Field, joint: u8 },
    /// A byte that must be zero (unused joint slot, a command's unused tail) is not.
    Padding { offset: usize },
    /// An `auth` other than 0: an authenticated frame, which this side cannot check (it has no key).
    Auth { found: u8 },
    /// A side with a key got a frame without a tag (`auth` 0): an unkeyed peer, or a forger.
    Unauthenticated,
    /// A side with a key got a frame whose tag is not the key's MAC of its bytes (forged or
    /// altered, a peer with another key, or an `auth` scheme this version does not define).
    AuthFailed,
    /// An authentic command that acknowledges no state this side sent recently
    /// ([`crate::REPLAY_WINDOW`]): a recording of an earlier run played back.
    Replayed,
    /// A command with run id 0 (the id a state uses for "no run").
    RunZero,
    /// A command that ends its run ([`COMMAND_END`]) but carries a non-zero torque.
    EndTorque { joint: u8 },
}

impl DecodeError {
    /// A short, stable name for counters and logs.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Length { .. } => "length",
            Self::Magic { .. } => "magic",
            Self::Crc { .. } => "crc",
            Self::Version { .. } => "version",
            Self::Kind { .. } => "kind",
            Self::Joints { .. } => "joints",
            Self::Flags { .. } => "flags",
            Self::NonFinite { .. } => "non_finite",
            Self::Padding { .. } => "padding",
            Self::Auth { .. } => "auth",
            Self::Unauthenticated => "unauthenticated",
            Self::AuthFailed => "auth_failed",
            Self::Replayed => "replayed",
            Self::RunZero => "run_zero",
            Self::EndTorque { .. } => "end_torque",
        }
    }
}

impl fmt::Display for DecodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::Length { len } => write!(f, "frame is {len} bytes, must be exactly {FRAME_LEN}"),
            Self::Magic { found } => write!(f, "bad magic {found:02x?}, expected {MAGIC:02x?} (\"TLSM\")"),
            Self::Crc { stored, computed } => write!(f, "bad CRC: frame says {stored:#010x}, bytes give {computed:#010x}"),
            Self::Version { found } => write!(f, "protocol version {found}, this side speaks {VERSION} (an older or newer peer)"),
            Self::Kind { found } => write!(f, "message type {found}, must be 1 (state) or 2 (command)"),
            Self::Joints { found } => write!(f, "joint count {found}, must be 1..={MAX_JOINTS}"),
            Self::Flags { found } => write!(f, "flags {found:#04x} set bits this version does not define"),
            Self::NonFinite { field, joint } => write!(f, "{}[{joint}] is not a finite number", field.name()),
            Self::Padding { offset } => write!(f, "byte {offset} must be zero (unused slot) but is not"),
            Self::Auth { found } => write!(f, "auth {found}: an authenticated frame, and this side has no key (auth must be 0)"),
            Self::Unauthenticated => f.write_str(
                "frame has no authentication tag (auth 0), and this side has a key: the peer runs without --key, or the frame is forged",
            ),
            Self::AuthFailed => f.write_str("authentication tag does not match the frame (forged or altered, or the peer has another key)"),
            Self::Replayed => f.write_str("authentic command acknowledges no state this side sent recently (a replayed recording)"),
            Self::RunZero => f.write_str("a command's run id must not be 0 (0 is \"no run\")"),
            Self::EndTorque { joint } => write!(f, "an END command must carry zero torque, tau[{joint}] is not"),
        }
    }
}

/// Why a frame cannot be sent.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EncodeError {
    /// A joint count outside `1..=MAX_JOINTS`.
    Joints { found: u8 },
    /// A used joint's value is NaN or infinite.
    NonFinite { field: Field, joint: u8 },
    /// A command with run id 0.
    RunZero,
    /// An END command with a non-zero torque.
    EndTorque { joint: u8 },
}

impl EncodeError {
    /// The name of the decode check this would fail (`DecodeError::name`).
    pub fn name(&self) -> &'static str {
        match self {
            Self::Joints { .. } => "joints",
            Self::NonFinite { .. } => "non_finite",
            Self::RunZero => "run_zero",
            Self::EndTorque { .. } => "end_torque",
        }
    }
}

impl fmt::Display for EncodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::Joints { found } => DecodeError::Joints { found }.fmt(f),
            Self::NonFinite { field, joint } => DecodeError::NonFinite { field, joint }.fmt(f),
            Self::RunZero => DecodeError::RunZero.fmt(f),
            Self::EndTorque { joint } => DecodeError::EndTorque { joint }.fmt(f),
        }
    }
}

fn put_u32(b: &mut [u8; FRAME_LEN], at: usize, v: u32) {
    b[at..at + 4].copy_from_slice(&v.to_le_bytes());
}

fn get_u32(b: &[u8; FRAME_LEN], at: usize) -> u32 {
    u32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

fn put_u64(b: &mut [u8; FRAME_LEN], at: usize, v: u64) {
    b[at..at + 8].copy_from_slice(&v.to_le_bytes());
}

fn get_u64(b: &[u8; FRAME_LEN], at: usize) -> u64 {
    let mut a = [0u8; 8];
    a.copy_from_slice(&b[at..at + 8]);
    u64::from_le_bytes(a)
}

fn check_finite(field: Field, v: &[f64; MAX_JOINTS], n: usize) -> Result<(), EncodeError> {
    match v[..n].iter().position(|x| !x.is_finite()) {
        Some(j) => Err(EncodeError::NonFinite { field, joint: j as u8 }),
        None => Ok(()),
    }
}

fn put_joints(b: &mut [u8; FRAME_LEN], at: usize, v: &[f64; MAX_JOINTS], n: usize) {
    for (j, x) in v[..n].iter().enumerate() {
        b[at + 8 * j..at + 8 * j + 8].copy_from_slice(&x.to_le_bytes());
    }
}

/// Writes `frame` into `out`. Values of joints past `frame.joints` are not sent (zeros on the wire).
/// Refuses a joint count out of range or a non-finite value, so nothing decode would reject leaves.
pub fn encode(frame: &Frame, out: &mut [u8; FRAME_LEN]) -> Result<(), EncodeError> {
    let n = usize::from(frame.joints);
    if !(1..=MAX_JOINTS).contains(&n) {
        return Err(EncodeError::Joints { found: frame.joints });
    }
    *out = [0u8; FRAME_LEN];
    out[..4].copy_from_slice(&MAGIC);
    out[OFF_VERSION] = VERSION;
    out[OFF_KIND] = frame.payload.kind() as u8;
    out[OFF_JOINTS] = frame.joints;
    put_u32(out, OFF_SEQ, frame.seq);
    put_u32(out, OFF_ACK, frame.ack);
    put_u32(out, OFF_ACK_DELAY, frame.ack_delay_us);
    put_u64(out, OFF_TIMESTAMP, frame.timestamp_us);
    put_u32(out, OFF_RUN, frame.run);
    put_u64(out, OFF_BOOT, frame.boot);
    match &frame.payload {
        Payload::State(s) => {
            check_finite(Field::Theta, &s.theta, n)?;
            check_finite(Field::ThetaDot, &s.theta_dot, n)?;
            check_finite(Field::Tau, &s.tau, n)?;
            out[OFF_FLAGS] = s.status.bits();
            put_u32(out, OFF_APPLIED, s.applied);
            put_joints(out, OFF_A, &s.theta, n);
            put_joints(out, OFF_B, &s.theta_dot, n);
            put_joints(out, OFF_C, &s.tau, n);
        }
        Payload::Command(c) => {
            check_finite(Field::Tau, &c.tau, n)?;
            check_command(frame.run, c.end, &c.tau, n).map_err(|e| match e {
                DecodeError::EndTorque { joint } => EncodeError::EndTorque { joint },
                _ => EncodeError::RunZero,
            })?;
            out[OFF_FLAGS] = if c.end { COMMAND_END } else { 0 };
            put_joints(out, OFF_A, &c.tau, n);
            put_u32(out, OFF_WATCHDOG, c.watchdog_us);
        }
    }
    let crc = crc32(&out[..CRC_OFFSET]);
    put_u32(out, CRC_OFFSET, crc);
    Ok(())
}

fn get_joints(b: &[u8; FRAME_LEN], at: usize, n: usize, field: Field) -> Result<[f64; MAX_JOINTS], DecodeError> {
    let mut v = [0.0; MAX_JOINTS];
    for (j, x) in v[..n].iter_mut().enumerate() {
        *x = f64::from_bits(get_u64(b, at + 8 * j));
        if !x.is_finite() {
            return Err(DecodeError::NonFinite { field, joint: j as u8 });
        }
    }
    zeros(b, at + 8 * n, at + 8 * MAX_JOINTS)?;
    Ok(v)
}

/// A command's own rules: a run id (never 0), and an END that carries no torque (the target
/// applies the last command of a run, so one that ends a run must be safe to hold).
fn check_command(run: u32, end: bool, tau: &[f64; MAX_JOINTS], n: usize) -> Result<(), DecodeError> {
    if run == 0 {
        return Err(DecodeError::RunZero);
    }
    match tau[..n].iter().position(|&x| x != 0.0) {
        Some(j) if end => Err(DecodeError::EndTorque { joint: j as u8 }),
        _ => Ok(()),
    }
}

fn zeros(b: &[u8; FRAME_LEN], from: usize, to: usize) -> Result<(), DecodeError> {
    match b[from..to].iter().position(|&x| x != 0) {
        Some(i) => Err(DecodeError::Padding { offset: from + i }),
        None => Ok(()),
    }
}

/// Decodes one frame. Never panics: any byte string that is not a valid frame of this version is a
/// [`DecodeError`]. Checks, in order: length (a frame of another length that starts with the magic
/// and another version is named by its version: an older or newer peer), magic, CRC, version,
/// type, joint count, flags, auth, values, padding, and a command's run id and END torque.
pub fn decode(bytes: &[u8]) -> Result<Frame, DecodeError> {
    let Ok(b) = <&[u8; FRAME_LEN]>::try_from(bytes) else {
        // A peer of another version is named by it: its frames have another length.
        if bytes.len() > OFF_VERSION && bytes[..4] == MAGIC && bytes[OFF_VERSION] != VERSION {
            return Err(DecodeError::Version { found: bytes[OFF_VERSION] });
        }
        return Err(DecodeError::Length { len: bytes.len() });
    };
    if b[..4] != MAGIC {
        return Err(DecodeError::Magic {
            found: [b[0], b[1], b[2], b[3]],
        });
    }
    let stored = get_u32(b, CRC_OFFSET);
    let computed = crc32(&b[..CRC_OFFSET]);
    if stored != computed {
        return Err(DecodeError::Crc { stored, computed });
    }
    if b[OFF_VERSION] != VERSION {
        return Err(DecodeError::Version { found: b[OFF_VERSION] });
    }
    let kind = match b[OFF_KIND] {
        1 => Kind::State,
        2 => Kind::Command,
        found => return Err(DecodeError::Kind { found }),
    };
    let joints = b[OFF_JOINTS];
    let n = usize::from(joints);
    if !(1..=MAX_JOINTS).contains(&n) {
        return Err(DecodeError::Joints { found: joints });
    }
    let flags = b[OFF_FLAGS];
    let status = match kind {
        Kind::State => Some(Status::from_bits(flags).ok_or(DecodeError::Flags { found: flags })?),
        Kind::Command if flags & !COMMAND_END != 0 => return Err(DecodeError::Flags { found: flags }),
        Kind::Command => None,
    };
    if b[OFF_AUTH] != 0 {
        return Err(DecodeError::Auth { found: b[OFF_AUTH] });
    }
    let run = get_u32(b, OFF_RUN);
    let payload = if let Some(status) = status {
        let p = StatePayload {
            theta: get_joints(b, OFF_A, n, Field::Theta)?,
            theta_dot: get_joints(b, OFF_B, n, Field::ThetaDot)?,
            tau: get_joints(b, OFF_C, n, Field::Tau)?,
            applied: get_u32(b, OFF_APPLIED),
            status,
        };
        zeros(b, OFF_RESERVED, HEADER_LEN)?;
        zeros(b, TAG_OFFSET, CRC_OFFSET)?;
        Payload::State(p)
    } else {
        let tau = get_joints(b, OFF_A, n, Field::Tau)?;
        let watchdog_us = get_u32(b, OFF_WATCHDOG);
        zeros(b, OFF_APPLIED, OFF_AUTH)?;
        zeros(b, OFF_RESERVED, HEADER_LEN)?;
        zeros(b, OFF_WATCHDOG + 4, CRC_OFFSET)?;
        let end = flags == COMMAND_END;
        check_command(run, end, &tau, n)?;
        Payload::Command(CommandPayload { tau, watchdog_us, end })
    };
    Ok(Frame {
        seq: get_u32(b, OFF_SEQ),
        ack: get_u32(b, OFF_ACK),
        ack_delay_us: get_u32(b, OFF_ACK_DELAY),
        timestamp_us: get_u64(b, OFF_TIMESTAMP),
        run,
        boot: get_u64(b, OFF_BOOT),
        joints,
        payload,
    })
}

/// Recomputes and stores the CRC of an encoded frame (for tools and tests that edit bytes on purpose).
pub fn reseal(bytes: &mut [u8; FRAME_LEN]) {
    let crc = crc32(&bytes[..CRC_OFFSET]);
    put_u32(bytes, CRC_OFFSET, crc);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state() -> Frame {
        Frame {
            seq: 7,
            ack: 6,
            ack_delay_us: 120,
            timestamp_us: 1_234_567_890_123,
            run: 0xA1B2_C3D4,
            boot: 0x0123_4567_89AB_CDEF,
            joints: 1,
            payload: Payload::State(StatePayload {
                theta: [0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                theta_dot: [-1.25, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                tau: [3.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                applied: 5,
                status: Status::TORQUE_LIMITED,
            }),
        }
    }

    fn command() -> Frame {
        Frame {
            seq: 1,
            ack: 0,
            ack_delay_us: 0,
            timestamp_us: 5,
            run: 9,
            boot: 77,
            joints: 7,
            payload: Payload::Command(CommandPayload {
                tau: [1.0, -2.0, 3.0, -4.0, 5.0, -6.0, 7.0],
                watchdog_us: 3000,
                end: false,
            }),
        }
    }

    fn bytes(f: &Frame) -> [u8; FRAME_LEN] {
        let mut b = [0u8; FRAME_LEN];
        encode(f, &mut b).unwrap();
        b
    }

    #[test]
    fn layout_is_the_documented_one() {
        assert_eq!((HEADER_LEN, TAG_OFFSET, CRC_OFFSET, FRAME_LEN), (48, 216, 232, 236));
        let b = bytes(&state());
        assert_eq!(&b[..4], b"TLSM");
        assert_eq!(b[4..8], [3, 1, 1, 0x02]);
        assert_eq!(b[8..12], 7u32.to_le_bytes());
        assert_eq!(b[12..16], 6u32.to_le_bytes());
        assert_eq!(b[16..20], 120u32.to_le_bytes());
        assert_eq!(b[20..28], 1_234_567_890_123u64.to_le_bytes());
        assert_eq!(b[28..32], 0xA1B2_C3D4u32.to_le_bytes());
        assert_eq!(b[32..40], 0x0123_4567_89AB_CDEFu64.to_le_bytes());
        assert_eq!(b[40..44], 5u32.to_le_bytes());
        assert_eq!(b[44..48], [0; 4]);
        assert_eq!(b[48..56], 0.5f64.to_le_bytes());
        assert_eq!(b[104..112], (-1.25f64).to_le_bytes());
        assert_eq!(b[160..168], 3.0f64.to_le_bytes());
        assert!(b[216..232].iter().all(|&x| x == 0));
        assert_eq!(b[232..236], crc32(&b[..232]).to_le_bytes());
        let c = bytes(&command());
        assert_eq!(c[5], 2);
        assert_eq!(c[28..32], 9u32.to_le_bytes());
        assert_eq!(c[32..40], 77u64.to_le_bytes());
        assert_eq!(c[96..104], 7.0f64.to_le_bytes());
        assert_eq!(c[104..108], 3000u32.to_le_bytes());
        assert!(c[108..232].iter().all(|&x| x == 0));
    }

    #[test]
    fn round_trips() {
        for f in [state(), command()] {
            assert_eq!(decode(&bytes(&f)), Ok(f));
        }
    }

    #[test]
    fn each_fault_has_its_own_error() {
        let good = bytes(&state());
        assert_eq!(decode(&good[..235]), Err(DecodeError::Length { len: 235 }));
        assert_eq!(decode(&[]), Err(DecodeError::Length { len: 0 }));
        assert_eq!(decode(b"TLS"), Err(DecodeError::Length { len: 3 }));
        let mut long = [0u8; FRAME_LEN + 1];
        long[..FRAME_LEN].copy_from_slice(&good);
        assert_eq!(decode(&long), Err(DecodeError::Length { len: 237 }));

        let mut b = good;
        b[0] = b'X';
        assert!(matches!(decode(&b), Err(DecodeError::Magic { found }) if found == *b"XLSM"));

        let mut b = good;
        b[30] ^= 0x40;
        assert!(matches!(decode(&b), Err(DecodeError::Crc { .. })));
        let mut b = good;
        b[235] ^= 1;
        assert!(matches!(decode(&b), Err(DecodeError::Crc { .. })));

        // A version-2 peer's 180-byte frame is named by its version, not by its length.
        let mut v2 = [0u8; 180];
        v2[..4].copy_from_slice(&MAGIC);
        v2[4] = 2;
        assert_eq!(decode(&v2), Err(DecodeError::Version { found: 2 }));

        let edit = |at: usize, v: u8| {
            let mut b = good;
            b[at] = v;
            reseal(&mut b);
            decode(&b)
        };
        assert_eq!(edit(4, 2), Err(DecodeError::Version { found: 2 }));
        assert_eq!(edit(4, 4), Err(DecodeError::Version { found: 4 }));
        assert_eq!(edit(5, 3), Err(DecodeError::Kind { found: 3 }));
        assert_eq!(edit(5, 0), Err(DecodeError::Kind { found: 0 }));
        assert_eq!(edit(6, 0), Err(DecodeError::Joints { found: 0 }));
        assert_eq!(edit(6, 8), Err(DecodeError::Joints { found: 8 }));
        assert_eq!(edit(7, 0x20), Err(DecodeError::Flags { found: 0x20 }));
        assert_eq!(edit(44, 1), Err(DecodeError::Auth { found: 1 }));
        assert_eq!(edit(46, 1), Err(DecodeError::Padding { offset: 46 }));
        assert_eq!(edit(56, 1), Err(DecodeError::Padding { offset: 56 }));
        assert_eq!(edit(220, 1), Err(DecodeError::Padding { offset: 220 }));

        let mut b = good;
        b[48..56].copy_from_slice(&f64::NAN.to_le_bytes());
        reseal(&mut b);
        assert_eq!(
            decode(&b),
            Err(DecodeError::NonFinite {
                field: Field::Theta,
                joint: 0
            })
        );
        let mut b = good;
        b[160..168].copy_from_slice(&f64::NEG_INFINITY.to_le_bytes());
        reseal(&mut b);
        assert_eq!(
            decode(&b),
            Err(DecodeError::NonFinite {
                field: Field::Tau,
                joint: 0
            })
        );

        let c = bytes(&command());
        let edit_c = |at: usize, v: u8| {
            let mut b = c;
            b[at] = v;
            reseal(&mut b);
            decode(&b)
        };
        assert_eq!(edit_c(7, 2), Err(DecodeError::Flags { found: 2 }));
        // A command has no `applied`.
        assert_eq!(edit_c(40, 1), Err(DecodeError::Padding { offset: 40 }));
        assert_eq!(edit_c(231, 9), Err(DecodeError::Padding { offset: 231 }));
        // The END bit is a command's only flag, and it carries no torque.
        assert_eq!(edit_c(7, COMMAND_END), Err(DecodeError::EndTorque { joint: 0 }));
        let mut z = command();
        if let Payload::Command(p) = &mut z.payload {
            p.tau = [0.0; MAX_JOINTS];
            p.end = true;
        }
        let zb = bytes(&z);
        assert_eq!(zb[7], COMMAND_END);
        assert_eq!(decode(&zb), Ok(z));
        let mut b = zb;
        b[96..104].copy_from_slice(&(-0.5f64).to_le_bytes());
        reseal(&mut b);
        assert_eq!(decode(&b), Err(DecodeError::EndTorque { joint: 6 }));
        // Run id 0 is "no run": no command carries it.
        let mut b = c;
        b[28..32].copy_from_slice(&[0; 4]);
        reseal(&mut b);
        assert_eq!(decode(&b), Err(DecodeError::RunZero));
    }

    #[test]
    fn encode_refuses_what_decode_would_reject() {
        let mut out = [0u8; FRAME_LEN];
        let mut f = command();
        f.joints = 0;
        assert_eq!(encode(&f, &mut out), Err(EncodeError::Joints { found: 0 }));
        f.joints = 8;
        assert_eq!(encode(&f, &mut out), Err(EncodeError::Joints { found: 8 }));
        let mut f = command();
        if let Payload::Command(c) = &mut f.payload {
            c.tau[4] = f64::INFINITY;
        }
        assert_eq!(
            encode(&f, &mut out),
            Err(EncodeError::NonFinite {
                field: Field::Tau,
                joint: 4
            })
        );
        let mut f = command();
        f.run = 0;
        assert_eq!(encode(&f, &mut out), Err(EncodeError::RunZero));
        let mut f = command();
        if let Payload::Command(c) = &mut f.payload {
            c.end = true;
        }
        assert_eq!(encode(&f, &mut out), Err(EncodeError::EndTorque { joint: 0 }));
        // A non-finite value in an unused slot is simply not sent.
        let mut f = state();
        if let Payload::State(s) = &mut f.payload {
            s.theta[3] = f64::NAN;
        }
        encode(&f, &mut out).unwrap();
        let back = decode(&out).unwrap();
        assert_eq!(back, state());
    }

    #[test]
    fn errors_read_well() {
        extern crate std;
        use std::string::ToString;
        assert_eq!(DecodeError::Length { len: 3 }.to_string(), "frame is 3 bytes, must be exactly 236");
        assert_eq!(
            DecodeError::NonFinite {
                field: Field::ThetaDot,
                joint: 2
            }
            .to_string(),
            "theta_dot[2] is not a finite number"
        );
        assert_eq!(
            DecodeError::Version { found: 2 }.to_string(),
            "protocol version 2, this side speaks 3 (an older or newer peer)"
        );
        assert_eq!(EncodeError::RunZero.to_string(), DecodeError::RunZero.to_string());
        assert_eq!(EncodeError::EndTorque { joint: 1 }.name(), "end_torque");
    }
}
