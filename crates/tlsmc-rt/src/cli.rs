//! Command-line plumbing the two binaries share: the one table of each binary's options (names,
//! defaults, help; `tlsmc bridge` and `tlsmc target` spell and default them the same, which a
//! test checks), flag parsing with errors that name the flag, the transport choice, the real-time
//! mode, and writing a JSON report.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::str::FromStr;

use tlsmc_core::scenario::{experiment, ControllerKind, TS};

use crate::error::{Error, Result};
use crate::loop_state::{
    rules, LoopConfig, MAX_DURATION_S, MAX_PHASE_US, MAX_SPIN_US, MAX_STALE_PERIODS, MAX_STARTUP_TIMEOUT_S, PRIORITY, WATCHDOG_US,
};
use crate::rtsys::make_realtime;
use crate::target::{
    cmd_spin_rule, duration_rule, ramp_rule, spin_rule, watchdog_periods_rule, TargetConfig, MAX_CMD_SPIN_US, MAX_RAMP_MS,
    MAX_TARGET_DURATION_S, MAX_TARGET_SPIN_US, MAX_WATCHDOG_PERIODS,
};
use crate::transport::{baud, load_key, Serial, Transport, Udp};

/// One command-line option: the single definition its parser, `--help`, the configuration's
/// default ([`LoopConfig::default`], [`TargetConfig::default`]) and the Python CLI follow (the
/// bindings expose the tables as `_tlsmc.LOOP_OPTIONS` and `_tlsmc.TARGET_OPTIONS`).
pub struct Opt {
    pub name: &'static str,
    /// What the value looks like (`HOST:PORT`); empty for a switch.
    pub value: &'static str,
    /// The default, as typed; empty when there is none. The placeholder says how it is read:
    /// `N` and `US` are integers, `S` and `MS` numbers, `START,END` two numbers.
    pub default: &'static str,
    pub help: &'static str,
}

const fn opt(name: &'static str, value: &'static str, default: &'static str, help: &'static str) -> Opt {
    Opt {
        name,
        value,
        default,
        help,
    }
}

/// Old spellings still accepted, each with the one that replaces it (listed as deprecated in `--help`).
pub const DEPRECATED: &[(&str, &str)] = &[("no-rt", "--rt off")];

/// The options of `tlsmc-rt` (and of `tlsmc bridge`, which adds `--engine`).
/// `--key FILE`, the same on both sides of a link.
const KEY: Opt = opt(
    "key",
    "FILE",
    "",
    "authenticate every frame with the pre-shared key in FILE (64 hex characters, mode 600; docs/safety.md)",
);

pub const LOOP_OPTIONS: &[Opt] = &[
    opt("udp", "HOST:PORT", "", "the target's UDP address"),
    opt("bind", "HOST:PORT", "127.0.0.1:0", "local UDP address"),
    opt("serial", "PATH", "", "a serial device instead of UDP"),
    opt("baud", "N", "921600", "serial baud rate"),
    KEY,
    opt(
        "controller",
        "NAME",
        "proposed",
        "proposed, rltde, mltde or pppd (with the scenario's parameters; without one, experiment's joint 1)",
    ),
    opt(
        "scenario",
        "NAME|FILE",
        "",
        "run a scenario's controller parameters, reference and sensor model, 1 to 7 joints (docs/bridge.md; default: experiment's joint 1)",
    ),
    opt(
        "param",
        "NAME=VALUE",
        "",
        "set one of the controller's parameters (repeat for more; names and rules: docs/bridge.md)",
    ),
    opt(
        "duration",
        "S",
        "10",
        "run length in target samples (s; at most 86400, 3600 from Python; a --scenario's own if not given)",
    ),
    opt(
        "window",
        "START,END",
        "5,8",
        "window of the MA/RMS tracking error (s); a run shorter than END is warned about",
    ),
    opt("phase-us", "US", "150", "deadline after a state's expected arrival (µs, 0..=900)"),
    opt(
        "spin-us",
        "US",
        "400",
        "spin instead of sleeping this long before each deadline (µs, 0..=1000)",
    ),
    opt(
        "stale-periods",
        "N",
        "10",
        "periods without a state: the target is stale, zero torque and stop (1..=100000)",
    ),
    opt(
        "watchdog-us",
        "US",
        "3000",
        "watchdog timeout asked of the target with every command (µs, 1000..=1000000)",
    ),
    opt(
        "startup-timeout",
        "S",
        "5",
        "wait this long for the target's first state (s, at most 3600)",
    ),
    opt(RT_OPTION.name, RT_OPTION.value, RT_OPTION.default, RT_OPTION.help),
    opt(
        PRIORITY_OPTION.name,
        PRIORITY_OPTION.value,
        PRIORITY_OPTION.default,
        PRIORITY_OPTION.help,
    ),
    opt("out", "DIR", "", "write DIR/report.json and DIR/samples.csv"),
    opt("report", "PATH", "", "write the JSON report to PATH"),
    opt("log", "PATH", "", "write every step to PATH as CSV (columns: docs/bridge.md)"),
    opt(
        "mcap",
        "PATH",
        "",
        "write every step to PATH as MCAP, one channel per signal family (PlotJuggler, Foxglove)",
    ),
    opt("help", "", "", "print this help"),
];

/// The options of `tlsmc-target` (and of `tlsmc target`).
pub const TARGET_OPTIONS: &[Opt] = &[
    opt("udp", "HOST:PORT", "", "address to bind"),
    opt("peer", "HOST:PORT", "", "with --udp: the only address commands are accepted from"),
    opt(
        "serial",
        "PATH",
        "",
        "a tty device, or `pty` to create a pseudo-terminal (its path on stderr as `serial-pty: PATH`)",
    ),
    opt("baud", "N", "921600", "serial baud rate"),
    KEY,
    opt(
        "scenario",
        "FILE|NAME",
        "",
        "integrate this scenario's plant (a .json from `tlsmc export-json`, a core built-in, or a TOML file or \
         built-in name resolved by `tlsmc export-json` on PATH); default: the paper's joint-1 target",
    ),
    opt(
        "duration",
        "S",
        "",
        "stop after S seconds (at most 604800; default: run until stopped)",
    ),
    opt(
        "watchdog-periods",
        "N",
        "3",
        "no valid command for N periods ramps torque to zero (1..=1000; a command may ask for another timeout, at most 1 s)",
    ),
    opt(
        "ramp-ms",
        "MS",
        "2",
        "watchdog ramp to zero torque (ms, 0..=100): zero at most 1.1 s after the last command",
    ),
    opt(
        "spin-us",
        "US",
        "50",
        "while a controller is sending, spin this long before each tick (µs, 0..=1000); idle, sleep",
    ),
    opt(
        "cmd-spin-us",
        "US",
        "100",
        "while a controller is sending, also spin ± this long around when its commands arrive (µs, 0..=500; 0: off)",
    ),
    opt("json", "PATH", "", "also write the counters to PATH"),
    opt(RT_OPTION.name, RT_OPTION.value, RT_OPTION.default, RT_OPTION.help),
    opt(
        PRIORITY_OPTION.name,
        PRIORITY_OPTION.value,
        PRIORITY_OPTION.default,
        PRIORITY_OPTION.help,
    ),
    opt("help", "", "", "print this help"),
];

const RT_OPTION: Opt = opt(
    "rt",
    "MODE",
    "auto",
    "real-time privileges: auto (ask for SCHED_FIFO at --priority, locked memory and 1 ns timer slack; \
     warn for each refused) or off; what was granted is in the report",
);
const PRIORITY_OPTION: Opt = opt("priority", "N", "80", "SCHED_FIFO priority with --rt auto (1..=99)");

/// `tlsmc-rt --help`.
pub fn loop_help() -> String {
    usage(
        "usage: tlsmc-rt (--udp HOST:PORT [--bind HOST:PORT] | --serial PATH [--baud N]) [options]

Runs one of the four controllers at 1 kHz against a joint-1 target and prints its JSON report.
The same options, names and defaults as `tlsmc bridge` (docs/bridge.md).",
        LOOP_OPTIONS,
        "stdout: the JSON report (written to --report first; a closed stdout is not an error)
exit status: 0 run completed or stopped by SIGINT/SIGTERM, 3 target went stale, 2 bad usage or no target,
       4 the target did not follow our run (watchdog on, or another run or none) for more than 5 % of the steps,
       5 the target applied a command we did not send (foreign_command), 6 the target restarted (target_restarted)",
    )
}

/// `tlsmc-target --help`.
pub fn target_help() -> String {
    usage(
        "usage: tlsmc-target (--udp HOST:PORT --peer HOST:PORT | --serial PATH [--baud N] | --serial pty) [options]

The virtual joint-1 target in real time. The same options, names and defaults as `tlsmc target`.",
        TARGET_OPTIONS,
        "stdout: the counters as JSON (written to --json first; a closed stdout is not an error)",
    )
}

/// `--help`: `synopsis`, one line per option with its default, the deprecated spellings, `footer`.
pub fn usage(synopsis: &str, opts: &[Opt], footer: &str) -> String {
    use std::fmt::Write;
    let mut s = format!("{synopsis}\n\noptions:\n");
    let col = |name: &str, value: &str| {
        if value.is_empty() {
            format!("--{name}")
        } else {
            format!("--{name} {value}")
        }
    };
    let width = opts.iter().map(|o| col(o.name, o.value).len()).max().unwrap_or(0) + 2;
    for o in opts {
        let default = if o.default.is_empty() {
            String::new()
        } else {
            format!(" (default: {})", o.default)
        };
        let _ = writeln!(s, "  {:width$}{}{default}", col(o.name, o.value), o.help);
    }
    s += "deprecated:\n";
    for (old, new) in DEPRECATED {
        let _ = writeln!(s, "  {:width$}same as {new}", col(old, ""));
    }
    s + footer
}

/// Parsed flags: `--name value` pairs and bare `--name` switches, in order, and the table whose
/// defaults stand in for absent ones.
pub struct Args {
    items: Vec<(String, Option<String>)>,
    opts: &'static [Opt],
}

impl Args {
    /// Splits `argv` (without the program name). `switches` take no value.
    pub fn parse(argv: impl IntoIterator<Item = String>, switches: &[&str]) -> Result<Self> {
        let mut items = Vec::new();
        let mut it = argv.into_iter();
        while let Some(a) = it.next() {
            let Some(name) = a.strip_prefix("--") else {
                return Err(Error::usage(a, "unexpected argument (flags start with --)"));
            };
            let (name, inline) = match name.split_once('=') {
                Some((n, v)) => (n.to_string(), Some(v.to_string())),
                None => (name.to_string(), None),
            };
            if switches.contains(&name.as_str()) {
                if inline.is_some() {
                    return Err(Error::usage(format!("--{name}"), "takes no value"));
                }
                items.push((name, None));
            } else {
                let v = match inline {
                    Some(v) => v,
                    None => it.next().ok_or_else(|| Error::usage(format!("--{name}"), "needs a value"))?,
                };
                items.push((name, Some(v)));
            }
        }
        Ok(Self { items, opts: &[] })
    }

    /// No flags given: every value is `opts`' default.
    pub fn defaults(opts: &'static [Opt]) -> Self {
        Self { items: Vec::new(), opts }
    }

    /// Splits `argv` for the options `opts` (and [`DEPRECATED`] ones) and rejects any other flag;
    /// an absent option has its default in `opts`.
    pub fn parse_for(argv: impl IntoIterator<Item = String>, opts: &'static [Opt]) -> Result<Self> {
        let mut switches: Vec<&str> = opts.iter().filter(|o| o.value.is_empty()).map(|o| o.name).collect();
        switches.extend(DEPRECATED.iter().map(|(old, _)| *old));
        let mut a = Self::parse(argv, &switches)?;
        a.opts = opts;
        if !a.has("help") {
            let known: Vec<&str> = opts.iter().map(|o| o.name).collect();
            a.only(&known)?;
        }
        Ok(a)
    }

    /// What to warn about: each deprecated spelling given (the binary says it, with its name).
    pub fn deprecations(&self) -> Vec<String> {
        DEPRECATED
            .iter()
            .filter(|(old, _)| self.has(old))
            .map(|(old, new)| format!("--{old} is deprecated: use {new}"))
            .collect()
    }

    /// Rejects any flag not in `known` (or [`DEPRECATED`]).
    pub fn only(&self, known: &[&str]) -> Result<()> {
        let known: Vec<&str> = known.iter().copied().chain(DEPRECATED.iter().map(|(old, _)| *old)).collect();
        let known = known.as_slice();
        match self.items.iter().find(|(n, _)| !known.contains(&n.as_str())) {
            Some((n, _)) => Err(Error::usage(
                format!("--{n}"),
                format!(
                    "unknown flag (known: {})",
                    known.iter().map(|k| format!("--{k}")).collect::<Vec<_>>().join(", ")
                ),
            )),
            None => Ok(()),
        }
    }

    pub fn has(&self, name: &str) -> bool {
        self.items.iter().any(|(n, _)| n == name)
    }

    /// Every value of a repeatable `--name`, in order.
    pub fn all<'a>(&'a self, name: &'a str) -> impl Iterator<Item = &'a str> + 'a {
        self.items.iter().filter(move |(n, _)| n == name).filter_map(|(_, v)| v.as_deref())
    }

    /// The value given for `--name` (the last one), if any.
    pub fn str(&self, name: &str) -> Option<&str> {
        self.items.iter().rev().find(|(n, _)| n == name).and_then(|(_, v)| v.as_deref())
    }

    /// The value given for `--name`, else its default in the table, else `None`.
    pub fn value(&self, name: &str) -> Option<&str> {
        self.str(name).or_else(|| default_of(self.opts, name))
    }

    /// The value of `--name` (given, else the table's default) parsed as `T`, or `None` if it has
    /// neither; an error naming the flag if unparsable or outside `ok`.
    pub fn get<T: FromStr>(&self, name: &str, rule: &str, ok: impl Fn(&T) -> bool) -> Result<Option<T>> {
        match self.value(name) {
            None => Ok(None),
            Some(s) => match s.parse::<T>() {
                Ok(v) if ok(&v) => Ok(Some(v)),
                _ => Err(Error::config(format!("--{name}"), s, rule)),
            },
        }
    }

    /// As [`Args::get`], for an option the table gives a default: its absence is an error.
    pub fn need<T: FromStr>(&self, name: &str, rule: &str, ok: impl Fn(&T) -> bool) -> Result<T> {
        self.get(name, rule, ok)?
            .ok_or_else(|| Error::usage(format!("--{name}"), "needs a value"))
    }
}

/// `--name`'s default in `opts`, as typed; `None` if it has none.
pub fn default_of(opts: &[Opt], name: &str) -> Option<&'static str> {
    opts.iter().find(|o| o.name == name).map(|o| o.default).filter(|d| !d.is_empty())
}

/// The loop's configuration from its flags, each absent one at [`LOOP_OPTIONS`]' default (which
/// is how [`LoopConfig::default`] is made).
pub fn loop_config(args: &Args) -> Result<LoopConfig> {
    let name = args.value("controller").unwrap_or_default();
    let kind = ControllerKind::parse(name).ok_or_else(|| Error::config("--controller", name, ControllerKind::rule()))?;
    let duration = args.need::<f64>("duration", &rules::duration(), |d| {
        d.is_finite() && *d > 0.0 && *d <= MAX_DURATION_S
    })?;
    let window = args.value("window").unwrap_or_default();
    let window = parse_window(window, loop_last_sample(duration)).map_err(|rule| Error::config("--window", window, rule))?;
    let startup = args.need::<f64>("startup-timeout", &rules::startup_timeout(), |s| {
        s.is_finite() && *s > 0.0 && *s <= MAX_STARTUP_TIMEOUT_S
    })?;
    let mut cfg = LoopConfig {
        kind,
        duration,
        period_ns: (TS * 1e9).round() as u64,
        phase_ns: args.need::<u64>("phase-us", &rules::phase(), |v| *v <= MAX_PHASE_US)? * 1000,
        spin_ns: args.need::<u64>("spin-us", &rules::spin(), |v| *v <= MAX_SPIN_US)? * 1000,
        stale_periods: args.need::<u32>("stale-periods", &rules::stale_periods(), |v| (1..=MAX_STALE_PERIODS).contains(v))?,
        watchdog_us: args.need::<u32>("watchdog-us", &rules::watchdog(), |v| WATCHDOG_US.contains(v))?,
        startup_timeout_ns: (startup * 1e9).round() as u64,
        window,
        controllers: experiment().controllers,
    };
    // A scenario's controllers take them instead (its joint count may not be one).
    if !args.has("scenario") {
        for item in args.all("param") {
            cfg.set_param("--param", item)?;
        }
    }
    Ok(cfg)
}

/// The target's configuration from its flags, each absent one at [`TARGET_OPTIONS`]' default
/// (which is how [`TargetConfig::default`] is made).
pub fn target_config(args: &Args) -> Result<TargetConfig> {
    let ramp_ms = args.need::<f64>("ramp-ms", &ramp_rule(), |m| m.is_finite() && (0.0..=MAX_RAMP_MS).contains(m))?;
    let cfg = TargetConfig::joint1(
        args.get::<f64>("duration", &duration_rule(), |d| {
            d.is_finite() && *d > 0.0 && *d <= MAX_TARGET_DURATION_S
        })?,
        args.need::<u32>("watchdog-periods", &watchdog_periods_rule(), |n| {
            (1..=MAX_WATCHDOG_PERIODS).contains(n)
        })?,
        (ramp_ms * 1e6).round() as u64,
        args.need::<u64>("spin-us", &spin_rule(), |v| *v <= MAX_TARGET_SPIN_US)? * 1000,
        args.need::<u64>("cmd-spin-us", &cmd_spin_rule(), |v| *v <= MAX_CMD_SPIN_US)? * 1000,
    );
    cfg.check(|n| format!("--{}", n.replace('_', "-")))?;
    Ok(cfg)
}

/// When a loop run of `duration` s takes its last step (s): one period before its end.
pub fn loop_last_sample(duration: f64) -> f64 {
    (duration - TS).max(0.0)
}

/// `START,END` (s) for a run whose last sample is at `duration` s, by [`window_bounds`]; `Err`: the rule broken.
pub fn parse_window(text: &str, duration: f64) -> std::result::Result<(f64, f64), String> {
    let two = text
        .split_once(',')
        .map(|(a, b)| (a.trim().parse::<f64>(), b.trim().parse::<f64>()));
    match two {
        Some((Ok(a), Ok(b))) => window_bounds(a, b, duration),
        _ => Err(rules::window()),
    }
}

/// A tracking window `(START, END)` (s) of a run whose last sample is at `duration` s. An
/// infinite bound is the run's own: `-inf` its start (0), `inf` its last sample, so `-inf,inf` is
/// the whole run. `Err`
/// names the bound that breaks the rule and the values it may take.
pub fn window_bounds(start: f64, end: f64, duration: f64) -> std::result::Result<(f64, f64), String> {
    if start.is_nan() || end.is_nan() {
        return Err(format!("START and END must be numbers, not NaN; {}", rules::window()));
    }
    if start == f64::INFINITY {
        return Err("START = inf: must be a time ≥ 0 s, or -inf for the run's start".into());
    }
    let lo = if start == f64::NEG_INFINITY { 0.0 } else { start };
    let hi = if end == f64::INFINITY { duration } else { end };
    if lo < 0.0 {
        return Err(format!(
            "START = {start} s is before the run: must be ≥ 0 s (or -inf, the run's start)"
        ));
    }
    if hi < lo {
        return Err(format!(
            "END = {end} s is before START = {lo} s: must be ≥ {lo} s (or inf, the run's end)"
        ));
    }
    Ok((lo, hi))
}

/// Whether to ask the OS for real-time privileges (`--rt`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RtMode {
    /// Ask for each; a refusal is a warning (the run goes on, with more jitter).
    Auto,
    /// Ask for nothing.
    Off,
}

impl RtMode {
    /// `--rt` (else the table's default; the deprecated `--no-rt` is `off`, and not with `--rt`).
    pub fn from_args(args: &Args) -> Result<Self> {
        match (args.str("rt"), args.has("no-rt")) {
            (Some(_), true) => Err(Error::usage("--no-rt", "give --rt MODE only (--no-rt is its deprecated spelling)")),
            (None, true) => Ok(Self::Off),
            (_, false) => match args.value("rt") {
                Some("auto") => Ok(Self::Auto),
                Some("off") => Ok(Self::Off),
                m => Err(Error::config("--rt", m.unwrap_or_default(), "must be auto or off")),
            },
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Self::Auto => "auto",
            Self::Off => "off",
        }
    }

    /// Applies the mode to the calling thread and says so on stderr (as `who`); returns the
    /// report's `realtime` entry: what was asked for and what the OS granted.
    pub fn apply(self, priority: i32, who: &str) -> serde_json::Value {
        let granted = match self {
            Self::Off => {
                eprintln!("{who}: real time off (--rt off): normal priority, memory not locked");
                serde_json::Value::Null
            }
            Self::Auto => {
                let st = make_realtime(priority, who);
                let j = st.to_json();
                if st.mlockall.is_ok() && st.sched_fifo.is_ok() {
                    eprintln!("{who}: real time (--rt auto): SCHED_FIFO priority {priority}, memory locked");
                }
                j
            }
        };
        rt_report(self.name(), priority, granted)
    }
}

/// The report's `realtime` entry: the mode asked for (`requested`), the priority, and what the
/// OS granted (`mlockall`, `sched_fifo`, `timerslack_1ns`; absent with `off`).
pub fn rt_report(mode: &str, priority: i32, granted: serde_json::Value) -> serde_json::Value {
    let mut j = serde_json::json!({ "requested": mode, "priority": priority });
    if let (Some(m), serde_json::Value::Object(g)) = (j.as_object_mut(), granted) {
        m.extend(g);
    }
    j
}

/// `--priority` (its default is the table's).
pub fn priority(args: &Args) -> Result<i32> {
    args.need::<i32>("priority", &rules::priority(), |p| PRIORITY.contains(p))
}

/// Opens the transport the flags ask for: `--udp ADDR` (with the peer and local address the caller
/// names) or `--serial PATH [--baud N]`.
/// `--serial pty` (where `allow_pty`) creates a pseudo-terminal and prints `serial-pty: PATH` on stderr.
pub fn open_link(args: &Args, udp_local: &str, udp_peer: &str, allow_pty: bool) -> Result<Box<dyn Transport>> {
    // Before any socket or device is opened: a bad key file is refused with nothing started.
    let key = match args.str("key") {
        Some(path) => Some(load_key(Path::new(path)).map_err(|rule| Error::config("--key", path, rule))?),
        None => None,
    };
    match (args.str("udp"), args.str("serial")) {
        (Some(_), Some(_)) => Err(Error::usage("--serial", "give one of --udp or --serial, not both")),
        (None, None) => Err(Error::usage("--udp", "give --udp ADDR or --serial PATH")),
        (Some(_), None) => {
            let local_s = args
                .value(udp_local)
                .ok_or_else(|| Error::usage(format!("--{udp_local}"), "ADDR is required with --udp"))?;
            let local: SocketAddr = local_s
                .parse()
                .map_err(|_| Error::config(format!("--{udp_local}"), local_s, "not an IP:PORT address"))?;
            let peer_s = args
                .str(udp_peer)
                .ok_or_else(|| Error::usage(format!("--{udp_peer}"), "ADDR is required with --udp"))?;
            let peer: SocketAddr = peer_s
                .parse()
                .map_err(|_| Error::config(format!("--{udp_peer}"), peer_s, "not an IP:PORT address"))?;
            if peer.port() == 0 {
                // Every send to port 0 would fail: refused here, not counted as send errors for a whole run.
                return Err(Error::config(
                    format!("--{udp_peer}"),
                    peer_s,
                    "the peer's port must be in 1..=65535",
                ));
            }
            let u = Udp::bind(local, peer).map_err(|e| Error::io(format!("cannot bind UDP {local}"), e))?;
            Ok(Box::new(u.with_key(key)))
        }
        (None, Some("pty")) if allow_pty => {
            let (s, name) = Serial::open_pty().map_err(|e| Error::io("cannot create a pseudo-terminal", e))?;
            // Machine-readable for scripts: the device path a peer must open.
            eprintln!("serial-pty: {}", name.display());
            Ok(Box::new(s.with_key(key)))
        }
        (None, Some(path)) => {
            // Parsed as a number here; `baud` says whether the links can set it.
            let rate = args.need::<u32>("baud", &rules::baud(), |_| true)?;
            let b = baud(rate).ok_or_else(|| Error::config("--baud", rate, rules::baud()))?;
            let s = Serial::open(Path::new(path), b).map_err(|e| Error::io("serial link", e))?;
            Ok(Box::new(s.with_key(key)))
        }
    }
}

/// The check of an output file lives with the other output rules.
pub use crate::outputs::check_output;

/// Writes `text` and a newline on stdout. A reader that went away (`| head -c1`: EPIPE) is not an
/// error: it read what it wanted, and files were written before.
pub fn print_stdout(text: &str) -> Result<()> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    match writeln!(out, "{text}").and_then(|()| out.flush()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(Error::io("cannot write to stdout", e)),
        _ => Ok(()),
    }
}

/// Writes `v` to `path` if asked — first, so nothing on stdout's side can lose it — then prints
/// it on stdout.
pub fn emit_json(v: &serde_json::Value, path: Option<&PathBuf>) -> Result<()> {
    let text = serde_json::to_string_pretty(v).map_err(|e| Error::io("cannot format the report", e.into()))?;
    if let Some(p) = path {
        std::fs::write(p, format!("{text}\n")).map_err(|e| Error::io(format!("cannot write {}", p.display()), e))?;
    }
    print_stdout(&text)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(s: &[&str]) -> Result<Args> {
        Args::parse(s.iter().map(|x| (*x).to_string()), &["no-rt"])
    }

    fn msg<T>(r: Result<T>) -> String {
        r.err().unwrap().to_string()
    }

    #[test]
    fn help_texts_state_the_limits_the_rules_hold() {
        use crate::loop_state::MAX_KEPT_DURATION_S;
        let help = |opts: &[Opt], name: &str| opts.iter().find(|o| o.name == name).unwrap().help;
        let (p, w) = (PRIORITY, WATCHDOG_US);
        for (opts, name, limit) in [
            (
                LOOP_OPTIONS,
                "duration",
                format!("at most {MAX_DURATION_S}, {MAX_KEPT_DURATION_S} from Python"),
            ),
            (LOOP_OPTIONS, "phase-us", format!("0..={MAX_PHASE_US}")),
            (LOOP_OPTIONS, "spin-us", format!("0..={MAX_SPIN_US}")),
            (LOOP_OPTIONS, "stale-periods", format!("1..={MAX_STALE_PERIODS}")),
            (LOOP_OPTIONS, "watchdog-us", format!("{}..={}", w.start(), w.end())),
            (LOOP_OPTIONS, "startup-timeout", format!("at most {MAX_STARTUP_TIMEOUT_S}")),
            (LOOP_OPTIONS, "priority", format!("{}..={}", p.start(), p.end())),
            (TARGET_OPTIONS, "priority", format!("{}..={}", p.start(), p.end())),
            (TARGET_OPTIONS, "duration", format!("at most {MAX_TARGET_DURATION_S}")),
            (TARGET_OPTIONS, "watchdog-periods", format!("1..={MAX_WATCHDOG_PERIODS}")),
            (TARGET_OPTIONS, "ramp-ms", format!("0..={MAX_RAMP_MS}")),
            (TARGET_OPTIONS, "spin-us", format!("0..={MAX_TARGET_SPIN_US}")),
            (TARGET_OPTIONS, "cmd-spin-us", format!("0..={MAX_CMD_SPIN_US}")),
        ] {
            assert!(
                help(opts, name).contains(&limit),
                "--{name}: {:?} must state {limit}",
                help(opts, name)
            );
        }
        for kind in ControllerKind::ALL {
            assert!(help(LOOP_OPTIONS, "controller").contains(&kind.name().to_lowercase()), "{kind:?}");
        }
    }

    #[test]
    fn each_option_sets_its_field_and_the_defaults_are_the_tables() {
        // The configurations' defaults are the tables' (one definition): valid, and what `--help` shows.
        let d = LoopConfig::default();
        d.check().unwrap();
        assert_eq!(loop_config(&Args::defaults(LOOP_OPTIONS)).unwrap(), d);
        assert_eq!(d.period_ns, 1_000_000);
        let t = TargetConfig::default();
        t.check(str::to_string).unwrap();
        let help = usage("usage: x", LOOP_OPTIONS, "");
        for o in LOOP_OPTIONS {
            assert!(help.contains(&format!("  --{} ", o.name)), "{}", o.name);
        }
        assert!(help.contains("--spin-us US") && help.contains("(default: 400)"));
        assert!(help.contains("--no-rt") && help.contains("same as --rt off"));
        // Each option given changes its own field, in its unit, and no other.
        let given = |flags: &[&str]| loop_config(&Args::parse_for(flags.iter().map(|x| (*x).to_string()), LOOP_OPTIONS).unwrap());
        let cases: [(&[&str], LoopConfig); 8] = [
            (
                &["--controller", "PPPD"],
                LoopConfig {
                    kind: ControllerKind::Pppd,
                    ..d
                },
            ),
            (&["--duration", "2.5"], LoopConfig { duration: 2.5, ..d }),
            (&["--window", "1,2"], LoopConfig { window: (1.0, 2.0), ..d }),
            (&["--phase-us", "900"], LoopConfig { phase_ns: 900_000, ..d }),
            (&["--spin-us", "0"], LoopConfig { spin_ns: 0, ..d }),
            (&["--stale-periods", "7"], LoopConfig { stale_periods: 7, ..d }),
            (&["--watchdog-us", "1000"], LoopConfig { watchdog_us: 1000, ..d }),
            (
                &["--startup-timeout", "0.25"],
                LoopConfig {
                    startup_timeout_ns: 250_000_000,
                    ..d
                },
            ),
        ];
        for (flags, want) in cases {
            assert_eq!(given(flags).unwrap(), want, "{flags:?}");
        }
        assert_eq!(
            msg(given(&["--phase-us", "150.5"])),
            "--phase-us 150.5: must be an integer in 0..=900 µs"
        );
        let a = Args::parse_for(["--priority", "7"].map(String::from), LOOP_OPTIONS).unwrap();
        assert_eq!((priority(&a).unwrap(), priority(&Args::defaults(LOOP_OPTIONS)).unwrap()), (7, 80));
        let target = |flags: &[&str]| target_config(&Args::parse_for(flags.iter().map(|x| (*x).to_string()), TARGET_OPTIONS).unwrap());
        let tcases: [(&[&str], TargetConfig); 5] = [
            (&["--duration", "4"], TargetConfig { duration: Some(4.0), ..t }),
            (&["--watchdog-periods", "9"], TargetConfig { watchdog_periods: 9, ..t }),
            (&["--ramp-ms", "0.5"], TargetConfig { ramp_ns: 500_000, ..t }),
            (&["--spin-us", "1000"], TargetConfig { spin_ns: 1_000_000, ..t }),
            (&["--cmd-spin-us", "0"], TargetConfig { cmd_spin_ns: 0, ..t }),
        ];
        for (flags, want) in tcases {
            assert_eq!(target(flags).unwrap(), want, "{flags:?}");
        }
        assert_eq!(
            msg(target(&["--cmd-spin-us", "501"])),
            "--cmd-spin-us 501: must be an integer in 0..=500 µs"
        );
        assert_eq!(t.duration, None);
    }

    #[test]
    fn window_rt_mode_and_deprecated_spellings() {
        let a = |v: &[&str]| Args::parse_for(v.iter().map(|x| (*x).to_string()), LOOP_OPTIONS);
        assert_eq!(loop_config(&a(&["--window", "1,4.5"]).unwrap()).unwrap().window, (1.0, 4.5));
        // An infinite bound is the run's own: `-inf,inf` is the whole run, read as a value.
        let whole = |w: &str| loop_config(&a(&["--duration", "12", "--window", w]).unwrap()).unwrap().window;
        assert_eq!(whole("-inf,inf"), (0.0, 12.0 - TS));
        assert_eq!(whole("2,inf"), (2.0, 12.0 - TS));
        assert_eq!(whole("-inf,3"), (0.0, 3.0));
        for bad in ["1", "x,2", "1,2,3"] {
            assert_eq!(
                msg(loop_config(&a(&["--window", bad]).unwrap())),
                format!("--window {bad}: {}", rules::window())
            );
        }
        // Each error names the good bound, not the rule only.
        for (bad, said) in [
            ("4,1", "END = 1 s is before START = 4 s: must be ≥ 4 s (or inf, the run's end)"),
            ("-1,2", "START = -1 s is before the run: must be ≥ 0 s (or -inf, the run's start)"),
            ("inf,inf", "START = inf: must be a time ≥ 0 s, or -inf for the run's start"),
            (
                "1,-inf",
                "END = -inf s is before START = 1 s: must be ≥ 1 s (or inf, the run's end)",
            ),
            ("nan,2", "START and END must be numbers, not NaN"),
        ] {
            let m = msg(loop_config(&a(&["--window", bad]).unwrap()));
            assert!(m.starts_with(&format!("--window {bad}: {said}")), "{m}");
        }
        assert_eq!(RtMode::from_args(&a(&["--no-rt"]).unwrap()).unwrap(), RtMode::Off);
        assert_eq!(RtMode::from_args(&a(&["--rt", "off"]).unwrap()).unwrap(), RtMode::Off);
        assert_eq!(msg(RtMode::from_args(&a(&["--rt", "on"]).unwrap())), "--rt on: must be auto or off");
        assert!(msg(RtMode::from_args(&a(&["--rt", "auto", "--no-rt"]).unwrap())).starts_with("--no-rt: give --rt MODE only"));
        assert!(msg(a(&["--bogus", "1"])).starts_with("--bogus: unknown flag"));
        let j = rt_report("off", 80, serde_json::Value::Null);
        assert_eq!(j, serde_json::json!({"requested": "off", "priority": 80}));
    }

    #[test]
    fn controller_parameters_by_name_and_their_errors() {
        let a = |v: &[&str]| Args::parse_for(v.iter().map(|x| (*x).to_string()), LOOP_OPTIONS).unwrap();
        let cfg = loop_config(&a(&["--controller", "rltde", "--param", "kc2_max=100", "--param=kc0=12"])).unwrap();
        assert_eq!(cfg.controllers.rltde.kc2_max.map(|m| m[0]), Some(100.0));
        assert_eq!(cfg.controllers.rltde.kc0[0], 12.0);
        // Nothing else moved, and the report records the parameters run.
        let mut want = LoopConfig {
            kind: ControllerKind::Rltde,
            ..LoopConfig::default()
        };
        want.controllers.rltde.kc2_max = Some(nalgebra::Vector1::new(100.0));
        want.controllers.rltde.kc0[0] = 12.0;
        assert_eq!(cfg, want);
        let st = crate::loop_state::LoopState::new(&cfg, "test").unwrap();
        let j = st.report().to_json("loop");
        assert_eq!(j["controller_params"]["kc2_max"], 100.0);
        assert_eq!(j["controller_params"]["kc0"], 12.0);
        assert_eq!(j["controller_params"]["alpha"], 0.6);
        let dflt = crate::loop_state::LoopState::new(&LoopConfig::default(), "test").unwrap();
        assert_eq!(
            dflt.report().to_json("loop")["controller_params"]["k0_var_max"],
            serde_json::Value::Null
        );
        for (argv, err) in [
            (
                &["--controller", "rltde", "--param", "kc2_max=-1"][..],
                "--param kc2_max=-1: RLTDE refuses it: parameter `kc2_max[0]` = -1: must be finite and ≥ 0",
            ),
            (
                &["--param", "kc2_max=100"][..],
                "--param kc2_max=100: `kc2_max` is not a parameter of Proposed (its parameters: m_bar, k0_bar,",
            ),
            (&["--controller", "pppd", "--param", "kp"][..], "--param kp: must be NAME=VALUE"),
            (
                &["--controller", "pppd", "--param", "kp=lots"][..],
                "--param kp=lots: `kp` must be a number (the controller has one joint)",
            ),
            (
                &["--controller", "pppd", "--param", "kp=1,2"][..],
                "--param kp=1,2: `kp` must be a number (the controller has one joint)",
            ),
            (
                &["--controller", "mltde", "--param", "ts=0.002"][..],
                "--param ts=0.002: the controller's ts must be the loop's period, 0.001 s",
            ),
        ] {
            let m = msg(loop_config(&a(argv)));
            assert!(m.starts_with(err), "{m}");
        }
    }

    #[test]
    fn flags_values_and_errors() {
        let a = args(&["--udp", "127.0.0.1:5", "--duration=2.5", "--no-rt"]).unwrap();
        assert!(a.has("no-rt"));
        assert_eq!(a.str("udp"), Some("127.0.0.1:5"));
        assert_eq!(a.get::<f64>("duration", "must be > 0", |d| *d > 0.0).unwrap(), Some(2.5));
        assert!(a.only(&["udp", "duration", "no-rt"]).is_ok());
        assert_eq!(a.deprecations(), ["--no-rt is deprecated: use --rt off"]);
        assert!(args(&["--udp", "127.0.0.1:5"]).unwrap().deprecations().is_empty());
        assert!(msg(a.only(&["udp"])).starts_with("--duration: unknown flag"));
        let a = args(&["--duration", "-1"]).unwrap();
        assert_eq!(
            msg(a.get::<f64>("duration", "must be > 0", |d| *d > 0.0)),
            "--duration -1: must be > 0"
        );
        assert_eq!(msg(args(&["--duration"])), "--duration: needs a value");
        assert!(msg(args(&["stray"])).starts_with("stray: unexpected argument"));
        let a = args(&["--udp", "127.0.0.1:5"]).unwrap();
        assert_eq!(msg(open_link(&a, "udp", "peer", false)), "--peer: ADDR is required with --udp");
        let a = args(&["--udp", "127.0.0.1:0", "--peer", "nonsense"]).unwrap();
        assert!(msg(open_link(&a, "udp", "peer", false)).contains("--peer nonsense: not an IP:PORT"));
        // The loop's local address and the baud rate default to the table's.
        let a = Args::parse_for(["--udp", "127.0.0.1:9"].map(String::from), LOOP_OPTIONS).unwrap();
        assert_eq!(a.value("bind"), Some("127.0.0.1:0"));
        assert_eq!(a.str("bind"), None);
        let a = args(&["--udp", "127.0.0.1:0", "--peer", "127.0.0.1:0"]).unwrap();
        assert_eq!(
            msg(open_link(&a, "udp", "peer", false)),
            "--peer 127.0.0.1:0: the peer's port must be in 1..=65535"
        );
        let a = Args::parse_for(["--serial", "/nonexistent/tty"].map(String::from), LOOP_OPTIONS).unwrap();
        let e = open_link(&a, "bind", "peer", false).err().unwrap();
        assert_eq!(e.io_kind(), Some(std::io::ErrorKind::NotFound));
        assert!(e.to_string().contains("cannot open serial device /nonexistent/tty"));
    }
}
