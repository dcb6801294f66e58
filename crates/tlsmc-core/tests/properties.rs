//! Property tests (issue 5): for any finite measurement and reference in wide ranges, every
//! controller's torque is finite and inside its limit, every adapted gain is finite, and with
//! gain bounds set the gains stay inside them.
//!
//! "Wide" has two tiers. Up to ±10 rad of position, a tracking error up to ±1 rad, ±100 rad/s
//! and ±10³ rad/s², every step of the paper's laws succeeds. (A larger error held for tens of
//! samples is already enough for law (16) to run away: docs/safety.md gives the measured
//! threshold; a ±10 rad error drawn here made `k1_var` overflow at step 36.) Far beyond (±10³ rad, ±10⁴ rad/s) the paper's unbounded sliding-gain
//! law (16) can run away (ǩ0 → −∞ makes K0 = k̄0 + ǩ0² and |s| grow together) until a gain
//! overflows: then the step is refused with `NonFiniteOutput` and the controller keeps its last
//! finite state, never a NaN torque. With the gain bounds set, every step succeeds at any range.

use nalgebra::Vector2;
use proptest::prelude::*;
use tlsmc_core::{
    AnyController, Controller, ControllerKind, ControllerSet, Measurement, Mltde, MltdeParams, Proposed, ProposedParams, Reference, Rltde,
    RltdeParams,
};

/// One sample's inputs: positions up to `±p` rad, velocities `±v` rad/s, accelerations `±a`.
fn sample(p: f64, v: f64, a: f64) -> impl Strategy<Value = (Measurement<2>, Reference<2>)> {
    let pos = move || prop::array::uniform2(-p..p);
    let vel = move || prop::array::uniform2(-v..v);
    (pos(), vel(), pos(), vel(), prop::array::uniform2(-a..a)).prop_map(|(th, w, thd, wd, ad)| {
        (
            Measurement {
                theta: Vector2::from(th),
                theta_dot: Vector2::from(w),
            },
            Reference {
                theta: Vector2::from(thd),
                theta_dot: Vector2::from(wd),
                theta_ddot: Vector2::from(ad),
            },
        )
    })
}

/// Near the reference as well as far from it, so the small-error branches are visited too.
fn sequence(p: f64, v: f64, a: f64) -> impl Strategy<Value = Vec<(Measurement<2>, Reference<2>)>> {
    prop::collection::vec(
        prop_oneof![
            sample(p, v, a),
            sample(p, v, a).prop_map(|(mut y, r)| {
                y.theta = r.theta + y.theta * 1e-6;
                y.theta_dot = r.theta_dot + y.theta_dot * 1e-6;
                (y, r)
            })
        ],
        1..60,
    )
}

fn check_run(c: &mut AnyController<2>, seq: &[(Measurement<2>, Reference<2>)]) -> Result<(), TestCaseError> {
    let limit = c.torque_limit();
    for (k, (y, r)) in seq.iter().enumerate() {
        let tau = c
            .step(k as f64 * 1e-3, y, r)
            .map_err(|e| TestCaseError::fail(format!("{} step {k}: {e}", c.name())))?;
        for i in 0..2 {
            prop_assert!(
                tau[i].is_finite() && tau[i].abs() <= limit[i],
                "{} step {k}: τ = {}",
                c.name(),
                tau[i]
            );
        }
        let tel = c.telemetry();
        for g in &tel.gains {
            prop_assert!(g.iter().all(|v| v.is_finite()), "{} step {k}: gain {g}", c.name());
        }
        prop_assert!(tel.s.iter().chain(tel.tde.iter()).all(|v| v.is_finite()));
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn torque_is_finite_and_limited_and_gains_finite(seq in sequence(10.0, 100.0, 1e3).prop_map(|mut seq| {
        // The tracking error within ±1 rad (below the runaway threshold of law (16)).
        for (y, r) in &mut seq {
            y.theta = r.theta + (y.theta - r.theta) / 20.0;
        }
        seq
    })) {
        let set = ControllerSet::<2>::default();
        for kind in ControllerKind::ALL {
            check_run(&mut set.build(kind).unwrap(), &seq)?;
        }
    }

    #[test]
    fn far_out_a_step_is_finite_or_refused_without_changing_state(seq in sequence(1e3, 1e4, 1e6)) {
        let set = ControllerSet::<2>::default();
        for kind in ControllerKind::ALL {
            let mut c = set.build(kind).unwrap();
            let limit = c.torque_limit();
            for (k, (y, r)) in seq.iter().enumerate() {
                let before = c.clone();
                match c.step(k as f64 * 1e-3, y, r) {
                    Ok(tau) => prop_assert!(tau.iter().zip(limit.iter()).all(|(t, m)| t.is_finite() && t.abs() <= *m)),
                    Err(tlsmc_core::Error::NonFiniteOutput { .. }) => prop_assert_eq!(&c, &before),
                    Err(e) => prop_assert!(false, "{}: unexpected {e}", c.name()),
                }
                prop_assert!(c.telemetry().gains.iter().all(|g| g.iter().all(|v| v.is_finite())));
            }
        }
    }

    #[test]
    fn bounded_gains_stay_inside_their_bounds(seq in sequence(1e3, 1e4, 1e6), b0 in 0.0..3.0f64, b1 in 0.0..50.0f64, b2 in 0.0..50.0f64) {
        let mut p = Proposed::<2>::new(ProposedParams {
            k0_var_max: Some(Vector2::new(b0, b0)),
            k1_var_max: Some(Vector2::new(b1, b1)),
            k2_var_max: Some(Vector2::new(b2, b2)),
            ..ProposedParams::default()
        }).unwrap();
        let mut r = Rltde::<2>::new(RltdeParams { kc2_max: Some(Vector2::new(b1, b1)), ..RltdeParams::default() }).unwrap();
        let mut m = Mltde::<2>::new(MltdeParams { m_bar_max: Some(Vector2::new(0.01 + b0, 0.01 + b0)), ..MltdeParams::default() }).unwrap();
        for (k, (y, rf)) in seq.iter().enumerate() {
            let t = k as f64 * 1e-3;
            p.step(t, y, rf).unwrap();
            r.step(t, y, rf).unwrap();
            m.step(t, y, rf).unwrap();
            let [k0v, k1v, k2v] = p.variation_gains();
            prop_assert!(k0v.iter().all(|v| v.abs() <= b0) && k1v.iter().all(|v| v.abs() <= b1) && k2v.iter().all(|v| v.abs() <= b2));
            // Each step reports the gains it used: K0 = k̄0 + ǩ0² ≤ k̄0 + b0², K1 ≤ k̄1 + b1, K2 ≤ k̄2 + b2.
            let g = p.telemetry().gains;
            prop_assert!(g[0].iter().all(|v| *v <= 5.0 + b0 * b0 + 1e-12) && g[1].iter().all(|v| *v <= 30.0 + b1) && g[2].iter().all(|v| *v <= 5.0 + b2));
            prop_assert!(r.telemetry().gains[0].iter().all(|v| (0.0..=b1.max(10.0)).contains(v)));
            prop_assert!(m.telemetry().gains[0].iter().all(|v| (0.01..=0.01 + b0).contains(v)));
        }
    }
}
