//! A link of the test's own, in memory, below the loop's rules: a virtual joint that is the clock
//! (as libfranka calls back every period) hands `LoopState::on_sample` its state each tick and
//! applies the torque the loop computed over the next period. Nothing in the loop's module knows
//! this link. While no sample is lost, its first 1000 commands equal, within 1e-9, those of the
//! core's simulation of the same scenario with the link's timing modelled (`torque_delay = 1`:
//! the command of sample k acts over [t(k+1), t(k+2)), as the wire's target applies it).

use nalgebra::Vector1;
use tlsmc_core::plant::{Plant, State};
use tlsmc_core::scenario::{experiment, ControllerKind};
use tlsmc_core::sensor::{Imperfections, Sensor};
use tlsmc_rt::log::LOG_COLUMNS;
use tlsmc_rt::{LoopConfig, LoopState, Sample};
use tlsmc_wire::{Status, MAX_JOINTS};

const STEPS: usize = 1000;

/// The loop driven by the in-memory joint for `STEPS` ticks; its commands, in order.
fn commands_through_the_in_memory_link(kind: ControllerKind) -> Vec<f64> {
    let scenario = experiment();
    let cfg = LoopConfig {
        kind,
        duration: 2.0,
        ..LoopConfig::default()
    };
    let mut st = LoopState::new(&cfg, "in-memory joint").unwrap();
    let c = &scenario.config;
    let encoder = Sensor::<1>::new(c.sensor, c.ts).unwrap();
    let tau_col = LOG_COLUMNS.iter().position(|n| *n == "tau_cmd").unwrap();
    let mut x: State<1> = c.initial;
    let mut applying = 0.0;
    let mut out = Vec::with_capacity(STEPS);
    for k in 0..STEPS {
        let mut theta = [0.0; MAX_JOINTS];
        theta[0] = encoder.quantise(&x.theta)[0];
        let mut tau = [0.0; MAX_JOINTS];
        tau[0] = applying;
        let row = st
            .on_sample(&Sample {
                index: k as u64,
                lost: 0,
                at_ns: k as u64 * 1_000_000,
                seq: k as u32 + 1,
                theta,
                theta_dot: [0.0; MAX_JOINTS],
                tau,
                status: Status::empty(),
                ours: true,
                rtt_us: f64::NAN,
            })
            .expect("every sample of the run is stepped");
        let command = row[tau_col];
        // This period still applies the last command; this one acts from the next tick.
        let t = k as f64 * c.ts;
        let h = c.ts / f64::from(c.substeps);
        x = scenario.plant.advance(
            &x,
            &Vector1::new(applying.clamp(-c.tau_max[0], c.tau_max[0])),
            &mut |_| Vector1::zeros(),
            t,
            h,
            c.substeps,
        );
        applying = command;
        out.push(command);
    }
    assert_eq!(st.report().steps, STEPS as u64);
    assert_eq!(st.report().states_not_ours, 0);
    out
}

#[test]
fn the_first_commands_through_a_link_equal_a_simulation_of_its_timing() {
    for kind in ControllerKind::ALL {
        let loop_cmds = commands_through_the_in_memory_link(kind);
        let mut scenario = experiment();
        scenario.config.duration = (STEPS + 1) as f64 * scenario.config.ts;
        scenario.config.imperfections = Imperfections {
            torque_delay: 1,
            ..Imperfections::default()
        };
        let rec = scenario.run(kind).unwrap();
        let tau_max = scenario.config.tau_max[0];
        let mut worst = 0.0_f64;
        for (k, &cmd) in loop_cmds.iter().enumerate() {
            // The simulation records the torque applied: sample k's command one sample later. A
            // command past the actuator's limit would be clamped there (and the controller told),
            // which this link does not model; the controllers keep to it themselves.
            assert!(cmd.abs() <= tau_max, "{kind:?}: command {k} ({cmd}) is past the limit");
            worst = worst.max((rec.tau[k + 1][0] - cmd).abs());
        }
        eprintln!("{kind:?}: largest difference over {STEPS} commands {worst:e} N·m");
        assert!(
            worst <= 1e-9,
            "{kind:?}: the loop's commands differ from the simulation's by up to {worst:e} N·m"
        );
        assert!(
            loop_cmds.iter().any(|c| c.abs() > 1e-3),
            "{kind:?}: the commands are not trivially zero"
        );
    }
}
