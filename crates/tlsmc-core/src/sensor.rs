//! Measurement models of docs/model.md §6: ideal sensors, or an incremental encoder with differenced,
//! low-pass-filtered velocity (what a real joint gives the controller); and the loop's
//! imperfections a robustness study adds: measurement and torque delays, measurement noise.

use core::f64::consts::PI;

use nalgebra::SVector;

use crate::controller::Measurement;
use crate::disturbance::SplitMix64;
use crate::error::{check_sample_time, invalid, Result};
use crate::plant::State;

/// The encoder of the paper's experiment: 5760 pulses per revolution.
pub const PAPER_ENCODER_PPR: f64 = 5760.0;

/// The encoder resolutions accepted (rad): 2^40 counts per revolution is ~6e-12 rad.
pub const QUANTUM_MIN: f64 = 1e-12;
pub const QUANTUM_MAX: f64 = 1e3;
/// The lowest velocity-filter cut-off accepted (Hz).
pub const CUTOFF_MIN_HZ: f64 = 1e-6;

/// How the controller sees the plant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SensorModel {
    /// `θ_k, θ̇_k` are the plant state.
    Ideal,
    /// `θ_k` rounded to `quantum` (rad); `θ̇_k` is the difference quotient through a first-order
    /// low-pass with cut-off `cutoff_hz` (`f64::INFINITY`: no filter).
    Encoder { quantum: f64, cutoff_hz: f64 },
}

impl SensorModel {
    /// An encoder of `ppr` pulses per revolution.
    pub fn encoder(ppr: f64, cutoff_hz: f64) -> Self {
        Self::Encoder {
            quantum: 2.0 * PI / ppr,
            cutoff_hz,
        }
    }

    pub fn validate(&self) -> Result<()> {
        match *self {
            Self::Ideal => Ok(()),
            Self::Encoder { quantum, cutoff_hz } => {
                if !(quantum.is_finite() && quantum > 0.0) {
                    return Err(invalid("quantum", None, quantum, "must be finite and > 0"));
                }
                if !(QUANTUM_MIN..=QUANTUM_MAX).contains(&quantum) {
                    // θ/quantum must stay an exact count for any plausible θ, and a count must
                    // not be wider than any plausible motion.
                    return Err(invalid("quantum", None, quantum, "must be within [1e-12, 1e3] rad"));
                }
                if cutoff_hz.is_nan() || cutoff_hz <= 0.0 {
                    return Err(invalid("cutoff_hz", None, cutoff_hz, "must be > 0 (inf: no filter)"));
                }
                if cutoff_hz < CUTOFF_MIN_HZ {
                    // Below it the filter coefficient rounds to 0: the velocity would read 0 forever.
                    return Err(invalid("cutoff_hz", None, cutoff_hz, "must be ≥ 1e-6 Hz (inf: no filter)"));
                }
                Ok(())
            }
        }
    }
}

/// A sensor with its memory (previous count, filtered velocity).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sensor<const N: usize> {
    model: SensorModel,
    ts: f64,
    /// Filter coefficient `a = 1 − exp(−2π f_c Ts)`.
    a: f64,
    k: u64,
    theta_prev: SVector<f64, N>,
    theta_dot_prev: SVector<f64, N>,
}

impl<const N: usize> Sensor<N> {
    pub fn new(model: SensorModel, ts: f64) -> Result<Self> {
        model.validate()?;
        check_sample_time(ts)?;
        let a = match model {
            SensorModel::Encoder { cutoff_hz, .. } => 1.0 - (-2.0 * PI * cutoff_hz * ts).exp(),
            SensorModel::Ideal => 1.0,
        };
        Ok(Self {
            model,
            ts,
            a,
            k: 0,
            theta_prev: SVector::zeros(),
            theta_dot_prev: SVector::zeros(),
        })
    }

    pub fn model(&self) -> SensorModel {
        self.model
    }

    /// Quantises a position to the encoder's resolution (identity for an ideal sensor).
    pub fn quantise(&self, theta: &SVector<f64, N>) -> SVector<f64, N> {
        match self.model {
            SensorModel::Ideal => *theta,
            SensorModel::Encoder { quantum, .. } => theta.map(|v| (v / quantum).round() * quantum),
        }
    }

    /// The measurement at this sample.
    pub fn measure(&mut self, x: &State<N>) -> Measurement<N> {
        match self.model {
            SensorModel::Ideal => Measurement {
                theta: x.theta,
                theta_dot: x.theta_dot,
            },
            SensorModel::Encoder { .. } => self.from_position(&self.quantise(&x.theta)),
        }
    }

    /// Velocity from successive (already quantised) positions: what a loop that only reads an
    /// encoder does.
    pub fn from_position(&mut self, theta: &SVector<f64, N>) -> Measurement<N> {
        let theta_dot = if self.k == 0 {
            SVector::zeros()
        } else {
            let raw = (theta - self.theta_prev) / self.ts;
            self.theta_dot_prev + (raw - self.theta_dot_prev) * self.a
        };
        self.k += 1;
        self.theta_prev = *theta;
        self.theta_dot_prev = theta_dot;
        Measurement { theta: *theta, theta_dot }
    }

    pub fn reset(&mut self) {
        self.k = 0;
        self.theta_prev = SVector::zeros();
        self.theta_dot_prev = SVector::zeros();
    }
}

/// The longest measurement or torque delay a loop may have (samples); the delay lines are
/// fixed-size so a step never allocates.
pub const MAX_DELAY: u32 = 64;
/// Most pulses per revolution a scenario's encoder may give (`sensor.ppr`): far finer than any
/// encoder, yet a resolution well above the angles' rounding.
pub const MAX_PPR: u64 = 1_000_000_000_000;

/// Imperfections of the loop around the controller, beyond the sensor model. `Default` is none.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Imperfections {
    /// The controller at sample `k` reads the measurement of sample `k − d` (the first one
    /// until `k ≥ d`).
    pub measurement_delay: u32,
    /// The actuator applies over `[t_k, t_k + Ts)` the torque commanded at sample `k − d` (zero
    /// until `k ≥ d`). The controller is not told: its TDE uses its own command.
    pub torque_delay: u32,
    /// Standard deviation of white Gaussian noise added to the measured position (rad).
    pub noise_theta: f64,
    /// Standard deviation of white Gaussian noise added to the measured velocity (rad/s).
    pub noise_theta_dot: f64,
    /// Seed of the noise (the same seed gives the same noise sequence on every machine).
    pub noise_seed: u64,
}

impl Imperfections {
    pub fn validate(&self) -> Result<()> {
        for (name, d) in [("measurement_delay", self.measurement_delay), ("torque_delay", self.torque_delay)] {
            if d > MAX_DELAY {
                return Err(invalid(name, None, f64::from(d), "must be at most 64 samples"));
            }
        }
        for (name, v) in [("noise_theta", self.noise_theta), ("noise_theta_dot", self.noise_theta_dot)] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(invalid(name, None, v, "must be finite and ≥ 0"));
            }
        }
        Ok(())
    }
}

/// A fixed-capacity delay line: `push(v)` returns the value pushed `delay` calls earlier, or
/// `fill` (or the first value, when `hold_first`) before there is one.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DelayLine<T: Copy> {
    buf: [T; MAX_DELAY as usize + 1],
    delay: usize,
    pushed: usize,
    hold_first: bool,
}

impl<T: Copy> DelayLine<T> {
    pub fn new(delay: u32, fill: T, hold_first: bool) -> Self {
        Self {
            buf: [fill; MAX_DELAY as usize + 1],
            delay: (delay.min(MAX_DELAY)) as usize,
            pushed: 0,
            hold_first,
        }
    }

    #[inline]
    pub fn push(&mut self, v: T) -> T {
        if self.delay == 0 {
            return v;
        }
        let cap = self.buf.len();
        self.buf[self.pushed % cap] = v;
        self.pushed += 1;
        if self.pushed > self.delay {
            self.buf[(self.pushed - 1 - self.delay) % cap]
        } else if self.hold_first {
            self.buf[0]
        } else {
            // `fill` sits in every slot not yet written.
            self.buf[cap - 1]
        }
    }
}

/// Standard normal deviates from [`SplitMix64`] by the Box–Muller transform (seeded, portable).
#[derive(Clone, Debug)]
pub struct Gaussian {
    rng: SplitMix64,
}

impl Gaussian {
    pub fn new(seed: u64) -> Self {
        Self { rng: SplitMix64(seed) }
    }

    #[inline]
    pub fn sample(&mut self) -> f64 {
        // 1 − u is in (0, 1], so the logarithm is finite.
        let u1 = 1.0 - self.rng.uniform();
        let u2 = self.rng.uniform();
        (-2.0 * u1.ln()).sqrt() * (2.0 * PI * u2).cos()
    }
}

/// What the loop does to a measurement and a command between plant, sensor and controller.
#[derive(Clone, Debug)]
pub struct ImperfectLoop<const N: usize> {
    imp: Imperfections,
    measurements: DelayLine<Measurement<N>>,
    torques: DelayLine<SVector<f64, N>>,
    noise: Gaussian,
}

impl<const N: usize> ImperfectLoop<N> {
    pub fn new(imp: Imperfections) -> Result<Self> {
        imp.validate()?;
        let zero = Measurement {
            theta: SVector::zeros(),
            theta_dot: SVector::zeros(),
        };
        Ok(Self {
            imp,
            measurements: DelayLine::new(imp.measurement_delay, zero, true),
            torques: DelayLine::new(imp.torque_delay, SVector::zeros(), false),
            noise: Gaussian::new(imp.noise_seed),
        })
    }

    /// The measurement the controller reads now, from the sensor's output now.
    #[inline]
    pub fn measurement(&mut self, mut y: Measurement<N>) -> Measurement<N> {
        if self.imp.noise_theta > 0.0 {
            for v in &mut y.theta {
                *v += self.imp.noise_theta * self.noise.sample();
            }
        }
        if self.imp.noise_theta_dot > 0.0 {
            for v in &mut y.theta_dot {
                *v += self.imp.noise_theta_dot * self.noise.sample();
            }
        }
        self.measurements.push(y)
    }

    /// The torque the actuator applies now, from the command now.
    #[inline]
    pub fn torque(&mut self, command: SVector<f64, N>) -> SVector<f64, N> {
        self.torques.push(command)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector1;

    #[test]
    fn encoder_quantises_and_filters_as_spec_says() {
        let ts = 1e-3;
        let mut s = Sensor::<1>::new(SensorModel::encoder(PAPER_ENCODER_PPR, 50.0), ts).unwrap();
        let q = 2.0 * PI / 5760.0;
        let a = 1.0 - (-2.0 * PI * 50.0 * ts).exp();
        let m0 = s.measure(&State::new(Vector1::new(0.4 * q), Vector1::new(9.0)));
        assert_eq!((m0.theta[0], m0.theta_dot[0]), (0.0, 0.0));
        let m1 = s.measure(&State::new(Vector1::new(2.6 * q), Vector1::new(9.0)));
        assert!((m1.theta[0] - 3.0 * q).abs() < 1e-15);
        // First differenced value is the raw one after a zero start: 0 + a·(raw − 0).
        let raw = 3.0 * q / ts;
        assert!((m1.theta_dot[0] - a * raw).abs() < 1e-9);
        let m2 = s.measure(&State::new(Vector1::new(3.0 * q), Vector1::new(9.0)));
        let want = a * raw + a * (0.0 - a * raw);
        assert!((m2.theta_dot[0] - want).abs() < 1e-9);
    }

    #[test]
    fn no_filter_is_the_raw_difference() {
        let mut s = Sensor::<1>::new(
            SensorModel::Encoder {
                quantum: 0.01,
                cutoff_hz: f64::INFINITY,
            },
            0.01,
        )
        .unwrap();
        s.measure(&State::new(Vector1::new(0.0), Vector1::new(0.0)));
        let m = s.measure(&State::new(Vector1::new(0.05), Vector1::new(0.0)));
        assert!((m.theta_dot[0] - 5.0).abs() < 1e-12);
    }

    #[test]
    fn bad_sensor_parameters_are_named() {
        let e = Sensor::<1>::new(
            SensorModel::Encoder {
                quantum: 0.0,
                cutoff_hz: 50.0,
            },
            1e-3,
        )
        .unwrap_err();
        assert!(e.to_string().contains("`quantum` = 0"));
        let e = Sensor::<1>::new(
            SensorModel::Encoder {
                quantum: 0.1,
                cutoff_hz: f64::NAN,
            },
            1e-3,
        )
        .unwrap_err();
        assert!(e.to_string().contains("`cutoff_hz` = NaN"));
    }

    #[test]
    fn delay_lines_delay_by_their_count() {
        let mut held = DelayLine::new(2, -1.0, true);
        let got: Vec<f64> = (1..=5).map(|k| held.push(f64::from(k))).collect();
        assert_eq!(got, [1.0, 1.0, 1.0, 2.0, 3.0]);
        let mut zero = DelayLine::new(3, 0.0, false);
        let got: Vec<f64> = (1..=6).map(|k| zero.push(f64::from(k))).collect();
        assert_eq!(got, [0.0, 0.0, 0.0, 1.0, 2.0, 3.0]);
        let mut long = DelayLine::new(MAX_DELAY, 0.0, false);
        let got: Vec<f64> = (0..200).map(|k| long.push(f64::from(k))).collect();
        assert_eq!(got[199], f64::from(199 - MAX_DELAY));
        let mut none = DelayLine::new(0, 0.0, false);
        assert_eq!(none.push(7.0), 7.0);
    }

    #[test]
    fn gaussian_noise_has_unit_variance_and_is_seeded() {
        let mut g = Gaussian::new(7);
        let xs: Vec<f64> = (0..200_000).map(|_| g.sample()).collect();
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / xs.len() as f64;
        assert!(mean.abs() < 0.01 && (var - 1.0).abs() < 0.01, "mean {mean} var {var}");
        let mut again = Gaussian::new(7);
        assert_eq!(again.sample(), xs[0]);
    }

    #[test]
    fn bad_imperfections_are_named() {
        let e = Imperfections {
            torque_delay: 65,
            ..Imperfections::default()
        }
        .validate()
        .unwrap_err();
        assert!(e.to_string().contains("`torque_delay` = 65"));
        let e = Imperfections {
            noise_theta: -1.0,
            ..Imperfections::default()
        }
        .validate()
        .unwrap_err();
        assert!(e.to_string().contains("`noise_theta` = -1"));
    }
}
