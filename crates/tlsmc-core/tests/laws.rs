//! Each control law pinned to values worked out by hand, and to an independent re-implementation
//! (plain `f64` and `powf`, written from docs/model.md §4–5) over sequences of samples that visit e < 0,
//! e = 0, e > 0 and s = 0.
#![allow(non_snake_case)]

use nalgebra::{SVector, Vector1, Vector2};
use tlsmc_core::{Controller, Measurement, Mltde, MltdeParams, Pppd, PppdParams, Proposed, ProposedParams, Reference, Rltde, RltdeParams};

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * (1.0 + b.abs())
}

fn meas<const N: usize>(theta: [f64; N], theta_dot: [f64; N]) -> Measurement<N> {
    Measurement {
        theta: SVector::from(theta),
        theta_dot: SVector::from(theta_dot),
    }
}

fn refr<const N: usize>(theta: [f64; N], theta_dot: [f64; N], theta_ddot: [f64; N]) -> Reference<N> {
    Reference {
        theta: SVector::from(theta),
        theta_dot: SVector::from(theta_dot),
        theta_ddot: SVector::from(theta_ddot),
    }
}

fn sgn(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

fn odd(x: f64, r: f64) -> f64 {
    sgn(x) * x.abs().powf(r)
}

#[test]
fn proposed_first_step_by_hand() {
    // e = −0.125 (so |e|^(2/3) = 0.25) and ė chosen so that s = −0.512 (so |s|^(1/3) = 0.8).
    // K0 = 5, K1 = 30, K2 = 5; ǩ = 0, τ_{−1} = 0, θ̈_{−1} = 0.
    //   τ_MOD = −5(1 + 5/3·0.25)(0.26925) − (−0.125·5)(0.64) = −1.5071875
    //   τ = 0.01(−1.5071875 + 30·0.512 + 5) = 0.188528125
    let mut c = Proposed::<1>::new(ProposedParams::default()).unwrap();
    let tau = c.step(0.0, &meas([-0.125], [0.26925]), &refr([0.0], [0.0], [0.0])).unwrap();
    assert!(close(tau[0], 0.188_528_125, 1e-12), "{}", tau[0]);
    assert!(close(c.telemetry().s[0], -0.512, 1e-12));
    let [k0v, k1v, k2v] = c.variation_gains();
    // dǩ0 = 5·0.25 − 0.5·0.512 = 0.994;  dǩ1 = 1500·0.4096;  dǩ2 = 1500·0.8 (all × Ts).
    assert!(close(k0v[0], 0.000_994, 1e-12));
    assert!(close(k1v[0], 0.6144, 1e-12));
    assert!(close(k2v[0], 1.2, 1e-12));
}

/// docs/model.md §4 for one joint, written independently of the crate.
struct ProposedModel {
    p: ProposedParams<1>,
    k0v: f64,
    k1v: f64,
    k2v: f64,
    tau_prev: f64,
    w_prev: f64,
    k: u32,
}

impl ProposedModel {
    fn step(&mut self, e: f64, theta_dot: f64, theta_d_dot: f64, theta_d_ddot: f64) -> (f64, f64) {
        let p = &self.p;
        let (r1, r2) = (f64::from(p.p1) / f64::from(p.q1), f64::from(p.p2) / f64::from(p.q2));
        let (ts, m) = (p.ts, p.m_bar[0]);
        let e_dot = theta_dot - theta_d_dot;
        let accel = if self.k == 0 { 0.0 } else { (theta_dot - self.w_prev) / ts };
        let K0 = p.k0_bar[0] + self.k0v * self.k0v;
        let s = e_dot + K0 * (e + odd(e, r1));
        let v_hat = accel - self.tau_prev / m;
        let dk0v = -p.eta0[0] * self.k0v + p.xi_e[0] * e.abs().powf(r1 - 1.0) - p.xi_0[0] * s.abs();
        let dK0 = 2.0 * self.k0v * dk0v;
        let tau_mod = -v_hat + theta_d_ddot
            - K0 * (1.0 + r1 * e.abs().powf(r1 - 1.0)) * e_dot
            - dK0 * (e + odd(e, r1))
            - (e * K0 - e * e * self.k0v * p.xi_0[0] * sgn(s)) * s.abs().powf(1.0 - r2);
        let tau = m * (tau_mod - (p.k1_bar[0] + self.k1v) * s - (p.k2_bar[0] + self.k2v) * sgn(s));
        let tau = tau.clamp(-p.tau_max[0], p.tau_max[0]);
        self.k0v += ts * dk0v;
        self.k1v += ts * (-p.eta1[0] * self.k1v + p.xi_s[0] * s.abs().powf(1.0 + r2));
        self.k2v += ts * (-p.eta2[0] * self.k2v + p.xi_s[0] * s.abs().powf(r2));
        self.tau_prev = tau;
        self.w_prev = theta_dot;
        self.k += 1;
        (tau, s)
    }
}

/// A sequence of (e, θ̇, θ̇_d, θ̈_d) samples crossing zero error and the manifold.
fn samples() -> Vec<(f64, f64, f64, f64)> {
    let mut v = vec![(0.0, 0.0, 0.0, 0.0), (0.0, 0.3, 0.1, -1.0), (-0.2, 0.05, -0.1, 0.5)];
    for k in 0..200 {
        let t = f64::from(k) * 0.01;
        v.push((0.3 * (3.0 * t).sin() - 0.05, 0.4 * (2.0 * t).cos(), 0.2 * t.sin(), -(1.5 * t).cos()));
    }
    v.push((1e-5, 0.0, 0.0, 0.0));
    v.push((0.0, 0.0, 0.0, 0.0));
    v
}

#[test]
fn proposed_matches_an_independent_model_step_by_step() {
    for params in [
        ProposedParams::default(),
        // Other admissible exponents take the powf path rather than the cube-root one.
        ProposedParams {
            p1: 7,
            q1: 5,
            p2: 3,
            q2: 5,
            m_bar: Vector1::new(0.02),
            ..ProposedParams::default()
        },
    ] {
        let mut c = Proposed::<1>::new(params).unwrap();
        let mut m = ProposedModel {
            p: params,
            k0v: 0.0,
            k1v: 0.0,
            k2v: 0.0,
            tau_prev: 0.0,
            w_prev: 0.0,
            k: 0,
        };
        for (k, &(e, w, wd, ad)) in samples().iter().enumerate() {
            let t = k as f64 * 1e-3;
            let tau = c.step(t, &meas([e + 0.1], [w]), &refr([0.1], [wd], [ad])).unwrap()[0];
            let (want, s) = m.step(e, w, wd, ad);
            assert!(close(tau, want, 1e-9), "k={k}: {tau} vs {want}");
            assert!(close(c.telemetry().s[0], s, 1e-9), "k={k}");
            let [k0v, k1v, k2v] = c.variation_gains();
            assert!(
                close(k0v[0], m.k0v, 1e-9) && close(k1v[0], m.k1v, 1e-9) && close(k2v[0], m.k2v, 1e-9),
                "k={k}"
            );
        }
    }
}

#[test]
fn proposed_reports_the_gains_and_tde_it_used() {
    let mut c = Proposed::<2>::new(ProposedParams::default()).unwrap();
    let r = refr([0.0; 2], [0.0; 2], [0.0; 2]);
    let tau0 = c.step(0.0, &meas([0.1, -0.2], [0.0, 0.0]), &r).unwrap();
    let [k0v, k1v, k2v] = c.variation_gains();
    c.step(0.001, &meas([0.1, -0.2], [0.5, 0.2]), &r).unwrap();
    let tel = c.telemetry();
    assert_eq!(c.gain_names(), &["K0", "K1", "K2"]);
    for i in 0..2 {
        // v̂ = θ̈_{k−1} − τ_{k−1}/M̄ with θ̈_{k−1} = (θ̇_1 − θ̇_0)/Ts.
        let accel = [500.0, 200.0][i];
        assert!(close(tel.tde[i], accel - tau0[i] / 0.01, 1e-12));
        // The gains reported are those the step used: K0 = k̄0 + ǩ0², K1 = k̄1 + ǩ1, K2 = k̄2 + ǩ2.
        assert!(close(tel.gains[0][i], 5.0 + k0v[i] * k0v[i], 1e-12));
        assert!(close(tel.gains[1][i], 30.0 + k1v[i], 1e-12));
        assert!(close(tel.gains[2][i], 5.0 + k2v[i], 1e-12));
    }
}

#[test]
fn rltde_first_step_by_hand_and_the_switching_law() {
    // s = ė + 10 e = 0.5 − 1.0 = −0.5;  τ = 0.01(−10·0.5 − 60·(−0.5) − 10·(−1)) = 0.35.
    let mut c = Rltde::<1>::new(RltdeParams::default()).unwrap();
    let tau = c.step(0.0, &meas([-0.1], [0.5]), &refr([0.0], [0.0], [0.0])).unwrap();
    assert!(close(tau[0], 0.35, 1e-12), "{}", tau[0]);
    // |s| = 0.5 > χ: k̂c2 grows by Ts·φ|s|/α = 1e-3·4000·0.5/0.6.
    assert!(close(c.telemetry().gains[0][0], 10.0, 0.0));
    c.step(0.001, &meas([0.0], [0.001]), &refr([0.0], [0.0], [0.0])).unwrap();
    let k_after_first = 10.0 + 1e-3 * 4000.0 * 0.5 / 0.6;
    assert!(close(c.telemetry().gains[0][0], k_after_first, 1e-12));
    // Now |s| = 0.001 < χ: the gain falls by Ts·φ·α/|s| = 1e-3·4000·0.6/0.001 = 2400, floored at 0.
    c.step(0.002, &meas([0.0], [0.0]), &refr([0.0], [0.0], [0.0])).unwrap();
    assert_eq!(c.telemetry().gains[0][0], 0.0);
    // At zero the "otherwise" branch grows it again ∝ |s|: here s = 0 so it stays 0.
    c.step(0.003, &meas([0.0], [0.0]), &refr([0.0], [0.0], [0.0])).unwrap();
    assert_eq!(c.telemetry().gains[0][0], 0.0);
}

#[test]
fn rltde_switch_is_shared_across_joints() {
    // Joint 1 outside χ makes ϕ = +1 for both: joint 2's gain grows although its |s| < χ.
    let mut c = Rltde::<2>::new(RltdeParams::default()).unwrap();
    c.step(0.0, &meas([0.0, 0.0], [0.5, 0.01]), &refr([0.0; 2], [0.0; 2], [0.0; 2]))
        .unwrap();
    c.step(0.001, &meas([0.0, 0.0], [0.0, 0.0]), &refr([0.0; 2], [0.0; 2], [0.0; 2]))
        .unwrap();
    let g = c.telemetry().gains[0];
    assert!(close(g[1], 10.0 + 1e-3 * 3000.0 * 0.01 / 1.57, 1e-12), "{}", g[1]);
}

#[test]
fn mltde_by_hand() {
    // τ_0 = 0 + 0.01(θ̈_d − 2·15·ė − 225 e) with e = 0.02, ė = −0.1, θ̈_d = 1.
    let mut c = Mltde::<1>::new(MltdeParams::default()).unwrap();
    let r = refr([0.0], [0.0], [1.0]);
    let tau0 = c.step(0.0, &meas([0.02], [-0.1]), &r).unwrap()[0];
    assert!(close(tau0, 0.01 * (1.0 + 3.0 - 4.5), 1e-12));
    // ṡ = 0 at k = 0: M̄ ← max(M̄⁻, M̄ − Ts α δ s²) stays at the floor.
    assert_eq!(c.telemetry().gains[0][0], 0.01);
    // k = 1: τ = τ_0 + M̄(−θ̈_0 + θ̈_d − 30 ė − 225 e) with θ̈_0 = (0.1 − (−0.1))/Ts.
    let tau1 = c.step(0.001, &meas([0.01], [0.1]), &r).unwrap()[0];
    assert!(close(tau1, tau0 + 0.01 * (-200.0 + 1.0 - 3.0 - 2.25), 1e-12), "{tau1}");
    // That step had s_0 = −0.1 + 0.3 = 0.2, s_1 = 0.1 + 0.15 = 0.25, ṡ = 50 > 0: M̄ fell to its floor;
    // the next has ṡ = 0 and −αδs² < 0: floor again.
    c.step(0.002, &meas([0.01], [0.1]), &r).unwrap();
    assert_eq!(c.telemetry().gains[0][0], 0.01);
    // A shrinking s (ṡ s < 0) raises M̄: s_2 = 0.25, s_3 = 0.1 + 15·(−0.005) = 0.025; the step
    // after reports the M̄ that k = 3 learned.
    let before = 0.01;
    c.step(0.003, &meas([-0.005], [0.1]), &r).unwrap();
    c.step(0.004, &meas([-0.005], [0.1]), &r).unwrap();
    let (s2, s3) = (0.25, 0.025);
    let s_dot = (s3 - s2) / 1e-3;
    let want = before + 1e-3 * (-0.005 * (s_dot * s3 + 1e-5 * s3 * s3));
    assert!(
        close(c.telemetry().gains[0][0], want, 1e-12),
        "{} vs {want}",
        c.telemetry().gains[0][0]
    );
}

#[test]
fn pppd_by_hand_on_both_branches() {
    let p = PppdParams::<2>::default();
    let mut c = Pppd::<2>::new(p).unwrap();
    // Joint 1 starts with e ≥ 0, joint 2 with e < 0: each keeps its branch of eq. (27).
    let (e1, e2) = (0.2, -0.3);
    let tau = c
        .step(0.0, &meas([e1, e2], [0.1, -0.2]), &refr([0.0; 2], [0.0; 2], [0.0; 2]))
        .unwrap();
    let rho = 60f64.to_radians();
    let (k, x1, x2) = (1.0, e1 / rho, e2 / rho);
    let eps1 = ((k + x1) / (k - k * x1)).ln();
    let d1 = (1.0 + k) / (rho * (k + x1) * (1.0 - x1));
    let eps2 = ((k + k * x2) / (k - x2)).ln();
    let d2 = (1.0 + k) / (rho * (1.0 + x2) * (k - x2));
    assert!(close(tau[0], -5.0 * 0.1 - 100.0 * e1 - 5.0 * d1 * eps1, 1e-12));
    assert!(close(tau[1], -5.0 * -0.2 - 100.0 * e2 - 1.0 * d2 * eps2, 1e-12));
    // At t = 1 s the bound has decayed; joint 1 now far outside is held 0.001 inside it.
    let tau = c
        .step(1.0, &meas([1.0, 0.0], [0.0, 0.0]), &refr([0.0; 2], [0.0; 2], [0.0; 2]))
        .unwrap();
    let rho = (60f64.to_radians() - 0.287f64.to_radians()) * (-5.0f64).exp() + 0.287f64.to_radians();
    let x = 1.0 - 0.001;
    let want = -100.0 - 5.0 * (1.0 + k) / (rho * (k + x) * (1.0 - x)) * ((k + x) / (k - k * x)).ln();
    assert!(close(tau[0], want.max(-200.0), 1e-12), "{} vs {want}", tau[0]);
    assert_eq!(tau[1], 0.0, "e = 0, ė = 0 gives ε = 0 and no torque");
}

#[test]
fn output_limit_is_applied_and_fed_back_to_the_tde() {
    let mut c = Proposed::<2>::new(ProposedParams {
        tau_max: Vector2::new(0.1, 0.1),
        ..ProposedParams::default()
    })
    .unwrap();
    let tau = c
        .step(0.0, &meas([3.0, -3.0], [0.0, 0.0]), &refr([0.0; 2], [0.0; 2], [0.0; 2]))
        .unwrap();
    assert_eq!(tau, Vector2::new(-0.1, 0.1));
    c.step(0.001, &meas([3.0, -3.0], [0.0, 0.0]), &refr([0.0; 2], [0.0; 2], [0.0; 2]))
        .unwrap();
    // v̂ = θ̈ − τ_{k−1}/M̄ = 0 − (∓0.1)/0.01.
    assert_eq!(c.telemetry().tde, Vector2::new(10.0, -10.0));
    c.set_applied_torque(&Vector2::new(0.02, 0.0));
    c.step(0.002, &meas([3.0, -3.0], [0.0, 0.0]), &refr([0.0; 2], [0.0; 2], [0.0; 2]))
        .unwrap();
    assert_eq!(c.telemetry().tde, Vector2::new(-2.0, 0.0));
}

#[test]
fn reset_returns_to_the_initial_state() {
    let mut c = Proposed::<1>::new(ProposedParams::default()).unwrap();
    let y = meas([0.2], [0.1]);
    let r = refr([0.0], [0.0], [0.0]);
    let first = c.step(0.0, &y, &r).unwrap();
    c.step(0.001, &meas([0.1], [0.3]), &r).unwrap();
    c.reset();
    assert_eq!(c.step(0.0, &y, &r).unwrap(), first);
}
