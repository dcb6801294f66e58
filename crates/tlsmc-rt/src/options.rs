//! The one typed spec of the real-time options, below the loop and the target: per option its
//! flag, its Python keyword, its placeholder, its typed default, its limits and its help, composed
//! from the limits. The binaries' flags (crate::cli), `--help`, `LoopConfig`/`TargetConfig`'s
//! defaults and checks, the bindings' signatures and the Python CLI all read these records; an
//! error names the option by its record ([`Name::Option`]), so each front end says it in its own
//! words (the flag typed, the keyword passed).

use std::fmt::{self, Write};

use tlsmc_core::error::Num;

use crate::error::{Error, Name, Result};

/// The unit an option's number is in, as its rule and its help say it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Unit {
    None,
    Us,
    Ms,
    S,
    Periods,
}

/// What values an option takes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Limits {
    /// Any value of its kind (text, an address, a path, a switch).
    None,
    /// An integer in `lo..=hi`.
    Int { lo: i64, hi: i64, unit: Unit },
    /// A finite number in `(lo, hi]` (`open`) or `[lo, hi]`.
    Num { lo: f64, open: bool, hi: f64, unit: Unit },
    /// A rule checked by the code that knows it (a serial rate, a window), in words.
    Words(&'static str),
}

/// An option's default, typed as the option is read.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Value {
    /// No default (the option is absent unless given), or a switch.
    None,
    Int(i64),
    Num(f64),
    Text(&'static str),
    /// `START,END`.
    Pair(f64, f64),
}

impl Value {
    /// The integer default (0 if the default is not one: the spec's tests rule that out).
    pub const fn int(self) -> i64 {
        match self {
            Self::Int(v) => v,
            _ => 0,
        }
    }
    /// The number default (an integer one as a number; NaN if it is neither).
    pub fn num(self) -> f64 {
        match self {
            Self::Num(v) => v,
            Self::Int(v) => v as f64,
            _ => f64::NAN,
        }
    }
    /// The text default ("" if it is not text).
    pub const fn text(self) -> &'static str {
        match self {
            Self::Text(v) => v,
            _ => "",
        }
    }
    /// The pair default (NaN, NaN if it is not a pair).
    pub const fn pair(self) -> (f64, f64) {
        match self {
            Self::Pair(a, b) => (a, b),
            _ => (f64::NAN, f64::NAN),
        }
    }
}

impl fmt::Display for Value {
    /// As `--help` and the tables write it: `10`, `2`, `5,8`, `127.0.0.1:0`; empty for none.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::None => Ok(()),
            Self::Int(v) => write!(f, "{v}"),
            Self::Num(v) => write!(f, "{v}"),
            Self::Text(v) => f.write_str(v),
            Self::Pair(a, b) => write!(f, "{a},{b}"),
        }
    }
}

/// One option of a real-time CLI: the single record its flag, its keyword, its default, its
/// check and its help follow.
#[derive(Debug)]
pub struct Opt {
    /// The flag without `--` (`phase-us`): the option's id.
    pub flag: &'static str,
    /// The Python keyword (`phase_us`); empty if the bindings take none.
    pub keyword: &'static str,
    /// What the value looks like (`HOST:PORT`); empty for a switch. `N` and `US` are integers,
    /// `S` and `MS` numbers, `START,END` two numbers.
    pub value: &'static str,
    pub default: Value,
    pub limits: Limits,
    /// What it does; the limits (and `note`) are added to it by [`Opt::help`].
    pub text: &'static str,
    /// Said after the limits, in the same parentheses.
    pub note: &'static str,
}

const fn opt(flag: &'static str, keyword: &'static str, value: &'static str, text: &'static str) -> Opt {
    Opt {
        flag,
        keyword,
        value,
        default: Value::None,
        limits: Limits::None,
        text,
        note: "",
    }
}

impl Opt {
    const fn default(self, v: Value) -> Self {
        Self { default: v, ..self }
    }
    const fn limits(self, l: Limits) -> Self {
        Self { limits: l, ..self }
    }
    const fn note(self, n: &'static str) -> Self {
        Self { note: n, ..self }
    }

    /// How an error names this option: its flag, and its keyword (its flag if it has none).
    pub fn name(&'static self) -> Name {
        let keyword = if self.keyword.is_empty() { self.flag } else { self.keyword };
        Name::Option {
            flag: self.flag,
            keyword: keyword.into(),
        }
    }

    /// This option under the keyword of a caller that spells it otherwise (`baudrate`).
    pub fn name_as(&'static self, keyword: impl Into<String>) -> Name {
        Name::Option {
            flag: self.flag,
            keyword: std::borrow::Cow::Owned(keyword.into()),
        }
    }

    /// The rule of its values in words (`must be an integer in 0..=900 µs`).
    pub fn rule(&self) -> String {
        let unit = |u: Unit| match u {
            Unit::None | Unit::Ms | Unit::S => "",
            Unit::Us => " µs",
            Unit::Periods => " (periods)",
        };
        match self.limits {
            Limits::None => String::new(),
            Limits::Int { lo, hi, unit: u } => format!("must be an integer in {lo}..={hi}{}", unit(u)),
            Limits::Num { lo, open, hi, unit: u } => {
                let of = match u {
                    Unit::Ms => "milliseconds",
                    Unit::S => "seconds",
                    Unit::Us => "microseconds",
                    Unit::None | Unit::Periods => "",
                };
                format!("must be a number of {of} in {}{lo}, {hi}]", if open { "(" } else { "[" })
            }
            Limits::Words(w) => w.to_owned(),
        }
    }

    /// The help line: what it does, then its unit and limits (and `note`) in parentheses.
    pub fn help(&self) -> String {
        let unit = |u: Unit| match u {
            Unit::None | Unit::Periods => "",
            Unit::Us => "µs, ",
            Unit::Ms => "ms, ",
            Unit::S => "s, ",
        };
        let limits = match self.limits {
            Limits::None | Limits::Words(_) => String::new(),
            Limits::Int { lo, hi, unit: u } => format!("{}{lo}..={hi}", unit(u)),
            Limits::Num {
                lo: 0.0,
                open: true,
                hi,
                unit: u,
            } => format!("{}at most {hi}", unit(u)),
            Limits::Num { lo, hi, unit: u, .. } => format!("{}{lo}..={hi}", unit(u)),
        };
        match (limits.is_empty(), self.note.is_empty()) {
            (true, true) => self.text.to_owned(),
            (true, false) => format!("{} ({})", self.text, self.note),
            (false, true) => format!("{} ({limits})", self.text),
            (false, false) => format!("{} ({limits}; {})", self.text, self.note),
        }
    }

    /// `v` if it keeps to the limits (`Int`'s or `Num`'s; any other option takes any number).
    pub fn admits(&self, v: f64) -> bool {
        match self.limits {
            Limits::Int { lo, hi, .. } => v.is_finite() && lo as f64 <= v && v <= hi as f64,
            Limits::Num { lo, open, hi, .. } => v.is_finite() && (if open { v > lo } else { v >= lo }) && v <= hi,
            Limits::None | Limits::Words(_) => true,
        }
    }

    /// The error of a `value` that breaks the rule.
    pub fn refuse(&'static self, value: impl fmt::Display) -> Error {
        Error::Config {
            option: self.name(),
            value: Some(value.to_string()),
            rule: self.rule(),
        }
    }

    /// An integer option's value, checked against its limits.
    pub fn int(&'static self, v: i64) -> Result<i64> {
        if self.admits(v as f64) {
            Ok(v)
        } else {
            Err(self.refuse(v))
        }
    }

    /// A number option's value, checked against its limits.
    pub fn num(&'static self, v: f64) -> Result<f64> {
        if self.admits(v) {
            Ok(v)
        } else {
            Err(self.refuse(Num(v)))
        }
    }

    /// An integer option as typed, checked (the error shows the text).
    pub fn read_int(&'static self, text: &str) -> Result<i64> {
        text.parse::<i64>()
            .ok()
            .filter(|v| self.admits(*v as f64))
            .ok_or_else(|| self.refuse(text))
    }

    /// A number option as typed, checked (the error shows the text).
    pub fn read_num(&'static self, text: &str) -> Result<f64> {
        text.parse::<f64>()
            .ok()
            .filter(|v| self.admits(*v))
            .ok_or_else(|| self.refuse(text))
    }
}

impl From<&'static Opt> for Name {
    fn from(o: &'static Opt) -> Self {
        o.name()
    }
}

/// The longest run a loop accepts (s): a day.
pub const MAX_DURATION_S: f64 = 86_400.0;
/// Longest run of a loop driven from Python (s): its log is kept in memory.
pub const MAX_KEPT_DURATION_S: f64 = 3600.0;

pub static UDP: Opt = opt("udp", "udp", "HOST:PORT", "the target's UDP address");
pub static BIND: Opt = opt("bind", "bind", "HOST:PORT", "local UDP address").default(Value::Text("127.0.0.1:0"));
pub static SERIAL: Opt = opt("serial", "serial", "PATH", "a serial device instead of UDP");
pub static BAUD: Opt = opt("baud", "baud_rate", "N", "serial baud rate")
    .default(Value::Int(921_600))
    .limits(Limits::Words("must be a standard rate such as 115200 or 921600"));
/// `--key FILE`, the same on both sides of a link.
pub static KEY: Opt = opt(
    "key",
    "key",
    "FILE",
    "authenticate every frame with the pre-shared key in FILE (64 hex characters, mode 600; docs/safety.md)",
);
pub static CONTROLLER: Opt = opt(
    "controller",
    "controller",
    "NAME",
    "proposed, rltde, mltde or pppd (with the scenario's parameters; without one, experiment's joint 1)",
)
.default(Value::Text("proposed"));
pub static SCENARIO: Opt = opt(
    "scenario",
    "scenario",
    "NAME|FILE",
    "run a scenario's controller parameters, reference and sensor model, 1 to 7 joints (docs/bridge.md; default: experiment's joint 1)",
);
pub static PARAM: Opt = opt(
    "param",
    "params",
    "NAME=VALUE",
    "set one of the controller's parameters (repeat for more; names and rules: docs/bridge.md)",
);
pub static DURATION: Opt = opt("duration", "duration", "S", "run length in target samples")
    .default(Value::Num(10.0))
    .limits(Limits::Num {
        lo: 0.0,
        open: true,
        hi: MAX_DURATION_S,
        unit: Unit::S,
    })
    .note("3600 from Python; a --scenario's own if not given");
pub static WINDOW: Opt = opt(
    "window",
    "window",
    "START,END",
    "window of the MA/RMS tracking error (s); a run shorter than END is warned about",
)
.default(Value::Pair(5.0, 8.0))
.limits(Limits::Words("must be START,END: two times in seconds, 0 ≤ START ≤ END"));
pub static PHASE_US: Opt = opt("phase-us", "phase_us", "US", "deadline after a state's expected arrival")
    .default(Value::Int(150))
    .limits(Limits::Int {
        lo: 0,
        hi: 900,
        unit: Unit::Us,
    });
pub static SPIN_US: Opt = opt(
    "spin-us",
    "spin_us",
    "US",
    "spin instead of sleeping this long before each deadline",
)
.default(Value::Int(400))
.limits(Limits::Int {
    lo: 0,
    hi: 1000,
    unit: Unit::Us,
});
pub static STALE_PERIODS: Opt = opt(
    "stale-periods",
    "stale_periods",
    "N",
    "periods without a state: the target is stale, zero torque and stop",
)
.default(Value::Int(10))
.limits(Limits::Int {
    lo: 1,
    hi: 100_000,
    unit: Unit::None,
});
pub static WATCHDOG_US: Opt = opt(
    "watchdog-us",
    "watchdog_us",
    "US",
    "watchdog timeout asked of the target with every command",
)
.default(Value::Int(3000))
.limits(Limits::Int {
    lo: 1000,
    hi: 1_000_000,
    unit: Unit::Us,
});
pub static STARTUP_TIMEOUT: Opt = opt(
    "startup-timeout",
    "startup_timeout",
    "S",
    "wait this long for the target's first state",
)
.default(Value::Num(5.0))
.limits(Limits::Num {
    lo: 0.0,
    open: true,
    hi: 3600.0,
    unit: Unit::S,
});
pub static RT: Opt = opt(
    "rt",
    "realtime",
    "MODE",
    "real-time privileges: auto (ask for SCHED_FIFO at --priority, locked memory and 1 ns timer slack; \
     warn for each refused) or off; what was granted is in the report",
)
.default(Value::Text("auto"))
.limits(Limits::Words("must be auto or off"));
pub static PRIORITY: Opt = opt("priority", "priority", "N", "SCHED_FIFO priority with --rt auto")
    .default(Value::Int(80))
    .limits(Limits::Int {
        lo: 1,
        hi: 99,
        unit: Unit::None,
    });
pub static OUT: Opt = opt("out", "", "DIR", "write DIR/report.json and DIR/samples.csv");
pub static REPORT: Opt = opt("report", "", "PATH", "write the JSON report to PATH");
pub static LOG: Opt = opt("log", "", "PATH", "write every step to PATH as CSV (columns: docs/bridge.md)");
pub static MCAP: Opt = opt(
    "mcap",
    "",
    "PATH",
    "write every step to PATH as MCAP, one channel per signal family (PlotJuggler, Foxglove)",
);
pub static HELP: Opt = opt("help", "", "", "print this help");

pub static TARGET_UDP: Opt = opt("udp", "udp", "HOST:PORT", "address to bind");
pub static PEER: Opt = opt(
    "peer",
    "peer",
    "HOST:PORT",
    "with --udp: the only address commands are accepted from",
);
pub static TARGET_SERIAL: Opt = opt(
    "serial",
    "serial",
    "PATH",
    "a tty device, or `pty` to create a pseudo-terminal (its path on stderr as `serial-pty: PATH`)",
);
pub static TARGET_SCENARIO: Opt = opt(
    "scenario",
    "scenario_json",
    "FILE|NAME",
    "integrate this scenario's plant (a .json from `tlsmc export-json`, a core built-in, or a TOML file or \
     built-in name resolved by `tlsmc export-json` on PATH); default: the paper's joint-1 target",
);
pub static TARGET_DURATION: Opt = opt("duration", "duration", "S", "stop after S seconds")
    .limits(Limits::Num {
        lo: 0.0,
        open: true,
        hi: 604_800.0,
        unit: Unit::S,
    })
    .note("default: run until stopped");
pub static WATCHDOG_PERIODS: Opt = opt(
    "watchdog-periods",
    "watchdog_periods",
    "N",
    "no valid command for N periods ramps torque to zero",
)
.default(Value::Int(3))
.limits(Limits::Int {
    lo: 1,
    hi: 1000,
    unit: Unit::Periods,
})
.note("a command may ask for another timeout, at most 1 s");
pub static RAMP_MS: Opt = opt(
    "ramp-ms",
    "ramp_ms",
    "MS",
    "watchdog ramp to zero torque, at zero at most 1.1 s after the last command",
)
.default(Value::Num(2.0))
.limits(Limits::Num {
    lo: 0.0,
    open: false,
    hi: 100.0,
    unit: Unit::Ms,
});
pub static TARGET_SPIN_US: Opt = opt(
    "spin-us",
    "spin_us",
    "US",
    "while a controller is sending, spin this long before each tick; idle, sleep",
)
.default(Value::Int(50))
.limits(Limits::Int {
    lo: 0,
    hi: 1000,
    unit: Unit::Us,
});
pub static CMD_SPIN_US: Opt = opt(
    "cmd-spin-us",
    "cmd_spin_us",
    "US",
    "while a controller is sending, also spin ± this long around when its commands arrive",
)
.default(Value::Int(100))
.limits(Limits::Int {
    lo: 0,
    hi: 500,
    unit: Unit::Us,
})
.note("0: off");
pub static JSON: Opt = opt("json", "", "PATH", "also write the counters to PATH");

/// An old spelling still accepted, with the one that replaces it (listed as deprecated in
/// `--help`, warned about when given).
#[derive(Debug)]
pub struct Deprecated {
    pub flag: &'static str,
    /// Its value's placeholder; empty for a switch.
    pub value: &'static str,
    /// What replaces it, as typed.
    pub instead: &'static str,
}

pub static NO_RT: Deprecated = Deprecated {
    flag: "no-rt",
    value: "",
    instead: "--rt off",
};
/// The loop's old target URL (`--target udp://HOST:PORT`), in both loops.
pub static TARGET_URL: Deprecated = Deprecated {
    flag: "target",
    value: "udp://HOST:PORT",
    instead: "--udp HOST:PORT",
};

impl Deprecated {
    /// The warning both CLIs print when it is given.
    pub fn warning(&self) -> String {
        format!("{} is deprecated: use {}", flag_col(self.flag, self.value), self.instead)
    }
}

/// The options of one real-time CLI, in `--help`'s order, and the old spellings it still takes.
#[derive(Debug)]
pub struct Spec {
    pub options: &'static [&'static Opt],
    pub deprecated: &'static [&'static Deprecated],
}

impl Spec {
    /// The option `--flag`, if this CLI has it.
    pub fn get(&self, flag: &str) -> Option<&'static Opt> {
        self.options.iter().copied().find(|o| o.flag == flag)
    }
}

/// `tlsmc-rt` and `tlsmc bridge` (which adds options of its own: its engine, its Python links).
pub static LOOP: Spec = Spec {
    options: &[
        &UDP,
        &BIND,
        &SERIAL,
        &BAUD,
        &KEY,
        &CONTROLLER,
        &SCENARIO,
        &PARAM,
        &DURATION,
        &WINDOW,
        &PHASE_US,
        &SPIN_US,
        &STALE_PERIODS,
        &WATCHDOG_US,
        &STARTUP_TIMEOUT,
        &RT,
        &PRIORITY,
        &OUT,
        &REPORT,
        &LOG,
        &MCAP,
        &HELP,
    ],
    deprecated: &[&NO_RT, &TARGET_URL],
};

/// `tlsmc-target` and `tlsmc target`.
pub static TARGET: Spec = Spec {
    options: &[
        &TARGET_UDP,
        &PEER,
        &TARGET_SERIAL,
        &BAUD,
        &KEY,
        &TARGET_SCENARIO,
        &TARGET_DURATION,
        &WATCHDOG_PERIODS,
        &RAMP_MS,
        &TARGET_SPIN_US,
        &CMD_SPIN_US,
        &JSON,
        &RT,
        &PRIORITY,
        &HELP,
    ],
    deprecated: &[&NO_RT],
};

fn flag_col(flag: &str, value: &str) -> String {
    if value.is_empty() {
        format!("--{flag}")
    } else {
        format!("--{flag} {value}")
    }
}

/// `--help`: `synopsis`, one line per option with its default, the deprecated spellings, `footer`.
pub fn usage(synopsis: &str, spec: &Spec, footer: &str) -> String {
    let mut s = format!("{synopsis}\n\noptions:\n");
    let width = spec.options.iter().map(|o| flag_col(o.flag, o.value).len()).max().unwrap_or(0) + 2;
    for o in spec.options {
        let default = match o.default {
            Value::None => String::new(),
            d => format!(" (default: {d})"),
        };
        let _ = writeln!(s, "  {:width$}{}{default}", flag_col(o.flag, o.value), o.help());
    }
    s += "deprecated:\n";
    for d in spec.deprecated {
        let _ = writeln!(s, "  {:width$}same as {}", flag_col(d.flag, d.value), d.instead);
    }
    s + footer
}

/// `tlsmc-rt --help`.
pub fn loop_help() -> String {
    usage(
        "usage: tlsmc-rt (--udp HOST:PORT [--bind HOST:PORT] | --serial PATH [--baud N]) [options]

Runs one of the four controllers at 1 kHz against a joint-1 target and prints its JSON report.
The same options, names and defaults as `tlsmc bridge` (docs/bridge.md).",
        &LOOP,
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
        &TARGET,
        "stdout: the counters as JSON (written to --json first; a closed stdout is not an error)",
    )
}

/// The loop's duration rule for a run driven from Python, which keeps every log row in memory.
pub fn duration_from_python(row_bytes: usize) -> String {
    format!(
        "must be a number of seconds in (0, {MAX_KEPT_DURATION_S}] for a loop run from Python, which keeps every \
         log row in memory ({row_bytes} B per step, {:.0} MB per hour); tlsmc-rt --log streams longer runs (up to \
         {MAX_DURATION_S} s) to a file",
        3.6e6 * row_bytes as f64 / 1e6
    )
}

/// When a loop run of `duration` s takes its last step (s): one period before its end.
pub fn loop_last_sample(duration: f64) -> f64 {
    (duration - tlsmc_core::scenario::TS).max(0.0)
}

/// `START,END` (s) for a run whose last sample is at `duration` s, by [`window_bounds`]; `Err`: the rule broken.
pub fn parse_window(text: &str, duration: f64) -> std::result::Result<(f64, f64), String> {
    let two = text
        .split_once(',')
        .map(|(a, b)| (a.trim().parse::<f64>(), b.trim().parse::<f64>()));
    match two {
        Some((Ok(a), Ok(b))) => window_bounds(a, b, duration),
        _ => Err(WINDOW.rule()),
    }
}

/// A tracking window `(START, END)` (s) of a run whose last sample is at `duration` s. An
/// infinite bound is the run's own: `-inf` its start (0), `inf` its last sample, so `-inf,inf` is
/// the whole run. `Err` names the bound that breaks the rule and the values it may take.
pub fn window_bounds(start: f64, end: f64, duration: f64) -> std::result::Result<(f64, f64), String> {
    if start.is_nan() || end.is_nan() {
        return Err(format!("START and END must be numbers, not NaN; {}", WINDOW.rule()));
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

/// The loop's options as a front end gives them, in the options' own units and types (µs as
/// integers, s as numbers): the CLI from its flags, the bindings from their keywords. Checked
/// and converted once, by `LoopConfig::from_options`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LoopOptions<'a> {
    pub controller: &'a str,
    pub duration: f64,
    /// Already resolved against the run (no infinite bound: [`window_bounds`]).
    pub window: (f64, f64),
    pub phase_us: i64,
    pub spin_us: i64,
    pub stale_periods: i64,
    pub watchdog_us: i64,
    pub startup_timeout: f64,
}

impl Default for LoopOptions<'static> {
    /// Every option at its spec's default.
    fn default() -> Self {
        Self {
            controller: CONTROLLER.default.text(),
            duration: DURATION.default.num(),
            window: WINDOW.default.pair(),
            phase_us: PHASE_US.default.int(),
            spin_us: SPIN_US.default.int(),
            stale_periods: STALE_PERIODS.default.int(),
            watchdog_us: WATCHDOG_US.default.int(),
            startup_timeout: STARTUP_TIMEOUT.default.num(),
        }
    }
}

/// The target's options as a front end gives them (see [`LoopOptions`]); checked and converted
/// once, by `TargetConfig::from_options`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TargetOptions {
    pub duration: Option<f64>,
    pub watchdog_periods: i64,
    pub ramp_ms: f64,
    pub spin_us: i64,
    pub cmd_spin_us: i64,
}

impl Default for TargetOptions {
    /// Every option at its spec's default.
    fn default() -> Self {
        Self {
            duration: None,
            watchdog_periods: WATCHDOG_PERIODS.default.int(),
            ramp_ms: RAMP_MS.default.num(),
            spin_us: TARGET_SPIN_US.default.int(),
            cmd_spin_us: CMD_SPIN_US.default.int(),
        }
    }
}

/// The real-time mode's default: `--rt auto`.
pub fn realtime_default() -> bool {
    RT.default.text() == "auto"
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_default_keeps_to_its_own_limits_and_has_its_placeholders_type() {
        for spec in [&LOOP, &TARGET] {
            for o in spec.options {
                match (o.value, o.default) {
                    ("N" | "US", Value::Int(v)) => assert!(o.admits(v as f64), "{}", o.flag),
                    ("S" | "MS", Value::Num(v)) => assert!(o.admits(v), "{}", o.flag),
                    ("START,END", Value::Pair(a, b)) => assert!(window_bounds(a, b, 10.0).is_ok()),
                    ("N" | "US" | "S" | "MS" | "START,END", Value::None) => {}
                    (v, Value::None | Value::Text(_)) if !matches!(v, "N" | "US" | "S" | "MS" | "START,END") => {}
                    (v, d) => panic!("--{}: placeholder {v} with default {d:?}", o.flag),
                }
                // A numeric placeholder has numeric limits (its rule), other than the few with words.
                if matches!(o.value, "US" | "S" | "MS") {
                    assert!(matches!(o.limits, Limits::Int { .. } | Limits::Num { .. }), "{}", o.flag);
                }
            }
        }
    }

    #[test]
    fn rule_and_help_are_composed_from_the_limits() {
        assert_eq!(PHASE_US.rule(), "must be an integer in 0..=900 µs");
        assert_eq!(PHASE_US.help(), "deadline after a state's expected arrival (µs, 0..=900)");
        assert_eq!(WATCHDOG_PERIODS.rule(), "must be an integer in 1..=1000 (periods)");
        assert_eq!(RAMP_MS.rule(), "must be a number of milliseconds in [0, 100]");
        assert_eq!(
            RAMP_MS.help(),
            "watchdog ramp to zero torque, at zero at most 1.1 s after the last command (ms, 0..=100)"
        );
        assert_eq!(STARTUP_TIMEOUT.rule(), "must be a number of seconds in (0, 3600]");
        assert_eq!(
            DURATION.help(),
            format!("run length in target samples (s, at most {MAX_DURATION_S}; {MAX_KEPT_DURATION_S} from Python; a --scenario's own if not given)")
        );
        assert_eq!(
            CMD_SPIN_US.help(),
            "while a controller is sending, also spin ± this long around when its commands arrive (µs, 0..=500; 0: off)"
        );
        // Each bound is inside, its neighbour outside.
        assert_eq!(PHASE_US.int(900).unwrap(), 900);
        assert_eq!(
            PHASE_US.int(901).unwrap_err().to_string(),
            "--phase-us 901: must be an integer in 0..=900 µs"
        );
        assert!(STARTUP_TIMEOUT.num(0.0).is_err() && STARTUP_TIMEOUT.num(3600.0).is_ok() && STARTUP_TIMEOUT.num(f64::NAN).is_err());
        assert!(RAMP_MS.num(0.0).is_ok() && RAMP_MS.num(-0.1).is_err());
        assert_eq!(
            PHASE_US.read_int("150.5").unwrap_err().to_string(),
            "--phase-us 150.5: must be an integer in 0..=900 µs"
        );
        // Python names the keyword, the CLI the flag: the same error.
        let e = SPIN_US.int(-1).unwrap_err();
        assert_eq!(e.to_string(), "--spin-us -1: must be an integer in 0..=1000 µs");
        assert_eq!(e.to_keyword_string(), "spin_us -1: must be an integer in 0..=1000 µs");
        assert_eq!(NO_RT.warning(), "--no-rt is deprecated: use --rt off");
        assert_eq!(TARGET_URL.warning(), "--target udp://HOST:PORT is deprecated: use --udp HOST:PORT");
    }

    #[test]
    fn help_lists_every_option_with_its_default_and_the_deprecated() {
        let help = loop_help();
        for o in LOOP.options {
            assert!(help.contains(&format!("  --{} ", o.flag)), "{}", o.flag);
        }
        assert!(help.contains("--spin-us US") && help.contains("(default: 400)"));
        assert!(help.contains("--duration S") && help.contains("(default: 10)") && help.contains("(default: 5,8)"));
        assert!(help.contains("--no-rt") && help.contains("same as --rt off"));
        assert!(help.contains("--target udp://HOST:PORT") && help.contains("same as --udp HOST:PORT"));
        assert!(!target_help().contains("--target"));
    }
}
