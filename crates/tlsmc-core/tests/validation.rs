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

/// Values from zero to absurd, denormals included.
const EXTREMES: [f64; 9] = [0.0, 5e-324, 1e-300, 1e-12, 1e-3, 1.0, 1e3, 1e12, 1e300];

/// Every real-valued parameter of each controller, as a setter on a 1-joint parameter set.
type Setter = (&'static str, fn(&mut ControllerSet<1>, f64));

fn setters() -> Vec<Setter> {
    vec![
        ("m_bar", |s, x| s.proposed.m_bar = Vector1::new(x)),
        ("k0_bar", |s, x| s.proposed.k0_bar = Vector1::new(x)),
        ("k1_bar", |s, x| s.proposed.k1_bar = Vector1::new(x)),
        ("k2_bar", |s, x| s.proposed.k2_bar = Vector1::new(x)),
        ("eta0", |s, x| s.proposed.eta0 = Vector1::new(x)),
        ("eta1", |s, x| s.proposed.eta1 = Vector1::new(x)),
        ("eta2", |s, x| s.proposed.eta2 = Vector1::new(x)),
        ("xi_s", |s, x| s.proposed.xi_s = Vector1::new(x)),
        ("xi_e", |s, x| s.proposed.xi_e = Vector1::new(x)),
        ("xi_0", |s, x| s.proposed.xi_0 = Vector1::new(x)),
        ("boundary_layer", |s, x| s.proposed.boundary_layer = Some(Vector1::new(x))),
        ("tau_max", |s, x| s.proposed.tau_max = Vector1::new(x)),
        ("m_bar", |s, x| s.rltde.m_bar = Vector1::new(x)),
        ("kc0", |s, x| s.rltde.kc0 = Vector1::new(x)),
        ("kc1", |s, x| s.rltde.kc1 = Vector1::new(x)),
        ("kc2_init", |s, x| s.rltde.kc2_init = Vector1::new(x)),
        ("chi", |s, x| s.rltde.chi = x),
        ("phi", |s, x| s.rltde.phi = Vector1::new(x)),
        ("alpha", |s, x| s.rltde.alpha = Vector1::new(x)),
        ("tau_max", |s, x| s.rltde.tau_max = Vector1::new(x)),
        ("m_bar_min", |s, x| s.mltde.m_bar_min = Vector1::new(x)),
        ("k0", |s, x| s.mltde.k0 = Vector1::new(x)),
        ("alpha", |s, x| s.mltde.alpha = Vector1::new(x)),
        ("delta", |s, x| s.mltde.delta = Vector1::new(x)),
        ("tau_max", |s, x| s.mltde.tau_max = Vector1::new(x)),
        ("rho0", |s, x| s.pppd.rho0 = Vector1::new(x)),
        ("rho_inf", |s, x| s.pppd.rho_inf = Vector1::new(x)),
        ("gamma", |s, x| s.pppd.gamma = x),
        ("kappa", |s, x| s.pppd.kappa = x),
        ("kv", |s, x| s.pppd.kv = Vector1::new(x)),
        ("kp", |s, x| s.pppd.kp = Vector1::new(x)),
        ("k_eps", |s, x| s.pppd.k_eps = Vector1::new(x)),
        ("tau_max", |s, x| s.pppd.tau_max = Vector1::new(x)),
    ]
}

/// Plausible measurements and references for a few steps.
fn plausible_inputs() -> Vec<(Measurement<1>, Reference<1>)> {
    let v = Vector1::new;
    [
        (0.3, -2.0, 0.0, 1.0, -50.0),
        (-1.5, 90.0, 0.2, -3.0, 800.0),
        (9.0, 0.0, -9.0, 99.0, 0.0),
    ]
    .iter()
    .map(|&(th, w, thd, wd, ad)| {
        (
            Measurement {
                theta: v(th),
                theta_dot: v(w),
            },
            Reference {
                theta: v(thd),
                theta_dot: v(wd),
                theta_ddot: v(ad),
            },
        )
    })
    .collect()
}

/// Issue 12: a parameter that would make the law overflow (or divide by a denormal) is refused
/// when the controller is built, naming it; a controller that is built gives finite torques
/// within its limit at its first steps, for one and for two parameters at the extremes, at the
/// shortest and longest sample times accepted.
#[test]
fn a_controller_that_is_built_steps_finitely_at_every_extreme() {
    let setters = setters();
    let mut built = 0;
    let mut refused = 0;
    for ts in [1e-6, 1e-3, 10.0] {
        for (a, set_a) in &setters {
            for (b, set_b) in &setters {
                for &xa in &EXTREMES {
                    for &xb in &[1.0, 1e-12, 1e12] {
                        let mut set = ControllerSet::<1>::default();
                        set.proposed.eta0 = Vector1::new(0.0); // keep Ts·η < 1 at every ts
                        set.proposed.eta1 = Vector1::new(0.0);
                        set.proposed.eta2 = Vector1::new(0.0);
                        set = set.with_loop(ts, Vector1::new(200.0));
                        set_a(&mut set, xa);
                        set_b(&mut set, xb);
                        for kind in ControllerKind::ALL {
                            let mut c = match set.build(kind) {
                                Ok(c) => c,
                                Err(Error::InvalidParameter { name, .. }) => {
                                    assert!(
                                        name == *a || name == *b || name == "ts" || name == "rho0",
                                        "{kind:?} {a}={xa} {b}={xb}: refused naming `{name}`"
                                    );
                                    refused += 1;
                                    continue;
                                }
                                Err(e) => panic!("{e}"),
                            };
                            built += 1;
                            for (k, (y, r)) in plausible_inputs().iter().enumerate() {
                                let tau = c
                                    .step(k as f64 * ts, y, r)
                                    .unwrap_or_else(|e| panic!("{kind:?} {a}={xa} {b}={xb} ts={ts}: step {k}: {e}"));
                                assert!(tau[0].is_finite() && tau[0].abs() <= c.torque_limit()[0]);
                            }
                        }
                    }
                }
            }
        }
    }
    assert!(built > 10_000 && refused > 1_000, "built {built}, refused {refused}");
}

#[test]
fn parameters_outside_the_envelope_are_refused_naming_them() {
    let d = ProposedParams::<1>::default();
    assert_eq!(
        msg(Proposed::new(ProposedParams {
            m_bar: Vector1::new(5e-324),
            ..d
        })),
        "parameter `m_bar[0]` = 5e-324: must be within [1e-12, 1e12]: outside it the arithmetic overflows or underflows"
    );
    assert!(msg(Proposed::new(ProposedParams {
        xi_s: Vector1::new(1e300),
        ..d
    }))
    .starts_with("parameter `xi_s[0]` = 1e300: must be at most 1e12"));
    assert!(msg(Proposed::new(ProposedParams { ts: 1e-300, ..d })).contains("`ts` = 1e-300: must be within [1e-6, 10] s"));
    let r = RltdeParams::<1>::default();
    assert!(msg(Rltde::new(RltdeParams {
        alpha: Vector1::new(5e-324),
        ..r
    }))
    .starts_with("parameter `alpha[0]`"));
    let p = PppdParams::<1>::default();
    assert!(msg(Pppd::new(PppdParams { kappa: 1e-300, ..p })).contains("`kappa` = 1e-300"));
    assert!(msg(Pppd::new(PppdParams { kappa: 1e-300, ..p })).contains("must be ≥ 0.01"));
}

#[test]
fn components_that_would_return_inf_or_nan_are_refused() {
    use tlsmc_core::disturbance::{Pulse, PulseTrain};
    use tlsmc_core::plant::{JointOneParams, TwoLinkParams};
    use tlsmc_core::reference::Sinusoid;
    use tlsmc_core::sensor::{Sensor, SensorModel};
    use tlsmc_core::{JointOne, TwoLink};
    let enc = |quantum| SensorModel::Encoder { quantum, cutoff_hz: 50.0 };
    assert!(msg(Sensor::<1>::new(enc(5e-324), 1e-3)).starts_with("parameter `quantum`"));
    assert!(msg(Sensor::<1>::new(enc(1e300), 1e-3)).starts_with("parameter `quantum`"));
    let z = Vector1::zeros();
    assert!(msg(Sinusoid::new(Vector1::new(1e300), z, z, z)).starts_with("parameter `amplitude[0]`"));
    assert!(msg(Sinusoid::new(z, Vector1::new(1e300), z, z)).starts_with("parameter `omega[0]`"));
    // The largest reference accepted still has a finite acceleration.
    let r = Sinusoid::new(Vector1::new(1e12), Vector1::new(1e12), Vector1::new(1e12), Vector1::new(1e12)).unwrap();
    let at = tlsmc_core::reference::Trajectory::at(&r, 0.3);
    assert!(at.theta.iter().chain(&at.theta_dot).chain(&at.theta_ddot).all(|x| x.is_finite()));
    let pulse = Pulse {
        joint: 0,
        start: 0.0,
        width: 1.0,
        amplitude: 1e300,
    };
    assert!(msg(PulseTrain::<1>::new(vec![pulse])).starts_with("parameter `pulse.amplitude[0]`"));
    assert!(msg(TwoLink::new(TwoLinkParams {
        m1: 5e-324,
        ..TwoLinkParams::default()
    }))
    .starts_with("parameter `m1`"));
    assert!(msg(TwoLink::new(TwoLinkParams {
        g: 1e300,
        ..TwoLinkParams::default()
    }))
    .starts_with("parameter `g` = 1"));
    assert!(msg(JointOne::new(JointOneParams {
        j: 5e-324,
        ..JointOneParams::default()
    }))
    .starts_with("parameter `j`"));
}

/// Issue 12, item 8: small inputs cannot ask for unbounded work.
#[test]
fn absurd_run_lengths_and_substeps_are_refused_before_any_work() {
    use tlsmc_core::scenario::{long_run, sim1};
    let start = std::time::Instant::now();
    let e = msg(long_run(1e12, 0));
    assert!(
        e.starts_with("parameter `duration` = 1000000000000: must give at most 100 million samples"),
        "{e}"
    );
    assert!(start.elapsed().as_secs_f64() < 1.0, "refused only after {:?}", start.elapsed());
    // Within the sample cap but not within memory: 9e7 samples of a 2-joint record (~19 GB),
    // refused for a run that keeps its record, before any work ...
    let mut s = sim1();
    s.config.duration = 9e4;
    let e = s.run(tlsmc_core::ControllerKind::Pppd).unwrap_err();
    assert!(e.record.is_empty());
    assert!(
        e.error
            .to_string()
            .starts_with("parameter `duration` = 90000: the run's record would take more than 4 GB (samples × (1 + 13·joints) × 8 bytes)"),
        "{e}"
    );
    assert_eq!(msg(s.config.validate_record()), e.error.to_string());
    assert!(start.elapsed().as_secs_f64() < 1.0, "refused only after {:?}", start.elapsed());
    // ... but not for one that keeps only metrics (stopped here after its first 1000 samples).
    s.config.validate().unwrap();
    let m = s
        .run_metrics(tlsmc_core::ControllerKind::Pppd, (0.0, 0.5), &mut |_, _| false)
        .unwrap();
    assert_eq!(m.samples, 501);
    s.config.duration = 10.0;
    for substeps in [0, 1001, 1_000_000_000, u32::MAX] {
        s.config.substeps = substeps;
        assert_eq!(
            msg(s.config.validate()),
            format!("parameter `substeps` = {substeps}: must be in 1..=1000")
        );
    }
    let e = msg(tlsmc_core::disturbance::PulseTrain::<1>::poisson(0, 1.0, 1.0, (0.1, 0.2), 1e7, 0));
    assert!(e.starts_with("parameter `duration` = 10000000: must expect at most"), "{e}");
}
