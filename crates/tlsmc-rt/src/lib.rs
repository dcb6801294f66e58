//! tlsmc-rt: transports (UDP, serial), the virtual joint-1 target and the 1 kHz controller loop
//! that drive a joint over the tlsmc wire protocol (docs/protocol.md).

// The loop report is one large `serde_json::json!` literal.
#![recursion_limit = "256"]

pub mod cli;
pub mod clock;
pub mod control;
pub mod counters;
pub mod error;
pub mod log;
pub mod loop_state;
pub mod options;
pub mod outputs;
pub mod report;
pub mod ring;
pub mod rtsys;
pub mod sample;
pub mod scenario;
pub mod stats;
pub mod target;
pub mod transport;
pub mod wire_rules;

pub use error::{Error, Result};
pub use loop_state::{LoopConfig, LoopState};
pub use report::{ExitReason, LoopReport};
pub use sample::Sample;
