//! RLTDE: TDE sliding mode control with a learned robust gain (ref. [27], eq. (29), docs/model.md §5).

use nalgebra::SVector;

use super::{all_finite, non_negative, per_joint, positive, Controller, Measurement, Reference, SampleState, Telemetry};
use crate::error::{check_positive, Result};
use crate::math::sgn;

/// `|s|` is floored here where the law divides by it (docs/model.md §5).
const S_FLOOR: f64 = 1e-9;

/// Parameters of [`Rltde`]; `Default` is Table 2.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RltdeParams<const N: usize> {
    pub m_bar: SVector<f64, N>,
    /// Sliding gain `Kc0`.
    pub kc0: SVector<f64, N>,
    /// Driving gain `Kc1`.
    pub kc1: SVector<f64, N>,
    /// Initial robust gain `k̂c2(0)`.
    pub kc2_init: SVector<f64, N>,
    /// Steady-state sliding band `χ` (one value for all joints).
    pub chi: f64,
    /// Learning rates `φ` and `α`.
    pub phi: SVector<f64, N>,
    pub alpha: SVector<f64, N>,
    pub ts: f64,
    pub tau_max: SVector<f64, N>,
    /// Upper bound on `k̂c2`; `None` (the paper) leaves it unbounded.
    pub kc2_max: Option<SVector<f64, N>>,
}

super::named_params!(RltdeParams, [m_bar, kc0, kc1, kc2_init, chi, phi, alpha, ts, tau_max, kc2_max]);

impl<const N: usize> Default for RltdeParams<N> {
    fn default() -> Self {
        Self {
            m_bar: per_joint(&[0.01]),
            kc0: per_joint(&[10.0]),
            kc1: per_joint(&[60.0]),
            kc2_init: per_joint(&[10.0]),
            chi: 0.015,
            phi: per_joint(&[4000.0, 3000.0]),
            alpha: per_joint(&[0.6, 1.57]),
            ts: 1e-3,
            tau_max: per_joint(&[200.0]),
            kc2_max: None,
        }
    }
}

use super::SearchRange;

/// The search space of [`Rltde`] (see [`SearchRange`]): ×1/10..×10 around the scenario's value,
/// except the nominal inertia `m_bar` (×1/5..×5, as for the other TDE controllers). `alpha`
/// only scales the gain's rate (`|s|/α`, `α/|s|`), so it gets the common range too. Not tuned:
/// `ts`, `tau_max`, the optional bound `kc2_max`.
pub const RLTDE_SEARCH_SPACE: &[SearchRange] = &[
    SearchRange::new("m_bar", 0.2, 5.0),
    SearchRange::new("kc0", 0.1, 10.0),
    SearchRange::new("kc1", 0.1, 10.0),
    SearchRange::new("kc2_init", 0.1, 10.0),
    SearchRange::new("chi", 0.1, 10.0),
    SearchRange::new("phi", 0.1, 10.0),
    SearchRange::new("alpha", 0.1, 10.0),
];

#[derive(Clone, Debug, PartialEq)]
pub struct Rltde<const N: usize> {
    p: RltdeParams<N>,
    sample: SampleState<N>,
    kc2: SVector<f64, N>,
    last: Telemetry<N>,
}

impl<const N: usize> Rltde<N> {
    pub fn new(p: RltdeParams<N>) -> Result<Self> {
        positive("m_bar", &p.m_bar)?;
        positive("kc0", &p.kc0)?;
        non_negative("kc1", &p.kc1)?;
        non_negative("kc2_init", &p.kc2_init)?;
        non_negative("phi", &p.phi)?;
        positive("alpha", &p.alpha)?;
        check_positive("chi", None, p.chi)?;
        if let Some(m) = &p.kc2_max {
            non_negative("kc2_max", m)?;
        }
        let sample = SampleState::new(p.ts, p.tau_max)?;
        Ok(Self {
            kc2: p.kc2_init,
            p,
            sample,
            last: Telemetry::default(),
        })
    }

    pub fn params(&self) -> &RltdeParams<N> {
        &self.p
    }

    /// The rate `dk̂c2` of eq. (29) for one joint, given the shared switch `ϕ`.
    #[inline]
    fn kc2_rate(&self, i: usize, s: f64, varphi: f64) -> f64 {
        let (phi, alpha) = (self.p.phi[i], self.p.alpha[i]);
        let abs_s = s.abs();
        if self.kc2[i] > 0.0 {
            // (|s|/α)^ϕ·ϕ with ϕ ∈ {−1, 0, 1}: grows ∝ |s| outside χ, falls ∝ 1/|s| inside.
            match varphi {
                v if v > 0.0 => phi * abs_s / alpha,
                v if v < 0.0 => -phi * alpha / abs_s.max(S_FLOOR),
                _ => 0.0,
            }
        } else {
            phi * abs_s / alpha
        }
    }
}

impl<const N: usize> Controller<N> for Rltde<N> {
    fn name(&self) -> &'static str {
        "RLTDE"
    }

    fn step(&mut self, t: f64, y: &Measurement<N>, r: &Reference<N>) -> Result<SVector<f64, N>> {
        self.sample.check_inputs(t, y, r)?;
        let p = &self.p;
        let accel_prev = self.sample.accel_prev(&y.theta_dot);
        let e = y.theta - r.theta;
        let e_dot = y.theta_dot - r.theta_dot;
        let s = e_dot + p.kc0.component_mul(&e);
        let tde = accel_prev - self.sample.tau_prev.component_div(&p.m_bar);
        let mut tau = SVector::<f64, N>::zeros();
        for i in 0..N {
            let u = -tde[i] + r.theta_ddot[i] - p.kc0[i] * e_dot[i] - p.kc1[i] * s[i] - self.kc2[i] * sgn(s[i]);
            tau[i] = p.m_bar[i] * u;
        }
        let tau = self.sample.limit(&tau, t)?;
        let varphi = sgn(s.amax() - p.chi);
        let mut kc2 = self.kc2;
        for i in 0..N {
            let next = (kc2[i] + self.sample.ts * self.kc2_rate(i, s[i], varphi)).max(0.0);
            kc2[i] = match &p.kc2_max {
                Some(m) => next.min(m[i]),
                None => next,
            };
        }
        all_finite(t, &[("kc2", &kc2), ("s", &s)])?;
        self.last = Telemetry {
            s,
            tde,
            gains: [self.kc2, SVector::zeros(), SVector::zeros()],
        };
        self.kc2 = kc2;
        self.sample.commit(t, &y.theta_dot, &tau);
        Ok(tau)
    }

    fn set_applied_torque(&mut self, tau: &SVector<f64, N>) {
        self.sample.tau_prev = *tau;
    }

    fn reset(&mut self) {
        self.sample.reset();
        self.kc2 = self.p.kc2_init;
        self.last = Telemetry::default();
    }

    fn telemetry(&self) -> Telemetry<N> {
        self.last
    }

    fn gain_names(&self) -> &'static [&'static str] {
        &["Kc2"]
    }

    fn sample_time(&self) -> f64 {
        self.sample.ts
    }

    fn torque_limit(&self) -> SVector<f64, N> {
        self.sample.tau_max
    }
}
