//! Gain evolution of the proposed controller over a long run with random pulses (SPEC §7
//! `long-run`, the paper's Figs. 14–15). `cargo run --release --example long_run -- 3600 [seed]`
use tlsmc_core::scenario::long_run;
use tlsmc_core::ControllerKind;

fn main() {
    let mut args = std::env::args().skip(1);
    let duration: f64 = args.next().and_then(|a| a.parse().ok()).unwrap_or(600.0);
    let seed: u64 = args.next().and_then(|a| a.parse().ok()).unwrap_or(0);
    let s = long_run(duration, seed).expect("valid long-run");
    println!("{} pulses over {duration} s (seed {seed})", s.disturbance.pulses().len());
    let rec = s.run(ControllerKind::Proposed).expect("runs");
    let per = 60_000.min(rec.len());
    println!(
        "{:>8} {:>10} {:>10} {:>10} {:>10} {:>10}",
        "t_end", "K0 max", "K1 max", "K2 max", "K0 end", "RMS deg"
    );
    for (w, chunk) in rec.e.chunks(per).enumerate() {
        let lo = w * per;
        let hi = lo + chunk.len();
        let max = |g: usize| rec.gains[g][lo..hi].iter().map(|v| v[0]).fold(f64::MIN, f64::max);
        let rms = (chunk.iter().map(|e| e[0] * e[0]).sum::<f64>() / chunk.len() as f64)
            .sqrt()
            .to_degrees();
        println!(
            "{:>8.0} {:>10.3} {:>10.2} {:>10.2} {:>10.3} {:>10.4}",
            rec.t[hi - 1],
            max(0),
            max(1),
            max(2),
            rec.gains[0][hi - 1][0],
            rms
        );
    }
}
