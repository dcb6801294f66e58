//! The wire codec (crates/tlsmc-wire, docs/protocol.md) for Python: frames to and from `bytes`,
//! the serial stream decoder, and `FrameError` for every check that fails. No codec logic here.

use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyTuple};

use tlsmc_rt::transport::load_key;
use tlsmc_wire::{Authenticator, CommandPayload, DecodeError, EncodeError, Frame, Payload, StatePayload, Status, FRAME_LEN, MAX_JOINTS};

use crate::errors;

/// Bytes in every frame.
pub const FRAME_BYTES: usize = FRAME_LEN;
/// The protocol version this build speaks.
pub const PROTOCOL_VERSION: u8 = tlsmc_wire::VERSION;
/// Status bits of a state frame, by name.
pub const STATUS_BITS: [(&str, u8); 5] = [
    ("STATUS_WATCHDOG", Status::WATCHDOG.bits()),
    ("STATUS_TORQUE_LIMITED", Status::TORQUE_LIMITED.bits()),
    ("STATUS_NO_COMMAND", Status::NO_COMMAND.bits()),
    ("STATUS_DROPPED", Status::DROPPED.bits()),
    ("STATUS_ENDED", Status::ENDED.bits()),
];

fn decode_error(py: Python<'_>, e: &DecodeError) -> PyErr {
    errors::frame(py, e.name(), e.to_string())
}

fn encode_error(py: Python<'_>, e: EncodeError) -> PyErr {
    errors::frame(py, e.name(), e.to_string())
}

/// One value per joint in use, as the codec's fixed array; the joint count must be `1..=MAX_JOINTS`.
fn slots(py: Python<'_>, name: &str, v: &[f64]) -> PyResult<[f64; MAX_JOINTS]> {
    if v.is_empty() || v.len() > MAX_JOINTS {
        return Err(errors::frame(
            py,
            "joints",
            format!("`{name}` has {} values: a frame carries 1..={MAX_JOINTS} joints", v.len()),
        ));
    }
    let mut a = [0.0; MAX_JOINTS];
    a[..v.len()].copy_from_slice(v);
    Ok(a)
}

fn to_bytes<'py>(py: Python<'py>, f: &Frame) -> PyResult<Bound<'py, PyBytes>> {
    let mut buf = [0u8; FRAME_LEN];
    tlsmc_wire::encode(f, &mut buf).map_err(|e| encode_error(py, e))?;
    Ok(PyBytes::new(py, &buf))
}

/// A State frame (target → controller) as bytes: positions, velocities and applied torques, one
/// per joint (1 to 7, the same count for all three), the status bits, the target's `boot` id and
/// the `seq` of the command whose torque is applied (`applied`, 0: none).
#[pyfunction]
#[pyo3(signature = (*, seq, theta, theta_dot, tau, status = 0, ack = 0, ack_delay_us = 0, timestamp_us = 0, run = 0, boot = 0, applied = 0))]
// PyO3 extracts a Python sequence into an owned Vec; the function only reads it.
#[allow(clippy::too_many_arguments, clippy::needless_pass_by_value)]
pub fn encode_state(
    py: Python<'_>,
    seq: u32,
    theta: Vec<f64>,
    theta_dot: Vec<f64>,
    tau: Vec<f64>,
    status: u8,
    ack: u32,
    ack_delay_us: u32,
    timestamp_us: u64,
    run: u32,
    boot: u64,
    applied: u32,
) -> PyResult<Bound<'_, PyBytes>> {
    let n = theta.len();
    if theta_dot.len() != n || tau.len() != n {
        return Err(errors::frame(
            py,
            "joints",
            format!(
                "`theta`, `theta_dot` and `tau` have {}, {} and {} values: must be one per joint, the same count",
                n,
                theta_dot.len(),
                tau.len()
            ),
        ));
    }
    let status = Status::from_bits(status).ok_or_else(|| {
        errors::frame(
            py,
            "flags",
            format!(
                "`status` = {status:#04x} sets bits this protocol version does not define (known: {:#04x})",
                Status::ALL.bits()
            ),
        )
    })?;
    let f = Frame {
        seq,
        ack,
        ack_delay_us,
        timestamp_us,
        run,
        boot,
        joints: n as u8,
        payload: Payload::State(StatePayload {
            theta: slots(py, "theta", &theta)?,
            theta_dot: slots(py, "theta_dot", &theta_dot)?,
            tau: slots(py, "tau", &tau)?,
            applied,
            status,
        }),
    };
    to_bytes(py, &f)
}

/// A Command frame (controller → target) as bytes: one torque per joint (1 to 7), how long the
/// target may act on it without a newer one (`watchdog_us`; 0: the target's default), the `boot`
/// id of the target whose states it answers (a target refuses any other), and whether it ends its
/// run (`end`, with zero torque). The run id must not be 0.
#[pyfunction]
#[pyo3(signature = (*, seq, tau, watchdog_us = 0, ack = 0, ack_delay_us = 0, timestamp_us = 0, run = 1, end = false, boot = 0))]
#[allow(clippy::needless_pass_by_value, clippy::too_many_arguments)]
pub fn encode_command(
    py: Python<'_>,
    seq: u32,
    tau: Vec<f64>,
    watchdog_us: u32,
    ack: u32,
    ack_delay_us: u32,
    timestamp_us: u64,
    run: u32,
    end: bool,
    boot: u64,
) -> PyResult<Bound<'_, PyBytes>> {
    let f = Frame {
        seq,
        ack,
        ack_delay_us,
        timestamp_us,
        run,
        boot,
        joints: tau.len().min(255) as u8,
        payload: Payload::Command(CommandPayload {
            tau: slots(py, "tau", &tau)?,
            watchdog_us,
            end,
        }),
    };
    to_bytes(py, &f)
}

/// Decodes one frame. Anything that is not a valid frame of this protocol version raises
/// `FrameError` (checks in order: length — or version, for a peer of another version — magic, crc,
/// version, kind, joints, flags, auth, non_finite, padding, run_zero, end_torque) and nothing else.
#[pyfunction]
pub fn decode(py: Python<'_>, data: &[u8]) -> PyResult<PyFrame> {
    tlsmc_wire::decode(data)
        .map(|inner| PyFrame { inner })
        .map_err(|e| decode_error(py, &e))
}

/// The same bytes with the CRC recomputed (for tools and tests that edit frames on purpose).
#[pyfunction]
pub fn reseal<'py>(py: Python<'py>, data: &[u8]) -> PyResult<Bound<'py, PyBytes>> {
    let mut b: [u8; FRAME_LEN] = data
        .try_into()
        .map_err(|_| decode_error(py, &DecodeError::Length { len: data.len() }))?;
    tlsmc_wire::reseal(&mut b);
    Ok(PyBytes::new(py, &b))
}

/// CRC-32/IEEE (zlib's) of `data`, as the frame's last four bytes hold it for the bytes before them.
#[pyfunction]
pub fn crc32(data: &[u8]) -> u32 {
    tlsmc_wire::crc32(data)
}

/// One decoded frame (read-only). `kind` is `"state"` or `"command"`; per-joint values are tuples
/// of `joints` floats; fields the other kind has are `None`.
#[pyclass(module = "tlsmc._tlsmc", name = "Frame", frozen, eq)]
#[derive(Clone, Debug, PartialEq)]
pub struct PyFrame {
    pub inner: Frame,
}

fn used<'py>(py: Python<'py>, v: &[f64; MAX_JOINTS], n: u8) -> PyResult<Bound<'py, PyTuple>> {
    PyTuple::new(py, &v[..usize::from(n).min(MAX_JOINTS)])
}

#[pymethods]
impl PyFrame {
    #[getter]
    fn kind(&self) -> &'static str {
        match self.inner.payload {
            Payload::State(_) => "state",
            Payload::Command(_) => "command",
        }
    }

    /// The sender's sequence number.
    #[getter]
    fn seq(&self) -> u32 {
        self.inner.seq
    }

    /// The last sequence number the sender accepted from its peer (0: none yet).
    #[getter]
    fn ack(&self) -> u32 {
        self.inner.ack
    }

    /// µs between the sender accepting frame `ack` and sending this one.
    #[getter]
    fn ack_delay_us(&self) -> u32 {
        self.inner.ack_delay_us
    }

    /// The sender's monotonic clock at sending (µs).
    #[getter]
    fn timestamp_us(&self) -> u64 {
        self.inner.timestamp_us
    }

    /// Command: the controller's run id. State: the run whose commands the target follows (0: none).
    #[getter]
    fn run(&self) -> u32 {
        self.inner.run
    }

    /// State: the target's identity of its process start. Command: the target's it answers (0: none).
    #[getter]
    fn boot(&self) -> u64 {
        self.inner.boot
    }

    /// State: `seq` of the command whose torque `tau` is (0: none). Command: `None`.
    #[getter]
    fn applied(&self) -> Option<u32> {
        match &self.inner.payload {
            Payload::State(s) => Some(s.applied),
            Payload::Command(_) => None,
        }
    }

    #[getter]
    fn joints(&self) -> u8 {
        self.inner.joints
    }

    /// State: encoder positions (rad). Command: `None`.
    #[getter]
    fn theta<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyTuple>>> {
        match &self.inner.payload {
            Payload::State(s) => used(py, &s.theta, self.inner.joints).map(Some),
            Payload::Command(_) => Ok(None),
        }
    }

    /// State: the target's velocities (rad/s). Command: `None`.
    #[getter]
    fn theta_dot<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyTuple>>> {
        match &self.inner.payload {
            Payload::State(s) => used(py, &s.theta_dot, self.inner.joints).map(Some),
            Payload::Command(_) => Ok(None),
        }
    }

    /// State: torques applied over the last period. Command: torques commanded (N·m).
    #[getter]
    fn tau<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        match &self.inner.payload {
            Payload::State(s) => used(py, &s.tau, self.inner.joints),
            Payload::Command(c) => used(py, &c.tau, self.inner.joints),
        }
    }

    /// State: status bits (`STATUS_*`). Command: `None`.
    #[getter]
    fn status(&self) -> Option<u8> {
        match &self.inner.payload {
            Payload::State(s) => Some(s.status.bits()),
            Payload::Command(_) => None,
        }
    }

    /// Command: the watchdog timeout it asks for (µs; 0: the target's default). State: `None`.
    #[getter]
    fn watchdog_us(&self) -> Option<u32> {
        match &self.inner.payload {
            Payload::State(_) => None,
            Payload::Command(c) => Some(c.watchdog_us),
        }
    }

    /// Command: whether it is its run's last (`COMMAND_END`). State: `None`.
    #[getter]
    fn end(&self) -> Option<bool> {
        match &self.inner.payload {
            Payload::State(_) => None,
            Payload::Command(c) => Some(c.end),
        }
    }

    /// The frame encoded again (identical to the bytes it was decoded from).
    fn to_bytes<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyBytes>> {
        to_bytes(py, &self.inner)
    }

    fn __repr__(&self) -> String {
        let f = &self.inner;
        let n = usize::from(f.joints).min(MAX_JOINTS);
        match &f.payload {
            Payload::State(s) => format!(
                "<Frame state seq={} ack={} joints={} theta={:?} status={:#04x}>",
                f.seq,
                f.ack,
                f.joints,
                &s.theta[..n],
                s.status.bits()
            ),
            Payload::Command(c) => format!(
                "<Frame command seq={} ack={} joints={} tau={:?} watchdog_us={}>",
                f.seq,
                f.ack,
                f.joints,
                &c.tau[..n],
                c.watchdog_us
            ),
        }
    }
}

/// Finds frames in a byte stream (a serial line): feed it whatever bytes arrived; it resynchronises
/// by itself after noise, a lost byte or a start mid-frame (tlsmc-wire's `StreamDecoder`).
#[pyclass(module = "tlsmc._tlsmc", name = "StreamDecoder")]
#[derive(Clone, Debug, Default)]
pub struct PyStreamDecoder {
    inner: tlsmc_wire::StreamDecoder,
}

#[pymethods]
impl PyStreamDecoder {
    #[new]
    fn new() -> Self {
        Self::default()
    }

    /// Feeds bytes; returns, in order, each frame that completed and, for each candidate that
    /// started with the magic but failed a check, a `FrameError` instance (returned, not raised).
    fn feed(&mut self, py: Python<'_>, data: &[u8]) -> PyResult<Vec<Py<PyAny>>> {
        let mut results = Vec::new();
        self.inner.push_slice(data, |r| results.push(r));
        results
            .into_iter()
            .map(|r| match r {
                Ok(inner) => Ok(Py::new(py, PyFrame { inner })?.into_any()),
                Err(e) => Ok(decode_error(py, &e).into_value(py).into_any()),
            })
            .collect()
    }

    /// Bytes discarded while looking for a frame start, since creation.
    #[getter]
    fn skipped_bytes(&self) -> u64 {
        self.inner.skipped_bytes()
    }

    /// Bytes held towards the next frame.
    #[getter]
    fn buffered(&self) -> usize {
        self.inner.buffered()
    }

    /// Forgets a partial frame (the skipped-byte count is kept).
    fn clear(&mut self) {
        self.inner.clear();
    }

    fn __repr__(&self) -> String {
        format!(
            "<StreamDecoder: {} bytes buffered, {} skipped>",
            self.inner.buffered(),
            self.inner.skipped_bytes()
        )
    }
}

/// `key` (a key file's path, or none) → its key, read by `tlsmc_rt::transport::load_key`'s rules;
/// the error names `key` and the rule, never the content.
pub fn key_arg(path: Option<&str>) -> PyResult<Option<tlsmc_wire::Key>> {
    use crate::errors::CoreResult;
    path.map(|p| {
        load_key(std::path::Path::new(p))
            .map_err(|rule| tlsmc_rt::Error::config(&tlsmc_rt::options::KEY, p, rule))
            .py()
    })
    .transpose()
}

/// A Python link's side of an authenticated link (`--key FILE`, docs/safety.md): seals what the
/// link sends and opens what it receives, with tlsmc-wire's `Authenticator` (HMAC-SHA-256-128).
/// What `open` refuses is returned as the refusal's name, for `LoopState.on_refused`; what it lets
/// through, for `LoopState.on_datagram`. The key is not readable from Python, nor shown.
#[pyclass(module = "tlsmc._tlsmc", name = "FrameKey")]
pub struct PyFrameKey {
    auth: Authenticator,
    stream: tlsmc_wire::StreamDecoder,
}

impl PyFrameKey {
    /// One received frame's verdict: the bytes for `LoopState.on_datagram` (opened, or as they
    /// came when they are no frame at all, for the decoder to name), or the refusal's name.
    fn verdict<'py>(&self, py: Python<'py>, data: &[u8]) -> Bound<'py, PyAny> {
        match self.auth.unseal(data) {
            Ok(Some(b)) => PyBytes::new(py, &b).into_any(),
            Ok(None) => PyBytes::new(py, data).into_any(),
            Err(e) => pyo3::types::PyString::new(py, e.name()).into_any(),
        }
    }
}

#[pymethods]
impl PyFrameKey {
    /// Reads the key file at `path` (a regular file of mode 600 or stricter holding 64
    /// hexadecimal characters); `ParameterError` naming `key` and the rule otherwise.
    #[new]
    fn new(path: &str) -> PyResult<Self> {
        let key = key_arg(Some(path))?.unwrap_or_else(|| unreachable!());
        Ok(Self {
            auth: Authenticator::new(key),
            stream: tlsmc_wire::StreamDecoder::new(),
        })
    }

    /// `frame` (an encoded frame, `auth` 0) sealed: `auth` 1, the tag, the CRC.
    fn seal<'py>(&mut self, py: Python<'py>, frame: &[u8]) -> PyResult<Bound<'py, PyBytes>> {
        let mut b: [u8; FRAME_LEN] = frame
            .try_into()
            .map_err(|_| errors::frame(py, "length", format!("frame is {} bytes, must be exactly {FRAME_LEN}", frame.len())))?;
        self.auth.seal(&mut b);
        Ok(PyBytes::new(py, &b))
    }

    /// One datagram: `bytes` to hand to `LoopState.on_datagram`, or a `str`, the name of the
    /// refusal (`unauthenticated`, `auth_failed`, `replayed`) to hand to `LoopState.on_refused`.
    fn open<'py>(&self, py: Python<'py>, data: &[u8]) -> Bound<'py, PyAny> {
        self.verdict(py, data)
    }

    /// Bytes from a serial line: the frames they complete, each as `open` gives it (a candidate
    /// that fails a plain check as its bytes, for the decoder to name).
    fn open_stream<'py>(&mut self, py: Python<'py>, data: &[u8]) -> Vec<Bound<'py, PyAny>> {
        let mut out = Vec::new();
        for &byte in data {
            let mut seen = None;
            let auth = &self.auth;
            if let Some(r) = self.stream.push_with(byte, |c| {
                seen = Some(*c);
                auth.open(c)
            }) {
                let c = seen.unwrap_or([0; FRAME_LEN]);
                out.push(match r {
                    Err(e @ (DecodeError::Unauthenticated | DecodeError::AuthFailed | DecodeError::Replayed)) => {
                        pyo3::types::PyString::new(py, e.name()).into_any()
                    }
                    _ => self.verdict(py, &c),
                });
            }
        }
        out
    }

    /// Bytes a stream skipped while looking for a frame start (`open_stream`), since creation.
    #[getter]
    fn skipped_bytes(&self) -> u64 {
        self.stream.skipped_bytes()
    }

    // PyO3 needs `&self` for a dunder method.
    #[allow(clippy::unused_self)]
    fn __repr__(&self) -> &'static str {
        "<FrameKey HMAC-SHA-256-128 (key not shown)>"
    }
}
