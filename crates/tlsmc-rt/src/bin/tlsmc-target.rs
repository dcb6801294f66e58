//! `tlsmc-target`: the virtual joint-1 target (docs/model.md §3) in real time over UDP or a serial line.
//! Prints its counters as JSON on exit (SIGINT, SIGTERM or `--duration`). `--serial pty` creates a
//! pseudo-terminal and prints `serial-pty: /dev/pts/N` on stderr: the device a controller opens.

use std::path::PathBuf;
use std::process::ExitCode;

use tlsmc_rt::cli::{check_output, emit_json, open_link, print_stdout, priority, target_help, Args, RtMode, TARGET_OPTIONS};
use tlsmc_rt::rtsys::stop_flag;
use tlsmc_rt::target::{
    duration_rule, ramp_rule, run_target, watchdog_periods_rule, TargetConfig, MAX_RAMP_MS, MAX_TARGET_DURATION_S, MAX_WATCHDOG_PERIODS,
};
use tlsmc_rt::Error;

fn run() -> Result<(), Error> {
    let args = Args::parse_for(std::env::args().skip(1), TARGET_OPTIONS)?;
    if args.has("help") {
        return print_stdout(&target_help());
    }
    let mut cfg = TargetConfig {
        duration: args.get::<f64>("duration", &duration_rule(), |d| {
            d.is_finite() && *d > 0.0 && *d <= MAX_TARGET_DURATION_S
        })?,
        ..TargetConfig::default()
    };
    if let Some(n) = args.get::<u32>("watchdog-periods", &watchdog_periods_rule(), |n| {
        (1..=MAX_WATCHDOG_PERIODS).contains(n)
    })? {
        cfg.watchdog_periods = n;
    }
    if let Some(ms) = args.get::<f64>("ramp-ms", &ramp_rule(), |m| m.is_finite() && (0.0..=MAX_RAMP_MS).contains(m))? {
        cfg.ramp_ns = (ms * 1e6).round() as u64;
    }
    if let Some(us) = args.get::<u64>("spin-us", "must be an integer in 0..=1000 µs", |v| *v <= 1000)? {
        cfg.spin_ns = us * 1000;
    }
    if let Some(us) = args.get::<u64>("cmd-spin-us", "must be an integer in 0..=500 µs", |v| *v <= 500)? {
        cfg.cmd_spin_ns = us * 1000;
    }
    cfg.check(|n| format!("--{}", n.replace('_', "-")))?;
    let rt_mode = RtMode::from_args(&args)?;
    let priority = priority(&args)?;
    let json = args.str("json").map(PathBuf::from);
    if let Some(p) = &json {
        check_output("--json", p)?;
    }
    let mut link = open_link(&args, "udp", "peer", true)?;
    let stop = stop_flag().map_err(|e| Error::io("cannot install signal handlers", e))?;
    eprintln!("tlsmc-target: {} ready", link.describe());
    let rt = rt_mode.apply(priority, "tlsmc-target");
    let report = run_target(&cfg, link.as_mut(), &stop, rt);
    emit_json(&report.to_json(), json.as_ref())
}

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("tlsmc-target: {e}\n(tlsmc-target --help lists the options)");
            ExitCode::from(2)
        }
    }
}
