//! The two plants as Python classes: the 2-DOF arm of Table 1 and the joint-1 target, each with
//! its acceleration and the same RK4 step the whole-run simulation uses.

use nalgebra::SVector;
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use tlsmc_core::disturbance::{Disturbance, PulseTrain};
use tlsmc_core::{JointOne, JointOneParams, Plant, State, TwoLink, TwoLinkParams};

use crate::convert::{array, input_vec, kwargs_list, unknown_keyword, Pair, Param, Pick};
use crate::errors::{self, CoreResult};
use crate::signals::PyPulseTrain;

/// Sets the `f64` fields of a plain (joint-count free) parameter struct from keywords.
macro_rules! plain_table {
    ($class:literal, $p:expr, $kwargs:expr, [$($field:ident),*]) => {{
        const NAMES: &[&str] = &[$(stringify!($field)),*];
        for (key, value) in $kwargs {
            match key.as_str() {
                $(stringify!($field) => $p.$field = <f64 as Param<1>>::from_py(stringify!($field), value)?,)*
                other => return Err(unknown_keyword($class, other, NAMES)),
            }
        }
    }};
}

macro_rules! plain_dict {
    ($py:expr, $p:expr, [$($field:ident),*]) => {{
        let d = PyDict::new($py);
        $(d.set_item(stringify!($field), $p.$field)?;)*
        Ok(d)
    }};
}

/// `substeps` RK4 steps of length `h` from `t` with `tau` held, as the simulation does between
/// two samples; the disturbance (if any) is evaluated at every stage.
#[allow(clippy::too_many_arguments)]
pub(crate) fn integrate<'py, const N: usize, P: Plant<N>>(
    py: Python<'py>,
    plant: &P,
    theta: &Bound<'py, PyAny>,
    theta_dot: &Bound<'py, PyAny>,
    tau: &Bound<'py, PyAny>,
    t: f64,
    h: f64,
    substeps: u32,
    disturbance: Option<&PulseTrain<N>>,
) -> PyResult<Pair<'py>> {
    let mut x = State::new(input_vec::<N>("theta", theta)?, input_vec::<N>("theta_dot", theta_dot)?);
    let tau: SVector<f64, N> = input_vec("tau", tau)?;
    for (name, v) in [("theta", &x.theta), ("theta_dot", &x.theta_dot), ("tau", &tau)] {
        if let Some(i) = v.iter().position(|x| !x.is_finite()) {
            return Err(errors::input(name, format!("input `{name}[{i}]` = {}: must be finite", v[i])));
        }
    }
    if !(h.is_finite() && h > 0.0) {
        return Err(errors::parameter("h", format!("parameter `h` = {h}: must be finite and > 0")));
    }
    if !t.is_finite() {
        return Err(errors::input("t", format!("input `t` = {t}: must be finite")));
    }
    // One call holds the interpreter, so its work is capped like a scenario's sample.
    let max = tlsmc_core::sim::MAX_SUBSTEPS;
    if !(1..=max).contains(&substeps) {
        return Err(errors::parameter(
            "substeps",
            format!("parameter `substeps` = {substeps}: must be in 1..={max}"),
        ));
    }
    let mut tau_d = |s: f64| disturbance.map_or_else(SVector::zeros, |d| d.at(s));
    // The same call the simulator makes for one sample, so a Python loop matches a whole run.
    x = plant.advance(&x, &tau, &mut tau_d, t, h, substeps);
    Ok((array(py, &x.theta), array(py, &x.theta_dot)))
}

fn zero_or<const N: usize>(name: &'static str, v: Option<&Bound<'_, PyAny>>) -> PyResult<SVector<f64, N>> {
    v.map_or_else(|| Ok(SVector::zeros()), |v| input_vec(name, v))
}

pub(crate) fn disturbance_mismatch(got: usize, want: usize) -> PyErr {
    errors::parameter(
        "disturbance",
        format!(
            "parameter `disturbance` has {}: must match the plant's {want}",
            crate::convert::joints_text(got)
        ),
    )
}

/// The per-state methods of every plant class (`TwoLink`, `JointOne`, `Arm`): each class writes
/// the bodies, [`plant_methods!`] the Python signatures, once for all of them.
pub(crate) trait PlantMethods {
    /// Joint acceleration for the given state, applied torque and disturbance torque (`tau_d`,
    /// zero if `None`).
    fn acceleration_of<'py>(
        &self,
        py: Python<'py>,
        theta: &Bound<'py, PyAny>,
        theta_dot: &Bound<'py, PyAny>,
        tau: &Bound<'py, PyAny>,
        tau_d: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>>;

    /// `substeps` RK4 steps of length `h` from `t` with `tau` held: `(theta, theta_dot)` after them.
    #[allow(clippy::too_many_arguments)]
    fn step_of<'py>(
        &self,
        py: Python<'py>,
        theta: &Bound<'py, PyAny>,
        theta_dot: &Bound<'py, PyAny>,
        tau: &Bound<'py, PyAny>,
        t: f64,
        h: f64,
        substeps: u32,
        disturbance: Option<&PyPulseTrain>,
    ) -> PyResult<Pair<'py>>;
}

/// `acceleration` and `step` of a plant class (its [`PlantMethods`]) as Python methods, with the
/// one signature every plant class has (a second `#[pymethods]` block: pyo3's
/// `multiple-pymethods`).
macro_rules! plant_methods {
    ($rust:ident, $acceleration_doc:literal, $step_doc:literal) => {
        #[pymethods]
        impl $rust {
            #[doc = $acceleration_doc]
            #[pyo3(signature = (theta, theta_dot, tau, tau_d = None))]
            fn acceleration<'py>(
                &self,
                py: Python<'py>,
                theta: &Bound<'py, PyAny>,
                theta_dot: &Bound<'py, PyAny>,
                tau: &Bound<'py, PyAny>,
                tau_d: Option<&Bound<'py, PyAny>>,
            ) -> PyResult<Bound<'py, numpy::PyArray1<f64>>> {
                $crate::plants::PlantMethods::acceleration_of(self, py, theta, theta_dot, tau, tau_d)
            }

            #[doc = $step_doc]
            #[pyo3(signature = (theta, theta_dot, tau, t, h, substeps = $crate::convert::Count(1), disturbance = None))]
            #[pyo3(text_signature = "(self, /, theta, theta_dot, tau, t, h, substeps=1, disturbance=None)")]
            #[allow(clippy::too_many_arguments)]
            fn step<'py>(
                &self,
                py: Python<'py>,
                theta: &Bound<'py, PyAny>,
                theta_dot: &Bound<'py, PyAny>,
                tau: &Bound<'py, PyAny>,
                t: $crate::convert::Real,
                h: $crate::convert::Real,
                substeps: $crate::convert::Count,
                disturbance: Option<&Bound<'py, $crate::signals::PyPulseTrain>>,
            ) -> PyResult<$crate::convert::Pair<'py>> {
                let d = disturbance.map(Bound::get);
                $crate::plants::PlantMethods::step_of(self, py, theta, theta_dot, tau, t.0, h.0, substeps.0, d)
            }
        }
    };
}
pub(crate) use plant_methods;

/// A plant of the paper as a Python class: keyword parameters (the core's defaults), `params`,
/// `acceleration` and `step`. One definition for both, so they cannot drift apart.
macro_rules! plant_class {
    ($(#[$m:meta])* $rust:ident, $pyname:literal, $core:ident, $params:ident, $n:literal, [$($field:ident),*]) => {
        $(#[$m])*
        #[pyclass(module = "tlsmc._tlsmc", name = $pyname, frozen)]
        #[derive(Clone, Debug)]
        pub struct $rust {
            pub inner: $core,
        }

        #[pymethods]
        impl $rust {
            #[new]
            #[pyo3(signature = (**params))]
            fn new(params: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
                let kwargs = kwargs_list(params)?;
                let mut p = $params::default();
                plain_table!($pyname, p, &kwargs, [$($field),*]);
                Ok(Self {
                    inner: $core::new(p).py()?,
                })
            }

            #[getter]
            #[allow(clippy::unused_self)]
            fn joints(&self) -> usize {
                $n
            }

            /// The parameters as keyword arguments of this class.
            #[getter]
            fn params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
                let p = self.inner.params();
                plain_dict!(py, p, [$($field),*])
            }

            fn __repr__(&self) -> String {
                let p = self.inner.params();
                let fields: &[String] = &[$(format!("{}={}", stringify!($field), p.$field)),*];
                format!("{}({})", $pyname, fields.join(", "))
            }
        }

        plant_methods!(
            $rust,
            "Joint acceleration for the given state, applied torque and disturbance torque.",
            "`substeps` RK4 steps of length `h` from time `t` with `tau` held; returns\n`(theta, theta_dot)` after them."
        );

        impl PlantMethods for $rust {
            fn acceleration_of<'py>(
                &self,
                py: Python<'py>,
                theta: &Bound<'py, PyAny>,
                theta_dot: &Bound<'py, PyAny>,
                tau: &Bound<'py, PyAny>,
                tau_d: Option<&Bound<'py, PyAny>>,
            ) -> PyResult<Bound<'py, PyArray1<f64>>> {
                let a = self.inner.acceleration(
                    &input_vec::<$n>("theta", theta)?,
                    &input_vec("theta_dot", theta_dot)?,
                    &input_vec("tau", tau)?,
                    &zero_or("tau_d", tau_d)?,
                );
                Ok(array(py, &a))
            }

            fn step_of<'py>(
                &self,
                py: Python<'py>,
                theta: &Bound<'py, PyAny>,
                theta_dot: &Bound<'py, PyAny>,
                tau: &Bound<'py, PyAny>,
                t: f64,
                h: f64,
                substeps: u32,
                disturbance: Option<&PyPulseTrain>,
            ) -> PyResult<Pair<'py>> {
                let d = match disturbance.map(|d| &d.inner) {
                    None => None,
                    Some(d) => Some(Pick::<PulseTrain<$n>>::pick(d).ok_or_else(|| disturbance_mismatch(d.joints(), $n))?),
                };
                integrate(py, &self.inner, theta, theta_dot, tau, t, h, substeps, d)
            }
        }
    };
}

plant_class!(
    /// The 2-DOF arm of the paper's Appendix C; keyword parameters default to Table 1.
    PyTwoLink,
    "TwoLink",
    TwoLink,
    TwoLinkParams,
    2,
    [l1, l2, m1, m2, a1, a2, g]
);
plant_class!(
    /// The virtual joint-1 target of docs/model.md §3: `J θ̈ + b θ̇ + Fc·tanh(θ̇/ω_c) + τ_d = τ`.
    PyJointOne,
    "JointOne",
    JointOne,
    JointOneParams,
    1,
    [j, b, fc, omega_c]
);
