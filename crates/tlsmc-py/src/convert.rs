//! Conversions shared by every class: per-joint vectors in and out, the joint-count enums over
//! the core's const-generic types, and keyword parameters for the core's parameter structs (by the core's names).

use nalgebra::SVector;
use numpy::{PyArray1, PyArrayDescrMethods, PyArrayMethods, PyUntypedArray, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{
    PyBool, PyByteArray, PyBytes, PyDict, PyFloat, PyFrozenSet, PyInt, PyList, PyMapping, PyMemoryView, PySet, PyString, PyTuple,
};

use tlsmc_core::controller::{NamedParams, ParamMut, ParamRef};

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

/// "1 joint", "2 joints": for messages and reprs.
pub fn joints_text(n: usize) -> String {
    if n == 1 {
        "1 joint".to_owned()
    } else {
        format!("{n} joints")
    }
}

pub fn bad_joint_count(n: usize) -> PyErr {
    errors::parameter("joints", format!("parameter `joints` = {n}: must be 1 to {MAX_JOINTS}"))
}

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

/// A `joints=` argument: a Python or NumPy integer, not a bool (`joints=True` would build a
/// 1-joint part), a float or a string.
pub fn joint_count(obj: &Bound<'_, PyAny>) -> PyResult<usize> {
    let is_int = obj.is_instance_of::<PyInt>()
        || obj
            .getattr("dtype")
            .and_then(|d| d.getattr("kind"))
            .and_then(|k| k.extract::<String>())
            .is_ok_and(|k| k == "i" || k == "u");
    if obj.is_instance_of::<PyBool>() || !is_int || obj.hasattr("__len__").unwrap_or(true) {
        return Err(errors::wrong_type("joints", "an integer", obj));
    }
    obj.extract::<usize>().map_err(|_| {
        let shown = obj.str().map_or_else(|_| "?".to_owned(), |s| s.to_string());
        errors::parameter("joints", format!("parameter `joints` = {shown}: must be 1 to {MAX_JOINTS}"))
    })
}

/// [`joint_count`] of an optional argument.
pub fn joint_count_opt(obj: Option<&Bound<'_, PyAny>>) -> PyResult<Option<usize>> {
    obj.filter(|o| !o.is_none()).map(joint_count).transpose()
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
