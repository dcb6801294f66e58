//! `Arm`: any serial arm (from a URDF file or a list of joints) as a Python plant, with the
//! core's rigid-body algorithms (mass matrix, nonlinear effects, inverse and forward dynamics).

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::exceptions::{PyFileNotFoundError, PyOSError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use tlsmc_core::rbd::{ChainSpec, Inertia, JointKind, JointSpec, Placement};
use tlsmc_core::{Arm, ArmOptions, Payload};
use tlsmc_urdf::UrdfError;

use crate::convert::{array, build_joints, dispatch, input_vec, joints_enum, Pair, MAX_JOINTS};
use crate::errors::{self, CoreResult};
use crate::plants::{integrate, plant_methods, PlantMethods};
use crate::signals::PyPulseTrain;

joints_enum!(
    /// An arm with 1 to 7 joints.
    DynArm,
    Arm
);

/// A serial arm on a fixed base: `M(θ)θ̈ + C(θ, θ̇)θ̇ + g(θ) + bθ̇ + Fc·tanh(θ̇/ω_c) + τ_d = sat(τ)`.
#[pyclass(module = "tlsmc._tlsmc", name = "Arm", frozen)]
#[derive(Clone, Debug)]
pub struct PyArm {
    pub inner: DynArm,
    pub names: Vec<String>,
    /// Where the model came from (a file path), for messages and `repr`.
    pub source: String,
}

fn float(d: &Bound<'_, PyDict>, key: &str, where_: &str, default: Option<f64>) -> PyResult<f64> {
    match d.get_item(key)? {
        None => default.ok_or_else(|| errors::parameter(key, format!("{where_}: `{key}` is required"))),
        Some(v) => v
            .extract::<f64>()
            .map_err(|_| errors::parameter(key, format!("{where_}: `{key}` must be a number"))),
    }
}

fn vec3(d: &Bound<'_, PyDict>, key: &str, where_: &str, default: [f64; 3]) -> PyResult<Vector3<f64>> {
    match d.get_item(key)? {
        None => Ok(Vector3::from(default)),
        Some(v) => v
            .extract::<[f64; 3]>()
            .map(Vector3::from)
            .map_err(|_| errors::parameter(key, format!("{where_}: `{key}` must be 3 numbers"))),
    }
}

fn mat3(obj: &Bound<'_, PyAny>, key: &str, where_: &str) -> PyResult<Matrix3<f64>> {
    let rows: [[f64; 3]; 3] = obj
        .extract()
        .map_err(|_| errors::parameter(key, format!("{where_}: `{key}` must be a 3×3 matrix (3 rows of 3 numbers)")))?;
    Ok(Matrix3::from_fn(|i, j| rows[i][j]))
}

/// Mass properties from `mass`, `com` and `inertia` (3×3 about the centre of mass; default 0).
fn inertia(d: &Bound<'_, PyDict>, where_: &str) -> PyResult<Inertia> {
    let inertia = match d.get_item("inertia")? {
        None => Matrix3::zeros(),
        Some(v) => mat3(&v, "inertia", where_)?,
    };
    Ok(Inertia {
        mass: float(d, "mass", where_, Some(0.0))?,
        com: vec3(d, "com", where_, [0.0; 3])?,
        inertia,
    })
}

/// A frame from `xyz` and either `rpy` (URDF's fixed-axis roll, pitch, yaw) or `rotation` (3×3).
fn placement(d: &Bound<'_, PyDict>, where_: &str) -> PyResult<Placement> {
    let xyz = vec3(d, "xyz", where_, [0.0; 3])?;
    match (d.get_item("rpy")?, d.get_item("rotation")?) {
        (Some(_), Some(_)) => Err(errors::parameter("rpy", format!("{where_}: give `rpy` or `rotation`, not both"))),
        (None, Some(r)) => Ok(Placement::new(mat3(&r, "rotation", where_)?, xyz)),
        (rpy, None) => {
            let rpy = match rpy {
                None => [0.0; 3],
                Some(v) => v
                    .extract::<[f64; 3]>()
                    .map_err(|_| errors::parameter("rpy", format!("{where_}: `rpy` must be 3 numbers")))?,
            };
            Ok(Placement::from_xyz_rpy(xyz.into(), rpy))
        }
    }
}

const JOINT_KEYS: &[&str] = &[
    "name", "type", "axis", "xyz", "rpy", "rotation", "mass", "com", "inertia", "damping", "friction", "effort", "lower", "upper",
    "velocity", "armature",
];

fn check_keys(d: &Bound<'_, PyDict>, allowed: &[&str], where_: &str) -> PyResult<()> {
    for k in d.keys() {
        let k: String = k.extract()?;
        if !allowed.contains(&k.as_str()) {
            return Err(errors::parameter(
                &k,
                format!("{where_}: unknown key `{k}` (allowed: {})", allowed.join(", ")),
            ));
        }
    }
    Ok(())
}

fn joint_spec(i: usize, d: &Bound<'_, PyDict>) -> PyResult<JointSpec> {
    let where_ = format!("joints[{i}]");
    check_keys(d, JOINT_KEYS, &where_)?;
    let name = match d.get_item("name")? {
        None => format!("joint{}", i + 1),
        Some(v) => v
            .extract::<String>()
            .map_err(|_| errors::parameter("name", format!("{where_}: `name` must be a string")))?,
    };
    let kind = match d.get_item("type")? {
        None => JointKind::Revolute,
        Some(v) => match v.extract::<String>().as_deref() {
            Ok("revolute" | "continuous") => JointKind::Revolute,
            Ok("prismatic") => JointKind::Prismatic,
            _ => {
                return Err(errors::parameter(
                    "type",
                    format!("{where_}: `type` must be \"revolute\", \"continuous\" or \"prismatic\""),
                ))
            }
        },
    };
    let inf = f64::INFINITY;
    Ok(JointSpec {
        name,
        kind,
        axis: vec3(d, "axis", &where_, [0.0, 0.0, 1.0])?,
        placement: placement(d, &where_)?,
        body: inertia(d, &where_)?,
        damping: float(d, "damping", &where_, Some(0.0))?,
        friction: float(d, "friction", &where_, Some(0.0))?,
        effort: float(d, "effort", &where_, Some(inf))?,
        lower: float(d, "lower", &where_, Some(-inf))?,
        upper: float(d, "upper", &where_, Some(inf))?,
        velocity: float(d, "velocity", &where_, Some(inf))?,
        armature: float(d, "armature", &where_, Some(0.0))?,
    })
}

/// The payload option: `{"mass", "com", "inertia", "t_on"}` in the tip frame.
fn payload(obj: Option<&Bound<'_, PyDict>>) -> PyResult<Option<Payload>> {
    let Some(d) = obj else { return Ok(None) };
    check_keys(d, &["mass", "com", "inertia", "t_on"], "payload")?;
    Ok(Some(Payload {
        inertia: inertia(d, "payload")?,
        t_on: float(d, "t_on", "payload", Some(f64::NEG_INFINITY))?,
    }))
}

fn options_of(gravity: [f64; 3], payload_: Option<&Bound<'_, PyDict>>, coulomb_velocity: f64) -> PyResult<ArmOptions> {
    if gravity.iter().any(|g| !g.is_finite()) {
        return Err(errors::parameter("gravity", "parameter `gravity`: must be 3 finite numbers"));
    }
    Ok(ArmOptions {
        gravity: Vector3::from(gravity),
        payload: payload(payload_)?,
        coulomb_velocity,
    })
}

fn new_arm<const N: usize>(spec: &ChainSpec, options: ArmOptions) -> PyResult<Arm<N>> {
    Arm::<N>::new(spec, options).py()
}

/// A URDF error as Python sees it: `FileNotFoundError`/`OSError` for a file that cannot be
/// read, else a `ParameterError` on `path` whose message names the file, the element and the rule.
fn urdf_error(e: UrdfError) -> PyErr {
    match e {
        UrdfError::Io { ref source, .. } if source.kind() == std::io::ErrorKind::NotFound => PyFileNotFoundError::new_err(e.to_string()),
        UrdfError::Io { .. } => PyOSError::new_err(e.to_string()),
        UrdfError::Invalid { ref rule, .. } => {
            let rule = rule.clone();
            let err = errors::parameter("path", e.to_string());
            Python::attach(|py| {
                let _ = err.value(py).setattr("rule", rule);
            });
            err
        }
        other => errors::parameter("path", other.to_string()),
    }
}

/// Sets each joint's rotor inertia from `armature` (one per moving joint; the rules, finite and
/// ≥ 0, are the core's and name the joint).
fn set_armature(spec: &mut ChainSpec, armature: Option<Vec<f64>>, source: &str) -> PyResult<()> {
    let Some(a) = armature else { return Ok(()) };
    if a.len() != spec.len() {
        return Err(errors::parameter(
            "armature",
            format!(
                "{source}: parameter `armature` has {} values: must have one per moving joint ({})",
                a.len(),
                spec.len()
            ),
        ));
    }
    for (i, (j, v)) in spec.joints.iter_mut().zip(a).enumerate() {
        if !(v.is_finite() && v >= 0.0) {
            return Err(errors::parameter(
                "armature",
                format!("{source}: parameter `armature[{i}]` = {v}: must be finite and ≥ 0 (kg·m²)"),
            ));
        }
        j.armature = v;
    }
    Ok(())
}

fn urdf_arm<const N: usize>(spec: &ChainSpec, source: &str, options: ArmOptions) -> PyResult<Arm<N>> {
    tlsmc_urdf::arm::<N>(spec, source, options).map_err(urdf_error)
}

impl PyArm {
    /// Builds the arm of `spec`; `source` names it in errors.
    pub fn build(spec: &ChainSpec, options: ArmOptions, source: String) -> PyResult<Self> {
        let n = spec.len();
        if !(1..=MAX_JOINTS).contains(&n) {
            return Err(errors::parameter(
                "joints",
                format!("{source}: the chain has {n} moving joints: must be 1 to {MAX_JOINTS}"),
            ));
        }
        // A closure, so that the `?` inside `build_joints!` stops here and the error gets its source.
        let inner = (|| build_joints!(DynArm, n, new_arm(spec, options)))().map_err(|e: PyErr| {
            Python::attach(|py| {
                let msg = format!("{source}: {}", e.value(py));
                let err = PyErr::from_type(e.get_type(py), msg);
                for attr in ["parameter", "joint", "value", "rule"] {
                    if let Ok(v) = e.value(py).getattr(attr) {
                        let _ = err.value(py).setattr(attr, v);
                    }
                }
                err
            })
        })?;
        Ok(Self {
            inner,
            names: spec.joints.iter().map(|j| j.name.clone()).collect(),
            source,
        })
    }
}

fn matrix<'py, const N: usize>(py: Python<'py>, m: &SMatrix<f64, N, N>) -> Bound<'py, PyArray2<f64>> {
    Array2::from_shape_fn((N, N), |(i, j)| m[(i, j)]).into_pyarray(py)
}

fn finite<const N: usize>(name: &str, v: &SVector<f64, N>) -> PyResult<()> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(i) => Err(errors::input(name, format!("input `{name}[{i}]` = {}: must be finite", v[i]))),
        None => Ok(()),
    }
}

/// One per-joint input, checked finite.
fn vin<const N: usize>(name: &'static str, obj: &Bound<'_, PyAny>) -> PyResult<SVector<f64, N>> {
    let v = input_vec::<N>(name, obj)?;
    finite(name, &v)?;
    Ok(v)
}

#[pymethods]
impl PyArm {
    /// An arm from a list of joints, base to tip: each a dict with `name`, `type` ("revolute",
    /// "continuous" or "prismatic"), `axis`, the joint frame in the previous body's frame
    /// (`xyz` and `rpy` or `rotation`), the body it moves in the joint frame (`mass`, `com`,
    /// `inertia` about the centre of mass), and `damping`, `friction`, `effort`, `lower`,
    /// `upper`, `velocity`. `tip` places the payload frame in the last joint's frame.
    #[new]
    #[pyo3(signature = (joints, *, tip = None, gravity = [0.0, 0.0, -9.81], payload = None, coulomb_velocity = 0.01))]
    #[allow(clippy::needless_pass_by_value)] // PyO3 hands arguments over by value
    fn new(
        joints: Vec<Bound<'_, PyDict>>,
        tip: Option<&Bound<'_, PyDict>>,
        gravity: [f64; 3],
        payload: Option<&Bound<'_, PyDict>>,
        coulomb_velocity: f64,
    ) -> PyResult<Self> {
        let joints = joints
            .iter()
            .enumerate()
            .map(|(i, d)| joint_spec(i, d))
            .collect::<PyResult<Vec<_>>>()?;
        let tip = match tip {
            None => Placement::IDENTITY,
            Some(d) => {
                check_keys(d, &["xyz", "rpy", "rotation"], "tip")?;
                placement(d, "tip")?
            }
        };
        let spec = ChainSpec { joints, tip };
        Self::build(&spec, options_of(gravity, payload, coulomb_velocity)?, "Arm".to_owned())
    }

    /// The serial chain of a URDF file from link `base` (default: the root) to link `tip`
    /// (default: the end of the chain when it is unique; a hand with fingers needs it). Joints
    /// off the chain are locked at `locked[name]` (default 0) and their bodies lumped into the
    /// body they hang from. Effort limits become `tau_max`; `<dynamics damping friction>` the
    /// joint friction. `armature` (one per moving joint, kg·m² or kg, ≥ 0) is the rotor inertia a
    /// URDF has no place for, added to the mass matrix's diagonal.
    #[staticmethod]
    #[pyo3(signature = (
        path, *, base = None, tip = None, locked = None, gravity = [0.0, 0.0, -9.81], payload = None,
        coulomb_velocity = 0.01, armature = None
    ))]
    // PyO3 hands arguments over by value.
    #[allow(clippy::too_many_arguments, clippy::needless_pass_by_value)]
    fn from_urdf(
        path: std::path::PathBuf,
        base: Option<String>,
        tip: Option<String>,
        locked: Option<std::collections::BTreeMap<String, f64>>,
        gravity: [f64; 3],
        payload: Option<&Bound<'_, PyDict>>,
        coulomb_velocity: f64,
        armature: Option<Vec<f64>>,
    ) -> PyResult<Self> {
        let options = tlsmc_urdf::Options {
            base,
            tip,
            locked: locked.unwrap_or_default().into_iter().collect(),
            max_joints: Some(MAX_JOINTS),
        };
        let mut spec = tlsmc_urdf::load(&path, &options).map_err(urdf_error)?;
        let source = path.display().to_string();
        set_armature(&mut spec, armature, &source)?;
        let arm_options = options_of(gravity, payload, coulomb_velocity)?;
        let n = spec.len();
        if !(1..=MAX_JOINTS).contains(&n) {
            return Err(errors::parameter(
                "path",
                format!("{source}: the chain has {n} moving joints: must be 1 to {MAX_JOINTS}"),
            ));
        }
        let inner = build_joints!(DynArm, n, urdf_arm(&spec, &source, arm_options))?;
        Ok(Self {
            inner,
            names: spec.joints.iter().map(|j| j.name.clone()).collect(),
            source,
        })
    }

    #[getter]
    fn joints(&self) -> usize {
        self.inner.joints()
    }

    #[getter]
    fn joint_names(&self) -> Vec<String> {
        self.names.clone()
    }

    /// Effort limits from the model (N·m or N); `inf` where it gives none.
    #[getter]
    fn tau_max<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        dispatch!(DynArm, &self.inner, a => array(py, &a.tau_max()))
    }

    /// Rotor inertia per joint (kg·m² or kg) on the mass matrix's diagonal; 0 where none is set.
    #[getter]
    fn armature<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        dispatch!(DynArm, &self.inner, a => array(py, &a.armature()))
    }

    /// Viscous friction per joint from the model.
    #[getter]
    fn damping<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        dispatch!(DynArm, &self.inner, a => array(py, &a.damping()))
    }

    /// Coulomb friction level per joint from the model.
    #[getter]
    fn friction<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        dispatch!(DynArm, &self.inner, a => array(py, &a.friction()))
    }

    /// The joint-space mass matrix `M(θ)` (composite rigid bodies), shape `(joints, joints)`.
    fn mass_matrix<'py>(&self, py: Python<'py>, theta: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        dispatch!(DynArm, &self.inner, a => Ok(matrix(py, &a.mass_matrix(&vin("theta", theta)?))))
    }

    /// Coriolis, centrifugal and gravity torques `C(θ, θ̇)θ̇ + g(θ)` (Pinocchio's `nle`).
    fn nonlinear_effects<'py>(
        &self,
        py: Python<'py>,
        theta: &Bound<'py, PyAny>,
        theta_dot: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        dispatch!(DynArm, &self.inner, a => Ok(array(py, &a.nonlinear_effects(&vin("theta", theta)?, &vin("theta_dot", theta_dot)?))))
    }

    /// A diagonal `M̄` for the time-delay-estimation controllers from the mass matrix at `theta`
    /// (a home pose): `c·diag M(θ)` with `c` the smallest eigenvalue of `M` scaled to a unit
    /// diagonal, so that `‖1 − M⁻¹M̄‖ < 1` there even where the joints are coupled.
    fn nominal_inertia<'py>(&self, py: Python<'py>, theta: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        dispatch!(DynArm, &self.inner, a => Ok(array(py, &a.nominal_inertia(&vin("theta", theta)?))))
    }

    /// Every controller parameter the model sets (docs/model.md §5.4), from the mass matrix at
    /// `theta` (the initial pose): `{"coupling": c, "joint_inertia": diag M(θ), "controller":
    /// {"rltde": {"m_bar": ...}, "mltde": {"m_bar_min": ..., "alpha": ...}, "pppd": {"kv", "kp",
    /// "k_eps"}, "proposed": {"m_bar": ...}}}`; the rules in words are :attr:`MODEL_RULES`.
    fn model_gains<'py>(&self, py: Python<'py>, theta: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyDict>> {
        dispatch!(DynArm, &self.inner, a => {
            let g = a.model_gains(&vin("theta", theta)?).py()?;
            let out = PyDict::new(py);
            out.set_item("coupling", g.coupling)?;
            out.set_item("joint_inertia", array(py, &g.joint_inertia))?;
            let ctrl = PyDict::new(py);
            for &(kind, param, _) in tlsmc_core::arm::MODEL_RULES {
                let key = kind.name().to_lowercase();
                let table = if let Some(t) = ctrl.get_item(&key)? {
                    t.cast_into::<PyDict>()?
                } else {
                    let t = PyDict::new(py);
                    ctrl.set_item(&key, &t)?;
                    t
                };
                if let Some(v) = g.value(kind, param) {
                    table.set_item(param, array(py, &v))?;
                }
            }
            out.set_item("controller", ctrl)?;
            Ok(out)
        })
    }

    /// The model-derived parameters: `(controller, parameter, rule)` per entry, the controller
    /// in lower case as a scenario file's `[controller.NAME]` table names it.
    #[classattr]
    #[allow(non_snake_case)]
    fn MODEL_RULES() -> Vec<(String, &'static str, &'static str)> {
        tlsmc_core::arm::MODEL_RULES
            .iter()
            .map(|&(kind, param, rule)| (kind.name().to_lowercase(), param, rule))
            .collect()
    }

    /// PPPD's PD bandwidth `ω` of the model rules (rad/s).
    #[classattr]
    #[allow(non_snake_case)]
    fn PPPD_OMEGA() -> f64 {
        tlsmc_core::arm::PPPD_OMEGA
    }

    /// The bandwidth `ω_ε` of PPPD's funnel term in the model rules (rad/s).
    #[classattr]
    #[allow(non_snake_case)]
    fn PPPD_OMEGA_EPS() -> f64 {
        tlsmc_core::arm::PPPD_OMEGA_EPS
    }

    /// Position limits `(lower, upper)` from the model (rad or m); `±inf` where it gives none.
    #[getter]
    fn position_limits<'py>(&self, py: Python<'py>) -> (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>) {
        dispatch!(DynArm, &self.inner, a => {
            let (lo, hi) = a.position_limits();
            (array(py, &lo), array(py, &hi))
        })
    }

    /// Velocity limits from the model (rad/s or m/s); `inf` where it gives none.
    #[getter]
    fn velocity_limits<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        dispatch!(DynArm, &self.inner, a => array(py, &a.velocity_limits()))
    }

    /// Gravity torques `g(θ)`.
    fn gravity_torque<'py>(&self, py: Python<'py>, theta: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        dispatch!(DynArm, &self.inner, a => Ok(array(py, &a.gravity_torque(&vin("theta", theta)?))))
    }

    /// `τ = M(θ)θ̈ + C(θ, θ̇)θ̇ + g(θ)` (recursive Newton–Euler; rigid body only, as Pinocchio's `rnea`).
    fn inverse_dynamics<'py>(
        &self,
        py: Python<'py>,
        theta: &Bound<'py, PyAny>,
        theta_dot: &Bound<'py, PyAny>,
        theta_ddot: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        dispatch!(DynArm, &self.inner, a => Ok(array(
            py,
            &a.inverse_dynamics(&vin("theta", theta)?, &vin("theta_dot", theta_dot)?, &vin("theta_ddot", theta_ddot)?)
        )))
    }

    /// `θ̈` under joint torques `tau` (articulated bodies; rigid body only, as Pinocchio's `aba`).
    fn forward_dynamics<'py>(
        &self,
        py: Python<'py>,
        theta: &Bound<'py, PyAny>,
        theta_dot: &Bound<'py, PyAny>,
        tau: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        dispatch!(DynArm, &self.inner, a => Ok(array(
            py,
            &a.forward_dynamics(&vin("theta", theta)?, &vin("theta_dot", theta_dot)?, &vin("tau", tau)?)
        )))
    }

    fn __repr__(&self) -> String {
        format!("Arm({}, joints={})", self.source, self.joints())
    }
}

plant_methods!(
    PyArm,
    "`θ̈` of the plant: friction, the effort limits and the disturbance `tau_d` included\n(payload as at `t = 0`).",
    "`substeps` RK4 steps of length `h` from `t` with `tau` held, as a whole run does between\ntwo samples (the payload switches on when its time comes)."
);

impl PlantMethods for PyArm {
    fn acceleration_of<'py>(
        &self,
        py: Python<'py>,
        theta: &Bound<'py, PyAny>,
        theta_dot: &Bound<'py, PyAny>,
        tau: &Bound<'py, PyAny>,
        tau_d: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        dispatch!(DynArm, &self.inner, a => {
            let d = match tau_d {
                None => SVector::zeros(),
                Some(v) => vin("tau_d", v)?,
            };
            Ok(array(py, &a.acceleration_at(0.0, &vin("theta", theta)?, &vin("theta_dot", theta_dot)?, &vin("tau", tau)?, &d)))
        })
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
        dispatch!(DynArm, &self.inner, a => {
            let dist = match disturbance {
                None => None,
                Some(p) => Some(
                    crate::convert::Pick::pick(&p.inner)
                        .ok_or_else(|| crate::plants::disturbance_mismatch(p.inner.joints(), self.joints()))?,
                ),
            };
            integrate(py, a, theta, theta_dot, tau, t, h, substeps, dist)
        })
    }
}
