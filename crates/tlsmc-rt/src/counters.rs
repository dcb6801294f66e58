//! Counters of received frames that were dropped, one per reason; shared by the target and the loop.

use tlsmc_wire::DecodeError;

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
    /// From an address other than the configured peer.
    pub wrong_peer: u64,
    /// A valid frame of the wrong type for this side (a state sent to the target, a command to the loop).
    pub wrong_kind: u64,
    /// A valid frame for another number of joints than this link's.
    pub joints_mismatch: u64,
    /// Not newer than the last accepted frame (duplicate or reordered).
    pub stale: u64,
    /// Bytes a serial link skipped while looking for a frame start.
    pub serial_skipped_bytes: u64,
}

impl DropCounters {
    pub fn count(&mut self, e: &DecodeError) {
        let c = match e {
            DecodeError::Length { .. } => &mut self.length,
            DecodeError::Magic { .. } => &mut self.magic,
            DecodeError::Crc { .. } => &mut self.crc,
            DecodeError::Version { .. } => &mut self.version,
            DecodeError::Kind { .. } => &mut self.kind,
            DecodeError::Joints { .. } => &mut self.joints,
            DecodeError::Flags { .. } => &mut self.flags,
            DecodeError::NonFinite { .. } => &mut self.non_finite,
            DecodeError::Padding { .. } => &mut self.padding,
        };
        *c += 1;
    }

    /// Frames that failed to decode.
    pub fn invalid(&self) -> u64 {
        self.length + self.magic + self.crc + self.version + self.kind + self.joints + self.flags + self.non_finite + self.padding
    }

    /// Every dropped frame (not the skipped bytes).
    pub fn total(&self) -> u64 {
        self.invalid() + self.wrong_peer + self.wrong_kind + self.joints_mismatch + self.stale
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
            "wrong_peer": self.wrong_peer,
            "wrong_kind": self.wrong_kind,
            "joints_mismatch": self.joints_mismatch,
            "stale": self.stale,
            "serial_skipped_bytes": self.serial_skipped_bytes,
        })
    }
}
