//! Runs as both sides see them, with the real binaries over real UDP on 127.0.0.1: consecutive
//! runs against a target that stays up are each recognised (a fresh run id) and in control, and
//! SIGTERM, before the first state or mid-run, still sends zero torque and writes the report.

mod common;

use std::time::Duration;

use common::{free_addr, json, s, serial_guard, sigterm, spawn, tmp, wait, LOOP, TARGET};
use serde_json::Value;

fn n(v: &Value, path: &str) -> f64 {
    let mut cur = v;
    for k in path.split('.') {
        cur = &cur[k];
    }
    cur.as_f64().unwrap_or_else(|| panic!("{path} missing or not a number in {v:#}"))
}

#[test]
fn consecutive_runs_against_a_target_that_stays_up_are_each_in_control() {
    let _g = serial_guard();
    let (t_addr, l_addr) = (free_addr(), free_addr());
    let target = spawn(
        TARGET,
        &[
            s("--udp"),
            s(t_addr),
            s("--peer"),
            s(l_addr),
            s("--duration"),
            s(120),
            s("--rt"),
            s("off"),
        ],
    );
    let mut reports = Vec::new();
    for duration in [1.5, 1.0] {
        let out = wait(
            spawn(
                LOOP,
                &[
                    s("--udp"),
                    s(t_addr),
                    s("--bind"),
                    s(l_addr),
                    s("--duration"),
                    s(duration),
                    // This VM can stall a process for ~100 ms now and then; this test is about runs.
                    s("--stale-periods"),
                    s(1000),
                    // The longest watchdog: the next run, started well within a second, is
                    // followed at once only because this one's last command ended it.
                    s("--watchdog-us"),
                    s(1_000_000),
                    s("--rt"),
                    s("off"),
                ],
            ),
            Duration::from_secs(60),
        );
        let rep = json(&out);
        assert_eq!(out.status.code(), Some(0), "{rep:#}\n{}", String::from_utf8_lossy(&out.stderr));
        assert_eq!(rep["in_control"], true, "{rep:#}");
        // A start costs a state or more (before our first command arrives), never 5 %.
        assert!(n(&rep, "states_not_ours") < 0.05 * n(&rep, "steps"), "{rep:#}");
        assert_eq!(n(&rep, "steps"), duration * 1000.0);
        reports.push(rep);
    }
    sigterm(&target);
    let tgt = json(&wait(target, Duration::from_secs(10)));
    let (first, second) = (n(&reports[0], "run_id"), n(&reports[1], "run_id"));
    assert_ne!(first, second, "two runs, one id");
    // The target followed both, the second from its own seq 1; nothing of either was refused.
    assert_eq!((n(&tgt, "runs"), n(&tgt, "run_id")), (2.0, second), "{tgt:#}");
    assert_eq!(n(&tgt, "dropped.stale"), 0.0, "{tgt:#}");
    assert_eq!(n(&tgt, "dropped.old_run") + n(&tgt, "dropped.other_run"), 0.0, "{tgt:#}");
    let sent: f64 = reports.iter().map(|r| n(r, "commands_sent") + n(r, "zero_commands_sent")).sum();
    assert!(n(&tgt, "commands_applied") >= sent - 20.0, "{tgt:#}");
}

/// SIGTERM to `tlsmc-rt`: exit 0, `exit_reason` signal, the report file written, three zero-torque
/// commands sent (the last command the target took is 0 N·m when there is one).
fn sigterm_stops_the_loop(with_target: bool) {
    let _g = serial_guard();
    let (t_addr, l_addr) = (free_addr(), free_addr());
    let target = with_target.then(|| {
        spawn(
            TARGET,
            &[
                s("--udp"),
                s(t_addr),
                s("--peer"),
                s(l_addr),
                s("--duration"),
                s(60),
                s("--rt"),
                s("off"),
            ],
        )
    });
    let report = tmp(&format!("sigterm-{with_target}.json"));
    let _ = std::fs::remove_file(&report);
    let lp = spawn(
        LOOP,
        &[
            s("--udp"),
            s(t_addr),
            s("--bind"),
            s(l_addr),
            s("--duration"),
            s(20),
            s("--startup-timeout"),
            s(30),
            s("--stale-periods"),
            s(1000),
            // This test is about SIGTERM, not the ~100 ms stalls of this VM that trip a 3 ms watchdog.
            s("--watchdog-us"),
            s(100_000),
            s("--report"),
            s(report.display()),
            s("--rt"),
            s("off"),
        ],
    );
    std::thread::sleep(Duration::from_millis(1500));
    sigterm(&lp);
    let out = wait(lp, Duration::from_secs(10));
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let rep: Value = serde_json::from_str(&std::fs::read_to_string(&report).expect("the report file is written")).unwrap();
    assert_eq!(rep, json(&out), "the file and stdout carry one report");
    assert_eq!(rep["exit_reason"], "signal", "{rep:#}");
    assert_eq!(n(&rep, "zero_commands_attempted"), 3.0);
    if let Some(target) = target {
        std::thread::sleep(Duration::from_millis(20));
        sigterm(&target);
        let tgt = json(&wait(target, Duration::from_secs(10)));
        assert!(n(&rep, "steps") > 300.0, "{rep:#}");
        assert_eq!((n(&rep, "zero_commands_sent"), n(&rep, "last_tau")), (3.0, 0.0));
        assert_eq!(n(&tgt, "final.last_command_tau"), 0.0, "{tgt:#}");
    } else {
        assert_eq!(n(&rep, "steps"), 0.0);
    }
}

#[test]
fn sigterm_mid_run_sends_zero_torque_and_writes_the_report() {
    sigterm_stops_the_loop(true);
}

#[test]
fn sigterm_before_the_first_state_still_writes_the_report() {
    sigterm_stops_the_loop(false);
}
