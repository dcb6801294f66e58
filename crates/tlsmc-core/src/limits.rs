//! What a torque-controlled arm demands of every command before its own reflexes would stop it:
//! per-joint torque limits, and the torque-rate limit with libfranka's `limitRate` meaning (the
//! step from the last commanded torque is clipped to `rate_max · ts`, and each clip counted).
//! Allocation-free: it runs inside the 1 kHz loop.

use nalgebra::SVector;

use crate::error::{check_positive, check_sample_time, Error, Joint, Result};

/// libfranka's `kMaxTorqueRate` (N·m/s per joint), less its `kLimitEps` (1e-3), as
/// `franka/rate_limiting.h` has it for the FR3: 1 N·m per 1 ms step.
pub const FRANKA_TORQUE_RATE_MAX: f64 = 1000.0 - 1e-3;
/// The FR3's joint torque limits (N·m): 87 on joints 1–4, 12 on joints 5–7 (its URDF's effort).
pub const FR3_TAU_MAX: [f64; 7] = [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0];

/// Which limits one command met, per joint.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Clipped<const N: usize> {
    pub torque: [bool; N],
    pub rate: [bool; N],
}

impl<const N: usize> Clipped<N> {
    pub fn any(&self) -> bool {
        self.torque.iter().chain(&self.rate).any(|&c| c)
    }
}

/// Per-joint torque limits and a torque-rate limit, with counts of every clip.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TorqueLimits<const N: usize> {
    tau_max: SVector<f64, N>,
    /// Largest step from the last command per sample: `rate_max · ts` (N·m).
    step_max: SVector<f64, N>,
    /// Commands whose torque was clipped at a joint's limit, per joint.
    pub torque_clips: [u64; N],
    /// Commands whose step was clipped by the rate limit, per joint.
    pub rate_clips: [u64; N],
}

impl<const N: usize> TorqueLimits<N> {
    /// `|τ_i| ≤ tau_max_i` and `|τ_i − τ_last,i| ≤ rate_max_i · ts` at the sample time `ts`.
    pub fn new(tau_max: SVector<f64, N>, rate_max: SVector<f64, N>, ts: f64) -> Result<Self> {
        let ts = check_sample_time(ts)?;
        for i in 0..N {
            check_positive("limits.tau_max", Some(i), tau_max[i])?;
            check_positive("limits.rate_max", Some(i), rate_max[i])?;
        }
        Ok(Self {
            tau_max,
            step_max: rate_max * ts,
            torque_clips: [0; N],
            rate_clips: [0; N],
        })
    }

    /// The limits of one command: `tau` clipped to `±tau_max`, then its step from `last` (the
    /// torque commanded before, as the robot reports it: libfranka's `tau_J_d`) clipped to
    /// `±rate_max · ts`. A `last` inside the torque limits keeps the result inside them too.
    pub fn apply(&mut self, t: f64, tau: &SVector<f64, N>, last: &SVector<f64, N>) -> Result<(SVector<f64, N>, Clipped<N>)> {
        for (name, v) in [("tau", tau), ("tau_last", last)] {
            if let Some(i) = v.iter().position(|x| !x.is_finite()) {
                return Err(Error::NonFiniteInput {
                    name,
                    joint: Joint(Some(i)),
                    value: v[i],
                    t,
                });
            }
        }
        let mut out = *tau;
        let mut clipped = Clipped {
            torque: [false; N],
            rate: [false; N],
        };
        for i in 0..N {
            let m = self.tau_max[i];
            if out[i].abs() > m {
                out[i] = out[i].clamp(-m, m);
                clipped.torque[i] = true;
                self.torque_clips[i] += 1;
            }
            let s = self.step_max[i];
            let step = out[i] - last[i];
            if step.abs() > s {
                out[i] = last[i] + step.clamp(-s, s);
                clipped.rate[i] = true;
                self.rate_clips[i] += 1;
            }
        }
        Ok((out, clipped))
    }

    pub fn tau_max(&self) -> SVector<f64, N> {
        self.tau_max
    }

    /// The largest step per sample (N·m).
    pub fn step_max(&self) -> SVector<f64, N> {
        self.step_max
    }
}

impl TorqueLimits<7> {
    /// The FR3's: [`FR3_TAU_MAX`] and [`FRANKA_TORQUE_RATE_MAX`] at libfranka's 1 ms.
    pub fn fr3() -> Self {
        // The constants pass `new`'s checks (a test says so); no need to check them again.
        Self {
            tau_max: SVector::from(FR3_TAU_MAX),
            step_max: SVector::repeat(FRANKA_TORQUE_RATE_MAX * 1e-3),
            torque_clips: [0; 7],
            rate_clips: [0; 7],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;

    #[test]
    fn a_step_past_the_rate_limit_is_clipped_to_it_and_counted() {
        let mut l = TorqueLimits::fr3();
        let last = SVector::<f64, 7>::repeat(2.0);
        let want = SVector::<f64, 7>::from([5.0, -5.0, 2.5, 2.0, 3.1, -1.0, 2.0]);
        let (out, c) = l.apply(0.0, &want, &last).unwrap();
        let s = FRANKA_TORQUE_RATE_MAX * 1e-3;
        assert_eq!(out[0], 2.0 + s);
        assert_eq!(out[1], 2.0 - s);
        assert_eq!(out[2], 2.5); // within one step: unchanged
        assert_eq!(out[3], 2.0);
        assert_eq!(out[4], 2.0 + s);
        assert_eq!(out[5], 2.0 - s);
        let no = false;
        assert_eq!(
            c,
            Clipped {
                torque: [no; 7],
                rate: [true, true, no, no, true, true, no]
            }
        );
        assert_eq!(
            TorqueLimits::fr3(),
            TorqueLimits::new(SVector::from(FR3_TAU_MAX), SVector::repeat(FRANKA_TORQUE_RATE_MAX), 1e-3).unwrap()
        );
        assert_eq!(l.rate_clips, [1, 1, 0, 0, 1, 1, 0]);
        assert_eq!(l.torque_clips, [0; 7]);
        // No logged step is larger than 1 N·m per ms, however far the command asks.
        let mut prev = last;
        for k in 0..2000 {
            let wish = SVector::<f64, 7>::repeat(if (k / 300) % 2 == 0 { 1e3 } else { -1e3 });
            let (out, _) = l.apply(f64::from(k) * 1e-3, &wish, &prev).unwrap();
            assert!((out - prev).amax() <= 1.0);
            assert!(out.iter().zip(FR3_TAU_MAX).all(|(x, m)| x.abs() <= m));
            prev = out;
        }
    }

    #[test]
    fn torques_past_a_joints_limit_are_clipped_at_it_and_counted() {
        let mut l = TorqueLimits::new(Vector2::new(87.0, 12.0), Vector2::repeat(1e6), 1e-3).unwrap();
        let (out, c) = l.apply(0.0, &Vector2::new(-100.0, 12.5), &Vector2::new(-86.5, 11.9)).unwrap();
        assert_eq!(out, Vector2::new(-87.0, 12.0));
        assert_eq!(
            c,
            Clipped {
                torque: [true; 2],
                rate: [false; 2]
            }
        );
        assert_eq!(l.torque_clips, [1, 1]);
        let (out, c) = l.apply(0.001, &Vector2::new(1.0, -1.0), &out).unwrap();
        assert_eq!(out, Vector2::new(1.0, -1.0));
        assert!(!c.any());
        assert_eq!(l.torque_clips, [1, 1]);
    }

    #[test]
    fn bad_limits_and_non_finite_commands_are_refused_by_name() {
        let e = TorqueLimits::new(Vector2::new(87.0, 0.0), Vector2::repeat(1e3), 1e-3).unwrap_err();
        assert_eq!(e.to_string(), "parameter `limits.tau_max[1]` = 0: must be finite and > 0");
        let e = TorqueLimits::new(Vector2::repeat(1.0), Vector2::new(f64::NAN, 1.0), 1e-3).unwrap_err();
        assert!(e.to_string().starts_with("parameter `limits.rate_max[0]` = NaN"), "{e}");
        let e = TorqueLimits::new(Vector2::repeat(1.0), Vector2::repeat(1.0), 0.0).unwrap_err();
        assert!(e.to_string().starts_with("parameter `ts` = 0"), "{e}");
        let mut l = TorqueLimits::new(Vector2::repeat(1.0), Vector2::repeat(1.0), 1e-3).unwrap();
        let e = l.apply(0.5, &Vector2::new(0.0, f64::NAN), &Vector2::zeros()).unwrap_err();
        assert_eq!(e.to_string(), "input `tau[1]` = NaN at t = 0.5 s: must be finite");
        assert_eq!(l.rate_clips, [0, 0]);
    }
}
