//! Desired trajectories with exact derivatives (docs/model.md §7 references are sinusoids), and
//! the start move before one: a jerk-limited move computed with Ruckig (the `rsruckig` port) from
//! where the robot is to the trajectory's first point, so a run's reference never jumps.

use nalgebra::SVector;
use rsruckig::prelude::{InputParameter, Ruckig, ThrowErrorHandler, Trajectory as RuckigTrajectory};

use crate::controller::Reference;
use crate::error::{check_finite, check_positive, invalid, Result};
use crate::plant::State;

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

/// The limits of a [`StartMove`], per joint: `|θ̇| ≤ velocity`, `|θ̈| ≤ acceleration`,
/// `|θ⃛| ≤ jerk` (rad/s, rad/s², rad/s³).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StartLimits<const N: usize> {
    pub velocity: SVector<f64, N>,
    pub acceleration: SVector<f64, N>,
    pub jerk: SVector<f64, N>,
}

impl<const N: usize> StartLimits<N> {
    pub fn validate(&self) -> Result<()> {
        for (name, v) in [
            ("reference.start.velocity", &self.velocity),
            ("reference.start.acceleration", &self.acceleration),
            ("reference.start.jerk", &self.jerk),
        ] {
            for (i, &x) in v.iter().enumerate() {
                check_positive(name, Some(i), x)?;
            }
        }
        Ok(())
    }
}

/// Most pieces of one joint's move: Ruckig's seven phases after its two brake phases (which it
/// adds only when the start state is outside the limits).
const PIECES: usize = 9;

/// A jerk-limited, time-optimal, time-synchronised move from a start state at rest or moving
/// (velocity, zero acceleration) to a target state (position, velocity, acceleration), every
/// joint arriving at once. Ruckig computes it when it is built (that allocates); evaluating it
/// does not. Each joint's move is stored as constant-jerk pieces, exactly as Ruckig's profile.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StartMove<const N: usize> {
    pub limits: StartLimits<N>,
    duration: f64,
    /// Per joint and piece: its start time and the position, velocity and acceleration there,
    /// and the constant jerk in it. Pieces past `pieces[i]` are unused.
    t0: [[f64; PIECES]; N],
    p0: [[f64; PIECES]; N],
    v0: [[f64; PIECES]; N],
    a0: [[f64; PIECES]; N],
    jerk: [[f64; PIECES]; N],
    pieces: [usize; N],
    /// The state the move ends in (the target as Ruckig reached it).
    end: Reference<N>,
}

impl<const N: usize> StartMove<N> {
    /// The move from `from` (acceleration zero) to `to` within `limits`. The target's velocity
    /// and acceleration must be inside the limits (a move cannot end outside them).
    pub fn new(from: &State<N>, to: &Reference<N>, limits: StartLimits<N>) -> Result<Self> {
        limits.validate()?;
        for i in 0..N {
            check_finite("initial.theta", Some(i), from.theta[i])?;
            check_finite("initial.theta_dot", Some(i), from.theta_dot[i])?;
            check_finite("reference (at its first point)", Some(i), to.theta[i])?;
            if to.theta_dot[i].is_nan() || to.theta_dot[i].abs() > limits.velocity[i] {
                return Err(invalid(
                    "reference.start.velocity",
                    Some(i),
                    limits.velocity[i],
                    "must be at least the trajectory's first velocity |θ̇_d(0)|: the move ends there",
                ));
            }
            if to.theta_ddot[i].is_nan() || to.theta_ddot[i].abs() > limits.acceleration[i] {
                return Err(invalid(
                    "reference.start.acceleration",
                    Some(i),
                    limits.acceleration[i],
                    "must be at least the trajectory's first acceleration |θ̈_d(0)|: the move ends there",
                ));
            }
        }
        let mut input = InputParameter::<N>::new(None);
        for i in 0..N {
            input.current_position[i] = from.theta[i];
            input.current_velocity[i] = from.theta_dot[i];
            input.current_acceleration[i] = 0.0;
            input.target_position[i] = to.theta[i];
            input.target_velocity[i] = to.theta_dot[i];
            input.target_acceleration[i] = to.theta_ddot[i];
            input.max_velocity[i] = limits.velocity[i];
            input.max_acceleration[i] = limits.acceleration[i];
            input.max_jerk[i] = limits.jerk[i];
        }
        // Ruckig's cycle time only matters for its online `update`; the offline `calculate` is exact.
        let mut otg = Ruckig::<N, ThrowErrorHandler>::new(None, 1e-3);
        let mut traj = RuckigTrajectory::<N>::new(None);
        if otg.calculate(&input, &mut traj).is_err() || !traj.get_duration().is_finite() {
            return Err(invalid(
                "reference.start",
                None,
                traj.get_duration(),
                "Ruckig found no move from [initial] to the trajectory's first point within these limits",
            ));
        }
        Ok(Self::from_profiles(&traj, limits))
    }

    fn from_profiles(traj: &RuckigTrajectory<N>, limits: StartLimits<N>) -> Self {
        let z = [[0.0; PIECES]; N];
        let mut m = Self {
            limits,
            duration: traj.get_duration(),
            t0: z,
            p0: z,
            v0: z,
            a0: z,
            jerk: z,
            pieces: [0; N],
            end: Reference {
                theta: SVector::zeros(),
                theta_dot: SVector::zeros(),
                theta_ddot: SVector::zeros(),
            },
        };
        for (i, p) in traj.profiles[0].iter().enumerate() {
            let mut k = 0;
            let mut push = |t: f64, pos: f64, vel: f64, acc: f64, jerk: f64| {
                m.t0[i][k] = t;
                m.p0[i][k] = pos;
                m.v0[i][k] = vel;
                m.a0[i][k] = acc;
                m.jerk[i][k] = jerk;
                k += 1;
            };
            let mut t = 0.0;
            if p.brake.duration > 0.0 {
                for b in 0..2 {
                    if p.brake.t[b] > 0.0 {
                        push(t, p.brake.p[b], p.brake.v[b], p.brake.a[b], p.brake.j[b]);
                        t += p.brake.t[b];
                    }
                }
            }
            for ph in 0..7 {
                if p.t[ph] > 0.0 {
                    push(t + p.t_sum[ph] - p.t[ph], p.p[ph], p.v[ph], p.a[ph], p.j[ph]);
                }
            }
            m.pieces[i] = k;
            m.end.theta[i] = p.p[7];
            m.end.theta_dot[i] = p.v[7];
            m.end.theta_ddot[i] = p.a[7];
        }
        m
    }

    /// How long the move takes (s); 0 when the start state already is the target.
    pub fn duration(&self) -> f64 {
        self.duration
    }

    /// The move's position, velocity, acceleration and jerk at `t` (clamped to `[0, duration]`;
    /// past the end it holds its end state, jerk zero).
    pub fn sample(&self, t: f64) -> (Reference<N>, SVector<f64, N>) {
        let mut r = self.end;
        let mut jerk = SVector::zeros();
        if t.is_nan() || t >= self.duration {
            return (r, jerk);
        }
        let t = t.max(0.0);
        for i in 0..N {
            // The last piece that starts at or before t; a joint without pieces holds.
            let Some(k) = (0..self.pieces[i]).rev().find(|&k| self.t0[i][k] <= t) else {
                continue;
            };
            let dt = t - self.t0[i][k];
            let (p, v, a, j) = (self.p0[i][k], self.v0[i][k], self.a0[i][k], self.jerk[i][k]);
            r.theta[i] = p + dt * (v + dt * (a / 2.0 + dt * j / 6.0));
            r.theta_dot[i] = v + dt * (a + dt * j / 2.0);
            r.theta_ddot[i] = a + dt * j;
            jerk[i] = j;
        }
        (r, jerk)
    }
}

/// A scenario's reference: an optional [`StartMove`], then the sinusoid, shifted to start where
/// the move ends (`θ_d(t) = sinusoid(t − T)` for `t ≥ T`, `T` the move's duration).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Planned<const N: usize> {
    pub start: Option<StartMove<N>>,
    pub trajectory: Sinusoid<N>,
}

impl<const N: usize> From<Sinusoid<N>> for Planned<N> {
    fn from(trajectory: Sinusoid<N>) -> Self {
        Self { start: None, trajectory }
    }
}

impl<const N: usize> Planned<N> {
    /// The sinusoid after a start move from `from` within `limits` to its first point.
    pub fn with_start(trajectory: Sinusoid<N>, from: &State<N>, limits: StartLimits<N>) -> Result<Self> {
        let start = StartMove::new(from, &trajectory.at(0.0), limits)?;
        Ok(Self {
            start: Some(start),
            trajectory,
        })
    }

    /// When the sinusoid starts (s): the start move's duration, or 0.
    pub fn start_duration(&self) -> f64 {
        self.start.map_or(0.0, |m| m.duration())
    }
}

impl<const N: usize> Trajectory<N> for Planned<N> {
    fn at(&self, t: f64) -> Reference<N> {
        match &self.start {
            Some(m) if t < m.duration() => m.sample(t).0,
            Some(m) => self.trajectory.at(t - m.duration()),
            None => self.trajectory.at(t),
        }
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

#[cfg(test)]
mod start_tests {
    use super::*;
    use nalgebra::SVector;

    fn limits<const N: usize>(v: f64, a: f64, j: f64) -> StartLimits<N> {
        StartLimits {
            velocity: SVector::repeat(v),
            acceleration: SVector::repeat(a),
            jerk: SVector::repeat(j),
        }
    }

    /// A small deterministic generator (xorshift64*) for varied start states.
    struct Rng(u64);
    impl Rng {
        fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            let u = (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64;
            lo + u * (hi - lo)
        }
    }

    fn panda_like(rng: &mut Rng) -> (Sinusoid<7>, State<7>, StartLimits<7>) {
        let home = SVector::<f64, 7>::from_column_slice(&[0.0, 0.0, 0.0, -1.57, 0.0, 1.57, 0.785]);
        let amp = SVector::<f64, 7>::from_column_slice(&[0.4, 0.3, 0.4, 0.3, 0.5, 0.4, 0.5]);
        let omega = SVector::<f64, 7>::from_fn(|i, _| 1.0 + 0.2 * i as f64);
        let traj = Sinusoid::new(amp, omega, SVector::zeros(), home).unwrap();
        let from = State::new(
            home + SVector::from_fn(|_, _| rng.uniform(-0.8, 0.8)),
            SVector::from_fn(|_, _| rng.uniform(-0.3, 0.3)),
        );
        let lim = StartLimits {
            velocity: SVector::from_fn(|i, _| if i < 4 { 1.31 } else { 2.6 }),
            acceleration: SVector::repeat(5.0),
            jerk: SVector::repeat(2500.0),
        };
        (traj, from, lim)
    }

    #[test]
    fn the_move_stays_within_its_limits_starts_at_the_start_and_ends_on_the_trajectory() {
        let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
        for _ in 0..50 {
            let (traj, from, lim) = panda_like(&mut rng);
            let r = Planned::with_start(traj, &from, lim).unwrap();
            let m = r.start.unwrap();
            let big_t = m.duration();
            assert!(big_t > 0.0 && big_t < 10.0, "{big_t}");
            // Starts where the robot is, at its velocity.
            let (s0, _) = m.sample(0.0);
            assert!((s0.theta - from.theta).amax() < 1e-12);
            assert!((s0.theta_dot - from.theta_dot).amax() < 1e-12);
            assert!(s0.theta_ddot.amax() < 1e-12);
            // Within every limit, at 20 000 points of the move (jerk is constant per piece).
            let tol = 1e-9;
            let mut prev = s0;
            let h = big_t / 20_000.0;
            for k in 0..=20_000 {
                let t = f64::from(k) * h;
                let (s, j) = m.sample(t);
                for i in 0..7 {
                    assert!(s.theta_dot[i].abs() <= lim.velocity[i] * (1.0 + tol), "v[{i}] at {t}");
                    assert!(s.theta_ddot[i].abs() <= lim.acceleration[i] * (1.0 + tol), "a[{i}] at {t}");
                    assert!(j[i].abs() <= lim.jerk[i] * (1.0 + tol), "j[{i}] at {t}");
                }
                // Continuous inside: position and velocity by no more than their bounds allow.
                if k > 0 {
                    let dv = (s.theta - prev.theta).amax();
                    assert!(dv <= 2.61 * h * (1.0 + 1e-6), "position jumped by {dv} at {t}");
                    let da = (s.theta_dot - prev.theta_dot).amax();
                    assert!(da <= 5.0 * h * (1.0 + 1e-6), "velocity jumped by {da} at {t}");
                }
                prev = s;
            }
            // Ends on the trajectory's first point, and the seam is continuous in θ, θ̇, θ̈.
            let first = traj.at(0.0);
            let before = r.at(big_t * (1.0 - 1e-12));
            let after = r.at(big_t);
            for (x, y) in [(before, first), (after, first)] {
                assert!((x.theta - y.theta).amax() < 1e-8, "{:?}", x.theta - y.theta);
                assert!((x.theta_dot - y.theta_dot).amax() < 1e-8);
                assert!((x.theta_ddot - y.theta_ddot).amax() < 1e-7);
            }
            // After the seam: the sinusoid, shifted by the move's duration.
            let shifted = traj.at((big_t + 1.234) - big_t);
            assert_eq!(r.at(big_t + 1.234), shifted);
        }
    }

    #[test]
    fn a_start_faster_than_the_limit_brakes_first_and_stays_continuous() {
        // Ruckig's brake phases: the robot moves at 2 rad/s on joint 0, the limit is 1 rad/s.
        let traj = two_joints();
        let from = State::new(nalgebra::Vector2::new(-0.5, 0.2), nalgebra::Vector2::new(2.0, -0.1));
        let m = StartMove::new(&from, &traj.at(0.0), limits(1.0, 4.0, 40.0)).unwrap();
        // Braking at once: jerk-limited, 0.2 rad/s slower after 0.1 s (a = j·t reaches 4 rad/s² then).
        assert!(m.sample(0.1).0.theta_dot[0] < 1.81);
        let big_t = m.duration();
        let h = big_t / 50_000.0;
        let (mut prev, _) = m.sample(0.0);
        assert!((prev.theta_dot - from.theta_dot).amax() < 1e-12);
        for k in 1..=50_000 {
            let (s, j) = m.sample(f64::from(k) * h);
            // Never faster than it started, within the acceleration and jerk limits, continuous.
            assert!(s.theta_dot.amax() <= 2.0 + 1e-9 && s.theta_ddot.amax() <= 4.0 * (1.0 + 1e-9) && j.amax() <= 40.0 * (1.0 + 1e-9));
            assert!((s.theta - prev.theta).amax() <= 2.0 * h * (1.0 + 1e-6));
            assert!((s.theta_dot - prev.theta_dot).amax() <= 4.0 * h * (1.0 + 1e-6));
            prev = s;
        }
        let first = traj.at(0.0);
        assert!((prev.theta - first.theta).amax() < 1e-8 && (prev.theta_dot - first.theta_dot).amax() < 1e-8);
        // Once the brake is over the velocity is within the limit again.
        let (late, _) = m.sample(0.9 * big_t);
        assert!(late.theta_dot.amax() <= 1.0 + 1e-9);
    }

    #[test]
    fn a_start_on_the_first_point_at_rest_needs_no_move() {
        let traj = Sinusoid::<2>::constant(nalgebra::Vector2::new(0.3, -0.2)).unwrap();
        let from = State::new(nalgebra::Vector2::new(0.3, -0.2), SVector::zeros());
        let r = Planned::with_start(traj, &from, limits(1.0, 1.0, 1.0)).unwrap();
        assert_eq!(r.start_duration(), 0.0);
        assert_eq!(r.at(0.5), traj.at(0.5));
    }

    /// sim1's sinusoids without their phase.
    fn two_joints() -> Sinusoid<2> {
        Sinusoid::new(
            nalgebra::Vector2::new(0.6, 0.5),
            SVector::repeat(1.5),
            SVector::zeros(),
            SVector::zeros(),
        )
        .unwrap()
    }

    #[test]
    fn a_sinusoid_without_a_start_is_unchanged() {
        let traj = two_joints();
        let r = Planned::from(traj);
        for t in [0.0, 0.37, 9.9] {
            assert_eq!(r.at(t), traj.at(t));
        }
    }

    #[test]
    fn bad_limits_are_refused_by_name() {
        let traj = two_joints();
        let from = State::new(SVector::zeros(), SVector::zeros());
        let mut lim = limits::<2>(1.0, 1.0, 1.0);
        lim.jerk[1] = 0.0;
        let e = Planned::with_start(traj, &from, lim).unwrap_err().to_string();
        assert_eq!(e, "parameter `reference.start.jerk[1]` = 0: must be finite and > 0");
        lim = limits(1.0, 1.0, 1.0);
        lim.acceleration[0] = f64::NAN;
        let e = Planned::with_start(traj, &from, lim).unwrap_err().to_string();
        assert!(e.starts_with("parameter `reference.start.acceleration[0]` = NaN"), "{e}");
        // The trajectory starts at 0.6·1.5 = 0.9 rad/s on joint 0: a 0.5 rad/s limit cannot end there.
        let e = Planned::with_start(traj, &from, limits(0.5, 1.0, 1.0)).unwrap_err().to_string();
        assert_eq!(
            e,
            "parameter `reference.start.velocity[0]` = 0.5: must be at least the trajectory's first velocity |θ̇_d(0)|: the move ends there"
        );
        let far = State::new(SVector::repeat(f64::INFINITY), SVector::zeros());
        let e = Planned::with_start(traj, &far, limits(1.0, 1.0, 1.0)).unwrap_err().to_string();
        assert!(e.starts_with("parameter `initial.theta[0]` = inf"), "{e}");
    }
}
