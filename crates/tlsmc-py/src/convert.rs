//! Conversions shared by every class: per-joint vectors in and out, the joint-count enums over
//! the core's const-generic types, and keyword-parameter tables for the core's parameter structs.

use nalgebra::SVector;
use numpy::{PyArray1, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyString};

use crate::errors;

/// The joint counts the Python classes support (7: the Panda and the iiwa; the paper's robot has 6).
pub const MAX_JOINTS: usize = 7;

/// An enum with one variant per supported joint count over a const-generic core type.
macro_rules! joints_enum {
    ($(#[$m:meta])* $name:ident, $core:ident) => {
        $(#[$m])*
        // One value per Python object, never moved in a loop: boxing the seven-joint variant would
        // only add an indirection to every step.
        #[allow(clippy::large_enum_variant)]
        #[derive(Clone, Debug)]
        pub enum $name {
            J1($core<1>),
            J2($core<2>),
            J3($core<3>),
            J4($core<4>),
            J5($core<5>),
            J6($core<6>),
            J7($core<7>),
        }

        impl $name {
            /// The joint count `N` of the value inside.
            pub fn joints(&self) -> usize {
                match self {
                    Self::J1(_) => 1,
                    Self::J2(_) => 2,
                    Self::J3(_) => 3,
                    Self::J4(_) => 4,
                    Self::J5(_) => 5,
                    Self::J6(_) => 6,
                    Self::J7(_) => 7,
                }
            }
        }

        impl From<$core<1>> for $name {
            fn from(x: $core<1>) -> Self { Self::J1(x) }
        }
        impl $crate::convert::Pick<$core<1>> for $name {
            fn pick(&self) -> Option<&$core<1>> { if let Self::J1(x) = self { Some(x) } else { None } }
        }
        impl From<$core<2>> for $name {
            fn from(x: $core<2>) -> Self { Self::J2(x) }
        }
        impl $crate::convert::Pick<$core<2>> for $name {
            fn pick(&self) -> Option<&$core<2>> { if let Self::J2(x) = self { Some(x) } else { None } }
        }
        impl From<$core<3>> for $name {
            fn from(x: $core<3>) -> Self { Self::J3(x) }
        }
        impl $crate::convert::Pick<$core<3>> for $name {
            fn pick(&self) -> Option<&$core<3>> { if let Self::J3(x) = self { Some(x) } else { None } }
        }
        impl From<$core<4>> for $name {
            fn from(x: $core<4>) -> Self { Self::J4(x) }
        }
        impl $crate::convert::Pick<$core<4>> for $name {
            fn pick(&self) -> Option<&$core<4>> { if let Self::J4(x) = self { Some(x) } else { None } }
        }
        impl From<$core<5>> for $name {
            fn from(x: $core<5>) -> Self { Self::J5(x) }
        }
        impl $crate::convert::Pick<$core<5>> for $name {
            fn pick(&self) -> Option<&$core<5>> { if let Self::J5(x) = self { Some(x) } else { None } }
        }
        impl From<$core<6>> for $name {
            fn from(x: $core<6>) -> Self { Self::J6(x) }
        }
        impl $crate::convert::Pick<$core<6>> for $name {
            fn pick(&self) -> Option<&$core<6>> { if let Self::J6(x) = self { Some(x) } else { None } }
        }
        impl From<$core<7>> for $name {
            fn from(x: $core<7>) -> Self { Self::J7(x) }
        }
        impl $crate::convert::Pick<$core<7>> for $name {
            fn pick(&self) -> Option<&$core<7>> { if let Self::J7(x) = self { Some(x) } else { None } }
        }
    };
}

/// The value inside a joint-count enum if it has the joint count of `T`.
pub trait Pick<T> {
    fn pick(&self) -> Option<&T>;
}
pub(crate) use joints_enum;

/// `dispatch!(Enum, value, x => body)`: runs `body` with `x` bound to the inner value, whatever
/// the joint count (the body is monomorphised seven times).
macro_rules! dispatch {
    ($name:ident, $e:expr, $x:ident => $body:expr) => {
        match $e {
            $name::J1($x) => $body,
            $name::J2($x) => $body,
            $name::J3($x) => $body,
            $name::J4($x) => $body,
            $name::J5($x) => $body,
            $name::J6($x) => $body,
            $name::J7($x) => $body,
        }
    };
}
pub(crate) use dispatch;

/// `build_joints!(Enum, n, f(args…))`: calls the generic `f::<N>(args…)` (a `PyResult`) for
/// the runtime joint count `n` and wraps its value in the matching variant.
macro_rules! build_joints {
    ($name:ident, $n:expr, $f:ident ( $($arg:expr),* $(,)? )) => {
        match $n {
            1 => Ok($name::J1($f::<1>($($arg),*)?)),
            2 => Ok($name::J2($f::<2>($($arg),*)?)),
            3 => Ok($name::J3($f::<3>($($arg),*)?)),
            4 => Ok($name::J4($f::<4>($($arg),*)?)),
            5 => Ok($name::J5($f::<5>($($arg),*)?)),
            6 => Ok($name::J6($f::<6>($($arg),*)?)),
            7 => Ok($name::J7($f::<7>($($arg),*)?)),
            n => Err($crate::convert::bad_joint_count(n)),
        }
    };
}
pub(crate) use build_joints;

pub fn bad_joint_count(n: usize) -> PyErr {
    errors::parameter("joints", format!("parameter `joints` = {n}: must be 1 to {MAX_JOINTS}"))
}

/// A Python number that is not a bool (a bool where a number belongs is almost always a typo).
fn number(obj: &Bound<'_, PyAny>) -> Option<f64> {
    if obj.is_instance_of::<PyBool>() {
        return None;
    }
    if obj.is_instance_of::<PyFloat>() || obj.is_instance_of::<PyInt>() {
        return obj.extract::<f64>().ok();
    }
    // NumPy scalars (np.float64 subclasses float; np.int64 and float32 do not).
    if obj.hasattr("__float__").unwrap_or(false) && !obj.hasattr("__len__").unwrap_or(false) {
        return obj.extract::<f64>().ok();
    }
    None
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
    /// Reading it raised.
    Py(PyErr),
}

/// The values of a sequence or 1-D array of numbers, by the fast path for contiguous float64
/// arrays. Stops reading past `MAX_JOINTS + 1` values (the length is wrong by then anyway).
fn values(obj: &Bound<'_, PyAny>) -> Result<Vec<f64>, NotValues> {
    if let Ok(a) = obj.cast::<PyArray1<f64>>() {
        if let Ok(ro) = a.try_readonly() {
            if let Ok(s) = ro.as_slice() {
                return Ok(s.to_vec());
            }
        }
    }
    if obj.is_instance_of::<PyString>() || number(obj).is_some() {
        return Err(NotValues::Type);
    }
    if let Ok(a) = obj.cast::<numpy::PyUntypedArray>() {
        if a.ndim() != 1 {
            return Err(NotValues::Ndim(a.ndim()));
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
    if let Ok(a) = obj.cast::<PyArray1<f64>>() {
        if let Ok(ro) = a.try_readonly() {
            if let Ok(s) = ro.as_slice() {
                if s.len() == N {
                    return Ok(SVector::from_column_slice(s));
                }
            }
        }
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

/// The joint count of a constructor call: `joints=` if given, else the common length of the
/// per-joint arguments, else `default`. Disagreements name both sides.
pub fn infer_joints(joints: Option<usize>, args: &[(&str, Option<&Bound<'_, PyAny>>)], default: usize) -> PyResult<usize> {
    let mut seen: Option<(String, usize)> = joints.map(|n| ("joints".to_owned(), n));
    for (name, obj) in args {
        let Some(obj) = obj else { continue };
        let Some(len) = joint_len(obj) else { continue };
        match &seen {
            None => seen = Some(((*name).to_owned(), len)),
            Some((first, n)) if *n != len => {
                return Err(errors::parameter(
                    name,
                    format!("parameter `{name}` has {len} values but `{first}` says {n} joints: every per-joint value needs one entry per joint"),
                ));
            }
            Some(_) => {}
        }
    }
    match seen {
        None => Ok(default),
        Some((_, n)) if (1..=MAX_JOINTS).contains(&n) => Ok(n),
        Some((name, n)) if name == "joints" => Err(bad_joint_count(n)),
        Some((name, n)) => Err(errors::parameter(
            &name,
            format!("parameter `{name}` has {n} values: one per joint, and there are 1 to {MAX_JOINTS} joints"),
        )),
    }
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
        number(obj).ok_or_else(|| errors::wrong_type(name, "a number", obj))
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

/// A keyword table for a core parameter struct: `apply` sets the named fields from keyword
/// arguments (refusing unknown names), `to_dict` gives them back.
macro_rules! param_table {
    ($module:ident, $ty:ident, $class:literal, [$($field:ident),* $(,)?]) => {
        pub mod $module {
            use super::*;
            use pyo3::types::PyDict;
            use $crate::convert::Param;

            /// Field names in declaration order.
            pub const NAMES: &[&str] = &[$(stringify!($field)),*];

            pub fn apply<const N: usize>(p: &mut $ty<N>, kwargs: &[(String, Bound<'_, PyAny>)]) -> PyResult<()> {
                for (key, value) in kwargs {
                    match key.as_str() {
                        $(stringify!($field) => p.$field = Param::<N>::from_py(stringify!($field), value)?,)*
                        other => return Err($crate::convert::unknown_keyword($class, other, NAMES)),
                    }
                }
                Ok(())
            }

            pub fn to_dict<'py, const N: usize>(py: Python<'py>, p: &$ty<N>) -> PyResult<Bound<'py, PyDict>> {
                let d = PyDict::new(py);
                $(d.set_item(stringify!($field), Param::<N>::to_py(&p.$field, py)?)?;)*
                Ok(d)
            }
        }
    };
}
pub(crate) use param_table;

/// The error for a keyword a class does not take, listing the ones it does.
pub fn unknown_keyword(class: &str, key: &str, names: &[&str]) -> PyErr {
    pyo3::exceptions::PyTypeError::new_err(format!(
        "{class}() got an unexpected keyword argument '{key}'; it takes: {}",
        names.join(", ")
    ))
}
