//! The rigid-body algorithms against each other and against physics: RNEA = CRBA·q̈ + nle,
//! ABA = M⁻¹(τ − nle), M symmetric positive definite, energy balance, frame independence.

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};
use proptest::prelude::*;
use tlsmc_core::rbd::{ChainSpec, Inertia, JointKind, JointSpec, Model, Placement};

/// A 7-joint chain with skewed axes, offsets and full inertias, one joint prismatic: nothing
/// axis-aligned for the algorithms to lean on.
fn chain7(prismatic: bool) -> ChainSpec {
    let mut joints = Vec::new();
    for i in 0..7 {
        let f = f64::from(i);
        let axis = Vector3::new((0.3 * f).sin(), (0.7 * f + 1.0).cos(), 1.0 + 0.1 * f);
        let placement = Placement::from_xyz_rpy([0.05 * f, -0.02, 0.12 + 0.01 * f], [0.4 * f, -0.3, 0.2 * f - 0.5]);
        let i_com = Matrix3::new(0.05, 0.004, -0.002, 0.004, 0.04, 0.003, -0.002, 0.003, 0.03) * (1.0 + 0.2 * f);
        let body = Inertia {
            mass: 3.0 - 0.3 * f,
            com: Vector3::new(0.01 * f, 0.03, -0.02 * f),
            inertia: i_com,
        };
        let mut j = JointSpec::revolute(format!("j{i}"), axis, placement, body);
        if prismatic && i == 3 {
            j.kind = JointKind::Prismatic;
        }
        joints.push(j);
    }
    ChainSpec {
        joints,
        tip: Placement::from_xyz_rpy([0.0, 0.0, 0.1], [0.0, 0.0, 0.0]),
    }
}

fn model7(prismatic: bool) -> Model<7> {
    Model::new(&chain7(prismatic), Vector3::new(0.3, -0.2, -9.81)).unwrap()
}

/// Rotor inertias of the size of an FR3's (franky-sim's MJCF: 0.195 and 0.074 kg·m²), one joint
/// without: larger than several of the bodies' own inertias about their axes.
const ARMATURE: [f64; 7] = [0.195, 0.195, 0.0, 0.195, 0.074, 0.074, 0.074];

fn chain7_armature(prismatic: bool) -> ChainSpec {
    let mut spec = chain7(prismatic);
    for (j, a) in spec.joints.iter_mut().zip(ARMATURE) {
        j.armature = a;
    }
    spec
}

/// [`model7`], with [`ARMATURE`] where `armature` says so.
fn model7x(prismatic: bool, armature: bool) -> Model<7> {
    let spec = if armature { chain7_armature(prismatic) } else { chain7(prismatic) };
    Model::new(&spec, Vector3::new(0.3, -0.2, -9.81)).unwrap()
}

fn vec7() -> impl Strategy<Value = SVector<f64, 7>> {
    proptest::array::uniform7(-3.0..3.0f64).prop_map(SVector::from)
}

fn rel(a: &SVector<f64, 7>, b: &SVector<f64, 7>) -> f64 {
    (a - b).norm() / (1.0 + b.norm())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn rnea_is_crba_times_qdd_plus_nle(q in vec7(), qd in vec7(), qdd in vec7(), p in any::<bool>(), a in any::<bool>()) {
        let m = model7x(p, a);
        let tau = m.inverse_dynamics(&q, &qd, &qdd);
        let want = m.mass_matrix(&q) * qdd + m.nonlinear_effects(&q, &qd);
        prop_assert!(rel(&tau, &want) < 1e-12, "{tau} vs {want}");
        // Gravity alone is RNEA at rest.
        prop_assert!(rel(&m.gravity_torque(&q), &m.inverse_dynamics(&q, &SVector::zeros(), &SVector::zeros())) < 1e-13);
    }

    #[test]
    fn aba_inverts_rnea(q in vec7(), qd in vec7(), tau in vec7(), p in any::<bool>(), a in any::<bool>()) {
        let m = model7x(p, a);
        let qdd = m.forward_dynamics(&q, &qd, &tau);
        let mm = m.mass_matrix(&q);
        let want = mm.cholesky().unwrap().solve(&(tau - m.nonlinear_effects(&q, &qd)));
        prop_assert!(rel(&qdd, &want) < 1e-10, "{qdd} vs {want}");
        prop_assert!(rel(&m.inverse_dynamics(&q, &qd, &qdd), &tau) < 1e-11);
    }

    #[test]
    fn mass_matrix_is_symmetric_positive_definite_and_gives_kinetic_energy(q in vec7(), qd in vec7(), p in any::<bool>(), a in any::<bool>()) {
        let m = model7x(p, a);
        let mm: SMatrix<f64, 7, 7> = m.mass_matrix(&q);
        prop_assert!((mm - mm.transpose()).amax() == 0.0);
        prop_assert!(mm.symmetric_eigenvalues().min() > 0.0);
        let e = 0.5 * (qd.transpose() * mm * qd)[0];
        prop_assert!((e - m.kinetic_energy(&q, &qd)).abs() < 1e-12 * (1.0 + e));
    }

    /// Rotor inertia is on the mass matrix's diagonal only, and moves neither gravity nor the
    /// velocity terms (it spins about a fixed axis of its own body).
    #[test]
    fn armature_adds_to_the_diagonal_only(q in vec7(), qd in vec7(), p in any::<bool>()) {
        let (plain, rotors) = (model7x(p, false), model7x(p, true));
        let diff = rotors.mass_matrix(&q) - plain.mass_matrix(&q);
        let want = SMatrix::<f64, 7, 7>::from_diagonal(&SVector::from(ARMATURE));
        prop_assert!((diff - want).amax() < 1e-14, "{diff}");
        prop_assert!(rotors.nonlinear_effects(&q, &qd) == plain.nonlinear_effects(&q, &qd));
        prop_assert!(rotors.gravity_torque(&q) == plain.gravity_torque(&q));
        prop_assert!(rotors.armature() == SVector::from(ARMATURE));
    }

    #[test]
    fn gravity_is_the_gradient_of_potential_energy(q in vec7(), p in any::<bool>()) {
        let m = model7(p);
        let g = m.gravity_torque(&q);
        for i in 0..7 {
            let h = 1e-6;
            let mut up = q;
            up[i] += h;
            let mut dn = q;
            dn[i] -= h;
            let num = (m.potential_energy(&up) - m.potential_energy(&dn)) / (2.0 * h);
            prop_assert!((num - g[i]).abs() < 1e-7 * (1.0 + g[i].abs()), "joint {i}: {num} vs {}", g[i]);
        }
    }
}

/// Without friction or input, energy is conserved: dE/dt = q̇ᵀ(τ − nle) − q̇ᵀ … = q̇ᵀτ = 0.
#[test]
fn free_motion_conserves_energy() {
    for m in [model7x(true, false), model7x(true, true)] {
        conserves_energy(&m);
    }
}

fn conserves_energy(m: &Model<7>) {
    let mut q = SVector::<f64, 7>::from_fn(|i, _| 0.3 * (i as f64) - 1.0);
    let mut qd = SVector::<f64, 7>::from_fn(|i, _| 0.5 - 0.2 * (i as f64));
    let energy = |q: &SVector<f64, 7>, qd: &SVector<f64, 7>| m.kinetic_energy(q, qd) + m.potential_energy(q);
    let e0 = energy(&q, &qd);
    let h = 1e-4;
    let f = |q: &SVector<f64, 7>, qd: &SVector<f64, 7>| m.forward_dynamics(q, qd, &SVector::zeros());
    for _ in 0..10_000 {
        let k1 = (qd, f(&q, &qd));
        let k2 = (qd + k1.1 * (h / 2.0), f(&(q + k1.0 * (h / 2.0)), &(qd + k1.1 * (h / 2.0))));
        let k3 = (qd + k2.1 * (h / 2.0), f(&(q + k2.0 * (h / 2.0)), &(qd + k2.1 * (h / 2.0))));
        let k4 = (qd + k3.1 * h, f(&(q + k3.0 * h), &(qd + k3.1 * h)));
        q += (k1.0 + k2.0 * 2.0 + k3.0 * 2.0 + k4.0) * (h / 6.0);
        qd += (k1.1 + k2.1 * 2.0 + k3.1 * 2.0 + k4.1) * (h / 6.0);
    }
    let e1 = energy(&q, &qd);
    assert!((e1 - e0).abs() < 1e-6 * (1.0 + e0.abs()), "E {e0} → {e1}");
}

/// Where the joint frames are placed must not change the joint-space dynamics: a spec whose
/// joint frames are turned about the axis (and the bodies with them) gives the same M and τ.
#[test]
fn joint_frame_choice_does_not_matter() {
    let spec = chain7(false);
    let mut turned = spec.clone();
    let mut prev = Placement::IDENTITY;
    for j in &mut turned.joints {
        let turn = Placement::new(
            *nalgebra::Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(j.axis), 0.7).matrix(),
            Vector3::zeros(),
        );
        // New frame = old frame ∘ turn; the next placement and this body re-expressed in it.
        j.placement = Placement::new(prev.rotation.transpose(), Vector3::zeros())
            .then(&j.placement)
            .then(&turn);
        let inv = Placement::new(turn.rotation.transpose(), Vector3::zeros());
        j.body = j.body.placed(&inv);
        j.axis = turn.rotation.transpose() * j.axis;
        prev = turn;
    }
    let a = Model::<7>::new(&spec, Vector3::new(0.0, 0.0, -9.81)).unwrap();
    let b = Model::<7>::new(&turned, Vector3::new(0.0, 0.0, -9.81)).unwrap();
    let q = SVector::<f64, 7>::from_fn(|i, _| 0.4 * (i as f64) - 1.2);
    let qd = SVector::<f64, 7>::from_fn(|i, _| 0.1 * (i as f64));
    assert!((a.mass_matrix(&q) - b.mass_matrix(&q)).amax() < 1e-13);
    assert!((a.nonlinear_effects(&q, &qd) - b.nonlinear_effects(&q, &qd)).amax() < 1e-12);
}

#[test]
fn bad_specs_are_named() {
    let spec = chain7(false);
    let err = |s: &ChainSpec| Model::<7>::new(s, Vector3::new(0.0, 0.0, -9.81)).unwrap_err().to_string();
    assert_eq!(
        Model::<6>::new(&spec, Vector3::zeros()).unwrap_err().to_string(),
        "model has 7 moving joints but this arm is built for N = 6: the joint count must equal N"
    );
    let mut s = spec.clone();
    s.joints[2].body.mass = -1.0;
    assert_eq!(err(&s), "model joint 2: `body.mass` = -1: must be finite and ≥ 0");
    let mut s = spec.clone();
    s.joints[4].body.inertia[(0, 1)] += 1e-3;
    assert!(err(&s).starts_with("model joint 4: `body.inertia`") && err(&s).ends_with("must be symmetric"));
    let mut s = spec.clone();
    s.joints[1].body.inertia = Matrix3::from_diagonal(&Vector3::new(0.1, -0.01, 0.1));
    assert!(err(&s).ends_with("must be positive semi-definite"), "{}", err(&s));
    let mut s = spec.clone();
    s.joints[6].body = Inertia::point(1.0, Vector3::zeros());
    s.joints[6].axis = Vector3::z();
    assert!(err(&s).starts_with("model joint 6: `mass matrix pivot` = "), "{}", err(&s));
    let mut s = spec.clone();
    s.joints[0].axis = Vector3::zeros();
    assert_eq!(err(&s), "model joint 0: `axis` = 0: must be finite and non-zero");
    let mut s = spec.clone();
    s.joints[3].armature = -0.1;
    assert_eq!(err(&s), "model joint 3: `armature` = -0.1: must be finite and ≥ 0");
    s.joints[3].armature = f64::NAN;
    assert_eq!(err(&s), "model joint 3: `armature` = NaN: must be finite and ≥ 0");
    let mut s = spec.clone();
    s.joints[6].placement.rotation *= 2.0;
    assert!(err(&s).contains("`placement.rotation`"), "{}", err(&s));
}
