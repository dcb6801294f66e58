//! The proposed two-level gain-learning nonlinear sliding mode controller (eqs. (3)–(17), docs/model.md §4).
#![allow(non_snake_case)]

use nalgebra::SVector;

use super::{all_finite, non_negative, per_joint, positive, project, Controller, Measurement, Reference, SampleState, Telemetry};
use crate::error::{invalid, Result};
use crate::math::{sat, sgn, Exponents};

/// Parameters of [`Proposed`]. `Default` is the paper's Table 2 (joint values per
/// [`per_joint`](super::per_joint)), the exponents of docs/model.md §1, `Ts = 1 ms` and a 200 N·m limit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProposedParams<const N: usize> {
    /// Nominal inertia `M̄` of the TDE, eq. (8) (diagonal).
    pub m_bar: SVector<f64, N>,
    /// Nominal sliding gain `k̄0`, eq. (15).
    pub k0_bar: SVector<f64, N>,
    /// Nominal driving gain `k̄1`.
    pub k1_bar: SVector<f64, N>,
    /// Nominal robust gain `k̄2`.
    pub k2_bar: SVector<f64, N>,
    /// Leakage rates `η0, η1, η2` of eqs. (16) and (14).
    pub eta0: SVector<f64, N>,
    pub eta1: SVector<f64, N>,
    pub eta2: SVector<f64, N>,
    /// Excitation rates `Ξs` (eq. 14), `Ξe`, `Ξ0` (eq. 16).
    pub xi_s: SVector<f64, N>,
    pub xi_e: SVector<f64, N>,
    pub xi_0: SVector<f64, N>,
    /// Exponents `p1/q1` of the manifold (4) and `p2/q2` of the learning laws (14).
    pub p1: u32,
    pub q1: u32,
    pub p2: u32,
    pub q2: u32,
    /// Sample time `Ts` (s).
    pub ts: f64,
    /// Output limit per joint (N·m).
    pub tau_max: SVector<f64, N>,
    /// Boundary layer `φ`: replaces `sgn(s)` by `sat(s/φ)`. `None` (the paper) keeps `sgn`.
    pub boundary_layer: Option<SVector<f64, N>>,
    /// Projection bounds `|ǩ0|, |ǩ1|, |ǩ2| ≤ max`. `None` (the paper) leaves a gain unbounded.
    pub k0_var_max: Option<SVector<f64, N>>,
    pub k1_var_max: Option<SVector<f64, N>>,
    pub k2_var_max: Option<SVector<f64, N>>,
}

super::named_params!(
    ProposedParams,
    [
        m_bar,
        k0_bar,
        k1_bar,
        k2_bar,
        eta0,
        eta1,
        eta2,
        xi_s,
        xi_e,
        xi_0,
        p1,
        q1,
        p2,
        q2,
        ts,
        tau_max,
        boundary_layer,
        k0_var_max,
        k1_var_max,
        k2_var_max
    ]
);

impl<const N: usize> Default for ProposedParams<N> {
    fn default() -> Self {
        Self {
            m_bar: per_joint(&[0.01]),
            k0_bar: per_joint(&[5.0]),
            k1_bar: per_joint(&[30.0]),
            k2_bar: per_joint(&[5.0]),
            eta0: per_joint(&[0.02]),
            eta1: per_joint(&[5.0]),
            eta2: per_joint(&[35.0]),
            xi_s: per_joint(&[1500.0, 500.0]),
            xi_e: per_joint(&[5.0]),
            xi_0: per_joint(&[0.5]),
            p1: 5,
            q1: 3,
            p2: 1,
            q2: 3,
            ts: 1e-3,
            tau_max: per_joint(&[200.0]),
            boundary_layer: None,
            k0_var_max: None,
            k1_var_max: None,
            k2_var_max: None,
        }
    }
}

use super::SearchRange;

/// The search space of [`Proposed`] (see [`SearchRange`]): every gain, rate and nominal value of
/// the law, ×1/10..×10 around the scenario's value, except the TDE's nominal inertia, ×1/5..×5
/// as for RLTDE and MLTDE (far below it the TDE loop is unstable by construction). Not tuned: the
/// loop's `ts` and `tau_max`, the integer exponents, the optional boundary layer and gain bounds.
pub const PROPOSED_SEARCH_SPACE: &[SearchRange] = &[
    SearchRange::new("m_bar", 0.2, 5.0),
    SearchRange::new("k0_bar", 0.1, 10.0),
    SearchRange::new("k1_bar", 0.1, 10.0),
    SearchRange::new("k2_bar", 0.1, 10.0),
    SearchRange::new("eta0", 0.1, 10.0),
    SearchRange::new("eta1", 0.1, 10.0),
    SearchRange::new("eta2", 0.1, 10.0),
    SearchRange::new("xi_s", 0.1, 10.0),
    SearchRange::new("xi_e", 0.1, 10.0),
    SearchRange::new("xi_0", 0.1, 10.0),
];

/// The proposed controller. Build it with [`Proposed::new`]; step it once per sample.
#[derive(Clone, Debug, PartialEq)]
pub struct Proposed<const N: usize> {
    p: ProposedParams<N>,
    x: Exponents,
    sample: SampleState<N>,
    /// `1/M̄`, so the step multiplies instead of dividing.
    inv_m_bar: SVector<f64, N>,
    /// The variation gains `ǩ0, ǩ1, ǩ2`.
    k0_var: SVector<f64, N>,
    k1_var: SVector<f64, N>,
    k2_var: SVector<f64, N>,
    last: Telemetry<N>,
}

/// The per-joint intermediate quantities of one step, exposed for tests of eq. (17).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct JointLaw {
    pub s: f64,
    pub K0: f64,
    pub v_hat: f64,
    pub dk0_var: f64,
    pub dk1_var: f64,
    pub dk2_var: f64,
    pub tau_mod: f64,
    pub tau: f64,
}

impl<const N: usize> Proposed<N> {
    /// Validates `p` (docs/model.md §1 exponent rules, positive `M̄`, `k̄0`, `Ts`, limits, non-negative
    /// gains and rates) and builds a controller at rest.
    pub fn new(p: ProposedParams<N>) -> Result<Self> {
        let x = Exponents::new(p.p1, p.q1, p.p2, p.q2)?;
        positive("m_bar", &p.m_bar)?;
        positive("k0_bar", &p.k0_bar)?;
        for (name, v) in [
            ("k1_bar", &p.k1_bar),
            ("k2_bar", &p.k2_bar),
            ("eta0", &p.eta0),
            ("eta1", &p.eta1),
            ("eta2", &p.eta2),
            ("xi_s", &p.xi_s),
            ("xi_e", &p.xi_e),
            ("xi_0", &p.xi_0),
        ] {
            non_negative(name, v)?;
        }
        if let Some(phi) = &p.boundary_layer {
            positive("boundary_layer", phi)?;
        }
        for (name, b) in [
            ("k0_var_max", &p.k0_var_max),
            ("k1_var_max", &p.k1_var_max),
            ("k2_var_max", &p.k2_var_max),
        ] {
            if let Some(b) = b {
                non_negative(name, b)?;
            }
        }
        let sample = SampleState::new(p.ts, p.tau_max)?;
        // The error names the leakage rate (η), the value a user set; ts is shared by the loop.
        for (name, eta) in [("eta0", &p.eta0), ("eta1", &p.eta1), ("eta2", &p.eta2)] {
            if let Some(i) = eta.iter().position(|&v| sample.ts * v >= 1.0) {
                return Err(invalid(
                    name,
                    Some(i),
                    eta[i],
                    "must satisfy ts·η < 1 (explicit Euler over ts keeps the learned gain's sign): lower it or ts",
                ));
            }
        }
        Ok(Self {
            inv_m_bar: p.m_bar.map(f64::recip),
            p,
            x,
            sample,
            k0_var: SVector::zeros(),
            k1_var: SVector::zeros(),
            k2_var: SVector::zeros(),
            last: Telemetry::default(),
        })
    }

    pub fn params(&self) -> &ProposedParams<N> {
        &self.p
    }

    /// The variation gains `(ǩ0, ǩ1, ǩ2)` as they stand now.
    pub fn variation_gains(&self) -> [SVector<f64, N>; 3] {
        [self.k0_var, self.k1_var, self.k2_var]
    }

    /// `sgn(s)`, or `sat(s/φ)` inside a boundary layer.
    #[inline]
    fn switch(&self, i: usize, s: f64) -> f64 {
        match &self.p.boundary_layer {
            Some(phi) => sat(s / phi[i]),
            None => sgn(s),
        }
    }

    /// Eqs. (4), (8), (15)–(17), (6), (10), (11) for joint `i`, before the output limit.
    #[inline]
    pub(crate) fn joint_law(&self, i: usize, e: f64, e_dot: f64, accel_prev: f64, theta_d_ddot: f64) -> JointLaw {
        let p = &self.p;
        let x = &self.x;
        let k0v = self.k0_var[i];
        let K0 = p.k0_bar[i] + k0v * k0v; // (15)
        let K1 = p.k1_bar[i] + self.k1_var[i];
        let K2 = p.k2_bar[i] + self.k2_var[i];
        let root_e = x.root1.of(e);
        let e_r1 = sgn(e) * x.r1.from_root(root_e); // sig(e, r1)
        let e_pow = x.r1_minus_1.from_root(root_e); // |e|^(r1−1)
        let s = e_dot + K0 * (e + e_r1); // (4)
        let root_s = x.root2.of(s);
        let v_hat = accel_prev - self.sample.tau_prev[i] * self.inv_m_bar[i]; // (8)
        let dk0_var = -p.eta0[i] * k0v + p.xi_e[i] * e_pow - p.xi_0[i] * s.abs(); // (16)
        let dK0 = 2.0 * k0v * dk0_var;
        let sw = self.switch(i, s);
        let tau_mod = -v_hat + theta_d_ddot
            - K0 * (1.0 + x.r1.value() * e_pow) * e_dot
            - dK0 * (e + e_r1)
            - (e * K0 - e * e * k0v * p.xi_0[i] * sw) * x.one_minus_r2.from_root(root_s); // (17)
        let tau_dri = -K1 * s; // (10)
        let tau_rob = -K2 * sw; // (11)
        JointLaw {
            s,
            K0,
            v_hat,
            dk0_var,
            // (14)
            dk1_var: -p.eta1[i] * self.k1_var[i] + p.xi_s[i] * x.one_plus_r2.from_root(root_s),
            dk2_var: -p.eta2[i] * self.k2_var[i] + p.xi_s[i] * x.r2.from_root(root_s),
            tau_mod,
            tau: p.m_bar[i] * (tau_mod + tau_dri + tau_rob), // (6)
        }
    }
}

impl<const N: usize> Controller<N> for Proposed<N> {
    fn name(&self) -> &'static str {
        "Proposed"
    }

    fn step(&mut self, t: f64, y: &Measurement<N>, r: &Reference<N>) -> Result<SVector<f64, N>> {
        self.sample.check_inputs(t, y, r)?;
        let accel_prev = self.sample.accel_prev(&y.theta_dot);
        let ts = self.sample.ts;
        let mut tau = SVector::<f64, N>::zeros();
        let mut next = Telemetry::default();
        let (mut k0v, mut k1v, mut k2v) = (self.k0_var, self.k1_var, self.k2_var);
        for i in 0..N {
            let e = y.theta[i] - r.theta[i]; // (3)
            let e_dot = y.theta_dot[i] - r.theta_dot[i];
            let law = self.joint_law(i, e, e_dot, accel_prev[i], r.theta_ddot[i]);
            tau[i] = law.tau;
            next.s[i] = law.s;
            next.tde[i] = law.v_hat;
            next.gains[0][i] = law.K0;
            // Explicit Euler over Ts after the torque (docs/model.md §4), eqs. (16) and (14).
            k0v[i] += ts * law.dk0_var;
            k1v[i] += ts * law.dk1_var;
            k2v[i] += ts * law.dk2_var;
        }
        let p = &self.p;
        let tau = self.sample.limit(&tau, t)?;
        let k0v = project(k0v, p.k0_var_max.as_ref());
        let k1v = project(k1v, p.k1_var_max.as_ref());
        let k2v = project(k2v, p.k2_var_max.as_ref());
        all_finite(t, &[("k0_var", &k0v), ("k1_var", &k1v), ("k2_var", &k2v), ("s", &next.s)])?;
        next.gains[1] = p.k1_bar + self.k1_var;
        next.gains[2] = p.k2_bar + self.k2_var;
        self.last = next;
        self.k0_var = k0v;
        self.k1_var = k1v;
        self.k2_var = k2v;
        self.sample.commit(t, &y.theta_dot, &tau);
        Ok(tau)
    }

    fn set_applied_torque(&mut self, tau: &SVector<f64, N>) {
        self.sample.tau_prev = *tau;
    }

    fn reset(&mut self) {
        self.sample.reset();
        self.k0_var = SVector::zeros();
        self.k1_var = SVector::zeros();
        self.k2_var = SVector::zeros();
        self.last = Telemetry::default();
    }

    fn telemetry(&self) -> Telemetry<N> {
        self.last
    }

    fn gain_names(&self) -> &'static [&'static str] {
        &["K0", "K1", "K2"]
    }

    fn sample_time(&self) -> f64 {
        self.sample.ts
    }

    fn torque_limit(&self) -> SVector<f64, N> {
        self.sample.tau_max
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector1;

    /// Eq. (17) as the paper writes it out (its lines 2–4), with `x^(a/b)` the odd real root.
    fn tau_mod_written_out(c: &Proposed<1>, e: f64, e_dot: f64, v_hat: f64, theta_d_ddot: f64, s: f64) -> f64 {
        let p = &c.p;
        let (eta0, xi_e, xi_0) = (p.eta0[0], p.xi_e[0], p.xi_0[0]);
        let (p1, q1, p2, q2) = (f64::from(p.p1), f64::from(p.q1), f64::from(p.p2), f64::from(p.q2));
        let odd_root = |x: f64, r: f64| if x == 0.0 { 0.0 } else { x.signum() * x.abs().powf(r) };
        let k0v = c.k0_var[0];
        let K0 = p.k0_bar[0] + k0v * k0v;
        let sgn_s = if s > 0.0 {
            1.0
        } else if s < 0.0 {
            -1.0
        } else {
            0.0
        };
        -v_hat + theta_d_ddot - K0 * (1.0 + p1 / q1 * e.abs().powf((p1 - q1) / q1)) * e_dot + 2.0 * k0v * (eta0 * k0v + xi_0 * s.abs()) * e
            - 2.0 * k0v * ((xi_e - eta0 * k0v - xi_0 * s.abs()) * odd_root(e, p1 / q1) + xi_e * odd_root(e, (2.0 * p1 - q1) / q1))
            - (e * K0 - e * e * k0v * xi_0 * sgn_s) * s.abs().powf((q2 - p2) / q2)
    }

    #[test]
    fn written_out_eq17_equals_the_compact_form() {
        let mut c = Proposed::<1>::new(ProposedParams::default()).unwrap();
        c.sample.tau_prev = Vector1::new(0.3);
        for &k0v in &[0.0, 0.7, -1.3, 2.9] {
            c.k0_var[0] = k0v;
            for &e in &[-0.4, -1e-3, 0.0, 2e-4, 0.25, 1.7] {
                for &e_dot in &[-2.0, 0.0, 0.6] {
                    let (accel_prev, theta_d_ddot) = (1.5, -0.8);
                    let law = c.joint_law(0, e, e_dot, accel_prev, theta_d_ddot);
                    let v_hat = accel_prev - 0.3 / c.p.m_bar[0];
                    let want = tau_mod_written_out(&c, e, e_dot, v_hat, theta_d_ddot, law.s);
                    let tol = 1e-12 * (1.0 + want.abs());
                    assert!(
                        (law.tau_mod - want).abs() <= tol,
                        "k0v={k0v} e={e} e_dot={e_dot}: {} vs {want}",
                        law.tau_mod
                    );
                }
            }
        }
    }

    #[test]
    fn on_the_manifold_with_zero_error_only_tde_and_feedforward_remain() {
        // e = 0 and ė = 0 give s = 0 and sgn(0) = 0: τ = M̄(−v̂ + θ̈_d), whatever ǩ0 is.
        let mut c = Proposed::<1>::new(ProposedParams::default()).unwrap();
        c.k0_var[0] = 1.1;
        c.sample.tau_prev = Vector1::new(0.05);
        let law = c.joint_law(0, 0.0, 0.0, 2.0, 3.0);
        assert_eq!(law.s, 0.0);
        assert!((law.tau - 0.01 * (-(2.0 - 0.05 / 0.01) + 3.0)).abs() < 1e-15);
        // ... and the sliding-gain law (16) leaks only: dǩ0 = −η0 ǩ0.
        assert!((law.dk0_var - (-0.02 * 1.1)).abs() < 1e-15);
    }
}
