//! The joint-count enums over the core's const-generic types (`joints_enum!`, `Pick`), the
//! macros that dispatch on them (`dispatch!`, `build_joints!`), and reading a joint count.

use pyo3::prelude::*;
use pyo3::types::{PyBool, PyInt};

use super::values::joint_len;
use super::MAX_JOINTS;
use crate::errors;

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
