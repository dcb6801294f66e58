//! The authenticated frame (docs/protocol.md, "Authentication"). Input: one selector byte, then
//! frame bytes. Any input opened by a keyed side: no panic, and nothing is accepted that the key
//! did not seal. A frame-sized input that decodes (CRC fixed up first) is sealed: it opens to the
//! same frame, and with one byte changed (position and value from the selector and the input) it
//! is refused, whatever the change and whether or not the CRC is fixed up after it.
#![no_main]

use libfuzzer_sys::fuzz_target;
use tlsmc_wire::{decode, reseal, Authenticator, Key, Payload, FRAME_LEN, KEY_LEN};

fuzz_target!(|data: &[u8]| {
    let Some((&sel, rest)) = data.split_first() else { return };
    let key = Key::new(&[0xC3; KEY_LEN]);
    let mut target = Authenticator::new(key.clone());
    let mut loop_ = Authenticator::new(key);
    // Arbitrary bytes: refused (the key sealed none of them), never a panic.
    assert!(loop_.open(rest).is_err());
    assert!(target.open(rest).is_err());

    let mut b = [0u8; FRAME_LEN];
    let n = rest.len().min(FRAME_LEN);
    b[..n].copy_from_slice(&rest[..n]);
    reseal(&mut b);
    let Ok(f) = decode(&b) else { return };
    let (tx, rx) = match f.payload {
        Payload::State(_) => (&mut target, &mut loop_),
        Payload::Command(_) => {
            // The target has just sealed the state the command answers (when it names one).
            let mut st = [0u8; FRAME_LEN];
            st[8..12].copy_from_slice(&f.ack.to_le_bytes());
            target.seal(&mut st);
            (&mut loop_, &mut target)
        }
    };
    let mut sealed = b;
    tx.seal(&mut sealed);
    let opened = rx.open(&sealed);
    match f.payload {
        Payload::Command(_) if f.ack == 0 => assert!(opened.is_err(), "a command that answers nothing"),
        _ => assert_eq!(opened, Ok(f)),
    }
    let at = (usize::from(sel) * 7 + rest.len()) % FRAME_LEN;
    let flip = rest.get(at).copied().unwrap_or(sel) | 1;
    let mut altered = sealed;
    altered[at] ^= flip;
    assert!(rx.open(&altered).is_err(), "byte {at} changed, accepted");
    if sel & 0x80 != 0 {
        reseal(&mut altered);
        if altered != sealed {
            assert!(rx.open(&altered).is_err(), "byte {at} changed and CRC resealed, accepted");
        }
    }
});
