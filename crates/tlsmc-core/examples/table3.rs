//! Prints our Table 3 (MA and RMS in degrees over 5–8 s) for `sim1`, `sim2` and `experiment`.
//! `cargo run --release --example table3`

use tlsmc_core::scenario::{experiment, sim1, sim2, ControllerKind};
use tlsmc_core::{Plant, Scenario};

fn show<const N: usize, P: Plant<N>>(s: &Scenario<N, P>) {
    for kind in ControllerKind::ALL {
        match s.run(kind).map_err(|e| e.error).and_then(|r| r.metrics((5.0, 8.0)).map(|m| (r, m))) {
            Ok((r, m)) => {
                let tau_peak = r.tau.iter().map(nalgebra::Matrix::amax).fold(0.0, f64::max);
                println!(
                    "{:<10} {:<8} MA {:>10.4?} RMS {:>10.4?} peak|tau| {:>7.1}",
                    s.name,
                    kind.name(),
                    m.ma_deg.as_slice(),
                    m.rms_deg.as_slice(),
                    tau_peak
                );
            }
            Err(e) => println!("{:<10} {:<8} error: {e}", s.name, kind.name()),
        }
    }
}

fn main() {
    show(&sim1());
    show(&sim2());
    show(&experiment());
}
