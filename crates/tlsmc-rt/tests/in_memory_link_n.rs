//! The in-memory link of tests/in_memory_link.rs over N joints: a virtual arm that is the clock
//! hands `LoopState::on_sample` its state each tick (positions through the scenario's encoder, or
//! the exact velocities for an ideal sensor) and applies the torque the loop computed over the
//! next period. Nothing in the loop's module knows this link. While no sample is lost, its first
//! 1000 commands equal, within 1e-9, those of the core's simulation of the same scenario with the
//! link's timing modelled (`torque_delay = 1`), on the 2-DOF arm (sim1, its ideal sensor and an
//! encoder) and on the 7-joint Panda from its URDF with a start move. The scenarios the loop
//! cannot run are refused, naming the key.

use core::f64::consts::PI;

use nalgebra::SVector;
use tlsmc_core::plant::{Plant, State};
use tlsmc_core::reference::{Planned, Sinusoid, StartLimits};
use tlsmc_core::scenario::{sim1, ControllerKind, Scenario};
use tlsmc_core::sensor::{Imperfections, Sensor, SensorModel, PAPER_ENCODER_PPR};
use tlsmc_core::Arm;
use tlsmc_rt::loop_state::{AnyLoop, PositionLimits};
use tlsmc_rt::{Error, LoopConfig, LoopState, Sample};
use tlsmc_wire::{Status, MAX_JOINTS};

const STEPS: usize = 1000;

/// The loop driven by the in-memory arm of scenario `s` for `STEPS` ticks; its commands, in order.
fn commands_through_the_in_memory_link<const N: usize, P: Plant<N> + PositionLimits<N>>(
    s: &Scenario<N, P>,
    kind: ControllerKind,
) -> Vec<[f64; N]> {
    let cfg = LoopConfig {
        kind,
        duration: 2.0,
        ..LoopConfig::default()
    };
    let mut st = LoopState::from_scenario(&cfg, s, &[], "params", "in-memory arm").unwrap();
    assert_eq!(st.joints(), N);
    let c = &s.config;
    let encoder = Sensor::<N>::new(c.sensor, c.ts).unwrap();
    let mut x: State<N> = c.initial;
    let mut applying = SVector::<f64, N>::zeros();
    let mut out = Vec::with_capacity(STEPS);
    for k in 0..STEPS {
        let (mut theta, mut theta_dot, mut tau) = ([0.0; MAX_JOINTS], [0.0; MAX_JOINTS], [0.0; MAX_JOINTS]);
        let q = encoder.quantise(&x.theta);
        for j in 0..N {
            theta[j] = q[j];
            theta_dot[j] = x.theta_dot[j];
            tau[j] = applying[j];
        }
        let row = st.on_sample(&Sample {
            index: k as u64,
            lost: 0,
            at_ns: k as u64 * 1_000_000,
            seq: k as u32 + 1,
            theta,
            theta_dot,
            tau,
            status: Status::empty(),
            ours: true,
            rtt_us: f64::NAN,
        });
        let row = row.expect("every sample of the run is stepped");
        let command = st.torque();
        // The log row carries the same command (tau_cmd_j).
        for (j, cmd) in command.iter().enumerate() {
            assert_eq!(row[st.layout().index("tau_cmd", j).unwrap()], *cmd);
        }
        st.on_torque_sent(tlsmc_rt::loop_state::Sent::Yes);
        // This period still applies the last command; this one acts from the next tick.
        let t = k as f64 * c.ts;
        let h = c.ts / f64::from(c.substeps);
        let clamped = applying.zip_map(&c.tau_max, |v, m| v.clamp(-m, m));
        x = s.plant.advance(&x, &clamped, &mut |_| SVector::zeros(), t, h, c.substeps);
        applying = SVector::from(command);
        out.push(command);
    }
    let rep = st.report();
    assert_eq!((rep.steps, rep.states_not_ours, rep.commands_sent), (STEPS as u64, 0, STEPS as u64));
    out
}

/// Largest difference between the link's commands and the simulation's with `torque_delay = 1`.
fn worst_difference<const N: usize, P: Plant<N> + PositionLimits<N> + Clone>(s: &Scenario<N, P>, kind: ControllerKind) -> f64 {
    let cmds = commands_through_the_in_memory_link(s, kind);
    let mut sim = s.clone();
    sim.config.duration = (STEPS + 1) as f64 * sim.config.ts;
    sim.config.imperfections = Imperfections {
        torque_delay: 1,
        ..Imperfections::default()
    };
    let rec = sim.run(kind).unwrap();
    let mut worst = 0.0_f64;
    for (k, cmd) in cmds.iter().enumerate() {
        for (j, c) in cmd.iter().enumerate() {
            // A command past the actuator's limit would be clamped in the simulation (and the
            // controller told), which this link does not model; the controllers keep to it.
            assert!(c.abs() <= s.config.tau_max[j], "{kind:?}: command {k} joint {j} past the limit");
            worst = worst.max((rec.tau[k + 1][j] - c).abs());
        }
    }
    assert!(
        cmds.iter().any(|c| c.iter().any(|v| v.abs() > 1e-3)),
        "{kind:?}: the commands are not trivially zero"
    );
    worst
}

fn check_all<const N: usize, P: Plant<N> + PositionLimits<N> + Clone>(what: &str, s: &Scenario<N, P>) {
    for kind in ControllerKind::ALL {
        let worst = worst_difference(s, kind);
        eprintln!("{what} {kind:?}: largest difference over {STEPS} commands {worst:e} N·m");
        assert!(
            worst <= 1e-9,
            "{what} {kind:?}: the loop's commands differ from the simulation's by {worst:e} N·m"
        );
    }
}

#[test]
fn two_joints_through_the_link_equal_a_simulation_of_its_timing() {
    // sim1's ideal sensor: the loop reads the velocities the link hands it.
    check_all("sim1", &sim1());
    // An encoder on both joints: the loop filters the quantised positions itself.
    let mut s = sim1();
    s.config.sensor = SensorModel::encoder(PAPER_ENCODER_PPR, 50.0);
    check_all("sim1 with an encoder", &s);
}

/// The Panda's ready pose (inside every joint's limits).
const HOME: [f64; 7] = [0.0, -PI / 4.0, 0.0, -3.0 * PI / 4.0, 0.0, PI / 2.0, PI / 4.0];

fn panda() -> Arm<7> {
    let path = format!("{}/../../python/tlsmc/models/panda/panda.urdf", env!("CARGO_MANIFEST_DIR"));
    let options = tlsmc_urdf::Options {
        tip: Some("panda_hand".into()),
        ..tlsmc_urdf::Options::default()
    };
    tlsmc_urdf::arm::<7>(
        &tlsmc_urdf::load(&path, &options).unwrap(),
        &path,
        tlsmc_core::ArmOptions::default(),
    )
    .unwrap()
}

/// Every Panda joint swings 0.2 rad about `HOME` (joint 1's shifted by `shift` rad) at 0.25 Hz
/// after a start move from rest at `HOME` to the swing's first point; the gains by the arm rules
/// (docs/model.md §5.4) at `HOME`.
fn panda_track(shift: f64) -> Scenario<7, Arm<7>> {
    let arm = panda();
    let home = SVector::<f64, 7>::from_column_slice(&HOME);
    let tau_max = arm.tau_max();
    let trajectory = Sinusoid::new(
        SVector::repeat(0.2),
        SVector::repeat(0.5 * PI),
        SVector::from_fn(|i, _| i as f64 * PI / 7.0),
        home + SVector::from_fn(|i, _| if i == 0 { shift } else { 0.0 }),
    )
    .unwrap();
    let initial = State::new(home, SVector::zeros());
    let limits = StartLimits {
        velocity: arm.velocity_limits() * 0.5,
        acceleration: SVector::repeat(5.0),
        jerk: SVector::repeat(2500.0),
    };
    Scenario {
        name: "panda-in-memory".into(),
        plant: arm,
        reference: Planned::with_start(trajectory, &initial, limits).unwrap(),
        disturbance: tlsmc_core::disturbance::PulseTrain::none(),
        config: tlsmc_core::SimConfig {
            ts: 1e-3,
            substeps: 5,
            duration: 10.0,
            tau_max,
            initial,
            sensor: SensorModel::Ideal,
            imperfections: Imperfections::default(),
        },
        controllers: arm.model_gains(&home).unwrap().controllers(1e-3, tau_max),
    }
}

#[test]
fn seven_joints_through_the_link_equal_a_simulation_of_its_timing() {
    let s = panda_track(0.0);
    assert!(s.reference.start_duration() > 0.1, "the run begins with a start move");
    check_all("panda", &s);
}

fn refusal<const N: usize, P: PositionLimits<N>>(s: &Scenario<N, P>) -> (String, String) {
    let cfg = LoopConfig::default();
    match LoopState::from_scenario(&cfg, s, &[], "params", "x") {
        Err(e @ Error::Config { .. }) => {
            let Error::Config { option, .. } = &e else { unreachable!() };
            (option.to_string(), e.to_string())
        }
        Err(e) => panic!("wrong error {e}"),
        Ok(_) => panic!("accepted"),
    }
}

#[test]
fn a_scenario_the_loop_cannot_honour_is_refused_naming_the_key() {
    type Spoil = fn(&mut Scenario<2, tlsmc_core::TwoLink>);
    let cases: [(&str, Spoil); 5] = [
        ("sensor.delay", |s| s.config.imperfections.measurement_delay = 2),
        ("sensor.noise_theta", |s| s.config.imperfections.noise_theta = 1e-4),
        ("sensor.noise_theta_dot", |s| s.config.imperfections.noise_theta_dot = 1e-3),
        ("actuator.delay", |s| s.config.imperfections.torque_delay = 1),
        ("loop.ts", |s| s.config.ts = 2e-3),
    ];
    for (key, spoil) in cases {
        let mut s = sim1();
        spoil(&mut s);
        let (option, line) = refusal(&s);
        assert_eq!(option, key, "{line}");
        assert!(!line.contains('\n'), "one line: {line}");
    }
    // A reference that leaves a joint's position limits: the joint, the value, the time.
    let s = panda_track(3.0);
    let (option, line) = refusal(&s);
    assert_eq!(option, "reference");
    assert!(line.contains("position limits") && line.contains("θ_d["), "{line}");
    // The same scenario inside the limits runs, and an AnyLoop has its joint count.
    let any = AnyLoop::from_scenario(&LoopConfig::default(), &panda_track(0.0).into(), &[], "params", "x").unwrap();
    assert_eq!((any.joints(), any.layout().width()), (7, 6 + 11 * 7));
    // A --param for the scenario's controller: per joint, checked by its rules.
    let cfg = LoopConfig::default();
    let st = LoopState::from_scenario(&cfg, &sim1(), &["k0_bar=1,2"], "--param", "x").unwrap();
    assert_eq!(st.plan().controllers.proposed.k0_bar.as_slice(), [1.0, 2.0]);
    let e = LoopState::from_scenario(&cfg, &sim1(), &["k0_bar=1,2,3"], "--param", "x")
        .err()
        .unwrap();
    assert!(e.to_string().contains("2 numbers"), "{e}");
}

mod common;

/// The first line of stderr of `tlsmc-rt --scenario SPEC` (which must exit 2 at once), after
/// checking that nothing reached the target's address.
fn loop_refuses(spec: &str) -> String {
    use std::net::UdpSocket;
    let target = UdpSocket::bind("127.0.0.1:0").unwrap();
    let addr = target.local_addr().unwrap().to_string();
    let mut cmd = common::command(common::LOOP);
    cmd.args(["--scenario", spec, "--udp", &addr, "--startup-timeout", "1", "--rt", "off"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped());
    let out = common::wait(cmd.spawn().unwrap(), std::time::Duration::from_secs(60));
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(out.stdout.is_empty(), "no report: nothing ran");
    target.set_nonblocking(true).unwrap();
    assert!(target.recv(&mut [0u8; 2048]).is_err(), "a frame was sent: {err}");
    err.lines().next().unwrap_or_default().to_owned()
}

fn scenario_file<const N: usize, P>(name: &str, s: Scenario<N, P>) -> String
where
    tlsmc_core::AnyScenario: From<Scenario<N, P>>,
{
    let path = common::tmp(name);
    let r = tlsmc_rt::scenario::Resolved::new(s.into(), name);
    std::fs::write(&path, tlsmc_rt::scenario::to_json(&r).to_string()).unwrap();
    path.display().to_string()
}

#[test]
fn the_binary_refuses_a_scenario_it_cannot_run_before_sending_anything() {
    let mut s = sim1();
    s.config.imperfections.measurement_delay = 2;
    let line = loop_refuses(&scenario_file("delay.json", s));
    assert!(
        line.starts_with("tlsmc-rt: sensor.delay 2: a real-time run cannot honour it"),
        "{line}"
    );
    let line = loop_refuses(&scenario_file("off-limits.json", panda_track(3.0)));
    assert!(line.contains("reference θ_d[0]") && line.contains("position limits"), "{line}");
    // 8 joints: the reader refuses the file, naming the key.
    let mut v = tlsmc_rt::scenario::to_json(&tlsmc_rt::scenario::Resolved::new(panda_track(0.0).into(), "eight"));
    let link = v["plant"]["links"][0].clone();
    v["plant"]["links"].as_array_mut().unwrap().push(link);
    let eight = common::tmp("eight.json");
    std::fs::write(&eight, v.to_string()).unwrap();
    let line = loop_refuses(&eight.display().to_string());
    assert!(line.contains("plant.links") && line.contains("8 joints"), "{line}");
    // A --param for another joint count than the scenario's.
    let mut cmd = common::command(common::LOOP);
    let out = cmd
        .args([
            "--scenario",
            "sim1",
            "--udp",
            "127.0.0.1:9",
            "--param",
            "k0_bar=1,2,3",
            "--rt",
            "off",
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.lines().next().unwrap().contains("--param k0_bar=1,2,3"), "{err}");
}
