//! The shipped arms (python/tlsmc/models) load as the chains they are, a payload acts as the
//! mass it is, and every controller keeps the 7-joint Panda tracking with bounded torque.

use core::f64::consts::PI;

use nalgebra::{SVector, Vector2, Vector3};
use tlsmc_core::disturbance::PulseTrain;
use tlsmc_core::rbd::Inertia;
use tlsmc_core::reference::Sinusoid;
use tlsmc_core::scenario::{ControllerKind, ControllerSet};
use tlsmc_core::sensor::SensorModel;
use tlsmc_core::{Arm, ArmOptions, Payload, Plant, Scenario, SimConfig, State, TwoLink, TwoLinkParams};
use tlsmc_urdf::{load, Options};

fn model_path(rel: &str) -> String {
    format!("{}/../../python/tlsmc/models/{rel}", env!("CARGO_MANIFEST_DIR"))
}

fn panda_options() -> Options {
    Options {
        tip: Some("panda_hand".into()),
        ..Options::default()
    }
}

fn panda(options: ArmOptions) -> Arm<7> {
    let path = model_path("panda/panda.urdf");
    tlsmc_urdf::arm::<7>(&load(&path, &panda_options()).unwrap(), &path, options).unwrap()
}

/// Total mass of the links whose parent joint is a descendant of `first_joint` (by the file).
fn urdf_mass_below(path: &str, first_joint: &str) -> f64 {
    let xml = std::fs::read_to_string(path).unwrap();
    let doc = roxmltree::Document::parse(&xml).unwrap();
    let joints: Vec<_> = doc.descendants().filter(|n| n.has_tag_name("joint")).collect();
    let child = |j: &roxmltree::Node| {
        j.children()
            .find(|c| c.has_tag_name("child"))
            .unwrap()
            .attribute("link")
            .unwrap()
            .to_owned()
    };
    let parent = |j: &roxmltree::Node| {
        j.children()
            .find(|c| c.has_tag_name("parent"))
            .unwrap()
            .attribute("link")
            .unwrap()
            .to_owned()
    };
    let mut below = vec![child(joints.iter().find(|j| j.attribute("name") == Some(first_joint)).unwrap())];
    let mut k = 0;
    while k < below.len() {
        let l = below[k].clone();
        below.extend(joints.iter().filter(|j| parent(j) == l).map(child));
        k += 1;
    }
    doc.descendants()
        .filter(|n| n.has_tag_name("link") && below.iter().any(|b| Some(b.as_str()) == n.attribute("name")))
        .filter_map(|l| l.descendants().find(|c| c.has_tag_name("mass")))
        .map(|m| m.attribute("value").unwrap().parse::<f64>().unwrap())
        .sum()
}

#[test]
fn the_shipped_arms_load_with_their_limits() {
    let ur5 = load(model_path("ur5/ur5.urdf"), &Options::default()).unwrap();
    assert_eq!(
        ur5.joint_names(),
        [
            "shoulder_pan_joint",
            "shoulder_lift_joint",
            "elbow_joint",
            "wrist_1_joint",
            "wrist_2_joint",
            "wrist_3_joint"
        ]
    );
    let efforts: Vec<f64> = ur5.joints.iter().map(|j| j.effort).collect();
    assert_eq!(efforts, [150.0, 150.0, 150.0, 28.0, 28.0, 28.0]);
    let iiwa = load(model_path("iiwa/iiwa.urdf"), &Options::default()).unwrap();
    assert_eq!(iiwa.len(), 7);
    assert!(iiwa.joints.iter().all(|j| j.damping == 0.5 && j.effort == 300.0));

    // The Panda's fingers branch: the tip must be given, and then their mass is kept.
    let e = load(model_path("panda/panda.urdf"), &Options::default()).unwrap_err().to_string();
    assert!(
        e.ends_with("the tree branches here (joints panda_finger_joint1, panda_finger_joint2): give `tip` to choose the chain"),
        "{e}"
    );
    let spec = load(model_path("panda/panda.urdf"), &panda_options()).unwrap();
    assert_eq!(spec.joint_names(), (1..=7).map(|i| format!("panda_joint{i}")).collect::<Vec<_>>());
    let arm = panda(ArmOptions::default());
    let want = urdf_mass_below(&model_path("panda/panda.urdf"), "panda_joint1");
    assert!((arm.model().mass() - want).abs() < 1e-12, "{} vs {want}", arm.model().mass());
    assert_eq!(arm.tau_max().as_slice(), [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0]);
    // Opening the fingers moves their mass outwards: the hand's inertia about joint 7 grows.
    let open = Options {
        locked: vec![("panda_finger_joint1".into(), 0.04)],
        ..panda_options()
    };
    let open = Arm::<7>::new(&load(model_path("panda/panda.urdf"), &open).unwrap(), ArmOptions::default()).unwrap();
    let q = SVector::<f64, 7>::from_column_slice(&HOME);
    assert!(open.mass_matrix(&q)[(6, 6)] > arm.mass_matrix(&q)[(6, 6)]);
    // Locking a chain joint makes a shorter chain.
    let six = Options {
        locked: vec![("panda_joint7".into(), 0.3)],
        ..panda_options()
    };
    assert_eq!(load(model_path("panda/panda.urdf"), &six).unwrap().len(), 6);
}

#[test]
fn a_point_payload_at_the_tool_is_added_mass() {
    // On the paper's arm the tool frame sits where m2 is, so a payload m_p there is TwoLink
    // with m2 + m_p.
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/two_link.urdf");
    let tool = Options {
        tip: Some("tool".into()),
        ..Options::default()
    };
    let spec = load(path, &tool).unwrap();
    let arm = Arm::<2>::new(
        &spec,
        ArmOptions {
            gravity: Vector3::new(0.0, -9.81, 0.0),
            payload: Some(Payload {
                inertia: Inertia::point(2.0, Vector3::zeros()),
                t_on: 1.0,
            }),
            ..ArmOptions::default()
        },
    )
    .unwrap();
    let heavy = TwoLink::new(TwoLinkParams {
        m2: 7.0,
        ..TwoLinkParams::default()
    })
    .unwrap();
    let (q, w, tau) = (Vector2::new(0.4, -1.1), Vector2::new(0.7, 0.2), Vector2::new(20.0, 3.0));
    let z = Vector2::zeros();
    let got = arm.acceleration_at(1.0, &q, &w, &tau, &z);
    let want = heavy.acceleration(&q, &w, &tau, &z);
    assert!((got - want).norm() < 1e-12 * want.norm());
    // Before t_on the arm is unloaded; rk4 switches at the step whose midpoint passes t_on.
    let light = TwoLink::default().acceleration(&q, &w, &tau, &z);
    assert!((arm.acceleration(&q, &w, &tau, &z) - light).norm() < 1e-12 * light.norm());
    let x = State::new(q, w);
    let h = 2e-4;
    let step = |plant: &dyn Fn(&State<2>, f64) -> State<2>, t| plant(&x, t);
    let ours = |x: &State<2>, t: f64| arm.rk4(x, &tau, &mut |_| z, t, h);
    let light = |x: &State<2>, t: f64| TwoLink::default().rk4(x, &tau, &mut |_| z, t, h);
    let loaded = |x: &State<2>, t: f64| heavy.rk4(x, &tau, &mut |_| z, t, h);
    let diff = |a: State<2>, b: State<2>| (a.theta - b.theta).amax().max((a.theta_dot - b.theta_dot).amax());
    assert!(diff(step(&ours, 1.0 - 0.6 * h), step(&light, 1.0 - 0.6 * h)) < 1e-14);
    assert!(diff(step(&ours, 1.0 - 0.4 * h), step(&loaded, 1.0 - 0.4 * h)) < 1e-14);
}

/// The Panda's ready pose (inside every joint's limits).
const HOME: [f64; 7] = [0.0, -PI / 4.0, 0.0, -3.0 * PI / 4.0, 0.0, PI / 2.0, PI / 4.0];

/// A joint-space tracking run on the Panda: every joint swings 0.3 rad about `HOME` at
/// 0.25 Hz (joint i phase-shifted by i·π/7), from rest at `HOME`; 1 kHz, 5 RK4 substeps, 10 s;
/// torque limits = the URDF effort limits.
///
/// Gains, a first honest choice (equal tuning comes later):
/// - the three TDE controllers keep Table 2's gains (acceleration units, so they carry over)
///   with `M̄` = [`Arm::nominal_inertia`] at `HOME` (MLTDE starts its learned inertia there);
/// - PPPD keeps Table 2's funnel (`ρ0`, `ρ∞`, `γ`, `κ`); its gains are torques, so they are set
///   per joint from `M_ii` of `M(HOME)` by the rule the built-in arm scenarios use
///   (`tlsmc.scenarios.arm_pppd_gains`, docs/results.md): a critically damped PD at
///   ω = 40 rad/s (`kp = M_ii ω²`, `kv = 2 M_ii ω`) and the funnel gain `kε = M_ii (ω_ε ρ∞)²/4`
///   with ω_ε = 200 rad/s, which makes the funnel term's stiffness `4 kε/ρ∞²` near the final
///   bound `M_ii ω_ε²`, well inside the 1 kHz loop. (Table 2's values, set for the paper's 2-DOF
///   arm, let the Panda's wrists oscillate with a growing amplitude; a stiffer funnel term goes
///   unstable at 1 kHz on these lightly damped joints: both measured.)
fn panda_track(arm: &Arm<7>) -> Scenario<7, Arm<7>> {
    let home = SVector::<f64, 7>::from_column_slice(&HOME);
    let diag = arm.mass_matrix(&home).diagonal();
    let m_bar = arm.nominal_inertia(&home);
    let tau_max = arm.tau_max();
    let mut c = ControllerSet::<7>::default().with_loop(1e-3, tau_max);
    c.proposed.m_bar = m_bar;
    c.rltde.m_bar = m_bar;
    c.mltde.m_bar_min = m_bar;
    let (w, w_eps) = (40.0, 200.0);
    c.pppd.kp = diag * (w * w);
    c.pppd.kv = diag * (2.0 * w);
    c.pppd.k_eps = diag.component_mul(&c.pppd.rho_inf.map(|r| (w_eps * r).powi(2) / 4.0));
    Scenario {
        name: "panda-track".into(),
        plant: *arm,
        reference: Sinusoid::new(
            SVector::repeat(0.3),
            SVector::repeat(0.5 * PI),
            SVector::from_fn(|i, _| i as f64 * PI / 7.0),
            home - SVector::from_fn(|i, _| 0.3 * (i as f64 * PI / 7.0).sin()),
        )
        .unwrap()
        .into(),
        disturbance: PulseTrain::none(),
        config: SimConfig {
            ts: 1e-3,
            substeps: 5,
            duration: 10.0,
            tau_max,
            initial: State::new(home, SVector::zeros()),
            sensor: SensorModel::Ideal,
            imperfections: tlsmc_core::sensor::Imperfections::default(),
        },
        controllers: c,
    }
}

#[test]
fn nominal_inertia_keeps_tde_stable_on_the_panda() {
    let arm = panda(ArmOptions::default());
    let home = SVector::<f64, 7>::from_column_slice(&HOME);
    let m = arm.mass_matrix(&home);
    let m_bar = arm.nominal_inertia(&home);
    let ev = (m.try_inverse().unwrap() * nalgebra::SMatrix::<f64, 7, 7>::from_diagonal(&m_bar)).complex_eigenvalues();
    let (lo, hi) = ev.iter().fold((f64::INFINITY, 0.0f64), |(l, h), c| (l.min(c.re), h.max(c.re)));
    assert!(lo > 0.0 && (hi - 1.0).abs() < 1e-9, "eigenvalues of M⁻¹M̄ in [{lo}, {hi}]");
    // The coupling is real: the plain diagonal would put an eigenvalue near 3.9.
    assert!(m_bar[0] < 0.3 * m[(0, 0)]);
}

#[test]
fn every_controller_keeps_the_panda_tracking() {
    let s = panda_track(&panda(ArmOptions::default()));
    for kind in ControllerKind::ALL {
        let rec = s.run(kind).unwrap_or_else(|e| panic!("{}: {}", kind.name(), e.error));
        assert_eq!(rec.len(), 10_000);
        let m = rec.metrics((5.0, 10.0)).unwrap();
        println!(
            "{}: MA {:.4?} deg, RMS {:.4?} deg",
            kind.name(),
            m.ma_deg.as_slice(),
            m.rms_deg.as_slice()
        );
        // From 1 s on every joint stays within 0.01 rad (0.57°) of the reference.
        let late = rec.e[1000..].iter().flat_map(|v| v.iter()).fold(0.0, |a: f64, v| a.max(v.abs()));
        assert!(late < 0.01, "{}: |e| reached {late} rad after 1 s", kind.name());
        // Bounded torque: within the effort limits (the controllers clamp) and not riding them.
        for j in 0..7 {
            let at_limit = rec.tau.iter().filter(|t| t[j].abs() >= s.config.tau_max[j] - 1e-9).count();
            assert!(rec.tau.iter().all(|t| t[j].abs() <= s.config.tau_max[j]));
            assert!(at_limit < 100, "{} joint {j}: {at_limit} samples at the limit", kind.name());
        }
    }
}
