//! The sampled-data simulation of docs/model.md §6: zero-order hold, RK4 substeps, actuator limit,
//! sensor model, and a record of every sample. One protocol for every controller.

use nalgebra::SVector;

use crate::controller::{Controller, Measurement, Telemetry, MAX_GAINS};
use crate::disturbance::Disturbance;
use crate::error::{check_finite, check_sample_time, invalid, Error, Joint, Result};
use crate::metrics::Accumulator;
pub use crate::metrics::{metrics, Metrics};
use crate::plant::{Plant, State};
use crate::reference::Trajectory;
use crate::sensor::{ImperfectLoop, Imperfections, Sensor, SensorModel};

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
    /// Delays and noise of the loop (none by default).
    pub imperfections: Imperfections,
}

impl<const N: usize> SimConfig<N> {
    pub fn validate(&self) -> Result<()> {
        check_sample_time(self.ts)?;
        if !(1..=MAX_SUBSTEPS).contains(&self.substeps) {
            return Err(invalid("substeps", None, f64::from(self.substeps), SUBSTEPS_RULE));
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
            for (i, &x) in v.iter().enumerate() {
                check_finite(name, Some(i), x)?;
            }
        }
        self.sensor.validate()?;
        self.imperfections.validate()
    }

    /// [`SimConfig::validate`] and, for a run that keeps its [`Record`], that the record fits in
    /// [`MAX_RECORD_BYTES`] (a metrics-only run keeps none, so it may be longer).
    pub fn validate_record(&self) -> Result<()> {
        self.validate()?;
        if self.record_bytes() > MAX_RECORD_BYTES {
            return Err(invalid(
                "duration",
                None,
                self.duration,
                "the run's record would take more than 4 GB (samples × (1 + 13·joints) × 8 bytes): shorten the run, lengthen ts, or keep only metrics",
            ));
        }
        Ok(())
    }

    /// Bytes the record of a run takes: `t` and, per joint, ten signals and up to
    /// [`MAX_GAINS`] gains, all `f64`.
    pub fn record_bytes(&self) -> f64 {
        self.samples() as f64 * (1 + (10 + MAX_GAINS) * N) as f64 * 8.0
    }

    /// Number of samples in a run.
    pub fn samples(&self) -> usize {
        (self.duration / self.ts).round() as usize
    }
}

/// This caps the work a typo in a duration can ask for, with or without a record (a 2-joint run
/// takes under a minute for it; Ctrl-C stops one sooner).
pub const MAX_SAMPLES: usize = 100_000_000;
/// A record is preallocated for the whole run; this caps what it may take in memory (bytes),
/// whatever the joint count. Metrics-only runs keep no record and are not bound by it.
pub const MAX_RECORD_BYTES: f64 = 4e9;
/// The one literal of [`MAX_SUBSTEPS`], so that its rule's text is made from it.
macro_rules! max_substeps {
    () => {
        1000
    };
}
/// The most RK4 substeps per sample: `h = Ts/1000` is far finer than RK4 needs, and it bounds a
/// sample's work so that a Ctrl-C (checked every 1000 samples) is honoured within ~0.1 s.
pub const MAX_SUBSTEPS: u32 = max_substeps!();
/// The rule `substeps` follows.
pub const SUBSTEPS_RULE: &str = concat!("must be in 1..=", max_substeps!());

/// Every sample of a run, column by column (row `k` is time `t = k·Ts`).
#[derive(Clone, Debug, PartialEq)]
pub struct Record<const N: usize> {
    pub controller: &'static str,
    pub gain_names: &'static [&'static str],
    /// Sample time and actuator limit of the run (the torque metrics need them).
    pub ts: f64,
    pub tau_max: SVector<f64, N>,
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
            ts: 1.0,
            tau_max: SVector::repeat(f64::INFINITY),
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

    /// Every [`Metrics`] field over `window` (Table 3 uses `(5.0, 8.0)`): the same numbers a
    /// metrics-only run ([`simulate_metrics`]) gives.
    pub fn metrics(&self, window: (f64, f64)) -> Result<Metrics<N>> {
        crate::metrics::of_columns(&self.t, &self.e, &self.tau, &self.tau_d, self.ts, self.tau_max, window)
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
    if let Err(error) = config.validate_record() {
        return Err(RunError {
            error,
            record: Box::new(Record::empty(controller.name())),
        });
    }
    let mut rec = Record::with_capacity(config.samples(), controller.name(), controller.gain_names());
    rec.ts = config.ts;
    rec.tau_max = config.tau_max;
    match sample_loop(plant, controller, reference, disturbance, config, &mut rec, progress) {
        Ok(()) => Ok(rec),
        Err(error) => Err(RunError {
            error,
            record: Box::new(rec),
        }),
    }
}

/// Runs one scenario keeping only its [`Metrics`] over `window`: no record is allocated, so a
/// batch of millions of runs stays in constant memory. `progress` as in
/// [`simulate_with_progress`]; a run stopped by it returns the metrics of what was done.
pub fn simulate_metrics<const N: usize, P, C, R, D>(
    plant: &P,
    controller: &mut C,
    reference: &R,
    disturbance: &D,
    config: &SimConfig<N>,
    window: (f64, f64),
    progress: &mut dyn FnMut(usize, usize) -> bool,
) -> Result<Metrics<N>>
where
    P: Plant<N>,
    C: Controller<N> + ?Sized,
    R: Trajectory<N> + ?Sized,
    D: Disturbance<N> + ?Sized,
{
    config.validate()?;
    let mut acc = Accumulator::new(window, config.ts, config.tau_max)?;
    sample_loop(plant, controller, reference, disturbance, config, &mut acc, progress)?;
    acc.finish()
}

/// One sample of a run as the loop produced it.
pub struct Sample<'a, const N: usize> {
    pub t: f64,
    pub x: &'a State<N>,
    pub y: &'a Measurement<N>,
    pub theta_d: &'a SVector<f64, N>,
    pub tau: &'a SVector<f64, N>,
    pub tau_d: &'a SVector<f64, N>,
    pub telemetry: &'a Telemetry<N>,
}

/// Where the loop puts each sample: a full [`Record`] or a metrics [`Accumulator`].
pub trait Sink<const N: usize> {
    fn push(&mut self, s: &Sample<'_, N>);
}

impl<const N: usize> Sink<N> for Record<N> {
    #[inline]
    fn push(&mut self, s: &Sample<'_, N>) {
        self.t.push(s.t);
        self.theta.push(s.x.theta);
        self.theta_dot.push(s.x.theta_dot);
        self.theta_measured.push(s.y.theta);
        self.theta_dot_measured.push(s.y.theta_dot);
        self.theta_d.push(*s.theta_d);
        self.e.push(s.x.theta - s.theta_d);
        self.tau.push(*s.tau);
        self.tau_d.push(*s.tau_d);
        self.s.push(s.telemetry.s);
        self.tde.push(s.telemetry.tde);
        for (col, g) in self.gains.iter_mut().zip(s.telemetry.gains.iter()) {
            col.push(*g);
        }
    }
}

impl<const N: usize, S: Sink<N>> Sink<N> for &mut S {
    #[inline]
    fn push(&mut self, s: &Sample<'_, N>) {
        S::push(self, s);
    }
}

impl<const N: usize> Sink<N> for Accumulator<N> {
    #[inline]
    fn push(&mut self, s: &Sample<'_, N>) {
        Accumulator::push(self, s.t, &(s.x.theta - s.theta_d), s.tau, s.tau_d);
    }
}

/// The one offline sampled-data loop of docs/model.md §6 for one run (see [`run_lanes`]);
/// `run_loop` is the real-time loop's name (tlsmc-rt).
fn sample_loop<const N: usize, P, C, R, D, S>(
    plant: &P,
    controller: &mut C,
    reference: &R,
    disturbance: &D,
    config: &SimConfig<N>,
    sink: &mut S,
    progress: &mut dyn FnMut(usize, usize) -> bool,
) -> Result<()>
where
    P: Plant<N>,
    C: Controller<N> + ?Sized,
    R: Trajectory<N> + ?Sized,
    D: Disturbance<N> + ?Sized,
    S: Sink<N>,
{
    let lane = Lane {
        plant,
        controller,
        reference,
        disturbance,
        config,
    };
    let [done] = run_lanes(&mut [lane], &mut [sink], progress);
    done
}

/// One run of a pack that [`simulate_metrics_lanes`] runs side by side with others.
pub struct Lane<'a, const N: usize, P, C: ?Sized, R: ?Sized, D: ?Sized> {
    pub plant: &'a P,
    pub controller: &'a mut C,
    pub reference: &'a R,
    pub disturbance: &'a D,
    pub config: &'a SimConfig<N>,
}

/// The most runs [`simulate_metrics_lanes`] packs side by side that the batch uses: four, as
/// two SIMD pairs every x86-64 has, keep the core busiest (eight spill too much; BENCHMARKS.md §16).
pub const LANES: usize = 4;

/// Runs `L` scenarios side by side keeping only their [`Metrics`] over `window`, each lane
/// exactly the numbers of its own [`simulate_metrics`] (the plant may interleave the lanes'
/// arithmetic, see [`Plant::advance_lanes`]). Lanes that do not share `ts`, `substeps` and the
/// run length run one after another. `progress` as in [`simulate_with_progress`], for the pack.
pub fn simulate_metrics_lanes<const N: usize, const L: usize, P, C, R, D>(
    mut lanes: [Lane<'_, N, P, C, R, D>; L],
    window: (f64, f64),
    progress: &mut dyn FnMut(usize, usize) -> bool,
) -> [Result<Metrics<N>>; L]
where
    P: Plant<N>,
    C: Controller<N> + ?Sized,
    R: Trajectory<N> + ?Sized,
    D: Disturbance<N> + ?Sized,
{
    let timing = |c: &SimConfig<N>| c.validate().ok().map(|()| (c.ts, c.substeps, c.samples()));
    let first = timing(lanes[0].config);
    let accs: Option<Vec<Accumulator<N>>> = lanes
        .iter()
        .map(|lane| Accumulator::new(window, lane.config.ts, lane.config.tau_max).ok())
        .collect();
    match accs.map(<[Accumulator<N>; L]>::try_from) {
        Some(Ok(mut sinks)) if first.is_some() && lanes.iter().all(|lane| timing(lane.config) == first) => {
            let done = run_lanes(&mut lanes, &mut sinks, progress);
            core::array::from_fn(|l| done[l].and_then(|()| sinks[l].finish()))
        }
        // Lanes that cannot share a loop (or will fail before it starts) run one by one.
        _ => lanes.map(|lane| {
            simulate_metrics(
                lane.plant,
                lane.controller,
                lane.reference,
                lane.disturbance,
                lane.config,
                window,
                progress,
            )
        }),
    }
}

/// The one sampled-data loop of docs/model.md §6, with the loop imperfections of [`Imperfections`]
/// (`crate::sensor`), for `L` runs in lockstep: per sample, each lane's sensor, controller and
/// sink in turn, then every lane's plant at once. With `L > 1` the lanes share `ts`, `substeps`
/// and the run length (see [`simulate_metrics_lanes`]). A lane that fails stops alone and idles
/// at its initial state. Allocation-free; the sinks decide what is kept.
fn run_lanes<const N: usize, const L: usize, P, C, R, D, S>(
    lanes: &mut [Lane<'_, N, P, C, R, D>; L],
    sinks: &mut [S; L],
    progress: &mut dyn FnMut(usize, usize) -> bool,
) -> [Result<()>; L]
where
    P: Plant<N>,
    C: Controller<N> + ?Sized,
    R: Trajectory<N> + ?Sized,
    D: Disturbance<N> + ?Sized,
    S: Sink<N>,
{
    let setup = |lane: &Lane<'_, N, P, C, R, D>| -> Result<(Sensor<N>, ImperfectLoop<N>)> {
        let config = lane.config;
        config.validate()?;
        if (lane.controller.sample_time() - config.ts).abs() > 1e-12 * config.ts {
            return Err(invalid(
                "ts",
                None,
                lane.controller.sample_time(),
                "controller sample time must equal the simulation's ts",
            ));
        }
        Ok((
            Sensor::<N>::new(config.sensor, config.ts)?,
            ImperfectLoop::<N>::new(config.imperfections)?,
        ))
    };
    let mut out: [Result<()>; L] = core::array::from_fn(|_| Ok(()));
    // `None`: the lane has stopped (with its error in `out`).
    let mut io: [Option<(Sensor<N>, ImperfectLoop<N>)>; L] = core::array::from_fn(|l| match setup(&lanes[l]) {
        Ok(v) => Some(v),
        Err(e) => {
            out[l] = Err(e);
            None
        }
    });
    let Some(first) = io.iter().position(Option::is_some) else {
        return out;
    };
    let (ts, substeps, n) = (lanes[first].config.ts, lanes[first].config.substeps, lanes[first].config.samples());
    let h = ts / f64::from(substeps);
    let mut x: [State<N>; L] = core::array::from_fn(|l| lanes[l].config.initial);
    let mut tau = [SVector::<f64, N>::zeros(); L];
    // Lanes that follow one reference object (a batch of plant variants) evaluate it once.
    let shared = L > 1 && lanes.iter().all(|lane| core::ptr::eq(lane.reference, lanes[0].reference));
    for k in 0..n {
        let t = k as f64 * ts;
        let shared_r = shared.then(|| lanes[0].reference.at(t));
        let mut running = false;
        for l in 0..L {
            let Some((sensor, imperfect)) = &mut io[l] else {
                continue;
            };
            let lane = &mut lanes[l];
            let y = imperfect.measurement(sensor.measure(&x[l]));
            let r = shared_r.unwrap_or_else(|| lane.reference.at(t));
            let command = match lane.controller.step(t, &y, &r) {
                Ok(command) => command,
                Err(e) => {
                    (out[l], io[l], x[l], tau[l]) = (Err(e), None, lane.config.initial, SVector::zeros());
                    continue;
                }
            };
            // The actuator saturates at its own limit; the TDE must see what it really applied.
            let clamped = command.zip_map(&lane.config.tau_max, |v, m| v.clamp(-m, m));
            if clamped != command {
                lane.controller.set_applied_torque(&clamped);
            }
            tau[l] = imperfect.torque(clamped);
            sinks[l].push(&Sample {
                t,
                x: &x[l],
                y: &y,
                theta_d: &r.theta,
                tau: &tau[l],
                tau_d: &lane.disturbance.at(t),
                telemetry: &lane.controller.telemetry(),
            });
            running = true;
        }
        if !running {
            break;
        }
        let plants: [&P; L] = core::array::from_fn(|l| lanes[l].plant);
        x = P::advance_lanes(plants, &x, &tau, &mut |l, t| lanes[l].disturbance.at(t), t, h, substeps);
        for l in 0..L {
            if io[l].is_none() {
                x[l] = lanes[l].config.initial;
            } else if !x[l].is_finite() {
                let (name, v) = if x[l].theta.iter().all(|v| v.is_finite()) {
                    ("theta_dot", &x[l].theta_dot)
                } else {
                    ("theta", &x[l].theta)
                };
                out[l] = Err(Error::Diverged {
                    name,
                    joint: Joint(v.iter().position(|v| !v.is_finite())),
                    t: t + ts,
                });
                (io[l], x[l], tau[l]) = (None, lanes[l].config.initial, SVector::zeros());
            }
        }
        if (k + 1) % 1000 == 0 && !progress(k + 1, n) {
            break;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use crate::scenario::{sim2, ControllerKind};

    #[test]
    fn metrics_only_runs_give_the_record_metrics_exactly() {
        let s = sim2();
        for kind in ControllerKind::ALL {
            let rec = s.run(kind).unwrap();
            let full = rec.metrics((5.0, 8.0)).unwrap();
            let lean = s.run_metrics(kind, (5.0, 8.0), &mut |_, _| true).unwrap();
            assert_eq!(full, lean, "{kind:?}");
            assert!(full.recovery_s.iter().all(|r| r.is_finite() && *r >= 0.0), "{kind:?}: {full:?}");
        }
    }

    #[test]
    fn imperfections_act_as_documented() {
        use crate::sensor::Imperfections;
        let base = sim2();
        let nominal = base.run(ControllerKind::Proposed).unwrap();
        let with = |imp: Imperfections| {
            let mut s = base.clone();
            s.config.imperfections = imp;
            s.run(ControllerKind::Proposed).unwrap()
        };
        assert_eq!(with(Imperfections::default()), nominal);
        // Measurement delay 2: the controller reads at k what the plant was at k − 2.
        let delayed = with(Imperfections {
            measurement_delay: 2,
            ..Imperfections::default()
        });
        assert_eq!(delayed.theta_measured[0], delayed.theta[0]);
        assert_eq!(delayed.theta_measured[1], delayed.theta[0]);
        for k in 2..100 {
            assert_eq!(delayed.theta_measured[k], delayed.theta[k - 2]);
        }
        // Torque delay 3: nothing applied for three samples.
        let late = with(Imperfections {
            torque_delay: 3,
            ..Imperfections::default()
        });
        assert!(late.tau[..3].iter().all(|t| t.iter().all(|v| *v == 0.0)) && late.tau[3].iter().any(|v| *v != 0.0));
        // Noise: seeded, of the asked size, and not the plant state.
        let noisy = |seed| {
            with(Imperfections {
                noise_theta: 1e-3,
                noise_seed: seed,
                ..Imperfections::default()
            })
        };
        let (a, b, c) = (noisy(1), noisy(1), noisy(2));
        assert_eq!(a, b);
        assert_ne!(a.theta_measured, c.theta_measured);
        let n = a.len() as f64;
        let var = a
            .theta_measured
            .iter()
            .zip(&a.theta)
            .map(|(m, x)| (m[0] - x[0]).powi(2))
            .sum::<f64>()
            / n;
        assert!((var.sqrt() - 1e-3).abs() < 5e-5, "noise std {}", var.sqrt());
    }
}
