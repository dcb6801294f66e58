//! MLTDE: TDE control with a learned nominal inertia `M̄` (ref. [31], eq. (30), docs/model.md §5).

use nalgebra::SVector;

use super::{all_finite, non_negative, per_joint, positive, Controller, Measurement, Reference, SampleState, Telemetry};
use crate::error::{invalid, Result};

/// Parameters of [`Mltde`]; `Default` is Table 2.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MltdeParams<const N: usize> {
    /// Lower bound `M̄⁻` of the learned inertia, also its start value.
    pub m_bar_min: SVector<f64, N>,
    /// Gain `K0` of the error dynamics `ë + 2K0 ė + K0² e = 0`.
    pub k0: SVector<f64, N>,
    /// Learning rates `α` and `δ`.
    pub alpha: SVector<f64, N>,
    pub delta: SVector<f64, N>,
    pub ts: f64,
    pub tau_max: SVector<f64, N>,
    /// Upper bound on the learned `M̄`; `None` (the paper) leaves it unbounded.
    pub m_bar_max: Option<SVector<f64, N>>,
}

super::named_params!(MltdeParams, [m_bar_min, k0, alpha, delta, ts, tau_max, m_bar_max]);

impl<const N: usize> Default for MltdeParams<N> {
    fn default() -> Self {
        Self {
            m_bar_min: per_joint(&[0.01]),
            k0: per_joint(&[15.0]),
            alpha: per_joint(&[0.005, 0.001]),
            delta: per_joint(&[1e-5]),
            ts: 1e-3,
            tau_max: per_joint(&[200.0]),
            m_bar_max: None,
        }
    }
}

use super::SearchRange;

/// The search space of [`Mltde`] (see [`SearchRange`]): ×1/10..×10 around the scenario's value,
/// except the inertia's floor and start `m_bar_min` (×1/5..×5, as for the other TDE controllers).
/// Not tuned: `ts`, `tau_max`, the optional bound `m_bar_max`.
pub const MLTDE_SEARCH_SPACE: &[SearchRange] = &[
    SearchRange::new("m_bar_min", 0.2, 5.0),
    SearchRange::new("k0", 0.1, 10.0),
    SearchRange::new("alpha", 0.1, 10.0),
    SearchRange::new("delta", 0.1, 10.0),
];

#[derive(Clone, Debug, PartialEq)]
pub struct Mltde<const N: usize> {
    p: MltdeParams<N>,
    sample: SampleState<N>,
    m_bar: SVector<f64, N>,
    s_prev: SVector<f64, N>,
    last: Telemetry<N>,
}

impl<const N: usize> Mltde<N> {
    pub fn new(p: MltdeParams<N>) -> Result<Self> {
        positive("m_bar_min", &p.m_bar_min)?;
        positive("k0", &p.k0)?;
        non_negative("alpha", &p.alpha)?;
        non_negative("delta", &p.delta)?;
        if let Some(m) = &p.m_bar_max {
            positive("m_bar_max", m)?;
            if let Some(i) = (0..N).find(|&i| m[i] < p.m_bar_min[i]) {
                return Err(invalid("m_bar_max", Some(i), m[i], "must be ≥ m_bar_min"));
            }
        }
        let sample = SampleState::new(p.ts, p.tau_max)?;
        Ok(Self {
            m_bar: p.m_bar_min,
            p,
            sample,
            s_prev: SVector::zeros(),
            last: Telemetry::default(),
        })
    }

    pub fn params(&self) -> &MltdeParams<N> {
        &self.p
    }
}

impl<const N: usize> Controller<N> for Mltde<N> {
    fn name(&self) -> &'static str {
        "MLTDE"
    }

    fn step(&mut self, t: f64, y: &Measurement<N>, r: &Reference<N>) -> Result<SVector<f64, N>> {
        self.sample.check_inputs(t, y, r)?;
        let p = &self.p;
        let ts = self.sample.ts;
        let accel_prev = self.sample.accel_prev(&y.theta_dot);
        let e = y.theta - r.theta;
        let e_dot = y.theta_dot - r.theta_dot;
        let s = e_dot + p.k0.component_mul(&e);
        let s_dot = if self.sample.k == 0 {
            SVector::zeros()
        } else {
            (s - self.s_prev) / ts
        };
        let mut tau = SVector::<f64, N>::zeros();
        let mut m_bar = self.m_bar;
        for i in 0..N {
            let k0 = p.k0[i];
            let u = -accel_prev[i] + r.theta_ddot[i] - 2.0 * k0 * e_dot[i] - k0 * k0 * e[i];
            tau[i] = self.sample.tau_prev[i] + self.m_bar[i] * u;
            let next = (m_bar[i] + ts * (-p.alpha[i] * (s_dot[i] * s[i] + p.delta[i] * s[i] * s[i]))).max(p.m_bar_min[i]);
            m_bar[i] = match &p.m_bar_max {
                Some(m) => next.min(m[i]),
                None => next,
            };
        }
        let tau = self.sample.limit(&tau, t)?;
        all_finite(t, &[("m_bar", &m_bar), ("s", &s)])?;
        self.last = Telemetry {
            s,
            tde: accel_prev - self.sample.tau_prev.component_div(&self.m_bar),
            gains: [self.m_bar, SVector::zeros(), SVector::zeros()],
        };
        self.m_bar = m_bar;
        self.s_prev = s;
        self.sample.commit(t, &y.theta_dot, &tau);
        Ok(tau)
    }

    fn set_applied_torque(&mut self, tau: &SVector<f64, N>) {
        self.sample.tau_prev = *tau;
    }

    fn reset(&mut self) {
        self.sample.reset();
        self.m_bar = self.p.m_bar_min;
        self.s_prev = SVector::zeros();
        self.last = Telemetry::default();
    }

    fn telemetry(&self) -> Telemetry<N> {
        self.last
    }

    fn gain_names(&self) -> &'static [&'static str] {
        &["M_bar"]
    }

    fn sample_time(&self) -> f64 {
        self.sample.ts
    }

    fn torque_limit(&self) -> SVector<f64, N> {
        self.sample.tau_max
    }
}
