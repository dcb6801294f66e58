//! Frame-sized input with its CRC fixed up first, so the fuzzer reaches every check past the CRC
//! (version, type, joint count, flags, floats, padding): no panic, and accepted bytes round-trip.
#![no_main]

use libfuzzer_sys::fuzz_target;
use tlsmc_wire::{decode, encode, reseal, FRAME_LEN};

fuzz_target!(|data: &[u8]| {
    let mut b = [0u8; FRAME_LEN];
    let n = data.len().min(FRAME_LEN);
    b[..n].copy_from_slice(&data[..n]);
    reseal(&mut b);
    if let Ok(f) = decode(&b) {
        let mut again = [0u8; FRAME_LEN];
        encode(&f, &mut again).expect("an accepted frame encodes");
        assert_eq!(again, b);
    }
});
