//! Command-line plumbing the two binaries share: their flags read against the option spec
//! (crate::options: names, defaults, limits, help; `tlsmc bridge` and `tlsmc target` read the
//! same spec, which a test checks), the transport choice, and writing a JSON report.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::loop_state::LoopConfig;
use crate::options::{
    loop_last_sample, parse_window, LoopOptions, Opt, Spec, TargetOptions, BAUD, CMD_SPIN_US, DURATION, PARAM, PHASE_US, PRIORITY, RAMP_MS,
    SPIN_US, STALE_PERIODS, STARTUP_TIMEOUT, TARGET_DURATION, TARGET_SPIN_US, TARGET_URL, WATCHDOG_PERIODS, WATCHDOG_US, WINDOW,
};
use crate::rtsys::RtMode;
use crate::target::TargetConfig;
use crate::transport::{baud, load_key, Serial, Transport, Udp};

/// Parsed flags: `--name value` pairs and bare `--name` switches, in order, and the spec they
/// were read against.
pub struct Args {
    items: Vec<(String, Option<String>)>,
    spec: Option<&'static Spec>,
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
        Ok(Self { items, spec: None })
    }

    /// Splits `argv` for the options of `spec` (and its deprecated spellings) and rejects any
    /// other flag. `--target udp://HOST:PORT` (deprecated) stands for `--udp HOST:PORT`.
    pub fn parse_for(argv: impl IntoIterator<Item = String>, spec: &'static Spec) -> Result<Self> {
        let mut switches: Vec<&str> = spec.options.iter().filter(|o| o.value.is_empty()).map(|o| o.flag).collect();
        switches.extend(spec.deprecated.iter().filter(|d| d.value.is_empty()).map(|d| d.flag));
        let mut a = Self::parse(argv, &switches)?;
        a.spec = Some(spec);
        if a.has("help") {
            return Ok(a);
        }
        let known: Vec<&str> = spec.options.iter().map(|o| o.flag).collect();
        a.only(&known)?;
        if let Some(url) = a.str(TARGET_URL.flag).map(str::to_owned) {
            if a.has("udp") {
                return Err(Error::usage(
                    "--target",
                    "give --udp HOST:PORT only (--target is its deprecated spelling)",
                ));
            }
            let addr = url
                .strip_prefix("udp://")
                .ok_or_else(|| Error::config("--target", &url, "must be udp://HOST:PORT"))?;
            a.items.push(("udp".into(), Some(addr.to_owned())));
        }
        Ok(a)
    }

    /// What to warn about: each deprecated spelling given (the binary says it, with its name).
    pub fn deprecations(&self) -> Vec<String> {
        let Some(spec) = self.spec else { return Vec::new() };
        spec.deprecated.iter().filter(|d| self.has(d.flag)).map(|d| d.warning()).collect()
    }

    /// Rejects any flag not in `known` (or the spec's deprecated spellings).
    pub fn only(&self, known: &[&str]) -> Result<()> {
        let old = self.spec.map_or(&[][..], |s| s.deprecated);
        let known: Vec<&str> = known.iter().copied().chain(old.iter().map(|d| d.flag)).collect();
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

    /// The value given for `--name`, else its text default in the spec, else `None`.
    pub fn value(&self, name: &str) -> Option<&str> {
        self.str(name).or_else(|| {
            let d = self.spec?.get(name)?.default.text();
            (!d.is_empty()).then_some(d)
        })
    }

    /// An integer option: as given (checked against its spec), else `default`.
    fn int(&self, opt: &'static Opt, default: i64) -> Result<i64> {
        self.str(opt.flag).map_or(Ok(default), |t| opt.read_int(t))
    }

    /// A number option: as given (checked against its spec), else `default`.
    fn num(&self, opt: &'static Opt, default: f64) -> Result<f64> {
        self.str(opt.flag).map_or(Ok(default), |t| opt.read_num(t))
    }
}

/// The loop's configuration from its flags, each absent one at its spec's default.
pub fn loop_config(args: &Args) -> Result<LoopConfig> {
    let d = LoopOptions::default();
    let duration = args.num(&DURATION, d.duration)?;
    let window = match args.str(WINDOW.flag) {
        None => d.window,
        Some(t) => parse_window(t, loop_last_sample(duration)).map_err(|rule| Error::config(&WINDOW, t, rule))?,
    };
    let o = LoopOptions {
        controller: args.str("controller").unwrap_or(d.controller),
        duration,
        window,
        phase_us: args.int(&PHASE_US, d.phase_us)?,
        spin_us: args.int(&SPIN_US, d.spin_us)?,
        stale_periods: args.int(&STALE_PERIODS, d.stale_periods)?,
        watchdog_us: args.int(&WATCHDOG_US, d.watchdog_us)?,
        startup_timeout: args.num(&STARTUP_TIMEOUT, d.startup_timeout)?,
    };
    let mut cfg = LoopConfig::from_options(&o)?;
    // A scenario's controllers take them instead (its joint count may not be one).
    if !args.has("scenario") {
        for item in args.all(PARAM.flag) {
            cfg.set_param(&PARAM.name(), item)?;
        }
    }
    Ok(cfg)
}

/// The target's configuration from its flags, each absent one at its spec's default.
pub fn target_config(args: &Args) -> Result<TargetConfig> {
    let d = TargetOptions::default();
    TargetConfig::from_options(&TargetOptions {
        duration: args.str(TARGET_DURATION.flag).map(|t| TARGET_DURATION.read_num(t)).transpose()?,
        watchdog_periods: args.int(&WATCHDOG_PERIODS, d.watchdog_periods)?,
        ramp_ms: args.num(&RAMP_MS, d.ramp_ms)?,
        spin_us: args.int(&TARGET_SPIN_US, d.spin_us)?,
        cmd_spin_us: args.int(&CMD_SPIN_US, d.cmd_spin_us)?,
    })
}

/// `--rt` (else the spec's default; the deprecated `--no-rt` is `off`, and not with `--rt`).
pub fn rt_mode(args: &Args) -> Result<RtMode> {
    RtMode::parse(args.str("rt"), args.has("no-rt"))
}

/// `--priority` (its default is the spec's).
pub fn priority(args: &Args) -> Result<i32> {
    args.int(&PRIORITY, PRIORITY.default.int()).map(|p| p as i32)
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
            let text = args.str(BAUD.flag);
            let rate = text.map_or(Ok(BAUD.default.int()), |t| t.parse::<i64>().map_err(|_| BAUD.refuse(t)))?;
            let b = u32::try_from(rate).ok().and_then(baud).ok_or_else(|| BAUD.refuse(rate))?;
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
    use crate::options::{LOOP, TARGET};
    use tlsmc_core::scenario::{ControllerKind, TS};

    fn args(s: &[&str]) -> Result<Args> {
        Args::parse(s.iter().map(|x| (*x).to_string()), &["no-rt"])
    }

    fn msg<T>(r: Result<T>) -> String {
        r.err().unwrap().to_string()
    }

    fn lp(v: &[&str]) -> Result<Args> {
        Args::parse_for(v.iter().map(|x| (*x).to_string()), &LOOP)
    }

    #[test]
    fn each_option_sets_its_field_and_the_defaults_are_the_specs() {
        // The configurations' defaults are the spec's (one definition): valid, and what no flag gives.
        let d = LoopConfig::default();
        d.check().unwrap();
        assert_eq!(loop_config(&lp(&[]).unwrap()).unwrap(), d);
        assert_eq!(d.period_ns, 1_000_000);
        let t = TargetConfig::default();
        t.check().unwrap();
        // Each option given changes its own field, in its unit, and no other.
        let given = |flags: &[&str]| loop_config(&lp(flags).unwrap());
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
        assert_eq!(
            msg(given(&["--phase-us", "-99999999999999999999"])),
            "--phase-us -99999999999999999999: must be an integer in 0..=900 µs"
        );
        assert_eq!(
            msg(given(&["--duration", "0"])),
            "--duration 0: must be a number of seconds in (0, 86400]"
        );
        assert_eq!(
            msg(given(&["--controller", "pid"])),
            format!("--controller pid: {}", ControllerKind::rule())
        );
        let a = lp(&["--priority", "7"]).unwrap();
        assert_eq!((priority(&a).unwrap(), priority(&lp(&[]).unwrap()).unwrap()), (7, 80));
        assert_eq!(
            msg(priority(&lp(&["--priority", "0"]).unwrap())),
            "--priority 0: must be an integer in 1..=99"
        );
        let target = |flags: &[&str]| target_config(&Args::parse_for(flags.iter().map(|x| (*x).to_string()), &TARGET).unwrap());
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
        assert_eq!(
            msg(target(&["--ramp-ms", "-1"])),
            "--ramp-ms -1: must be a number of milliseconds in [0, 100]"
        );
        assert_eq!(t.duration, None);
    }

    #[test]
    fn window_rt_mode_and_deprecated_spellings() {
        assert_eq!(loop_config(&lp(&["--window", "1,4.5"]).unwrap()).unwrap().window, (1.0, 4.5));
        // An infinite bound is the run's own: `-inf,inf` is the whole run, read as a value.
        let whole = |w: &str| loop_config(&lp(&["--duration", "12", "--window", w]).unwrap()).unwrap().window;
        assert_eq!(whole("-inf,inf"), (0.0, 12.0 - TS));
        assert_eq!(whole("2,inf"), (2.0, 12.0 - TS));
        assert_eq!(whole("-inf,3"), (0.0, 3.0));
        for bad in ["1", "x,2", "1,2,3"] {
            assert_eq!(
                msg(loop_config(&lp(&["--window", bad]).unwrap())),
                format!("--window {bad}: {}", WINDOW.rule())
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
            let m = msg(loop_config(&lp(&["--window", bad]).unwrap()));
            assert!(m.starts_with(&format!("--window {bad}: {said}")), "{m}");
        }
        assert_eq!(rt_mode(&lp(&["--no-rt"]).unwrap()).unwrap(), RtMode::Off);
        assert_eq!(rt_mode(&lp(&["--rt", "off"]).unwrap()).unwrap(), RtMode::Off);
        assert_eq!(rt_mode(&lp(&[]).unwrap()).unwrap(), RtMode::Auto);
        assert_eq!(msg(rt_mode(&lp(&["--rt", "on"]).unwrap())), "--rt on: must be auto or off");
        assert!(msg(rt_mode(&lp(&["--rt", "auto", "--no-rt"]).unwrap())).starts_with("--no-rt: give --rt MODE only"));
        assert!(msg(lp(&["--bogus", "1"])).starts_with("--bogus: unknown flag"));
        // The loop's old target URL is `--udp`, warned about; with `--udp`, or not a URL, refused.
        let a = lp(&["--target", "udp://127.0.0.1:9", "--no-rt"]).unwrap();
        assert_eq!(a.str("udp"), Some("127.0.0.1:9"));
        assert_eq!(
            a.deprecations(),
            [
                "--no-rt is deprecated: use --rt off",
                "--target udp://HOST:PORT is deprecated: use --udp HOST:PORT"
            ]
        );
        assert!(msg(lp(&["--target", "udp://127.0.0.1:9", "--udp", "127.0.0.1:9"])).starts_with("--target: give --udp HOST:PORT only"));
        assert_eq!(
            msg(lp(&["--target", "127.0.0.1:9"])),
            "--target 127.0.0.1:9: must be udp://HOST:PORT"
        );
        // The target never had it.
        assert!(msg(Args::parse_for(["--target", "udp://127.0.0.1:9"].map(String::from), &TARGET)).starts_with("--target: unknown flag"));
    }

    #[test]
    fn controller_parameters_by_name_and_their_errors() {
        let a = |v: &[&str]| lp(v).unwrap();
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
                &["--controller", "mltde", "--param", "ts=0.002"][..],
                "--param ts=0.002: the controller's ts must be the loop's period, 0.001 s",
            ),
        ] {
            let e = loop_config(&a(argv)).unwrap_err();
            let m = e.to_string();
            assert!(m.starts_with(err), "{m}");
            // Python says the same with its keyword.
            assert!(e.to_keyword_string().starts_with(&err.replacen("--param", "params", 1)), "{m}");
        }
    }

    #[test]
    fn flags_values_and_errors() {
        let a = args(&["--udp", "127.0.0.1:5", "--duration=2.5", "--no-rt"]).unwrap();
        assert!(a.has("no-rt"));
        assert_eq!(a.str("udp"), Some("127.0.0.1:5"));
        assert_eq!(a.str("duration"), Some("2.5"));
        assert!(a.only(&["udp", "duration", "no-rt"]).is_ok());
        assert!(msg(a.only(&["udp", "no-rt"])).starts_with("--duration: unknown flag"));
        assert_eq!(msg(args(&["--duration"])), "--duration: needs a value");
        assert!(msg(args(&["stray"])).starts_with("stray: unexpected argument"));
        let a = args(&["--udp", "127.0.0.1:5"]).unwrap();
        assert_eq!(msg(open_link(&a, "udp", "peer", false)), "--peer: ADDR is required with --udp");
        let a = args(&["--udp", "127.0.0.1:0", "--peer", "nonsense"]).unwrap();
        assert!(msg(open_link(&a, "udp", "peer", false)).contains("--peer nonsense: not an IP:PORT"));
        // The loop's local address and the baud rate default to the spec's.
        let a = lp(&["--udp", "127.0.0.1:9"]).unwrap();
        assert_eq!(a.value("bind"), Some("127.0.0.1:0"));
        assert_eq!(a.str("bind"), None);
        let a = args(&["--udp", "127.0.0.1:0", "--peer", "127.0.0.1:0"]).unwrap();
        assert_eq!(
            msg(open_link(&a, "udp", "peer", false)),
            "--peer 127.0.0.1:0: the peer's port must be in 1..=65535"
        );
        let a = lp(&["--serial", "/nonexistent/tty"]).unwrap();
        let e = open_link(&a, "bind", "peer", false).err().unwrap();
        assert_eq!(e.io_kind(), Some(std::io::ErrorKind::NotFound));
        assert!(e.to_string().contains("cannot open serial device /nonexistent/tty"));
        let a = lp(&["--serial", "/nonexistent/tty", "--baud", "7"]).unwrap();
        assert_eq!(
            msg(open_link(&a, "bind", "peer", false)),
            "--baud 7: must be a standard rate such as 115200 or 921600"
        );
    }
}
