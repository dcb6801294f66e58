//! Issue 22 item 8 against the real binary: two flags naming one file are refused before any
//! work, and a sample log that cannot be written (`/dev/full`) is not an exit 0.

mod common;

use std::time::{Duration, Instant};

use common::{free_addr, json, s, sigint, spawn, tmp, wait, LOOP};
use tlsmc_rt::outputs::EXIT_OUTPUT_FAILED;

#[test]
fn two_outputs_in_one_file_are_refused_before_any_work() {
    let x = tmp("issue22-one-file.out").display().to_string();
    let peer = free_addr().to_string();
    for (a, b) in [("--mcap", "--log"), ("--report", "--log")] {
        let t0 = Instant::now();
        let args = ["--udp", &peer, "--startup-timeout", "30", "--rt", "off", a, &x, b, &x];
        let out = wait(spawn(LOOP, &args.iter().map(s).collect::<Vec<_>>()), Duration::from_secs(10));
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{a} {b}: {err}");
        let named = |one: &str, other: &str| err.contains(&format!("{one} {x}: the same file as {other}"));
        assert!(named(a, b) || named(b, a), "{err}");
        assert!(t0.elapsed() < Duration::from_secs(5));
    }
}

#[test]
fn a_log_on_a_full_device_is_an_output_failure_with_the_report_kept() {
    if !std::path::Path::new("/dev/full").exists() {
        eprintln!("skipped: no /dev/full on this system");
        return;
    }
    let args = [
        "--udp",
        &free_addr().to_string(),
        "--startup-timeout",
        "30",
        "--rt",
        "off",
        "--log",
        "/dev/full",
    ];
    let lp = spawn(LOOP, &args.iter().map(s).collect::<Vec<_>>());
    std::thread::sleep(Duration::from_millis(500));
    sigint(&lp);
    let out = wait(lp, Duration::from_secs(10));
    let err = String::from_utf8_lossy(&out.stderr);
    // Main exited 0 here, the log lost without a word but one line on stderr.
    assert_eq!(out.status.code(), Some(i32::from(EXIT_OUTPUT_FAILED)), "{err}");
    assert!(err.contains("sample log failed"), "{err}");
    assert_eq!(json(&out)["exit_reason"], "signal");
}
