//! The log's channels for a live view (`tlsmc bridge --foxglove`, python/tlsmc/live.py): the
//! topics, JSON schemas and JSON messages tlsmc-rt's MCAP writer uses (`tlsmc_rt::log::LogChannels`,
//! the one definition), one row at a time.

use pyo3::prelude::*;
use pyo3::types::PyBytes;

use tlsmc_rt::log::{log_width, LogChannels, MCAP_CHANNELS};
use tlsmc_rt::Error;
use tlsmc_wire::MAX_JOINTS;

use crate::errors::RtError;

/// The MCAP log's channels of a run over `joints` joints whose adapted gains are `gains`
/// (`LoopState.gain_names`): `topics`, `schema(k)` and `encode(row)`, one JSON message per channel.
#[pyclass(module = "tlsmc._tlsmc", name = "LogChannels", frozen)]
pub struct PyLogChannels {
    inner: LogChannels,
    width: usize,
}

#[pymethods]
impl PyLogChannels {
    #[new]
    #[allow(clippy::needless_pass_by_value)] // PyO3 hands arguments over by value
    fn new(gains: Vec<String>, joints: usize) -> PyResult<Self> {
        if !(1..=MAX_JOINTS).contains(&joints) {
            return Err(RtError(Error::config("joints", joints, format!("must be 1 to {MAX_JOINTS}"))).into());
        }
        if gains.len() > 3 {
            return Err(RtError(Error::config("gains", gains.len(), "at most 3 names (the log's gain1..gain3)")).into());
        }
        let names: Vec<&str> = gains.iter().map(String::as_str).collect();
        Ok(Self {
            inner: LogChannels::new(&names, joints),
            width: log_width(joints),
        })
    }

    /// The channels' topics (`/state`, `/reference`, `/command`, `/sliding`, `/gains`, `/counters`).
    #[getter]
    #[allow(clippy::unused_self)] // the same for every run: read from the object, as Python does
    fn topics(&self) -> Vec<&'static str> {
        (0..MCAP_CHANNELS.len()).map(LogChannels::topic).collect()
    }

    /// Channel `k`'s schema: its name (`tlsmc.state`, ...) and its JSON schema text.
    fn schema(&self, k: usize) -> PyResult<(String, String)> {
        if k >= MCAP_CHANNELS.len() {
            return Err(RtError(Error::config("k", k, format!("must be 0 to {}", MCAP_CHANNELS.len() - 1))).into());
        }
        let (name, schema) = self.inner.schema(k);
        Ok((name.to_string(), schema.to_string()))
    }

    /// One JSON message (UTF-8 bytes) per channel for one log row (one of `LoopState.rows_from(k)`).
    #[allow(clippy::needless_pass_by_value)] // PyO3 hands arguments over by value
    fn encode<'py>(&self, py: Python<'py>, row: Vec<f64>) -> PyResult<Vec<Bound<'py, PyBytes>>> {
        if row.len() != self.width {
            return Err(RtError(Error::config(
                "row",
                format!("{} values", row.len()),
                format!("must have the log's {} columns", self.width),
            ))
            .into());
        }
        Ok((0..MCAP_CHANNELS.len())
            .map(|k| PyBytes::new(py, self.inner.message(k, &row).as_bytes()))
            .collect())
    }
}
