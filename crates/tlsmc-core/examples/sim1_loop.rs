//! Runs sim1 many times with one controller: a target for profilers and `perf stat`.
//! `cargo run --release --example sim1_loop -- [RUNS] [CONTROLLER]`
fn main() {
    let s = tlsmc_core::scenario::sim1();
    let n: usize = std::env::args().nth(1).and_then(|a| a.parse().ok()).unwrap_or(200);
    let kind = std::env::args()
        .nth(2)
        .and_then(|a| tlsmc_core::ControllerKind::parse(&a))
        .unwrap_or(tlsmc_core::ControllerKind::Proposed);
    let mut acc = 0.0;
    for _ in 0..n {
        let r = s.run(kind).unwrap();
        acc += r.e[r.len() - 1][0];
    }
    println!("{acc}");
}
