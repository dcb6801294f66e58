//! 96 sim1 runs (masses scaled 0.8..1.2) in packs of L lanes, as `run_batch` runs them: a target
//! for profilers and `perf stat`, and a check that every lane equals its lone run.
//! `cargo run --release --example sim1_lanes -- L [CONTROLLER] [check]`
use tlsmc_core::scenario::{sim1, ControllerKind, PlantVariation, Vary};
use tlsmc_core::sim::{simulate_metrics_lanes, Lane, Metrics};
use tlsmc_core::Scenario;
use tlsmc_core::TwoLink;

fn pack<const L: usize>(ss: &[Scenario<2, TwoLink>], kind: ControllerKind) -> Vec<Metrics<2>> {
    let mut out = Vec::new();
    for chunk in ss.chunks(L) {
        let mut cs: Vec<_> = chunk.iter().map(|s| s.controllers.build(kind).unwrap()).collect();
        let mut it = cs.iter_mut();
        let lanes: [Lane<'_, 2, _, _, _, _>; L] = core::array::from_fn(|l| {
            let s = &chunk[l];
            Lane {
                plant: &s.plant,
                controller: it.next().unwrap(),
                // One object for the pack, as the batch passes equal references.
                reference: &chunk[0].reference,
                disturbance: &s.disturbance,
                config: &s.config,
            }
        });
        for r in simulate_metrics_lanes(lanes, (5.0, 8.0), &mut |_, _| true) {
            out.push(r.unwrap());
        }
    }
    out
}

fn main() {
    let l: usize = std::env::args().nth(1).unwrap().parse().unwrap();
    let kind = ControllerKind::parse(&std::env::args().nth(2).unwrap_or("pppd".into())).unwrap();
    let n: u32 = 96;
    let base = sim1();
    let ss: Vec<_> = (0..n)
        .map(|i| {
            let mut s = base.clone();
            s.plant = s
                .plant
                .varied(&PlantVariation {
                    mass: 0.8 + 0.4 * f64::from(i) / f64::from(n),
                    ..PlantVariation::default()
                })
                .unwrap();
            s
        })
        .collect();
    let t = std::time::Instant::now();
    let got = match l {
        1 => pack::<1>(&ss, kind),
        2 => pack::<2>(&ss, kind),
        3 => pack::<3>(&ss, kind),
        4 => pack::<4>(&ss, kind),
        _ => pack::<8>(&ss, kind),
    };
    let dt = t.elapsed().as_secs_f64();
    if std::env::args().nth(3).is_some() {
        let want: Vec<_> = ss
            .iter()
            .map(|s| s.run_metrics(kind, (5.0, 8.0), &mut |_, _| true).unwrap())
            .collect();
        assert_eq!(format!("{got:?}"), format!("{want:?}"));
        println!("identical");
    }
    println!("L={l}: {:.3} ms/run wall", dt * 1e3 / f64::from(n));
}
