//! `tlsmc-target`: the virtual target in real time over UDP or a serial line: the paper's joint 1
//! (docs/model.md §3), or with `--scenario` any scenario's plant (docs/bridge.md, "The virtual
//! target"). Prints its counters as JSON on exit (SIGINT, SIGTERM or `--duration`). `--serial pty`
//! creates a pseudo-terminal and prints `serial-pty: /dev/pts/N` on stderr: the device a
//! controller opens.

use std::path::PathBuf;
use std::process::ExitCode;

use tlsmc_rt::cli::{check_output, emit_json, open_link, print_stdout, priority, rt_mode, target_config, Args};
use tlsmc_rt::options::{target_help, TARGET};
use tlsmc_rt::rtsys::stop_flag;
use tlsmc_rt::scenario::read;
use tlsmc_rt::target::{check_scenario, run_scenario_target, run_target};
use tlsmc_rt::Error;

fn run() -> Result<(), Error> {
    let args = Args::parse_for(std::env::args().skip(1), &TARGET)?;
    for w in args.deprecations() {
        eprintln!("tlsmc-target: warning: {w}");
    }
    if args.has("help") {
        return print_stdout(&target_help());
    }
    let cfg = target_config(&args)?;
    let rt_mode = rt_mode(&args)?;
    let priority = priority(&args)?;
    let json = args.str("json").map(PathBuf::from);
    if let Some(p) = &json {
        check_output("--json", p)?;
    }
    // Read and checked before the link opens: a scenario the target cannot run sends nothing.
    let scenario = match args.str("scenario") {
        None => None,
        Some(spec) => {
            let r = read(spec, "--scenario")?;
            check_scenario(&r, "--scenario")?;
            Some(r)
        }
    };
    let mut link = open_link(&args, "udp", "peer", true)?;
    let stop = stop_flag().map_err(|e| Error::io("cannot install signal handlers", e))?;
    match &scenario {
        None => eprintln!("tlsmc-target: {} ready", link.describe()),
        Some(r) => eprintln!(
            "tlsmc-target: {} ready: scenario {} ({} joints)",
            link.describe(),
            r.scenario.name(),
            r.scenario.joints()
        ),
    }
    let rt = rt_mode.apply(priority, "tlsmc-target");
    let report = match &scenario {
        None => run_target(&cfg, link.as_mut(), &stop, rt),
        Some(r) => run_scenario_target(&cfg, &r.scenario, link.as_mut(), &stop, rt),
    };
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
