//! Measurement models of docs/model.md §6: ideal sensors, or an incremental encoder with differenced,
//! low-pass-filtered velocity (what a real joint gives the controller).

use core::f64::consts::PI;

use nalgebra::SVector;

use crate::controller::Measurement;
use crate::error::{invalid, Result};
use crate::plant::State;

/// The encoder of the paper's experiment: 5760 pulses per revolution.
pub const PAPER_ENCODER_PPR: f64 = 5760.0;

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
                if cutoff_hz.is_nan() || cutoff_hz <= 0.0 {
                    return Err(invalid("cutoff_hz", None, cutoff_hz, "must be > 0 (inf: no filter)"));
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
        if !(ts.is_finite() && ts > 0.0) {
            return Err(invalid("ts", None, ts, "must be finite and > 0"));
        }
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
}
