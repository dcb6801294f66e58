//! criterion benches of the hot paths: one controller step (2 joints and 1 joint), one RK4 plant
//! step, and a whole `sim1` run. Goals and measured figures live in BENCHMARKS.md.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::{SVector, Vector1, Vector2};
use tlsmc_core::plant::rk4_step;
use tlsmc_core::scenario::{experiment, sim1, ControllerKind};
use tlsmc_core::{Controller, Measurement, Plant, Reference, Scenario, State};

/// Inputs recorded along a real closed-loop run, so each step sees realistic errors.
fn inputs<const N: usize, P: Plant<N>>(s: &Scenario<N, P>) -> Vec<(f64, Measurement<N>, Reference<N>)> {
    let rec = s.run(ControllerKind::Proposed).expect("scenario runs");
    (0..rec.len())
        .map(|k| {
            let y = Measurement {
                theta: rec.theta_measured[k],
                theta_dot: rec.theta_dot_measured[k],
            };
            let r = tlsmc_core::reference::Trajectory::at(&s.reference, rec.t[k]);
            (rec.t[k], y, r)
        })
        .collect()
}

fn bench_steps<const N: usize, P: Plant<N>>(c: &mut Criterion, s: &Scenario<N, P>, joints: &str) {
    let data = inputs(s);
    let mut group = c.benchmark_group(format!("step/{joints}"));
    for kind in ControllerKind::ALL {
        let mut ctrl = s.controllers.build(kind).unwrap();
        let mut k = 0;
        group.bench_function(kind.name(), |b| {
            b.iter(|| {
                if k == data.len() {
                    k = 0;
                    ctrl.reset();
                }
                let (t, y, r) = &data[k];
                k += 1;
                black_box(ctrl.step(black_box(*t), black_box(y), black_box(r)).unwrap())
            });
        });
    }
    group.finish();
}

fn controller_steps(c: &mut Criterion) {
    bench_steps(c, &sim1(), "2dof");
    bench_steps(c, &experiment(), "1dof");
    // The concrete type, without the enum dispatch, for the headline figure.
    let s = sim1();
    let data = inputs(&s);
    let mut p = tlsmc_core::Proposed::<2>::new(s.controllers.proposed).unwrap();
    let mut k = 0;
    c.bench_function("step/2dof/Proposed (concrete type)", |b| {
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
}

fn plant_steps(c: &mut Criterion) {
    let s = sim1();
    let x = State::new(Vector2::new(0.1, 0.4), Vector2::new(0.3, -0.2));
    c.bench_function("rk4/2dof (one h = Ts/5 step)", |b| {
        b.iter(|| {
            black_box(rk4_step(
                &s.plant,
                black_box(&x),
                black_box(&Vector2::new(20.0, 5.0)),
                &mut |_| SVector::zeros(),
                0.0,
                2e-4,
            ))
        });
    });
    let e = experiment();
    let y = State::new(Vector1::new(0.1), Vector1::new(0.3));
    c.bench_function("rk4/1dof (one h = Ts/5 step)", |b| {
        b.iter(|| {
            black_box(rk4_step(
                &e.plant,
                black_box(&y),
                black_box(&Vector1::new(2.0)),
                &mut |_| SVector::zeros(),
                0.0,
                2e-4,
            ))
        });
    });
}

fn whole_runs(c: &mut Criterion) {
    let s = sim1();
    let mut group = c.benchmark_group("sim1 (10,000 samples × 5 RK4 substeps)");
    group.sample_size(20);
    for kind in ControllerKind::ALL {
        group.bench_function(kind.name(), |b| b.iter(|| black_box(s.run(kind).unwrap())));
    }
    group.finish();
}

criterion_group!(benches, controller_steps, plant_steps, whole_runs);
criterion_main!(benches);
