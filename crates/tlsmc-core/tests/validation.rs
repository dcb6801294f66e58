//! Bad parameters are refused at construction, and bad inputs at a step, with errors that name
//! the parameter, its value and the rule; a refused step leaves the controller untouched.

use nalgebra::{Vector1, Vector2};
use tlsmc_core::{
    AnyController, Controller, ControllerKind, ControllerSet, Error, Measurement, Mltde, MltdeParams, Pppd, PppdParams, Proposed,
    ProposedParams, Reference, Rltde, RltdeParams,
};

fn msg<T: std::fmt::Debug>(r: Result<T, Error>) -> String {
    r.unwrap_err().to_string()
}

#[test]
fn proposed_parameter_rules() {
    let d = ProposedParams::<2>::default();
    let cases: Vec<(ProposedParams<2>, &str)> = vec![
        (ProposedParams { p1: 4, ..d }, "parameter `p1` = 4: must be a positive odd integer"),
        (ProposedParams { p1: 7, ..d }, "parameter `p1` = 7: must satisfy q1 < p1 < 2·q1"),
        (ProposedParams { p2: 5, q2: 3, ..d }, "parameter `p2` = 5: must satisfy p2 < q2"),
        (
            ProposedParams {
                m_bar: Vector2::new(0.01, 0.0),
                ..d
            },
            "parameter `m_bar[1]` = 0: must be finite and > 0",
        ),
        (
            ProposedParams {
                k0_bar: Vector2::new(-5.0, 5.0),
                ..d
            },
            "parameter `k0_bar[0]` = -5: must be finite and > 0",
        ),
        (
            ProposedParams {
                k1_bar: Vector2::new(30.0, f64::NAN),
                ..d
            },
            "parameter `k1_bar[1]` = NaN: must be finite and ≥ 0",
        ),
        (
            ProposedParams {
                xi_s: Vector2::new(f64::INFINITY, 1.0),
                ..d
            },
            "parameter `xi_s[0]` = inf: must be finite and ≥ 0",
        ),
        (
            ProposedParams {
                eta2: Vector2::new(-1.0, 1.0),
                ..d
            },
            "parameter `eta2[0]` = -1: must be finite and ≥ 0",
        ),
        (ProposedParams { ts: 0.0, ..d }, "parameter `ts` = 0: must be finite and > 0"),
        (ProposedParams { ts: -1e-3, ..d }, "parameter `ts` = -0.001: must be finite and > 0"),
        (
            ProposedParams {
                tau_max: Vector2::new(200.0, 0.0),
                ..d
            },
            "parameter `tau_max[1]` = 0: must be finite and > 0",
        ),
        (
            ProposedParams {
                boundary_layer: Some(Vector2::new(0.0, 1.0)),
                ..d
            },
            "parameter `boundary_layer[0]` = 0",
        ),
        (
            ProposedParams {
                k2_var_max: Some(Vector2::new(1.0, -1.0)),
                ..d
            },
            "parameter `k2_var_max[1]` = -1",
        ),
        (ProposedParams { ts: 0.1, ..d }, "parameter `eta2[0]` = 35: must satisfy ts·η < 1"),
    ];
    for (p, want) in cases {
        let got = msg(Proposed::new(p));
        assert!(got.contains(want), "got {got:?}, want {want:?}");
    }
}

#[test]
fn comparison_controller_rules() {
    let r = RltdeParams::<2>::default();
    assert!(msg(Rltde::new(RltdeParams { chi: 0.0, ..r })).contains("`chi` = 0: must be finite and > 0"));
    assert!(msg(Rltde::new(RltdeParams {
        alpha: Vector2::new(0.6, 0.0),
        ..r
    }))
    .contains("`alpha[1]` = 0"));
    assert!(msg(Rltde::new(RltdeParams {
        kc2_init: Vector2::new(-1.0, 0.0),
        ..r
    }))
    .contains("`kc2_init[0]` = -1"));
    let m = MltdeParams::<2>::default();
    assert!(msg(Mltde::new(MltdeParams {
        m_bar_min: Vector2::new(0.0, 0.01),
        ..m
    }))
    .contains("`m_bar_min[0]` = 0"));
    assert!(msg(Mltde::new(MltdeParams {
        m_bar_max: Some(Vector2::new(0.001, 1.0)),
        ..m
    }))
    .contains("`m_bar_max[0]` = 0.001: must be ≥ m_bar_min"));
    let p = PppdParams::<2>::default();
    assert!(msg(Pppd::new(PppdParams { kappa: 0.0, ..p })).contains("`kappa` = 0: must be in (0, 1]"));
    assert!(msg(Pppd::new(PppdParams { kappa: 1.5, ..p })).contains("`kappa` = 1.5"));
    assert!(msg(Pppd::new(PppdParams { rho0: p.rho_inf, ..p })).contains("must be > rho_inf"));
    assert!(msg(Pppd::new(PppdParams {
        kp: Vector2::new(-1.0, 0.0),
        ..p
    }))
    .contains("`kp[0]` = -1"));
}

fn all_controllers() -> Vec<AnyController<1>> {
    let set = ControllerSet::<1>::default();
    ControllerKind::ALL.iter().map(|&k| set.build(k).unwrap()).collect()
}

fn good() -> (Measurement<1>, Reference<1>) {
    (
        Measurement {
            theta: Vector1::new(0.1),
            theta_dot: Vector1::new(0.2),
        },
        Reference {
            theta: Vector1::new(0.0),
            theta_dot: Vector1::new(0.1),
            theta_ddot: Vector1::new(0.0),
        },
    )
}

#[test]
fn non_finite_inputs_are_refused_and_leave_the_state_alone() {
    for mut c in all_controllers() {
        let (y, r) = good();
        c.step(0.0, &y, &r).unwrap();
        let before = c.clone();
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let mut y2 = y;
            y2.theta[0] = bad;
            let e = c.step(0.001, &y2, &r).unwrap_err();
            assert!(matches!(e, Error::NonFiniteInput { name: "theta", .. }), "{}: {e}", c.name());
            assert!(e.to_string().starts_with("input `theta[0]` = "), "{e}");
            let mut y3 = y;
            y3.theta_dot[0] = bad;
            assert!(msg(c.step(0.001, &y3, &r)).contains("`theta_dot[0]`"));
            let mut r2 = r;
            r2.theta_ddot[0] = bad;
            assert!(msg(c.step(0.001, &y, &r2)).contains("`theta_d_ddot[0]`"));
            assert_eq!(c, before, "{} changed state on a refused step", c.name());
        }
        let e = c.step(-0.5, &y, &r).unwrap_err();
        assert!(matches!(e, Error::TimeWentBackwards { .. }), "{e}");
        assert!(msg(c.step(f64::NAN, &y, &r)).contains("input `t` = NaN"));
        assert_eq!(c, before);
        // And the controller carries on normally afterwards.
        assert!(c.step(0.001, &y, &r).unwrap()[0].is_finite());
    }
}

#[test]
fn kinds_parse_by_name() {
    assert_eq!(ControllerKind::parse("proposed"), Some(ControllerKind::Proposed));
    assert_eq!(ControllerKind::parse("RLTDE"), Some(ControllerKind::Rltde));
    assert_eq!(ControllerKind::parse("Mltde"), Some(ControllerKind::Mltde));
    assert_eq!(ControllerKind::parse("pppd"), Some(ControllerKind::Pppd));
    assert_eq!(ControllerKind::parse("pid"), None);
}

#[test]
fn a_runaway_unbounded_gain_is_refused_not_turned_into_nan_and_bounds_prevent_it() {
    // Far outside any plausible motion the paper's law (16) runs away: ǩ0 → −∞, K0 = k̄0 + ǩ0².
    let y = Measurement {
        theta: Vector1::new(1e3),
        theta_dot: Vector1::new(1e4),
    };
    let r = Reference {
        theta: Vector1::new(0.0),
        theta_dot: Vector1::new(0.0),
        theta_ddot: Vector1::new(0.0),
    };
    let mut c = Proposed::<1>::new(ProposedParams::default()).unwrap();
    let mut refused_at = None;
    for k in 0..1000 {
        let before = c.clone();
        match c.step(f64::from(k) * 1e-3, &y, &r) {
            Ok(tau) => assert!(tau[0].is_finite() && tau[0].abs() <= 200.0),
            Err(e) => {
                assert!(matches!(e, Error::NonFiniteOutput { .. }), "{e}");
                assert!(e.to_string().contains("came out not finite; the step was refused"), "{e}");
                assert_eq!(c, before);
                refused_at = Some(k);
                break;
            }
        }
    }
    assert!(refused_at.is_some(), "the unbounded law should overflow here");
    let mut bounded = Proposed::<1>::new(ProposedParams {
        k0_var_max: Some(Vector1::new(10.0)),
        k1_var_max: Some(Vector1::new(1e3)),
        k2_var_max: Some(Vector1::new(1e3)),
        ..ProposedParams::default()
    })
    .unwrap();
    for k in 0..1000 {
        assert!(bounded.step(f64::from(k) * 1e-3, &y, &r).unwrap()[0].is_finite());
    }
}
