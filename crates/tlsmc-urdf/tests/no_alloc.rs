//! A 7-joint arm's hot path never touches the heap: a counting global allocator watches every
//! controller's step with the Panda's `advance` (5 RK4 substeps, payload switched on mid-way)
//! and the rigid-body functions. A positive control shows it counts.

use nalgebra::{SVector, Vector3};
use tlsmc_core::rbd::Inertia;
use tlsmc_core::reference::{Sinusoid, Trajectory};
use tlsmc_core::scenario::{ControllerKind, ControllerSet};
use tlsmc_core::{Arm, ArmOptions, Controller, Measurement, Payload, Plant, State};

#[path = "../../tlsmc-core/tests/common/counting.rs"]
mod counting;
use counting::allocations_during;

#[test]
fn the_counter_counts() {
    let n = allocations_during(|| drop(std::hint::black_box(vec![1u8; 8])));
    assert_eq!(n, 1);
}

const HOME: [f64; 7] = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785];

#[test]
fn seven_joint_steps_and_advance_do_not_allocate() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../python/tlsmc/models/panda/panda.urdf");
    let options = tlsmc_urdf::Options {
        tip: Some("panda_hand".into()),
        ..tlsmc_urdf::Options::default()
    };
    let spec = tlsmc_urdf::load(path, &options).unwrap();
    let payload = Payload {
        inertia: Inertia::point(2.5, Vector3::new(0.0, 0.0, 0.1)),
        t_on: 1.0,
    };
    let arm = Arm::<7>::new(
        &spec,
        ArmOptions {
            payload: Some(payload),
            ..ArmOptions::default()
        },
    )
    .unwrap();
    let home = SVector::<f64, 7>::from_column_slice(&HOME);
    let m_bar = arm.nominal_inertia(&home);
    let mut set = ControllerSet::<7>::default().with_loop(1e-3, arm.tau_max());
    set.proposed.m_bar = m_bar;
    set.rltde.m_bar = m_bar;
    set.mltde.m_bar_min = m_bar;
    let reference = Sinusoid::new(SVector::repeat(0.2), SVector::repeat(1.5), SVector::zeros(), home).unwrap();
    for kind in ControllerKind::ALL {
        let mut c = set.build(kind).unwrap();
        let mut x = State::new(home, SVector::zeros());
        let n = allocations_during(|| {
            for k in 0..2000u32 {
                let t = f64::from(k) * 1e-3;
                let y = Measurement {
                    theta: x.theta,
                    theta_dot: x.theta_dot,
                };
                let tau = c.step(t, &y, &reference.at(t)).unwrap();
                std::hint::black_box(c.telemetry());
                x = arm.advance(&x, &tau, &mut |_| SVector::zeros(), t, 2e-4, 5);
            }
        });
        assert_eq!(n, 0, "{}: {n} allocations in 2,000 steps of a 7-joint arm", kind.name());
        assert!(x.is_finite());
    }
    let q = home;
    let n = allocations_during(|| {
        for _ in 0..1000 {
            std::hint::black_box(arm.mass_matrix(&q));
            std::hint::black_box(arm.nonlinear_effects(&q, &q));
            std::hint::black_box(arm.gravity_torque(&q));
            std::hint::black_box(arm.inverse_dynamics(&q, &q, &q));
            std::hint::black_box(arm.forward_dynamics(&q, &q, &q));
            std::hint::black_box(arm.acceleration(&q, &q, &q, &q));
        }
    });
    assert_eq!(n, 0);
}
