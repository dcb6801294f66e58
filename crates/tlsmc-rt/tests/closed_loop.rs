//! Closed-loop runs of the real binaries: the 10 s `experiment` over UDP and over a pty pair
//! against the offline simulation, and each fault of issue 4 detected and counted.

mod common;

use std::time::Duration;

use common::{free_addr, json, offline, read_log, s, serial_guard, sigint, spawn, tmp, wait, Fault, Proxy, PtyCable, LOOP, TARGET};
use serde_json::Value;
use tlsmc_core::ControllerKind;

fn n(v: &Value, path: &str) -> f64 {
    let mut cur = v;
    for k in path.split('.') {
        cur = &cur[k];
    }
    cur.as_f64().unwrap_or_else(|| panic!("{path} missing or not a number in {v:#}"))
}

/// Checks a clean 10 s experiment run: every sample there and logged, tracking within 2× offline.
/// A frame a sender could write only in part (a full tty buffer after a stalled reader:
/// `states_not_sent`, `commands_not_sent`) may cost a drop and lost states; nothing else may.
fn check_clean_run(rep: &Value, target: &Value, log: &std::path::PathBuf, kind: ControllerKind) {
    assert_eq!(rep["exit_reason"], "duration", "{rep:#}");
    assert_eq!(n(rep, "steps"), 10_000.0);
    assert_eq!(n(rep, "log.rows_pushed"), 10_000.0);
    assert_eq!(n(rep, "log.rows_dropped"), 0.0);
    assert_eq!(n(rep, "log.rows_written"), 10_000.0);
    assert_eq!(n(rep, "allocations_in_loop"), 0.0, "the loop allocated after start-up");
    let to_target = n(rep, "commands_not_sent");
    let to_loop = n(target, "states_not_sent");
    assert!(n(rep, "dropped.total") <= to_loop, "{rep:#}");
    assert!(n(target, "dropped.total") <= to_target, "{target:#}");
    assert_eq!(n(rep, "zero_commands_attempted"), 3.0);

    // No sample missing: 10 000 rows, one per target state, consecutive sequence numbers.
    let (header, rows) = read_log(log);
    assert_eq!(header.len(), tlsmc_rt::log::LOG_COLUMNS.len());
    assert_eq!(rows.len(), 10_000);
    let seqs: Vec<u64> = rows.iter().map(|r| r[1].parse().unwrap()).collect();
    let lost = n(rep, "states_lost") as u64;
    assert_eq!(seqs.last().unwrap() - seqs[0], 9_999 + lost);
    assert!(seqs.windows(2).all(|w| w[1] > w[0]));
    // A loopback link at 1 kHz loses nothing; allow a stray one on a loaded machine, but it must be counted.
    assert!(lost as f64 <= 2.0 + to_loop, "{lost} states lost on a clean link");
    let t_last: f64 = rows.last().unwrap()[0].parse().unwrap();
    assert!((t_last - (9.999 + lost as f64 * 1e-3)).abs() < 1e-9);

    let ((ma_true, rms_true), (ma_meas, rms_meas)) = offline(kind);
    let (ma, rms) = (n(rep, "tracking.ma_deg"), n(rep, "tracking.rms_deg"));
    eprintln!(
        "{}: real time MA {ma:.4} RMS {rms:.4} deg; offline (encoder basis) MA {ma_meas:.4} RMS {rms_meas:.4}, (true) MA {ma_true:.4} RMS {rms_true:.4}",
        kind.name()
    );
    assert_eq!(n(rep, "tracking.samples"), 3001.0);
    // This VM now and then pauses both processes for several ms (BENCHMARKS.md §3); such a pause in
    // the window shows in the log as a WATCHDOG state. Reported, not excused.
    let paused = rows.iter().any(|r| {
        let t: f64 = r[0].parse().unwrap();
        let status: f64 = r[9].parse().unwrap();
        (4.5..=8.0).contains(&t) && (status as u8) & 1 == 1
    });
    assert!(
        ma <= 2.0 * ma_meas && rms <= 2.0 * rms_meas,
        "tracking MA {ma} RMS {rms} vs offline {ma_meas} {rms_meas} (a machine pause in the window: {paused})"
    );
    // And not far better than the simulation of the same loop either (the adaptive laws make the
    // error pattern vary run to run: 0.55–1.05× seen; far below would mean it measures something else).
    assert!(
        ma >= 0.25 * ma_meas && rms >= 0.25 * rms_meas,
        "tracking MA {ma} RMS {rms} vs offline {ma_meas} {rms_meas}"
    );
}

#[test]
fn udp_experiment_10s_tracks_like_the_offline_simulation() {
    let _g = serial_guard();
    let (t_addr, l_addr) = (free_addr(), free_addr());
    let target = spawn(TARGET, &[s("--udp"), s(t_addr), s("--peer"), s(l_addr), s("--duration"), s(60)]);
    let log = tmp("udp-clean.csv");
    let lp = spawn(
        LOOP,
        &[
            s("--udp"),
            s(t_addr),
            s("--bind"),
            s(l_addr),
            s("--controller"),
            s("proposed"),
            s("--duration"),
            s(10),
            s("--log"),
            log.display().to_string(),
            // A shared VM can stall a process for >10 ms now and then; the stale-target exit has its own test.
            s("--stale-periods"),
            s(100),
        ],
    );
    let out = wait(lp, Duration::from_secs(30));
    common::sigterm(&target);
    let tout = wait(target, Duration::from_secs(10));
    assert!(out.status.success(), "loop failed: {}", String::from_utf8_lossy(&out.stderr));
    check_clean_run(&json(&out), &json(&tout), &log, ControllerKind::Proposed);
}

#[test]
fn serial_pty_experiment_10s_tracks_like_the_offline_simulation() {
    let _g = serial_guard();
    // The target creates the pty and speaks on its master; the loop opens the device like a real tty.
    let (target, tty) = common::spawn_pty_target(&[s("--duration"), s(60)]);
    let log = tmp("serial-clean.csv");
    let lp = spawn(
        LOOP,
        &[
            s("--serial"),
            tty.display().to_string(),
            s("--controller"),
            s("proposed"),
            s("--duration"),
            s(10),
            s("--log"),
            log.display().to_string(),
            s("--stale-periods"),
            s(100),
        ],
    );
    let out = wait(lp, Duration::from_secs(30));
    common::sigterm(&target);
    let tout = wait(target, Duration::from_secs(10));
    assert!(out.status.success(), "loop failed: {}", String::from_utf8_lossy(&out.stderr));
    let (rep, tgt) = (json(&out), json(&tout));
    assert!(rep["link"].as_str().unwrap().starts_with("serial /dev/"), "{}", rep["link"]);
    check_clean_run(&rep, &tgt, &log, ControllerKind::Proposed);
    assert_eq!(
        n(&tgt, "final.last_command_tau"),
        0.0,
        "the last command on the line must be zero torque"
    );
}

#[test]
fn udp_faults_are_detected_and_counted() {
    udp_faults_keep_control(ControllerKind::Proposed, &[]);
}

/// RLTDE under the same loss, with its switching-gain bound: unbounded, k̂c2 runs away in some
/// loss patterns (a lost command makes the TDE pair its acceleration with a torque the target
/// did not apply; the larger k̂c2, the larger that error at the next loss). A bound of 100,
/// above the 79 the lossless experiment reaches, still left 1 of 20 runs over the bound here
/// (0.77°); 70 gave 20 of 20 within it, worst 0.40° (docs/bridge.md, "Lost frames and the TDE").
#[test]
fn udp_faults_are_detected_and_counted_rltde_with_its_gain_bound() {
    udp_faults_keep_control(ControllerKind::Rltde, &["kc2_max=70"]);
}

/// What the fault test's bound costs without loss: k̂c2 peaks between 70 and 100 in the lossless
/// 10 s experiment, so a bound of 100 leaves it bit for bit as it is and the test's 70 changes it
/// (MA 0.162° → 0.181°, RMS 0.062° → 0.060°; docs/bridge.md).
#[test]
fn the_rltde_gain_bound_of_the_fault_test_changes_the_lossless_experiment_a_little() {
    // Three offline 10 s runs: not beside a real-time test on 2 cores.
    let _g = serial_guard();
    let free = tlsmc_core::scenario::experiment().run(ControllerKind::Rltde).unwrap();
    let mut sc = tlsmc_core::scenario::experiment();
    sc.controllers
        .param_mut(ControllerKind::Rltde, "kc2_max")
        .unwrap()
        .set_text("100")
        .unwrap();
    assert_eq!(sc.run(ControllerKind::Rltde).unwrap(), free);
    let peak = free.gains[0].iter().map(|g| g[0]).fold(0.0, f64::max);
    assert!(peak > 70.0 && peak < 100.0, "{peak}");
    sc.controllers
        .param_mut(ControllerKind::Rltde, "kc2_max")
        .unwrap()
        .set_text("70")
        .unwrap();
    let bounded = sc.run(ControllerKind::Rltde).unwrap();
    assert_ne!(bounded, free);
    let (m, m0) = (bounded.metrics((5.0, 8.0)).unwrap(), free.metrics((5.0, 8.0)).unwrap());
    assert!(
        (m.ma_deg[0] / m0.ma_deg[0] - 1.0).abs() < 0.2,
        "MA {} vs {}",
        m.ma_deg[0],
        m0.ma_deg[0]
    );
    assert!(
        (m.rms_deg[0] / m0.rms_deg[0] - 1.0).abs() < 0.2,
        "RMS {} vs {}",
        m.rms_deg[0],
        m0.rms_deg[0]
    );
}

/// The fault run of `kind` with the controller parameters `params` (`NAME=VALUE`): every fault
/// counted, and the loop keeps control through them all: its worst error stays within 2× the
/// offline run's plus a margin for the burst, which trips the watchdog by design. Only a run
/// the machine measurably stalled (the loop woke > 3 ms late, so the target's watchdog zeroed
/// the torque meanwhile: seen once in 40 runs, an 83 ms stall under a load average of 9 on 2
/// cores) is run once more, and that one must pass.
fn udp_faults_keep_control(kind: ControllerKind, params: &[&str]) {
    let _g = serial_guard();
    let (rt_max, off_max, late_max, rep) = udp_fault_run(kind, params);
    if rt_max < 2.0 * off_max + 0.2 {
        return;
    }
    assert!(
        late_max > 3000.0,
        "worst error {rt_max} deg vs offline {off_max} deg, no stall: {rep:#}"
    );
    eprintln!("faults: worst error {rt_max:.3} deg after a {late_max:.0} µs stall of the loop; once more");
    let (rt_max, off_max, _, rep) = udp_fault_run(kind, params);
    assert!(
        rt_max < 2.0 * off_max + 0.2,
        "worst error {rt_max} deg vs offline {off_max} deg (second run): {rep:#}"
    );
}

/// One fault-injection run with every counting check; returns the worst tracking error (deg), the
/// offline run's over the same time, the loop's worst lateness (µs) and its report.
fn udp_fault_run(kind: ControllerKind, params: &[&str]) -> (f64, f64, f64, Value) {
    let (t_addr, l_addr) = (free_addr(), free_addr());
    // States (target → loop): every 10th dropped, one CRC corrupted, one re-versioned, one copy from a stranger.
    let to_loop = vec![
        Fault::DropEvery(10),
        Fault::CorruptCrc { at: 305 },
        Fault::WrongVersion { at: 405 },
        Fault::Foreign { at: 605 },
    ];
    // Commands (loop → target): every 10th dropped, a burst of 5 dropped (longer than the 3-period
    // watchdog), the same three faults.
    let to_target = vec![
        Fault::DropEvery(10),
        Fault::DropBurst { at: 1000, len: 5 },
        Fault::CorruptCrc { at: 505 },
        Fault::WrongVersion { at: 705 },
        Fault::Foreign { at: 905 },
    ];
    let proxy = Proxy::start(l_addr, t_addr, to_loop, to_target);
    let target = spawn(
        TARGET,
        &[s("--udp"), s(t_addr), s("--peer"), s(proxy.target_side), s("--duration"), s(60)],
    );
    let log = tmp("udp-faults.csv");
    let mut args = vec![
        s("--udp"),
        s(proxy.loop_side),
        s("--bind"),
        s(l_addr),
        s("--controller"),
        s(kind.name()),
        s("--duration"),
        s(2.5),
        s("--log"),
        log.display().to_string(),
        s("--stale-periods"),
        s(100),
    ];
    for p in params {
        args.extend([s("--param"), s(p)]);
    }
    let lp = spawn(LOOP, &args);
    let out = wait(lp, Duration::from_secs(20));
    // Let the target's watchdog see the end too, then stop it.
    std::thread::sleep(Duration::from_millis(50));
    common::sigterm(&target);
    let tout = wait(target, Duration::from_secs(10));
    let (up, down) = proxy.finish();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let rep = json(&out);
    let tgt = json(&tout);

    // The loop: every dropped state is a gap it counted; each bad frame in its own counter.
    // (≈ 250 frames are dropped each way in 2.5 s; a loaded machine runs a few periods short, so
    // the floors below only check the faults were really injected.)
    assert!(down.dropped >= 200, "{down:?}");
    // Exactly the spoiled states between the loop's first and last step are its lost states.
    let (_, rows) = read_log(&log);
    let seqs: Vec<u32> = rows.iter().map(|r| r[1].parse().unwrap()).collect();
    let (first, last) = (seqs[0], *seqs.last().unwrap());
    let spoiled_inside = down.spoiled.iter().filter(|&&q| q > first && q < last).count();
    assert!(spoiled_inside >= 200);
    assert_eq!(n(&rep, "states_lost"), spoiled_inside as f64, "{down:?}");
    assert_eq!(
        seqs.len() + spoiled_inside,
        (last - first + 1) as usize,
        "a row is missing from the log"
    );
    for q in &down.spoiled {
        assert!(!seqs.contains(q), "spoiled state {q} was used");
    }
    assert_eq!(n(&rep, "dropped.crc"), 1.0, "{rep:#}");
    assert_eq!(n(&rep, "dropped.version"), 1.0);
    assert_eq!(n(&rep, "dropped.wrong_peer"), 1.0);
    assert_eq!(n(&rep, "steps"), 2500.0);

    // The target: the same three faults, never applied.
    assert_eq!(n(&tgt, "dropped.crc"), 1.0, "{tgt:#}");
    assert_eq!(n(&tgt, "dropped.version"), 1.0);
    assert_eq!(n(&tgt, "dropped.wrong_peer"), 1.0);
    // Every command that did not arrive intact is a gap the target counted.
    let last_cmd = n(&tgt, "last_command_seq") as u32;
    let spoiled_cmds = up.spoiled.iter().filter(|&&q| q < last_cmd).count();
    assert!(spoiled_cmds >= 200, "{up:?}");
    assert_eq!(n(&tgt, "commands_lost"), spoiled_cmds as f64, "{tgt:#}");
    // The burst outlasts the 3 ms watchdog: a trip mid-run, and one when the loop stops (counted apart).
    assert!(n(&tgt, "watchdog_trips") >= 1.0, "{tgt:#}");
    assert_eq!(n(&tgt, "watchdog_trips_controller_left"), 1.0, "{tgt:#}");
    assert!(n(&rep, "watchdog_trips") >= 1.0, "the loop must see the WATCHDOG flag: {rep:#}");
    // Zero torque within watchdog (3 ms) + ramp (2 ms) + one period for the tick it falls in.
    assert!(n(&tgt, "zero_torque_after_us_max") <= 6000.0, "{tgt:#}");
    assert_eq!(n(&tgt, "final.tau"), 0.0);
    // The loop kept control through it all: its worst error stays near the offline run's over the same 2.5 s.
    let (rt_max, off_max) = worst_errors(kind, params, &rows, &rep);
    let late_max = n(&rep, "wake_late_us.max");
    (rt_max, off_max, late_max, rep)
}

/// The fault run's worst |e| (deg) and the offline run's over the same 2.5 s with the same
/// controller parameters (which the report must show were run); prints them with the largest
/// adapted gain.
fn worst_errors(kind: ControllerKind, params: &[&str], rows: &[Vec<String>], rep: &Value) -> (f64, f64) {
    let mut sc = tlsmc_core::scenario::experiment();
    for p in params {
        let (name, value) = p.split_once('=').unwrap();
        sc.controllers.param_mut(kind, name).unwrap().set_text(value).unwrap();
        assert_eq!(rep["controller_params"][name], value.parse::<f64>().unwrap(), "{rep:#}");
    }
    let rec = sc.run(kind).unwrap();
    let off_max = rec
        .t
        .iter()
        .zip(&rec.e)
        .filter(|(t, _)| **t <= 2.5)
        .map(|(_, e)| e[0].to_degrees().abs())
        .fold(0.0, f64::max);
    let rt_max = rows.iter().map(|r| r[6].parse::<f64>().unwrap().abs()).fold(0.0, f64::max);
    let g1 = tlsmc_rt::log::LOG_COLUMNS.iter().position(|c| *c == "gain1").unwrap();
    let gain_max = rows.iter().filter_map(|r| r[g1].parse::<f64>().ok()).fold(0.0, f64::max);
    eprintln!(
        "faults: {} {params:?}: worst |e| {rt_max:.3} deg, offline {off_max:.3} deg, bound {:.3} deg, largest {} {gain_max:.1}",
        kind.name(),
        2.0 * off_max + 0.2,
        rep["log"]["gains"][0].as_str().unwrap_or("gain")
    );
    (rt_max, off_max)
}

#[test]
fn serial_corruption_and_a_torn_frame_resynchronise() {
    let _g = serial_guard();
    let to_loop = vec![Fault::CorruptCrc { at: 300 }, Fault::Tear { at: 600 }];
    let to_target = vec![Fault::CorruptCrc { at: 500 }, Fault::WrongVersion { at: 700 }];
    let cable = PtyCable::start(to_loop, to_target);
    let target = spawn(
        TARGET,
        &[s("--serial"), cable.target_tty.display().to_string(), s("--duration"), s(60)],
    );
    std::thread::sleep(Duration::from_millis(100));
    let lp = spawn(
        LOOP,
        &[
            s("--serial"),
            cable.loop_tty.display().to_string(),
            s("--duration"),
            s(1.5),
            s("--stale-periods"),
            s(100),
        ],
    );
    let out = wait(lp, Duration::from_secs(20));
    common::sigterm(&target);
    let tout = wait(target, Duration::from_secs(10));
    let (up, down) = cable.finish();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let (rep, tgt) = (json(&out), json(&tout));
    assert_eq!((down.corrupted, down.torn, up.corrupted, up.reversioned), (1, 1, 1, 1));
    assert_eq!(down.spoiled.len() as u64, 2 + down.overflowed);
    // The corrupted state fails its CRC; the torn one plus the start of the next make one failed
    // candidate; the decoder then finds the next frame's magic inside it. Two gaps.
    assert!(n(&rep, "dropped.crc") >= 2.0, "{rep:#}");
    assert!(n(&rep, "dropped.serial_skipped_bytes") > 0.0);
    assert!(n(&rep, "states_lost") >= 2.0, "{rep:#}");
    assert_eq!(n(&tgt, "dropped.crc"), 1.0, "{tgt:#}");
    assert_eq!(n(&tgt, "dropped.version"), 1.0);
    assert_eq!(n(&rep, "steps"), 1500.0);
}

#[test]
fn killing_the_target_makes_the_loop_command_zero_and_report() {
    let _g = serial_guard();
    let (t_addr, l_addr) = (free_addr(), free_addr());
    let proxy = Proxy::start(l_addr, t_addr, vec![], vec![]);
    let mut target = spawn(
        TARGET,
        &[s("--udp"), s(t_addr), s("--peer"), s(proxy.target_side), s("--duration"), s(60)],
    );
    let lp = spawn(
        LOOP,
        &[s("--udp"), s(proxy.loop_side), s("--bind"), s(l_addr), s("--duration"), s(10)],
    );
    std::thread::sleep(Duration::from_secs(1));
    target.kill().unwrap();
    let _ = target.wait();
    let out = wait(lp, Duration::from_secs(10));
    let (up, _) = proxy.finish();
    assert_eq!(
        out.status.code(),
        Some(3),
        "stale target exits 3: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let rep = json(&out);
    assert_eq!(rep["exit_reason"], "stale_target");
    assert!(n(&rep, "steps") > 300.0 && n(&rep, "steps") < 2000.0, "{rep:#}");
    assert!(n(&rep, "cycles_without_state") >= 10.0);
    assert_eq!(n(&rep, "zero_commands_attempted"), 3.0);
    assert_eq!(up.last_tau, Some(0.0), "the last command sent must be zero torque");
}

#[test]
fn killing_the_loop_trips_the_target_watchdog_to_zero_torque() {
    let _g = serial_guard();
    let (t_addr, l_addr) = (free_addr(), free_addr());
    let target = spawn(TARGET, &[s("--udp"), s(t_addr), s("--peer"), s(l_addr), s("--duration"), s(2)]);
    let mut lp = spawn(
        LOOP,
        &[
            s("--udp"),
            s(t_addr),
            s("--bind"),
            s(l_addr),
            s("--controller"),
            s("pppd"),
            s("--duration"),
            s(10),
        ],
    );
    std::thread::sleep(Duration::from_millis(900));
    lp.kill().unwrap();
    let _ = lp.wait();
    let tout = wait(target, Duration::from_secs(10));
    let tgt = json(&tout);
    assert!(n(&tgt, "commands_applied") > 300.0, "{tgt:#}");
    // The killed loop's silence is the controller leaving, not a dropout.
    assert_eq!(n(&tgt, "watchdog_trips_controller_left"), 1.0, "{tgt:#}");
    assert_eq!(tgt["final"]["watchdog_tripped"], true);
    assert_eq!(n(&tgt, "final.tau"), 0.0);
    assert!(n(&tgt, "zero_torque_after_us_max") <= 6000.0, "{tgt:#}");
}

#[test]
fn sigint_stops_the_loop_with_zero_torque_and_a_report() {
    let _g = serial_guard();
    let (t_addr, l_addr) = (free_addr(), free_addr());
    let proxy = Proxy::start(l_addr, t_addr, vec![], vec![]);
    let target = spawn(
        TARGET,
        &[s("--udp"), s(t_addr), s("--peer"), s(proxy.target_side), s("--duration"), s(60)],
    );
    let lp = spawn(
        LOOP,
        &[s("--udp"), s(proxy.loop_side), s("--bind"), s(l_addr), s("--duration"), s(10)],
    );
    std::thread::sleep(Duration::from_millis(800));
    sigint(&lp);
    let out = wait(lp, Duration::from_secs(10));
    std::thread::sleep(Duration::from_millis(20));
    common::sigterm(&target);
    let tout = wait(target, Duration::from_secs(10));
    let (up, _) = proxy.finish();
    assert!(out.status.success());
    let rep = json(&out);
    assert_eq!(rep["exit_reason"], "signal");
    assert_eq!(n(&json(&tout), "final.last_command_tau"), 0.0);
    assert!(n(&rep, "steps") > 300.0 && n(&rep, "steps") < 5000.0);
    assert_eq!(n(&rep, "zero_commands_sent"), 3.0);
    assert_eq!(up.last_tau, Some(0.0));
    let tgt = json(&tout);
    assert_eq!(n(&tgt, "final.tau"), 0.0);
}

#[test]
fn bad_usage_is_named() {
    let out = std::process::Command::new(LOOP)
        .args(["--udp", "127.0.0.1:1", "--controller", "pid"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--controller pid: must be one of RLTDE, PPPD, MLTDE, Proposed"));
    // A controller parameter is checked before anything starts (no target is there to answer).
    for (param, err) in [
        (
            "kc2_max=-1",
            "--param kc2_max=-1: RLTDE refuses it: parameter `kc2_max[0]` = -1: must be finite and ≥ 0",
        ),
        ("eta0=1", "--param eta0=1: `eta0` is not a parameter of RLTDE"),
        ("kc2_max=big", "--param kc2_max=big: `kc2_max` must be a number"),
    ] {
        let t0 = std::time::Instant::now();
        let out = std::process::Command::new(LOOP)
            .args([
                "--udp",
                "127.0.0.1:1",
                "--controller",
                "rltde",
                "--param",
                param,
                "--startup-timeout",
                "30",
            ])
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2));
        assert!(
            String::from_utf8_lossy(&out.stderr).contains(err),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(t0.elapsed() < Duration::from_secs(20), "refused only after the start-up wait");
    }
    let out = std::process::Command::new(TARGET).args(["--udp", "127.0.0.1:0"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--peer: ADDR is required with --udp"));
    let out = std::process::Command::new(LOOP)
        .args(["--udp", &free_addr().to_string(), "--startup-timeout", "0.2", "--rt", "off"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("no valid state from the target"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let out = std::process::Command::new(TARGET).args(["--serial", "/dev/null"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("/dev/null is not a terminal device"));
}

#[test]
fn sigint_before_the_first_state_stops_the_loop_with_a_report() {
    let _g = serial_guard();
    // No target: the loop is still waiting for its first state when SIGINT comes.
    let lp = spawn(
        LOOP,
        &[s("--udp"), s(free_addr()), s("--startup-timeout"), s(30), s("--rt"), s("off")],
    );
    std::thread::sleep(Duration::from_millis(500));
    sigint(&lp);
    let out = wait(lp, Duration::from_secs(5));
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let rep = json(&out);
    assert_eq!(rep["exit_reason"], "signal", "{rep:#}");
    assert_eq!(n(&rep, "steps"), 0.0);
    assert_eq!(n(&rep, "zero_commands_attempted"), 3.0);
}

#[test]
fn the_sigint_tests_pass_when_started_with_sigint_ignored() {
    let _g = serial_guard();
    common::rerun_with_sigint_ignored(&[
        "sigint_stops_the_loop_with_zero_torque_and_a_report",
        "sigint_before_the_first_state_stops_the_loop_with_a_report",
    ]);
}
