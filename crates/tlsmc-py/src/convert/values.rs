//! Values in and out: real numbers, counts and per-joint vectors from Python (a fast path for
//! contiguous float64 arrays), per-joint arrays back, keyword arguments as pairs.

use nalgebra::SVector;
use numpy::{PyArray1, PyArrayDescrMethods, PyArrayMethods, PyUntypedArray, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{
    PyBool, PyByteArray, PyBytes, PyDict, PyFloat, PyFrozenSet, PyInt, PyList, PyMapping, PyMemoryView, PySet, PyString, PyTuple,
};

use super::MAX_JOINTS;
use crate::errors;

/// A real Python number: an `int` or `float` that is not a bool (a bool where a number belongs
/// is almost always a typo), a NumPy integer or floating scalar, or another `numbers.Real`.
/// Complex numbers (whose `__float__` would drop the imaginary part), NumPy bools, strings and
/// bytes are not numbers here.
fn number(obj: &Bound<'_, PyAny>) -> Option<f64> {
    if obj.is_instance_of::<PyBool>() {
        return None;
    }
    if obj.is_instance_of::<PyInt>() {
        // An int past f64's range (10**400) is a number too big for any rule, not a wrong type:
        // it becomes ±inf, which every rule then names as not finite.
        return Some(obj.extract::<f64>().unwrap_or_else(|_| {
            if obj.lt(0).unwrap_or(false) {
                f64::NEG_INFINITY
            } else {
                f64::INFINITY
            }
        }));
    }
    if obj.is_instance_of::<PyFloat>() {
        return obj.extract::<f64>().ok();
    }
    if obj.is_instance_of::<PyTuple>() || obj.is_instance_of::<PyList>() {
        return None;
    }
    if obj.hasattr("__len__").unwrap_or(true) || !obj.hasattr("__float__").unwrap_or(false) {
        return None;
    }
    // NumPy scalars (np.float64 subclasses float; np.int64 and float32 do not): by dtype kind.
    if let Ok(kind) = obj.getattr("dtype").and_then(|d| d.getattr("kind")) {
        let kind = kind.extract::<String>().unwrap_or_default();
        return if matches!(kind.as_str(), "f" | "i" | "u") {
            obj.extract::<f64>().ok()
        } else {
            None
        };
    }
    if is_real(obj) {
        return obj.extract::<f64>().ok();
    }
    None
}

/// A scalar argument that must be a real number (see [`number`]), by name.
pub fn real(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<f64> {
    number(obj).ok_or_else(|| errors::wrong_type(name, "a number", obj))
}

/// A real-number argument of a signature. PyO3's own `f64` takes `True` as 1.0 and a NumPy
/// complex as its real part; this takes only what [`number`] does.
#[derive(Clone, Copy, Debug)]
pub struct Real(pub f64);

impl<'a, 'py> FromPyObject<'a, 'py> for Real {
    type Error = PyErr;
    fn extract(obj: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        number(&obj).map(Real).ok_or_else(|| type_error("a real number", &obj))
    }
}

/// A count argument (`substeps`): a non-negative integer that is not a bool.
#[derive(Clone, Copy, Debug)]
pub struct Count(pub u32);

impl<'a, 'py> FromPyObject<'a, 'py> for Count {
    type Error = PyErr;
    fn extract(obj: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        if obj.is_instance_of::<PyBool>() || !obj.is_instance_of::<PyInt>() {
            return Err(type_error("an integer", &obj));
        }
        obj.extract::<u32>()
            .map(Count)
            .map_err(|_| pyo3::exceptions::PyOverflowError::new_err("must be an integer in 0..=4294967295".to_owned()))
    }
}

fn type_error(expected: &str, got: &Bound<'_, PyAny>) -> PyErr {
    let got = got.get_type().name().map_or_else(|_| "?".to_owned(), |n| n.to_string());
    pyo3::exceptions::PyTypeError::new_err(format!("expected {expected}, got {got}"))
}

/// `isinstance(obj, numbers.Real)` (a `Fraction`, say); `false` if that cannot be asked.
#[cold]
fn is_real(obj: &Bound<'_, PyAny>) -> bool {
    let py = obj.py();
    py.import("numbers")
        .and_then(|m| m.getattr("Real"))
        .and_then(|real| obj.is_instance(&real))
        .unwrap_or(false)
}

/// Objects that iterate but are not a list of numbers: iterating a mapping gives its keys, a
/// set an arbitrary order, bytes their integer codes.
fn iterable_but_not_values(obj: &Bound<'_, PyAny>) -> bool {
    obj.is_instance_of::<PyString>()
        || obj.is_instance_of::<PyBytes>()
        || obj.is_instance_of::<PyByteArray>()
        || obj.is_instance_of::<PyMemoryView>()
        || obj.is_instance_of::<PyDict>()
        || obj.is_instance_of::<PySet>()
        || obj.is_instance_of::<PyFrozenSet>()
        || obj.cast::<PyMapping>().is_ok()
}

/// The number of values in a per-joint argument, or `None` for a scalar (which broadcasts).
pub fn joint_len(obj: &Bound<'_, PyAny>) -> Option<usize> {
    if obj.is_none() || number(obj).is_some() || obj.is_instance_of::<PyString>() {
        None
    } else {
        obj.len().ok()
    }
}

/// Why a value is not a list of numbers.
enum NotValues {
    /// Not a sequence of numbers at all.
    Type,
    /// An array of this many dimensions (not 1).
    Ndim(usize),
    /// An array whose elements are not real numbers (its dtype kind: `b`, `c`, `O`, `U`, …),
    /// or a masked array (whose hidden values would be used).
    Dtype(String),
    /// Reading it raised.
    Py(PyErr),
}

/// The values of a sequence or 1-D array of numbers, by the fast path for contiguous float64
/// arrays. Stops reading past `MAX_JOINTS + 1` values (the length is wrong by then anyway).
fn values(obj: &Bound<'_, PyAny>) -> Result<Vec<f64>, NotValues> {
    if let Some(s) = plain_f64_slice(obj, <[f64]>::to_vec) {
        return Ok(s);
    }
    // Tuples and lists (a loop's `(theta,)`) skip the checks below: they are sequences.
    let sequence = obj.is_instance_of::<PyTuple>() || obj.is_instance_of::<PyList>();
    if !sequence && (iterable_but_not_values(obj) || number(obj).is_some()) {
        return Err(NotValues::Type);
    }
    if let Ok(a) = obj.cast::<PyUntypedArray>() {
        if a.ndim() != 1 {
            return Err(NotValues::Ndim(a.ndim()));
        }
        let kind = char::from(a.dtype().kind());
        if !matches!(kind, 'f' | 'i' | 'u') {
            return Err(NotValues::Dtype(format!("an array of dtype {}", dtype_name(a))));
        }
        if obj.hasattr("mask").unwrap_or(true) {
            return Err(NotValues::Dtype(
                "a masked array (pass `.filled(value)` to say what the masked entries are)".into(),
            ));
        }
    }
    let iter = obj.try_iter().map_err(|_| NotValues::Type)?;
    let mut out = Vec::new();
    for item in iter {
        let item = item.map_err(NotValues::Py)?;
        out.push(number(&item).ok_or(NotValues::Type)?);
        if out.len() > MAX_JOINTS {
            break;
        }
    }
    Ok(out)
}

/// `f` of the values of a plain (not a subclass: no mask) contiguous 1-D float64 array.
#[inline]
fn plain_f64_slice<T>(obj: &Bound<'_, PyAny>, f: impl FnOnce(&[f64]) -> T) -> Option<T> {
    if !obj.is_exact_instance_of::<PyUntypedArray>() {
        return None;
    }
    let a = obj.cast::<PyArray1<f64>>().ok()?;
    let ro = a.try_readonly().ok()?;
    ro.as_slice().ok().map(f)
}

fn dtype_name(a: &Bound<'_, PyUntypedArray>) -> String {
    a.dtype().str().map_or_else(|_| "?".to_owned(), |s| s.to_string())
}

/// A per-joint parameter: a number (the same for every joint) or `N` numbers.
pub fn param_vec<const N: usize>(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<SVector<f64, N>> {
    if let Some(v) = number(obj) {
        return Ok(SVector::repeat(v));
    }
    match values(obj) {
        Ok(v) if v.len() == N => Ok(SVector::from_column_slice(&v)),
        Ok(v) => Err(errors::parameter(
            name,
            format!(
                "parameter `{name}` has {} values: must be one number or one per joint ({N})",
                count(&v)
            ),
        )),
        Err(NotValues::Ndim(d)) => Err(errors::parameter(
            name,
            format!("parameter `{name}` is a {d}-D array: must be one number or a 1-D array with one value per joint ({N})"),
        )),
        Err(NotValues::Py(e)) => Err(e),
        Err(NotValues::Dtype(what)) => Err(errors::parameter(
            name,
            format!("parameter `{name}` is {what}: must be real numbers (float or integer), one per joint ({N})"),
        )),
        Err(NotValues::Type) => Err(errors::wrong_type(name, "a number or a sequence of numbers", obj)),
    }
}

fn count(v: &[f64]) -> String {
    if v.len() > MAX_JOINTS {
        format!("more than {MAX_JOINTS}")
    } else {
        v.len().to_string()
    }
}

/// A step input: `N` numbers (a plain number only when `N = 1`). The fast path — a
/// contiguous float64 array of the right length — copies two floats without allocating.
#[inline]
pub fn input_vec<const N: usize>(name: &'static str, obj: &Bound<'_, PyAny>) -> PyResult<SVector<f64, N>> {
    if let Some(Some(v)) = plain_f64_slice(obj, |s| (s.len() == N).then(|| SVector::from_column_slice(s))) {
        return Ok(v);
    }
    input_vec_slow(name, obj)
}

#[cold]
fn input_vec_slow<const N: usize>(name: &'static str, obj: &Bound<'_, PyAny>) -> PyResult<SVector<f64, N>> {
    if let Some(v) = number(obj) {
        if N == 1 {
            return Ok(SVector::repeat(v));
        }
        return Err(errors::input(
            name,
            format!("input `{name}` is one number: must have one value per joint ({N})"),
        ));
    }
    match values(obj) {
        Ok(v) if v.len() == N => Ok(SVector::from_column_slice(&v)),
        Ok(v) => Err(errors::input(
            name,
            format!("input `{name}` has {} values: must have one per joint ({N})", count(&v)),
        )),
        Err(NotValues::Ndim(d)) => Err(errors::input(
            name,
            format!("input `{name}` is a {d}-D array: must be 1-D with one value per joint ({N})"),
        )),
        Err(NotValues::Py(e)) => Err(e),
        Err(NotValues::Dtype(what)) => Err(errors::input(
            name,
            format!("input `{name}` is {what}: must be real numbers (float or integer), one per joint ({N})"),
        )),
        Err(NotValues::Type) => Err(errors::wrong_type_input(name, "a sequence of numbers", obj)),
    }
}

/// Two per-joint arrays (a state `(theta, theta_dot)`) returned to Python.
pub type Pair<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>);

/// A per-joint vector out to Python, as a 1-D float64 array.
#[inline]
pub fn array<'py, const N: usize>(py: Python<'py>, v: &SVector<f64, N>) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, v.as_slice())
}

/// The keyword arguments of a call as `(name, value)` pairs.
pub fn kwargs_list<'py>(kwargs: Option<&Bound<'py, PyDict>>) -> PyResult<Vec<(String, Bound<'py, PyAny>)>> {
    let mut out = Vec::new();
    if let Some(kw) = kwargs {
        for (k, v) in kw.iter() {
            out.push((k.extract::<String>()?, v));
        }
    }
    Ok(out)
}
