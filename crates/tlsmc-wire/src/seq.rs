//! Sequence numbers: 32-bit, wrapping, 0 reserved for "none" (an `ack` before any frame was seen).

/// How far sequence number `new` is ahead of `old`, modulo 2³² (negative: behind).
pub fn seq_delta(new: u32, old: u32) -> i64 {
    let d = new.wrapping_sub(old);
    if d < 0x8000_0000 {
        i64::from(d)
    } else {
        i64::from(d) - (1i64 << 32)
    }
}

/// The sequence number after `seq`, skipping the reserved 0.
pub const fn next_seq(seq: u32) -> u32 {
    match seq.wrapping_add(1) {
        0 => 1,
        s => s,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sequence_numbers_wrap() {
        assert_eq!(seq_delta(5, 3), 2);
        assert_eq!(seq_delta(3, 5), -2);
        assert_eq!(seq_delta(1, u32::MAX), 2);
        assert_eq!(seq_delta(u32::MAX, 1), -2);
        assert_eq!(seq_delta(7, 7), 0);
        assert_eq!(seq_delta(0x8000_0000, 0), -(1i64 << 31));
        assert_eq!(seq_delta(0x7FFF_FFFF, 0), (1i64 << 31) - 1);
    }

    #[test]
    fn the_next_number_skips_zero() {
        assert_eq!(next_seq(0), 1);
        assert_eq!(next_seq(41), 42);
        assert_eq!(next_seq(u32::MAX), 1);
    }
}
