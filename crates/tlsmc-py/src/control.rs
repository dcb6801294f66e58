//! The controller loop's state machine (tlsmc-rt's `LoopState`) for the Python bridge: the
//! bridge opens the link, times the period and writes files; everything a received frame or a
//! deadline means is decided here, by the same code the Rust loop runs.

use std::io;

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray2};
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyTuple};

use tlsmc_core::error::Num;
use tlsmc_core::scenario::{ControllerKind, Scenario};
use tlsmc_rt::log::{log_width, LogLayout, LOG_WIDTH, ROW_MAX};
use tlsmc_rt::loop_state::{AnyLoop, Sent};
use tlsmc_rt::options::{
    self, LoopOptions, Spec, BAUD, BIND, CONTROLLER, MAX_KEPT_DURATION_S, PARAM, PHASE_US, PRIORITY, SPIN_US, STALE_PERIODS,
    STARTUP_TIMEOUT, WATCHDOG_US, WINDOW,
};
use tlsmc_rt::rtsys::RtMode;
use tlsmc_rt::transport::Event;
use tlsmc_rt::{on_loop, Error, ExitReason, LoopConfig, LoopState, Sample};
use tlsmc_wire::{decode, DecodeError, Status, StreamDecoder, MAX_JOINTS};

use crate::errors::{CoreResult, RtError};
use crate::scenario::{on_scenario, DynArmScenario, DynScenario, PyRawScenario};

/// `params`: a sequence of `NAME=VALUE` strings (one string alone is refused, not split into
/// characters).
fn param_items(params: Option<&Bound<'_, PyAny>>) -> PyResult<Vec<String>> {
    let rule = "must be a sequence of NAME=VALUE strings";
    match params {
        None => Ok(Vec::new()),
        Some(p) if p.is_instance_of::<pyo3::types::PyString>() => {
            Err(RtError(Error::config(&PARAM, format!("{p}"), format!("{rule}, not one string"))).into())
        }
        Some(p) => p.extract().map_err(|_| RtError(Error::usage(&PARAM, rule)).into()),
    }
}

/// The loop's configuration from Python's arguments (checked by `LoopConfig::from_options`,
/// against the spec); `params` are set on the experiment's controllers (a scenario's take them
/// instead: pass none).
fn loop_config(o: &LoopOptions<'_>, params: &[String]) -> PyResult<LoopConfig> {
    // Every row is kept in memory here (the binary streams its log to a file instead): a day's
    // run would hold 8 GB. Longer runs are refused, naming the option.
    if !(o.duration.is_finite() && o.duration > 0.0 && o.duration <= MAX_KEPT_DURATION_S) {
        let rule = options::duration_from_python(LOG_WIDTH * 8);
        return Err(RtError(Error::config(&options::DURATION, Num(o.duration), rule)).into());
    }
    let mut cfg = LoopConfig::from_options(o).py()?;
    for item in params {
        cfg.set_param(&PARAM.name(), item).py()?;
    }
    cfg.check().py()?;
    Ok(cfg)
}

fn scenario_loop<const N: usize, P: tlsmc_rt::loop_state::PositionLimits<N>>(
    cfg: &LoopConfig,
    s: &Scenario<N, P>,
    params: &[String],
    link: &str,
) -> PyResult<AnyLoop>
where
    AnyLoop: From<LoopState<N>>,
{
    let items: Vec<&str> = params.iter().map(String::as_str).collect();
    Ok(LoopState::from_scenario(cfg, s, &items, &PARAM, link).py()?.into())
}

/// A `tlsmc.Scenario` (its `raw`) or a `RawScenario`, as the one the bindings hold.
fn raw_scenario<'py>(scenario: &Bound<'py, PyAny>) -> PyResult<PyRef<'py, PyRawScenario>> {
    if let Ok(s) = scenario.extract::<PyRef<'py, PyRawScenario>>() {
        return Ok(s);
    }
    scenario
        .getattr("raw")
        .ok()
        .and_then(|r| r.extract::<PyRef<'py, PyRawScenario>>().ok())
        .ok_or_else(|| crate::errors::wrong_type("scenario", "a tlsmc.Scenario or a RawScenario", scenario))
}

/// The loop of the Python arguments: the experiment, or `scenario`'s (its duration when `o` has
/// none, its controllers with `params` set on them).
fn build_loop(
    scenario: Option<&Bound<'_, PyAny>>,
    o: LoopOptions<'_>,
    duration: Option<f64>,
    params: &[String],
    link: &str,
) -> PyResult<AnyLoop> {
    let raw = scenario.map(raw_scenario).transpose()?;
    let duration = match (&raw, duration) {
        (_, Some(d)) => d,
        (Some(r), None) => on_scenario!(&r.inner, s => s.config.duration),
        (None, None) => o.duration,
    };
    let own_params: &[String] = if raw.is_some() { &[] } else { params };
    let cfg = loop_config(&LoopOptions { duration, ..o }, own_params)?;
    match raw {
        None => Ok(LoopState::new(&cfg, link).py()?.into()),
        Some(r) => on_scenario!(&r.inner, s => scenario_loop(&cfg, s, params, link)),
    }
}

/// One run of the 1 kHz controller loop (tlsmc-rt's state machine) over 1 to 7 joints, driven
/// from Python.
///
/// The wire's driver hands it every received datagram (`on_datagram`) or serial chunk
/// (`on_stream`) with its arrival time, calls `on_deadline` at each deadline and sends what it
/// returns, reports how each send went, and asks `after_cycle` whether the run is over. Another
/// link (a robot that is the clock) hands it each state (`on_sample`), applies `torque()` and says
/// how that went (`on_torque_sent`) until `complete`. Times are ns on `time.monotonic_ns()`'s
/// clock. Every stepped state's log row is kept (`log()`, columns `columns`), the counters are in
/// `report()` — the same report, key for key, as `tlsmc-rt`'s.
#[pyclass(module = "tlsmc._tlsmc", name = "LoopState")]
pub struct PyLoopState {
    inner: AnyLoop,
    /// Every row's first `width` values, one row after the other.
    rows: Vec<f64>,
    width: usize,
    stream: StreamDecoder,
    /// What a keyed serial link skipped (it finds the frames itself).
    link_skipped: u64,
}

impl PyLoopState {
    fn keep(&mut self, row: Option<&tlsmc_rt::log::Row>) -> bool {
        match row {
            Some(row) => {
                self.rows.extend_from_slice(&row[..self.width]);
                true
            }
            None => false,
        }
    }

    fn take(&mut self, ev: Event) -> bool {
        let row = on_loop!(&mut self.inner, st => st.on_event(ev));
        self.keep(row.as_ref())
    }

    fn steps(&self) -> usize {
        self.rows.len() / self.width
    }
}

fn kind_of(err: &Bound<'_, PyAny>) -> io::ErrorKind {
    err.getattr("errno")
        .ok()
        .and_then(|e| e.extract::<i32>().ok())
        .map_or(io::ErrorKind::Other, |errno| io::Error::from_raw_os_error(errno).kind())
}

/// One value per joint from Python (`name` in an error), in a 7-joint array; `None`: zeros.
fn joint_values(name: &str, v: Option<Vec<f64>>, joints: usize) -> PyResult<[f64; MAX_JOINTS]> {
    let mut out = [0.0; MAX_JOINTS];
    if let Some(v) = v {
        if v.len() != joints {
            return Err(RtError(Error::config(
                name,
                format!("{} values", v.len()),
                format!("must have one value per joint ({joints})"),
            ))
            .into());
        }
        out[..joints].copy_from_slice(&v);
    }
    Ok(out)
}

#[pymethods]
impl PyLoopState {
    #[new]
    #[pyo3(signature = (*, scenario = None, controller = CONTROLLER.default.text(), duration = None,
        phase_us = PHASE_US.default.int(), spin_us = SPIN_US.default.int(), stale_periods = STALE_PERIODS.default.int(),
        watchdog_us = WATCHDOG_US.default.int(), startup_timeout = STARTUP_TIMEOUT.default.num(),
        window = WINDOW.default.pair(), params = None, link = ""))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        scenario: Option<&Bound<'_, PyAny>>,
        controller: &str,
        duration: Option<f64>,
        phase_us: i64,
        spin_us: i64,
        stale_periods: i64,
        watchdog_us: i64,
        startup_timeout: f64,
        window: (f64, f64),
        params: Option<&Bound<'_, PyAny>>,
        link: &str,
    ) -> PyResult<Self> {
        let o = LoopOptions {
            controller,
            duration: LoopOptions::default().duration,
            window,
            phase_us,
            spin_us,
            stale_periods,
            watchdog_us,
            startup_timeout,
        };
        let inner = build_loop(scenario, o, duration, &param_items(params)?, link)?;
        let width = log_width(inner.joints());
        let steps = on_loop!(&inner, st => st.steps_expected());
        // Rows for up to ten minutes are reserved now; a longer run grows the log as it goes.
        let rows = Vec::with_capacity(steps.min(600_000) as usize * width);
        Ok(Self {
            inner,
            rows,
            width,
            stream: StreamDecoder::new(),
            link_skipped: 0,
        })
    }

    /// This run's id, sent in every command (docs/protocol.md).
    #[getter]
    fn run_id(&self) -> u32 {
        on_loop!(&self.inner, st => st.run_id())
    }

    /// The joint count (1 to 7).
    #[getter]
    fn joints(&self) -> usize {
        self.inner.joints()
    }

    /// The log's column names, in order (`LOG_COLUMNS` for one joint; `theta_1`, … for more).
    #[getter]
    fn columns(&self) -> Vec<String> {
        self.inner.layout().columns()
    }

    /// Whether the first state has come (it fixes the deadline grid and t = 0).
    #[getter]
    fn started(&self) -> bool {
        on_loop!(&self.inner, st => st.started())
    }

    /// Whether the run has all its steps (later states are not part of it).
    #[getter]
    fn complete(&self) -> bool {
        on_loop!(&self.inner, st => st.complete())
    }

    /// The next deadline (ns).
    #[getter]
    fn deadline(&self) -> u64 {
        on_loop!(&self.inner, st => st.deadline())
    }

    /// Steps in the full run (`duration / Ts`).
    #[getter]
    fn steps_expected(&self) -> u64 {
        on_loop!(&self.inner, st => st.steps_expected())
    }

    /// Spin this long before each deadline (ns).
    #[getter]
    fn spin_ns(&self) -> u64 {
        self.inner.config().spin_ns
    }

    /// The run's length (s): the `duration` given, else the scenario's, else the option table's.
    #[getter]
    fn duration(&self) -> f64 {
        self.inner.config().duration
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
            on_loop!(&mut self.inner, st => st.discard());
        }
    }

    /// Starts the start-up timeout at `now`; returns when it gives up (ns).
    fn begin_startup(&mut self, now: u64) -> u64 {
        on_loop!(&mut self.inner, st => st.begin_startup(now))
    }

    /// Raises `StartupError` once the start-up timeout has passed without a valid state.
    fn check_startup(&self, now: u64) -> PyResult<()> {
        on_loop!(&self.inner, st => st.check_startup(now)).py()
    }

    /// One state from a link of the caller's own (any link: a robot that is the clock, a
    /// topic): sample `index` since the run's first (t = index · Ts), arrived at `at` (ns), the
    /// joint positions `theta` (rad; one per joint), the velocities `theta_dot` (rad/s; read only
    /// by a scenario with an ideal sensor), the torques `tau` the robot applied (N·m), `lost`
    /// samples lost just before it, the link's number `seq` (default `index + 1`), its `status`
    /// bits, whether the torque applied was this run's (`ours`), and a round trip (µs). Returns
    /// whether it was stepped (not once the run is complete); then `torque()` is the command.
    #[pyo3(signature = (index, at, theta, theta_dot = None, tau = None, *, lost = 0, seq = None, status = 0, ours = true,
        rtt_us = f64::NAN))]
    #[allow(clippy::too_many_arguments)]
    fn on_sample(
        &mut self,
        index: u64,
        at: u64,
        theta: Vec<f64>,
        theta_dot: Option<Vec<f64>>,
        tau: Option<Vec<f64>>,
        lost: u32,
        seq: Option<u32>,
        status: u8,
        ours: bool,
        rtt_us: f64,
    ) -> PyResult<bool> {
        let n = self.inner.joints();
        let theta = joint_values("theta", Some(theta), n)?;
        if let Some(i) = theta[..n].iter().position(|v| !v.is_finite()) {
            return Err(RtError(Error::config("theta", Num(theta[i]), format!("joint {i}: must be finite"))).into());
        }
        let status = Status::from_bits(status).ok_or_else(|| {
            PyErr::from(RtError(Error::config(
                "status",
                status,
                format!(
                    "must be status bits of the wire (at most {:#x}; docs/protocol.md)",
                    Status::ALL.bits()
                ),
            )))
        })?;
        let sample = Sample {
            index,
            lost,
            at_ns: at,
            seq: seq.unwrap_or((index as u32).wrapping_add(1)),
            theta,
            theta_dot: joint_values("theta_dot", theta_dot, n)?,
            tau: joint_values("tau", tau, n)?,
            status,
            ours,
            rtt_us,
        };
        let row = on_loop!(&mut self.inner, st => st.on_sample(&sample));
        Ok(self.keep(row.as_ref()))
    }

    /// The torque the last step computed (N·m, one per joint): what a link applies now (zero
    /// before the first step).
    fn torque(&self) -> Vec<f64> {
        on_loop!(&self.inner, st => st.torque().to_vec())
    }

    /// How a link's command of `torque()` went out (`ok`: the robot took it).
    fn on_torque_sent(&mut self, ok: bool) {
        let sent = if ok { Sent::Yes } else { Sent::No };
        on_loop!(&mut self.inner, st => st.on_torque_sent(sent));
    }

    /// The link stops the run for a reason of its own: `rule` a short name (`"joint_limit"`),
    /// `what` one line; the report's `exit_reason` is `"link_stop"` and `link_stop` says which
    /// (a fault found first stays the reason).
    fn stop_by_link(&mut self, rule: &str, what: &str) {
        on_loop!(&mut self.inner, st => st.stop_by_link(rule, what));
    }

    /// A link's zero torque on the way out: counted as attempted, and as sent if `ok`.
    fn on_zero_torque(&mut self, ok: bool) {
        on_loop!(&mut self.inner, st => {
            st.note_zero_attempted();
            st.on_zero_sent(if ok { Sent::Yes } else { Sent::No });
        });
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
        let kind = kind_of(err);
        on_loop!(&mut self.inner, st => st.on_io_error(kind));
    }

    /// The deadline, woken at `wake`: the command frame to send, or `None` if no state came.
    fn on_deadline<'py>(&mut self, py: Python<'py>, wake: u64) -> Option<Bound<'py, PyBytes>> {
        on_loop!(&mut self.inner, st => st.on_deadline(wake)).map(|f| PyBytes::new(py, &f))
    }

    /// How the command went out (`ok`: the link took it); `now` is after the send.
    fn on_sent(&mut self, ok: bool, now: u64) {
        let sent = if ok { Sent::Yes } else { Sent::No };
        on_loop!(&mut self.inner, st => st.on_sent(sent, now));
    }

    /// After a deadline: `"duration"` or `"stale_target"` if the run ends now, else `None` (and the
    /// next deadline is set).
    fn after_cycle(&mut self, now: u64) -> Option<&'static str> {
        on_loop!(&mut self.inner, st => st.after_cycle(now)).map(ExitReason::name)
    }

    /// The run was stopped from outside (Ctrl-C, SIGTERM).
    fn stop_by_signal(&mut self) {
        on_loop!(&mut self.inner, st => st.stop(ExitReason::Signal));
    }

    /// A zero-torque command frame (stamped `now`), counted as attempted.
    fn zero_command<'py>(&mut self, py: Python<'py>, now: u64) -> Bound<'py, PyBytes> {
        PyBytes::new(py, &on_loop!(&mut self.inner, st => st.zero_command(now)))
    }

    /// How a zero-torque command went out.
    fn on_zero_sent(&mut self, ok: bool) {
        let sent = if ok { Sent::Yes } else { Sent::No };
        on_loop!(&mut self.inner, st => st.on_zero_sent(sent));
    }

    /// The report as a dict (`role` names the driver); the same keys as `tlsmc-rt`'s report.
    #[pyo3(signature = (role = "bridge"))]
    fn report(&mut self, py: Python<'_>, role: &str) -> PyResult<Py<PyAny>> {
        let steps = self.steps() as u64;
        let rep = self.inner.report_mut();
        rep.drops.serial_skipped_bytes = self.stream.skipped_bytes() + self.link_skipped;
        rep.log_rows_written = Some(steps);
        let text = rep.to_json(role).to_string();
        Ok(py.import("json")?.call_method1("loads", (text,))?.unbind())
    }

    /// The rows of the stepped states from step `start` on (none when there are no newer ones):
    /// what a live view takes each tick without copying the whole log.
    fn rows_from(&self, start: usize) -> Vec<Vec<f64>> {
        self.rows
            .get(start.saturating_mul(self.width)..)
            .map_or_else(Vec::new, |r| r.chunks(self.width).map(<[f64]>::to_vec).collect())
    }

    /// Every stepped state's row, shape `(steps, len(columns))`.
    fn log<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let a =
            Array2::from_shape_vec((self.steps(), self.width), self.rows.clone()).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        Ok(a.into_pyarray(py))
    }
}

/// Runs the Rust loop (`tlsmc-rt`'s `run_loop`: its own thread, timing and I/O) against a target
/// and returns `(report, log)` — the same report and log rows a `LoopState` driven from Python
/// gives. Give `udp` (the target's address) with `bind` (the local one), or `serial` (a tty
/// path). The interpreter is released while it runs; Ctrl-C stops the run (zero torque sent,
/// `exit_reason = "signal"`) and the report is returned.
#[pyfunction]
#[pyo3(signature = (*, udp = None, bind = BIND.default.text(), serial = None, baud_rate = BAUD.default.int(), scenario = None,
    controller = CONTROLLER.default.text(), duration = None, phase_us = PHASE_US.default.int(), spin_us = SPIN_US.default.int(),
    stale_periods = STALE_PERIODS.default.int(), watchdog_us = WATCHDOG_US.default.int(),
    startup_timeout = STARTUP_TIMEOUT.default.num(), window = WINDOW.default.pair(), params = None,
    realtime = options::realtime_default(), priority = PRIORITY.default.int(), key = None))]
#[allow(clippy::too_many_arguments)]
pub fn run_loop<'py>(
    py: Python<'py>,
    udp: Option<&str>,
    bind: &str,
    serial: Option<&str>,
    baud_rate: i64,
    scenario: Option<&Bound<'py, PyAny>>,
    controller: &str,
    duration: Option<f64>,
    phase_us: i64,
    spin_us: i64,
    stale_periods: i64,
    watchdog_us: i64,
    startup_timeout: f64,
    window: (f64, f64),
    params: Option<&Bound<'py, PyAny>>,
    realtime: bool,
    priority: i64,
    key: Option<&str>,
) -> PyResult<(Py<PyAny>, Bound<'py, PyArray2<f64>>)> {
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::sync::Arc;
    use tlsmc_rt::transport::{baud, Serial, Transport, Udp};

    let o = LoopOptions {
        controller,
        duration: LoopOptions::default().duration,
        window,
        phase_us,
        spin_us,
        stale_periods,
        watchdog_us,
        startup_timeout,
    };
    let mut st = build_loop(scenario, o, duration, &param_items(params)?, "")?;
    let priority = PRIORITY.int(priority).py()? as i32;
    let key = crate::wire::key_arg(key)?;
    let addr = |option: &'static options::Opt, s: &str| -> PyResult<std::net::SocketAddr> {
        s.parse()
            .map_err(|_| RtError(Error::config(option, s, "not an IP:PORT address")).into())
    };
    let mut link: Box<dyn Transport + Send> = match (udp, serial) {
        (Some(target), None) => {
            let (local, peer) = (addr(&BIND, bind)?, addr(&options::UDP, target)?);
            if peer.port() == 0 {
                return Err(RtError(Error::config(&options::UDP, target, "the target's port must be in 1..=65535")).into());
            }
            Box::new(
                Udp::bind(local, peer)
                    .map_err(|e| RtError(Error::io(format!("cannot bind UDP {local}"), e)))?
                    .with_key(key),
            )
        }
        (None, Some(path)) => {
            let b = u32::try_from(baud_rate)
                .ok()
                .and_then(baud)
                .ok_or_else(|| RtError(BAUD.refuse(baud_rate)))?;
            Box::new(
                Serial::open(std::path::Path::new(path), b)
                    .map_err(|e| RtError(Error::io("serial link", e)))?
                    .with_key(key),
            )
        }
        _ => return Err(RtError(Error::usage(&options::UDP, "give one of `udp` (with `bind`) or `serial`")).into()),
    };
    st.report_mut().link = link.describe();
    let steps = on_loop!(&st, s => s.steps_expected()) as usize;
    let width = log_width(st.joints());
    let (mut tx, rx) = tlsmc_rt::ring::ring::<ROW_MAX>(4096);
    let collector = tlsmc_rt::log::spawn_collector(rx, steps.min(600_000), width).map_err(|e| RtError(Error::io("sample log", e)))?;
    let stop = Arc::new(AtomicBool::new(false));
    let stop2 = Arc::clone(&stop);
    let handle = std::thread::Builder::new()
        .name("tlsmc-loop".into())
        .spawn(move || {
            let mode = if realtime { RtMode::Auto } else { RtMode::Off };
            let rt = mode.apply(priority, "tlsmc loop");
            let r = tlsmc_rt::control::run_any(st, link.as_mut(), &stop2, &mut tx, rt);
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
    rep.log_rows_written = Some((rows.len() / width) as u64);
    let text = rep.to_json("loop").to_string();
    let report = py.import("json")?.call_method1("loads", (text,))?.unbind();
    let a = Array2::from_shape_vec((rows.len() / width, width), rows).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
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
    let Some(joints) = (1..=MAX_JOINTS).find(|&n| log_width(n) == a.ncols()) else {
        return Err(RtError(Error::config(
            "log",
            format!("{} columns", a.ncols()),
            format!(
                "must have the {} LOG_COLUMNS of one joint, or a run's columns for 2 to {MAX_JOINTS} joints (6 + 11 per joint)",
                log_width(1)
            ),
        ))
        .into());
    };
    let kind = ControllerKind::parse(controller).ok_or_else(|| {
        PyErr::from(RtError(Error::config(
            "controller",
            format!("{controller:?}"),
            ControllerKind::rule(),
        )))
    })?;
    let gains = tlsmc_core::scenario::experiment().controllers.build(kind).py()?.gain_names();
    let rows: Vec<Vec<f64>> = a.rows().into_iter().map(|r| r.to_vec()).collect();
    py.detach(|| tlsmc_rt::log::write_mcap(&path, rows.iter().map(Vec::as_slice), kind.name(), gains, &params, joints))?;
    Ok(())
}

/// The log's column names of a run over `joints` joints (1 to 7): `LOG_COLUMNS` for one,
/// `theta_1`, … for more (docs/bridge.md, "The sample log").
#[pyfunction]
pub fn log_columns(joints: usize) -> PyResult<Vec<String>> {
    if !(1..=MAX_JOINTS).contains(&joints) {
        return Err(RtError(Error::config("joints", joints, format!("must be 1 to {MAX_JOINTS}"))).into());
    }
    Ok(LogLayout::new(joints).columns())
}

/// The `--help` text of `tlsmc-rt` (`which = "loop"`) or `tlsmc-target` (`"target"`), from the
/// option table the binaries parse with (the Python CLI is checked against it).
#[pyfunction]
pub fn cli_help(which: &str) -> PyResult<String> {
    match which {
        "loop" => Ok(options::loop_help()),
        "target" => Ok(options::target_help()),
        _ => Err(RtError(Error::config("which", format!("{which:?}"), "must be \"loop\" or \"target\"")).into()),
    }
}

/// A tracking window `(start, end)` (s) of a run of `duration` s, by tlsmc-rt's rule
/// (`options::window_bounds`): an infinite bound is the run's own (`-inf` its start, `inf` its last
/// sample: `duration`, or for a real-time loop (`loop_run`) one period before it, where the loops'
/// last step is); `ParameterError` naming `window` and the good bound otherwise.
#[pyfunction]
#[pyo3(signature = (start, end, duration, loop_run = false))]
pub fn window_bounds(start: f64, end: f64, duration: f64, loop_run: bool) -> PyResult<(f64, f64)> {
    let last = if loop_run { options::loop_last_sample(duration) } else { duration };
    options::window_bounds(start, end, last).map_err(|rule| RtError(Error::config(&WINDOW, format!("{start},{end}"), rule)).into())
}

/// The real-time mode `--rt RT` (`None`: not given) and the deprecated `--no-rt` ask for, by the
/// binaries' rule (`"auto"` or `"off"`; not both spellings at once), and the deprecation warnings
/// to print.
#[pyfunction]
#[pyo3(signature = (rt, no_rt = false))]
pub fn rt_mode(rt: Option<&str>, no_rt: bool) -> PyResult<(&'static str, Vec<String>)> {
    let mode = RtMode::parse(rt, no_rt).py()?;
    Ok((mode.name(), no_rt.then(|| options::NO_RT.warning()).into_iter().collect()))
}

/// An option spec (`tlsmc_rt::options::LOOP` or `TARGET`) as Python data, in `--help`'s order:
/// `(flag, value, default, help)` for each option, `value` empty for a switch and `default`
/// empty for none (as `--help` writes them). The Python CLI builds its parsers from it.
pub fn option_table<'py>(py: Python<'py>, spec: &Spec) -> PyResult<Bound<'py, PyTuple>> {
    PyTuple::new(py, spec.options.iter().map(|o| (o.flag, o.value, o.default.to_string(), o.help())))
}

/// The old spellings a spec still takes, as Python data: `(flag, value, instead, warning)` each,
/// `value` empty for a switch, `warning` what both CLIs print when it is given.
pub fn deprecated_table<'py>(py: Python<'py>, spec: &Spec) -> PyResult<Bound<'py, PyTuple>> {
    PyTuple::new(py, spec.deprecated.iter().map(|d| (d.flag, d.value, d.instead, d.warning())))
}
