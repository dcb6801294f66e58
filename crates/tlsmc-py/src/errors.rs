//! The Python exceptions of `tlsmc._tlsmc` and the one conversion from the core's error to them.
//!
//! Each exception subclasses both `TlsmcError` and the built-in that means the same thing
//! (`ValueError` for a bad value, `ArithmeticError` for a run that blew up), so callers can catch
//! either. PyO3's `create_exception!` takes a single base, so the classes are made with
//! `type(name, bases, namespace)` when the module is first imported.

use pyo3::exceptions::{PyArithmeticError, PyException, PyOSError, PyTimeoutError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyTuple, PyType};

use tlsmc_core::error::Joint;
use tlsmc_core::Error;

/// The exception classes of the module, indexing [`CLASSES`].
#[derive(Clone, Copy)]
enum Class {
    Tlsmc,
    Parameter,
    Input,
    Numerical,
    Diverged,
    #[allow(dead_code)] // raised by the Python scenario reader only
    Scenario,
    Frame,
    Startup,
}

/// One exception class: its name, the built-in it also subclasses (`TlsmcError`: only
/// `Exception`) and its doc.
struct Spec {
    name: &'static str,
    builtin: fn(Python<'_>) -> Bound<'_, PyType>,
    doc: &'static str,
}

/// Every exception class, in the order of [`Class`]: the one table they are made and registered from.
const CLASSES: [Spec; 8] = [
    Spec {
        name: "TlsmcError",
        builtin: |py| py.get_type::<PyException>(),
        doc: "Base class of every error tlsmc raises.",
    },
    Spec {
        name: "ParameterError",
        builtin: |py| py.get_type::<PyValueError>(),
        doc: "A parameter broke its rule (or has the wrong number of joints); the message names it, its value and the rule.",
    },
    Spec {
        name: "InputError",
        builtin: |py| py.get_type::<PyValueError>(),
        doc: "A step was given a non-finite or wrongly sized measurement or reference, or a time before the previous step's.",
    },
    Spec {
        name: "NumericalError",
        builtin: |py| py.get_type::<PyArithmeticError>(),
        doc: "A step's torque or adapted gain came out not finite; the step was refused and the controller kept its state.",
    },
    Spec {
        name: "DivergedError",
        builtin: |py| py.get_type::<PyArithmeticError>(),
        doc: "The simulated plant state left the finite numbers: the closed loop diverged.",
    },
    Spec {
        name: "ScenarioError",
        builtin: |py| py.get_type::<PyValueError>(),
        doc: "A scenario file or table is malformed; the message names the file, the key and the rule.",
    },
    Spec {
        name: "FrameError",
        builtin: |py| py.get_type::<PyValueError>(),
        doc: "Bytes are not a valid wire frame, or values cannot be sent as one; `reason` names the check \
              that failed (length, magic, crc, version, kind, joints, flags, non_finite, padding).",
    },
    Spec {
        name: "StartupError",
        builtin: |py| py.get_type::<PyTimeoutError>(),
        doc: "A controller loop's target sent no valid state frame within the start-up timeout.",
    },
];

static TYPES: [PyOnceLock<Py<PyType>>; CLASSES.len()] = [const { PyOnceLock::new() }; CLASSES.len()];

/// The class `c`.
fn class(py: Python<'_>, c: Class) -> PyResult<Bound<'_, PyType>> {
    class_at(py, c as usize)
}

/// The class of `CLASSES[i]`, made on first use with `type(name, bases, namespace)`.
fn class_at(py: Python<'_>, i: usize) -> PyResult<Bound<'_, PyType>> {
    let spec = &CLASSES[i];
    let ty = TYPES[i].get_or_try_init(py, || {
        let builtin = (spec.builtin)(py);
        let is_base = i == Class::Tlsmc as usize;
        let bases = if is_base {
            PyTuple::new(py, [builtin])?
        } else {
            PyTuple::new(py, [class(py, Class::Tlsmc)?, builtin])?
        };
        let ns = PyDict::new(py);
        ns.set_item("__module__", "tlsmc._tlsmc")?;
        ns.set_item("__doc__", spec.doc)?;
        if is_base {
            // A whole run that stops on an error sets `record` to the samples it recorded before it.
            ns.set_item("record", py.None())?;
        }
        let ty = py.import("builtins")?.getattr("type")?.call1((spec.name, bases, ns))?;
        Ok::<_, PyErr>(ty.cast_into::<PyType>()?.unbind())
    })?;
    Ok(ty.bind(py).clone())
}

/// Adds every exception class to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    for (i, spec) in CLASSES.iter().enumerate() {
        m.add(spec.name, class_at(m.py(), i)?)?;
    }
    Ok(())
}

/// Attributes a caller can read off an exception instead of parsing its message.
#[derive(Default)]
struct Details<'a> {
    parameter: Option<&'a str>,
    joint: Option<usize>,
    value: Option<f64>,
    rule: Option<&'static str>,
    t: Option<f64>,
}

/// Builds an instance of `ty` with `message` and the detail attributes set.
fn raise(ty: PyResult<Bound<'_, PyType>>, message: String, d: &Details<'_>) -> PyErr {
    let build = || -> PyResult<PyErr> {
        let exc = ty?.call1((message,))?;
        exc.setattr("parameter", d.parameter)?;
        exc.setattr("joint", d.joint)?;
        exc.setattr("value", d.value)?;
        exc.setattr("rule", d.rule)?;
        exc.setattr("t", d.t)?;
        Ok(PyErr::from_value(exc))
    };
    build().unwrap_or_else(|e| e)
}

/// The core's error as it crosses into Python. A newtype because the orphan rule forbids
/// `impl From<tlsmc_core::Error> for PyErr` outside both crates; `?` on a core result turns
/// into a `PyErr` through it (see [`CoreResult`]).
#[derive(Debug)]
pub struct CoreError(pub Error);

/// The class a core error is raised as (the one mapping; see the `From` below).
fn class_of(e: &Error) -> Class {
    match e {
        Error::InvalidParameter { .. } | Error::InvalidModel { .. } | Error::JointCount { .. } => Class::Parameter,
        Error::NonFiniteInput { .. } | Error::TimeWentBackwards { .. } => Class::Input,
        Error::NonFiniteOutput { .. } => Class::Numerical,
        Error::Diverged { .. } => Class::Diverged,
        _ => Class::Tlsmc,
    }
}

/// The name of the class a core error is raised as, without building it: a batch's error
/// column costs no Python call per row (and so no pending Ctrl-C can fire inside one and be
/// lost as "Exception ignored").
pub fn class_name(e: &Error) -> &'static str {
    CLASSES[class_of(e) as usize].name
}

impl From<Error> for CoreError {
    fn from(e: Error) -> Self {
        Self(e)
    }
}

impl From<CoreError> for PyErr {
    fn from(CoreError(e): CoreError) -> Self {
        Python::attach(|py| {
            let message = e.to_string();
            let joint = |j: Joint| j.0;
            match e {
                Error::InvalidParameter {
                    name,
                    joint: j,
                    value,
                    rule,
                } => raise(
                    class(py, class_of(&e)),
                    message,
                    &Details {
                        parameter: Some(name),
                        joint: joint(j),
                        value: Some(value),
                        rule: Some(rule),
                        t: None,
                    },
                ),
                Error::NonFiniteInput { name, joint: j, value, t } => raise(
                    class(py, class_of(&e)),
                    message,
                    &Details {
                        parameter: Some(name),
                        joint: joint(j),
                        value: Some(value),
                        rule: Some("must be finite"),
                        t: Some(t),
                    },
                ),
                Error::TimeWentBackwards { t, .. } => raise(
                    class(py, class_of(&e)),
                    message,
                    &Details {
                        parameter: Some("t"),
                        value: Some(t),
                        rule: Some("must be finite and not before the previous step's t"),
                        t: Some(t),
                        ..Details::default()
                    },
                ),
                Error::NonFiniteOutput { name, joint: j, t } | Error::Diverged { name, joint: j, t } => raise(
                    class(py, class_of(&e)),
                    message,
                    &Details {
                        parameter: Some(name),
                        joint: joint(j),
                        t: Some(t),
                        ..Details::default()
                    },
                ),
                Error::InvalidModel {
                    joint: j,
                    name,
                    value,
                    rule,
                } => raise(
                    class(py, class_of(&e)),
                    message,
                    &Details {
                        parameter: Some(name),
                        joint: Some(j),
                        value: Some(value),
                        rule: Some(rule),
                        t: None,
                    },
                ),
                Error::JointCount { .. } => raise(
                    class(py, class_of(&e)),
                    message,
                    &Details {
                        parameter: Some("joints"),
                        ..Details::default()
                    },
                ),
                // The core's enum is non-exhaustive: a variant added later still arrives as a
                // TlsmcError with the core's message.
                _ => raise(class(py, class_of(&e)), message, &Details::default()),
            }
        })
    }
}

/// `.py()?` on a core result: the error converted through [`CoreError`].
pub trait CoreResult<T> {
    fn py(self) -> PyResult<T>;
}

impl<T> CoreResult<T> for Result<T, Error> {
    #[inline]
    fn py(self) -> PyResult<T> {
        self.map_err(|e| CoreError(e).into())
    }
}

/// A bad parameter found by the bindings themselves (a length, a joint count).
pub fn parameter(name: &str, message: impl Into<String>) -> PyErr {
    Python::attach(|py| {
        let d = Details {
            parameter: Some(name),
            ..Details::default()
        };
        raise(class(py, Class::Parameter), message.into(), &d)
    })
}

/// A bad step input found by the bindings themselves (a length).
pub fn input(name: &str, message: impl Into<String>) -> PyErr {
    Python::attach(|py| {
        let d = Details {
            parameter: Some(name),
            ..Details::default()
        };
        raise(class(py, Class::Input), message.into(), &d)
    })
}

/// A value of the wrong Python type for `name`.
pub fn wrong_type(name: &str, expected: &str, got: &Bound<'_, PyAny>) -> PyErr {
    let got = got.get_type().name().map_or_else(|_| "?".to_owned(), |n| n.to_string());
    PyTypeError::new_err(format!("parameter `{name}`: expected {expected}, got {got}"))
}

/// A step input of the wrong Python type.
pub fn wrong_type_input(name: &str, expected: &str, got: &Bound<'_, PyAny>) -> PyErr {
    let got = got.get_type().name().map_or_else(|_| "?".to_owned(), |n| n.to_string());
    PyTypeError::new_err(format!("input `{name}`: expected {expected}, got {got}"))
}

/// A frame that failed a check of the wire codec (or values it cannot encode): a `FrameError`
/// whose `reason` is the check's stable name (the drop counter it lands in) and whose message is
/// the codec's own.
pub fn frame(py: Python<'_>, reason: &'static str, message: String) -> PyErr {
    let err = raise(class(py, Class::Frame), message, &Details::default());
    if let Err(e) = err.value(py).setattr("reason", reason) {
        return e;
    }
    err
}

/// tlsmc-rt's error as it crosses into Python (a newtype for the orphan rule, as [`CoreError`]):
/// an I/O failure is an `OSError` with its errno, a bad option a `ParameterError` naming it, a
/// silent target a `StartupError`, the core's refusals as the core's errors are.
#[derive(Debug)]
pub struct RtError(pub tlsmc_rt::Error);

impl From<RtError> for PyErr {
    fn from(RtError(e): RtError) -> Self {
        let message = e.to_string();
        match e {
            tlsmc_rt::Error::Io { source, .. } => match source.raw_os_error() {
                Some(errno) => PyOSError::new_err((errno, message)),
                None => PyOSError::new_err(message),
            },
            // Python names an option by its keyword; `cli_message` is the same error naming its flag,
            // as the CLIs (the binaries and `tlsmc bridge`/`target`) say it.
            tlsmc_rt::Error::Config { ref option, .. } => {
                let cli = option.flag().map(|_| message);
                with_cli_message(parameter(option.keyword(), e.to_keyword_string()), cli)
            }
            tlsmc_rt::Error::NoState { .. } => Python::attach(|py| raise(class(py, Class::Startup), message, &Details::default())),
            tlsmc_rt::Error::Core(e) => CoreError(e).into(),
            _ => Python::attach(|py| raise(class(py, Class::Tlsmc), message, &Details::default())),
        }
    }
}

/// `err` with `cli_message` (the same error as the CLIs say it, naming the flag) set, if given.
pub fn with_cli_message(err: PyErr, cli: Option<String>) -> PyErr {
    let Some(cli) = cli else { return err };
    Python::attach(|py| match err.value(py).setattr("cli_message", cli) {
        Ok(()) => err,
        Err(set) => set,
    })
}

/// `.py()?` on a tlsmc-rt result.
impl<T> CoreResult<T> for Result<T, tlsmc_rt::Error> {
    #[inline]
    fn py(self) -> PyResult<T> {
        self.map_err(|e| RtError(e).into())
    }
}
