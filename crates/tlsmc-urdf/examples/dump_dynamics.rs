//! Prints mass matrix, nle, gravity, RNEA and ABA of a URDF chain at given states (one JSON line
//! per state) so they can be compared with another library: `dump_dynamics FILE TIP N < states`.
use std::io::BufRead;

use nalgebra::SVector;

fn run<const N: usize>(spec: &tlsmc_core::rbd::ChainSpec) {
    let model = tlsmc_core::rbd::Model::<N>::new(spec, nalgebra::Vector3::new(0.0, 0.0, -9.81)).unwrap();
    for line in std::io::stdin().lock().lines() {
        let v: Vec<f64> = line.unwrap().split_whitespace().map(|x| x.parse().unwrap()).collect();
        let q = SVector::<f64, N>::from_column_slice(&v[0..N]);
        let qd = SVector::<f64, N>::from_column_slice(&v[N..2 * N]);
        let x = SVector::<f64, N>::from_column_slice(&v[2 * N..3 * N]);
        let list = |s: &[f64]| s.iter().map(|x| format!("{x:.17e}")).collect::<Vec<_>>().join(",");
        println!(
            "{{\"M\":[{}],\"nle\":[{}],\"g\":[{}],\"rnea\":[{}],\"aba\":[{}]}}",
            list(model.mass_matrix(&q).as_slice()),
            list(model.nonlinear_effects(&q, &qd).as_slice()),
            list(model.gravity_torque(&q).as_slice()),
            list(model.inverse_dynamics(&q, &qd, &x).as_slice()),
            list(model.forward_dynamics(&q, &qd, &x).as_slice())
        );
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let options = tlsmc_urdf::Options {
        tip: (args[2] != "-").then(|| args[2].clone()),
        ..Default::default()
    };
    let spec = tlsmc_urdf::load(&args[1], &options).unwrap();
    match spec.len() {
        6 => run::<6>(&spec),
        7 => run::<7>(&spec),
        n => panic!("{n} joints"),
    }
}
