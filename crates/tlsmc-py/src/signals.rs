//! What goes around a controller in a run: the reference (`Sinusoid`), the disturbance
//! (`PulseTrain`) and the measurement (`Sensor`), each for 1 to 7 joints.

use numpy::PyArray1;
use pyo3::prelude::*;

use tlsmc_core::disturbance::{Disturbance, Pulse, PulseTrain};
use tlsmc_core::reference::{Sinusoid, Trajectory};
use tlsmc_core::sensor::{Sensor, SensorModel};
use tlsmc_core::State;

use crate::convert::{
    array, build_joints, dispatch, infer_joints, input_vec, joint_count, joint_count_opt, joints_enum, param_vec, Pair, Real,
};
use crate::errors::{self, CoreResult};

joints_enum!(DynSinusoid, Sinusoid);
joints_enum!(DynPulseTrain, PulseTrain);
joints_enum!(DynSensor, Sensor);

/// `θ_d,i(t) = amplitude_i · sin(omega_i · t + phase_i) + offset_i`, with exact derivatives.
#[pyclass(module = "tlsmc._tlsmc", name = "Sinusoid", frozen)]
#[derive(Clone, Debug)]
pub struct PySinusoid {
    pub inner: DynSinusoid,
}

fn sinusoid<const N: usize>(
    a: &Bound<'_, PyAny>,
    w: &Bound<'_, PyAny>,
    p: &Bound<'_, PyAny>,
    o: &Bound<'_, PyAny>,
) -> PyResult<Sinusoid<N>> {
    Sinusoid::new(
        param_vec("amplitude", a)?,
        param_vec("omega", w)?,
        param_vec("phase", p)?,
        param_vec("offset", o)?,
    )
    .py()
}

pub(crate) type Triple<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>);

#[pymethods]
impl PySinusoid {
    #[new]
    #[pyo3(signature = (amplitude, omega, phase = None, offset = None, *, joints = None))]
    fn new(
        py: Python<'_>,
        amplitude: &Bound<'_, PyAny>,
        omega: &Bound<'_, PyAny>,
        phase: Option<&Bound<'_, PyAny>>,
        offset: Option<&Bound<'_, PyAny>>,
        joints: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let joints = joint_count_opt(joints)?;
        let zero = 0.0f64.into_pyobject(py)?.into_any();
        let phase = phase.unwrap_or(&zero);
        let offset = offset.unwrap_or(&zero);
        let n = infer_joints(
            joints,
            &[
                ("amplitude", Some(amplitude)),
                ("omega", Some(omega)),
                ("phase", Some(phase)),
                ("offset", Some(offset)),
            ],
            2,
        )?;
        Ok(Self {
            inner: build_joints!(DynSinusoid, n, sinusoid(amplitude, omega, phase, offset))?,
        })
    }

    /// `(theta_d, theta_d_dot, theta_d_ddot)` at time `t`.
    fn at<'py>(&self, py: Python<'py>, t: Real) -> Triple<'py> {
        dispatch!(DynSinusoid, &self.inner, s => {
            let r = s.at(t.0);
            (array(py, &r.theta), array(py, &r.theta_dot), array(py, &r.theta_ddot))
        })
    }

    #[getter]
    fn joints(&self) -> usize {
        self.inner.joints()
    }
    #[getter]
    fn amplitude<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        dispatch!(DynSinusoid, &self.inner, s => array(py, &s.amplitude))
    }
    #[getter]
    fn omega<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        dispatch!(DynSinusoid, &self.inner, s => array(py, &s.omega))
    }
    #[getter]
    fn phase<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        dispatch!(DynSinusoid, &self.inner, s => array(py, &s.phase))
    }
    #[getter]
    fn offset<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        dispatch!(DynSinusoid, &self.inner, s => array(py, &s.offset))
    }

    fn __repr__(&self) -> String {
        dispatch!(DynSinusoid, &self.inner, s => format!(
            "Sinusoid(amplitude={:?}, omega={:?}, phase={:?}, offset={:?})",
            s.amplitude.as_slice(), s.omega.as_slice(), s.phase.as_slice(), s.offset.as_slice()
        ))
    }
}

/// Most pulses a train may hold (a scenario file cannot ask for an unbounded list).
pub const MAX_PULSES: usize = 1_000_000;

/// Rectangular disturbance pulses `(joint, start, width, amplitude)`, summed where they overlap;
/// `joint` is 0-based.
#[pyclass(module = "tlsmc._tlsmc", name = "PulseTrain", frozen)]
#[derive(Clone, Debug)]
pub struct PyPulseTrain {
    pub inner: DynPulseTrain,
}

fn pulse_train<const N: usize>(pulses: &[Pulse]) -> PyResult<PulseTrain<N>> {
    PulseTrain::new(pulses.to_vec()).py()
}

fn poisson<const N: usize>(
    joint: usize,
    rate: f64,
    amplitude: f64,
    width: (f64, f64),
    duration: f64,
    seed: u64,
) -> PyResult<PulseTrain<N>> {
    if joint >= N {
        return Err(errors::parameter(
            "joint",
            format!("parameter `joint` = {joint}: must name an existing joint (0-based, < {N})"),
        ));
    }
    if rate.is_finite() && duration.is_finite() && rate * duration > MAX_PULSES as f64 / 2.0 {
        return Err(errors::parameter(
            "rate",
            format!(
                "parameter `rate` = {rate}: rate × duration must be at most {} pulses",
                MAX_PULSES / 2
            ),
        ));
    }
    PulseTrain::poisson(joint, rate, amplitude, width, duration, seed).py()
}

#[pymethods]
impl PyPulseTrain {
    #[new]
    #[pyo3(signature = (pulses = Vec::new(), *, joints))]
    fn new(pulses: Vec<(usize, f64, f64, f64)>, joints: &Bound<'_, PyAny>) -> PyResult<Self> {
        let joints = joint_count(joints)?;
        if pulses.len() > MAX_PULSES {
            return Err(errors::parameter(
                "pulses",
                format!("parameter `pulses` has {} entries: must be at most {MAX_PULSES}", pulses.len()),
            ));
        }
        let pulses: Vec<Pulse> = pulses
            .into_iter()
            .map(|(joint, start, width, amplitude)| Pulse {
                joint,
                start,
                width,
                amplitude,
            })
            .collect();
        Ok(Self {
            inner: build_joints!(DynPulseTrain, joints, pulse_train(&pulses))?,
        })
    }

    /// Pulses on `joint` arriving as a Poisson process of `rate` (1/s) over `[0, duration)`,
    /// amplitudes uniform in `±amplitude`, widths uniform in `width = (min, max)`.
    #[staticmethod]
    #[pyo3(signature = (*, joint, rate, amplitude, width, duration, seed = 0, joints))]
    fn poisson(
        joint: usize,
        rate: f64,
        amplitude: f64,
        width: (f64, f64),
        duration: f64,
        seed: u64,
        joints: &Bound<'_, PyAny>,
    ) -> PyResult<Self> {
        let joints = joint_count(joints)?;
        Ok(Self {
            inner: build_joints!(DynPulseTrain, joints, poisson(joint, rate, amplitude, width, duration, seed))?,
        })
    }

    /// The disturbance torque at time `t` (N·m per joint).
    fn at<'py>(&self, py: Python<'py>, t: Real) -> Bound<'py, PyArray1<f64>> {
        dispatch!(DynPulseTrain, &self.inner, d => array(py, &d.at(t.0)))
    }

    /// The pulses, sorted by start, as `(joint, start, width, amplitude)`.
    #[getter]
    fn pulses(&self) -> Vec<(usize, f64, f64, f64)> {
        dispatch!(DynPulseTrain, &self.inner, d => d.pulses().iter().map(|p| (p.joint, p.start, p.width, p.amplitude)).collect())
    }

    #[getter]
    fn joints(&self) -> usize {
        self.inner.joints()
    }

    fn __len__(&self) -> usize {
        dispatch!(DynPulseTrain, &self.inner, d => d.pulses().len())
    }

    fn __repr__(&self) -> String {
        format!(
            "<PulseTrain of {} pulses on {}>",
            self.__len__(),
            crate::convert::joints_text(self.joints())
        )
    }
}

/// The measurement model: ideal (`quantum=None`), or an encoder of resolution `quantum` (rad)
/// whose differenced velocity goes through a first-order low-pass at `cutoff_hz`
/// (`inf`: no filter). Keeps the previous sample, like a real loop.
#[pyclass(module = "tlsmc._tlsmc", name = "Sensor")]
#[derive(Clone, Debug)]
pub struct PySensor {
    pub inner: DynSensor,
}

pub fn sensor_model(quantum: Option<f64>, cutoff_hz: f64) -> PyResult<SensorModel> {
    let model = match quantum {
        None => SensorModel::Ideal,
        Some(quantum) => SensorModel::Encoder { quantum, cutoff_hz },
    };
    model.validate().py()?;
    Ok(model)
}

fn sensor<const N: usize>(model: SensorModel, ts: f64) -> PyResult<Sensor<N>> {
    Sensor::new(model, ts).py()
}

fn measure<'py, const N: usize>(
    py: Python<'py>,
    s: &mut Sensor<N>,
    theta: &Bound<'py, PyAny>,
    theta_dot: &Bound<'py, PyAny>,
) -> PyResult<Pair<'py>> {
    let x: State<N> = State::new(input_vec("theta", theta)?, input_vec("theta_dot", theta_dot)?);
    let m = s.measure(&x);
    Ok((array(py, &m.theta), array(py, &m.theta_dot)))
}

fn from_position<'py, const N: usize>(py: Python<'py>, s: &mut Sensor<N>, theta: &Bound<'py, PyAny>) -> PyResult<Pair<'py>> {
    let m = s.from_position(&input_vec("theta", theta)?);
    Ok((array(py, &m.theta), array(py, &m.theta_dot)))
}

impl PySensor {
    pub fn model(&self) -> SensorModel {
        dispatch!(DynSensor, &self.inner, s => s.model())
    }
}

#[pymethods]
impl PySensor {
    #[new]
    #[pyo3(
        signature = (quantum = None, cutoff_hz = Real(f64::INFINITY), *, ts = Real(1e-3), joints),
        text_signature = "(quantum=None, cutoff_hz=..., *, ts=0.001, joints)"
    )]
    fn new(quantum: Option<Real>, cutoff_hz: Real, ts: Real, joints: &Bound<'_, PyAny>) -> PyResult<Self> {
        let joints = joint_count(joints)?;
        let ts = ts.0;
        let model = sensor_model(quantum.map(|q| q.0), cutoff_hz.0)?;
        Ok(Self {
            inner: build_joints!(DynSensor, joints, sensor(model, ts))?,
        })
    }

    /// `(theta, theta_dot)` as the controller sees the true state at this sample.
    fn measure<'py>(&mut self, py: Python<'py>, theta: &Bound<'py, PyAny>, theta_dot: &Bound<'py, PyAny>) -> PyResult<Pair<'py>> {
        dispatch!(DynSensor, &mut self.inner, s => measure(py, s, theta, theta_dot))
    }

    /// `(theta, theta_dot)` from a position an encoder already read (a real-time loop's input):
    /// the velocity is the difference quotient through the low-pass; `theta` is used as given.
    #[pyo3(name = "from_position")]
    fn position<'py>(&mut self, py: Python<'py>, theta: &Bound<'py, PyAny>) -> PyResult<Pair<'py>> {
        dispatch!(DynSensor, &mut self.inner, s => from_position(py, s, theta))
    }

    /// Forgets the previous sample.
    fn reset(&mut self) {
        dispatch!(DynSensor, &mut self.inner, s => s.reset());
    }

    /// The encoder resolution (rad), or `None` for an ideal sensor.
    #[getter]
    fn quantum(&self) -> Option<f64> {
        match self.model() {
            SensorModel::Ideal => None,
            SensorModel::Encoder { quantum, .. } => Some(quantum),
        }
    }

    /// The velocity filter's cut-off (Hz; `inf` for none or an ideal sensor).
    #[getter]
    fn cutoff_hz(&self) -> f64 {
        match self.model() {
            SensorModel::Ideal => f64::INFINITY,
            SensorModel::Encoder { cutoff_hz, .. } => cutoff_hz,
        }
    }

    #[getter]
    fn joints(&self) -> usize {
        self.inner.joints()
    }

    fn __repr__(&self) -> String {
        match self.model() {
            SensorModel::Ideal => format!("Sensor(joints={})", self.joints()),
            SensorModel::Encoder { quantum, cutoff_hz } => {
                format!("Sensor(quantum={quantum}, cutoff_hz={cutoff_hz}, joints={})", self.joints())
            }
        }
    }
}
