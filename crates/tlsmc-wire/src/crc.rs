//! CRC-32/IEEE (the Ethernet, zlib and PNG one): reflected polynomial 0xEDB88320, initial value
//! and final xor 0xFFFFFFFF, with its 256-entry table built at compile time.

const POLY: u32 = 0xEDB8_8320;

const fn make_table() -> [u32; 256] {
    let mut table = [0u32; 256];
    let mut i = 0;
    while i < 256 {
        let mut c = i as u32;
        let mut bit = 0;
        while bit < 8 {
            c = if c & 1 != 0 { POLY ^ (c >> 1) } else { c >> 1 };
            bit += 1;
        }
        table[i] = c;
        i += 1;
    }
    table
}

static TABLE: [u32; 256] = make_table();

/// CRC-32/IEEE of `data`.
pub fn crc32(data: &[u8]) -> u32 {
    let mut c = 0xFFFF_FFFFu32;
    for &b in data {
        c = TABLE[((c ^ u32::from(b)) & 0xFF) as usize] ^ (c >> 8);
    }
    c ^ 0xFFFF_FFFF
}

#[cfg(test)]
mod tests {
    use super::crc32;

    #[test]
    fn standard_check_value() {
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
    }

    #[test]
    fn known_vectors() {
        assert_eq!(crc32(b""), 0);
        assert_eq!(crc32(b"a"), 0xE8B7_BE43);
        assert_eq!(crc32(b"The quick brown fox jumps over the lazy dog"), 0x414F_A339);
    }

    #[test]
    fn table_entries_match_the_bitwise_definition() {
        // Entry 1 and entry 128 of the reflected table are fixed by the polynomial alone.
        assert_eq!(super::TABLE[0], 0);
        assert_eq!(super::TABLE[128], super::POLY);
        assert_eq!(super::TABLE[1], 0x7707_3096);
        assert_eq!(super::TABLE[255], 0x2D02_EF8D);
    }
}
