//! Frames authenticated with a pre-shared key (docs/protocol.md, docs/safety.md): `auth` = 1 and a
//! tag of HMAC-SHA-256 over every byte before the tag room, truncated to its 16 bytes (RFC 4868's
//! HMAC-SHA-256-128). The CRC still covers everything, tag included, so line noise stays `crc`.
//!
//! A link seals what it sends and opens what it receives; an opened frame is handed on in its
//! unauthenticated form (`auth` 0, tag zero, CRC resealed), so [`decode`] and every rule above the
//! link are the same with a key and without one.

use core::fmt;

use hmac::{Hmac, Mac};
use sha2::Sha256;

use crate::crc::crc32;
use crate::frame::{decode, DecodeError, Frame, CRC_OFFSET, FRAME_LEN, MAGIC, OFF_ACK, OFF_AUTH, OFF_KIND, OFF_SEQ, TAG_LEN, TAG_OFFSET};
use crate::seq::{seq_delta, MAX_SEQ_JUMP};

/// Bytes of a key (256 bits, HMAC-SHA-256's block-size-safe choice).
pub const KEY_LEN: usize = 32;
/// The `auth` value of a frame tagged with HMAC-SHA-256-128, the only scheme this version defines.
pub const AUTH_HMAC_SHA256_128: u8 = 1;
/// How many of this side's own frames back an authentic command may acknowledge (one second of
/// states at 1 kHz, the same bound as a sequence step): an older `ack` is a replay.
pub const REPLAY_WINDOW: i64 = MAX_SEQ_JUMP;

/// A pre-shared key, held as HMAC's keyed state. Its `Debug` shows no key material.
#[derive(Clone)]
pub struct Key(Hmac<Sha256>);

impl Key {
    pub fn new(bytes: &[u8; KEY_LEN]) -> Self {
        // HMAC takes a key of any length: this cannot fail.
        Self(<Hmac<Sha256> as Mac>::new_from_slice(bytes).unwrap_or_else(|_| unreachable!()))
    }
}

impl fmt::Debug for Key {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("Key(<secret>)")
    }
}

/// One side of an authenticated link: seals what it sends, opens what it receives, and remembers
/// the `seq` of the last frame it sealed, against which a received command's `ack` is checked.
#[derive(Clone, Debug)]
pub struct Authenticator {
    key: Key,
    last_sealed: Option<u32>,
}

impl Authenticator {
    pub fn new(key: Key) -> Self {
        Self { key, last_sealed: None }
    }

    fn tag(&self, bytes: &[u8; FRAME_LEN]) -> Hmac<Sha256> {
        let mut mac = self.key.0.clone();
        mac.update(&bytes[..TAG_OFFSET]);
        mac
    }

    /// Signs an encoded (unauthenticated) frame in place: sets `auth`, writes the tag, reseals the CRC.
    pub fn seal(&mut self, bytes: &mut [u8; FRAME_LEN]) {
        bytes[OFF_AUTH] = AUTH_HMAC_SHA256_128;
        let tag = self.tag(bytes).finalize().into_bytes();
        bytes[TAG_OFFSET..CRC_OFFSET].copy_from_slice(&tag[..TAG_LEN]);
        reseal_crc(bytes);
        self.last_sealed = Some(get_u32(bytes, OFF_SEQ));
    }

    /// Checks a received datagram. `Ok(Some(frame))`: authentic and fresh, in its unauthenticated
    /// form, for [`decode`]. `Ok(None)`: not a frame at all (length, magic or CRC; `decode` of the
    /// bytes themselves names the fault). `Err`: a frame refused by the key (`unauthenticated`,
    /// `auth_failed`, `replayed`).
    pub fn unseal(&self, bytes: &[u8]) -> Result<Option<[u8; FRAME_LEN]>, DecodeError> {
        let Ok(b) = <&[u8; FRAME_LEN]>::try_from(bytes) else {
            return Ok(None);
        };
        if b[..4] != MAGIC || get_u32(b, CRC_OFFSET) != crc32(&b[..CRC_OFFSET]) {
            return Ok(None);
        }
        match b[OFF_AUTH] {
            0 => return Err(DecodeError::Unauthenticated),
            AUTH_HMAC_SHA256_128 => {}
            _ => return Err(DecodeError::AuthFailed),
        }
        // Constant time: a forger learns nothing from how long a refusal took.
        self.tag(b)
            .verify_truncated_left(&b[TAG_OFFSET..CRC_OFFSET])
            .map_err(|_| DecodeError::AuthFailed)?;
        // Authentic from here on. A command must answer one of this side's recent states: its
        // `ack` proves it was made after them, so a recording of an earlier run is refused.
        if b[OFF_KIND] == 2 {
            let ack = get_u32(b, OFF_ACK);
            let fresh = match self.last_sealed {
                Some(last) if ack != 0 => (0..=REPLAY_WINDOW).contains(&seq_delta(last, ack)),
                _ => false,
            };
            if !fresh {
                return Err(DecodeError::Replayed);
            }
        }
        let mut out = *b;
        out[OFF_AUTH] = 0;
        out[TAG_OFFSET..CRC_OFFSET].fill(0);
        reseal_crc(&mut out);
        Ok(Some(out))
    }

    /// [`Self::unseal`] then [`decode`]: the frame, or why it is refused.
    pub fn open(&self, bytes: &[u8]) -> Result<Frame, DecodeError> {
        match self.unseal(bytes)? {
            Some(b) => decode(&b),
            None => decode(bytes),
        }
    }
}

fn get_u32(b: &[u8; FRAME_LEN], at: usize) -> u32 {
    u32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

fn reseal_crc(b: &mut [u8; FRAME_LEN]) {
    let crc = crc32(&b[..CRC_OFFSET]);
    b[CRC_OFFSET..].copy_from_slice(&crc.to_le_bytes());
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::{encode, reseal, CommandPayload, Payload, StatePayload, Status};

    fn frame(seq: u32, ack: u32, command: bool) -> [u8; FRAME_LEN] {
        let payload = if command {
            Payload::Command(CommandPayload {
                tau: [2.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                watchdog_us: 0,
                end: false,
            })
        } else {
            Payload::State(StatePayload {
                theta: [0.25; 7],
                status: Status::empty(),
                ..StatePayload::default()
            })
        };
        let f = Frame {
            seq,
            ack,
            ack_delay_us: 3,
            timestamp_us: 9,
            run: 77,
            boot: 5,
            joints: 2,
            payload,
        };
        let mut b = [0; FRAME_LEN];
        encode(&f, &mut b).unwrap();
        b
    }

    fn pair() -> (Authenticator, Authenticator) {
        let k = Key::new(&[7; KEY_LEN]);
        (Authenticator::new(k.clone()), Authenticator::new(k))
    }

    #[test]
    fn sealed_frames_open_to_what_was_encoded() {
        let (mut target, mut loop_) = pair();
        let plain = frame(10, 0, false);
        let mut s = plain;
        target.seal(&mut s);
        assert_eq!(s[OFF_AUTH], 1);
        assert_ne!(&s[TAG_OFFSET..CRC_OFFSET], &[0; TAG_LEN]);
        assert_eq!(loop_.unseal(&s), Ok(Some(plain)));
        assert_eq!(loop_.open(&s), decode(&plain));
        // The unkeyed decoder names a sealed frame.
        assert_eq!(decode(&s), Err(DecodeError::Auth { found: 1 }));
        // A command that answers state 10 opens at the target.
        let plain_c = frame(1, 10, true);
        let mut c = plain_c;
        loop_.seal(&mut c);
        assert_eq!(target.unseal(&c), Ok(Some(plain_c)));
    }

    #[test]
    fn forged_altered_and_unauthenticated_frames_are_refused() {
        let (mut a, b) = pair();
        let plain = frame(3, 0, false);
        assert_eq!(b.open(&plain), Err(DecodeError::Unauthenticated));
        let mut s = plain;
        a.seal(&mut s);
        // Every change past the magic that the CRC does not catch (the forger reseals) fails the tag.
        for at in MAGIC.len()..TAG_OFFSET + TAG_LEN {
            if at == OFF_AUTH {
                continue;
            }
            let mut t = s;
            t[at] ^= 0x10;
            reseal(&mut t);
            assert_eq!(b.unseal(&t), Err(DecodeError::AuthFailed), "byte {at}");
        }
        let mut t = s;
        t[OFF_AUTH] = 2;
        reseal(&mut t);
        assert_eq!(b.unseal(&t), Err(DecodeError::AuthFailed));
        // Another key.
        let mut other = Authenticator::new(Key::new(&[8; KEY_LEN]));
        let mut o = plain;
        other.seal(&mut o);
        assert_eq!(b.unseal(&o), Err(DecodeError::AuthFailed));
        // Line noise is still a CRC fault, not an attack; other non-frames keep their names.
        let mut n = s;
        n[100] ^= 1;
        assert!(matches!(b.open(&n), Err(DecodeError::Crc { .. })));
        assert_eq!(b.open(&s[..10]), Err(DecodeError::Length { len: 10 }));
    }

    #[test]
    fn a_command_must_answer_a_recent_state() {
        let (mut target, mut loop_) = pair();
        let mut cmd = |ack: u32| {
            let mut c = frame(1, ack, true);
            loop_.seal(&mut c);
            c
        };
        let (c0, c5, c100) = (cmd(5), cmd(5), cmd(100));
        // Nothing sealed yet: no command can be fresh.
        assert_eq!(target.unseal(&c0), Err(DecodeError::Replayed));
        for seq in 1..=100 {
            let mut st = frame(seq, 0, false);
            target.seal(&mut st);
        }
        assert!(target.unseal(&c5).unwrap().is_some());
        assert!(target.unseal(&c100).unwrap().is_some());
        assert_eq!(target.unseal(&cmd(0)), Err(DecodeError::Replayed));
        // From the future: never sent.
        assert_eq!(target.unseal(&cmd(101)), Err(DecodeError::Replayed));
        for seq in 101..=1105 {
            let mut st = frame(seq, 0, false);
            target.seal(&mut st);
        }
        // State 100 is 1005 states back: a recording.
        assert_eq!(target.unseal(&c100), Err(DecodeError::Replayed));
        assert!(target.unseal(&cmd(105)).unwrap().is_some());
        // States are not checked against what the loop sent (it has sent nothing before its run).
        let mut s = frame(2000, 0, false);
        target.seal(&mut s);
        assert!(loop_.unseal(&s).unwrap().is_some());
    }

    #[test]
    fn the_key_is_not_shown() {
        extern crate std;
        let a = Authenticator::new(Key::new(&[0xAB; KEY_LEN]));
        let shown = std::format!("{a:?}");
        assert!(shown.contains("<secret>"));
        assert!(!shown.to_lowercase().contains("ab, ") && !shown.contains("171"));
    }
}
