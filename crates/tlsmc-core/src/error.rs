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

/// Everything the core can refuse. No variant allocates, so a step can fail in a
/// real-time loop without touching the heap.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A parameter broke its rule when a controller, plant or scenario was built.
    #[error("parameter `{name}{joint}` = {value}: {rule}")]
    InvalidParameter {
        name: &'static str,
        joint: Joint,
        value: f64,
        rule: &'static str,
    },
    /// A measurement or reference handed to a step was NaN or infinite.
    #[error("input `{name}{joint}` = {value} at t = {t} s: must be finite")]
    NonFiniteInput {
        name: &'static str,
        joint: Joint,
        value: f64,
        t: f64,
    },
    /// Time passed to a step went backwards (or was not finite).
    #[error("input `t` = {t} s: must be finite and not before the previous step's t = {previous} s")]
    TimeWentBackwards { t: f64, previous: f64 },
    /// A step's torque or adapted gain came out NaN or infinite (inputs so large the law
    /// overflows). The step is refused and the controller keeps its previous state.
    #[error("step at t = {t} s: `{name}{joint}` came out not finite; the step was refused")]
    NonFiniteOutput { name: &'static str, joint: Joint, t: f64 },
    /// The simulated plant state left the finite numbers (the closed loop diverged).
    #[error("simulation diverged at t = {t} s: plant state `{name}{joint}` is not finite")]
    Diverged { name: &'static str, joint: Joint, t: f64 },
    /// A chain description broke a rule when an arm model was built (joint counted from 0).
    #[error("model joint {joint}: `{name}` = {value}: {rule}")]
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
