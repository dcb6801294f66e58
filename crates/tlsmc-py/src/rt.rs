//! Real time for Python: tlsmc-rt's virtual joint-1 target (`run_target`) run from the wheel with
//! the interpreter released and stoppable by Ctrl-C, and the OS real-time requests a loop makes.

use std::net::SocketAddr;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};
use std::time::Duration;

use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;

use tlsmc_core::AnyScenario;
use tlsmc_rt::options::{
    realtime_default, TargetOptions, BAUD, CMD_SPIN_US, PEER, PRIORITY, RAMP_MS, TARGET_SCENARIO, TARGET_SERIAL, TARGET_SPIN_US,
    TARGET_UDP, WATCHDOG_PERIODS,
};
use tlsmc_rt::target::{check_scenario, run_scenario_target, run_target, TargetConfig};
use tlsmc_rt::transport::{baud, Serial, Transport, Udp};

use tlsmc_rt::Error;

use crate::errors::{self, CoreResult, RtError};

/// The link a target speaks on; `Send`, so it can move to the target's thread.
type Link = Box<dyn Transport + Send>;

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

fn json_to_py(py: Python<'_>, text: &str) -> PyResult<Py<PyAny>> {
    Ok(py.import("json")?.call_method1("loads", (text,))?.unbind())
}

fn address(name: &str, s: &str) -> PyResult<SocketAddr> {
    s.parse()
        .map_err(|_| errors::parameter(name, format!("parameter `{name}` = {s:?}: not an IP:PORT address")))
}

/// Refuses a SCHED_FIFO priority outside the spec's (ParameterError naming `priority`).
#[pyfunction]
pub fn check_priority(priority: i64) -> PyResult<()> {
    PRIORITY.int(priority).py().map(drop)
}

/// Refuses a serial rate the links cannot set (the spec's `--baud` rule), naming the argument
/// `name` (the spec's keyword unless a caller spells it otherwise).
#[pyfunction]
#[pyo3(signature = (baud_rate, name = BAUD.keyword))]
pub fn check_baud(baud_rate: i64, name: &str) -> PyResult<()> {
    match u32::try_from(baud_rate).ok().and_then(baud) {
        Some(_) => Ok(()),
        None => Err(RtError(Error::Config {
            option: BAUD.name_as(name),
            value: Some(baud_rate.to_string()),
            rule: BAUD.rule(),
        })
        .into()),
    }
}

/// The virtual joint-1 target (docs/model.md §3) in real time: 1 kHz RK4 plant, 5760 ppr encoder, a state
/// frame every period, commands applied from the first substep after they arrive, and a watchdog
/// that ramps torque to zero when commands stop. Runs in its own thread; `run` blocks (with the
/// interpreter released) until `duration`, `stop()` or Ctrl-C.
///
/// `scenario_json`, a resolved-scenario file's text (`tlsmc.resolved.export_json`), makes it
/// that scenario's target instead: its plant, disturbances, initial state, `ts`, substeps,
/// `tau_max` and encoder, with `N` joints on the wire (docs/bridge.md, "The virtual target").
///
/// Give `udp` (the address to bind) and `peer` (the only address commands are accepted from), or
/// `serial` (a tty path, or `"pty"` to create a pseudo-terminal whose path is `pty_path`).
#[pyclass(module = "tlsmc._tlsmc", name = "Target", frozen)]
pub struct PyTarget {
    cfg: TargetConfig,
    scenario: Option<AnyScenario>,
    link: Mutex<Option<Link>>,
    describe: String,
    pty_path: Option<String>,
    stop: Arc<AtomicBool>,
    priority: Option<i32>,
    report: Mutex<Option<Py<PyAny>>>,
}

#[pymethods]
impl PyTarget {
    #[new]
    #[pyo3(signature = (*, udp = None, peer = None, serial = None, baud_rate = BAUD.default.int(), duration = None,
        watchdog_periods = WATCHDOG_PERIODS.default.int(), ramp_ms = RAMP_MS.default.num(),
        spin_us = TARGET_SPIN_US.default.int(), cmd_spin_us = CMD_SPIN_US.default.int(), realtime = realtime_default(),
        priority = PRIORITY.default.int(), key = None, scenario_json = None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        udp: Option<&str>,
        peer: Option<&str>,
        serial: Option<&str>,
        baud_rate: i64,
        duration: Option<f64>,
        watchdog_periods: i64,
        ramp_ms: f64,
        spin_us: i64,
        cmd_spin_us: i64,
        realtime: bool,
        priority: i64,
        key: Option<&str>,
        scenario_json: Option<&str>,
    ) -> PyResult<Self> {
        // Every refusal is a tlsmc_rt::Error naming the option, turned into Python's exception by
        // the one mapping; the spec checks each value before it is converted.
        let cfg = TargetConfig::from_options(&TargetOptions {
            duration,
            watchdog_periods,
            ramp_ms,
            spin_us,
            cmd_spin_us,
        })
        .py()?;
        let priority = PRIORITY.int(priority).py()? as i32;
        let key = crate::wire::key_arg(key)?;
        // Read and checked before the link opens, as tlsmc-target does.
        let scenario = match scenario_json {
            None => None,
            Some(text) => {
                let r = tlsmc_rt::scenario::from_json(text, TARGET_SCENARIO.keyword).py()?;
                if let Err(e) = check_scenario(&r, "scenario") {
                    // The CLIs name the flag: the same check's words for `--scenario`.
                    let cli = check_scenario(&r, "--scenario").err().map(|e| e.to_string());
                    return Err(errors::with_cli_message(RtError(e).into(), cli));
                }
                Some(r.scenario)
            }
        };
        let mut pty_path = None;
        let link: Link = match (udp, serial) {
            (Some(_), Some(_)) => return Err(errors::parameter(TARGET_SERIAL.keyword, "give one of `udp` or `serial`, not both")),
            (None, None) => return Err(errors::parameter(TARGET_UDP.keyword, "give `udp` (with `peer`) or `serial`")),
            (Some(local), None) => {
                let local = address(TARGET_UDP.keyword, local)?;
                let peer = address(
                    PEER.keyword,
                    peer.ok_or_else(|| errors::parameter(PEER.keyword, "parameter `peer` is required with `udp`"))?,
                )?;
                if peer.port() == 0 {
                    return Err(errors::parameter(
                        "peer",
                        format!("parameter `peer` = {peer}: the port must be in 1..=65535"),
                    ));
                }
                Box::new(
                    Udp::bind(local, peer)
                        .map_err(|e| Error::io(format!("cannot bind UDP {local}"), e))
                        .py()?
                        .with_key(key),
                )
            }
            (None, Some("pty")) => {
                let (s, name) = Serial::open_pty()
                    .map_err(|e| Error::io("cannot create a pseudo-terminal", e))
                    .py()?;
                pty_path = Some(name.display().to_string());
                Box::new(s.with_key(key))
            }
            (None, Some(path)) => {
                let b = u32::try_from(baud_rate)
                    .ok()
                    .and_then(baud)
                    .ok_or_else(|| BAUD.refuse(baud_rate))
                    .py()?;
                Box::new(
                    Serial::open(Path::new(path), b)
                        .map_err(|e| Error::io("serial link", e))
                        .py()?
                        .with_key(key),
                )
            }
        };
        let describe = link.describe();
        Ok(Self {
            cfg,
            scenario,
            link: Mutex::new(Some(link)),
            describe,
            pty_path,
            stop: Arc::new(AtomicBool::new(false)),
            priority: realtime.then_some(priority),
            report: Mutex::new(None),
        })
    }

    /// Runs until `duration`, `stop()` or Ctrl-C and returns the target's counters (the JSON report
    /// of `tlsmc-target` as a dict). On Ctrl-C the target is stopped first, its report stored in
    /// `report`, and then `KeyboardInterrupt` raised.
    fn run(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        let Some(mut link) = lock(&self.link).take() else {
            return Err(PyRuntimeError::new_err("this target is already running"));
        };
        let (cfg, stop, priority) = (self.cfg, Arc::clone(&self.stop), self.priority);
        let scenario = self.scenario.clone();
        let handle = std::thread::Builder::new()
            .name("tlsmc-target".into())
            .spawn(move || {
                let rt = match priority {
                    Some(p) => tlsmc_rt::rtsys::make_realtime(p, "tlsmc target").to_json(),
                    None => "not requested (realtime=False)".into(),
                };
                let rep = match &scenario {
                    None => run_target(&cfg, link.as_mut(), &stop, rt),
                    Some(s) => run_scenario_target(&cfg, s, link.as_mut(), &stop, rt),
                };
                (link, rep.to_json().to_string())
            })
            .map_err(|e| Error::io("cannot start the target thread", e))
            .py()?;
        let mut interrupted = None;
        loop {
            if handle.is_finished() {
                break;
            }
            py.detach(|| std::thread::sleep(Duration::from_millis(10)));
            if interrupted.is_none() {
                if let Err(e) = py.check_signals() {
                    self.stop.store(true, Ordering::Relaxed);
                    interrupted = Some(e);
                }
            }
        }
        let (link, text) = py
            .detach(|| handle.join())
            .map_err(|_| PyRuntimeError::new_err("the target thread panicked"))?;
        *lock(&self.link) = Some(link);
        let report = json_to_py(py, &text)?;
        *lock(&self.report) = Some(report.clone_ref(py));
        match interrupted {
            Some(e) => Err(e),
            None => Ok(report),
        }
    }

    /// Asks a running target to stop (from another thread); it stops within a period. A stopped
    /// target stays stopped: a later `run` returns after one period.
    fn stop(&self) {
        self.stop.store(true, Ordering::Relaxed);
    }

    /// The counters of the last run, or `None` before one has ended.
    #[getter]
    fn report(&self, py: Python<'_>) -> Option<Py<PyAny>> {
        lock(&self.report).as_ref().map(|r| r.clone_ref(py))
    }

    /// E.g. `"udp 127.0.0.1:9000 <-> 127.0.0.1:9001"`.
    #[getter]
    fn link(&self) -> &str {
        &self.describe
    }

    /// The path of the pseudo-terminal this target created (`serial="pty"`), else `None`.
    #[getter]
    fn pty_path(&self) -> Option<&str> {
        self.pty_path.as_deref()
    }

    /// The scenario whose plant it integrates, `None` for the joint-1 target.
    #[getter]
    fn scenario(&self) -> Option<&str> {
        self.scenario.as_ref().map(AnyScenario::name)
    }

    /// Joints on the wire.
    #[getter]
    fn joints(&self) -> usize {
        self.scenario.as_ref().map_or(1, AnyScenario::joints)
    }

    fn __repr__(&self) -> String {
        format!("<Target {}>", self.describe)
    }
}

/// Locks memory, switches the calling thread to SCHED_FIFO at `priority` and sets its timer slack
/// to 1 ns, each when permitted (a warning on stderr naming `who` for each refusal). Returns what
/// was obtained, as the `realtime` entry of a report.
#[pyfunction]
#[pyo3(signature = (priority = 80, who = "tlsmc"))]
pub fn make_realtime(py: Python<'_>, priority: i32, who: &str) -> PyResult<Py<PyAny>> {
    check_priority(priority.into())?;
    let text = tlsmc_rt::rtsys::make_realtime(priority, who).to_json().to_string();
    json_to_py(py, &text)
}
