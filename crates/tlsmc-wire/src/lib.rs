//! tlsmc-wire: the one frame every tlsmc peer speaks (target, Rust loop, Python bridge).
//!
//! A frame is [`FRAME_LEN`] bytes, little-endian, CRC-32 protected; its layout and the meaning of
//! each field are in `docs/protocol.md`. [`encode`] writes one, [`decode`] reads one and never
//! panics, [`StreamDecoder`] finds frames in a byte stream, [`SeqGate`] and [`RunGate`] are the
//! one rule for which frames of which run a receiver takes. [`Authenticator`] seals and opens frames
//! with a pre-shared key (HMAC-SHA-256-128). `no_std`, no allocation; its only dependencies are
//! RustCrypto's `hmac` and `sha2`.
#![no_std]

mod auth;
mod crc;
mod frame;
mod seq;
mod stream;

pub use auth::{Authenticator, Key, AUTH_HMAC_SHA256_128, KEY_LEN, REPLAY_WINDOW};
pub use crc::crc32;
pub use frame::{
    decode, encode, reseal, CommandPayload, DecodeError, EncodeError, Field, Frame, Kind, Payload, StatePayload, Status, COMMAND_END,
    CRC_OFFSET, FRAME_LEN, HEADER_LEN, MAGIC, MAX_JOINTS, PAYLOAD_LEN, TAG_LEN, TAG_OFFSET, VERSION,
};
pub use seq::{next_seq, seq_delta, Admitted, Refused, RunGate, SeqGate, MAX_SEQ_JUMP, RETIRED_RUNS};
pub use stream::StreamDecoder;
