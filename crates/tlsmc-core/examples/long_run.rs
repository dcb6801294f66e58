//! Gain evolution of the proposed controller over a long run with random pulses (docs/model.md §7
//! `long-run`, the paper's Figs. 14–15), the paper's unbounded laws beside the bounded option.
//! `cargo run --release --example long_run -- [SECONDS=3600] [SEED=0] [WINDOW=300]`
use tlsmc_core::scenario::{long_run, long_run_bounded, LONG_RUN_GAIN_BOUNDS};
use tlsmc_core::{ControllerKind, Record};

fn main() {
    let mut args = std::env::args().skip(1);
    let duration: f64 = args.next().and_then(|a| a.parse().ok()).unwrap_or(3600.0);
    let seed: u64 = args.next().and_then(|a| a.parse().ok()).unwrap_or(0);
    let window: f64 = args.next().and_then(|a| a.parse().ok()).unwrap_or(300.0);
    let free = long_run(duration, seed).expect("valid long-run");
    println!(
        "long-run: {duration} s, seed {seed}, {} pulses; bounds {LONG_RUN_GAIN_BOUNDS:?}",
        free.disturbance.pulses().len()
    );
    let runs = [
        ("unbounded", free.run(ControllerKind::Proposed).expect("runs")),
        (
            "bounded",
            long_run_bounded(duration, seed)
                .expect("valid")
                .run(ControllerKind::Proposed)
                .expect("runs"),
        ),
    ];
    println!(
        "{:>10} {:>8} {:>9} {:>9} {:>9} {:>9} {:>9}",
        "", "t_end s", "K0 max", "K1 max", "K2 max", "K0 end", "RMS deg"
    );
    for (name, rec) in &runs {
        let per = ((window / 1e-3).round() as usize).min(rec.len());
        for lo in (0..rec.len()).step_by(per) {
            let hi = (lo + per).min(rec.len());
            println!(
                "{name:>10} {:>8.0} {:>9.3} {:>9.2} {:>9.2} {:>9.3} {:>9.4}",
                rec.t[hi - 1] + 1e-3,
                max(rec, 0, lo, hi),
                max(rec, 1, lo, hi),
                max(rec, 2, lo, hi),
                rec.gains[0][hi - 1][0],
                rms(rec, lo, hi)
            );
        }
    }
    let whole = |r: &Record<1>| r.metrics((5.0, duration)).expect("window").rms_deg[0];
    let (a, b) = (whole(&runs[0].1), whole(&runs[1].1));
    println!("RMS over 5 s – end: unbounded {a:.4} deg, bounded {b:.4} deg, ratio {:.2}", b / a);
}

fn max(rec: &Record<1>, gain: usize, lo: usize, hi: usize) -> f64 {
    rec.gains[gain][lo..hi].iter().map(|v| v[0]).fold(f64::MIN, f64::max)
}

fn rms(rec: &Record<1>, lo: usize, hi: usize) -> f64 {
    (rec.e[lo..hi].iter().map(|e| e[0] * e[0]).sum::<f64>() / (hi - lo) as f64)
        .sqrt()
        .to_degrees()
}
