//! `Record`: every sample of one offline run as NumPy arrays, its metrics, and a record built
//! from arrays a Python-driven loop recorded.
//!
//! The arrays are the run's own memory: each column of the core's [`Record`] (a `Vec` of joint
//! vectors) is reinterpreted as a `Vec<f64>` in place and moved into NumPy, without a copy and
//! without `unsafe` here (`bytemuck` checks size and alignment). The arrays are read-only, so a
//! `tlsmc.Result` built on them cannot change the record its metrics come from.

use nalgebra::SVector;
use numpy::ndarray::Array2;
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use tlsmc_core::controller::Controller;
use tlsmc_core::metrics::METRIC_NAMES;
use tlsmc_core::sim::Record;
use tlsmc_core::AnyController;

use crate::controllers::{DynController, PyController};
use crate::convert::{array, dispatch, joints_enum};
use crate::errors::{self, CoreResult};

joints_enum!(
    /// A run's record with 1 to 7 joints, as the core made it (before it becomes a `PyRecord`).
    DynRecord,
    Record
);

/// Every sample of one run: read-only arrays of shape `(samples, joints)` (`t`: `(samples,)`)
/// that own the run's memory.
#[pyclass(module = "tlsmc._tlsmc", name = "Record", frozen)]
pub struct PyRecord {
    controller: &'static str,
    gain_names: &'static [&'static str],
    joints: usize,
    /// Sample time and actuator limit of the run (the torque metrics need them).
    ts: f64,
    tau_max: Vec<f64>,
    t: Py<PyArray1<f64>>,
    /// The signals of `SIGNALS` after `t`, in order, then the gains of `gain_names`.
    columns: Vec<Py<PyArray2<f64>>>,
}

/// Marks an array read-only; NumPy then refuses writes, and refuses to make it writeable again
/// (its memory belongs to a Rust container, not to a writeable array).
fn read_only(a: &Bound<'_, PyAny>) -> PyResult<()> {
    a.getattr("flags")?.setattr("writeable", false)
}

/// A column moved into NumPy as a `(samples, N)` array, without a copy.
fn column<const N: usize>(py: Python<'_>, rows: Vec<SVector<f64, N>>) -> PyResult<Py<PyArray2<f64>>> {
    let n = rows.len();
    // Same alignment, and N·8 bytes per row: the cast keeps the allocation and cannot fail.
    let flat: Vec<f64> = bytemuck::allocation::try_cast_vec(rows)
        .map_err(|(e, _)| pyo3::exceptions::PyRuntimeError::new_err(format!("record column: {e}")))?;
    let a = Array2::from_shape_vec((n, N), flat).map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))?;
    let a = PyArray2::from_owned_array(py, a);
    read_only(a.as_any())?;
    Ok(a.unbind())
}

/// A column back as rows of `N` values, borrowed from its array.
fn rows_of<'a, const N: usize>(a: &'a PyReadonlyArray2<'_, f64>) -> PyResult<&'a [SVector<f64, N>]> {
    let flat = a.as_slice().map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))?;
    bytemuck::try_cast_slice(flat).map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(format!("record column: {e}")))
}

impl PyRecord {
    /// Moves a run's record into NumPy arrays (no copy).
    pub fn new(py: Python<'_>, record: DynRecord) -> PyResult<Self> {
        let joints = record.joints();
        dispatch!(DynRecord, record, r => Self::from_record(py, r, joints))
    }

    fn from_record<const N: usize>(py: Python<'_>, r: Record<N>, joints: usize) -> PyResult<Self> {
        let t = PyArray1::from_vec(py, r.t);
        read_only(t.as_any())?;
        let mut columns = Vec::with_capacity(SIGNALS.len() - 1 + r.gains.len());
        for col in [
            r.theta,
            r.theta_dot,
            r.theta_measured,
            r.theta_dot_measured,
            r.theta_d,
            r.e,
            r.tau,
            r.tau_d,
            r.s,
            r.tde,
        ] {
            columns.push(column(py, col)?);
        }
        for col in r.gains {
            columns.push(column(py, col)?);
        }
        Ok(Self {
            controller: r.controller,
            gain_names: r.gain_names,
            joints,
            ts: r.ts,
            tau_max: r.tau_max.as_slice().to_vec(),
            t: t.unbind(),
            columns,
        })
    }

    /// The array of a signal of `SIGNALS` (not `t`) or of a gain.
    fn column_named(&self, name: &str) -> Option<&Py<PyArray2<f64>>> {
        let i = SIGNALS[1..]
            .iter()
            .position(|s| *s == name)
            .or_else(|| self.gain_names.iter().position(|g| *g == name).map(|g| SIGNALS.len() - 1 + g))?;
        self.columns.get(i)
    }

    fn metrics_n<'py, const N: usize>(&self, py: Python<'py>, window: (f64, f64)) -> PyResult<Bound<'py, PyDict>> {
        let col = |name: &str| -> PyResult<PyReadonlyArray2<'py, f64>> {
            let a = self
                .column_named(name)
                .ok_or_else(|| pyo3::exceptions::PyRuntimeError::new_err(format!("record has no `{name}`")))?;
            Ok(a.bind(py).readonly())
        };
        let (t, e, tau, tau_d) = (self.t.bind(py).readonly(), col("e")?, col("tau")?, col("tau_d")?);
        let t = t.as_slice().map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))?;
        let tau_max = SVector::<f64, N>::from_column_slice(&self.tau_max);
        let m = tlsmc_core::metrics::of_columns(t, rows_of(&e)?, rows_of(&tau)?, rows_of(&tau_d)?, self.ts, tau_max, window).py()?;
        let d = PyDict::new(py);
        for (name, v) in METRIC_NAMES.iter().zip(m.fields()) {
            d.set_item(*name, array(py, v))?;
        }
        d.set_item("samples", m.samples)?;
        Ok(d)
    }
}

/// The paper's Table 3 metrics window (s): the one default of every metrics call and study
/// (`_tlsmc.TABLE3_WINDOW`, read by `tlsmc.windows`).
pub const TABLE3_WINDOW: (f64, f64) = (5.0, 8.0);

/// The recorded signals besides the gains, in order.
pub const SIGNALS: &[&str] = &[
    "t",
    "theta",
    "theta_dot",
    "theta_measured",
    "theta_dot_measured",
    "theta_d",
    "e",
    "tau",
    "tau_d",
    "s",
    "tde",
];

#[pymethods]
impl PyRecord {
    /// The controller that ran.
    #[getter]
    fn controller(&self) -> &'static str {
        self.controller
    }

    #[getter]
    fn gain_names(&self) -> Vec<&'static str> {
        self.gain_names.to_vec()
    }

    #[getter]
    fn joints(&self) -> usize {
        self.joints
    }

    /// Names accepted by `signal`, gains last.
    #[getter]
    fn signal_names(&self) -> Vec<&'static str> {
        let mut names = SIGNALS.to_vec();
        names.extend(self.gain_names());
        names
    }

    /// One recorded signal (or gain) by name: the record's own read-only array (the same
    /// memory at every call; copy it to change it).
    fn signal<'py>(&self, py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyAny>> {
        if name == "t" {
            return Ok(self.t.bind(py).clone().into_any());
        }
        match self.column_named(name) {
            Some(a) => Ok(a.bind(py).clone().into_any()),
            None => Err(errors::parameter(
                "signal",
                format!(
                    "parameter `signal` = {name:?}: must be one of {}, or a gain name ({})",
                    SIGNALS.join(", "),
                    self.gain_names.join(", ")
                ),
            )),
        }
    }

    /// Every metric over `lo ≤ t ≤ hi` (names in `METRIC_NAMES`, formulas in docs/metrics.md):
    /// a dict of per-joint arrays plus `samples`.
    #[pyo3(signature = (window = TABLE3_WINDOW))]
    fn metrics<'py>(&self, py: Python<'py>, window: (f64, f64)) -> PyResult<Bound<'py, PyDict>> {
        match self.joints {
            1 => self.metrics_n::<1>(py, window),
            2 => self.metrics_n::<2>(py, window),
            3 => self.metrics_n::<3>(py, window),
            4 => self.metrics_n::<4>(py, window),
            5 => self.metrics_n::<5>(py, window),
            6 => self.metrics_n::<6>(py, window),
            7 => self.metrics_n::<7>(py, window),
            n => Err(crate::convert::bad_joint_count(n)),
        }
    }

    fn __len__(&self, py: Python<'_>) -> usize {
        self.t.bind(py).len()
    }

    /// A record of a run driven from Python (a `MujocoPlant` loop): `signals` holds `t`
    /// (shape `(samples,)`), every name of `SIGNALS` and each of the controller's gains (shape
    /// `(samples, joints)`). The controller gives the name, joint count and gain names.
    #[staticmethod]
    fn from_signals(py: Python<'_>, controller: &Bound<'_, PyController>, signals: &Bound<'_, PyDict>) -> PyResult<Self> {
        let controller = controller.borrow();
        let inner: DynRecord = dispatch!(DynController, &controller.inner, c => record_from(c, signals)?.into());
        Self::new(py, inner)
    }

    fn __repr__(&self, py: Python<'_>) -> String {
        format!(
            "<Record of {}: {} samples, {}>",
            self.controller,
            self.__len__(py),
            crate::convert::joints_text(self.joints)
        )
    }
}

/// One signal of `signals` as rows of `N` values; it must have shape `(samples, N)`.
fn rows<const N: usize>(signals: &Bound<'_, PyDict>, name: &str, samples: usize) -> PyResult<Vec<SVector<f64, N>>> {
    let obj = signals
        .get_item(name)?
        .ok_or_else(|| errors::parameter("signals", format!("parameter `signals` has no `{name}`")))?;
    let a: PyReadonlyArray2<'_, f64> = obj.extract().map_err(|_| errors::wrong_type(name, "a 2-D float64 array", &obj))?;
    let v = a.as_array();
    if v.shape() != [samples, N] {
        return Err(errors::parameter(
            "signals",
            format!("signal `{name}` has shape {:?}: must be ({samples}, {N})", v.shape()),
        ));
    }
    Ok(v.rows().into_iter().map(|r| SVector::from_iterator(r.iter().copied())).collect())
}

/// A record of `c`'s kind from arrays recorded outside the core's simulator.
fn record_from<const N: usize>(c: &AnyController<N>, signals: &Bound<'_, PyDict>) -> PyResult<Record<N>> {
    let t_obj = signals
        .get_item("t")?
        .ok_or_else(|| errors::parameter("signals", "parameter `signals` has no `t`"))?;
    let t: PyReadonlyArray1<'_, f64> = t_obj
        .extract()
        .map_err(|_| errors::wrong_type("t", "a 1-D float64 array", &t_obj))?;
    let mut r = Record::empty(c.name());
    r.gain_names = c.gain_names();
    // The torque metrics (chattering per second, saturation) need the run's loop.
    r.ts = c.sample_time();
    r.tau_max = c.torque_limit();
    r.t = t.as_array().to_vec();
    let n = r.t.len();
    r.theta = rows(signals, "theta", n)?;
    r.theta_dot = rows(signals, "theta_dot", n)?;
    r.theta_measured = rows(signals, "theta_measured", n)?;
    r.theta_dot_measured = rows(signals, "theta_dot_measured", n)?;
    r.theta_d = rows(signals, "theta_d", n)?;
    r.e = rows(signals, "e", n)?;
    r.tau = rows(signals, "tau", n)?;
    r.tau_d = rows(signals, "tau_d", n)?;
    r.s = rows(signals, "s", n)?;
    r.tde = rows(signals, "tde", n)?;
    r.gains = c.gain_names().iter().map(|g| rows(signals, g, n)).collect::<PyResult<_>>()?;
    Ok(r)
}
