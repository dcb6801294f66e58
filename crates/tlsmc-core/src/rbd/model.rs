//! The fixed-size serial-chain model and Featherstone's algorithms on it: RNEA (inverse
//! dynamics, gravity, nonlinear effects), CRBA (mass matrix) and ABA (forward dynamics).
//!
//! Each joint frame is turned once, when the model is built, so that its axis is its local z.
//! Then a joint's motion subspace is a unit vector, `Sᵀf` is one component and a revolute
//! joint's rotation is `Rz(q)`: the per-step work is a few 3×3 products per joint.

use nalgebra::{Matrix3, Rotation3, SMatrix, SVector, Vector3};

use super::spatial::{ArticulatedInertia, Force, Motion, RigidInertia, Transform};
use super::spec::{ChainSpec, Inertia, JointKind, Placement};
use crate::error::{Error, Result, PARAM_MAX, PARAM_MIN, RULE_FINITE, RULE_MAGNITUDE, RULE_NON_NEGATIVE};

/// One joint and its body, in the joint's z-axis frame.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Link {
    /// Previous body frame → this joint's frame at `q = 0`.
    tree: Transform,
    prismatic: bool,
    body: RigidInertia,
    /// Rotor inertia on the joint's own axis (kg·m² or kg): on `M`'s diagonal only.
    armature: f64,
}

impl Link {
    /// A placeholder, overwritten when a model is built.
    const ZERO: Self = Self {
        tree: Transform::IDENTITY,
        prismatic: false,
        body: RigidInertia::ZERO,
        armature: 0.0,
    };
}

/// One link as a [`Model`] holds it, in its joint's z-axis frame: the numbers of
/// [`Model::parts`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinkParts {
    /// The previous body frame → this joint's frame at `q = 0`: the rows are this frame's axes in
    /// the previous one's coordinates.
    pub rows: Matrix3<f64>,
    /// This frame's origin in the previous frame's coordinates (m).
    pub origin: Vector3<f64>,
    pub prismatic: bool,
    /// The body's mass (kg), first moment `m·c` (kg·m) and rotational inertia about the frame's
    /// origin (kg·m²).
    pub mass: f64,
    pub first_moment: Vector3<f64>,
    pub inertia: Matrix3<f64>,
    /// The joint's rotor inertia (kg·m² or kg), ≥ 0 ([`JointSpec::armature`](super::JointSpec)).
    pub armature: f64,
}

/// Every number of a [`Model`] ([`Model::parts`], [`Model::from_parts`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ModelParts<const N: usize> {
    pub links: [LinkParts; N],
    /// Gravity in base coordinates (m/s²).
    pub gravity: Vector3<f64>,
    /// The tip frame (where a payload is placed) in the last link's frame.
    pub tip: Placement,
}

/// A serial chain of `N` revolute or prismatic joints under gravity, ready for the dynamics
/// algorithms. Built once from a [`ChainSpec`]; every method after that is allocation-free.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Model<const N: usize> {
    links: [Link; N],
    /// Gravity in base coordinates (m/s²).
    gravity: Vector3<f64>,
    /// The spec's tip frame, in the last link's z-axis frame.
    tip: Placement,
}

fn model_err(joint: usize, name: &'static str, value: f64, rule: &'static str) -> Error {
    Error::InvalidModel { joint, name, value, rule }
}

/// A rotation whose third column is the unit vector `a`: exact for the coordinate axes.
fn z_to(a: &Vector3<f64>) -> Matrix3<f64> {
    let (x, y, z) = (Vector3::x(), Vector3::y(), Vector3::z());
    let cols = |c0: Vector3<f64>, c1: Vector3<f64>| Matrix3::from_columns(&[c0, c1, *a]);
    if *a == z {
        Matrix3::identity()
    } else if *a == -z {
        cols(y, x)
    } else if *a == x {
        cols(y, z)
    } else if *a == -x {
        cols(z, y)
    } else if *a == y {
        cols(z, x)
    } else if *a == -y {
        cols(x, z)
    } else {
        // a ≠ −z here, so the shortest rotation exists.
        *Rotation3::rotation_between(&z, a).expect("axis is not −z").matrix()
    }
}

/// Checks a rotation is orthonormal with det +1 (to 1e-9).
fn check_rotation(joint: usize, name: &'static str, r: &Matrix3<f64>) -> Result<()> {
    let err = (r.transpose() * r - Matrix3::identity()).amax();
    if !r.iter().all(|v| v.is_finite()) || err > 1e-9 || r.determinant() < 0.0 {
        return Err(model_err(joint, name, err, "must be a rotation (orthonormal, det = +1)"));
    }
    Ok(())
}

/// Checks mass properties are those of a physical body: finite and inside the parameter
/// envelope ([`PARAM_MAX`]), mass ≥ 0, inertia symmetric and positive semi-definite (zero is a
/// point mass), and its principal moments keep the triangle inequality `I₁ + I₂ ≥ I₃` (no mass
/// distribution has less: `I₁ + I₂ − I₃ = 2∫z² dm`). Outside the envelope `M(θ)` overflows and
/// a step returns NaN.
pub fn check_inertia(joint: usize, b: &Inertia) -> Result<()> {
    if !(b.mass.is_finite() && b.mass >= 0.0) {
        return Err(model_err(joint, "body.mass", b.mass, RULE_NON_NEGATIVE));
    }
    if b.mass > PARAM_MAX {
        return Err(model_err(joint, "body.mass", b.mass, RULE_MAGNITUDE));
    }
    if let Some(v) = b.com.iter().find(|v| !v.is_finite()) {
        return Err(model_err(joint, "body.com", *v, RULE_FINITE));
    }
    if let Some(v) = b.com.iter().find(|v| v.abs() > PARAM_MAX) {
        return Err(model_err(joint, "body.com", *v, RULE_MAGNITUDE));
    }
    if let Some(v) = b.inertia.iter().find(|v| !v.is_finite()) {
        return Err(model_err(joint, "body.inertia", *v, RULE_FINITE));
    }
    if let Some(v) = b.inertia.iter().find(|v| v.abs() > PARAM_MAX) {
        return Err(model_err(joint, "body.inertia", *v, RULE_MAGNITUDE));
    }
    let scale = b.inertia.amax().max(f64::MIN_POSITIVE);
    let asym = (b.inertia - b.inertia.transpose()).amax();
    if asym > 1e-12 * scale {
        return Err(model_err(joint, "body.inertia", asym, "must be symmetric"));
    }
    let mut moments = b.inertia.symmetric_eigenvalues();
    moments.as_mut_slice().sort_by(f64::total_cmp);
    if moments[0] < -1e-12 * scale {
        return Err(model_err(joint, "body.inertia", moments[0], "must be positive semi-definite"));
    }
    // The tolerance is relative, as the eigenvalues are only that accurate.
    let slack = moments[0] + moments[1] - moments[2];
    if slack < -1e-9 * scale {
        return Err(model_err(
            joint,
            "body.inertia",
            slack,
            "principal moments must satisfy the triangle inequality I1 + I2 ≥ I3 (no real body has less)",
        ));
    }
    Ok(())
}

/// Checks a chain's tip frame: a rotation, and a translation inside the parameter envelope.
fn check_tip<const N: usize>(tip: &Placement) -> Result<()> {
    check_rotation(N - 1, "tip.rotation", &tip.rotation)?;
    for v in &tip.translation {
        check_magnitude(N - 1, "tip.translation", *v)?;
    }
    Ok(())
}

/// Checks a joint's rotor inertia: finite, ≥ 0 and inside the parameter envelope.
fn check_armature(joint: usize, v: f64) -> Result<()> {
    if !(v.is_finite() && v >= 0.0) {
        Err(model_err(joint, "armature", v, RULE_NON_NEGATIVE))
    } else if v > PARAM_MAX {
        Err(model_err(joint, "armature", v, RULE_MAGNITUDE))
    } else {
        Ok(())
    }
}

/// Checks a length, gravity or friction coefficient of the model is finite and inside the
/// parameter envelope.
fn check_magnitude(joint: usize, name: &'static str, v: f64) -> Result<()> {
    if !v.is_finite() {
        Err(model_err(joint, name, v, RULE_FINITE))
    } else if v.abs() > PARAM_MAX {
        Err(model_err(joint, name, v, RULE_MAGNITUDE))
    } else {
        Ok(())
    }
}

/// Cholesky (outer-product form) of a symmetric `m`: the first pivot `≤ floor`, if any, with
/// its index. `None` means `m` is positive definite.
pub(crate) fn first_non_positive_pivot<const N: usize>(m: &SMatrix<f64, N, N>, floor: f64) -> Option<(usize, f64)> {
    let mut m = *m;
    for i in 0..N {
        let pivot = m[(i, i)];
        if pivot.is_nan() || pivot <= floor {
            return Some((i, pivot));
        }
        for r in i + 1..N {
            let f = m[(r, i)] / pivot;
            for c in i + 1..=r {
                m[(r, c)] -= f * m[(c, i)];
            }
        }
    }
    None
}

impl<const N: usize> Model<N> {
    /// Builds the model. Errors name the joint (from 0) and the rule: the spec must have `N`
    /// joints, finite non-zero axes, rotations, and physical mass properties.
    pub fn new(spec: &ChainSpec, gravity: Vector3<f64>) -> Result<Self> {
        if spec.len() != N {
            return Err(Error::JointCount {
                expected: N,
                got: spec.len(),
            });
        }
        if N == 0 {
            return Err(Error::JointCount { expected: 1, got: 0 });
        }
        for v in &gravity {
            check_magnitude(0, "gravity", *v)?;
        }
        let mut links = [Link::ZERO; N];
        // The previous link's turn: the spec's frames are in its joint frame, ours in its z frame.
        let mut prev_turn = Matrix3::identity();
        for (i, j) in spec.joints.iter().enumerate() {
            let norm = j.axis.norm();
            if !(norm.is_finite() && norm > 1e-12) {
                return Err(model_err(i, "axis", norm, "must be finite and non-zero"));
            }
            check_rotation(i, "placement.rotation", &j.placement.rotation)?;
            for v in &j.placement.translation {
                check_magnitude(i, "placement.translation", *v)?;
            }
            check_inertia(i, &j.body)?;
            check_armature(i, j.armature)?;
            // Friction beyond the envelope makes the step's states overflow (1e300 gave 1e295);
            // the sign rules are the arm's, checked after the model.
            for (name, v) in [("damping", j.damping), ("friction", j.friction)] {
                if v.is_finite() && v.abs() > PARAM_MAX {
                    return Err(model_err(i, name, v, RULE_MAGNITUDE));
                }
            }
            let turn = z_to(&(j.axis / norm));
            let rotation = prev_turn.transpose() * j.placement.rotation * turn;
            let translation = prev_turn.transpose() * j.placement.translation;
            let body = j.body.placed(&Placement::new(turn.transpose(), Vector3::zeros()));
            links[i] = Link {
                tree: Transform::from_placement(&rotation, &translation),
                prismatic: j.kind == JointKind::Prismatic,
                body: RigidInertia::from_com(body.mass, &body.com, &body.inertia),
                armature: j.armature,
            };
            prev_turn = turn;
        }
        check_tip::<N>(&spec.tip)?;
        let tip = Placement::new(prev_turn.transpose(), Vector3::zeros()).then(&spec.tip);
        let model = Self { links, gravity, tip };
        model.check_moves_mass()?;
        Ok(model)
    }

    /// Refuses a chain whose mass matrix is singular at `q = 0` (a joint that moves no mass,
    /// such as a last joint turning a massless body about its own axis), naming the first such
    /// joint: its Cholesky pivot is not positive, or below the envelope's [`PARAM_MIN`].
    fn check_moves_mass(&self) -> Result<()> {
        let m = self.mass_matrix(&SVector::zeros());
        // Relative to the largest entry, and at least the envelope's floor: a body of 1e-200
        // kg·m² would turn a unit torque into an acceleration that overflows a step.
        let scale = m.diagonal().amax().max(f64::MIN_POSITIVE);
        match first_non_positive_pivot(&m, (1e-12 * scale).max(PARAM_MIN)) {
            None => Ok(()),
            Some((i, pivot)) => Err(model_err(
                i,
                "mass matrix pivot",
                pivot,
                "must be > 0: this joint moves no mass or inertia (the mass matrix is singular at q = 0)",
            )),
        }
    }

    pub fn gravity(&self) -> Vector3<f64> {
        self.gravity
    }

    /// Every number of the model as it holds it: its links, gravity and tip frame (a
    /// resolved-scenario file writes these; [`Model::from_parts`] reads them back exactly).
    pub fn parts(&self) -> ModelParts<N> {
        ModelParts {
            links: self.links.map(|l| LinkParts {
                rows: l.tree.e,
                origin: l.tree.r,
                prismatic: l.prismatic,
                mass: l.body.m,
                first_moment: l.body.h,
                inertia: l.body.i,
                armature: l.armature,
            }),
            gravity: self.gravity,
            tip: self.tip,
        }
    }

    /// The model [`Model::parts`] gave, checked as a built one is: finite numbers inside the
    /// parameter envelope, rotations, physical bodies, a mass matrix that is not singular.
    /// Errors name the link (from 0) and the number.
    pub fn from_parts(p: &ModelParts<N>) -> Result<Self> {
        if N == 0 {
            return Err(Error::JointCount { expected: 1, got: 0 });
        }
        for v in &p.gravity {
            check_magnitude(0, "gravity", *v)?;
        }
        let mut links = [Link::ZERO; N];
        for (i, l) in p.links.iter().enumerate() {
            check_rotation(i, "rows", &l.rows.transpose())?;
            for v in &l.origin {
                check_magnitude(i, "origin", *v)?;
            }
            // The body about its frame's origin, back to its centre of mass for the checks.
            let (m, h) = (l.mass, l.first_moment);
            for v in h.iter().chain(l.inertia.iter()) {
                check_magnitude(i, "body", *v)?;
            }
            let com = if m > 0.0 { h / m } else { Vector3::zeros() };
            let cx = com.cross_matrix();
            check_inertia(
                i,
                &Inertia {
                    mass: m,
                    com,
                    inertia: l.inertia + cx * cx * m,
                },
            )?;
            if m == 0.0 && h != Vector3::zeros() {
                return Err(model_err(i, "first_moment", h.amax(), "must be 0 for a massless body"));
            }
            check_armature(i, l.armature)?;
            links[i] = Link {
                tree: Transform { e: l.rows, r: l.origin },
                prismatic: l.prismatic,
                body: RigidInertia { m, h, i: l.inertia },
                armature: l.armature,
            };
        }
        check_tip::<N>(&p.tip)?;
        let model = Self {
            links,
            gravity: p.gravity,
            tip: p.tip,
        };
        model.check_moves_mass()?;
        Ok(model)
    }

    /// The same model with `payload` (given in the tip frame) rigidly added to the last body.
    #[must_use]
    pub fn with_payload(&self, payload: &Inertia) -> Self {
        let mut m = *self;
        let p = payload.placed(&self.tip);
        let last = &mut m.links[N - 1].body;
        *last = *last + RigidInertia::from_com(p.mass, &p.com, &p.inertia);
        m
    }

    /// Each joint's rotor inertia (kg·m² or kg; 0 where the spec gives none).
    pub fn armature(&self) -> SVector<f64, N> {
        SVector::from_fn(|i, _| self.links[i].armature)
    }

    /// Total mass of the moving bodies (kg).
    pub fn mass(&self) -> f64 {
        self.links.iter().map(|l| l.body.m).sum()
    }

    /// Previous body → body `i` at joint position `q`.
    #[inline]
    fn joint_transform(link: &Link, q: f64) -> Transform {
        let t = &link.tree;
        if link.prismatic {
            // xlt(q z) ∘ tree: the origin moves along the joint's z, seen from the parent.
            Transform {
                e: t.e,
                r: t.r + t.e.row(2).transpose() * q,
            }
        } else {
            // rot(Rz(q)ᵀ) ∘ tree: only the first two rows of E turn.
            let (s, c) = q.sin_cos();
            let (r0, r1) = (t.e.row(0), t.e.row(1));
            let mut e = t.e;
            e.set_row(0, &(r0 * c + r1 * s));
            e.set_row(1, &(r1 * c - r0 * s));
            Transform { e, r: t.r }
        }
    }

    #[inline]
    fn transforms(&self, q: &SVector<f64, N>) -> [Transform; N] {
        core::array::from_fn(|i| Self::joint_transform(&self.links[i], q[i]))
    }

    /// `S q̇` for a joint along its local z.
    #[inline]
    fn along(prismatic: bool, x: f64) -> Motion {
        let z = Vector3::new(0.0, 0.0, x);
        if prismatic {
            Motion::new(Vector3::zeros(), z)
        } else {
            Motion::new(z, Vector3::zeros())
        }
    }

    /// `Sᵀ f`.
    #[inline]
    fn project(prismatic: bool, f: &Force) -> f64 {
        if prismatic {
            f.f.z
        } else {
            f.n.z
        }
    }

    /// The base acceleration that stands for gravity (Featherstone's trick).
    #[inline]
    fn base_acceleration(&self) -> Motion {
        Motion::new(Vector3::zeros(), -self.gravity)
    }

    /// Inverse dynamics `τ = M(q) q̈ + C(q, q̇) q̇ + g(q)` (recursive Newton–Euler), as
    /// Pinocchio's `rnea` (with its `model.armature`: `τ_i += a_i q̈_i`).
    pub fn inverse_dynamics(&self, q: &SVector<f64, N>, qd: &SVector<f64, N>, qdd: &SVector<f64, N>) -> SVector<f64, N> {
        let x = self.transforms(q);
        let mut f = [Force::ZERO; N];
        let mut v = Motion::ZERO;
        let mut a = self.base_acceleration();
        for i in 0..N {
            let l = &self.links[i];
            let vj = Self::along(l.prismatic, qd[i]);
            v = x[i].apply_motion(&v) + vj;
            a = x[i].apply_motion(&a) + Self::along(l.prismatic, qdd[i]) + v.cross_motion(&vj);
            f[i] = l.body.apply(&a) + v.cross_force(&l.body.apply(&v));
        }
        let mut tau = SVector::zeros();
        for i in (0..N).rev() {
            tau[i] = Self::project(self.links[i].prismatic, &f[i]) + self.links[i].armature * qdd[i];
            if i > 0 {
                let up = x[i].apply_transpose_force(&f[i]);
                f[i - 1] += up;
            }
        }
        tau
    }

    /// `C(q, q̇) q̇ + g(q)`, as Pinocchio's `nonLinearEffects`.
    pub fn nonlinear_effects(&self, q: &SVector<f64, N>, qd: &SVector<f64, N>) -> SVector<f64, N> {
        self.inverse_dynamics(q, qd, &SVector::zeros())
    }

    /// `g(q)`, the torque that holds the arm still, as Pinocchio's `computeGeneralizedGravity`.
    pub fn gravity_torque(&self, q: &SVector<f64, N>) -> SVector<f64, N> {
        let x = self.transforms(q);
        let mut f = [Force::ZERO; N];
        let mut a = self.base_acceleration();
        for i in 0..N {
            a = x[i].apply_motion(&a);
            f[i] = self.links[i].body.apply(&a);
        }
        let mut tau = SVector::zeros();
        for i in (0..N).rev() {
            tau[i] = Self::project(self.links[i].prismatic, &f[i]);
            if i > 0 {
                let up = x[i].apply_transpose_force(&f[i]);
                f[i - 1] += up;
            }
        }
        tau
    }

    /// The joint-space mass matrix `M(q)` (composite rigid bodies) plus the rotor inertias on
    /// its diagonal, symmetric positive definite for a physical chain.
    ///
    /// One pass from the tip: at body `i`, `Fᵢ = Iᶜᵢ Sᵢ` joins the columns of the bodies beyond
    /// it, row `i` is `Sᵢᵀ F` over those columns, and then the composite inertia and every column
    /// move one frame towards the base together. The columns' transforms are independent of
    /// each other, so they overlap instead of waiting on one another as a column-by-column walk
    /// to the base would.
    pub fn mass_matrix(&self, q: &SVector<f64, N>) -> SMatrix<f64, N, N> {
        let x = self.transforms(q);
        let mut ic = self.links.map(|l| l.body);
        // f[k]: column k's force (k ≥ i), in body i's frame.
        let mut f = [Force::ZERO; N];
        let mut m = SMatrix::zeros();
        for i in (0..N).rev() {
            let prismatic = self.links[i].prismatic;
            f[i] = ic[i].apply_z(prismatic);
            for k in i..N {
                m[(i, k)] = Self::project(prismatic, &f[k]);
            }
            if i == 1 {
                // Body 0 needs only S₀ᵀ X₁ᵀ f of each column, not the whole force.
                let p0 = self.links[0].prismatic;
                for k in 1..N {
                    m[(0, k)] = x[1].project_transpose_force(p0, &f[k]);
                }
                ic[0] = ic[0] + ic[1].to_parent(&x[1]);
                m[(0, 0)] = Self::project(p0, &ic[0].apply_z(p0));
                break;
            }
            if i > 0 {
                ic[i - 1] = ic[i - 1] + ic[i].to_parent(&x[i]);
                for fk in &mut f[i..] {
                    *fk = x[i].apply_transpose_force(fk);
                }
            }
        }
        for i in 0..N {
            m[(i, i)] += self.links[i].armature;
            for k in i + 1..N {
                m[(k, i)] = m[(i, k)];
            }
        }
        m
    }

    /// Forward dynamics `q̈ = M⁻¹(τ − C q̇ − g)` (articulated bodies), as Pinocchio's `aba`
    /// (a joint's rotor inertia adds to its `D = Sᵀ IA S`).
    pub fn forward_dynamics(&self, q: &SVector<f64, N>, qd: &SVector<f64, N>, tau: &SVector<f64, N>) -> SVector<f64, N> {
        let x = self.transforms(q);
        let mut c = [Motion::ZERO; N];
        let mut ia: [ArticulatedInertia; N] = core::array::from_fn(|i| self.links[i].body.articulated());
        let mut pa = [Force::ZERO; N];
        let mut v = Motion::ZERO;
        for i in 0..N {
            let l = &self.links[i];
            let vj = Self::along(l.prismatic, qd[i]);
            v = x[i].apply_motion(&v) + vj;
            c[i] = v.cross_motion(&vj);
            pa[i] = v.cross_force(&l.body.apply(&v));
        }
        // U = IA S, D = Sᵀ U, u = τ − Sᵀ pA, per joint.
        let mut us = [Force::ZERO; N];
        let mut d_inv = [0.0; N];
        let mut u = [0.0; N];
        for i in (0..N).rev() {
            let prismatic = self.links[i].prismatic;
            let a = &ia[i];
            let ui = if prismatic {
                Force {
                    n: a.b.column(2).into_owned(),
                    f: a.c.column(2).into_owned(),
                }
            } else {
                Force {
                    n: a.a.column(2).into_owned(),
                    f: a.b.row(2).transpose(),
                }
            };
            let di = 1.0 / (Self::project(prismatic, &ui) + self.links[i].armature);
            u[i] = tau[i] - Self::project(prismatic, &pa[i]);
            us[i] = ui;
            d_inv[i] = di;
            if i > 0 {
                let mut art = ia[i];
                art.a -= ui.n * ui.n.transpose() * di;
                art.b -= ui.n * ui.f.transpose() * di;
                art.c -= ui.f * ui.f.transpose() * di;
                let ui_scaled = u[i] * di;
                let p = pa[i]
                    + art.apply(&c[i])
                    + Force {
                        n: ui.n * ui_scaled,
                        f: ui.f * ui_scaled,
                    };
                let up_i = art.to_parent(&x[i]);
                ia[i - 1] += up_i;
                let up_p = x[i].apply_transpose_force(&p);
                pa[i - 1] += up_p;
            }
        }
        let mut qdd = SVector::zeros();
        let mut a = self.base_acceleration();
        for i in 0..N {
            a = x[i].apply_motion(&a) + c[i];
            let ui = &us[i];
            qdd[i] = (u[i] - (ui.n.dot(&a.w) + ui.f.dot(&a.v))) * d_inv[i];
            a = a + Self::along(self.links[i].prismatic, qdd[i]);
        }
        qdd
    }

    /// Kinetic energy `½ q̇ᵀ M q̇` of the moving bodies and the rotors (J).
    pub fn kinetic_energy(&self, q: &SVector<f64, N>, qd: &SVector<f64, N>) -> f64 {
        let x = self.transforms(q);
        let mut v = Motion::ZERO;
        let mut e = 0.0;
        for i in 0..N {
            let l = &self.links[i];
            v = x[i].apply_motion(&v) + Self::along(l.prismatic, qd[i]);
            e += 0.5 * (v.dot(&l.body.apply(&v)) + l.armature * qd[i] * qd[i]);
        }
        e
    }

    /// Potential energy `−Σ m_i gᵀ c_i` of the moving bodies in the base frame (J).
    pub fn potential_energy(&self, q: &SVector<f64, N>) -> f64 {
        let x = self.transforms(q);
        let mut to_base = Transform::IDENTITY;
        let mut e = 0.0;
        for (xi, link) in x.iter().zip(&self.links) {
            to_base = xi.compose(&to_base);
            let body = &link.body;
            // World position of the body's centre of mass: r + Eᵀ c.
            let com = to_base.r + to_base.e.tr_mul(&body.com());
            e -= body.m * self.gravity.dot(&com);
        }
        e
    }
}
