//! criterion benches of the hot paths: one controller step (1, 2 and 7 joints), one RK4 plant
//! step, and a whole `sim1` run. Goals and measured figures live in BENCHMARKS.md.
//!
//! `TLSMC_BENCH_CLOCK=cpu` measures the bench thread's CPU time instead of the wall clock: on a
//! shared machine the wall clock also counts the time other processes held the core.

use std::hint::black_box;

use criterion::measurement::{Measurement as Clock, ValueFormatter, WallTime};
use criterion::{Criterion, Throughput};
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

/// The thread's CPU time (`CLOCK_THREAD_CPUTIME_ID`), in ns.
struct ThreadCpu;

fn thread_cpu_ns() -> u64 {
    let t = nix::time::clock_gettime(nix::time::ClockId::CLOCK_THREAD_CPUTIME_ID).expect("thread CPU clock");
    t.tv_sec() as u64 * 1_000_000_000 + t.tv_nsec() as u64
}

impl Clock for ThreadCpu {
    type Intermediate = u64;
    type Value = u64;
    fn start(&self) -> u64 {
        thread_cpu_ns()
    }
    fn end(&self, i: u64) -> u64 {
        thread_cpu_ns() - i
    }
    fn add(&self, a: &u64, b: &u64) -> u64 {
        a + b
    }
    fn zero(&self) -> u64 {
        0
    }
    fn to_f64(&self, v: &u64) -> f64 {
        *v as f64
    }
    fn formatter(&self) -> &dyn ValueFormatter {
        &CpuNs
    }
}

/// Nanoseconds, scaled as criterion scales wall time (`cpu` marks the clock).
struct CpuNs;

impl ValueFormatter for CpuNs {
    fn scale_values(&self, typical: f64, values: &mut [f64]) -> &'static str {
        let (factor, unit) = match typical {
            t if t < 1e3 => (1.0, "ns cpu"),
            t if t < 1e6 => (1e-3, "µs cpu"),
            t if t < 1e9 => (1e-6, "ms cpu"),
            _ => (1e-9, "s cpu"),
        };
        for v in values {
            *v *= factor;
        }
        unit
    }
    fn scale_throughputs(&self, _typical: f64, _throughput: &Throughput, _values: &mut [f64]) -> &'static str {
        "(no throughput)"
    }
    fn scale_for_machines(&self, _values: &mut [f64]) -> &'static str {
        "ns"
    }
}

/// Seven joints from sim1's recorded inputs: joint `i` follows joint `i % 2` of the real run,
/// scaled by `1 + i/10` so that no two joints see the same numbers.
fn inputs7(s: &Scenario<2, tlsmc_core::TwoLink>) -> Vec<(f64, Measurement<7>, Reference<7>)> {
    let widen = |v: &SVector<f64, 2>| SVector::<f64, 7>::from_fn(|i, _| v[i % 2] * (1.0 + 0.1 * i as f64));
    inputs(s)
        .iter()
        .map(|(t, y, r)| {
            let y7 = Measurement {
                theta: widen(&y.theta),
                theta_dot: widen(&y.theta_dot),
            };
            let r7 = Reference {
                theta: widen(&r.theta),
                theta_dot: widen(&r.theta_dot),
                theta_ddot: widen(&r.theta_ddot),
            };
            (*t, y7, r7)
        })
        .collect()
}

fn bench_steps<const N: usize, M: Clock + 'static>(
    c: &mut Criterion<M>,
    controllers: &tlsmc_core::scenario::ControllerSet<N>,
    data: &[(f64, Measurement<N>, Reference<N>)],
    joints: &str,
) {
    let mut group = c.benchmark_group(format!("step/{joints}"));
    for kind in ControllerKind::ALL {
        let mut ctrl = controllers.build(kind).unwrap();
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

fn controller_steps<M: Clock + 'static>(c: &mut Criterion<M>) {
    let s = sim1();
    bench_steps(c, &s.controllers, &inputs(&s), "2dof");
    let e = experiment();
    bench_steps(c, &e.controllers, &inputs(&e), "1dof");
    let seven = tlsmc_core::scenario::ControllerSet::<7>::default().with_loop(s.config.ts, SVector::repeat(200.0));
    bench_steps(c, &seven, &inputs7(&s), "7dof");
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

fn plant_steps<M: Clock + 'static>(c: &mut Criterion<M>) {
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

fn whole_runs<M: Clock + 'static>(c: &mut Criterion<M>) {
    let s = sim1();
    let mut group = c.benchmark_group("sim1 (10,000 samples × 5 RK4 substeps)");
    group.sample_size(20);
    for kind in ControllerKind::ALL {
        group.bench_function(kind.name(), |b| b.iter(|| black_box(s.run(kind).unwrap())));
    }
    group.finish();
}

fn all<M: Clock + 'static>(mut c: Criterion<M>) {
    controller_steps(&mut c);
    plant_steps(&mut c);
    whole_runs(&mut c);
    c.final_summary();
}

fn main() {
    match std::env::var("TLSMC_BENCH_CLOCK").as_deref() {
        Ok("cpu") => all(Criterion::default().with_measurement(ThreadCpu).configure_from_args()),
        Ok("wall") | Err(_) => all(Criterion::<WallTime>::default().configure_from_args()),
        Ok(other) => panic!("TLSMC_BENCH_CLOCK = {other:?}: must be cpu or wall"),
    }
}
