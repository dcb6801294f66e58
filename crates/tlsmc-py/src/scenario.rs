//! Whole runs: `RawScenario` (plant, reference, disturbance, loop, the four controllers'
//! parameters) and the built-in scenarios of docs/model.md §7. A run's `Record` is in record.rs.

use nalgebra::SVector;
use numpy::PyArray1;
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use tlsmc_core::disturbance::PulseTrain;
use tlsmc_core::reference::{Planned, Sinusoid, StartLimits, Trajectory};
use tlsmc_core::scenario::{self as core_scenario, ControllerKind, ControllerSet, Scenario};
use tlsmc_core::sensor::SensorModel;
use tlsmc_core::sim::{Record, SimConfig};
use tlsmc_core::{AnyController, AnyScenario, Arm, Error, JointOne, Plant, State, TwoLink};

use crate::arm::{DynArm, PyArm};
use crate::controllers::{store_in_set, wrap, DynController, PyController};
use crate::convert::{array, dispatch, joints_enum, param_vec, Count, Pick, Real};
use crate::errors::{self, CoreError, CoreResult};
use crate::plants::{PyJointOne, PyTwoLink};
use crate::record::{DynRecord, PyRecord};
use crate::signals::{sensor_model, DynPulseTrain, DynSensor, DynSinusoid, PyPulseTrain, PySensor, PySinusoid, Triple};

/// A scenario of either plant (the plant fixes the joint count).
#[allow(clippy::large_enum_variant)] // one per Python object; never moved in a loop
#[derive(Clone, Debug)]
pub enum DynScenario {
    TwoLink(Scenario<2, TwoLink>),
    JointOne(Scenario<1, JointOne>),
    /// An arm from a model file, with the Python object it was made from (names, source).
    Arm(DynArmScenario, PyArm),
}

/// A scenario whose plant is an [`Arm`] with `N` joints.
pub type ArmScenario<const N: usize> = Scenario<N, Arm<N>>;

joints_enum!(
    /// A scenario of an arm with 1 to 7 joints.
    DynArmScenario,
    ArmScenario
);

macro_rules! on_scenario {
    ($e:expr, $s:ident => $body:expr) => {
        match $e {
            DynScenario::TwoLink($s) => $body,
            DynScenario::JointOne($s) => $body,
            DynScenario::Arm(a, _) => $crate::convert::dispatch!(DynArmScenario, a, $s => $body),
        }
    };
}
pub(crate) use on_scenario;

impl DynScenario {
    /// The core's one enum of any scenario ([`AnyScenario`]), a copy of this one.
    pub fn to_any(&self) -> AnyScenario {
        match self {
            DynScenario::TwoLink(s) => s.clone().into(),
            DynScenario::JointOne(s) => s.clone().into(),
            DynScenario::Arm(a, _) => dispatch!(DynArmScenario, a, s => s.clone().into()),
        }
    }

    /// `s` as the bindings hold it; an arm gets `names` (its joints') and `source`.
    pub fn from_any(s: AnyScenario, names: &[String], source: &str) -> Self {
        let arm = |inner: DynArmScenario, plant: DynArm| {
            let n = inner.joints();
            let names = if names.len() == n {
                names.to_vec()
            } else {
                (1..=n).map(|i| format!("joint{i}")).collect()
            };
            DynScenario::Arm(
                inner,
                PyArm {
                    inner: plant,
                    names,
                    source: source.to_owned(),
                },
            )
        };
        match s {
            AnyScenario::JointOne(s) => DynScenario::JointOne(s),
            AnyScenario::TwoLink(s) => DynScenario::TwoLink(s),
            AnyScenario::Arm1(s) => arm(DynArmScenario::J1(s.clone()), DynArm::J1(s.plant)),
            AnyScenario::Arm2(s) => arm(DynArmScenario::J2(s.clone()), DynArm::J2(s.plant)),
            AnyScenario::Arm3(s) => arm(DynArmScenario::J3(s.clone()), DynArm::J3(s.plant)),
            AnyScenario::Arm4(s) => arm(DynArmScenario::J4(s.clone()), DynArm::J4(s.plant)),
            AnyScenario::Arm5(s) => arm(DynArmScenario::J5(s.clone()), DynArm::J5(s.plant)),
            AnyScenario::Arm6(s) => arm(DynArmScenario::J6(s.clone()), DynArm::J6(s.plant)),
            AnyScenario::Arm7(s) => arm(DynArmScenario::J7(s.clone()), DynArm::J7(s.plant)),
        }
    }
}

/// Applies run overrides to a scenario of any plant ([`crate::overrides::apply_overrides`]).
pub fn apply_dyn(s: &mut DynScenario, kind: Option<ControllerKind>, overrides: &Bound<'_, PyDict>) -> PyResult<Option<Error>> {
    on_scenario!(s, s => crate::overrides::apply_overrides(s, kind, overrides))
}

fn parse_kind(name: &str) -> PyResult<ControllerKind> {
    ControllerKind::parse(name).ok_or_else(|| {
        errors::parameter(
            "controller",
            format!("parameter `controller` = {name:?}: {}", ControllerKind::rule()),
        )
    })
}

/// The Python callback and the first error it (or Ctrl-C) raised during a detached run.
struct Progress<'a> {
    callback: Option<&'a Py<PyAny>>,
    error: Option<PyErr>,
}

impl Progress<'_> {
    /// Called every 1000 samples with the interpreter detached: attaches briefly to check for
    /// Ctrl-C and to call the callback. Returning `false` stops the run.
    fn tick(&mut self, done: usize, total: usize) -> bool {
        Python::attach(|py| {
            let result = py.check_signals().and_then(|()| match self.callback {
                Some(cb) => cb.call1(py, (done, total)).map(drop),
                None => Ok(()),
            });
            match result {
                Ok(()) => true,
                Err(e) => {
                    self.error = Some(e);
                    false
                }
            }
        })
    }
}

fn run_n<const N: usize, P: Plant<N> + Sync>(
    py: Python<'_>,
    s: &Scenario<N, P>,
    kind: ControllerKind,
    callback: Option<&Py<PyAny>>,
) -> PyResult<Record<N>>
where
    Record<N>: Send,
    DynRecord: From<Record<N>>,
{
    let mut progress = Progress { callback, error: None };
    let record = py.detach(|| s.run_with_progress(kind, &mut |done, total| progress.tick(done, total)));
    if let Some(e) = progress.error {
        return Err(e);
    }
    record.map_err(|failed| {
        // The samples recorded before the error go with it, as `err.record`: nothing logged is lost.
        let err: PyErr = CoreError(failed.error).into();
        match PyRecord::new(py, (*failed.record).into())
            .and_then(|partial| Py::new(py, partial))
            .and_then(|r| err.value(py).setattr("record", r))
        {
            Ok(()) => err,
            Err(e) => e,
        }
    })
}

/// The part of a scenario the core runs (`tlsmc.Scenario.raw`): plant, reference, disturbance,
/// sensor, loop timing, and the parameters of all four controllers. Build one, or take a
/// built-in (`builtin("sim1")`, …).
#[pyclass(module = "tlsmc._tlsmc", name = "RawScenario", frozen)]
#[derive(Clone, Debug)]
pub struct PyRawScenario {
    pub inner: DynScenario,
}

/// A scenario's parts that do not depend on the plant's type: [`assemble`] checks them against
/// its joint count.
struct Parts<'a, 'py> {
    name: String,
    reference: &'a PySinusoid,
    /// The start move's limits `(velocity, acceleration, jerk)`, per joint, if it has one.
    start: Option<[Bound<'py, PyAny>; 3]>,
    disturbance: Option<&'a PyPulseTrain>,
    /// `(ts, substeps, duration)`.
    loop_: (f64, u32, f64),
    tau_max: &'a Bound<'py, PyAny>,
    theta0: &'a Bound<'py, PyAny>,
    theta_dot0: Option<&'a Bound<'py, PyAny>>,
    sensor: SensorModel,
    controllers: &'a [Option<PyRef<'py, PyController>>],
}

/// Builds a scenario of `N` joints from `plant` and the already validated `parts`: the one call
/// for every plant type.
fn assemble<const N: usize, P: Plant<N>>(plant: P, parts: Parts<'_, '_>) -> PyResult<Scenario<N, P>>
where
    DynSinusoid: Pick<Sinusoid<N>>,
    DynPulseTrain: Pick<PulseTrain<N>>,
    DynController: Pick<AnyController<N>>,
{
    let Parts {
        name,
        reference,
        start,
        disturbance,
        loop_: (ts, substeps, duration),
        tau_max,
        theta0,
        theta_dot0,
        sensor,
        controllers,
    } = parts;
    let reference = *reference
        .inner
        .pick()
        .ok_or_else(|| mismatch("reference", reference.inner.joints(), N))?;
    let disturbance = match disturbance {
        None => PulseTrain::none(),
        Some(d) => d.inner.pick().ok_or_else(|| mismatch("disturbance", d.inner.joints(), N))?.clone(),
    };
    let tau_max: SVector<f64, N> = param_vec("tau_max", tau_max)?;
    let initial = State::new(
        param_vec("theta0", theta0)?,
        theta_dot0.map_or_else(|| Ok(SVector::zeros()), |v| param_vec("theta_dot0", v))?,
    );
    let config = SimConfig {
        ts,
        substeps,
        duration,
        tau_max,
        initial,
        sensor,
        imperfections: tlsmc_core::sensor::Imperfections::default(),
    };
    config.validate().py()?;
    let reference = match start {
        None => Planned::from(reference),
        Some([v, a, j]) => {
            let limits = StartLimits {
                velocity: param_vec("reference.start.velocity", &v)?,
                acceleration: param_vec("reference.start.acceleration", &a)?,
                jerk: param_vec("reference.start.jerk", &j)?,
            };
            Planned::with_start(reference, &config.initial, limits).py()?
        }
    };
    let mut set = ControllerSet::<N>::default().with_loop(ts, tau_max);
    for c in controllers.iter().flatten() {
        let name = c.inner.kind().name();
        let inner = c.inner.pick().ok_or_else(|| mismatch(name, c.inner.joints(), N))?;
        store_in_set(&mut set, inner);
    }
    Ok(Scenario {
        name,
        plant,
        reference,
        disturbance,
        config,
        controllers: set,
    })
}

/// The `start` mapping's three limits; any other key is refused.
fn start_limits<'py>(d: &Bound<'py, PyDict>) -> PyResult<[Bound<'py, PyAny>; 3]> {
    const KEYS: [&str; 3] = ["velocity", "acceleration", "jerk"];
    for k in d.keys() {
        let k: String = k.extract().unwrap_or_default();
        if !KEYS.contains(&k.as_str()) {
            return Err(errors::parameter(
                "start",
                format!("parameter `start` has key {k:?}: must have exactly velocity, acceleration, jerk"),
            ));
        }
    }
    let get = |k: &str| {
        d.get_item(k)?.ok_or_else(|| {
            errors::parameter(
                "start",
                format!("parameter `start` lacks `{k}`: must have velocity, acceleration, jerk"),
            )
        })
    };
    Ok([get(KEYS[0])?, get(KEYS[1])?, get(KEYS[2])?])
}

fn mismatch(name: &str, got: usize, want: usize) -> PyErr {
    errors::parameter(
        name,
        format!(
            "parameter `{name}` has {}: must match the plant's {want}",
            crate::convert::joints_text(got)
        ),
    )
}

/// Checks a controller object sits in the slot of its own kind.
fn slot<'py>(name: &str, kind: ControllerKind, c: Option<PyRef<'py, PyController>>) -> PyResult<Option<PyRef<'py, PyController>>> {
    match c {
        Some(c) if c.inner.kind() != kind => Err(PyTypeError::new_err(format!(
            "parameter `{name}`: expected a {} controller, got {}",
            kind.name(),
            c.inner.kind().name()
        ))),
        c => Ok(c),
    }
}

fn new_sensor<const N: usize>(c: &SimConfig<N>) -> PyResult<tlsmc_core::sensor::Sensor<N>> {
    tlsmc_core::sensor::Sensor::new(c.sensor, c.ts).py()
}

fn sensor_of(model: SensorModel) -> (Option<f64>, f64) {
    match model {
        SensorModel::Ideal => (None, f64::INFINITY),
        SensorModel::Encoder { quantum, cutoff_hz } => (Some(quantum), cutoff_hz),
    }
}

#[pymethods]
impl PyRawScenario {
    /// Assembles a scenario. The plant fixes the joint count; every other per-joint value must
    /// match it. Controllers not given run with Table 2 parameters at this loop's `ts` and
    /// `tau_max`; a given one runs as built.
    #[new]
    #[pyo3(signature = (
        name, plant, reference, *, theta0, theta_dot0 = None, disturbance = None, ts = Real(1e-3),
        substeps = Count(5), duration, tau_max, quantum = None, cutoff_hz = Real(f64::INFINITY),
        proposed = None, rltde = None, mltde = None, pppd = None, start = None
    ), text_signature = "(name, plant, reference, *, theta0, theta_dot0=None, disturbance=None, ts=0.001, \
        substeps=5, duration, tau_max, quantum=None, cutoff_hz=..., proposed=None, rltde=None, mltde=None, pppd=None, \
        start=None)")]
    #[allow(clippy::too_many_arguments)]
    fn new(
        name: String,
        plant: &Bound<'_, PyAny>,
        reference: &Bound<'_, PySinusoid>,
        theta0: &Bound<'_, PyAny>,
        theta_dot0: Option<&Bound<'_, PyAny>>,
        disturbance: Option<&Bound<'_, PyPulseTrain>>,
        ts: Real,
        substeps: Count,
        duration: Real,
        tau_max: &Bound<'_, PyAny>,
        quantum: Option<Real>,
        cutoff_hz: Real,
        proposed: Option<PyRef<'_, PyController>>,
        rltde: Option<PyRef<'_, PyController>>,
        mltde: Option<PyRef<'_, PyController>>,
        pppd: Option<PyRef<'_, PyController>>,
        start: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        if name.chars().count() > MAX_NAME {
            return Err(errors::parameter(
                "name",
                format!("parameter `name` is too long: at most {MAX_NAME} characters"),
            ));
        }
        // Bools and complex numbers are refused here, not read as 1.0 or their real part.
        let (ts, substeps, duration, cutoff_hz) = (ts.0, substeps.0, duration.0, cutoff_hz.0);
        let sensor = sensor_model(quantum.map(|q| q.0), cutoff_hz)?;
        let controllers = [
            slot("proposed", ControllerKind::Proposed, proposed)?,
            slot("rltde", ControllerKind::Rltde, rltde)?,
            slot("mltde", ControllerKind::Mltde, mltde)?,
            slot("pppd", ControllerKind::Pppd, pppd)?,
        ];
        let parts = Parts {
            name,
            reference: reference.get(),
            start: start.map(start_limits).transpose()?,
            disturbance: disturbance.map(Bound::get),
            loop_: (ts, substeps, duration),
            tau_max,
            theta0,
            theta_dot0,
            sensor,
            controllers: &controllers,
        };
        let inner = if let Ok(p) = plant.cast::<PyTwoLink>() {
            DynScenario::TwoLink(assemble(p.get().inner, parts)?)
        } else if let Ok(p) = plant.cast::<PyJointOne>() {
            DynScenario::JointOne(assemble(p.get().inner, parts)?)
        } else if let Ok(p) = plant.cast::<PyArm>() {
            let p = p.get();
            let inner: DynArmScenario = dispatch!(DynArm, &p.inner, a => assemble(*a, parts)?.into());
            DynScenario::Arm(inner, p.clone())
        } else {
            return Err(errors::wrong_type("plant", "a TwoLink, a JointOne or an Arm", plant));
        };
        Ok(Self { inner })
    }

    /// Runs one controller ("Proposed", "RLTDE", "MLTDE" or "PPPD", any case) through the
    /// scenario in Rust with the interpreter released. `progress(done, total)` is called every
    /// 1000 samples; Ctrl-C stops the run with `KeyboardInterrupt`.
    #[pyo3(signature = (controller, progress = None))]
    fn run(&self, py: Python<'_>, controller: &str, progress: Option<&Bound<'_, PyAny>>) -> PyResult<PyRecord> {
        let kind = parse_kind(controller)?;
        let progress = progress.map(|p| p.clone().unbind());
        let cb = progress.as_ref();
        let inner: DynRecord = on_scenario!(&self.inner, s => run_n(py, s, kind, cb)?.into());
        PyRecord::new(py, inner)
    }

    /// A fresh controller of `kind` with this scenario's parameters.
    fn controller(&self, py: Python<'_>, kind: &str) -> PyResult<Py<PyAny>> {
        let kind = parse_kind(kind)?;
        let inner: DynController = on_scenario!(&self.inner, s => s.controllers.build(kind).py()?.into());
        wrap(py, inner)
    }

    /// A fresh sensor of this scenario (for a loop driven from Python).
    fn sensor(&self) -> PyResult<PySensor> {
        let inner: DynSensor = on_scenario!(&self.inner, s => new_sensor(&s.config)?.into());
        Ok(PySensor { inner })
    }

    #[getter]
    fn name(&self) -> String {
        on_scenario!(&self.inner, s => s.name.clone())
    }

    #[getter]
    fn joints(&self) -> usize {
        match &self.inner {
            DynScenario::TwoLink(_) => 2,
            DynScenario::JointOne(_) => 1,
            DynScenario::Arm(a, _) => a.joints(),
        }
    }

    /// The plant: a `TwoLink`, a `JointOne` or an `Arm`.
    #[getter]
    fn plant(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        Ok(match &self.inner {
            DynScenario::TwoLink(s) => Py::new(py, PyTwoLink { inner: s.plant })?.into_any(),
            DynScenario::JointOne(s) => Py::new(py, PyJointOne { inner: s.plant })?.into_any(),
            DynScenario::Arm(_, p) => Py::new(py, p.clone())?.into_any(),
        })
    }

    /// The sinusoid (after the start move, if there is one: see `start`).
    #[getter]
    fn reference(&self) -> PySinusoid {
        PySinusoid {
            inner: on_scenario!(&self.inner, s => s.reference.trajectory.into()),
        }
    }

    /// The start move before the sinusoid: `None`, or a dict of its limits (`velocity`,
    /// `acceleration`, `jerk`, per joint) and its `duration` (s), when the sinusoid starts.
    #[getter]
    fn start<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        on_scenario!(&self.inner, s => match &s.reference.start {
            None => Ok(None),
            Some(m) => {
                let d = PyDict::new(py);
                d.set_item("velocity", array(py, &m.limits.velocity))?;
                d.set_item("acceleration", array(py, &m.limits.acceleration))?;
                d.set_item("jerk", array(py, &m.limits.jerk))?;
                d.set_item("duration", m.duration())?;
                Ok(Some(d))
            }
        })
    }

    /// `(theta_d, theta_d_dot, theta_d_ddot)` of the whole reference at `t`: the start move,
    /// then the sinusoid from the move's end (what a run's controller is given).
    fn reference_at<'py>(&self, py: Python<'py>, t: Real) -> Triple<'py> {
        on_scenario!(&self.inner, s => {
            let r = s.reference.at(t.0);
            (array(py, &r.theta), array(py, &r.theta_dot), array(py, &r.theta_ddot))
        })
    }

    #[getter]
    fn disturbance(&self) -> PyPulseTrain {
        PyPulseTrain {
            inner: on_scenario!(&self.inner, s => s.disturbance.clone().into()),
        }
    }

    #[getter]
    fn ts(&self) -> f64 {
        on_scenario!(&self.inner, s => s.config.ts)
    }

    #[getter]
    fn substeps(&self) -> u32 {
        on_scenario!(&self.inner, s => s.config.substeps)
    }

    #[getter]
    fn duration(&self) -> f64 {
        on_scenario!(&self.inner, s => s.config.duration)
    }

    /// Number of samples a run records.
    #[getter]
    fn samples(&self) -> usize {
        on_scenario!(&self.inner, s => s.config.samples())
    }

    #[getter]
    fn tau_max<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        on_scenario!(&self.inner, s => array(py, &s.config.tau_max))
    }

    #[getter]
    fn theta0<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        on_scenario!(&self.inner, s => array(py, &s.config.initial.theta))
    }

    #[getter]
    fn theta_dot0<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        on_scenario!(&self.inner, s => array(py, &s.config.initial.theta_dot))
    }

    /// Encoder resolution (rad), `None` for ideal sensors.
    #[getter]
    fn quantum(&self) -> Option<f64> {
        sensor_of(on_scenario!(&self.inner, s => s.config.sensor)).0
    }

    #[getter]
    fn cutoff_hz(&self) -> f64 {
        sensor_of(on_scenario!(&self.inner, s => s.config.sensor)).1
    }

    /// A copy with `overrides` applied: dotted scenario-file keys (`plant.scale.mass`,
    /// `sensor.delay`, … — `SCENARIO_OPTIONS`) or `controller.<name>.<parameter>`. Raises on an
    /// unknown key or a value its rule refuses.
    fn variant(&self, overrides: &Bound<'_, PyDict>) -> PyResult<PyRawScenario> {
        let mut inner = self.inner.clone();
        if let Some(e) = apply_dyn(&mut inner, None, overrides)? {
            return Err(CoreError(e).into());
        }
        Ok(PyRawScenario { inner })
    }

    /// Measurement delay (samples).
    #[getter]
    fn measurement_delay(&self) -> u32 {
        on_scenario!(&self.inner, s => s.config.imperfections.measurement_delay)
    }

    /// Torque (actuation) delay (samples).
    #[getter]
    fn torque_delay(&self) -> u32 {
        on_scenario!(&self.inner, s => s.config.imperfections.torque_delay)
    }

    /// Standard deviation of the position measurement noise (rad).
    #[getter]
    fn noise_theta(&self) -> f64 {
        on_scenario!(&self.inner, s => s.config.imperfections.noise_theta)
    }

    /// Standard deviation of the velocity measurement noise (rad/s).
    #[getter]
    fn noise_theta_dot(&self) -> f64 {
        on_scenario!(&self.inner, s => s.config.imperfections.noise_theta_dot)
    }

    #[getter]
    fn noise_seed(&self) -> u64 {
        on_scenario!(&self.inner, s => s.config.imperfections.noise_seed)
    }

    /// The resolved-scenario file of this scenario (JSON text; docs/bridge.md, "The virtual
    /// target"): every number as the core holds it, which `tlsmc-target --scenario FILE.json`
    /// and `RawScenario.from_json` read back to an equal scenario. `plant_model` is the file's
    /// `plant.model` (default: the plant's kind: `joint-one`, `two-link`, `arm`), `controllers`
    /// the ones it runs (default all four), `source` where it came from.
    #[pyo3(signature = (*, plant_model = None, controllers = None, source = ""))]
    fn to_json(&self, plant_model: Option<String>, controllers: Option<Vec<String>>, source: &str) -> PyResult<String> {
        use tlsmc_rt::scenario::{to_json, Resolved};
        let mut r = Resolved::new(self.inner.to_any(), source);
        if let Some(m) = plant_model {
            r.plant_model = m;
        }
        if let Some(c) = controllers {
            r.controllers = c.iter().map(|n| parse_kind(n)).collect::<PyResult<_>>()?;
        }
        if let DynScenario::Arm(_, arm) = &self.inner {
            r.joint_names.clone_from(&arm.names);
        }
        Ok(to_json(&r).to_string())
    }

    /// Reads a resolved-scenario file's text (`to_json`); `source` names it in errors. Returns
    /// the scenario and what else the file says: `(scenario, {"plant_model", "controllers",
    /// "joint_names", "source"})`.
    #[staticmethod]
    #[pyo3(signature = (text, source = "<json>"))]
    fn from_json<'py>(py: Python<'py>, text: &str, source: &str) -> PyResult<(PyRawScenario, Bound<'py, PyDict>)> {
        let r = tlsmc_rt::scenario::from_json(text, source).map_err(|e| errors::parameter("text", e.to_string()))?;
        let d = PyDict::new(py);
        d.set_item("plant_model", &r.plant_model)?;
        d.set_item("controllers", r.controllers.iter().map(|k| k.name()).collect::<Vec<_>>())?;
        d.set_item("joint_names", &r.joint_names)?;
        d.set_item("source", &r.source)?;
        let inner = DynScenario::from_any(r.scenario, &r.joint_names, &r.source);
        Ok((PyRawScenario { inner }, d))
    }

    /// Two scenarios are equal when the core's are: every number of plant, reference,
    /// disturbance, loop and controllers (an arm's joint names and source do not count).
    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other
            .cast::<PyRawScenario>()
            .is_ok_and(|o| o.get().inner.to_any() == self.inner.to_any())
    }

    fn __repr__(&self) -> String {
        format!(
            "<RawScenario {:?}: {}, {} s>",
            self.name(),
            crate::convert::joints_text(self.joints()),
            self.duration()
        )
    }
}

/// Longest scenario name (characters): names become file-name stems (`MAX_NAME`).
pub const MAX_NAME: usize = 200;

/// The built-in scenarios of docs/model.md §7 the core defines, by the name `builtin` takes.
pub const BUILTIN: &[&str] = &["sim1", "sim2", "experiment", "long-run", "long-run-bounded"];

/// A built-in scenario by name (`BUILTIN`): `sim1`, the 2-DOF arm tracking
/// `[0.6 sin(0.5πt), 0.5 cos(0.5πt)]` from `[0.1, 0.4]`, 10 s; `sim2`, `sim1` with
/// `τ_d2 = 100 N·m` for `6.0 ≤ t < 6.2 s`; `experiment`, the joint-1 target with a 5760 ppr
/// encoder tracking `30° sin(0.3πt)`, 10 s; `long-run`, `experiment` for `duration` s (default
/// 600) with seeded random disturbance pulses; `long-run-bounded`, `long-run` with the proposed
/// controller's gain bounds switched on. `duration` and `seed` apply to the long runs only.
#[pyfunction]
#[pyo3(signature = (name, *, duration = None, seed = 0))]
pub fn builtin(name: &str, duration: Option<f64>, seed: u64) -> PyResult<PyRawScenario> {
    let long = name.starts_with("long-run");
    if !long && (duration.is_some() || seed != 0) {
        return Err(errors::parameter(
            "duration",
            format!("parameters `duration` and `seed` apply only to long-run(-bounded), not {name:?}"),
        ));
    }
    let duration = duration.unwrap_or(600.0);
    let inner = match name {
        "sim1" => DynScenario::TwoLink(core_scenario::sim1()),
        "sim2" => DynScenario::TwoLink(core_scenario::sim2()),
        "experiment" => DynScenario::JointOne(core_scenario::experiment()),
        "long-run" => DynScenario::JointOne(core_scenario::long_run(duration, seed).py()?),
        "long-run-bounded" => DynScenario::JointOne(core_scenario::long_run_bounded(duration, seed).py()?),
        _ => {
            return Err(errors::parameter(
                "name",
                format!("parameter `name` = {name:?}: must be one of {}", BUILTIN.join(", ")),
            ))
        }
    };
    Ok(PyRawScenario { inner })
}
