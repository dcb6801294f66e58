//! Spatial algebra (Featherstone, *Rigid Body Dynamics Algorithms*, ch. 2), written once: motion
//! and force vectors, the transform between two body frames, rigid-body and articulated inertias.
//!
//! Vectors are `(angular, linear)`. A [`Transform`] `X = rot(E)·xlt(r)` takes motion vectors from
//! a parent frame to a child frame whose origin is at `r` (parent coordinates) and whose axes are
//! the rows of `E`. Everything is 3×3 blocks, so no 6×6 product is ever formed.

use nalgebra::{Matrix3, Vector3};

/// A spatial motion vector (velocity or acceleration): angular `w`, linear `v` at the origin.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Motion {
    pub w: Vector3<f64>,
    pub v: Vector3<f64>,
}

/// A spatial force vector: moment `n` about the origin, force `f`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Force {
    pub n: Vector3<f64>,
    pub f: Vector3<f64>,
}

impl Motion {
    pub const ZERO: Self = Self {
        w: Vector3::new(0.0, 0.0, 0.0),
        v: Vector3::new(0.0, 0.0, 0.0),
    };

    #[inline]
    pub fn new(w: Vector3<f64>, v: Vector3<f64>) -> Self {
        Self { w, v }
    }

    /// `self ×m m`: the derivative of motion `m` in a frame moving with `self`.
    #[inline]
    #[must_use]
    pub fn cross_motion(&self, m: &Motion) -> Motion {
        Motion {
            w: self.w.cross(&m.w),
            v: self.w.cross(&m.v) + self.v.cross(&m.w),
        }
    }

    /// `self ×f f`: the derivative of force `f` in a frame moving with `self`.
    #[inline]
    pub fn cross_force(&self, f: &Force) -> Force {
        Force {
            n: self.w.cross(&f.n) + self.v.cross(&f.f),
            f: self.w.cross(&f.f),
        }
    }

    /// The power `self · f`.
    #[inline]
    pub fn dot(&self, f: &Force) -> f64 {
        self.w.dot(&f.n) + self.v.dot(&f.f)
    }
}

impl core::ops::Add for Motion {
    type Output = Motion;
    #[inline]
    fn add(self, o: Motion) -> Motion {
        Motion {
            w: self.w + o.w,
            v: self.v + o.v,
        }
    }
}

impl Force {
    pub const ZERO: Self = Self {
        n: Vector3::new(0.0, 0.0, 0.0),
        f: Vector3::new(0.0, 0.0, 0.0),
    };
}

impl core::ops::Add for Force {
    type Output = Force;
    #[inline]
    fn add(self, o: Force) -> Force {
        Force {
            n: self.n + o.n,
            f: self.f + o.f,
        }
    }
}

impl core::ops::AddAssign for Force {
    #[inline]
    fn add_assign(&mut self, o: Force) {
        self.n += o.n;
        self.f += o.f;
    }
}

/// `X = rot(E)·xlt(r)`: parent-frame motion to child-frame motion.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transform {
    /// Rows are the child axes in parent coordinates (the transpose of the child's orientation).
    pub e: Matrix3<f64>,
    /// Child origin in parent coordinates.
    pub r: Vector3<f64>,
}

impl Transform {
    pub const IDENTITY: Self = Self {
        e: Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0),
        r: Vector3::new(0.0, 0.0, 0.0),
    };

    /// The transform to a child frame placed at `translation` with orientation `rotation`
    /// (child axes as columns, parent coordinates), as a URDF `<origin>` gives it.
    pub fn from_placement(rotation: &Matrix3<f64>, translation: &Vector3<f64>) -> Self {
        Self {
            e: rotation.transpose(),
            r: *translation,
        }
    }

    /// `X m`.
    #[inline]
    pub fn apply_motion(&self, m: &Motion) -> Motion {
        Motion {
            w: self.e * m.w,
            v: self.e * (m.v - self.r.cross(&m.w)),
        }
    }

    /// `Xᵀ f`: a child-frame force in parent coordinates.
    #[inline]
    pub fn apply_transpose_force(&self, f: &Force) -> Force {
        let fp = self.e.tr_mul(&f.f);
        Force {
            n: self.e.tr_mul(&f.n) + self.r.cross(&fp),
            f: fp,
        }
    }

    /// `Sᵀ Xᵀ f` for a joint along the parent's local z (a rotation unless `prismatic`): one
    /// component of [`Self::apply_transpose_force`].
    #[inline]
    pub fn project_transpose_force(&self, prismatic: bool, f: &Force) -> f64 {
        let e = &self.e;
        if prismatic {
            e.column(2).dot(&f.f)
        } else {
            // (Eᵀn)_z + (r × Eᵀf)_z.
            let (fx, fy) = (e.column(0).dot(&f.f), e.column(1).dot(&f.f));
            e.column(2).dot(&f.n) + self.r.x * fy - self.r.y * fx
        }
    }

    /// `self ∘ inner`: first `inner` (grandparent → parent), then `self` (parent → child).
    #[inline]
    #[must_use]
    pub fn compose(&self, inner: &Transform) -> Transform {
        Transform {
            e: self.e * inner.e,
            r: inner.r + inner.e.tr_mul(&self.r),
        }
    }
}

/// A rigid body's spatial inertia about a frame's origin: mass `m`, first moment `h = m·c`
/// and rotational inertia `i` about the origin.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RigidInertia {
    pub m: f64,
    pub h: Vector3<f64>,
    pub i: Matrix3<f64>,
}

impl RigidInertia {
    pub const ZERO: Self = Self {
        m: 0.0,
        h: Vector3::new(0.0, 0.0, 0.0),
        i: Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    };

    /// From the mass, the centre of mass `com` and the rotational inertia `i_com` about it.
    pub fn from_com(m: f64, com: &Vector3<f64>, i_com: &Matrix3<f64>) -> Self {
        let cx = com.cross_matrix();
        Self {
            m,
            h: com * m,
            // Parallel axis: I_o = I_c + m (|c|² 1 − c cᵀ) = I_c − m c× c×.
            i: i_com - cx * cx * m,
        }
    }

    /// `I m`.
    #[inline]
    pub fn apply(&self, m: &Motion) -> Force {
        Force {
            n: self.i * m.w + self.h.cross(&m.v),
            f: m.v * self.m - self.h.cross(&m.w),
        }
    }

    /// `Xᵀ I X`: this child-frame inertia expressed in the parent frame.
    #[inline]
    #[must_use]
    pub fn to_parent(&self, x: &Transform) -> RigidInertia {
        let h_rot = x.e.tr_mul(&self.h);
        let r = x.r;
        // Moving the origin by r: i' = Eᵀ i E − r×h× − h×r× − m r×r× with h = Eᵀh, which with
        // a×b× = b aᵀ − (a·b) 1 is Eᵀ i E + 2 (r·u) 1 − (r uᵀ + u rᵀ) for u = h + m r / 2.
        let u = h_rot + r * (0.5 * self.m);
        let ru = 2.0 * r.dot(&u);
        let rot = rotate_symmetric(&self.i, &x.e);
        let (d0, d1, d2) = (ru - 2.0 * r.x * u.x, ru - 2.0 * r.y * u.y, ru - 2.0 * r.z * u.z);
        let o01 = r.x * u.y + u.x * r.y;
        let o02 = r.x * u.z + u.x * r.z;
        let o12 = r.y * u.z + u.y * r.z;
        RigidInertia {
            m: self.m,
            h: h_rot + r * self.m,
            i: rot + Matrix3::new(d0, -o01, -o02, -o01, d1, -o12, -o02, -o12, d2),
        }
    }

    /// `I S` for a unit motion along the local z: the rotation (`prismatic` false) or the
    /// translation.
    #[inline]
    pub fn apply_z(&self, prismatic: bool) -> Force {
        let h = &self.h;
        if prismatic {
            // n = h × z, f = m z.
            Force {
                n: Vector3::new(h.y, -h.x, 0.0),
                f: Vector3::new(0.0, 0.0, self.m),
            }
        } else {
            // n = i z, f = −h × z.
            Force {
                n: self.i.column(2).into_owned(),
                f: Vector3::new(-h.y, h.x, 0.0),
            }
        }
    }

    /// The articulated-inertia form `[[i, h×], [h×ᵀ, m 1]]`.
    #[inline]
    pub fn articulated(&self) -> ArticulatedInertia {
        let hx = self.h.cross_matrix();
        ArticulatedInertia {
            a: self.i,
            b: hx,
            c: Matrix3::from_diagonal_element(self.m),
        }
    }

    /// Centre of mass (undefined for a massless body: the origin is returned).
    pub fn com(&self) -> Vector3<f64> {
        if self.m > 0.0 {
            self.h / self.m
        } else {
            Vector3::zeros()
        }
    }
}

impl core::ops::Add for RigidInertia {
    type Output = RigidInertia;
    #[inline]
    fn add(self, o: RigidInertia) -> RigidInertia {
        RigidInertia {
            m: self.m + o.m,
            h: self.h + o.h,
            i: self.i + o.i,
        }
    }
}

/// A symmetric 6×6 inertia `[[a, b], [bᵀ, c]]` (a and c symmetric), as the articulated-body
/// algorithm accumulates it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArticulatedInertia {
    pub a: Matrix3<f64>,
    pub b: Matrix3<f64>,
    pub c: Matrix3<f64>,
}

impl ArticulatedInertia {
    /// `I m`.
    #[inline]
    pub fn apply(&self, m: &Motion) -> Force {
        Force {
            n: self.a * m.w + self.b * m.v,
            f: self.b.tr_mul(&m.w) + self.c * m.v,
        }
    }

    /// `Xᵀ I X`: this child-frame inertia expressed in the parent frame.
    #[inline]
    #[must_use]
    pub fn to_parent(&self, x: &Transform) -> ArticulatedInertia {
        // Rotate, then shift by xlt(r): with P = r×,
        // a' = a + P bᵀ + (P bᵀ)ᵀ − P c P,  b' = b + P c,  c' = c,
        // where P c P = −P (P c)ᵀ because c is symmetric. Skew products are cross products.
        let a = rotate_symmetric(&self.a, &x.e);
        let b = x.e.tr_mul(&(self.b * x.e));
        let c = rotate_symmetric(&self.c, &x.e);
        let pc = cross_columns(&x.r, &c);
        let pbt = cross_columns(&x.r, &b.transpose());
        let pcp = cross_columns(&x.r, &pc.transpose());
        ArticulatedInertia {
            a: a + pbt + pbt.transpose() + pcp,
            b: b + pc,
            c,
        }
    }
}

/// `Eᵀ A E` for a symmetric `A` in 33 products rather than 45: with `g = A₂₂`, `A = g 1 + P + Pᵀ`
/// where `P = e₀ p₀ᵀ + e₁ p₁ᵀ` takes the first two rows of `A − g 1` (their diagonal halved), so
/// `Eᵀ A E = g 1 + Q + Qᵀ` with `Q = Eᵀe₀ (Eᵀp₀)ᵀ + Eᵀe₁ (Eᵀp₁)ᵀ` (E orthonormal).
#[inline]
fn rotate_symmetric(a: &Matrix3<f64>, e: &Matrix3<f64>) -> Matrix3<f64> {
    let g = a[(2, 2)];
    let p0 = Vector3::new(0.5 * (a[(0, 0)] - g), a[(0, 1)], a[(0, 2)]);
    let (p1y, p1z) = (0.5 * (a[(1, 1)] - g), a[(1, 2)]);
    // Eᵀp₀, Eᵀp₁ and the rows e₀ᵀE, e₁ᵀE of E.
    let w0 = e.tr_mul(&p0);
    let w1 = Vector3::new(
        e[(1, 0)] * p1y + e[(2, 0)] * p1z,
        e[(1, 1)] * p1y + e[(2, 1)] * p1z,
        e[(1, 2)] * p1y + e[(2, 2)] * p1z,
    );
    let (r0, r1) = (e.row(0), e.row(1));
    let q = |i: usize, j: usize| r0[i] * w0[j] + r1[i] * w1[j];
    let (m00, m11, m22) = (g + 2.0 * q(0, 0), g + 2.0 * q(1, 1), g + 2.0 * q(2, 2));
    let (m01, m02, m12) = (q(0, 1) + q(1, 0), q(0, 2) + q(2, 0), q(1, 2) + q(2, 1));
    Matrix3::new(m00, m01, m02, m01, m11, m12, m02, m12, m22)
}

/// `r× M`, column by column.
#[inline]
fn cross_columns(r: &Vector3<f64>, m: &Matrix3<f64>) -> Matrix3<f64> {
    Matrix3::from_columns(&[r.cross(&m.column(0)), r.cross(&m.column(1)), r.cross(&m.column(2))])
}

impl core::ops::AddAssign for ArticulatedInertia {
    #[inline]
    fn add_assign(&mut self, o: ArticulatedInertia) {
        self.a += o.a;
        self.b += o.b;
        self.c += o.c;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix6, Rotation3, Vector6};

    fn x6(x: &Transform) -> Matrix6<f64> {
        let mut m = Matrix6::zeros();
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(&x.e);
        m.fixed_view_mut::<3, 3>(3, 3).copy_from(&x.e);
        m.fixed_view_mut::<3, 3>(3, 0).copy_from(&(-x.e * x.r.cross_matrix()));
        m
    }

    fn sample() -> (Transform, RigidInertia) {
        let rot = Rotation3::from_euler_angles(0.3, -1.1, 2.0);
        let x = Transform::from_placement(rot.matrix(), &Vector3::new(0.2, -0.4, 0.7));
        let i = Matrix3::new(0.3, 0.01, -0.02, 0.01, 0.2, 0.03, -0.02, 0.03, 0.25);
        (x, RigidInertia::from_com(2.5, &Vector3::new(0.05, -0.1, 0.2), &i))
    }

    fn i6(a: &ArticulatedInertia) -> Matrix6<f64> {
        let mut m = Matrix6::zeros();
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(&a.a);
        m.fixed_view_mut::<3, 3>(0, 3).copy_from(&a.b);
        m.fixed_view_mut::<3, 3>(3, 0).copy_from(&a.b.transpose());
        m.fixed_view_mut::<3, 3>(3, 3).copy_from(&a.c);
        m
    }

    #[test]
    fn block_forms_equal_the_6x6_matrices() {
        let (x, inertia) = sample();
        let m = Motion::new(Vector3::new(0.1, -2.0, 0.5), Vector3::new(1.0, 0.3, -0.7));
        let f = Force {
            n: Vector3::new(-0.4, 0.9, 1.5),
            f: Vector3::new(2.0, -1.0, 0.25),
        };
        let mv = Vector6::new(m.w.x, m.w.y, m.w.z, m.v.x, m.v.y, m.v.z);
        let fv = Vector6::new(f.n.x, f.n.y, f.n.z, f.f.x, f.f.y, f.f.z);
        let xm = x.apply_motion(&m);
        let want = x6(&x) * mv;
        assert!((Vector6::new(xm.w.x, xm.w.y, xm.w.z, xm.v.x, xm.v.y, xm.v.z) - want).norm() < 1e-14);
        let xf = x.apply_transpose_force(&f);
        let want = x6(&x).transpose() * fv;
        assert!((Vector6::new(xf.n.x, xf.n.y, xf.n.z, xf.f.x, xf.f.y, xf.f.z) - want).norm() < 1e-14);
        // Rigid and articulated transforms agree with X^T I X.
        let big = i6(&inertia.articulated());
        let want = x6(&x).transpose() * big * x6(&x);
        assert!((i6(&inertia.to_parent(&x).articulated()) - want).norm() < 1e-13);
        assert!((i6(&inertia.articulated().to_parent(&x)) - want).norm() < 1e-13);
        // I·m agrees in both forms.
        let a = inertia.apply(&m);
        let b = inertia.articulated().apply(&m);
        assert!((a.n - b.n).norm() + (a.f - b.f).norm() < 1e-14);
        // Composition: (X2 ∘ X1) m = X2 (X1 m).
        let x2 = Transform::from_placement(Rotation3::from_euler_angles(-0.5, 0.2, 0.1).matrix(), &Vector3::new(0.0, 0.3, -0.1));
        let c = x2.compose(&x).apply_motion(&m);
        let d = x2.apply_motion(&x.apply_motion(&m));
        assert!((c.w - d.w).norm() + (c.v - d.v).norm() < 1e-14);
    }

    #[test]
    fn kinetic_energy_is_frame_independent() {
        let (x, inertia) = sample();
        let m = Motion::new(Vector3::new(0.1, -2.0, 0.5), Vector3::new(1.0, 0.3, -0.7));
        let child = x.apply_motion(&m);
        let e_child = child.dot(&inertia.apply(&child));
        let e_parent = m.dot(&inertia.to_parent(&x).apply(&m));
        assert!((e_child - e_parent).abs() < 1e-13 * e_child.abs());
    }
}
