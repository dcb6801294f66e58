//! Disturbance torques `τ_d(t)`: rectangular pulses, one (`sim2`) or a seeded Poisson train
//! (`long-run`, docs/model.md §7).

use nalgebra::SVector;

use crate::error::{check_finite, check_non_negative, check_positive, invalid, Result};

/// The most pulses a Poisson train may expect to hold (`rate × duration`).
pub const MAX_POISSON_PULSES: f64 = 1e6;

/// Anything that gives the disturbance torque at time `t`.
pub trait Disturbance<const N: usize> {
    fn at(&self, t: f64) -> SVector<f64, N>;
}

impl<const N: usize, F: Fn(f64) -> SVector<f64, N>> Disturbance<N> for F {
    fn at(&self, t: f64) -> SVector<f64, N> {
        self(t)
    }
}

/// `amplitude` N·m on `joint` for `start ≤ t < start + width`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pulse {
    pub joint: usize,
    pub start: f64,
    pub width: f64,
    pub amplitude: f64,
}

/// A set of pulses, summed where they overlap. Sorted once when built, so evaluation is a
/// binary search and a short scan, with no allocation.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PulseTrain<const N: usize> {
    pulses: Vec<Pulse>,
    max_width: f64,
}

impl<const N: usize> PulseTrain<N> {
    /// No disturbance.
    pub fn none() -> Self {
        Self::default()
    }

    /// Pulses already known valid and sorted by start (the built-in scenarios').
    pub(crate) fn from_sorted_valid(pulses: Vec<Pulse>) -> Self {
        debug_assert!(Self::new(pulses.clone()).is_ok_and(|t| t.pulses == pulses));
        let max_width = pulses.iter().map(|p| p.width).fold(0.0, f64::max);
        Self { pulses, max_width }
    }

    pub fn new(mut pulses: Vec<Pulse>) -> Result<Self> {
        for p in &pulses {
            if p.joint >= N {
                return Err(invalid(
                    "pulse.joint",
                    None,
                    p.joint as f64,
                    "must name an existing joint (0-based)",
                ));
            }
            if !(p.start.is_finite() && p.start >= 0.0) {
                return Err(invalid("pulse.start", Some(p.joint), p.start, "must be finite and ≥ 0"));
            }
            if !(p.width.is_finite() && p.width > 0.0) {
                return Err(invalid("pulse.width", Some(p.joint), p.width, "must be finite and > 0"));
            }
            check_finite("pulse.amplitude", Some(p.joint), p.amplitude)?;
        }
        pulses.sort_by(|a, b| a.start.total_cmp(&b.start));
        let max_width = pulses.iter().map(|p| p.width).fold(0.0, f64::max);
        Ok(Self { pulses, max_width })
    }

    /// Pulses on `joint` arriving as a Poisson process of `rate` (1/s) over `[0, duration)`, each
    /// with an amplitude uniform in `±amplitude` and a width uniform in `width`, from `seed`.
    pub fn poisson(joint: usize, rate: f64, amplitude: f64, width: (f64, f64), duration: f64, seed: u64) -> Result<Self> {
        check_positive("rate", None, rate)?;
        check_non_negative("amplitude", None, amplitude)?;
        if !(width.0.is_finite() && width.0 > 0.0 && width.1 >= width.0 && width.1.is_finite()) {
            return Err(invalid("width", None, width.0, "must be a finite range 0 < min ≤ max"));
        }
        if !(duration.is_finite() && duration >= 0.0) {
            return Err(invalid("duration", None, duration, "must be finite and ≥ 0"));
        }
        // Checked before drawing: a typo in a duration must not fill the memory with pulses.
        if rate * duration > MAX_POISSON_PULSES {
            return Err(invalid(
                "duration",
                None,
                duration,
                "must expect at most 1 000 000 pulses (rate × duration)",
            ));
        }
        let mut rng = SplitMix64(seed);
        let mut pulses = Vec::new();
        let mut t = 0.0;
        loop {
            t += -(1.0 - rng.uniform()).ln() / rate;
            if t >= duration {
                break;
            }
            pulses.push(Pulse {
                joint,
                start: t,
                amplitude: amplitude * (2.0 * rng.uniform() - 1.0),
                width: width.0 + (width.1 - width.0) * rng.uniform(),
            });
        }
        Self::new(pulses)
    }

    pub fn pulses(&self) -> &[Pulse] {
        &self.pulses
    }
}

impl<const N: usize> Disturbance<N> for PulseTrain<N> {
    fn at(&self, t: f64) -> SVector<f64, N> {
        let mut d = SVector::zeros();
        // Pulses that started after t cannot act; of the rest only those started within
        // max_width of t can still be on.
        let end = self.pulses.partition_point(|p| p.start <= t);
        for p in self.pulses[..end].iter().rev() {
            if p.start < t - self.max_width {
                break;
            }
            if t < p.start + p.width {
                d[p.joint] += p.amplitude;
            }
        }
        d
    }
}

/// SplitMix64 (Steele, Lea & Flood 2014): tiny, seedable and identical on every platform, so a
/// seeded scenario is reproducible without depending on a random-number crate's stream.
#[derive(Clone, Debug)]
pub struct SplitMix64(pub u64);

impl SplitMix64 {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `[0, 1)` with 53 random bits.
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;

    #[test]
    fn a_pulse_is_half_open_and_on_its_joint() {
        let d = PulseTrain::<2>::new(vec![Pulse {
            joint: 1,
            start: 6.0,
            width: 0.2,
            amplitude: 100.0,
        }])
        .unwrap();
        assert_eq!(d.at(5.9999), Vector2::zeros());
        assert_eq!(d.at(6.0), Vector2::new(0.0, 100.0));
        assert_eq!(d.at(6.1999), Vector2::new(0.0, 100.0));
        assert_eq!(d.at(6.2), Vector2::zeros());
    }

    #[test]
    fn overlapping_pulses_add_up() {
        let d = PulseTrain::<1>::new(vec![
            Pulse {
                joint: 0,
                start: 1.0,
                width: 0.5,
                amplitude: 2.0,
            },
            Pulse {
                joint: 0,
                start: 0.2,
                width: 0.1,
                amplitude: 7.0,
            },
            Pulse {
                joint: 0,
                start: 1.2,
                width: 0.1,
                amplitude: -3.0,
            },
        ])
        .unwrap();
        assert_eq!(d.at(0.25)[0], 7.0);
        assert_eq!(d.at(1.1)[0], 2.0);
        assert_eq!(d.at(1.25)[0], -1.0);
        assert_eq!(d.at(1.45)[0], 2.0);
    }

    #[test]
    fn poisson_train_is_seeded_and_has_the_right_statistics() {
        let a = PulseTrain::<1>::poisson(0, 0.2, 10.0, (0.05, 0.5), 20_000.0, 0).unwrap();
        let b = PulseTrain::<1>::poisson(0, 0.2, 10.0, (0.05, 0.5), 20_000.0, 0).unwrap();
        let c = PulseTrain::<1>::poisson(0, 0.2, 10.0, (0.05, 0.5), 20_000.0, 1).unwrap();
        assert_eq!(a, b);
        assert_ne!(a, c);
        let n = a.pulses().len() as f64;
        // 4000 expected; a Poisson count has sd √4000 ≈ 63.
        assert!((n - 4000.0).abs() < 300.0, "{n} pulses");
        assert!(a
            .pulses()
            .iter()
            .all(|p| p.amplitude.abs() <= 10.0 && (0.05..=0.5).contains(&p.width)));
        let mean_amp = a.pulses().iter().map(|p| p.amplitude).sum::<f64>() / n;
        assert!(mean_amp.abs() < 0.5, "mean amplitude {mean_amp}");
    }

    #[test]
    fn bad_pulses_are_named() {
        let e = PulseTrain::<2>::new(vec![Pulse {
            joint: 2,
            start: 0.0,
            width: 1.0,
            amplitude: 1.0,
        }])
        .unwrap_err();
        assert!(e.to_string().contains("`pulse.joint` = 2"));
        let e = PulseTrain::<2>::new(vec![Pulse {
            joint: 0,
            start: 0.0,
            width: 0.0,
            amplitude: 1.0,
        }])
        .unwrap_err();
        assert!(e.to_string().contains("`pulse.width[0]` = 0"));
    }
}
