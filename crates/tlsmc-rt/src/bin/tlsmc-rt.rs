//! `tlsmc-rt`: runs one of the four controllers at 1 kHz against a joint-1 target over UDP or a
//! serial line, logs every step, and writes a JSON report (stdout and `--report`).

use std::path::PathBuf;
use std::process::ExitCode;

use tlsmc_core::scenario::ControllerKind;
use tlsmc_rt::cli::{check_output, emit_json, open_link, print_stdout, Args};
use tlsmc_rt::control::run_loop;
use tlsmc_rt::log::{spawn_logger, LOG_WIDTH};
use tlsmc_rt::loop_state::{MAX_DURATION_S, MAX_STALE_PERIODS, MAX_STARTUP_TIMEOUT_S};
use tlsmc_rt::ring::ring;
use tlsmc_rt::rtsys::{alloc_count, make_realtime, stop_flag};
use tlsmc_rt::{Error, ExitReason, LoopConfig};

/// Counts allocations so the loop can report that it made none after start-up.
#[global_allocator]
static GLOBAL: alloc_count::Counting = alloc_count::Counting;

const USAGE: &str = "usage: tlsmc-rt (--udp 127.0.0.1:PORT [--bind 127.0.0.1:PORT] | --serial /dev/pts/N [--baud 921600])
       [--controller proposed|rltde|mltde|pppd] [--duration 10] [--log samples.csv] [--report report.json]
       [--phase-us 150] [--spin-us 400] [--stale-periods 10] [--watchdog-us 3000] [--startup-timeout 5]
       [--no-rt] [--priority 80]
limits: --duration ≤ 86400 s, --stale-periods 1..=100000, --startup-timeout ≤ 3600 s, --watchdog-us 1000..=1000000
stdout: the JSON report (written to --report first; a closed stdout is not an error)
exit status: 0 run completed or stopped by SIGINT/SIGTERM, 3 target went stale, 2 bad usage or no target,
       4 the target did not follow our run (watchdog on, or another run or none) for more than 5 % of the steps";

const FLAGS: &[&str] = &[
    "udp",
    "bind",
    "serial",
    "baud",
    "controller",
    "duration",
    "log",
    "report",
    "phase-us",
    "spin-us",
    "stale-periods",
    "watchdog-us",
    "startup-timeout",
    "no-rt",
    "priority",
    "help",
];

fn run() -> Result<ExitCode, Error> {
    let args = Args::parse(std::env::args().skip(1), &["no-rt", "help"])?;
    if args.has("help") {
        print_stdout(USAGE)?;
        return Ok(ExitCode::SUCCESS);
    }
    args.only(FLAGS)?;
    let mut cfg = LoopConfig::default();
    if let Some(name) = args.str("controller") {
        cfg.kind = ControllerKind::parse(name)
            .ok_or_else(|| Error::config("--controller", name, "must be one of proposed, rltde, mltde, pppd"))?;
    }
    if let Some(d) = args.get::<f64>("duration", &format!("must be a number of seconds in (0, {MAX_DURATION_S}]"), |d| {
        d.is_finite() && *d > 0.0 && *d <= MAX_DURATION_S
    })? {
        cfg.duration = d;
    }
    let us =
        |name: &str, lo: u64, hi: u64| args.get::<u64>(name, &format!("must be an integer in {lo}..={hi} µs"), |v| (lo..=hi).contains(v));
    if let Some(v) = us("phase-us", 0, 900)? {
        cfg.phase_ns = v * 1000;
    }
    if let Some(v) = us("spin-us", 0, 1000)? {
        cfg.spin_ns = v * 1000;
    }
    if let Some(v) = args.get::<u32>("watchdog-us", "must be an integer in 1000..=1000000 µs", |v| {
        (1000..=1_000_000).contains(v)
    })? {
        cfg.watchdog_us = v;
    }
    let stale_rule = format!("must be an integer in 1..={MAX_STALE_PERIODS}");
    if let Some(v) = args.get::<u32>("stale-periods", &stale_rule, |v| (1..=MAX_STALE_PERIODS).contains(v))? {
        cfg.stale_periods = v;
    }
    let startup_rule = format!("must be a number of seconds in (0, {MAX_STARTUP_TIMEOUT_S}]");
    if let Some(s) = args.get::<f64>("startup-timeout", &startup_rule, |s| {
        s.is_finite() && *s > 0.0 && *s <= MAX_STARTUP_TIMEOUT_S
    })? {
        cfg.startup_timeout_ns = (s * 1e9) as u64;
    }
    let priority = args
        .get::<i32>("priority", "must be 1..=99", |p| (1..=99).contains(p))?
        .unwrap_or(80);
    let report_path = args.str("report").map(PathBuf::from);
    let log_path = args.str("log").map(PathBuf::from);
    // Output paths are checked before any work: a bad one must not lose a whole run.
    for (flag, p) in [("--report", &report_path), ("--log", &log_path)] {
        if let Some(p) = p {
            check_output(flag, p)?;
        }
    }

    let mut link = open_link(&args, "bind", "udp", false)?;
    let stop = stop_flag().map_err(|e| Error::io("cannot install signal handlers", e))?;
    // A ring of 4 s of rows at 1 kHz; the logger drains it every 5 ms.
    let (mut tx, rx) = ring::<LOG_WIDTH>(4096);
    let logger = spawn_logger(rx, log_path.as_deref()).map_err(|e| Error::io("sample log", e))?;
    eprintln!("tlsmc-rt: {} on {} for {} s", cfg.kind.name(), link.describe(), cfg.duration);
    // Only this thread goes real-time; the logger keeps normal priority.
    let rt = if args.has("no-rt") {
        serde_json::json!("not requested (--no-rt)")
    } else {
        make_realtime(priority, "tlsmc-rt").to_json()
    };
    let result = run_loop(&cfg, link.as_mut(), &stop, &mut tx, rt);
    drop(tx);
    let rows = match logger.join() {
        Ok(Ok(n)) => Some(n),
        Ok(Err(e)) => {
            eprintln!("tlsmc-rt: sample log failed: {e}");
            None
        }
        Err(_) => None,
    };
    let mut report = result?;
    report.log_rows_written = rows;
    emit_json(&report.to_json("loop"), report_path.as_ref())?;
    Ok(match report.exit_reason {
        ExitReason::Duration | ExitReason::Signal if !report.in_control() => {
            eprintln!(
                "tlsmc-rt: the target did not follow our run in {} states of {} steps (its watchdog on in {}): it did not apply our commands",
                report.states_not_ours, report.steps, report.watchdog_states
            );
            ExitCode::from(4)
        }
        ExitReason::Duration | ExitReason::Signal => ExitCode::SUCCESS,
        ExitReason::StaleTarget => {
            eprintln!(
                "tlsmc-rt: the target went stale (no state for {} periods); zero torque sent",
                cfg.stale_periods
            );
            ExitCode::from(3)
        }
    })
}

fn main() -> ExitCode {
    match run() {
        Ok(c) => c,
        Err(e) => {
            eprintln!("tlsmc-rt: {e}\n{USAGE}");
            ExitCode::from(2)
        }
    }
}
