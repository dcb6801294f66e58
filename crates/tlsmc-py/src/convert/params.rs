//! Named parameters: keyword arguments to and from the core's parameter structs, by the core's
//! names ([`NamedParams::NAMES`]), each value checked by its rule.

use nalgebra::SVector;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt};

use tlsmc_core::controller::{NamedParams, ParamMut, ParamRef};

use super::values::{array, param_vec, real};
use crate::errors;

/// A value that can be a field of a core parameter struct with `N` joints.
pub trait Param<const N: usize>: Sized {
    fn from_py(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<Self>;
    fn to_py<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>>;
}

impl<const N: usize> Param<N> for SVector<f64, N> {
    fn from_py(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<Self> {
        param_vec(name, obj)
    }
    fn to_py<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        Ok(array(py, self).into_any())
    }
}

impl<const N: usize> Param<N> for Option<SVector<f64, N>> {
    fn from_py(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<Self> {
        if obj.is_none() {
            Ok(None)
        } else {
            param_vec(name, obj).map(Some)
        }
    }
    fn to_py<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        Ok(match self {
            Some(v) => array(py, v).into_any(),
            None => py.None().into_bound(py),
        })
    }
}

impl<const N: usize> Param<N> for f64 {
    fn from_py(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<Self> {
        real(name, obj)
    }
    fn to_py<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        Ok(PyFloat::new(py, *self).into_any())
    }
}

impl<const N: usize> Param<N> for u32 {
    fn from_py(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<Self> {
        if obj.is_instance_of::<PyBool>() || !obj.is_instance_of::<PyInt>() {
            return Err(errors::wrong_type(name, "an integer", obj));
        }
        obj.extract::<u32>().map_err(|_| {
            let shown = obj.str().map_or_else(|_| "?".to_owned(), |s| s.to_string());
            errors::parameter(name, format!("parameter `{name}` = {shown}: must be an integer in 0..=4294967295"))
        })
    }
    fn to_py<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        Ok(PyInt::new(py, *self).into_any())
    }
}

/// Sets one controller parameter (reached by name) from a Python value, the value's rules
/// named by `key`.
pub fn set_param_py<const N: usize>(key: &str, target: ParamMut<'_, N>, value: &Bound<'_, PyAny>) -> PyResult<()> {
    match target {
        ParamMut::Real(v) => *v = <f64 as Param<N>>::from_py(key, value)?,
        ParamMut::Count(v) => *v = <u32 as Param<N>>::from_py(key, value)?,
        ParamMut::PerJoint(v) => *v = Param::<N>::from_py(key, value)?,
        ParamMut::Optional(v) => *v = Param::<N>::from_py(key, value)?,
    }
    Ok(())
}

/// Sets the named parameters of `p` from keyword arguments of class `class`, refusing unknown
/// names (the names are the core's, [`NamedParams::NAMES`]).
pub fn apply_params<P: NamedParams<N>, const N: usize>(class: &str, p: &mut P, kwargs: &[(String, Bound<'_, PyAny>)]) -> PyResult<()> {
    for (key, value) in kwargs {
        match p.param_mut(key) {
            Some(target) => set_param_py(key, target, value)?,
            None => return Err(unknown_keyword(class, key, P::NAMES)),
        }
    }
    Ok(())
}

/// The parameters of `p` as keyword arguments (arrays per joint, `None` for a bound that is off).
pub fn params_to_dict<'py, P: NamedParams<N>, const N: usize>(py: Python<'py>, p: &P) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for &name in P::NAMES {
        let v = match p.param(name) {
            Some(ParamRef::Real(v)) => <f64 as Param<N>>::to_py(&v, py)?,
            Some(ParamRef::Count(v)) => <u32 as Param<N>>::to_py(&v, py)?,
            Some(ParamRef::PerJoint(v)) => Param::<N>::to_py(v, py)?,
            Some(ParamRef::Optional(v)) => Param::<N>::to_py(&v.copied(), py)?,
            None => continue,
        };
        d.set_item(name, v)?;
    }
    Ok(d)
}

/// The error for a keyword a class does not take, listing the ones it does.
pub fn unknown_keyword(class: &str, key: &str, names: &[&str]) -> PyErr {
    pyo3::exceptions::PyTypeError::new_err(format!(
        "{class}() got an unexpected keyword argument '{key}'; it takes: {}",
        names.join(", ")
    ))
}
