//! What a torque-controlled arm demands of every command before its own reflexes would stop it:
//! per-joint torque limits, and the torque-rate limit with libfranka's `limitRate` meaning (the
//! step from the last commanded torque is clipped to `rate_max · ts`, and each clip counted);
//! and the stops ([`Stops`]): a joint about to pass its position or velocity limit, or a link
//! that loses commands. Allocation-free: it runs inside the 1 kHz loop.

use core::fmt;

use nalgebra::SVector;

use crate::error::{check_positive, check_sample_time, invalid, Error, Joint, Num, Result};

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

/// libfranka's `kMaxJointAcceleration` for the FR3 (rad/s², less its `kLimitEps`), as
/// `franka/rate_limiting.h` 0.21 has it: the deceleration [`Stops`] assume the robot's own stop
/// achieves once we hand the arm back.
pub const FR3_JOINT_ACCELERATION_MAX: f64 = 10.0 - 1e-3;
/// The lowest `control_command_success_rate` (the share of the last 100 commands the robot got in
/// time) a Franka link runs on: below it more than 10 of the last 100 were lost, and we stop
/// before the robot's own `communication_constraints_violation` (20 lost in a row) could.
pub const FRANKA_MIN_SUCCESS_RATE: f64 = 0.9;

/// Which rule stopped the motion.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StopRule {
    /// A joint would pass its position limit before it could be stopped.
    PositionLimit,
    /// A joint would pass its velocity limit within the horizon.
    VelocityLimit,
    /// The link lost too many commands (libfranka's `control_command_success_rate`).
    SuccessRate,
}

impl StopRule {
    pub const ALL: [Self; 3] = [Self::PositionLimit, Self::VelocityLimit, Self::SuccessRate];

    /// The run's exit reason when this rule stops it.
    pub fn name(self) -> &'static str {
        match self {
            Self::PositionLimit => "joint_position_limit",
            Self::VelocityLimit => "joint_velocity_limit",
            Self::SuccessRate => "command_success_rate",
        }
    }
}

/// Why and where a run was stopped: the joint (from 0; none for the success rate), the limit it
/// met, the value measured and the value predicted at the horizon.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stop {
    pub rule: StopRule,
    pub joint: Option<usize>,
    pub limit: f64,
    pub value: f64,
    pub predicted: f64,
    pub t: f64,
}

impl fmt::Display for Stop {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (limit, value, predicted, t) = (Num(self.limit), Num(self.value), Num(self.predicted), Num(self.t));
        let j = self.joint.map_or(0, |i| i + 1);
        match self.rule {
            StopRule::PositionLimit => write!(
                f,
                "joint {j} at {value} rad would pass its position limit {limit} rad (predicted {predicted} rad) at t = {t} s"
            ),
            StopRule::VelocityLimit => write!(
                f,
                "joint {j} at {value} rad/s would pass its velocity limit {limit} rad/s (predicted {predicted} rad/s) at t = {t} s"
            ),
            StopRule::SuccessRate => write!(
                f,
                "control_command_success_rate {value} is below {limit} (commands lost) at t = {t} s"
            ),
        }
    }
}

/// The stops of a torque-controlled arm, checked on every state before a torque is computed:
/// zero torque and the motion finished when a joint would pass its position or velocity limit
/// before it could be stopped, or the link lost too many commands.
///
/// Predicted from the measured `θ`, `θ̇` and the period: the state is a period old when read and
/// the zero torque sent now covers the next period, so the arm is ours for `horizon` (two
/// periods) after the measurement. Over it the velocity changes at the acceleration of the last
/// period (`Δθ̇ / ts`, held); the position moves `θ̇ · horizon` and then, once the robot stops it
/// at `decel`, `θ̇² / (2 · decel)` more. A stop fires when the prediction is outside a limit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stops<const N: usize> {
    lower: SVector<f64, N>,
    upper: SVector<f64, N>,
    velocity: SVector<f64, N>,
    ts: f64,
    horizon: f64,
    decel: f64,
    min_success_rate: f64,
    last_dq: SVector<f64, N>,
    have_last: bool,
}

impl<const N: usize> Stops<N> {
    /// Limits `lower < upper` (infinite: none) and `velocity > 0` (infinite: none) per joint;
    /// `horizon` ≥ `ts` (s), `decel` > 0 (rad/s²), `min_success_rate` in [0, 1].
    pub fn new(
        lower: SVector<f64, N>,
        upper: SVector<f64, N>,
        velocity: SVector<f64, N>,
        ts: f64,
        horizon: f64,
        decel: f64,
        min_success_rate: f64,
    ) -> Result<Self> {
        let ts = check_sample_time(ts)?;
        for i in 0..N {
            if lower[i].is_nan() || lower[i] == f64::INFINITY {
                return Err(invalid(
                    "limits.lower",
                    Some(i),
                    lower[i],
                    "must be a number below `upper` (−inf: none)",
                ));
            }
            if upper[i].is_nan() || upper[i] <= lower[i] {
                return Err(invalid("limits.upper", Some(i), upper[i], "must be above `lower` (inf: none)"));
            }
            if velocity[i].is_nan() || velocity[i] <= 0.0 {
                return Err(invalid("limits.velocity", Some(i), velocity[i], "must be > 0 (inf: none)"));
            }
        }
        if !(horizon.is_finite() && horizon >= ts && horizon <= 1.0) {
            return Err(invalid("limits.horizon", None, horizon, "must be within [ts, 1] s"));
        }
        check_positive("limits.decel", None, decel)?;
        if !(0.0..=1.0).contains(&min_success_rate) {
            return Err(invalid("limits.min_success_rate", None, min_success_rate, "must be within [0, 1]"));
        }
        Ok(Self {
            lower,
            upper,
            velocity,
            ts,
            horizon,
            decel,
            min_success_rate,
            last_dq: SVector::zeros(),
            have_last: false,
        })
    }

    /// Stops for an arm's position and velocity limits at the robot's 1 ms, with the FR3's
    /// deceleration and [`FRANKA_MIN_SUCCESS_RATE`]: the horizon is two periods.
    pub fn franka(lower: SVector<f64, N>, upper: SVector<f64, N>, velocity: SVector<f64, N>) -> Result<Self> {
        Self::new(
            lower,
            upper,
            velocity,
            1e-3,
            2e-3,
            FR3_JOINT_ACCELERATION_MAX,
            FRANKA_MIN_SUCCESS_RATE,
        )
    }

    /// The stop this state calls for, if any: the first joint (in order) whose position, then the
    /// first whose velocity, would pass its limit; `Err` for a non-finite `q` or `dq` (the link
    /// must stop too: it knows no state).
    pub fn check(&mut self, t: f64, q: &SVector<f64, N>, dq: &SVector<f64, N>) -> Result<Option<Stop>> {
        for (name, v) in [("q", q), ("dq", dq)] {
            if let Some(i) = v.iter().position(|x| !x.is_finite()) {
                return Err(Error::NonFiniteInput {
                    name,
                    joint: Joint(Some(i)),
                    value: v[i],
                    t,
                });
            }
        }
        // The acceleration of the last period, held over the horizon (none at the first state).
        let ticks = self.horizon / self.ts;
        let accel_step = if self.have_last { dq - self.last_dq } else { SVector::zeros() };
        self.last_dq = *dq;
        self.have_last = true;
        for i in 0..N {
            let v = dq[i];
            let p = q[i] + v * self.horizon + v * v.abs() / (2.0 * self.decel);
            let (hit, limit) = if p > self.upper[i] || q[i] > self.upper[i] {
                (true, self.upper[i])
            } else if p < self.lower[i] || q[i] < self.lower[i] {
                (true, self.lower[i])
            } else {
                (false, 0.0)
            };
            if hit {
                return Ok(Some(Stop {
                    rule: StopRule::PositionLimit,
                    joint: Some(i),
                    limit,
                    value: q[i],
                    predicted: p,
                    t,
                }));
            }
        }
        for i in 0..N {
            let v = dq[i];
            let predicted = v + accel_step[i] * ticks;
            if predicted.abs() > self.velocity[i] || v.abs() > self.velocity[i] {
                let sign = if predicted.abs() >= v.abs() {
                    predicted.signum()
                } else {
                    v.signum()
                };
                return Ok(Some(Stop {
                    rule: StopRule::VelocityLimit,
                    joint: Some(i),
                    limit: sign * self.velocity[i],
                    value: v,
                    predicted,
                    t,
                }));
            }
        }
        Ok(None)
    }

    /// The stop a link's share of commands received in time calls for (libfranka's
    /// `control_command_success_rate`; NaN counts as none received). libfranka reports a 32-bit
    /// float, so the threshold is compared at that precision: 90 of 100 arrives as
    /// 0.89999998, which is not below a threshold of 0.9.
    pub fn check_success_rate(&self, t: f64, rate: f64) -> Option<Stop> {
        #[allow(clippy::cast_possible_truncation)] // the rounding to f32 is the point
        let floor = f64::from(self.min_success_rate as f32);
        (rate.is_nan() || rate < floor).then_some(Stop {
            rule: StopRule::SuccessRate,
            joint: None,
            limit: self.min_success_rate,
            value: rate,
            predicted: rate,
            t,
        })
    }

    pub fn position_limits(&self) -> (SVector<f64, N>, SVector<f64, N>) {
        (self.lower, self.upper)
    }

    pub fn velocity_limits(&self) -> SVector<f64, N> {
        self.velocity
    }

    /// How far ahead the state is predicted (s).
    pub fn horizon(&self) -> f64 {
        self.horizon
    }

    /// The deceleration assumed once the robot stops the arm (rad/s²).
    pub fn decel(&self) -> f64 {
        self.decel
    }

    pub fn min_success_rate(&self) -> f64 {
        self.min_success_rate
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

    fn fr3_stops() -> Stops<7> {
        // The FR3 URDF's limits (python/tlsmc/models/fr3/fr3.urdf).
        let lower = SVector::from([-2.9007, -1.8361, -2.9007, -3.077, -2.8763, 0.4398, -3.0508]);
        let upper = SVector::from([2.9007, 1.8361, 2.9007, -0.1169, 2.8763, 4.6216, 3.0508]);
        let vel = SVector::from([2.62, 2.62, 2.62, 2.62, 5.26, 4.18, 5.26]);
        Stops::franka(lower, upper, vel).unwrap()
    }

    const HOME: [f64; 7] = [0.0, 0.0, 0.0, -1.57, 0.0, 1.57, 0.785];

    #[test]
    fn a_joint_that_would_pass_its_position_limit_stops_before_it_with_the_limit_named() {
        let mut s = fr3_stops();
        let mut q = SVector::<f64, 7>::from(HOME);
        let mut dq = SVector::<f64, 7>::zeros();
        assert_eq!(s.check(0.0, &q, &dq).unwrap(), None);
        // Joint 3 moving up at 0.5 rad/s: braking at 10 rad/s² takes 12.5 mrad, the horizon 1 mrad.
        dq[2] = 0.5;
        let margin = 0.5 * 2e-3 + 0.25 / (2.0 * FR3_JOINT_ACCELERATION_MAX);
        q[2] = 2.9007 - margin - 1e-6;
        assert_eq!(s.check(0.001, &q, &dq).unwrap(), None);
        q[2] = 2.9007 - margin + 1e-6;
        let stop = s.check(0.002, &q, &dq).unwrap().unwrap();
        assert_eq!(
            (stop.rule, stop.joint, stop.limit, stop.value),
            (StopRule::PositionLimit, Some(2), 2.9007, q[2])
        );
        assert!(stop.predicted > 2.9007 && stop.value < 2.9007);
        assert_eq!(
            stop.to_string(),
            format!(
                "joint 3 at {} rad would pass its position limit 2.9007 rad (predicted {} rad) at t = 0.002 s",
                q[2], stop.predicted
            )
        );
        assert_eq!(stop.rule.name(), "joint_position_limit");
        // Moving away from a limit it is near is no stop; at rest past it is.
        dq[2] = -0.5;
        assert_eq!(s.check(0.003, &q, &dq).unwrap(), None);
        let mut q6 = SVector::<f64, 7>::from(HOME);
        q6[5] = 0.43;
        let stop = s.check(0.004, &q6, &SVector::zeros()).unwrap().unwrap();
        assert_eq!((stop.joint, stop.limit), (Some(5), 0.4398));
    }

    #[test]
    fn a_joint_accelerating_towards_its_velocity_limit_stops_before_it() {
        let mut s = fr3_stops();
        let q = SVector::<f64, 7>::from(HOME);
        let mut dq = SVector::<f64, 7>::zeros();
        // Joint 7 (limit 5.26 rad/s) gaining 0.2 rad/s per period: predicted 0.4 rad/s ahead.
        let mut v = 4.0;
        let mut stopped = None;
        for k in 0..20 {
            dq[6] = -v;
            if let Some(stop) = s.check(f64::from(k) * 1e-3, &q, &dq).unwrap() {
                stopped = Some(stop);
                break;
            }
            v += 0.2;
        }
        let stop = stopped.unwrap();
        assert_eq!((stop.rule, stop.joint, stop.limit), (StopRule::VelocityLimit, Some(6), -5.26));
        assert!(stop.value.abs() < 5.26 && stop.value.abs() > 5.26 - 0.4 - 1e-9, "{stop:?}");
        assert!((stop.predicted - (stop.value - 0.4)).abs() < 1e-9);
        assert!(stop.to_string().starts_with("joint 7 at -"), "{stop}");
        // The first state has no acceleration yet: only the measured velocity counts.
        let mut fresh = fr3_stops();
        dq[6] = 5.0;
        assert_eq!(fresh.check(0.0, &q, &dq).unwrap(), None);
        dq[6] = 5.3;
        assert_eq!(fresh.check(0.001, &q, &dq).unwrap().unwrap().limit, 5.26);
    }

    #[test]
    fn a_link_that_loses_commands_stops_and_infinite_limits_never_do() {
        let s = fr3_stops();
        assert_eq!(s.check_success_rate(0.0, 1.0), None);
        assert_eq!(s.check_success_rate(0.0, 0.9), None);
        // As libfranka's float reports 90 of 100 (f32 0.9 < f64 0.9): not below the threshold.
        assert_eq!(s.check_success_rate(0.0, f64::from(0.9_f32)), None);
        assert!(s.check_success_rate(0.0, f64::from(0.899_f32)).is_some());
        let stop = s.check_success_rate(1.5, 0.89).unwrap();
        assert_eq!((stop.rule.name(), stop.joint, stop.limit), ("command_success_rate", None, 0.9));
        assert_eq!(
            stop.to_string(),
            "control_command_success_rate 0.89 is below 0.9 (commands lost) at t = 1.5 s"
        );
        assert!(s.check_success_rate(0.0, f64::NAN).is_some());
        let inf = Vector2::repeat(f64::INFINITY);
        let mut free = Stops::franka(-inf, inf, inf).unwrap();
        assert_eq!(free.check(0.0, &Vector2::new(1e9, -1e9), &Vector2::new(1e6, -1e6)).unwrap(), None);
        let e = free.check(0.0, &Vector2::new(0.0, f64::NAN), &Vector2::zeros()).unwrap_err();
        assert_eq!(e.to_string(), "input `q[1]` = NaN at t = 0 s: must be finite");
    }

    #[test]
    fn bad_stop_limits_are_refused_by_name() {
        let one = Vector2::repeat(1.0);
        let cases: [(Result<Stops<2>>, &str); 6] = [
            (
                Stops::franka(one, one, one),
                "parameter `limits.upper[0]` = 1: must be above `lower` (inf: none)",
            ),
            (
                Stops::franka(Vector2::new(0.0, f64::NAN), one, one),
                "parameter `limits.lower[1]` = NaN: must be a number below `upper` (−inf: none)",
            ),
            (
                Stops::franka(-one, one, Vector2::new(1.0, 0.0)),
                "parameter `limits.velocity[1]` = 0: must be > 0 (inf: none)",
            ),
            (
                Stops::new(-one, one, one, 1e-3, 1e-4, 10.0, 0.9),
                "parameter `limits.horizon` = 0.0001: must be within [ts, 1] s",
            ),
            (
                Stops::new(-one, one, one, 1e-3, 2e-3, 0.0, 0.9),
                "parameter `limits.decel` = 0: must be finite and > 0",
            ),
            (
                Stops::new(-one, one, one, 1e-3, 2e-3, 10.0, 1.5),
                "parameter `limits.min_success_rate` = 1.5: must be within [0, 1]",
            ),
        ];
        for (r, msg) in cases {
            assert_eq!(r.unwrap_err().to_string(), msg);
        }
    }
}
