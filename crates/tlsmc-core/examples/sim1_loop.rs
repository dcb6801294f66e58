//! Runs sim1 many times with one controller: a target for profilers and `perf stat`.
//! `cargo run --release --example sim1_loop -- [RUNS] [CONTROLLER] [record|metrics]`
fn main() {
    let s = tlsmc_core::scenario::sim1();
    let n: usize = std::env::args().nth(1).and_then(|a| a.parse().ok()).unwrap_or(200);
    let kind = std::env::args()
        .nth(2)
        .and_then(|a| tlsmc_core::ControllerKind::parse(&a))
        .unwrap_or(tlsmc_core::ControllerKind::Proposed);
    let metrics_only = std::env::args().nth(3).is_some_and(|a| a == "metrics");
    let mut acc = 0.0;
    for _ in 0..n {
        if metrics_only {
            acc += s.run_metrics(kind, (5.0, 8.0), &mut |_, _| true).unwrap().rms_deg[0];
        } else {
            let r = s.run(kind).unwrap();
            acc += r.e[r.len() - 1][0];
        }
    }
    println!("{acc}");
}
