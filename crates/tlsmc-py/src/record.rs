//! `Record`: every sample of one offline run as NumPy arrays, its metrics, and a record built
//! from arrays a Python-driven loop recorded.

use nalgebra::SVector;
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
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
    /// A run's record with 1 to 7 joints.
    DynRecord,
    Record
);

/// Every sample of one run: arrays of shape `(samples, joints)` (`t`: `(samples,)`).
#[pyclass(module = "tlsmc._tlsmc", name = "Record", frozen)]
pub struct PyRecord {
    pub inner: DynRecord,
}

fn column<'py, const N: usize>(py: Python<'py>, rows: &[SVector<f64, N>]) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let mut flat = Vec::with_capacity(rows.len() * N);
    for r in rows {
        flat.extend_from_slice(r.as_slice());
    }
    let a = Array2::from_shape_vec((rows.len(), N), flat).map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))?;
    Ok(a.into_pyarray(py))
}

fn signal<'py, const N: usize>(py: Python<'py>, r: &Record<N>, name: &str) -> PyResult<Bound<'py, PyAny>> {
    let rows = match name {
        "t" => return Ok(PyArray1::from_slice(py, &r.t).into_any()),
        "theta" => &r.theta,
        "theta_dot" => &r.theta_dot,
        "theta_measured" => &r.theta_measured,
        "theta_dot_measured" => &r.theta_dot_measured,
        "theta_d" => &r.theta_d,
        "e" => &r.e,
        "tau" => &r.tau,
        "tau_d" => &r.tau_d,
        "s" => &r.s,
        "tde" => &r.tde,
        other => {
            return match r.gain_names.iter().position(|g| *g == other) {
                Some(i) => Ok(column(py, &r.gains[i])?.into_any()),
                None => Err(errors::parameter(
                    "signal",
                    format!(
                        "parameter `signal` = {other:?}: must be one of {}, or a gain name ({})",
                        SIGNALS.join(", "),
                        r.gain_names.join(", ")
                    ),
                )),
            };
        }
    };
    Ok(column(py, rows)?.into_any())
}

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

fn metrics_dict<'py, const N: usize>(py: Python<'py>, r: &Record<N>, window: (f64, f64)) -> PyResult<Bound<'py, PyDict>> {
    let m = r.metrics(window).py()?;
    let d = PyDict::new(py);
    for (name, v) in METRIC_NAMES.iter().zip(m.fields()) {
        d.set_item(*name, array(py, v))?;
    }
    d.set_item("samples", m.samples)?;
    Ok(d)
}

#[pymethods]
impl PyRecord {
    /// The controller that ran.
    #[getter]
    fn controller(&self) -> &'static str {
        dispatch!(DynRecord, &self.inner, r => r.controller)
    }

    #[getter]
    fn gain_names(&self) -> Vec<&'static str> {
        dispatch!(DynRecord, &self.inner, r => r.gain_names.to_vec())
    }

    #[getter]
    fn joints(&self) -> usize {
        self.inner.joints()
    }

    /// Names accepted by `signal`, gains last.
    #[getter]
    fn signal_names(&self) -> Vec<&'static str> {
        let mut names = SIGNALS.to_vec();
        names.extend(self.gain_names());
        names
    }

    /// One recorded signal (or gain) by name, as a new array.
    fn signal<'py>(&self, py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyAny>> {
        dispatch!(DynRecord, &self.inner, r => signal(py, r, name))
    }

    /// Every metric over `lo ≤ t ≤ hi` (names in `METRIC_NAMES`, formulas in docs/metrics.md):
    /// a dict of per-joint arrays plus `samples`.
    #[pyo3(signature = (window = (5.0, 8.0)))]
    fn metrics<'py>(&self, py: Python<'py>, window: (f64, f64)) -> PyResult<Bound<'py, PyDict>> {
        dispatch!(DynRecord, &self.inner, r => metrics_dict(py, r, window))
    }

    fn __len__(&self) -> usize {
        dispatch!(DynRecord, &self.inner, r => r.len())
    }

    /// A record of a run driven from Python (a `MujocoPlant` loop): `signals` holds `t`
    /// (shape `(samples,)`), every name of `SIGNALS` and each of the controller's gains (shape
    /// `(samples, joints)`). The controller gives the name, joint count and gain names.
    #[staticmethod]
    fn from_signals(controller: &Bound<'_, PyController>, signals: &Bound<'_, PyDict>) -> PyResult<Self> {
        let controller = controller.borrow();
        let inner: DynRecord = dispatch!(DynController, &controller.inner, c => record_from(c, signals)?.into());
        Ok(Self { inner })
    }

    fn __repr__(&self) -> String {
        format!(
            "<Record of {}: {} samples, {}>",
            self.controller(),
            self.__len__(),
            crate::convert::joints_text(self.joints())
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
