//! Proves the hot paths never touch the heap: a counting global allocator watches 10,000 steps
//! of each controller and of the plant integration. A positive control shows it counts.

use nalgebra::{SVector, Vector1, Vector2};
use tlsmc_core::plant::rk4_step;
use tlsmc_core::reference::Trajectory;
use tlsmc_core::scenario::{experiment, sim1, sim2, ControllerKind};
use tlsmc_core::{Controller, Measurement, Plant, State};

mod common {
    pub mod counting;
}
use common::counting::allocations_during;

#[test]
fn the_counter_counts() {
    let n = allocations_during(|| {
        let v: Vec<u64> = std::hint::black_box(Vec::with_capacity(16));
        drop(v);
        let b = std::hint::black_box(Box::new([0u8; 64]));
        drop(b);
    });
    assert_eq!(n, 2);
}

fn steps_without_allocation<const N: usize, P: Plant<N>>(s: &tlsmc_core::Scenario<N, P>) {
    for kind in ControllerKind::ALL {
        let mut c = s.controllers.build(kind).unwrap();
        let mut x = s.config.initial;
        let h = s.config.ts / f64::from(s.config.substeps);
        let n = allocations_during(|| {
            for k in 0..10_000u32 {
                let t = f64::from(k) * s.config.ts;
                let y = Measurement {
                    theta: x.theta,
                    theta_dot: x.theta_dot,
                };
                let tau = c.step(t, &y, &s.reference.at(t)).unwrap();
                std::hint::black_box(c.telemetry());
                for j in 0..s.config.substeps {
                    x = rk4_step(
                        &s.plant,
                        &x,
                        &tau,
                        &mut |t| tlsmc_core::disturbance::Disturbance::at(&s.disturbance, t),
                        t + f64::from(j) * h,
                        h,
                    );
                }
            }
        });
        assert_eq!(n, 0, "{} on {}: {n} allocations in 10,000 steps", kind.name(), s.name);
        assert!(x.is_finite());
    }
}

#[test]
fn controller_steps_and_plant_integration_do_not_allocate() {
    steps_without_allocation(&sim1());
    steps_without_allocation(&sim2());
    steps_without_allocation(&experiment());
    // sim1 after a start move from rest at 0 (Ruckig allocates when the move is built, not after).
    let mut moved = sim1();
    let limits = tlsmc_core::reference::StartLimits {
        velocity: Vector2::repeat(2.0),
        acceleration: Vector2::repeat(5.0),
        jerk: Vector2::repeat(100.0),
    };
    moved.config.initial = State::new(Vector2::zeros(), Vector2::zeros());
    moved.reference = tlsmc_core::reference::Planned::with_start(moved.reference.trajectory, &moved.config.initial, limits).unwrap();
    assert!(moved.reference.start_duration() > 0.1);
    steps_without_allocation(&moved);
}

#[test]
fn the_plant_step_alone_does_not_allocate() {
    let arm = tlsmc_core::TwoLink::default();
    let mut x = State::new(Vector2::new(0.1, 0.4), Vector2::zeros());
    let j1 = tlsmc_core::JointOne::default();
    let mut y = State::new(Vector1::zeros(), Vector1::zeros());
    let n = allocations_during(|| {
        for k in 0..10_000 {
            let t = f64::from(k) * 2e-4;
            x = rk4_step(&arm, &x, &Vector2::new(5.0, 1.0), &mut |_| SVector::zeros(), t, 2e-4);
            y = rk4_step(&j1, &y, &Vector1::new(3.0), &mut |_| SVector::zeros(), t, 2e-4);
        }
    });
    assert_eq!(n, 0);
    assert!(x.is_finite() && y.is_finite());
}

#[test]
fn a_whole_simulation_allocates_only_its_record() {
    let s = sim1();
    // The record is 13 columns (+ one per gain) reserved up front, nothing per sample.
    let n = allocations_during(|| {
        std::hint::black_box(s.run(ControllerKind::Proposed).unwrap());
    });
    assert!(n <= 20, "{n} allocations for a 10,000-sample run");
}

#[test]
fn a_metrics_only_run_with_every_imperfection_allocates_nothing_per_sample() {
    use tlsmc_core::sensor::Imperfections;
    let mut s = sim2();
    s.config.imperfections = Imperfections {
        measurement_delay: 2,
        torque_delay: 1,
        noise_theta: 1e-4,
        noise_theta_dot: 1e-3,
        noise_seed: 3,
    };
    s.config.duration = 8.0;
    let mut short = s.clone();
    short.config.duration = 6.0;
    for kind in ControllerKind::ALL {
        // Whatever a run allocates does not grow with its length: zero per sample.
        let long = allocations_during(|| {
            std::hint::black_box(s.run_metrics(kind, (5.0, 8.0), &mut |_, _| true).unwrap());
        });
        let shorter = allocations_during(|| {
            std::hint::black_box(short.run_metrics(kind, (5.0, 6.0), &mut |_, _| true).unwrap());
        });
        assert_eq!(long, shorter, "{kind:?}: {long} allocations over 8 s, {shorter} over 6 s");
        assert_eq!(long, 0, "{kind:?}");
    }
}

#[test]
fn the_torque_limits_do_not_allocate() {
    let mut limits = tlsmc_core::limits::TorqueLimits::fr3();
    let mut last = SVector::<f64, 7>::zeros();
    let n = allocations_during(|| {
        for k in 0..10_000u32 {
            let wish = SVector::<f64, 7>::repeat(if (k / 100) % 2 == 0 { 200.0 } else { -200.0 });
            let (out, _) = limits.apply(f64::from(k) * 1e-3, &wish, &last).unwrap();
            last = out;
        }
    });
    assert_eq!(n, 0);
    assert!(limits.rate_clips.iter().all(|&c| c > 0) && limits.torque_clips.iter().all(|&c| c > 0));
}

#[test]
fn the_stops_do_not_allocate() {
    let inf = SVector::<f64, 7>::repeat(f64::INFINITY);
    let mut stops = tlsmc_core::limits::Stops::franka(-SVector::repeat(3.0), SVector::repeat(3.0), inf).unwrap();
    let mut stopped = 0u32;
    let n = allocations_during(|| {
        for k in 0..10_000u32 {
            let t = f64::from(k) * 1e-3;
            let q = SVector::<f64, 7>::repeat(3.0 * (t * 0.7).sin());
            let dq = SVector::<f64, 7>::repeat(2.1 * (t * 0.7).cos());
            stopped += u32::from(stops.check(t, &q, &dq).unwrap().is_some());
            stopped += u32::from(stops.check_success_rate(t, 0.95).is_some());
        }
    });
    assert_eq!(n, 0);
    assert!(stopped > 0, "the sweep meets the limits");
}
