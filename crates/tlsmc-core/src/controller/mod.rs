//! The four controllers of the paper behind one trait, and the bookkeeping they share: input
//! checks, the TDE acceleration estimate, the output limit and the previous applied torque.

mod mltde;
mod named;
mod pppd;
mod proposed;
mod rltde;

pub use mltde::{Mltde, MltdeParams, MLTDE_SEARCH_SPACE};
pub(crate) use named::named_params;
pub use named::{NamedParams, ParamMut, ParamRef, TextRule};
pub use pppd::{Pppd, PppdParams, PPPD_SEARCH_SPACE};
pub use proposed::{Proposed, ProposedParams, PROPOSED_SEARCH_SPACE};
pub use rltde::{Rltde, RltdeParams, RLTDE_SEARCH_SPACE};

use nalgebra::SVector;

use crate::error::{check_non_negative, check_positive, check_sample_time, Error, Joint, Result};

/// One parameter's range in a controller's search space for equal-effort tuning (`tlsmc tune`):
/// the scenario's value of `name` times a factor drawn log-uniformly from `low..=high` (a
/// per-joint parameter keeps its ratio between joints). Each controller declares its space
/// beside its parameters; a test builds every controller at both ends of every range.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SearchRange {
    pub name: &'static str,
    pub low: f64,
    pub high: f64,
}

impl SearchRange {
    pub const fn new(name: &'static str, low: f64, high: f64) -> Self {
        Self { name, low, high }
    }
}

/// What a controller reads at sample `k`: measured joint positions and velocities.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Measurement<const N: usize> {
    pub theta: SVector<f64, N>,
    pub theta_dot: SVector<f64, N>,
}

/// The desired trajectory at sample `k`, with its exact derivatives.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reference<const N: usize> {
    pub theta: SVector<f64, N>,
    pub theta_dot: SVector<f64, N>,
    pub theta_ddot: SVector<f64, N>,
}

/// The most adapted-gain channels any controller here reports (the proposed one: K0, K1, K2).
pub const MAX_GAINS: usize = 3;

/// What a user plots after a step: the sliding variable, the adapted gains, the TDE estimate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Telemetry<const N: usize> {
    /// The sliding variable `s` (PPPD, which has none, reports its transformed error `ε`).
    pub s: SVector<f64, N>,
    /// The TDE estimate `v̂` of eq. (8) (zero for PPPD, which has no estimator).
    pub tde: SVector<f64, N>,
    /// The adapted gains, named by [`Controller::gain_names`]; unused channels are zero.
    pub gains: [SVector<f64, N>; MAX_GAINS],
}

impl<const N: usize> Default for Telemetry<N> {
    fn default() -> Self {
        Self {
            s: SVector::zeros(),
            tde: SVector::zeros(),
            gains: [SVector::zeros(); MAX_GAINS],
        }
    }
}

/// A discrete-time joint-space position controller with `N` joints.
///
/// `step` is called once per sample with non-decreasing `t`. It never allocates and never
/// panics: bad input is an [`Error`] and leaves the controller exactly as it was.
pub trait Controller<const N: usize> {
    /// The name used in tables and files ("Proposed", "RLTDE", "MLTDE", "PPPD").
    fn name(&self) -> &'static str;

    /// Computes the torque for sample `k` at time `t` (s), already clamped to the output limit.
    fn step(&mut self, t: f64, y: &Measurement<N>, r: &Reference<N>) -> Result<SVector<f64, N>>;

    /// Tells the controller the torque the actuator really applied after the last step, when it
    /// differs from the command (a tighter actuator limit, a watchdog ramp). The TDE of the next
    /// step uses it.
    fn set_applied_torque(&mut self, tau: &SVector<f64, N>);

    /// Back to the state before the first step; parameters are kept.
    fn reset(&mut self);

    /// Signals of the last step.
    fn telemetry(&self) -> Telemetry<N>;

    /// Names of the used entries of [`Telemetry::gains`], in order.
    fn gain_names(&self) -> &'static [&'static str];

    /// The sample time `Ts` (s).
    fn sample_time(&self) -> f64;

    /// The output limit `τ_max` per joint (N·m).
    fn torque_limit(&self) -> SVector<f64, N>;
}

/// State every controller keeps between samples, and the checks around each step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct SampleState<const N: usize> {
    pub ts: f64,
    pub tau_max: SVector<f64, N>,
    /// Samples taken since the last reset.
    pub k: u64,
    pub t_prev: f64,
    pub theta_dot_prev: SVector<f64, N>,
    /// The torque applied over the previous interval, `τ_{k−1}`.
    pub tau_prev: SVector<f64, N>,
}

impl<const N: usize> SampleState<N> {
    pub fn new(ts: f64, tau_max: SVector<f64, N>) -> Result<Self> {
        check_sample_time(ts)?;
        positive("tau_max", &tau_max)?;
        Ok(Self {
            ts,
            tau_max,
            k: 0,
            t_prev: f64::NEG_INFINITY,
            theta_dot_prev: SVector::zeros(),
            tau_prev: SVector::zeros(),
        })
    }

    pub fn reset(&mut self) {
        *self = Self {
            k: 0,
            t_prev: f64::NEG_INFINITY,
            theta_dot_prev: SVector::zeros(),
            tau_prev: SVector::zeros(),
            ..*self
        };
    }

    /// Rejects a non-finite input or a time before the previous step's.
    pub fn check_inputs(&self, t: f64, y: &Measurement<N>, r: &Reference<N>) -> Result<()> {
        if !t.is_finite() || t < self.t_prev {
            return Err(Error::TimeWentBackwards { t, previous: self.t_prev });
        }
        for (name, v) in [
            ("theta", &y.theta),
            ("theta_dot", &y.theta_dot),
            ("theta_d", &r.theta),
            ("theta_d_dot", &r.theta_dot),
            ("theta_d_ddot", &r.theta_ddot),
        ] {
            if let Some(i) = v.iter().position(|x| !x.is_finite()) {
                return Err(Error::NonFiniteInput {
                    name,
                    joint: Joint(Some(i)),
                    value: v[i],
                    t,
                });
            }
        }
        Ok(())
    }

    /// The TDE acceleration `θ̈_{k−1} = (θ̇_k − θ̇_{k−1})/Ts`, zero at `k = 0` (docs/model.md §6).
    pub fn accel_prev(&self, theta_dot: &SVector<f64, N>) -> SVector<f64, N> {
        if self.k == 0 {
            SVector::zeros()
        } else {
            (theta_dot - self.theta_dot_prev) / self.ts
        }
    }

    /// Clamps to the output limit, refusing a torque that is not a number at all.
    pub fn limit(&self, tau: &SVector<f64, N>, t: f64) -> Result<SVector<f64, N>> {
        if let Some(i) = tau.iter().position(|x| x.is_nan()) {
            return Err(Error::NonFiniteOutput {
                name: "tau",
                joint: Joint(Some(i)),
                t,
            });
        }
        Ok(tau.zip_map(&self.tau_max, |v, m| v.clamp(-m, m)))
    }

    /// Records the sample once everything about it has been accepted.
    pub fn commit(&mut self, t: f64, theta_dot: &SVector<f64, N>, tau: &SVector<f64, N>) {
        self.k += 1;
        self.t_prev = t;
        self.theta_dot_prev = *theta_dot;
        self.tau_prev = *tau;
    }
}

/// Every entry strictly positive and inside the parameter envelope (`PARAM_MIN..=PARAM_MAX`).
pub(crate) fn positive<const N: usize>(name: &'static str, v: &SVector<f64, N>) -> Result<()> {
    for (i, &x) in v.iter().enumerate() {
        check_positive(name, Some(i), x)?;
    }
    Ok(())
}

/// Every entry non-negative and at most `PARAM_MAX`.
pub(crate) fn non_negative<const N: usize>(name: &'static str, v: &SVector<f64, N>) -> Result<()> {
    for (i, &x) in v.iter().enumerate() {
        check_non_negative(name, Some(i), x)?;
    }
    Ok(())
}

/// Per-joint values from a table: joint `i` takes `values[i]`, joints past the table take its
/// last entry (so `N = 1` gets joint 1 of the paper and `N > 2` repeats joint 2).
pub(crate) fn per_joint<const N: usize>(values: &[f64]) -> SVector<f64, N> {
    SVector::from_fn(|i, _| values[i.min(values.len() - 1)])
}

/// A projection bound `|x| ≤ max`, if one is set.
pub(crate) fn project<const N: usize>(x: SVector<f64, N>, max: Option<&SVector<f64, N>>) -> SVector<f64, N> {
    match max {
        Some(m) => x.zip_map(m, |v, b| v.clamp(-b, b)),
        None => x,
    }
}

/// Refuses a step whose new state came out NaN or infinite, naming the first such entry.
pub(crate) fn all_finite<const N: usize>(t: f64, outputs: &[(&'static str, &SVector<f64, N>)]) -> Result<()> {
    for &(name, v) in outputs {
        if let Some(i) = v.iter().position(|x| !x.is_finite()) {
            return Err(Error::NonFiniteOutput {
                name,
                joint: Joint(Some(i)),
                t,
            });
        }
    }
    Ok(())
}
