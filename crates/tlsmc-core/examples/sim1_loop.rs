//! Runs sim1 with the proposed controller many times (a target for profilers).
fn main() {
    let s = tlsmc_core::scenario::sim1();
    let n: usize = std::env::args().nth(1).and_then(|a| a.parse().ok()).unwrap_or(200);
    let mut acc = 0.0;
    for _ in 0..n {
        let r = s.run(tlsmc_core::ControllerKind::Proposed).unwrap();
        acc += r.e[r.len() - 1][0];
    }
    println!("{acc}");
}
