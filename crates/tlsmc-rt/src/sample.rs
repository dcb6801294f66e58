//! One state of the robot as a link hands it to the loop, below the loop's rules (crate::loop_state)
//! and the links that make one (crate::wire_rules, or a link of its own).

use tlsmc_wire::{Status, MAX_JOINTS};

/// One state of the robot as a link hands it to the loop: what the loop's rules need, whatever
/// the link (the wire's `WireRules` make one of each state they take; another link builds its own).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    /// Samples since the run's first (t = index · Ts).
    pub index: u64,
    /// Samples lost just before this one (the velocity filter is bridged across them).
    pub lost: u32,
    /// When it arrived (ns, `CLOCK_MONOTONIC`).
    pub at_ns: u64,
    /// The link's number of it, for the log (the wire's `seq`).
    pub seq: u32,
    /// Joint positions (rad) as the encoder reads them; entries past the loop's joints unused.
    pub theta: [f64; MAX_JOINTS],
    /// Joint velocities (rad/s) as the robot measures them: used only by a plan whose sensor is
    /// ideal (a scenario's `sensor.model = "ideal"`); an encoder's is filtered from `theta`.
    pub theta_dot: [f64; MAX_JOINTS],
    /// Torque the robot applied over the last period (N·m).
    pub tau: [f64; MAX_JOINTS],
    /// The robot's status bits, for the log and the report (the wire's).
    pub status: Status,
    /// The torque applied was this run's command (else the controller is told what was applied).
    pub ours: bool,
    /// Round trip the link measured with this sample (µs; NaN: none).
    pub rtt_us: f64,
}
