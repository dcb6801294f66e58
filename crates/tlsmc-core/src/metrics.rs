//! The metrics a control engineer compares runs by, per joint, defined once here and computed
//! sample by sample by [`Accumulator`] (a batch run needs no record to get them).
//!
//! Over the window `W = {k : lo ≤ t_k ≤ hi}` with `n_W` samples, sample time `Ts`, tracking
//! error `e = θ − θ_d` (rad, reported in degrees) and applied torque `τ` (N·m), for joint `i`:
//!
//! | field        | formula                                                         | unit  |
//! |--------------|-----------------------------------------------------------------|-------|
//! | `ma_deg`     | `max_{k∈W} |e_ik|` (Table 3's MA)                               | °     |
//! | `rms_deg`    | `sqrt(Σ_{k∈W} e_ik² / n_W)` (Table 3's RMS)                     | °     |
//! | `iae_deg_s`  | `Σ_{k∈W} |e_ik| · Ts` (integral of `|e|`, rectangle rule)       | °·s   |
//! | `tau_rms`    | `sqrt(Σ_{k∈W} τ_ik² / n_W)` (control effort)                    | N·m   |
//! | `chattering` | `Σ_{k,k−1∈W} |τ_ik − τ_i,k−1| / ((n_W − 1)·Ts)` (total variation of `τ` per second) | N·m/s |
//! | `saturation` | `#{k∈W : |τ_ik| ≥ τ_max,i} / n_W`                               | 1     |
//! | `recovery_s` | see below                                                       | s     |
//!
//! Recovery after a disturbance pulse: the pulse is the first stretch of samples where the
//! disturbance torque is non-zero on any joint, from `t_s` (its first sample) to `t_e` (the
//! first sample after it where the disturbance is zero on every joint). The band of joint `i`
//! is `b_i = max(2 · max_{k∈W, t_k<t_s} |e_ik|, 1e-9 rad)`: twice the steady error the window saw
//! before the pulse. The recovery time is `t_last + Ts − t_e`, where `t_last` is the last sample
//! at or after `t_e` with `|e_ik| > b_i` (0 when the error is inside the band from `t_e` on;
//! `+∞` when it is outside at the run's last sample: not recovered). It is NaN when the run has
//! no pulse, the pulse does not end within the run, or no window sample precedes it.

use nalgebra::SVector;

use crate::error::{invalid, Result};

/// Every metric of one run, per joint (see the module documentation for the formulas).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Metrics<const N: usize> {
    /// Maximum absolute tracking error over the window, `max |e|` (°).
    pub ma_deg: SVector<f64, N>,
    /// Root-mean-square tracking error over the window, `sqrt(mean e²)` (°).
    pub rms_deg: SVector<f64, N>,
    /// Integral of `|e|` over the window (°·s).
    pub iae_deg_s: SVector<f64, N>,
    /// Root-mean-square applied torque over the window (N·m).
    pub tau_rms: SVector<f64, N>,
    /// Total variation of the applied torque per second over the window (N·m/s).
    pub chattering: SVector<f64, N>,
    /// Fraction of window samples with the torque at the actuator limit.
    pub saturation: SVector<f64, N>,
    /// Time from the end of the first disturbance pulse until the error stays in its band (s).
    pub recovery_s: SVector<f64, N>,
    /// Samples inside the window.
    pub samples: usize,
}

/// The names of the per-joint fields of [`Metrics`], in order (columns of a batch table).
pub const METRIC_NAMES: [&str; 7] = [
    "ma_deg",
    "rms_deg",
    "iae_deg_s",
    "tau_rms",
    "chattering",
    "saturation",
    "recovery_s",
];

impl<const N: usize> Metrics<N> {
    /// The per-joint fields in the order of [`METRIC_NAMES`].
    pub fn fields(&self) -> [&SVector<f64, N>; 7] {
        [
            &self.ma_deg,
            &self.rms_deg,
            &self.iae_deg_s,
            &self.tau_rms,
            &self.chattering,
            &self.saturation,
            &self.recovery_s,
        ]
    }
}

/// The smallest recovery band (rad): a loop with no error before the pulse still gets one.
pub const MIN_RECOVERY_BAND: f64 = 1e-9;

/// Where the run is with respect to the first disturbance pulse.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Pulse {
    Before,
    During,
    /// The pulse ended at this sample time.
    After(f64),
}

/// Computes [`Metrics`] from a run's samples, one at a time, without storing them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Accumulator<const N: usize> {
    lo: f64,
    hi: f64,
    ts: f64,
    tau_max: SVector<f64, N>,
    count: usize,
    ma: SVector<f64, N>,
    sq: SVector<f64, N>,
    abs_sum: SVector<f64, N>,
    tau_sq: SVector<f64, N>,
    tv: SVector<f64, N>,
    saturated: SVector<f64, N>,
    tau_prev: Option<SVector<f64, N>>,
    pulse: Pulse,
    /// Window samples seen before the pulse, and their largest |e|.
    before: usize,
    pre_max: SVector<f64, N>,
    /// Last sample time at or after the pulse's end with the error out of its band.
    last_out: SVector<f64, N>,
    last_t: f64,
}

impl<const N: usize> Accumulator<N> {
    /// An accumulator for the window `lo ≤ t ≤ hi` (s) of a run sampled at `ts` with actuator
    /// limit `tau_max`.
    pub fn new(window: (f64, f64), ts: f64, tau_max: SVector<f64, N>) -> Result<Self> {
        let (lo, hi) = window;
        if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
            return Err(invalid("window", None, lo, "must be finite with start ≤ end"));
        }
        if !(ts.is_finite() && ts > 0.0) {
            return Err(invalid("ts", None, ts, "must be finite and > 0"));
        }
        // Sample times are k·Ts in floating point; a hair of slack keeps the end points in.
        let slack = 1e-9 * (1.0 + hi.abs());
        let z = SVector::zeros();
        Ok(Self {
            lo: lo - slack,
            hi: hi + slack,
            ts,
            tau_max,
            count: 0,
            ma: z,
            sq: z,
            abs_sum: z,
            tau_sq: z,
            tv: z,
            saturated: z,
            tau_prev: None,
            pulse: Pulse::Before,
            before: 0,
            pre_max: z,
            last_out: SVector::repeat(f64::NEG_INFINITY),
            last_t: f64::NEG_INFINITY,
        })
    }

    /// Adds the sample at time `t`: tracking error `e` (rad), applied torque `tau`, disturbance
    /// torque `tau_d`. Samples come in time order.
    #[inline]
    pub fn push(&mut self, t: f64, e: &SVector<f64, N>, tau: &SVector<f64, N>, tau_d: &SVector<f64, N>) {
        let in_window = t >= self.lo && t <= self.hi;
        let disturbed = tau_d.iter().any(|&d| d != 0.0);
        match self.pulse {
            Pulse::Before if disturbed => self.pulse = Pulse::During,
            Pulse::During if !disturbed => self.pulse = Pulse::After(t),
            _ => {}
        }
        match self.pulse {
            Pulse::Before if in_window => {
                self.before += 1;
                self.pre_max = self.pre_max.zip_map(e, |m, v| m.max(v.abs()));
            }
            Pulse::After(_) => {
                for i in 0..N {
                    let band = (2.0 * self.pre_max[i]).max(MIN_RECOVERY_BAND);
                    if e[i].abs() > band {
                        self.last_out[i] = t;
                    }
                }
            }
            _ => {}
        }
        self.last_t = t;
        if !in_window {
            self.tau_prev = None;
            return;
        }
        self.count += 1;
        for i in 0..N {
            let a = e[i].abs();
            self.ma[i] = self.ma[i].max(a);
            self.sq[i] += e[i] * e[i];
            self.abs_sum[i] += a;
            self.tau_sq[i] += tau[i] * tau[i];
            if tau[i].abs() >= self.tau_max[i] {
                self.saturated[i] += 1.0;
            }
        }
        if let Some(prev) = self.tau_prev {
            self.tv += (tau - prev).abs();
        }
        self.tau_prev = Some(*tau);
    }

    /// The metrics of the samples pushed so far.
    pub fn finish(&self) -> Result<Metrics<N>> {
        if self.count == 0 {
            return Err(invalid("window", None, self.lo, "contains no samples of the run"));
        }
        let n = self.count as f64;
        let span = (self.count - 1) as f64 * self.ts;
        let recovery = match self.pulse {
            Pulse::After(t_e) if self.before > 0 => self.last_out.map(|last| {
                if last == f64::NEG_INFINITY {
                    0.0
                } else if last >= self.last_t {
                    f64::INFINITY
                } else {
                    last + self.ts - t_e
                }
            }),
            _ => SVector::repeat(f64::NAN),
        };
        Ok(Metrics {
            ma_deg: self.ma.map(f64::to_degrees),
            rms_deg: (self.sq / n).map(|v| v.sqrt().to_degrees()),
            iae_deg_s: (self.abs_sum * self.ts).map(f64::to_degrees),
            tau_rms: (self.tau_sq / n).map(f64::sqrt),
            chattering: if self.count > 1 {
                self.tv / span
            } else {
                SVector::repeat(f64::NAN)
            },
            saturation: self.saturated / n,
            recovery_s: recovery,
            samples: self.count,
        })
    }
}

/// Every [`Metrics`] field of a run's columns over `window` (`Record::metrics`, and a record
/// whose columns live elsewhere, as the Python bindings' arrays do). Rows past the shortest
/// column are ignored.
pub fn of_columns<const N: usize>(
    t: &[f64],
    e: &[SVector<f64, N>],
    tau: &[SVector<f64, N>],
    tau_d: &[SVector<f64, N>],
    ts: f64,
    tau_max: SVector<f64, N>,
    window: (f64, f64),
) -> Result<Metrics<N>> {
    let mut acc = Accumulator::new(window, ts, tau_max)?;
    for (((&tk, ek), uk), dk) in t.iter().zip(e).zip(tau).zip(tau_d) {
        acc.push(tk, ek, uk, dk);
    }
    acc.finish()
}

/// Metrics of the tracking error `e` (rad) alone over `lo ≤ t ≤ hi`: the torque metrics are
/// those of a zero torque and there is no pulse. For a full run use `Record::metrics`.
pub fn metrics<const N: usize>(t: &[f64], e: &[SVector<f64, N>], window: (f64, f64)) -> Result<Metrics<N>> {
    if t.len() != e.len() {
        return Err(invalid("e", None, e.len() as f64, "must have one row per time sample"));
    }
    let ts = if t.len() > 1 { t[1] - t[0] } else { 1.0 };
    let ts = if ts.is_finite() && ts > 0.0 { ts } else { 1.0 };
    let mut acc = Accumulator::new(window, ts, SVector::repeat(f64::INFINITY))?;
    let z = SVector::zeros();
    for (&tk, ek) in t.iter().zip(e) {
        acc.push(tk, ek, &z, &z);
    }
    acc.finish()
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Vector1, Vector2};

    #[test]
    fn tracking_metrics_by_hand() {
        let t: Vec<f64> = (0..10).map(f64::from).collect();
        let e: Vec<Vector2<f64>> = (0..10)
            .map(|k| Vector2::new(f64::from(k).to_radians(), if k % 2 == 0 { 1f64 } else { -1f64 }.to_radians()))
            .collect();
        let m = metrics(&t, &e, (5.0, 8.0)).unwrap();
        assert_eq!(m.samples, 4);
        assert!((m.ma_deg[0] - 8.0).abs() < 1e-12);
        let rms = ((25.0 + 36.0 + 49.0 + 64.0) / 4.0_f64).sqrt();
        assert!((m.rms_deg[0] - rms).abs() < 1e-12);
        assert!((m.iae_deg_s[0] - 26.0).abs() < 1e-12);
        assert!((m.ma_deg[1] - 1.0).abs() < 1e-12 && (m.rms_deg[1] - 1.0).abs() < 1e-12);
        assert!(m.recovery_s[0].is_nan());
        assert!(metrics(&t, &e, (20.0, 30.0))
            .unwrap_err()
            .to_string()
            .contains("contains no samples"));
        assert!(metrics(&t, &e, (8.0, 5.0)).is_err());
    }

    #[test]
    fn torque_metrics_by_hand() {
        // τ = 0, 10, −10, 10 (limit 10) at Ts = 0.5 over the whole window.
        let mut acc = Accumulator::<1>::new((0.0, 1.5), 0.5, Vector1::new(10.0)).unwrap();
        let z = Vector1::zeros();
        for (k, tau) in [0.0, 10.0, -10.0, 10.0].into_iter().enumerate() {
            acc.push(k as f64 * 0.5, &z, &Vector1::new(tau), &z);
        }
        let m = acc.finish().unwrap();
        assert!((m.tau_rms[0] - (300.0_f64 / 4.0).sqrt()).abs() < 1e-12);
        // Total variation 10 + 20 + 20 = 50 N·m over 1.5 s.
        assert!((m.chattering[0] - 50.0 / 1.5).abs() < 1e-12);
        assert!((m.saturation[0] - 0.75).abs() < 1e-12);
    }

    #[test]
    fn recovery_after_a_pulse_by_hand() {
        // Ts = 1: steady |e| ≤ 1 before the pulse (band 2), pulse on samples 3–4, error out of
        // band at samples 5 and 6, back in from 7 on: recovery = 6 + 1 − 5 = 2 s.
        let errors = [1.0, -0.5, 0.2, 5.0, 9.0, 4.0, 3.0, 1.9, 0.1, 0.0];
        let run = |errors: &[f64]| {
            let mut acc = Accumulator::<1>::new((0.0, 100.0), 1.0, Vector1::new(1.0)).unwrap();
            for (k, &e) in errors.iter().enumerate() {
                let d = if k == 3 || k == 4 { 1.0 } else { 0.0 };
                acc.push(k as f64, &Vector1::new(e), &Vector1::zeros(), &Vector1::new(d));
            }
            acc.finish().unwrap().recovery_s[0]
        };
        assert_eq!(run(&errors), 2.0);
        let mut never = errors;
        never[9] = 3.0;
        assert_eq!(run(&never), f64::INFINITY);
        let mut at_once = errors;
        at_once[5] = 0.0;
        at_once[6] = 0.0;
        assert_eq!(run(&at_once), 0.0);
        assert!(run(&errors[..4]).is_nan(), "a pulse that does not end has no recovery");
    }
}
