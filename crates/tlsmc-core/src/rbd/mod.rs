//! Rigid-body dynamics of serial arms: spatial algebra, the chain description a model file
//! becomes, and the fixed-size model with Featherstone's algorithms.

pub mod model;
pub mod spatial;
pub mod spec;

pub use model::{LinkParts, Model, ModelParts};
pub use spec::{ChainSpec, Inertia, JointKind, JointSpec, Placement};
