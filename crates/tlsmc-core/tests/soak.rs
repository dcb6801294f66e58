//! Long-run soak (issue 5): `long-run` (docs/model.md §7) for 600 s with seeded random disturbance pulses.
//! Shows how each adapted gain of the paper's law evolves, and that the bounded option keeps
//! every gain inside its bound with tracking no worse than 1.5× the unbounded run's RMS.

use tlsmc_core::scenario::{long_run, long_run_bounded, ControllerKind, LONG_RUN_GAIN_BOUNDS};
use tlsmc_core::Record;

const DURATION: f64 = 600.0;

fn max_over(rec: &Record<1>, gain: usize, from: f64, to: f64) -> f64 {
    rec.t
        .iter()
        .zip(&rec.gains[gain])
        .filter(|(t, _)| (from..to).contains(*t))
        .map(|(_, g)| g[0])
        .fold(f64::MIN, f64::max)
}

#[test]
fn long_run_unbounded_and_bounded() {
    let s = long_run(DURATION, 0).unwrap();
    assert!(s.disturbance.pulses().len() > 80, "about 0.2 pulses/s expected");
    let free = s.run(ControllerKind::Proposed).unwrap();
    let bounded = long_run_bounded(DURATION, 0).unwrap().run(ControllerKind::Proposed).unwrap();
    assert_eq!(free.len(), 600_000);
    assert_eq!(bounded.len(), 600_000, "no sample lost");

    // The paper's unbounded law: does K0 drift? Compare the peaks of the two halves of the run.
    let half = DURATION / 2.0;
    for (g, name) in ["K0", "K1", "K2"].iter().enumerate() {
        let (first, second) = (max_over(&free, g, 0.0, half), max_over(&free, g, half, DURATION));
        println!("unbounded {name}: max {first:.3} in the first half, {second:.3} in the second");
        assert!(
            second.is_finite() && second < 1.1 * first,
            "{name} drifts upward: {first} then {second}"
        );
    }

    // The bounded option keeps every gain inside k̄ + bound (K0 = k̄0 + ǩ0² ≤ k̄0 + b0²).
    let p = s.controllers.proposed;
    let [b0, b1, b2] = LONG_RUN_GAIN_BOUNDS;
    let caps = [p.k0_bar[0] + b0 * b0, p.k1_bar[0] + b1, p.k2_bar[0] + b2];
    for (g, cap) in caps.iter().enumerate() {
        let peak = max_over(&bounded, g, 0.0, DURATION);
        assert!(peak <= cap + 1e-12, "gain {g} reached {peak} > {cap}");
        assert!(
            max_over(&free, g, 0.0, DURATION) > *cap,
            "bound on gain {g} never active; the test would prove nothing"
        );
    }
    let window = (5.0, DURATION);
    let (rms_free, rms_bounded) = (
        free.metrics(window).unwrap().rms_deg[0],
        bounded.metrics(window).unwrap().rms_deg[0],
    );
    println!("RMS over 5–600 s: unbounded {rms_free:.4}°, bounded {rms_bounded:.4}°");
    assert!(rms_bounded <= 1.5 * rms_free, "bounded {rms_bounded} vs unbounded {rms_free}");
}
