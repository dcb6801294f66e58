//! Desired trajectories with exact derivatives (docs/model.md §7 references are sinusoids).

use nalgebra::SVector;

use crate::controller::Reference;
use crate::error::{check_finite, Result};

/// Anything that gives `θ_d, θ̇_d, θ̈_d` at time `t`.
pub trait Trajectory<const N: usize> {
    fn at(&self, t: f64) -> Reference<N>;
}

/// `θ_d,i(t) = A_i sin(ω_i t + φ_i) + c_i`, with its exact first and second derivatives.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sinusoid<const N: usize> {
    pub amplitude: SVector<f64, N>,
    /// Angular frequency ω (rad/s).
    pub omega: SVector<f64, N>,
    pub phase: SVector<f64, N>,
    pub offset: SVector<f64, N>,
}

impl<const N: usize> Sinusoid<N> {
    pub fn new(amplitude: SVector<f64, N>, omega: SVector<f64, N>, phase: SVector<f64, N>, offset: SVector<f64, N>) -> Result<Self> {
        // Bounded so that `A·ω²` (the reference acceleration) stays finite.
        for (name, v) in [("amplitude", &amplitude), ("omega", &omega), ("phase", &phase), ("offset", &offset)] {
            for (i, &x) in v.iter().enumerate() {
                check_finite(name, Some(i), x)?;
            }
        }
        Ok(Self {
            amplitude,
            omega,
            phase,
            offset,
        })
    }

    /// A constant set-point (zero amplitude).
    pub fn constant(theta: SVector<f64, N>) -> Result<Self> {
        Self::new(SVector::zeros(), SVector::zeros(), SVector::zeros(), theta)
    }
}

impl<const N: usize> Trajectory<N> for Sinusoid<N> {
    fn at(&self, t: f64) -> Reference<N> {
        let mut r = Reference {
            theta: SVector::zeros(),
            theta_dot: SVector::zeros(),
            theta_ddot: SVector::zeros(),
        };
        for i in 0..N {
            let (a, w) = (self.amplitude[i], self.omega[i]);
            let (sin, cos) = (w * t + self.phase[i]).sin_cos();
            r.theta[i] = a * sin + self.offset[i];
            r.theta_dot[i] = a * w * cos;
            r.theta_ddot[i] = -a * w * w * sin;
        }
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;

    #[test]
    fn derivatives_match_central_differences() {
        let r = Sinusoid::new(
            Vector2::new(0.6, 0.5),
            Vector2::new(1.3, 0.7),
            Vector2::new(0.0, 1.0),
            Vector2::new(0.1, -0.2),
        )
        .unwrap();
        let h = 1e-5;
        for t in [0.0, 0.37, 2.5] {
            let (a, b, c) = (r.at(t - h), r.at(t), r.at(t + h));
            let vel = (c.theta - a.theta) / (2.0 * h);
            let acc = (c.theta - b.theta * 2.0 + a.theta) / (h * h);
            assert!((vel - b.theta_dot).amax() < 1e-8);
            assert!((acc - b.theta_ddot).amax() < 1e-4);
        }
    }

    #[test]
    fn non_finite_reference_parameters_are_refused() {
        let e = Sinusoid::new(
            Vector2::new(0.6, f64::INFINITY),
            Vector2::zeros(),
            Vector2::zeros(),
            Vector2::zeros(),
        )
        .unwrap_err();
        assert_eq!(e.to_string(), "parameter `amplitude[1]` = inf: must be finite");
    }
}
