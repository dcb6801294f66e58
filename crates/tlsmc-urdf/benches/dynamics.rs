//! criterion benches of the rigid-body algorithms on the shipped arms (UR5: 6 joints, Panda and
//! iiwa: 7), one Proposed step with 7 joints, one plant interval and a whole 10 s Panda run.
//! Goals and measured figures live in BENCHMARKS.md.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::SVector;
use tlsmc_core::disturbance::PulseTrain;
use tlsmc_core::rbd::Model;
use tlsmc_core::reference::{Sinusoid, Trajectory};
use tlsmc_core::scenario::{ControllerKind, ControllerSet};
use tlsmc_core::sensor::SensorModel;
use tlsmc_core::{Arm, ArmOptions, Controller, Measurement, Plant, Proposed, Scenario, SimConfig, State};

fn spec(rel: &str, tip: Option<&str>) -> tlsmc_core::rbd::ChainSpec {
    let path = format!("{}/../../python/tlsmc/models/{rel}", env!("CARGO_MANIFEST_DIR"));
    let options = tlsmc_urdf::Options {
        tip: tip.map(str::to_owned),
        ..tlsmc_urdf::Options::default()
    };
    tlsmc_urdf::load(path, &options).expect("shipped model loads")
}

/// 64 pseudo-random states (q, q̇, q̈ or τ) so no call sees the same input twice in a row.
fn states<const N: usize>() -> Vec<[SVector<f64, N>; 3]> {
    let mut rng = tlsmc_core::disturbance::SplitMix64(7);
    (0..64)
        .map(|_| core::array::from_fn(|_| SVector::from_fn(|_, _| 6.0 * rng.uniform() - 3.0)))
        .collect()
}

fn bench_arm<const N: usize>(c: &mut Criterion, name: &str, model: &Model<N>) {
    let xs = states::<N>();
    let mut group = c.benchmark_group(format!("rbd/{name}"));
    let mut k = 0;
    let mut next = || {
        k = (k + 1) % xs.len();
        &xs[k]
    };
    group.bench_function("inverse dynamics (RNEA)", |b| {
        b.iter(|| {
            let [q, qd, qdd] = next();
            black_box(model.inverse_dynamics(black_box(q), black_box(qd), black_box(qdd)))
        });
    });
    group.bench_function("mass matrix (CRBA)", |b| {
        b.iter(|| black_box(model.mass_matrix(black_box(&next()[0]))));
    });
    group.bench_function("forward dynamics (ABA)", |b| {
        b.iter(|| {
            let [q, qd, tau] = next();
            black_box(model.forward_dynamics(black_box(q), black_box(qd), black_box(tau)))
        });
    });
    group.bench_function("nonlinear effects", |b| {
        b.iter(|| {
            let [q, qd, _] = next();
            black_box(model.nonlinear_effects(black_box(q), black_box(qd)))
        });
    });
    group.finish();
}

fn rigid_body(c: &mut Criterion) {
    let g = nalgebra::Vector3::new(0.0, 0.0, -9.81);
    bench_arm(c, "ur5", &Model::<6>::new(&spec("ur5/ur5.urdf", None), g).unwrap());
    bench_arm(
        c,
        "panda",
        &Model::<7>::new(&spec("panda/panda.urdf", Some("panda_hand")), g).unwrap(),
    );
    bench_arm(c, "iiwa", &Model::<7>::new(&spec("iiwa/iiwa.urdf", None), g).unwrap());
}

const HOME: [f64; 7] = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785];

fn panda_track() -> Scenario<7, Arm<7>> {
    let arm = Arm::<7>::new(&spec("panda/panda.urdf", Some("panda_hand")), ArmOptions::default()).unwrap();
    let home = SVector::<f64, 7>::from_column_slice(&HOME);
    let m_bar = arm.nominal_inertia(&home);
    let mut controllers = ControllerSet::<7>::default().with_loop(1e-3, arm.tau_max());
    controllers.proposed.m_bar = m_bar;
    controllers.rltde.m_bar = m_bar;
    controllers.mltde.m_bar_min = m_bar;
    Scenario {
        name: "panda-track (bench)".into(),
        plant: arm,
        reference: Sinusoid::new(
            SVector::repeat(0.3),
            SVector::repeat(0.5 * core::f64::consts::PI),
            SVector::zeros(),
            home,
        )
        .unwrap()
        .into(),
        disturbance: PulseTrain::none(),
        config: SimConfig {
            ts: 1e-3,
            substeps: 5,
            duration: 10.0,
            tau_max: arm.tau_max(),
            initial: State::new(home, SVector::zeros()),
            sensor: SensorModel::Ideal,
            imperfections: tlsmc_core::sensor::Imperfections::default(),
        },
        controllers,
    }
}

fn closed_loop(c: &mut Criterion) {
    let s = panda_track();
    let rec = s.run(ControllerKind::Proposed).expect("panda run");
    let data: Vec<_> = (0..rec.len())
        .map(|k| {
            let y = Measurement {
                theta: rec.theta_measured[k],
                theta_dot: rec.theta_dot_measured[k],
            };
            (rec.t[k], y, s.reference.at(rec.t[k]))
        })
        .collect();
    let mut p = Proposed::<7>::new(s.controllers.proposed).unwrap();
    let mut k = 0;
    c.bench_function("step/7dof/Proposed (concrete type)", |b| {
        b.iter(|| {
            if k == data.len() {
                k = 0;
                p.reset();
            }
            let (t, y, r) = &data[k];
            k += 1;
            black_box(p.step(*t, y, r).unwrap())
        });
    });
    let x = State::new(rec.theta[5000], rec.theta_dot[5000]);
    let tau = rec.tau[5000];
    c.bench_function("plant/panda advance (one 1 ms sample, 5 RK4 substeps)", |b| {
        b.iter(|| {
            black_box(
                s.plant
                    .advance(black_box(&x), black_box(&tau), &mut |_| SVector::zeros(), 5.0, 2e-4, 5),
            )
        });
    });
    let mut group = c.benchmark_group("sim/panda-track 10 s");
    group.sample_size(10);
    group.bench_function("Proposed", |b| b.iter(|| black_box(s.run(ControllerKind::Proposed).unwrap())));
    group.finish();
}

criterion_group!(benches, rigid_body, closed_loop);
criterion_main!(benches);
