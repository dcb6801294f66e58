//! `tlsmc-target --scenario`: the real binary on 127.0.0.1 integrating a scenario's plant, driven
//! by a small loop here. States of every joint arrive every period, none lost; wherever a period
//! had one torque throughout, the state at its end is the core's simulation of that period (the
//! same RK4 of the same plant, with the file's disturbance at the run's time); and what a target
//! cannot run (a MuJoCo plant, 8 joints, a missing file, TOML without `tlsmc`) is one line with
//! nothing sent.

mod common;

use std::net::UdpSocket;
use std::time::{Duration, Instant};

use common::{command, free_addr, serial_guard, tmp, wait, TARGET};
use nalgebra::{Matrix3, SVector, Vector3};
use tlsmc_core::disturbance::{Disturbance, Pulse, PulseTrain};
use tlsmc_core::rbd::{ChainSpec, Inertia, JointSpec, Placement};
use tlsmc_core::reference::Sinusoid;
use tlsmc_core::scenario::{sim1, ControllerKind, ControllerSet, Scenario};
use tlsmc_core::sensor::{Imperfections, SensorModel};
use tlsmc_core::{Arm, ArmOptions, Plant, SimConfig, State};
use tlsmc_rt::scenario::{to_json, Resolved};
use tlsmc_wire::{decode, encode, CommandPayload, Frame, Payload, StatePayload, FRAME_LEN};

/// A 7-joint arm (alternating z and y axes, 0.3 m links, friction) tracking nothing in
/// particular, with a 5 N·m pulse on joint 1 from 0.5 s to 1.5 s of each run.
fn arm7() -> Scenario<7, Arm<7>> {
    let joints = (0..7u8)
        .map(|i| {
            let axis = if i % 2 == 0 { Vector3::z() } else { Vector3::y() };
            let body = Inertia {
                mass: 3.0 - 0.3 * f64::from(i),
                com: Vector3::new(0.0, 0.0, 0.15),
                inertia: Matrix3::from_diagonal(&Vector3::new(0.02, 0.02, 0.01)),
            };
            let z = if i == 0 { 0.1 } else { 0.3 };
            let mut j = JointSpec::revolute(format!("j{i}"), axis, Placement::from_xyz_rpy([0.0, 0.0, z], [0.0; 3]), body);
            j.damping = 0.5;
            j.friction = 0.2;
            j.effort = 100.0;
            j
        })
        .collect();
    let spec = ChainSpec {
        joints,
        tip: Placement::IDENTITY,
    };
    let plant = Arm::<7>::new(&spec, ArmOptions::default()).unwrap();
    let theta0 = SVector::<f64, 7>::from_fn(|i, _| if i % 2 == 1 { 0.3 } else { 0.0 });
    let tau_max = SVector::repeat(100.0);
    Scenario {
        name: "arm7".into(),
        plant,
        reference: Sinusoid::constant(theta0).unwrap().into(),
        disturbance: PulseTrain::new(vec![Pulse {
            joint: 1,
            start: 0.5,
            width: 1.0,
            amplitude: 5.0,
        }])
        .unwrap(),
        config: SimConfig {
            ts: 1e-3,
            substeps: 5,
            duration: 10.0,
            tau_max,
            initial: State::new(theta0, SVector::zeros()),
            sensor: SensorModel::Ideal,
            imperfections: Imperfections::default(),
        },
        controllers: ControllerSet::default().with_loop(1e-3, tau_max),
    }
}

fn write_json(name: &str, r: &Resolved) -> String {
    let path = tmp(name);
    std::fs::write(&path, to_json(r).to_string()).unwrap();
    path.display().to_string()
}

/// The states of a run of `seconds` against `tlsmc-target --scenario spec`, each state answered
/// with `torque(k, state)`, and the target's report.
fn drive<const N: usize>(
    spec: &str,
    seconds: f64,
    mut torque: impl FnMut(usize, &StatePayload) -> SVector<f64, N>,
) -> (Vec<(Frame, StatePayload)>, serde_json::Value) {
    let (target_addr, loop_addr) = (free_addr(), free_addr());
    let child = command(TARGET)
        .args([
            "--scenario",
            spec,
            "--udp",
            &target_addr.to_string(),
            "--peer",
            &loop_addr.to_string(),
        ])
        .args(["--duration", &(seconds + 2.0).to_string(), "--rt", "off"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let sock = UdpSocket::bind(loop_addr).unwrap();
    sock.connect(target_addr).unwrap();
    sock.set_read_timeout(Some(Duration::from_secs(3))).unwrap();
    let mut states = Vec::new();
    let mut buf = [0u8; 2048];
    let mut out = [0u8; FRAME_LEN];
    let end = Instant::now() + Duration::from_secs_f64(seconds);
    let mut seq = 0u32;
    while Instant::now() < end {
        let n = sock.recv(&mut buf).expect("a state within 3 s");
        let f = decode(&buf[..n]).unwrap();
        let Payload::State(p) = f.payload else {
            panic!("not a state: {f:?}")
        };
        states.push((f, p));
        seq += 1;
        let tau = torque(states.len(), &p);
        let mut c = CommandPayload {
            watchdog_us: 200_000,
            ..CommandPayload::default()
        };
        c.tau[..N].copy_from_slice(tau.as_slice());
        let cmd = Frame {
            seq,
            ack: f.seq,
            ack_delay_us: 0,
            timestamp_us: 0,
            run: 7,
            boot: f.boot,
            joints: N as u8,
            payload: Payload::Command(c),
        };
        encode(&cmd, &mut out).unwrap();
        sock.send(&out).unwrap();
    }
    let out = wait(child, Duration::from_secs(30));
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    (states, common::json(&out))
}

/// Every period's state, none lost, `N` joints; and each period of one torque throughout the
/// plant's RK4 from the state at its start, at the run's time `m·ts` (a disturbance makes the
/// time matter). `m` counts from the period the run's first command arrived in, which is the one
/// before the first state naming a command, or (a command arriving in a period's last substep
/// acts from the next) the one before that: the better of the two. Returns the periods checked
/// and the worst difference.
fn check<const N: usize, P: Plant<N>>(s: &Scenario<N, P>, states: &[(Frame, StatePayload)]) -> (usize, f64) {
    let a = check_from(s, states, 0);
    let b = check_from(s, states, 1);
    if a.1 <= b.1 {
        a
    } else {
        b
    }
}

fn check_from<const N: usize, P: Plant<N>>(s: &Scenario<N, P>, states: &[(Frame, StatePayload)], earlier: usize) -> (usize, f64) {
    for w in states.windows(2) {
        assert_eq!(w[1].0.seq, w[0].0.seq.wrapping_add(1), "a state was lost or reordered");
    }
    assert!(states.iter().all(|(f, _)| f.joints as usize == N));
    let (ts, sub) = (s.config.ts, s.config.substeps);
    let h = ts / f64::from(sub);
    let first = states.iter().position(|(_, p)| p.applied != 0).expect("a command was applied");
    let v = |a: &[f64; 7]| SVector::<f64, N>::from_fn(|i, _| a[i]);
    let (mut checked, mut worst) = (0, 0.0f64);
    for (k, w) in states.windows(2).enumerate().skip(first + 1) {
        let ((_, a), (_, b)) = (&w[0], &w[1]);
        if a.applied == 0 || b.applied == 0 || a.tau != b.tau {
            continue;
        }
        // Period m of the run starts at state `first - 1 + m`: m = k + 1 - first.
        let t = (k + 1 + earlier - first) as f64 * ts;
        let x = State::new(v(&a.theta), v(&a.theta_dot));
        let y = s.plant.advance(&x, &v(&a.tau), &mut |t| s.disturbance.at(t), t, h, sub);
        let d = (y.theta - v(&b.theta)).amax().max((y.theta_dot - v(&b.theta_dot)).amax());
        worst = worst.max(d);
        checked += 1;
    }
    (checked, worst)
}

#[test]
fn a_seven_joint_arm_with_a_disturbance_is_its_simulation_period_by_period() {
    let _g = serial_guard();
    let s = arm7();
    let theta0 = s.config.initial.theta;
    let hold = s.plant.gravity_torque(&theta0);
    let m_ii = s.plant.mass_matrix(&theta0).diagonal();
    let r = Resolved::new(s.clone().into(), "arm7 (test)");
    let path = write_json("arm7.json", &r);
    let mut held = hold;
    let (states, rep) = drive::<7>(&path, 2.5, |k, p| {
        // A PD (10 rad/s) towards the initial pose, its torque held for 10 periods.
        if k % 10 == 1 {
            let theta = SVector::<f64, 7>::from_fn(|i, _| p.theta[i]);
            let theta_dot = SVector::<f64, 7>::from_fn(|i, _| p.theta_dot[i]);
            held = hold + m_ii.component_mul(&((theta0 - theta) * 100.0 - theta_dot * 20.0));
        }
        held
    });
    assert!(states.len() > 2000, "{} states in 2.5 s", states.len());
    // Before the first command: the initial state, held still.
    assert_eq!(&states[0].1.theta[..7], theta0.as_slice());
    let (checked, worst) = check(&s, &states);
    assert!(checked > states.len() / 2, "{checked} of {}", states.len());
    assert!(worst <= 1e-12, "worst {worst}");
    // The pulse is really applied: without it the periods inside it do not match.
    let quiet = Scenario {
        disturbance: PulseTrain::none(),
        ..s.clone()
    };
    let (_, worst_quiet) = check(&quiet, &states);
    assert!(worst_quiet > 1e-6, "{worst_quiet}");
    assert_eq!(rep["joints"], 7);
    assert_eq!(rep["scenario"], "arm7");
    assert_eq!(rep["final"]["theta"].as_array().map(Vec::len), Some(7));
    assert_eq!(rep["dropped"]["joints_mismatch"], 0);
    eprintln!(
        "arm7: {checked} periods checked, worst {worst:e}; tick_work_us {}",
        rep["tick_work_us"]
    );
}

#[test]
fn sim1_as_a_core_built_in_needs_no_python() {
    let _g = serial_guard();
    let s = sim1();
    let (states, rep) = drive::<2>("sim1", 1.5, |k, _| SVector::<f64, 2>::new(if k < 700 { 20.0 } else { -10.0 }, 5.0));
    let (checked, worst) = check(&s, &states);
    assert!(checked > states.len() * 9 / 10, "{checked} of {}", states.len());
    assert!(worst <= 1e-12, "worst {worst}");
    assert_eq!(rep["joints"], 2);
}

/// The first line of stderr of `tlsmc-target ARGS` (which must exit 2), after checking that
/// nothing reached the peer's address.
fn refused(args: &[&str], path: Option<&str>) -> String {
    let (target_addr, loop_addr) = (free_addr(), free_addr());
    let peer = UdpSocket::bind(loop_addr).unwrap();
    let mut cmd = command(TARGET);
    cmd.args(args)
        .args([
            "--udp",
            &target_addr.to_string(),
            "--peer",
            &loop_addr.to_string(),
            "--duration",
            "2",
        ])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped());
    if let Some(p) = path {
        cmd.env("PATH", p);
    }
    let out = wait(cmd.spawn().unwrap(), Duration::from_secs(60));
    assert_eq!(out.status.code(), Some(2), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(out.stdout.is_empty());
    peer.set_nonblocking(true).unwrap();
    assert!(peer.recv(&mut [0u8; 2048]).is_err(), "a frame was sent");
    String::from_utf8_lossy(&out.stderr).lines().next().unwrap_or_default().to_owned()
}

#[test]
fn what_a_target_cannot_run_is_one_line_and_nothing_is_sent() {
    let _g = serial_guard();
    let mut r = Resolved::new(arm7().into(), "mj.toml");
    r.plant_model = "mujoco".into();
    r.controllers = vec![ControllerKind::Proposed];
    let mj = write_json("mj.json", &r);
    let line = refused(&["--scenario", &mj], None);
    assert!(line.contains("--scenario mj.toml: plant.model \"mujoco\""), "{line}");

    let mut v = to_json(&Resolved::new(arm7().into(), "eight"));
    let l = v["plant"]["links"][0].clone();
    v["plant"]["links"].as_array_mut().unwrap().push(l);
    let eight = tmp("eight.json");
    std::fs::write(&eight, v.to_string()).unwrap();
    let line = refused(&["--scenario", &eight.display().to_string()], None);
    assert!(
        line.contains("plant.links") && line.contains("8 joints: must have 1 to 7"),
        "{line}"
    );

    let line = refused(&["--scenario", "/nonexistent/s.json"], None);
    assert!(line.contains("--scenario /nonexistent/s.json: cannot read"), "{line}");

    // TOML or a Python built-in without `tlsmc` to resolve it: says what to do.
    let line = refused(&["--scenario", "panda-track"], Some("/nonexistent"));
    assert!(
        line.contains("--scenario panda-track") && line.contains("tlsmc export-json"),
        "{line}"
    );
}

/// A stand-in for Python's `tlsmc` on PATH: `export-json SPEC` prints `json` (or fails as the
/// real one does when `json` is `None`).
fn fake_exporter(name: &str, json: Option<&str>) -> String {
    use std::os::unix::fs::PermissionsExt;
    let dir = tmp(name);
    std::fs::create_dir_all(&dir).unwrap();
    let script = dir.join("tlsmc");
    let body = match json {
        Some(path) => format!("#!/bin/sh\n[ \"$1\" = export-json ] || exit 9\nexec cat '{path}'\n"),
        None => "#!/bin/sh\necho \"tlsmc export-json: error: $2: [loop]: key 'ts' must be > 0\" >&2\nexit 2\n".to_owned(),
    };
    std::fs::write(&script, body).unwrap();
    std::fs::set_permissions(&script, std::fs::Permissions::from_mode(0o755)).unwrap();
    format!("{}:{}", dir.display(), std::env::var("PATH").unwrap_or_default())
}

#[test]
fn toml_and_python_built_ins_go_through_tlsmc_export_json_on_path() {
    let _g = serial_guard();
    let json = write_json("via-path.json", &Resolved::new(arm7().into(), "mine.toml"));
    let path = fake_exporter("bin-ok", Some(&json));
    let (target_addr, loop_addr) = (free_addr(), free_addr());
    let out = wait(
        command(TARGET)
            .args([
                "--scenario",
                "mine.toml",
                "--udp",
                &target_addr.to_string(),
                "--peer",
                &loop_addr.to_string(),
            ])
            .args(["--duration", "0.2", "--rt", "off"])
            .env("PATH", path)
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap(),
        Duration::from_secs(30),
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("ready: scenario arm7 (7 joints)"), "{err}");
    assert_eq!(common::json(&out)["joints"], 7);

    let line = refused(&["--scenario", "bad.toml"], Some(&fake_exporter("bin-bad", None)));
    assert_eq!(line, "tlsmc-target: --scenario bad.toml: bad.toml: [loop]: key 'ts' must be > 0");
}
