//! Issue 12 against the real binaries: a closed stdout, bad output paths, absurd numbers and
//! unbounded safety settings are each met with the rule they broke (or handled), never a panic.

mod common;

use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use common::{free_addr, s, serial_guard, sigint, spawn, tmp, wait, LOOP, TARGET};

/// Runs `bin` with `args` and its stdout's reader already gone (as `| head -c0` would leave it).
fn spawn_stdout_closed(bin: &str, args: &[String]) -> std::process::Child {
    let mut child = common::command(bin)
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    child
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn refused(bin: &str, args: &[&str], expect: &str) {
    let t0 = Instant::now();
    // A value that is accepted would start a run: killed (and failed) after 10 s.
    let out = wait(spawn(bin, &args.iter().map(s).collect::<Vec<_>>()), Duration::from_secs(10));
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
    assert!(err.contains(expect), "{args:?}: expected {expect:?} in: {err}");
    assert!(!err.contains("panicked"), "{err}");
    // Refused before any work: no start-up wait, no run.
    assert!(t0.elapsed() < Duration::from_secs(5), "{args:?} took {:?}", t0.elapsed());
}

#[test]
fn the_sigint_test_passes_when_started_with_sigint_ignored() {
    let _g = serial_guard();
    common::rerun_with_sigint_ignored(&["a_closed_stdout_loses_no_report_and_panics_neither_binary"]);
}

#[test]
fn a_closed_stdout_loses_no_report_and_panics_neither_binary() {
    let _g = serial_guard();
    let json_path = tmp("closed-stdout-target.json");
    let _ = std::fs::remove_file(&json_path);
    let (a, b) = (free_addr(), free_addr());
    let target = spawn_stdout_closed(
        TARGET,
        &[
            s("--udp"),
            s(a),
            s("--peer"),
            s(b),
            s("--duration"),
            s(0.3),
            s("--rt"),
            s("off"),
            s("--json"),
            s(json_path.display()),
        ],
    );
    let out = wait(target, Duration::from_secs(10));
    assert!(out.status.success(), "{:?}: {}", out.status, stderr(&out));
    assert!(!stderr(&out).contains("panicked"), "{}", stderr(&out));
    let rep: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json_path).unwrap()).unwrap();
    assert_eq!(rep["exit_reason"], "duration");

    let report_path = tmp("closed-stdout-loop.json");
    let _ = std::fs::remove_file(&report_path);
    let lp = spawn_stdout_closed(
        LOOP,
        &[
            s("--udp"),
            s(free_addr()),
            s("--startup-timeout"),
            s(30),
            s("--rt"),
            s("off"),
            s("--report"),
            s(report_path.display()),
        ],
    );
    std::thread::sleep(Duration::from_millis(500));
    sigint(&lp);
    let out = wait(lp, Duration::from_secs(10));
    assert!(out.status.success(), "{:?}: {}", out.status, stderr(&out));
    assert!(!stderr(&out).contains("panicked"), "{}", stderr(&out));
    let rep: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&report_path).unwrap()).unwrap();
    assert_eq!(rep["exit_reason"], "signal");

    for bin in [LOOP, TARGET] {
        let out = wait(spawn_stdout_closed(bin, &[s("--help")]), Duration::from_secs(5));
        assert!(out.status.success(), "{bin} --help: {:?} {}", out.status, stderr(&out));
    }
}

#[test]
fn bad_output_paths_are_refused_before_any_work() {
    let dir = tmp("");
    let missing = dir.join("no-such-folder").join("r.json");
    let (missing, dir) = (missing.display().to_string(), dir.display().to_string());
    let peer = free_addr().to_string();
    // A 30 s start-up wait that must never begin.
    let run = ["--udp", &peer, "--startup-timeout", "30", "--rt", "off"];
    refused(
        LOOP,
        &[&run[..], &["--report", &missing]].concat(),
        &format!("--report {missing}: the folder"),
    );
    refused(
        LOOP,
        &[&run[..], &["--log", &dir]].concat(),
        &format!("--log {dir}: is a directory"),
    );
    let (a, b) = (free_addr().to_string(), free_addr().to_string());
    refused(
        TARGET,
        &["--udp", &a, "--peer", &b, "--duration", "30", "--rt", "off", "--json", &missing],
        &format!("--json {missing}: the folder"),
    );
}

#[test]
fn absurd_numbers_get_the_rule_they_broke() {
    let peer = free_addr().to_string();
    let lp = |flag: &str, v: &str, rule: &str| {
        refused(LOOP, &["--udp", &peer, "--rt", "off", flag, v], &format!("{flag} {v}: {rule}"));
    };
    lp("--startup-timeout", "1e300", "must be a number of seconds in (0, 3600]");
    lp("--duration", "1e12", "must be a number of seconds in (0, 86400]");
    lp("--stale-periods", "4294967296", "must be an integer in 1..=100000");
    lp("--stale-periods", "100001", "must be an integer in 1..=100000");
    lp("--watchdog-us", "4294967296", "must be an integer in 1000..=1000000 µs");
    lp("--phase-us", "18446744073709551616", "must be an integer in 0..=900 µs");
    lp("--priority", "1e3", "must be an integer in 1..=99");
    let (a, b) = (free_addr().to_string(), free_addr().to_string());
    let tg = |flag: &str, v: &str, rule: &str| {
        refused(
            TARGET,
            &["--udp", &a, "--peer", &b, "--rt", "off", flag, v],
            &format!("{flag} {v}: {rule}"),
        );
    };
    tg("--duration", "1e300", "must be a number of seconds in (0, 604800]");
    tg("--spin-us", "4294967296000", "must be an integer in 0..=1000 µs");
    tg("--cmd-spin-us", "501", "must be an integer in 0..=500 µs");
    tg("--priority", "100", "must be an integer in 1..=99");
}

#[test]
fn safety_settings_have_documented_maxima() {
    let (a, b) = (free_addr().to_string(), free_addr().to_string());
    let tg = |flag: &str, v: &str, rule: &str| {
        refused(
            TARGET,
            &["--udp", &a, "--peer", &b, "--rt", "off", flag, v],
            &format!("{flag} {v}: {rule}"),
        );
    };
    tg("--ramp-ms", "1e300", "must be a number of milliseconds in [0, 100]");
    tg("--ramp-ms", "100.5", "must be a number of milliseconds in [0, 100]");
    tg("--watchdog-periods", "4294967295", "must be an integer in 1..=1000 (periods)");
    tg("--watchdog-periods", "1001", "must be an integer in 1..=1000 (periods)");
    // The maxima themselves are accepted (and said in --help).
    let out = Command::new(TARGET)
        .args([
            "--udp",
            &a,
            "--peer",
            &b,
            "--rt",
            "off",
            "--duration",
            "0.05",
            "--ramp-ms",
            "100",
            "--watchdog-periods",
            "1000",
        ])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    let help = String::from_utf8_lossy(&Command::new(TARGET).arg("--help").output().unwrap().stdout).into_owned();
    assert!(
        help.lines().any(|l| l.contains("--watchdog-periods N") && l.contains("(1..=1000;"))
            && help.lines().any(|l| l.contains("--ramp-ms MS") && l.contains("(ms, 0..=100)")),
        "{help}"
    );
}

#[test]
fn a_udp_peer_on_port_0_is_refused_naming_the_option() {
    refused(
        LOOP,
        &["--udp", "127.0.0.1:0", "--rt", "off"],
        "--udp 127.0.0.1:0: the peer's port must be in 1..=65535",
    );
    let a = free_addr().to_string();
    refused(
        TARGET,
        &["--udp", &a, "--peer", "127.0.0.1:0", "--rt", "off"],
        "--peer 127.0.0.1:0: the peer's port must be in 1..=65535",
    );
}
