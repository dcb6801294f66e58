//! Closed-loop runs of the docs/model.md §7 scenarios: every controller stays bounded with finite torque,
//! and in `sim1` the proposed controller tracks best on both joints.

use tlsmc_core::scenario::{experiment, sim1, sim2, ControllerKind};
use tlsmc_core::{Metrics, Plant, Record, Scenario};

fn run_all<const N: usize, P: Plant<N>>(s: &Scenario<N, P>) -> Vec<(ControllerKind, Record<N>, Metrics<N>)> {
    ControllerKind::ALL
        .iter()
        .map(|&k| {
            let r = s.run(k).unwrap_or_else(|e| panic!("{} / {}: {e}", s.name, k.name()));
            let m = r.metrics((5.0, 8.0)).unwrap();
            (k, r, m)
        })
        .collect()
}

fn assert_bounded<const N: usize>(name: &str, rec: &Record<N>, max_err_rad: f64) {
    assert_eq!(rec.len(), 10_000, "{name}: every sample recorded");
    let limit = rec.tau.iter().flat_map(|v| v.iter()).fold(0.0, |m: f64, v| m.max(v.abs()));
    assert!(limit.is_finite() && limit <= 200.0, "{name}: |τ| up to {limit}");
    let worst = rec.e.iter().flat_map(|v| v.iter()).fold(0.0, |m: f64, v| m.max(v.abs()));
    assert!(worst < max_err_rad, "{name}: |e| reached {worst} rad");
    for g in rec.gains.iter().flatten() {
        assert!(g.iter().all(|v| v.is_finite()), "{name}: a gain is not finite");
    }
}

#[test]
fn sim1_all_bounded_and_the_proposed_controller_tracks_best() {
    let runs = run_all(&sim1());
    for (k, rec, _) in &runs {
        // Start error is 0.1 rad on each joint; nobody may wander far beyond it.
        assert_bounded(k.name(), rec, 0.5);
    }
    let proposed = runs.iter().find(|r| r.0 == ControllerKind::Proposed).unwrap().2;
    for (k, _, m) in runs.iter().filter(|r| r.0 != ControllerKind::Proposed) {
        for j in 0..2 {
            assert!(
                proposed.ma_deg[j] < m.ma_deg[j],
                "joint {j}: proposed MA {} ≥ {} {}",
                proposed.ma_deg[j],
                k.name(),
                m.ma_deg[j]
            );
            assert!(
                proposed.rms_deg[j] < m.rms_deg[j],
                "joint {j}: proposed RMS {} ≥ {} {}",
                proposed.rms_deg[j],
                k.name(),
                m.rms_deg[j]
            );
        }
    }
}

#[test]
fn sim2_all_bounded_and_the_pulse_hits_joint_2() {
    let runs = run_all(&sim2());
    for (k, rec, _) in &runs {
        assert_bounded(k.name(), rec, 0.5);
        let on: Vec<_> = rec.t.iter().zip(&rec.tau_d).filter(|(_, d)| d[1] != 0.0).map(|(t, _)| *t).collect();
        assert_eq!(on.len(), 200, "{}: pulse lasts 0.2 s", k.name());
        assert!((on[0] - 6.0).abs() < 1e-9 && rec.tau_d.iter().all(|d| d[0] == 0.0));
    }
    // The proposed controller answers the pulse with its driving gain (paper's Fig. 8).
    let (_, rec, _) = runs.iter().find(|r| r.0 == ControllerKind::Proposed).unwrap();
    let k1_at = |t: f64| rec.gains[1][(t * 1000.0).round() as usize][1];
    assert!(
        k1_at(6.1) > 2.0 * k1_at(5.9),
        "K1 of joint 2: {} before, {} during",
        k1_at(5.9),
        k1_at(6.1)
    );
}

#[test]
fn experiment_all_bounded() {
    for (k, rec, m) in run_all(&experiment()) {
        assert_bounded(k.name(), &rec, 0.2);
        assert!(m.ma_deg[0] < 2.0, "{}: MA {}°", k.name(), m.ma_deg[0]);
        // The encoder is in the loop: what the controller saw is on the 2π/5760 grid.
        let q = 2.0 * std::f64::consts::PI / 5760.0;
        assert!(rec.theta_measured.iter().all(|v| ((v[0] / q) - (v[0] / q).round()).abs() < 1e-6));
    }
}

#[test]
fn a_run_that_fails_keeps_every_sample_recorded_before_it() {
    // An unlimited actuator and a TDE inertia 500× Table 2's (far outside ‖I − M⁻¹M̄‖ < 1) blow up.
    let mut s = sim1();
    let huge = nalgebra::Vector2::new(1e12, 1e12); // the largest limit accepted
    s.config.tau_max = huge;
    s.controllers = s.controllers.with_loop(s.config.ts, huge);
    s.controllers.proposed.m_bar = nalgebra::Vector2::new(5.0, 5.0);
    let failed = s.run(ControllerKind::Proposed).unwrap_err();
    let n = failed.record.len();
    assert!(n > 0 && n < 10_000, "{n} samples");
    assert!(failed.record.t.iter().enumerate().all(|(k, t)| (t - k as f64 * 1e-3).abs() < 1e-12));
    assert!(
        failed.record.e.iter().all(|e| e.iter().all(|v| v.is_finite())),
        "recorded samples are the finite ones"
    );
    assert!(
        matches!(
            failed.error,
            tlsmc_core::Error::Diverged { .. } | tlsmc_core::Error::NonFiniteOutput { .. }
        ),
        "{failed}"
    );
    assert!(failed.to_string().contains(&format!("after {n} recorded samples")));
}
