//! Times RNEA, CRBA and ABA on the shipped arms exactly as benches/pinocchio/bench.cpp times
//! Pinocchio (64 pseudo-random states in turn, best of BATCHES batches of CALLS calls), so the two can be
//! run one after the other and compared line by line: `cargo run --release -p tlsmc-urdf --example
//! time_dynamics`. The criterion figures come from benches/dynamics.rs.
use std::hint::black_box;
use std::time::Instant;

use nalgebra::{SVector, Vector3};
use tlsmc_core::rbd::Model;

/// Best of `BATCHES` batches of `CALLS` calls (environment; default 7 × 100k), as bench.cpp.
fn ns_per_call(mut f: impl FnMut(usize)) -> f64 {
    let env = |name: &str, default: usize| std::env::var(name).ok().and_then(|v| v.parse().ok()).unwrap_or(default);
    let (batches, calls) = (env("BATCHES", 7), env("CALLS", 100_000));
    let mut best = f64::INFINITY;
    for _ in 0..batches {
        let t0 = Instant::now();
        for k in 0..calls {
            f(k);
        }
        best = best.min(t0.elapsed().as_secs_f64() * 1e9 / calls as f64);
    }
    best
}

fn run<const N: usize>(name: &str, rel: &str, tip: Option<&str>) {
    let path = format!("{}/../../python/tlsmc/models/{rel}", env!("CARGO_MANIFEST_DIR"));
    let options = tlsmc_urdf::Options {
        tip: tip.map(str::to_owned),
        ..tlsmc_urdf::Options::default()
    };
    let spec = tlsmc_urdf::load(path, &options).expect("shipped model loads");
    let model = Model::<N>::new(&spec, Vector3::new(0.0, 0.0, -9.81)).expect("shipped model builds");
    let mut rng = tlsmc_core::disturbance::SplitMix64(7);
    let xs: Vec<[SVector<f64, N>; 3]> = (0..64)
        .map(|_| core::array::from_fn(|_| SVector::from_fn(|_, _| 6.0 * rng.uniform() - 3.0)))
        .collect();
    let mut sink = 0.0;
    let rnea = ns_per_call(|k| {
        let [q, qd, qdd] = black_box(&xs[k & 63]);
        sink += model.inverse_dynamics(q, qd, qdd)[0];
    });
    let crba = ns_per_call(|k| sink += model.mass_matrix(black_box(&xs[k & 63][0]))[(0, 0)]);
    let aba = ns_per_call(|k| {
        let [q, qd, tau] = black_box(&xs[k & 63]);
        sink += model.forward_dynamics(q, qd, tau)[0];
    });
    println!("{name} ({N} joints): rnea {rnea:.0} ns, crba {crba:.0} ns, aba {aba:.0} ns (sink {sink:.6e})");
}

fn main() {
    run::<6>("ur5", "ur5/ur5.urdf", None);
    run::<7>("panda", "panda/panda.urdf", Some("panda_hand"));
    run::<7>("iiwa", "iiwa/iiwa.urdf", None);
}
