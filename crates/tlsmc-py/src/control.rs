//! The controller loop's state machine (tlsmc-rt's `LoopState`) for the Python bridge: the
//! bridge opens the link, times the period and writes files; everything a received frame or a
//! deadline means is decided here, by the same code the Rust loop runs.

use std::io;
use std::sync::LazyLock;

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray2};
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyTuple};

use tlsmc_core::error::Num;
use tlsmc_core::scenario::ControllerKind;
use tlsmc_rt::cli::{default_of, Opt, RtMode, LOOP_OPTIONS};
use tlsmc_rt::log::{Row, LOG_WIDTH};
use tlsmc_rt::loop_state::{rules, Sent, MAX_KEPT_DURATION_S, MAX_PHASE_US, MAX_SPIN_US, MAX_STARTUP_TIMEOUT_S};
use tlsmc_rt::transport::Event;
use tlsmc_rt::{Error, ExitReason, LoopConfig, LoopState};
use tlsmc_wire::{decode, DecodeError, StreamDecoder};

use crate::errors::{CoreResult, RtError};

/// A whole number of µs in `0..=max` given from Python, as ns (the rule the CLI's `--phase-us`
/// and `--spin-us` follow).
fn us_to_ns(option: &str, us: i64, max: u64, rule: fn() -> String) -> PyResult<u64> {
    match u64::try_from(us) {
        Ok(v) if v <= max => Ok(v * 1000),
        _ => Err(RtError(Error::config(option, us, rule())).into()),
    }
}

/// The Python arguments' defaults: the option table's (`LOOP_OPTIONS`, through
/// [`LoopConfig::default`]), in the arguments' units; the signatures below take them from here.
struct Defaults {
    controller: &'static str,
    duration: f64,
    phase_us: i64,
    spin_us: i64,
    stale_periods: i64,
    watchdog_us: i64,
    startup_timeout: f64,
    window: (f64, f64),
    bind: &'static str,
    baud_rate: u32,
    realtime: bool,
    priority: i32,
}

static DEFAULTS: LazyLock<Defaults> = LazyLock::new(|| {
    let c = LoopConfig::default();
    let table = tlsmc_rt::cli::Args::defaults(LOOP_OPTIONS);
    // `LoopConfig::default()` panics on a table default its own rules refuse (cli.rs's tests build it, so
    // such a table does not ship); the values read from the table directly fall back to 0 here,
    // which the arguments' own checks then refuse, naming them.
    Defaults {
        controller: c.kind.name(),
        duration: c.duration,
        phase_us: i64::try_from(c.phase_ns / 1000).unwrap_or_default(),
        spin_us: i64::try_from(c.spin_ns / 1000).unwrap_or_default(),
        stale_periods: i64::from(c.stale_periods),
        watchdog_us: i64::from(c.watchdog_us),
        startup_timeout: c.startup_timeout_ns as f64 / 1e9,
        window: c.window,
        bind: default_of(LOOP_OPTIONS, "bind").unwrap_or_default(),
        baud_rate: default_of(LOOP_OPTIONS, "baud").and_then(|b| b.parse().ok()).unwrap_or_default(),
        realtime: RtMode::from_args(&table).is_ok_and(|m| m == RtMode::Auto),
        priority: tlsmc_rt::cli::priority(&table).unwrap_or_default(),
    }
});

fn int_in<T: TryFrom<i64>>(option: &str, v: i64, rule: &str) -> PyResult<T> {
    T::try_from(v).map_err(|_| RtError(Error::config(option, v, rule)).into())
}

/// `params`: a sequence of `NAME=VALUE` strings (one string alone is refused, not split into
/// characters).
fn param_items(params: Option<&Bound<'_, PyAny>>) -> PyResult<Vec<String>> {
    let rule = "must be a sequence of NAME=VALUE strings";
    match params {
        None => Ok(Vec::new()),
        Some(p) if p.is_instance_of::<pyo3::types::PyString>() => {
            Err(RtError(Error::config("params", format!("{p}"), format!("{rule}, not one string"))).into())
        }
        Some(p) => p.extract().map_err(|_| RtError(Error::usage("params", rule)).into()),
    }
}

/// The loop's configuration from Python's arguments (the rules are `LoopConfig::check`'s).
#[allow(clippy::too_many_arguments)]
fn loop_config(
    controller: &str,
    duration: f64,
    phase_us: i64,
    spin_us: i64,
    stale_periods: i64,
    watchdog_us: i64,
    startup_timeout: f64,
    window: (f64, f64),
    params: &[String],
) -> PyResult<LoopConfig> {
    let kind = ControllerKind::parse(controller).ok_or_else(|| {
        PyErr::from(RtError(Error::config(
            "controller",
            format!("{controller:?}"),
            ControllerKind::rule(),
        )))
    })?;
    // Every row is kept in memory here (the binary streams its log to a file instead): a day's
    // run would hold 8 GB. Longer runs are refused, naming the option.
    if !(duration.is_finite() && duration > 0.0 && duration <= MAX_KEPT_DURATION_S) {
        return Err(RtError(Error::config("duration", Num(duration), rules::duration_from_python())).into());
    }
    if !(startup_timeout.is_finite() && startup_timeout > 0.0 && startup_timeout <= MAX_STARTUP_TIMEOUT_S) {
        return Err(RtError(Error::config("startup_timeout", Num(startup_timeout), rules::startup_timeout())).into());
    }
    let mut cfg = LoopConfig {
        kind,
        duration,
        phase_ns: us_to_ns("phase_us", phase_us, MAX_PHASE_US, rules::phase)?,
        spin_ns: us_to_ns("spin_us", spin_us, MAX_SPIN_US, rules::spin)?,
        stale_periods: int_in("stale_periods", stale_periods, &rules::stale_periods())?,
        watchdog_us: int_in("watchdog_us", watchdog_us, &rules::watchdog())?,
        startup_timeout_ns: (startup_timeout * 1e9).round() as u64,
        window,
        ..LoopConfig::default()
    };
    for item in params {
        cfg.set_param("params", item).py()?;
    }
    cfg.check().py()?;
    Ok(cfg)
}

/// One run of the 1 kHz controller loop (tlsmc-rt's state machine), driven from Python.
///
/// The driver hands it every received datagram (`on_datagram`) or serial chunk (`on_stream`) with
/// its arrival time, calls `on_deadline` at each deadline and sends what it returns, reports how
/// each send went, and asks `after_cycle` whether the run is over. Times are ns on
/// `time.monotonic_ns()`'s clock. Every stepped state's log row is kept (`log()`), the counters
/// are in `report()` — the same report, key for key, as `tlsmc-rt`'s.
#[pyclass(module = "tlsmc._tlsmc", name = "LoopState")]
pub struct PyLoopState {
    inner: LoopState,
    rows: Vec<Row>,
    stream: StreamDecoder,
    /// What a keyed serial link skipped (it finds the frames itself).
    link_skipped: u64,
}

impl PyLoopState {
    fn take(&mut self, ev: Event) -> bool {
        match self.inner.on_event(ev) {
            Some(row) => {
                self.rows.push(row);
                true
            }
            None => false,
        }
    }
}

fn kind_of(err: &Bound<'_, PyAny>) -> io::ErrorKind {
    err.getattr("errno")
        .ok()
        .and_then(|e| e.extract::<i32>().ok())
        .map_or(io::ErrorKind::Other, |errno| io::Error::from_raw_os_error(errno).kind())
}

#[pymethods]
impl PyLoopState {
    #[new]
    #[pyo3(signature = (*, controller = DEFAULTS.controller, duration = DEFAULTS.duration, phase_us = DEFAULTS.phase_us,
        spin_us = DEFAULTS.spin_us, stale_periods = DEFAULTS.stale_periods, watchdog_us = DEFAULTS.watchdog_us,
        startup_timeout = DEFAULTS.startup_timeout, window = DEFAULTS.window, params = None, link = ""))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        controller: &str,
        duration: f64,
        phase_us: i64,
        spin_us: i64,
        stale_periods: i64,
        watchdog_us: i64,
        startup_timeout: f64,
        window: (f64, f64),
        params: Option<&Bound<'_, PyAny>>,
        link: &str,
    ) -> PyResult<Self> {
        let cfg = loop_config(
            controller,
            duration,
            phase_us,
            spin_us,
            stale_periods,
            watchdog_us,
            startup_timeout,
            window,
            &param_items(params)?,
        )?;
        let inner = LoopState::new(&cfg, link).py()?;
        // Rows for up to ten minutes are reserved now; a longer run grows the log as it goes.
        let rows = Vec::with_capacity(inner.steps_expected().min(600_000) as usize);
        Ok(Self {
            inner,
            rows,
            stream: StreamDecoder::new(),
            link_skipped: 0,
        })
    }

    /// This run's id, sent in every command (docs/protocol.md).
    #[getter]
    fn run_id(&self) -> u32 {
        self.inner.run_id()
    }

    /// Whether the first state has come (it fixes the deadline grid and t = 0).
    #[getter]
    fn started(&self) -> bool {
        self.inner.started()
    }

    /// The next deadline (ns).
    #[getter]
    fn deadline(&self) -> u64 {
        self.inner.deadline()
    }

    /// Steps in the full run (`duration / Ts`).
    #[getter]
    fn steps_expected(&self) -> u64 {
        self.inner.steps_expected()
    }

    /// Spin this long before each deadline (ns).
    #[getter]
    fn spin_ns(&self) -> u64 {
        self.inner.config().spin_ns
    }

    /// Why the tracking statistics will be missing or partial (a run shorter than the window's
    /// end), or `None`; the report's `tracking.warning`.
    #[getter]
    fn window_warning(&self) -> Option<String> {
        let c = self.inner.config();
        tlsmc_rt::report::window_warning(c.duration, c.window)
    }

    /// Names of the controller's adapted gains (the log's `gain1`, … in order).
    #[getter]
    fn gain_names(&self) -> Vec<&'static str> {
        self.inner.gain_names().to_vec()
    }

    /// Counts `n` frames that queued before the loop was ready (old, not used).
    #[pyo3(signature = (n = 1))]
    fn discard(&mut self, n: u64) {
        for _ in 0..n.min(100_000) {
            self.inner.discard();
        }
    }

    /// Starts the start-up timeout at `now`; returns when it gives up (ns).
    fn begin_startup(&mut self, now: u64) -> u64 {
        self.inner.begin_startup(now)
    }

    /// Raises `StartupError` once the start-up timeout has passed without a valid state.
    fn check_startup(&self, now: u64) -> PyResult<()> {
        self.inner.check_startup(now).py()
    }

    /// One datagram that arrived at `at`; `from_peer` is false for one from another address
    /// (dropped and counted, never decoded). Returns whether it was a state that was stepped.
    #[pyo3(signature = (data, at, from_peer = true))]
    fn on_datagram(&mut self, data: &[u8], at: u64, from_peer: bool) -> bool {
        let ev = if from_peer {
            match decode(data) {
                Ok(frame) => Event::Frame { frame, at_ns: at },
                Err(e) => Event::Invalid(e),
            }
        } else {
            // The address is not needed: the frame is only counted.
            Event::WrongPeer(std::net::SocketAddr::from(([0, 0, 0, 0], 0)))
        };
        self.take(ev)
    }

    /// A frame the link's key refused (`FrameKey.open`'s name: `unauthenticated`, `auth_failed`,
    /// `replayed`), counted as tlsmc-rt's keyed links count it.
    fn on_refused(&mut self, reason: &str) -> PyResult<()> {
        let e = match reason {
            "unauthenticated" => DecodeError::Unauthenticated,
            "auth_failed" => DecodeError::AuthFailed,
            "replayed" => DecodeError::Replayed,
            _ => {
                return Err(crate::errors::parameter(
                    "reason",
                    format!(
                        "reason {:?}: must be unauthenticated, auth_failed or replayed",
                        reason.chars().take(40).collect::<String>()
                    ),
                ))
            }
        };
        self.take(Event::Invalid(e));
        Ok(())
    }

    /// Bytes a keyed serial link skipped while looking for frames (`FrameKey.skipped_bytes`),
    /// reported with the loop's own.
    fn link_skipped_bytes(&mut self, n: u64) {
        self.link_skipped = n;
    }

    /// Bytes from a serial line that arrived at `at`, searched for frames; returns how many
    /// states were stepped.
    fn on_stream(&mut self, data: &[u8], at: u64) -> u32 {
        let mut events = Vec::new();
        self.stream.push_slice(data, |r| {
            events.push(match r {
                Ok(frame) => Event::Frame { frame, at_ns: at },
                Err(e) => Event::Invalid(e),
            });
        });
        events.into_iter().map(|ev| u32::from(self.take(ev))).sum()
    }

    /// An `OSError` of the link's receive or send (counted by its errno's kind).
    fn on_io_error(&mut self, err: &Bound<'_, PyAny>) {
        self.inner.on_io_error(kind_of(err));
    }

    /// The deadline, woken at `wake`: the command frame to send, or `None` if no state came.
    fn on_deadline<'py>(&mut self, py: Python<'py>, wake: u64) -> Option<Bound<'py, PyBytes>> {
        self.inner.on_deadline(wake).map(|f| PyBytes::new(py, &f))
    }

    /// How the command went out (`ok`: the link took it); `now` is after the send.
    fn on_sent(&mut self, ok: bool, now: u64) {
        self.inner.on_sent(if ok { Sent::Yes } else { Sent::No }, now);
    }

    /// After a deadline: `"duration"` or `"stale_target"` if the run ends now, else `None` (and the
    /// next deadline is set).
    fn after_cycle(&mut self, now: u64) -> Option<&'static str> {
        self.inner.after_cycle(now).map(ExitReason::name)
    }

    /// The run was stopped from outside (Ctrl-C, SIGTERM).
    fn stop_by_signal(&mut self) {
        self.inner.stop(ExitReason::Signal);
    }

    /// A zero-torque command frame (stamped `now`), counted as attempted.
    fn zero_command<'py>(&mut self, py: Python<'py>, now: u64) -> Bound<'py, PyBytes> {
        PyBytes::new(py, &self.inner.zero_command(now))
    }

    /// How a zero-torque command went out.
    fn on_zero_sent(&mut self, ok: bool) {
        self.inner.on_zero_sent(if ok { Sent::Yes } else { Sent::No });
    }

    /// The report as a dict (`role` names the driver); the same keys as `tlsmc-rt`'s report.
    #[pyo3(signature = (role = "bridge"))]
    fn report(&mut self, py: Python<'_>, role: &str) -> PyResult<Py<PyAny>> {
        let rep = self.inner.report_mut();
        rep.drops.serial_skipped_bytes = self.stream.skipped_bytes() + self.link_skipped;
        rep.log_rows_written = Some(self.rows.len() as u64);
        let text = rep.to_json(role).to_string();
        Ok(py.import("json")?.call_method1("loads", (text,))?.unbind())
    }

    /// Every stepped state's row, shape `(steps, len(LOG_COLUMNS))`.
    fn log<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let flat: Vec<f64> = self.rows.iter().flatten().copied().collect();
        let a = Array2::from_shape_vec((self.rows.len(), LOG_WIDTH), flat).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        Ok(a.into_pyarray(py))
    }
}

/// Runs the Rust loop (`tlsmc-rt`'s `run_loop`: its own thread, timing and I/O) against a target
/// and returns `(report, log)` — the same report and log rows a `LoopState` driven from Python
/// gives. Give `udp` (the target's address) with `bind` (the local one), or `serial` (a tty
/// path). The interpreter is released while it runs; Ctrl-C stops the run (zero torque sent,
/// `exit_reason = "signal"`) and the report is returned.
#[pyfunction]
#[pyo3(signature = (*, udp = None, bind = DEFAULTS.bind, serial = None, baud_rate = DEFAULTS.baud_rate,
    controller = DEFAULTS.controller, duration = DEFAULTS.duration, phase_us = DEFAULTS.phase_us, spin_us = DEFAULTS.spin_us,
    stale_periods = DEFAULTS.stale_periods, watchdog_us = DEFAULTS.watchdog_us, startup_timeout = DEFAULTS.startup_timeout,
    window = DEFAULTS.window, params = None, realtime = DEFAULTS.realtime, priority = DEFAULTS.priority, key = None))]
#[allow(clippy::too_many_arguments)]
pub fn run_loop<'py>(
    py: Python<'py>,
    udp: Option<&str>,
    bind: &str,
    serial: Option<&str>,
    baud_rate: u32,
    controller: &str,
    duration: f64,
    phase_us: i64,
    spin_us: i64,
    stale_periods: i64,
    watchdog_us: i64,
    startup_timeout: f64,
    window: (f64, f64),
    params: Option<&Bound<'py, PyAny>>,
    realtime: bool,
    priority: i32,
    key: Option<&str>,
) -> PyResult<(Py<PyAny>, Bound<'py, PyArray2<f64>>)> {
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::sync::Arc;
    use tlsmc_rt::transport::{baud, Serial, Transport, Udp};

    let cfg = loop_config(
        controller,
        duration,
        phase_us,
        spin_us,
        stale_periods,
        watchdog_us,
        startup_timeout,
        window,
        &param_items(params)?,
    )?;
    crate::rt::check_priority(priority.into())?;
    let key = crate::wire::key_arg(key)?;
    let addr = |option: &str, s: &str| -> PyResult<std::net::SocketAddr> {
        s.parse()
            .map_err(|_| RtError(Error::config(option, s, "not an IP:PORT address")).into())
    };
    let mut link: Box<dyn Transport + Send> = match (udp, serial) {
        (Some(target), None) => {
            let (local, peer) = (addr("bind", bind)?, addr("udp", target)?);
            if peer.port() == 0 {
                return Err(RtError(Error::config("udp", target, "the target's port must be in 1..=65535")).into());
            }
            Box::new(
                Udp::bind(local, peer)
                    .map_err(|e| RtError(Error::io(format!("cannot bind UDP {local}"), e)))?
                    .with_key(key),
            )
        }
        (None, Some(path)) => {
            let b = baud(baud_rate).ok_or_else(|| RtError(Error::config("baud_rate", baud_rate, rules::baud())))?;
            Box::new(
                Serial::open(std::path::Path::new(path), b)
                    .map_err(|e| RtError(Error::io("serial link", e)))?
                    .with_key(key),
            )
        }
        _ => return Err(RtError(Error::usage("udp", "give one of `udp` (with `bind`) or `serial`")).into()),
    };
    let steps = (cfg.duration / (cfg.period_ns as f64 * 1e-9)).round() as usize;
    let (mut tx, rx) = tlsmc_rt::ring::ring::<LOG_WIDTH>(4096);
    let collector = tlsmc_rt::log::spawn_collector(rx, steps.min(600_000)).map_err(|e| RtError(Error::io("sample log", e)))?;
    let stop = Arc::new(AtomicBool::new(false));
    let stop2 = Arc::clone(&stop);
    let handle = std::thread::Builder::new()
        .name("tlsmc-loop".into())
        .spawn(move || {
            let mode = if realtime { RtMode::Auto } else { RtMode::Off };
            let rt = mode.apply(priority, "tlsmc loop");
            let r = tlsmc_rt::control::run_loop(&cfg, link.as_mut(), &stop2, &mut tx, rt);
            drop(tx);
            r
        })
        .map_err(|e| RtError(Error::io("cannot start the loop thread", e)))?;
    while !handle.is_finished() {
        py.detach(|| std::thread::sleep(std::time::Duration::from_millis(10)));
        if py.check_signals().is_err() {
            // Ctrl-C: the loop stops within a period, sends zero torque and reports "signal".
            stop.store(true, Ordering::Relaxed);
        }
    }
    let result = py
        .detach(|| handle.join())
        .map_err(|_| PyRuntimeError::new_err("the loop thread panicked"))?;
    let rows = py
        .detach(|| collector.join())
        .map_err(|_| PyRuntimeError::new_err("the log thread panicked"))?;
    let mut rep = result.py()?;
    rep.log_rows_written = Some(rows.len() as u64);
    let text = rep.to_json("loop").to_string();
    let report = py.import("json")?.call_method1("loads", (text,))?.unbind();
    let flat: Vec<f64> = rows.iter().flatten().copied().collect();
    let a = Array2::from_shape_vec((rows.len(), LOG_WIDTH), flat).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    Ok((report, a.into_pyarray(py)))
}

/// Writes a loop's log (`LoopState.log()` or `run_loop`'s, columns `LOG_COLUMNS`) as MCAP: the
/// channels `tlsmc-rt --mcap` writes (tlsmc-rt's `log::MCAP_CHANNELS`, one per signal family,
/// JSON schemas), `/gains` named after `controller`'s gains; `params` (a JSON object, the
/// report's `controller_params`) goes into the file's metadata.
#[pyfunction]
#[pyo3(signature = (path, log, controller, params = "{}"))]
#[allow(clippy::needless_pass_by_value)] // PyO3 extracts arguments by value
pub fn write_loop_mcap(
    py: Python<'_>,
    path: std::path::PathBuf,
    log: numpy::PyReadonlyArray2<'_, f64>,
    controller: &str,
    params: &str,
) -> PyResult<()> {
    use tlsmc_core::Controller;
    let params: serde_json::Value = match serde_json::from_str(params) {
        Ok(v @ serde_json::Value::Object(_)) => v,
        _ => {
            return Err(RtError(Error::config(
                "params",
                format!("{params:?}"),
                "must be a JSON object (the report's controller_params)",
            ))
            .into())
        }
    };
    let a = log.as_array();
    if a.ncols() != LOG_WIDTH {
        return Err(RtError(Error::config(
            "log",
            format!("{} columns", a.ncols()),
            format!("must have the {LOG_WIDTH} LOG_COLUMNS"),
        ))
        .into());
    }
    let kind = ControllerKind::parse(controller).ok_or_else(|| {
        PyErr::from(RtError(Error::config(
            "controller",
            format!("{controller:?}"),
            ControllerKind::rule(),
        )))
    })?;
    let gains = tlsmc_core::scenario::experiment().controllers.build(kind).py()?.gain_names();
    let rows: Vec<Row> = a.rows().into_iter().map(|r| core::array::from_fn(|i| r[i])).collect();
    py.detach(|| tlsmc_rt::log::write_mcap(&path, &rows, kind.name(), gains, &params))?;
    Ok(())
}

/// The `--help` text of `tlsmc-rt` (`which = "loop"`) or `tlsmc-target` (`"target"`), from the
/// option table the binaries parse with (the Python CLI is checked against it).
#[pyfunction]
pub fn cli_help(which: &str) -> PyResult<String> {
    match which {
        "loop" => Ok(tlsmc_rt::cli::loop_help()),
        "target" => Ok(tlsmc_rt::cli::target_help()),
        _ => Err(RtError(Error::config("which", format!("{which:?}"), "must be \"loop\" or \"target\"")).into()),
    }
}

/// A tracking window `(start, end)` (s) of a run of `duration` s, by tlsmc-rt's rule
/// (`cli::window_bounds`): an infinite bound is the run's own (`-inf` its start, `inf` its last
/// sample: `duration`, or for a real-time loop (`loop_run`) one period before it, where the loops'
/// last step is); `ParameterError` naming `window` and the good bound otherwise.
#[pyfunction]
#[pyo3(signature = (start, end, duration, loop_run = false))]
pub fn window_bounds(start: f64, end: f64, duration: f64, loop_run: bool) -> PyResult<(f64, f64)> {
    let last = if loop_run {
        tlsmc_rt::cli::loop_last_sample(duration)
    } else {
        duration
    };
    tlsmc_rt::cli::window_bounds(start, end, last).map_err(|rule| RtError(Error::config("window", format!("{start},{end}"), rule)).into())
}

/// The real-time mode `--rt RT` (`None`: not given) and the deprecated `--no-rt` ask for, by the
/// binaries' rule (`"auto"` or `"off"`; not both spellings at once), and the deprecation warnings
/// to print.
#[pyfunction]
#[pyo3(signature = (rt, no_rt = false))]
pub fn rt_mode(rt: Option<&str>, no_rt: bool) -> PyResult<(&'static str, Vec<String>)> {
    let mut argv = Vec::new();
    if let Some(m) = rt {
        argv.extend(["--rt".to_string(), m.to_string()]);
    }
    if no_rt {
        argv.push("--no-rt".to_string());
    }
    let args = tlsmc_rt::cli::Args::parse_for(argv, LOOP_OPTIONS).py()?;
    Ok((RtMode::from_args(&args).py()?.name(), args.deprecations()))
}

/// An option table (`tlsmc_rt::cli::LOOP_OPTIONS` or `TARGET_OPTIONS`) as Python data, in
/// `--help`'s order: `(name, value, default, help)` for each option, `value` empty for a switch
/// and `default` empty for none. The Python CLI builds its parsers from it.
pub fn option_table<'py>(py: Python<'py>, opts: &[Opt]) -> PyResult<Bound<'py, PyTuple>> {
    PyTuple::new(py, opts.iter().map(|o| (o.name, o.value, o.default, o.help)))
}
