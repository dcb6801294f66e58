//! PPPD: prescribed-performance PD control (ref. [48], eqs. (26)–(28), docs/model.md §5).

use nalgebra::SVector;

use super::{all_finite, non_negative, per_joint, positive, Controller, Measurement, Reference, SampleState, Telemetry};
use crate::error::{check_non_negative, invalid, Result};

/// How far inside its open interval `e/ρ` is held, keeping the log finite (the paper's 0.001).
pub const PPPD_MARGIN: f64 = 0.001;
/// The smallest undershoot `κ` accepted: ten margins, so `e/ρ = 0` stays well inside the
/// clamped interval of eq. (27).
pub const KAPPA_MIN: f64 = 0.01;

/// Parameters of [`Pppd`]; `Default` is Table 2 (angles in rad).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PppdParams<const N: usize> {
    /// Initial and final error bounds `ρ0 > ρ∞ > 0` (rad), eq. (26).
    pub rho0: SVector<f64, N>,
    pub rho_inf: SVector<f64, N>,
    /// Decay rate `γ` (1/s).
    pub gamma: f64,
    /// Undershoot `κ ∈ (0, 1]`, eq. (27).
    pub kappa: f64,
    /// Gains `Kv, Kp, Kε` of eq. (28).
    pub kv: SVector<f64, N>,
    pub kp: SVector<f64, N>,
    pub k_eps: SVector<f64, N>,
    pub ts: f64,
    pub tau_max: SVector<f64, N>,
}

super::named_params!(PppdParams, [rho0, rho_inf, gamma, kappa, kv, kp, k_eps, ts, tau_max]);

impl<const N: usize> Default for PppdParams<N> {
    fn default() -> Self {
        Self {
            rho0: per_joint(&[60f64.to_radians()]),
            rho_inf: per_joint(&[0.287f64.to_radians()]),
            gamma: 5.0,
            kappa: 1.0,
            kv: per_joint(&[5.0]),
            kp: per_joint(&[100.0]),
            k_eps: per_joint(&[5.0, 1.0]),
            ts: 1e-3,
            tau_max: per_joint(&[200.0]),
        }
    }
}

use super::SearchRange;

/// The search space of [`Pppd`] (see [`SearchRange`]): ×1/10..×10 around the scenario's value,
/// except `rho_inf` (×1/5..×5, staying below `rho0`) and `kappa` (×1/10..×1: it must stay in
/// (0, 1], and Table 2's is 1). Not tuned: `rho0` (the prescribed start bound), `ts`, `tau_max`.
pub const PPPD_SEARCH_SPACE: &[SearchRange] = &[
    SearchRange::new("rho_inf", 0.2, 5.0),
    SearchRange::new("gamma", 0.1, 10.0),
    SearchRange::new("kappa", 0.1, 1.0),
    SearchRange::new("kv", 0.1, 10.0),
    SearchRange::new("kp", 0.1, 10.0),
    SearchRange::new("k_eps", 0.1, 10.0),
];

#[derive(Clone, Debug, PartialEq)]
pub struct Pppd<const N: usize> {
    p: PppdParams<N>,
    sample: SampleState<N>,
    /// Whether `e_i(0) ≥ 0`, latched at the first step; it picks the branch of eq. (27).
    e0_non_negative: [bool; N],
    last: Telemetry<N>,
}

impl<const N: usize> Pppd<N> {
    pub fn new(p: PppdParams<N>) -> Result<Self> {
        positive("rho_inf", &p.rho_inf)?;
        positive("rho0", &p.rho0)?;
        if let Some(i) = (0..N).find(|&i| p.rho0[i] <= p.rho_inf[i]) {
            return Err(invalid("rho0", Some(i), p.rho0[i], "must be > rho_inf"));
        }
        check_non_negative("gamma", None, p.gamma)?;
        if !(p.kappa > 0.0 && p.kappa <= 1.0) {
            return Err(invalid("kappa", None, p.kappa, "must be in (0, 1]"));
        }
        if p.kappa < KAPPA_MIN {
            return Err(invalid(
                "kappa",
                None,
                p.kappa,
                "must be ≥ 0.01: e/ρ is held 0.001 inside (−κ, 1), so a smaller κ leaves no room below 0",
            ));
        }
        non_negative("kv", &p.kv)?;
        non_negative("kp", &p.kp)?;
        non_negative("k_eps", &p.k_eps)?;
        let sample = SampleState::new(p.ts, p.tau_max)?;
        Ok(Self {
            p,
            sample,
            e0_non_negative: [true; N],
            last: Telemetry::default(),
        })
    }

    pub fn params(&self) -> &PppdParams<N> {
        &self.p
    }

    /// `(ε, ∂ε/∂e)` of eq. (27) at error `e` and bound `rho`, on the branch `e(0) ≥ 0` or not.
    #[inline]
    pub(crate) fn transform(&self, e0_non_negative: bool, e: f64, rho: f64) -> (f64, f64) {
        let kappa = self.p.kappa;
        if e0_non_negative {
            let x = (e / rho).clamp(-kappa + PPPD_MARGIN, 1.0 - PPPD_MARGIN);
            let eps = ((kappa + x) / (kappa - kappa * x)).ln();
            (eps, (1.0 + kappa) / (rho * (kappa + x) * (1.0 - x)))
        } else {
            let x = (e / rho).clamp(-1.0 + PPPD_MARGIN, kappa - PPPD_MARGIN);
            let eps = ((kappa + kappa * x) / (kappa - x)).ln();
            (eps, (1.0 + kappa) / (rho * (1.0 + x) * (kappa - x)))
        }
    }
}

impl<const N: usize> Controller<N> for Pppd<N> {
    fn name(&self) -> &'static str {
        "PPPD"
    }

    fn step(&mut self, t: f64, y: &Measurement<N>, r: &Reference<N>) -> Result<SVector<f64, N>> {
        self.sample.check_inputs(t, y, r)?;
        let p = &self.p;
        let e = y.theta - r.theta;
        let e_dot = y.theta_dot - r.theta_dot;
        let decay = (-p.gamma * t).exp();
        let rho = (p.rho0 - p.rho_inf) * decay + p.rho_inf; // (26)
        let e0_non_negative = if self.sample.k == 0 {
            core::array::from_fn(|i| e[i] >= 0.0)
        } else {
            self.e0_non_negative
        };
        let mut tau = SVector::<f64, N>::zeros();
        let mut eps = SVector::<f64, N>::zeros();
        for i in 0..N {
            let (eps_i, deps_de) = self.transform(e0_non_negative[i], e[i], rho[i]);
            eps[i] = eps_i;
            tau[i] = -p.kv[i] * e_dot[i] - p.kp[i] * e[i] - p.k_eps[i] * deps_de * eps_i;
            // (28)
        }
        let tau = self.sample.limit(&tau, t)?;
        all_finite(t, &[("eps", &eps)])?;
        self.e0_non_negative = e0_non_negative;
        self.last = Telemetry {
            s: eps,
            tde: SVector::zeros(),
            gains: [rho, SVector::zeros(), SVector::zeros()],
        };
        self.sample.commit(t, &y.theta_dot, &tau);
        Ok(tau)
    }

    fn set_applied_torque(&mut self, tau: &SVector<f64, N>) {
        self.sample.tau_prev = *tau;
    }

    fn reset(&mut self) {
        self.sample.reset();
        self.e0_non_negative = [true; N];
        self.last = Telemetry::default();
    }

    fn telemetry(&self) -> Telemetry<N> {
        self.last
    }

    fn gain_names(&self) -> &'static [&'static str] {
        &["rho"]
    }

    fn sample_time(&self) -> f64 {
        self.sample.ts
    }

    fn torque_limit(&self) -> SVector<f64, N> {
        self.sample.tau_max
    }
}
