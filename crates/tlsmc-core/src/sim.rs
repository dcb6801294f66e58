//! The sampled-data simulation of docs/model.md §6: zero-order hold, RK4 substeps, actuator limit,
//! sensor model, and a record of every sample. One protocol for every controller.

use nalgebra::SVector;

use crate::controller::{Controller, MAX_GAINS};
use crate::disturbance::Disturbance;
use crate::error::{invalid, Error, Joint, Result};
use crate::plant::{Plant, State};
use crate::reference::Trajectory;
use crate::sensor::{Sensor, SensorModel};

/// How a run is sampled and what the loop around the controller looks like.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SimConfig<const N: usize> {
    /// Controller period `Ts` (s).
    pub ts: f64,
    /// RK4 substeps per sample (`h = Ts / substeps`).
    pub substeps: u32,
    /// Run length (s): `round(duration / Ts)` samples at `t = k·Ts`.
    pub duration: f64,
    /// Actuator limit `|τ_i| ≤ τ_max,i` (N·m).
    pub tau_max: SVector<f64, N>,
    pub initial: State<N>,
    pub sensor: SensorModel,
}

impl<const N: usize> SimConfig<N> {
    pub fn validate(&self) -> Result<()> {
        if !(self.ts.is_finite() && self.ts > 0.0) {
            return Err(invalid("ts", None, self.ts, "must be finite and > 0"));
        }
        if self.substeps == 0 {
            return Err(invalid("substeps", None, 0.0, "must be ≥ 1"));
        }
        if !(self.duration.is_finite() && self.duration > 0.0) {
            return Err(invalid("duration", None, self.duration, "must be finite and > 0"));
        }
        if self.samples() > MAX_SAMPLES {
            return Err(invalid(
                "duration",
                None,
                self.duration,
                "must give at most 100 million samples (duration / ts)",
            ));
        }
        crate::controller::positive("tau_max", &self.tau_max)?;
        for (name, v) in [("theta0", &self.initial.theta), ("theta_dot0", &self.initial.theta_dot)] {
            if let Some(i) = v.iter().position(|x| !x.is_finite()) {
                return Err(invalid(name, Some(i), v[i], "must be finite"));
            }
        }
        self.sensor.validate()
    }

    /// Number of samples in a run.
    pub fn samples(&self) -> usize {
        (self.duration / self.ts).round() as usize
    }
}

/// A record is preallocated for the whole run; this caps what a typo in a duration can ask for.
pub const MAX_SAMPLES: usize = 100_000_000;

/// Every sample of a run, column by column (row `k` is time `t = k·Ts`).
#[derive(Clone, Debug, PartialEq)]
pub struct Record<const N: usize> {
    pub controller: &'static str,
    pub gain_names: &'static [&'static str],
    pub t: Vec<f64>,
    /// True plant position and velocity.
    pub theta: Vec<SVector<f64, N>>,
    pub theta_dot: Vec<SVector<f64, N>>,
    /// What the controller measured.
    pub theta_measured: Vec<SVector<f64, N>>,
    pub theta_dot_measured: Vec<SVector<f64, N>>,
    pub theta_d: Vec<SVector<f64, N>>,
    /// Tracking error `θ − θ_d` of the true plant.
    pub e: Vec<SVector<f64, N>>,
    /// Torque applied over `[t, t + Ts)`.
    pub tau: Vec<SVector<f64, N>>,
    /// Disturbance torque at `t`.
    pub tau_d: Vec<SVector<f64, N>>,
    pub s: Vec<SVector<f64, N>>,
    pub tde: Vec<SVector<f64, N>>,
    /// One column per name in `gain_names`.
    pub gains: Vec<Vec<SVector<f64, N>>>,
}

impl<const N: usize> Record<N> {
    fn with_capacity(n: usize, controller: &'static str, gain_names: &'static [&'static str]) -> Self {
        let col = || Vec::with_capacity(n);
        Self {
            controller,
            gain_names,
            t: Vec::with_capacity(n),
            theta: col(),
            theta_dot: col(),
            theta_measured: col(),
            theta_dot_measured: col(),
            theta_d: col(),
            e: col(),
            tau: col(),
            tau_d: col(),
            s: col(),
            tde: col(),
            gains: (0..gain_names.len().min(MAX_GAINS)).map(|_| col()).collect(),
        }
    }

    /// A record of no samples (a run refused before its first).
    pub fn empty(controller: &'static str) -> Self {
        Self::with_capacity(0, controller, &[])
    }

    pub fn len(&self) -> usize {
        self.t.len()
    }

    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// MA and RMS of the tracking error over `window` (Table 3 uses `(5.0, 8.0)`).
    pub fn metrics(&self, window: (f64, f64)) -> Result<Metrics<N>> {
        metrics(&self.t, &self.e, window)
    }
}

/// A run that stopped on an error, with every sample recorded up to it (nothing logged is lost).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{error} (after {} recorded samples)", record.len())]
pub struct RunError<const N: usize> {
    pub error: Error,
    /// Boxed so that `Result<Record, RunError>` stays small on the success path.
    pub record: Box<Record<N>>,
}

/// Runs `controller` against `plant` for one scenario. Allocates the record up front; the
/// loop itself does not allocate.
pub fn simulate<const N: usize, P, C, R, D>(
    plant: &P,
    controller: &mut C,
    reference: &R,
    disturbance: &D,
    config: &SimConfig<N>,
) -> core::result::Result<Record<N>, RunError<N>>
where
    P: Plant<N>,
    C: Controller<N> + ?Sized,
    R: Trajectory<N> + ?Sized,
    D: Disturbance<N> + ?Sized,
{
    simulate_with_progress(plant, controller, reference, disturbance, config, &mut |_, _| true)
}

/// As [`simulate`], calling `progress(done, total)` every 1000 samples; returning `false` from it
/// stops the run early (the record then holds what was done).
pub fn simulate_with_progress<const N: usize, P, C, R, D>(
    plant: &P,
    controller: &mut C,
    reference: &R,
    disturbance: &D,
    config: &SimConfig<N>,
    progress: &mut dyn FnMut(usize, usize) -> bool,
) -> core::result::Result<Record<N>, RunError<N>>
where
    P: Plant<N>,
    C: Controller<N> + ?Sized,
    R: Trajectory<N> + ?Sized,
    D: Disturbance<N> + ?Sized,
{
    let empty = |error| RunError {
        error,
        record: Box::new(Record::with_capacity(0, controller.name(), controller.gain_names())),
    };
    config.validate().map_err(empty)?;
    if (controller.sample_time() - config.ts).abs() > 1e-12 * config.ts {
        return Err(empty(invalid(
            "ts",
            None,
            controller.sample_time(),
            "controller sample time must equal the simulation's ts",
        )));
    }
    let n = config.samples();
    let mut rec = Record::with_capacity(n, controller.name(), controller.gain_names());
    let mut sensor = Sensor::<N>::new(config.sensor, config.ts).map_err(empty)?;
    let h = config.ts / f64::from(config.substeps);
    let mut x = config.initial;
    let mut tau_d = |t: f64| disturbance.at(t);
    for k in 0..n {
        let t = k as f64 * config.ts;
        let y = sensor.measure(&x);
        let r = reference.at(t);
        let command = match controller.step(t, &y, &r) {
            Ok(command) => command,
            Err(error) => {
                return Err(RunError {
                    error,
                    record: Box::new(rec),
                })
            }
        };
        // The actuator saturates at its own limit; the TDE must see what it really applied.
        let tau = command.zip_map(&config.tau_max, |v, m| v.clamp(-m, m));
        if tau != command {
            controller.set_applied_torque(&tau);
        }
        let tel = controller.telemetry();
        rec.t.push(t);
        rec.theta.push(x.theta);
        rec.theta_dot.push(x.theta_dot);
        rec.theta_measured.push(y.theta);
        rec.theta_dot_measured.push(y.theta_dot);
        rec.theta_d.push(r.theta);
        rec.e.push(x.theta - r.theta);
        rec.tau.push(tau);
        rec.tau_d.push(disturbance.at(t));
        rec.s.push(tel.s);
        rec.tde.push(tel.tde);
        for (col, g) in rec.gains.iter_mut().zip(tel.gains.iter()) {
            col.push(*g);
        }
        x = plant.advance(&x, &tau, &mut tau_d, t, h, config.substeps);
        if !x.is_finite() {
            let (name, v) = if x.theta.iter().all(|v| v.is_finite()) {
                ("theta_dot", &x.theta_dot)
            } else {
                ("theta", &x.theta)
            };
            let error = Error::Diverged {
                name,
                joint: Joint(v.iter().position(|v| !v.is_finite())),
                t: t + config.ts,
            };
            return Err(RunError {
                error,
                record: Box::new(rec),
            });
        }
        if (k + 1) % 1000 == 0 && !progress(k + 1, n) {
            break;
        }
    }
    Ok(rec)
}

/// Table 3's statistics for each joint, in degrees.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Metrics<const N: usize> {
    /// Maximum absolute error `max |e|`.
    pub ma_deg: SVector<f64, N>,
    /// Root-mean-square error `sqrt(mean e²)`.
    pub rms_deg: SVector<f64, N>,
    /// Samples inside the window.
    pub samples: usize,
}

/// MA and RMS of `e` (rad) over `lo ≤ t ≤ hi`, in degrees.
pub fn metrics<const N: usize>(t: &[f64], e: &[SVector<f64, N>], window: (f64, f64)) -> Result<Metrics<N>> {
    let (lo, hi) = window;
    if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
        return Err(invalid("window", None, lo, "must be finite with start ≤ end"));
    }
    if t.len() != e.len() {
        return Err(invalid("e", None, e.len() as f64, "must have one row per time sample"));
    }
    // Sample times are k·Ts in floating point; a hair of slack keeps the end points in.
    let slack = 1e-9 * (1.0 + hi.abs());
    let mut ma = SVector::<f64, N>::zeros();
    let mut sq = SVector::<f64, N>::zeros();
    let mut count = 0usize;
    for (&tk, ek) in t.iter().zip(e) {
        if tk >= lo - slack && tk <= hi + slack {
            ma = ma.zip_map(ek, |m, v| m.max(v.abs()));
            sq += ek.component_mul(ek);
            count += 1;
        }
    }
    if count == 0 {
        return Err(invalid("window", None, lo, "contains no samples of the run"));
    }
    Ok(Metrics {
        ma_deg: ma.map(f64::to_degrees),
        rms_deg: (sq / count as f64).map(|v| v.sqrt().to_degrees()),
        samples: count,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;

    #[test]
    fn metrics_by_hand() {
        let t: Vec<f64> = (0..10).map(f64::from).collect();
        let e: Vec<Vector2<f64>> = (0..10)
            .map(|k| Vector2::new(f64::from(k).to_radians(), if k % 2 == 0 { 1f64 } else { -1f64 }.to_radians()))
            .collect();
        let m = metrics(&t, &e, (5.0, 8.0)).unwrap();
        assert_eq!(m.samples, 4);
        assert!((m.ma_deg[0] - 8.0).abs() < 1e-12);
        let rms = ((25.0 + 36.0 + 49.0 + 64.0) / 4.0_f64).sqrt();
        assert!((m.rms_deg[0] - rms).abs() < 1e-12);
        assert!((m.ma_deg[1] - 1.0).abs() < 1e-12 && (m.rms_deg[1] - 1.0).abs() < 1e-12);
        assert!(metrics(&t, &e, (20.0, 30.0))
            .unwrap_err()
            .to_string()
            .contains("contains no samples"));
        assert!(metrics(&t, &e, (8.0, 5.0)).is_err());
    }
}
