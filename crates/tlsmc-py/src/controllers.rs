//! The four controllers as Python classes: `Controller` holds the state and the methods, and
//! `Proposed`, `RLTDE`, `MLTDE`, `PPPD` subclass it with their own keyword parameters.

use nalgebra::SVector;
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use tlsmc_core::controller::{Measurement, NamedParams, Reference};
use tlsmc_core::{
    AnyController, Controller, ControllerKind, ControllerSet, Mltde, MltdeParams, Pppd, PppdParams, Proposed, ProposedParams, Rltde,
    RltdeParams,
};

use crate::convert::{
    apply_params, array, build_joints, dispatch, infer_joints, input_vec, joint_count_opt, joints_enum, kwargs_list, params_to_dict, Real,
};
use crate::errors::{self, CoreResult};

joints_enum!(
    /// One of the four controllers with 1 to 7 joints.
    DynController,
    AnyController
);

impl DynController {
    pub fn kind(&self) -> ControllerKind {
        dispatch!(DynController, self, c => match c {
            AnyController::Proposed(_) => ControllerKind::Proposed,
            AnyController::Rltde(_) => ControllerKind::Rltde,
            AnyController::Mltde(_) => ControllerKind::Mltde,
            AnyController::Pppd(_) => ControllerKind::Pppd,
        })
    }
}

/// Puts a controller's parameters into the slot of `set` its kind belongs to.
pub fn store_in_set<const N: usize>(set: &mut ControllerSet<N>, c: &AnyController<N>) {
    match c {
        AnyController::Proposed(c) => set.proposed = *c.params(),
        AnyController::Rltde(c) => set.rltde = *c.params(),
        AnyController::Mltde(c) => set.mltde = *c.params(),
        AnyController::Pppd(c) => set.pppd = *c.params(),
    }
}

fn params_dict<'py, const N: usize>(py: Python<'py>, c: &AnyController<N>) -> PyResult<Bound<'py, PyDict>> {
    match c {
        AnyController::Proposed(c) => params_to_dict(py, c.params()),
        AnyController::Rltde(c) => params_to_dict(py, c.params()),
        AnyController::Mltde(c) => params_to_dict(py, c.params()),
        AnyController::Pppd(c) => params_to_dict(py, c.params()),
    }
}

/// Common base of the four controllers: one sample at a time, with `N` joints.
///
/// Step it once per sample with non-decreasing `t`; bad input raises and leaves the controller
/// exactly as it was.
#[pyclass(module = "tlsmc._tlsmc", name = "Controller", subclass)]
#[derive(Clone, Debug)]
pub struct PyController {
    pub inner: DynController,
}

#[inline]
#[allow(clippy::too_many_arguments)]
fn step_n<'py, const N: usize>(
    py: Python<'py>,
    c: &mut AnyController<N>,
    t: f64,
    theta: &Bound<'py, PyAny>,
    theta_dot: &Bound<'py, PyAny>,
    theta_d: &Bound<'py, PyAny>,
    theta_d_dot: &Bound<'py, PyAny>,
    theta_d_ddot: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let y = Measurement {
        theta: input_vec::<N>("theta", theta)?,
        theta_dot: input_vec::<N>("theta_dot", theta_dot)?,
    };
    let r = Reference {
        theta: input_vec::<N>("theta_d", theta_d)?,
        theta_dot: input_vec::<N>("theta_d_dot", theta_d_dot)?,
        theta_ddot: input_vec::<N>("theta_d_ddot", theta_d_ddot)?,
    };
    let tau = c.step(t, &y, &r).py()?;
    Ok(array(py, &tau))
}

fn gains_dict<'py, const N: usize>(py: Python<'py>, c: &AnyController<N>) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let tel = c.telemetry();
    for (name, g) in c.gain_names().iter().zip(tel.gains.iter()) {
        d.set_item(*name, array(py, g))?;
    }
    Ok(d)
}

fn set_applied<const N: usize>(c: &mut AnyController<N>, tau: &Bound<'_, PyAny>) -> PyResult<()> {
    let v: SVector<f64, N> = input_vec("tau", tau)?;
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(errors::input("tau", format!("input `tau[{i}]` = {}: must be finite", v[i])));
    }
    c.set_applied_torque(&v);
    Ok(())
}

#[pymethods]
impl PyController {
    /// Computes the torque (N·m) for the sample at time `t` (s), clamped to `tau_max`.
    ///
    /// All five vectors have one value per joint (a 1-D float64 array is the fast path).
    #[pyo3(signature = (t, theta, theta_dot, theta_d, theta_d_dot, theta_d_ddot))]
    #[allow(clippy::too_many_arguments)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        t: Real,
        theta: &Bound<'py, PyAny>,
        theta_dot: &Bound<'py, PyAny>,
        theta_d: &Bound<'py, PyAny>,
        theta_d_dot: &Bound<'py, PyAny>,
        theta_d_ddot: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        dispatch!(DynController, &mut self.inner, c => step_n(py, c, t.0, theta, theta_dot, theta_d, theta_d_dot, theta_d_ddot))
    }

    /// Back to the state before the first step; parameters are kept.
    fn reset(&mut self) {
        dispatch!(DynController, &mut self.inner, c => c.reset());
    }

    /// Tells the controller the torque the actuator really applied after the last step (the
    /// next step's time-delay estimate uses it).
    fn set_applied_torque(&mut self, tau: &Bound<'_, PyAny>) -> PyResult<()> {
        dispatch!(DynController, &mut self.inner, c => set_applied(c, tau))
    }

    /// The sliding variable `s` of the last step (PPPD: its transformed error `ε`).
    #[getter]
    fn s<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        dispatch!(DynController, &self.inner, c => array(py, &c.telemetry().s))
    }

    /// The time-delay estimate `v̂` of the last step (zero for PPPD).
    #[getter]
    fn tde<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        dispatch!(DynController, &self.inner, c => array(py, &c.telemetry().tde))
    }

    /// The adapted gains of the last step by name (Proposed: K0, K1, K2; RLTDE: Kc2;
    /// MLTDE: M_bar; PPPD: the bound rho).
    #[getter]
    fn gains<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        dispatch!(DynController, &self.inner, c => gains_dict(py, c))
    }

    /// `{"s": …, "tde": …, "gains": {…}}` of the last step.
    #[getter]
    fn telemetry<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("s", self.s(py))?;
        d.set_item("tde", self.tde(py))?;
        d.set_item("gains", self.gains(py)?)?;
        Ok(d)
    }

    #[getter]
    fn gain_names(&self) -> Vec<&'static str> {
        dispatch!(DynController, &self.inner, c => c.gain_names().to_vec())
    }

    /// "Proposed", "RLTDE", "MLTDE" or "PPPD".
    #[getter]
    fn name(&self) -> &'static str {
        self.inner.kind().name()
    }

    #[getter]
    fn joints(&self) -> usize {
        self.inner.joints()
    }

    /// Sample time `Ts` (s).
    #[getter]
    fn ts(&self) -> f64 {
        dispatch!(DynController, &self.inner, c => c.sample_time())
    }

    /// Output limit per joint (N·m).
    #[getter]
    fn tau_max<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        dispatch!(DynController, &self.inner, c => array(py, &c.torque_limit()))
    }

    /// The parameters as keyword arguments of this class (arrays per joint).
    #[getter]
    fn params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        dispatch!(DynController, &self.inner, c => params_dict(py, c))
    }

    fn __repr__(&self) -> String {
        format!(
            "<{} controller, {}, Ts = {} s>",
            self.name(),
            crate::convert::joints_text(self.joints()),
            self.ts()
        )
    }
}

/// `{name: class}` of the four controllers in Table 3's order (`CONTROLLER_CLASSES`).
pub fn classes(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let d = PyDict::new(py);
    for kind in ControllerKind::ALL {
        let class = match kind {
            ControllerKind::Proposed => py.get_type::<PyProposed>(),
            ControllerKind::Rltde => py.get_type::<PyRltde>(),
            ControllerKind::Mltde => py.get_type::<PyMltde>(),
            ControllerKind::Pppd => py.get_type::<PyPppd>(),
        };
        d.set_item(kind.name(), class)?;
    }
    Ok(d)
}

/// The Python object for a controller, of the subclass its kind belongs to.
pub fn wrap(py: Python<'_>, inner: DynController) -> PyResult<Py<PyAny>> {
    let base = PyController { inner };
    Ok(match base.inner.kind() {
        ControllerKind::Proposed => Py::new(py, PyClassInitializer::from(base).add_subclass(PyProposed))?.into_any(),
        ControllerKind::Rltde => Py::new(py, PyClassInitializer::from(base).add_subclass(PyRltde))?.into_any(),
        ControllerKind::Mltde => Py::new(py, PyClassInitializer::from(base).add_subclass(PyMltde))?.into_any(),
        ControllerKind::Pppd => Py::new(py, PyClassInitializer::from(base).add_subclass(PyPppd))?.into_any(),
    })
}

macro_rules! controller_class {
    ($(#[$m:meta])* $rust:ident, $pyname:literal, $params:ident, $core:ident, $variant:ident, $build:ident) => {
        $(#[$m])*
        #[pyclass(module = "tlsmc._tlsmc", name = $pyname, extends = PyController)]
        pub struct $rust;

        fn $build<const N: usize>(kwargs: &[(String, Bound<'_, PyAny>)]) -> PyResult<AnyController<N>> {
            let mut p = $params::<N>::default();
            apply_params($pyname, &mut p, kwargs)?;
            Ok(AnyController::$variant($core::new(p).py()?))
        }

        #[pymethods]
        impl $rust {
            #[new]
            #[pyo3(signature = (*, joints = None, **params))]
            fn new(joints: Option<&Bound<'_, PyAny>>, params: Option<&Bound<'_, PyDict>>) -> PyResult<PyClassInitializer<Self>> {
                let joints = joint_count_opt(joints)?;
                let kwargs = kwargs_list(params)?;
                let args: Vec<(&str, Option<&Bound<'_, PyAny>>)> = kwargs.iter().map(|(k, v)| (k.as_str(), Some(v))).collect();
                let n = infer_joints(joints, &args, 2)?;
                let inner = build_joints!(DynController, n, $build(&kwargs))?;
                Ok(PyClassInitializer::from(PyController { inner }).add_subclass($rust))
            }

            /// Names of the keyword parameters.
            #[classattr]
            fn parameter_names() -> Vec<&'static str> {
                <$params<1> as NamedParams<1>>::NAMES.to_vec()
            }
        }
    };
}

controller_class!(
    /// The proposed two-level gain-learning nonlinear sliding mode controller (docs/model.md §4).
    ///
    /// Keyword parameters default to the paper's Table 2; each per-joint value is a number or
    /// one value per joint, and the joint count comes from their lengths or `joints=` (2 if
    /// neither says).
    PyProposed,
    "Proposed",
    ProposedParams,
    Proposed,
    Proposed,
    build_proposed
);
controller_class!(
    /// RLTDE: TDE sliding mode control with a learned robust gain (docs/model.md §5).
    PyRltde,
    "RLTDE",
    RltdeParams,
    Rltde,
    Rltde,
    build_rltde
);
controller_class!(
    /// MLTDE: TDE control with a learned nominal inertia (docs/model.md §5).
    PyMltde,
    "MLTDE",
    MltdeParams,
    Mltde,
    Mltde,
    build_mltde
);
controller_class!(
    /// PPPD: prescribed-performance PD control (docs/model.md §5).
    PyPppd,
    "PPPD",
    PppdParams,
    Pppd,
    Pppd,
    build_pppd
);
