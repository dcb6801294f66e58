//! Raw bytes into the frame decoder and the stream decoder: no panic, and anything accepted is a
//! frame whose CRC checks and whose canonical encoding is exactly the bytes it came from.
#![no_main]

use libfuzzer_sys::fuzz_target;
use tlsmc_wire::{crc32, decode, encode, StreamDecoder, CRC_OFFSET, FRAME_LEN};

fuzz_target!(|data: &[u8]| {
    if let Ok(f) = decode(data) {
        assert_eq!(data.len(), FRAME_LEN);
        assert_eq!(crc32(&data[..CRC_OFFSET]).to_le_bytes(), data[CRC_OFFSET..]);
        let mut b = [0u8; FRAME_LEN];
        encode(&f, &mut b).expect("an accepted frame encodes");
        assert_eq!(&b[..], data);
    }
    let mut d = StreamDecoder::new();
    d.push_slice(data, |r| {
        if let Ok(f) = r {
            let mut b = [0u8; FRAME_LEN];
            encode(&f, &mut b).expect("a frame found in a stream encodes");
        }
    });
    assert!(d.buffered() < FRAME_LEN);
});
