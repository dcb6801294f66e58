//! Frames on a byte stream (a serial line): scan for the magic, collect a fixed-length candidate,
//! check it; on any failure drop one byte and scan again, so the decoder finds the next frame
//! boundary by itself after noise, a lost byte or a start mid-frame. Fixed buffer, no allocation.

use crate::frame::{decode, DecodeError, Frame, FRAME_LEN, MAGIC};

/// A streaming decoder holding at most one frame's worth of bytes.
#[derive(Clone, Debug)]
pub struct StreamDecoder {
    buf: [u8; FRAME_LEN],
    len: usize,
    skipped: u64,
}

impl Default for StreamDecoder {
    fn default() -> Self {
        Self::new()
    }
}

impl StreamDecoder {
    pub const fn new() -> Self {
        Self {
            buf: [0; FRAME_LEN],
            len: 0,
            skipped: 0,
        }
    }

    /// Feeds one byte. Returns a frame when one completes, an error when a candidate that started
    /// with the magic failed to decode (the caller counts it), `None` otherwise.
    pub fn push(&mut self, byte: u8) -> Option<Result<Frame, DecodeError>> {
        self.push_with(byte, |c| decode(c))
    }

    /// [`Self::push`] with another check of a complete candidate (an authenticated link's
    /// [`crate::Authenticator::open`]); a candidate it refuses is handled as one `decode` refuses.
    pub fn push_with(
        &mut self,
        byte: u8,
        check: impl FnOnce(&[u8; FRAME_LEN]) -> Result<Frame, DecodeError>,
    ) -> Option<Result<Frame, DecodeError>> {
        self.buf[self.len] = byte;
        self.len += 1;
        self.resync();
        if self.len < FRAME_LEN {
            return None;
        }
        match check(&self.buf) {
            Ok(f) => {
                self.len = 0;
                Some(Ok(f))
            }
            Err(e) => {
                // The candidate was not a frame; a real one may start inside it.
                self.drop_front(1);
                self.resync();
                Some(Err(e))
            }
        }
    }

    /// Feeds a slice, calling `on` for every frame or rejected candidate, in order.
    pub fn push_slice(&mut self, bytes: &[u8], mut on: impl FnMut(Result<Frame, DecodeError>)) {
        for &b in bytes {
            if let Some(r) = self.push(b) {
                on(r);
            }
        }
    }

    /// Bytes discarded while looking for the magic (line noise, partial frames), since creation.
    pub fn skipped_bytes(&self) -> u64 {
        self.skipped
    }

    /// Bytes held towards the next candidate.
    pub fn buffered(&self) -> usize {
        self.len
    }

    /// Forgets any partial frame (the counter is kept).
    pub fn clear(&mut self) {
        self.len = 0;
    }

    fn prefix_ok(&self) -> bool {
        let m = self.len.min(MAGIC.len());
        self.buf[..m] == MAGIC[..m]
    }

    fn resync(&mut self) {
        while self.len > 0 && !self.prefix_ok() {
            self.drop_front(1);
            self.skipped += 1;
        }
    }

    fn drop_front(&mut self, k: usize) {
        self.buf.copy_within(k..self.len, 0);
        self.len -= k;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::{encode, CommandPayload, Payload};

    fn frame(seq: u32) -> [u8; FRAME_LEN] {
        let f = Frame {
            seq,
            ack: seq.wrapping_sub(1),
            ack_delay_us: 0,
            timestamp_us: u64::from(seq) * 1000,
            run: 1,
            boot: 1,
            joints: 1,
            payload: Payload::Command(CommandPayload {
                tau: [f64::from(seq), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                watchdog_us: 3000,
                end: false,
            }),
        };
        let mut b = [0; FRAME_LEN];
        encode(&f, &mut b).unwrap();
        b
    }

    fn feed(d: &mut StreamDecoder, bytes: &[u8]) -> ([u32; 8], usize, usize) {
        let mut seqs = [0u32; 8];
        let (mut n, mut errs) = (0, 0);
        d.push_slice(bytes, |r| match r {
            Ok(f) => {
                seqs[n] = f.seq;
                n += 1;
            }
            Err(_) => errs += 1,
        });
        (seqs, n, errs)
    }

    #[test]
    fn back_to_back_frames() {
        let mut d = StreamDecoder::new();
        let mut s = [0u8; 3 * FRAME_LEN];
        for i in 0..3 {
            s[i * FRAME_LEN..(i + 1) * FRAME_LEN].copy_from_slice(&frame(i as u32 + 1));
        }
        let (seqs, n, errs) = feed(&mut d, &s);
        assert_eq!((n, errs), (3, 0));
        assert_eq!(&seqs[..3], &[1, 2, 3]);
        assert_eq!(d.skipped_bytes(), 0);
    }

    #[test]
    fn resynchronises_after_garbage_and_a_torn_frame() {
        let mut d = StreamDecoder::new();
        let mut s = [0u8; 7 + 100 + 2 * FRAME_LEN];
        s[..7].copy_from_slice(b"\x00TLS\xffT\x01");
        // A frame cut after 100 bytes (a lost tail), then two whole frames.
        s[7..107].copy_from_slice(&frame(9)[..100]);
        s[107..107 + FRAME_LEN].copy_from_slice(&frame(10));
        s[107 + FRAME_LEN..].copy_from_slice(&frame(11));
        let (seqs, n, errs) = feed(&mut d, &s);
        assert_eq!(&seqs[..n], &[10, 11]);
        // The torn frame plus the start of frame 10 made one failed candidate.
        assert_eq!(errs, 1);
        assert!(d.skipped_bytes() > 0);
        assert_eq!(d.buffered(), 0);
    }

    #[test]
    fn a_corrupted_frame_is_reported_and_the_next_one_found() {
        let mut d = StreamDecoder::new();
        let mut bad = frame(1);
        bad[50] ^= 0x08;
        let mut s = [0u8; 2 * FRAME_LEN];
        s[..FRAME_LEN].copy_from_slice(&bad);
        s[FRAME_LEN..].copy_from_slice(&frame(2));
        let mut got = [None; 4];
        let mut k = 0;
        d.push_slice(&s, |r| {
            got[k] = Some(r.map(|f| f.seq));
            k += 1;
        });
        assert_eq!(k, 2);
        assert!(matches!(got[0], Some(Err(DecodeError::Crc { .. }))));
        assert_eq!(got[1], Some(Ok(2)));
    }
}
