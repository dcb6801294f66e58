//! The URDF reader (tlsmc-urdf's `parse_str`) on arbitrary text, then the arm built from what it
//! accepts. Checked: no panic, no stack overflow, no hang (libFuzzer's timeout); an accepted
//! chain builds an arm or is refused with an error, and a built arm's first step from rest is
//! finite (a model the reader and the core accept cannot give NaN).
#![no_main]

use libfuzzer_sys::fuzz_target;
use tlsmc_core::plant::rk4_step;
use tlsmc_core::rbd::ChainSpec;
use tlsmc_core::{ArmOptions, State};
use tlsmc_urdf::{arm, parse_str, Options};

fn step<const N: usize>(spec: &ChainSpec) {
    let Ok(a) = arm::<N>(spec, "fuzz.urdf", ArmOptions::default()) else { return };
    let rest = State::<N>::new(nalgebra::SVector::zeros(), nalgebra::SVector::zeros());
    let tau = nalgebra::SVector::repeat(1.0);
    let next = rk4_step(&a, &rest, &tau, &mut |_| nalgebra::SVector::zeros(), 0.0, 1e-3);
    assert!(next.is_finite(), "an accepted arm's first 1 ms step from rest is not finite: {next:?}");
}

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let options = Options {
        max_joints: Some(7),
        ..Options::default()
    };
    let Ok(spec) = parse_str(text, "fuzz.urdf", &options) else { return };
    match spec.len() {
        1 => step::<1>(&spec),
        2 => step::<2>(&spec),
        3 => step::<3>(&spec),
        4 => step::<4>(&spec),
        5 => step::<5>(&spec),
        6 => step::<6>(&spec),
        7 => step::<7>(&spec),
        n => panic!("the reader returned {n} joints with max_joints = 7"),
    }
});
