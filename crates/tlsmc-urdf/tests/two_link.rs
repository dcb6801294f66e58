//! The paper's 2-DOF arm written as a URDF (tests/data/two_link.urdf) is the built-in `TwoLink`:
//! the same acceleration to 1e-12 on random states, and the same `sim1` closed loops.

use nalgebra::{Vector2, Vector3};
use proptest::prelude::*;
use tlsmc_core::scenario::{sim1, ControllerKind};
use tlsmc_core::{Arm, ArmOptions, Metrics, Plant, Scenario, TwoLink, TwoLinkParams};

fn urdf_arm() -> Arm<2> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/two_link.urdf");
    let spec = tlsmc_urdf::load(path, &tlsmc_urdf::Options::default()).unwrap();
    assert_eq!(spec.joint_names(), ["joint1", "joint2"]);
    let options = ArmOptions {
        gravity: Vector3::new(0.0, -9.81, 0.0),
        ..ArmOptions::default()
    };
    tlsmc_urdf::arm::<2>(&spec, path, options).unwrap()
}

fn v2() -> impl Strategy<Value = Vector2<f64>> {
    (-4.0..4.0f64, -4.0..4.0f64).prop_map(|(a, b)| Vector2::new(a, b))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(1000))]

    #[test]
    fn acceleration_equals_two_links(q in v2(), qd in v2(), tau in v2(), d in v2()) {
        let (arm, two) = (urdf_arm(), TwoLink::default());
        let (tau, d) = (tau * 50.0, d * 10.0);
        let got = arm.acceleration(&q, &qd, &tau, &d);
        let want = two.acceleration(&q, &qd, &tau, &d);
        prop_assert!((got - want).norm() <= 1e-12 * want.norm().max(1.0), "{got} vs {want}");
        prop_assert!((arm.mass_matrix(&q) - two.mass_matrix(&q)).amax() < 1e-15);
        // TwoLink's bias holds friction too; the rigid-body nle does not.
        let nle = arm.nonlinear_effects(&q, &qd) + arm.friction_torque(&qd);
        prop_assert!((nle - two.bias(&q, &qd)).norm() <= 1e-12 * (1.0 + nle.norm()));
    }
}

/// `sim1` with the URDF arm as the plant: the runs are the built-in ones to roundoff. Three of
/// the four laws switch on `sgn(s)`, which makes the closed loop amplify roundoff: their runs
/// part after about a second, and a 1e-15 relative change of TwoLink's own `m1` moves their
/// 5–8 s metrics as much (measured: RLTDE 1.3 %, PPPD 50 %, Proposed 49 %). So: the first
/// 0.5 s agree to 1e-12 rad for every law, MLTDE (smooth) agrees over the whole run, and the
/// switching laws' metrics stay within three times the spread of that nudge.
#[test]
fn sim1_runs_are_the_built_in_ones() {
    let built_in = sim1();
    let from_urdf = Scenario {
        plant: urdf_arm(),
        reference: built_in.reference,
        disturbance: built_in.disturbance.clone(),
        config: built_in.config,
        controllers: built_in.controllers,
        name: "sim1 (URDF)".into(),
    };
    let mut nudged = built_in.clone();
    nudged.plant = TwoLink::new(TwoLinkParams {
        m1: 10.0 * (1.0 + 1e-15),
        ..TwoLinkParams::default()
    })
    .unwrap();
    let rel = |a: &Metrics<2>, b: &Metrics<2>| (a.ma_deg - b.ma_deg).amax().max((a.rms_deg - b.rms_deg).amax()) / a.rms_deg.amin();
    for kind in ControllerKind::ALL {
        let (ra, rb) = (built_in.run(kind).unwrap(), from_urdf.run(kind).unwrap());
        let early = (0..500).map(|i| (ra.theta[i] - rb.theta[i]).amax()).fold(0.0, f64::max);
        assert!(early < 1e-12, "{}: |Δθ| {early} in the first 0.5 s", kind.name());
        let (a, b) = (ra.metrics((5.0, 8.0)).unwrap(), rb.metrics((5.0, 8.0)).unwrap());
        let spread = rel(&a, &nudged.run(kind).unwrap().metrics((5.0, 8.0)).unwrap());
        if kind == ControllerKind::Mltde {
            assert!(rel(&a, &b) < 1e-10, "MLTDE: {}", rel(&a, &b));
        } else {
            assert!(
                rel(&a, &b) <= 3.0 * spread,
                "{}: {} vs nudge spread {spread}",
                kind.name(),
                rel(&a, &b)
            );
        }
    }
}
