//! `tlsmc-rt`: runs one of the four controllers at 1 kHz against a joint-1 target over UDP or a
//! serial line, logs every step, and writes a JSON report (stdout and `--report`).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use tlsmc_rt::cli::{check_output, emit_json, loop_config, open_link, print_stdout, priority, rt_mode, Args};
use tlsmc_rt::control::run_any;
use tlsmc_rt::log::{spawn_logger, McapLog, ROW_MAX};
use tlsmc_rt::loop_state::{AnyLoop, LoopConfig, LoopState};
use tlsmc_rt::options::{loop_help, LOOP, PARAM};
use tlsmc_rt::report::window_warning;
use tlsmc_rt::ring::ring;
use tlsmc_rt::rtsys::{alloc_count, stop_flag};
use tlsmc_rt::{Error, ExitReason};

/// Counts allocations so the loop can report that it made none after start-up.
#[global_allocator]
static GLOBAL: alloc_count::Counting = alloc_count::Counting;

fn run() -> Result<ExitCode, Error> {
    let args = Args::parse_for(std::env::args().skip(1), &LOOP)?;
    for w in args.deprecations() {
        eprintln!("tlsmc-rt: warning: {w}");
    }
    if args.has("help") {
        print_stdout(&loop_help())?;
        return Ok(ExitCode::SUCCESS);
    }
    let mut cfg = loop_config(&args)?;
    // Built (and so checked) before any file or socket is opened: a scenario the loop cannot run
    // is refused before anything is sent.
    let st = build_loop(&args, &mut cfg)?;
    let rt_mode = rt_mode(&args)?;
    let priority = priority(&args)?;
    let out = args.str("out").map(PathBuf::from);
    if let Some(d) = &out {
        std::fs::create_dir_all(d).map_err(|e| Error::config("--out", d.display(), format!("cannot create the folder ({e})")))?;
    }
    // `--report`, `--log`, `--mcap` win over the files `--out` names.
    let path = |flag: &str, file: &str| args.str(flag).map(PathBuf::from).or_else(|| out.as_ref().map(|d| d.join(file)));
    let report_path = path("report", "report.json");
    let log_path = path("log", "samples.csv");
    let mcap_path = args.str("mcap").map(PathBuf::from);
    // Output paths are checked before any work: a bad one must not lose a whole run.
    for (flag, p) in [("--report", &report_path), ("--log", &log_path), ("--mcap", &mcap_path)] {
        if let Some(p) = p {
            check_output(flag, p)?;
        }
    }
    let named: Vec<(&str, &Path)> = [("--report", &report_path), ("--log", &log_path), ("--mcap", &mcap_path)]
        .into_iter()
        .filter_map(|(flag, p)| p.as_deref().map(|p| (flag, p)))
        .collect();
    tlsmc_rt::outputs::check_distinct(&named)?;
    if let Some(w) = window_warning(cfg.duration, cfg.window) {
        eprintln!("tlsmc-rt: warning: {w}");
    }

    let mut link = open_link(&args, "bind", "udp", false)?;
    let st = relink(st, link.describe());
    let stop = stop_flag().map_err(|e| Error::io("cannot install signal handlers", e))?;
    // A ring of 4 s of rows at 1 kHz; the logger drains it every 5 ms.
    let (mut tx, rx) = ring::<ROW_MAX>(4096);
    let mcap = match &mcap_path {
        Some(p) => Some(
            McapLog::create(p, cfg.kind.name(), st.gain_names(), &st.params_json(), st.joints()).map_err(|e| Error::io("MCAP log", e))?,
        ),
        None => None,
    };
    let logger = spawn_logger(rx, log_path.as_deref(), mcap, st.layout()).map_err(|e| Error::io("sample log", e))?;
    eprintln!(
        "tlsmc-rt: {} on {} for {} s ({}, {} joint{})",
        cfg.kind.name(),
        link.describe(),
        cfg.duration,
        args.str("scenario").unwrap_or("experiment"),
        st.joints(),
        if st.joints() == 1 { "" } else { "s" }
    );
    // Only this thread goes real-time; the logger keeps normal priority.
    let rt = rt_mode.apply(priority, "tlsmc-rt");
    let result = run_any(st, link.as_mut(), &stop, &mut tx, rt);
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
    if rows.is_none() && (log_path.is_some() || mcap_path.is_some()) {
        // The run and its report are whole, the samples are not: not a success.
        return Ok(ExitCode::from(tlsmc_rt::outputs::EXIT_OUTPUT_FAILED));
    }
    Ok(exit_code(&report, cfg.stale_periods))
}

/// The exit status of a run that reported `report`, its reason said on stderr.
fn exit_code(report: &tlsmc_rt::LoopReport, stale_periods: u32) -> ExitCode {
    match report.exit_reason {
        ExitReason::Duration | ExitReason::Signal if !report.in_control() => {
            eprintln!(
                "tlsmc-rt: the target did not follow our run in {} states of {} steps (its watchdog on in {}): it did not apply our commands",
                report.states_not_ours, report.steps, report.watchdog_states
            );
            ExitCode::from(tlsmc_rt::report::EXIT_NOT_IN_CONTROL)
        }
        ExitReason::Duration | ExitReason::Signal => ExitCode::SUCCESS,
        ExitReason::StaleTarget => {
            eprintln!("tlsmc-rt: the target went stale (no state for {stale_periods} periods); zero torque sent");
            ExitCode::from(ExitReason::StaleTarget.exit_status())
        }
        ExitReason::ForeignCommand => {
            let why = report.foreign.map(|f| f.describe()).unwrap_or_default();
            eprintln!("tlsmc-rt: the target applies a command we did not send ({why}); zero torque sent, run ended");
            ExitCode::from(ExitReason::ForeignCommand.exit_status())
        }
        ExitReason::LinkStop => {
            eprintln!(
                "tlsmc-rt: the link stopped the run ({}); zero torque sent",
                report.link_stop["what"]
            );
            ExitCode::from(ExitReason::LinkStop.exit_status())
        }
        ExitReason::TargetRestarted => {
            eprintln!(
                "tlsmc-rt: the target restarted under the run (boot id {:#x}, now {:#x}); zero torque sent, run ended",
                report.target_boot.unwrap_or(0),
                report.target_boot_new.unwrap_or(0)
            );
            ExitCode::from(ExitReason::TargetRestarted.exit_status())
        }
    }
}

/// The loop the flags ask for: the experiment, or `--scenario`'s (read by
/// [`tlsmc_rt::scenario::read`]: the core's built-ins here, a file or a Python built-in through
/// `tlsmc export-json`); its duration unless `--duration` is given, which `cfg` then takes.
fn build_loop(args: &Args, cfg: &mut LoopConfig) -> Result<AnyLoop, Error> {
    let Some(spec) = args.str("scenario") else {
        return Ok(LoopState::new(cfg, "")?.into());
    };
    let resolved = tlsmc_rt::scenario::read(spec, "--scenario")?;
    if !args.has("duration") {
        cfg.duration = tlsmc_core::on_any_scenario!(&resolved.scenario, s => s.config.duration);
    }
    let params: Vec<&str> = args.all("param").collect();
    AnyLoop::from_scenario(cfg, &resolved.scenario, &params, &PARAM, "")
}

/// `st` with its report naming the link it runs on.
fn relink(mut st: AnyLoop, link: String) -> AnyLoop {
    st.report_mut().link = link;
    st
}

fn main() -> ExitCode {
    match run() {
        Ok(c) => c,
        Err(e) => {
            eprintln!("tlsmc-rt: {e}\n(tlsmc-rt --help lists the options)");
            ExitCode::from(2)
        }
    }
}
