//! criterion benches of what a key costs per frame: encode then seal against encode alone (the
//! sender), open then decode against decode alone (the receiver). Figures: BENCHMARKS.md §21.

use std::hint::black_box;

use criterion::Criterion;
use tlsmc_wire::{decode, encode, Authenticator, Frame, Key, Payload, StatePayload, Status, FRAME_LEN, KEY_LEN};

fn state(seq: u32) -> Frame {
    Frame {
        seq,
        ack: 41,
        ack_delay_us: 120,
        timestamp_us: 1_234_567,
        run: 0xA1B2_C3D4,
        boot: 0x0123_4567_89AB_CDEF,
        joints: 7,
        payload: Payload::State(StatePayload {
            theta: [0.1, -0.2, 0.3, -0.4, 0.5, -0.6, 0.7],
            theta_dot: [1.0; 7],
            tau: [2.0; 7],
            applied: 40,
            status: Status::empty(),
        }),
    }
}

fn main() {
    let mut c = Criterion::default().configure_from_args();
    let key = Key::new(&[0x5A; KEY_LEN]);
    let mut tx = Authenticator::new(key.clone());
    let rx = Authenticator::new(key);
    let f = state(42);
    let mut g = c.benchmark_group("frame");
    g.bench_function("encode", |b| {
        let mut out = [0u8; FRAME_LEN];
        b.iter(|| encode(black_box(&f), &mut out).unwrap());
    });
    g.bench_function("encode+seal", |b| {
        let mut out = [0u8; FRAME_LEN];
        b.iter(|| {
            encode(black_box(&f), &mut out).unwrap();
            tx.seal(&mut out);
        });
    });
    let mut plain = [0u8; FRAME_LEN];
    encode(&f, &mut plain).unwrap();
    let mut sealed = plain;
    let mut signer = Authenticator::new(Key::new(&[0x5A; KEY_LEN]));
    signer.seal(&mut sealed);
    g.bench_function("decode", |b| b.iter(|| decode(black_box(&plain)).unwrap()));
    g.bench_function("open+decode", |b| b.iter(|| rx.open(black_box(&sealed)).unwrap()));
    g.finish();
    c.final_summary();
}
