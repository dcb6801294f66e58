//! A plain description of a serial arm (what a model file says), from which [`Model`](super::Model)
//! and [`Arm`](crate::Arm) are built. Building may allocate; nothing here runs in a step.

use nalgebra::{Matrix3, Rotation3, Vector3};

/// How a joint moves its child body relative to its parent.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation by `q` rad about the joint axis.
    Revolute,
    /// Translation by `q` m along the joint axis.
    Prismatic,
}

/// A rigid frame placed in its parent: `p_parent = rotation · p_child + translation`
/// (a URDF `<origin>`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Placement {
    /// Child axes as columns, in parent coordinates (orthonormal, det = +1).
    pub rotation: Matrix3<f64>,
    pub translation: Vector3<f64>,
}

impl Default for Placement {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Placement {
    pub const IDENTITY: Self = Self {
        rotation: Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0),
        translation: Vector3::new(0.0, 0.0, 0.0),
    };

    pub fn new(rotation: Matrix3<f64>, translation: Vector3<f64>) -> Self {
        Self { rotation, translation }
    }

    /// From URDF's `xyz` and `rpy` (fixed-axis roll about x, then pitch about y, then yaw about z).
    pub fn from_xyz_rpy(xyz: [f64; 3], rpy: [f64; 3]) -> Self {
        Self {
            rotation: *Rotation3::from_euler_angles(rpy[0], rpy[1], rpy[2]).matrix(),
            translation: Vector3::from(xyz),
        }
    }

    /// `self ∘ child`: the placement of a frame given in `self`'s child frame, in `self`'s parent.
    #[must_use]
    pub fn then(&self, child: &Placement) -> Placement {
        Placement {
            rotation: self.rotation * child.rotation,
            translation: self.translation + self.rotation * child.translation,
        }
    }
}

/// A body's mass properties in its own frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Inertia {
    /// Mass (kg), ≥ 0.
    pub mass: f64,
    /// Centre of mass (m).
    pub com: Vector3<f64>,
    /// Rotational inertia about the centre of mass, body axes (kg·m²): symmetric, positive
    /// semi-definite (a point mass has zero).
    pub inertia: Matrix3<f64>,
}

impl Default for Inertia {
    fn default() -> Self {
        Self::ZERO
    }
}

impl Inertia {
    /// A massless body.
    pub const ZERO: Self = Self {
        mass: 0.0,
        com: Vector3::new(0.0, 0.0, 0.0),
        inertia: Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    };

    /// A point mass at `com`.
    pub fn point(mass: f64, com: Vector3<f64>) -> Self {
        Self {
            mass,
            com,
            inertia: Matrix3::zeros(),
        }
    }

    /// The same body seen from the parent of `placement` (this body's frame is its child).
    #[must_use]
    pub fn placed(&self, placement: &Placement) -> Inertia {
        let r = placement.rotation;
        Inertia {
            mass: self.mass,
            com: placement.rotation * self.com + placement.translation,
            inertia: r * self.inertia * r.transpose(),
        }
    }

    /// Two bodies rigidly joined, both given in the same frame (parallel-axis theorem). Used to
    /// merge fixed joints and to lump locked fingers and payloads into their body.
    #[must_use]
    pub fn join(&self, other: &Inertia) -> Inertia {
        let mass = self.mass + other.mass;
        if mass <= 0.0 {
            return Inertia::ZERO;
        }
        let com = (self.com * self.mass + other.com * other.mass) / mass;
        let shift = |b: &Inertia| {
            let d = (b.com - com).cross_matrix();
            b.inertia - d * d * b.mass
        };
        Inertia {
            mass,
            com,
            inertia: shift(self) + shift(other),
        }
    }
}

/// One moving joint of the chain and the body it carries.
#[derive(Clone, Debug, PartialEq)]
pub struct JointSpec {
    pub name: String,
    pub kind: JointKind,
    /// Axis in the joint frame (any non-zero length; normalised when the model is built).
    pub axis: Vector3<f64>,
    /// The joint frame in the previous body's frame (the base for the first joint).
    pub placement: Placement,
    /// The body moved by this joint, in the joint frame, with everything rigidly fixed to it.
    pub body: Inertia,
    /// Viscous friction (N·m·s/rad or N·s/m), ≥ 0.
    pub damping: f64,
    /// Coulomb friction level (N·m or N), ≥ 0.
    pub friction: f64,
    /// Effort limit `τ_max` (N·m or N), > 0; `f64::INFINITY` for none.
    pub effort: f64,
    /// Position limits (rad or m); infinite for none.
    pub lower: f64,
    pub upper: f64,
    /// Velocity limit (rad/s or m/s), > 0; `f64::INFINITY` for none.
    pub velocity: f64,
    /// Rotor inertia reflected through the gear (kg·m² or kg), ≥ 0: it adds to the mass matrix's
    /// diagonal only (MJCF's `armature`, Pinocchio's `model.armature`; a URDF has none).
    pub armature: f64,
}

impl JointSpec {
    /// A revolute joint with no friction and no limits.
    pub fn revolute(name: impl Into<String>, axis: Vector3<f64>, placement: Placement, body: Inertia) -> Self {
        Self {
            name: name.into(),
            kind: JointKind::Revolute,
            axis,
            placement,
            body,
            damping: 0.0,
            friction: 0.0,
            effort: f64::INFINITY,
            lower: f64::NEG_INFINITY,
            upper: f64::INFINITY,
            velocity: f64::INFINITY,
            armature: 0.0,
        }
    }
}

/// A serial chain from a fixed base to a tip frame.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct ChainSpec {
    /// Moving joints, base to tip.
    pub joints: Vec<JointSpec>,
    /// The tip frame (where a payload is placed) in the last joint's frame.
    pub tip: Placement,
}

impl ChainSpec {
    pub fn len(&self) -> usize {
        self.joints.len()
    }

    pub fn is_empty(&self) -> bool {
        self.joints.is_empty()
    }

    pub fn joint_names(&self) -> Vec<&str> {
        self.joints.iter().map(|j| j.name.as_str()).collect()
    }
}
