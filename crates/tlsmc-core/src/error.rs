//! The one error type of the core: what was wrong, named so a user can fix it.

use core::fmt;

/// Which joint a per-joint value belongs to, when it matters.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Joint(pub Option<usize>);

impl fmt::Display for Joint {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.0 {
            Some(i) => write!(f, "[{i}]"),
            None => Ok(()),
        }
    }
}

/// A number as an error message shows it: plainly, or in exponent form when plain digits would
/// run to dozens of characters (`5e-324`, `1e300`).
#[derive(Clone, Copy, Debug)]
pub struct Num(pub f64);

impl fmt::Display for Num {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let a = self.0.abs();
        if a == 0.0 || !a.is_finite() || (1e-5..1e16).contains(&a) {
            write!(f, "{}", self.0)
        } else {
            write!(f, "{:e}", self.0)
        }
    }
}

/// Everything the core can refuse. No variant allocates, so a step can fail in a
/// real-time loop without touching the heap.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A parameter broke its rule when a controller, plant or scenario was built.
    #[error("parameter `{name}{joint}` = {}: {rule}", Num(*.value))]
    InvalidParameter {
        name: &'static str,
        joint: Joint,
        value: f64,
        rule: &'static str,
    },
    /// A measurement or reference handed to a step was NaN or infinite.
    #[error("input `{name}{joint}` = {} at t = {} s: must be finite", Num(*.value), Num(*.t))]
    NonFiniteInput {
        name: &'static str,
        joint: Joint,
        value: f64,
        t: f64,
    },
    /// Time passed to a step went backwards (or was not finite).
    #[error("input `t` = {} s: must be finite and not before the previous step's t = {} s", Num(*.t), Num(*.previous))]
    TimeWentBackwards { t: f64, previous: f64 },
    /// A step's torque or adapted gain came out NaN or infinite (inputs so large the law
    /// overflows). The step is refused and the controller keeps its previous state.
    #[error("step at t = {} s: `{name}{joint}` came out not finite; the step was refused", Num(*.t))]
    NonFiniteOutput { name: &'static str, joint: Joint, t: f64 },
    /// The simulated plant state left the finite numbers (the closed loop diverged).
    #[error("simulation diverged at t = {} s: plant state `{name}{joint}` is not finite", Num(*.t))]
    Diverged { name: &'static str, joint: Joint, t: f64 },
    /// A chain description broke a rule when an arm model was built (joint counted from 0).
    #[error("model joint {joint}: `{name}` = {}: {rule}", Num(*.value))]
    InvalidModel {
        joint: usize,
        name: &'static str,
        value: f64,
        rule: &'static str,
    },
    /// A chain description has a different number of joints than the arm type built from it.
    #[error("model has {got} moving joints but this arm is built for N = {expected}: the joint count must equal N")]
    JointCount { expected: usize, got: usize },
}

pub type Result<T> = core::result::Result<T, Error>;

/// Shorthand used by every parameter check.
pub(crate) fn invalid(name: &'static str, joint: Option<usize>, value: f64, rule: &'static str) -> Error {
    Error::InvalidParameter {
        name,
        joint: Joint(joint),
        value,
        rule,
    }
}

/// The magnitude envelope of every real-valued parameter. Inside it a product of a few
/// parameters and plausible signals stays far inside `f64` (≈1e308), so a part that was built
/// cannot overflow or divide by a denormal at its first step; outside it no physical machine
/// (gains, masses, lengths, resolutions in SI units) lives anyway.
pub const PARAM_MAX: f64 = 1e12;
/// The smallest a strictly positive parameter may be (the other end of the envelope: its
/// reciprocal is used, so it must stay far from the denormals).
pub const PARAM_MIN: f64 = 1e-12;

pub(crate) const RULE_POSITIVE: &str = "must be finite and > 0";
pub(crate) const RULE_NON_NEGATIVE: &str = "must be finite and ≥ 0";
pub(crate) const RULE_FINITE: &str = "must be finite";
pub(crate) const RULE_POSITIVE_RANGE: &str = "must be within [1e-12, 1e12]: outside it the arithmetic overflows or underflows";
pub(crate) const RULE_MAGNITUDE: &str = "must be at most 1e12 in magnitude: beyond it the arithmetic overflows";

/// A strictly positive parameter inside the envelope (the sign rule is reported first).
pub(crate) fn check_positive(name: &'static str, joint: Option<usize>, v: f64) -> Result<f64> {
    if !(v.is_finite() && v > 0.0) {
        Err(invalid(name, joint, v, RULE_POSITIVE))
    } else if !(PARAM_MIN..=PARAM_MAX).contains(&v) {
        Err(invalid(name, joint, v, RULE_POSITIVE_RANGE))
    } else {
        Ok(v)
    }
}

/// A non-negative parameter at most [`PARAM_MAX`] (a tiny one only multiplies, so 0 and any
/// small value are fine).
pub(crate) fn check_non_negative(name: &'static str, joint: Option<usize>, v: f64) -> Result<f64> {
    if !(v.is_finite() && v >= 0.0) {
        Err(invalid(name, joint, v, RULE_NON_NEGATIVE))
    } else if v > PARAM_MAX {
        Err(invalid(name, joint, v, RULE_MAGNITUDE))
    } else {
        Ok(v)
    }
}

/// A finite parameter of either sign, at most [`PARAM_MAX`] in magnitude.
pub(crate) fn check_finite(name: &'static str, joint: Option<usize>, v: f64) -> Result<f64> {
    if !v.is_finite() {
        Err(invalid(name, joint, v, RULE_FINITE))
    } else if v.abs() > PARAM_MAX {
        Err(invalid(name, joint, v, RULE_MAGNITUDE))
    } else {
        Ok(v)
    }
}

/// The sample time `Ts`: 1 µs to 10 s covers every digital loop; outside it the difference
/// quotients (`Δθ̇/Ts`) and the run lengths stop making sense.
pub(crate) fn check_sample_time(ts: f64) -> Result<f64> {
    if !(ts.is_finite() && ts > 0.0) {
        Err(invalid("ts", None, ts, RULE_POSITIVE))
    } else if !(1e-6..=10.0).contains(&ts) {
        Err(invalid("ts", None, ts, "must be within [1e-6, 10] s"))
    } else {
        Ok(ts)
    }
}
