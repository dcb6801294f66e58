//! What a torque-controlled arm demands of every command, for a link written in Python (the
//! Franka link, python/tlsmc/rt/franka.py): the core's `TorqueLimits` and `Stops` over 1..=7 joints,
//! and a watchdog that ends a link's blocked receive when the robot stops sending.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use nalgebra::SVector;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use tlsmc_core::limits::{self, Stop, StopRule, Stops, TorqueLimits};

use crate::convert::{build_joints, dispatch, infer_joints, input_vec, joints_enum, param_vec};
use crate::errors::{self, CoreResult};

/// The core's limits and stops of one arm, with the same joint count.
#[derive(Clone, Debug)]
pub struct Both<const N: usize> {
    torque: TorqueLimits<N>,
    stops: Stops<N>,
}

joints_enum!(
    /// [`Both`] for each joint count.
    DynLimits,
    Both
);

/// A stop as Python sees it: the rule's name (the run's exit reason), the joint (from 1; `None`
/// for the success rate), the limit, the measured and predicted values, the time and a message.
#[pyclass(module = "tlsmc._tlsmc", name = "Stop", frozen, get_all)]
#[derive(Clone, Debug)]
pub struct PyStop {
    rule: &'static str,
    joint: Option<usize>,
    limit: f64,
    value: f64,
    predicted: f64,
    t: f64,
    message: String,
}

impl From<Stop> for PyStop {
    fn from(s: Stop) -> Self {
        Self {
            rule: s.rule.name(),
            joint: s.joint.map(|i| i + 1),
            limit: s.limit,
            value: s.value,
            predicted: s.predicted,
            t: s.t,
            message: s.to_string(),
        }
    }
}

#[pymethods]
impl PyStop {
    /// The stop as the report's `stop` object.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("rule", self.rule)?;
        d.set_item("joint", self.joint)?;
        d.set_item("limit", self.limit)?;
        d.set_item("value", self.value)?;
        d.set_item("predicted", self.predicted)?;
        d.set_item("t", self.t)?;
        d.set_item("message", &self.message)?;
        Ok(d)
    }

    fn __repr__(&self) -> String {
        format!("Stop({:?}: {})", self.rule, self.message)
    }
}

#[allow(clippy::too_many_arguments)]
fn build<const N: usize>(
    tau_max: &Bound<'_, PyAny>,
    rate_max: &Bound<'_, PyAny>,
    lower: &Bound<'_, PyAny>,
    upper: &Bound<'_, PyAny>,
    velocity: &Bound<'_, PyAny>,
    ts: f64,
    horizon: f64,
    decel: f64,
    min_success_rate: f64,
) -> PyResult<Both<N>> {
    let v = |name, obj| param_vec::<N>(name, obj);
    let torque = TorqueLimits::new(v("tau_max", tau_max)?, v("rate_max", rate_max)?, ts).py()?;
    let stops = Stops::new(
        v("lower", lower)?,
        v("upper", upper)?,
        v("velocity", velocity)?,
        ts,
        horizon,
        decel,
        min_success_rate,
    )
    .py()?;
    Ok(Both { torque, stops })
}

/// Per-joint torque and torque-rate limits (libfranka's `limitRate` meaning, each clip counted)
/// and the stops for position and velocity limits and a lost link, over 1..=7 joints (the
/// core's `TorqueLimits` and `Stops`, docs/franka.md). Defaults: a Franka's (1 ms, a horizon of
/// two periods, 10 rad/s² to stop, success rate at least 0.9).
#[pyclass(module = "tlsmc._tlsmc", name = "Limits")]
pub struct PyLimits {
    inner: DynLimits,
}

#[pymethods]
impl PyLimits {
    #[new]
    #[pyo3(signature = (tau_max, rate_max, lower, upper, velocity, *, ts = 1e-3, horizon = 2e-3,
        decel = limits::FR3_JOINT_ACCELERATION_MAX, min_success_rate = limits::FRANKA_MIN_SUCCESS_RATE))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        tau_max: &Bound<'_, PyAny>,
        rate_max: &Bound<'_, PyAny>,
        lower: &Bound<'_, PyAny>,
        upper: &Bound<'_, PyAny>,
        velocity: &Bound<'_, PyAny>,
        ts: f64,
        horizon: f64,
        decel: f64,
        min_success_rate: f64,
    ) -> PyResult<Self> {
        let per_joint = [
            ("tau_max", Some(tau_max)),
            ("rate_max", Some(rate_max)),
            ("lower", Some(lower)),
            ("upper", Some(upper)),
            ("velocity", Some(velocity)),
        ];
        let n = infer_joints(None, &per_joint, 1)?;
        let inner = build_joints!(
            DynLimits,
            n,
            build(tau_max, rate_max, lower, upper, velocity, ts, horizon, decel, min_success_rate)
        )?;
        Ok(Self { inner })
    }

    /// The exit reasons of the stops: position, velocity, success rate.
    #[classattr]
    #[allow(non_snake_case)]
    fn STOP_RULES() -> Vec<&'static str> {
        StopRule::ALL.iter().map(|r| r.name()).collect()
    }

    #[getter]
    fn joints(&self) -> usize {
        self.inner.joints()
    }

    /// `tau` clipped to the torque limits, then its step from `last` (the torque commanded
    /// before) to the rate limit: `(torques, mask)`, bit `i` of `mask` set where joint `i + 1`
    /// met its torque limit and bit `8 + i` where it met the rate limit.
    fn apply(&mut self, t: f64, tau: &Bound<'_, PyAny>, last: &Bound<'_, PyAny>) -> PyResult<(Vec<f64>, u32)> {
        dispatch!(DynLimits, &mut self.inner, b => apply_n(b, t, tau, last))
    }

    /// The stop the state `(q, dq)` at `t` calls for, or `None` (`InputError` for a non-finite one).
    fn check(&mut self, t: f64, q: &Bound<'_, PyAny>, dq: &Bound<'_, PyAny>) -> PyResult<Option<PyStop>> {
        dispatch!(DynLimits, &mut self.inner, b => check_n(b, t, q, dq))
    }

    /// The stop a link's `control_command_success_rate` calls for, or `None`.
    fn check_success_rate(&self, t: f64, rate: f64) -> Option<PyStop> {
        dispatch!(DynLimits, &self.inner, b => b.stops.check_success_rate(t, rate).map(PyStop::from))
    }

    /// Commands clipped at each joint's torque limit so far.
    #[getter]
    fn torque_clips(&self) -> Vec<u64> {
        dispatch!(DynLimits, &self.inner, b => b.torque.torque_clips.to_vec())
    }

    /// Commands whose step each joint's rate limit clipped so far.
    #[getter]
    fn rate_clips(&self) -> Vec<u64> {
        dispatch!(DynLimits, &self.inner, b => b.torque.rate_clips.to_vec())
    }

    #[getter]
    fn tau_max(&self) -> Vec<f64> {
        dispatch!(DynLimits, &self.inner, b => b.torque.tau_max().as_slice().to_vec())
    }

    /// The largest step per sample (N·m).
    #[getter]
    fn step_max(&self) -> Vec<f64> {
        dispatch!(DynLimits, &self.inner, b => b.torque.step_max().as_slice().to_vec())
    }

    #[getter]
    fn position_limits(&self) -> (Vec<f64>, Vec<f64>) {
        dispatch!(DynLimits, &self.inner, b => {
            let (lo, hi) = b.stops.position_limits();
            (lo.as_slice().to_vec(), hi.as_slice().to_vec())
        })
    }

    #[getter]
    fn velocity_limits(&self) -> Vec<f64> {
        dispatch!(DynLimits, &self.inner, b => b.stops.velocity_limits().as_slice().to_vec())
    }

    /// How far ahead the state is predicted (s).
    #[getter]
    fn horizon(&self) -> f64 {
        dispatch!(DynLimits, &self.inner, b => b.stops.horizon())
    }

    /// The deceleration assumed once the robot stops the arm (rad/s²).
    #[getter]
    fn decel(&self) -> f64 {
        dispatch!(DynLimits, &self.inner, b => b.stops.decel())
    }

    #[getter]
    fn min_success_rate(&self) -> f64 {
        dispatch!(DynLimits, &self.inner, b => b.stops.min_success_rate())
    }
}

fn apply_n<const N: usize>(b: &mut Both<N>, t: f64, tau: &Bound<'_, PyAny>, last: &Bound<'_, PyAny>) -> PyResult<(Vec<f64>, u32)> {
    let (tau, last): (SVector<f64, N>, SVector<f64, N>) = (input_vec("tau", tau)?, input_vec("tau_last", last)?);
    let (out, c) = b.torque.apply(t, &tau, &last).py()?;
    let mut mask = 0u32;
    for i in 0..N {
        mask |= u32::from(c.torque[i]) << i | u32::from(c.rate[i]) << (8 + i);
    }
    Ok((out.as_slice().to_vec(), mask))
}

fn check_n<const N: usize>(b: &mut Both<N>, t: f64, q: &Bound<'_, PyAny>, dq: &Bound<'_, PyAny>) -> PyResult<Option<PyStop>> {
    let (q, dq): (SVector<f64, N>, SVector<f64, N>) = (input_vec("q", q)?, input_vec("dq", dq)?);
    Ok(b.stops.check(t, &q, &dq).py()?.map(PyStop::from))
}

/// A watchdog for a link whose receive blocks while holding the interpreter (libfranka's
/// `readOnce` waits a second for a state): its own thread, outside the interpreter, shuts the
/// link's socket `fd` down for reading and writing once `feed` has not been called for
/// `timeout` seconds while armed, so the blocked receive fails at once. `fired` says whether it
/// did. On a real Franka a state 75 ms late means the robot has already stopped itself (it
/// tolerates 20 lost commands in a row); the socket is the client library's and is not used again.
#[pyclass(module = "tlsmc._tlsmc", name = "LinkWatchdog")]
pub struct PyLinkWatchdog {
    shared: Arc<Shared>,
    thread: Option<std::thread::JoinHandle<()>>,
    timeout: f64,
}

struct Shared {
    origin: Instant,
    /// When `feed` was last called (ns since `origin`).
    fed_ns: AtomicU64,
    armed: AtomicBool,
    fired: AtomicBool,
    stop: AtomicBool,
}

impl Shared {
    fn now_ns(&self) -> u64 {
        u64::try_from(self.origin.elapsed().as_nanos()).unwrap_or(u64::MAX)
    }
}

/// `shutdown(fd, SHUT_RDWR)`: the socket stays open (its owner closes it), its blocked calls return.
/// An unconnected datagram socket answers ENOTCONN but is shut down all the same (Linux's
/// `inet_shutdown`), as libfranka's state socket was (measured: its `readOnce` then raised at once).
#[allow(unsafe_code)]
fn shutdown(fd: i32) -> bool {
    // SAFETY: shutdown takes a descriptor by value and touches no memory of ours; on a descriptor
    // that is not a socket it fails with ENOTSOCK.
    let rc = unsafe { libc::shutdown(fd, libc::SHUT_RDWR) };
    rc == 0 || std::io::Error::last_os_error().raw_os_error() == Some(libc::ENOTCONN)
}

#[pymethods]
impl PyLinkWatchdog {
    #[new]
    #[pyo3(signature = (fd, timeout))]
    fn new(fd: i32, timeout: f64) -> PyResult<Self> {
        if fd < 0 {
            return Err(errors::parameter(
                "fd",
                format!("parameter `fd` = {fd}: must be an open socket's descriptor (≥ 0)"),
            ));
        }
        if !(timeout.is_finite() && (1e-3..=10.0).contains(&timeout)) {
            return Err(errors::parameter(
                "timeout",
                format!("parameter `timeout` = {timeout}: must be within [0.001, 10] s"),
            ));
        }
        let shared = Arc::new(Shared {
            origin: Instant::now(),
            fed_ns: AtomicU64::new(0),
            armed: AtomicBool::new(false),
            fired: AtomicBool::new(false),
            stop: AtomicBool::new(false),
        });
        let s = Arc::clone(&shared);
        let limit_ns = (timeout * 1e9) as u64;
        // Checked every 2 ms (or a tenth of the timeout): it fires within timeout + 2 ms.
        let every = Duration::from_secs_f64((timeout / 10.0).min(2e-3));
        let thread = std::thread::Builder::new()
            .name("tlsmc-link-watchdog".into())
            .spawn(move || {
                while !s.stop.load(Ordering::Acquire) {
                    std::thread::sleep(every);
                    if s.armed.load(Ordering::Acquire) && s.now_ns().saturating_sub(s.fed_ns.load(Ordering::Acquire)) > limit_ns {
                        // Said before the socket is shut: the woken receiver reads `fired` at once.
                        s.armed.store(false, Ordering::Release);
                        s.fired.store(true, Ordering::Release);
                        if !shutdown(fd) {
                            s.fired.store(false, Ordering::Release);
                        }
                    }
                }
            })
            .map_err(|e| errors::parameter("fd", format!("cannot start the link watchdog's thread: {e}")))?;
        Ok(Self {
            shared,
            thread: Some(thread),
            timeout,
        })
    }

    /// A state came: the timeout starts again (and the watchdog is armed).
    fn feed(&self) {
        self.shared.fed_ns.store(self.shared.now_ns(), Ordering::Release);
        self.shared.armed.store(true, Ordering::Release);
    }

    /// No state is expected now (the run is over): the watchdog stays quiet until fed again.
    fn disarm(&self) {
        self.shared.armed.store(false, Ordering::Release);
    }

    /// Whether the watchdog shut the socket down.
    #[getter]
    fn fired(&self) -> bool {
        self.shared.fired.load(Ordering::Acquire)
    }

    #[getter]
    fn timeout(&self) -> f64 {
        self.timeout
    }

    /// Ends the watchdog's thread (also when the object goes).
    fn close(&mut self) {
        self.shared.armed.store(false, Ordering::Release);
        self.shared.stop.store(true, Ordering::Release);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for PyLinkWatchdog {
    fn drop(&mut self) {
        self.close();
    }
}
