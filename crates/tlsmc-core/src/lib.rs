//! tlsmc-core: the two-level gain-learning nonlinear sliding mode controller of robot
//! manipulators (docs/model.md §4), the RLTDE, MLTDE and PPPD controllers it is compared with (docs/model.md §5),
//! the plants it was tested on (docs/model.md §2–3) and the sampled-data simulation (docs/model.md §6–7).
//!
//! Everything is generic over the number of joints `N` and built on fixed-size nalgebra vectors,
//! so a controller step and a plant step never touch the heap.

pub mod any_scenario;
pub mod arm;
pub mod controller;
pub mod disturbance;
pub mod error;
pub mod limits;
pub mod math;
pub mod metrics;
pub mod plant;
pub mod rbd;
pub mod reference;
pub mod scenario;
pub mod sensor;
pub mod sim;
pub mod sim_lanes;

pub use any_scenario::AnyScenario;
pub use arm::{Arm, ArmOptions, ArmParts, Payload};
pub use controller::{
    Controller, Measurement, Mltde, MltdeParams, Pppd, PppdParams, Proposed, ProposedParams, Reference, Rltde, RltdeParams, Telemetry,
};
pub use error::{Error, Result};
pub use plant::{JointOne, JointOneParams, Plant, State, TwoLink, TwoLinkParams};
pub use scenario::{AnyController, ControllerKind, ControllerSet, PlantVariation, Scenario, Vary};
pub use sim::{metrics, simulate, Metrics, Record, RunError, SimConfig};

/// The paper's 2-DOF simulation cases.
pub type TwoLinkProposed = Proposed<2>;
pub type TwoLinkRltde = Rltde<2>;
pub type TwoLinkMltde = Mltde<2>;
pub type TwoLinkPppd = Pppd<2>;
/// The paper's joint-1 experiment cases.
pub type JointOneProposed = Proposed<1>;

/// The README's Rust example, compiled and run by `cargo test` (`cargo test --doc`) so that it
/// cannot go stale.
#[cfg(doctest)]
#[doc = include_str!("../../../README.md")]
pub struct ReadmeDoctests;
