//! The one reader of run overrides: dotted scenario-file keys (`plant.scale.mass`, `sensor.delay`,
//! … [`SCENARIO_OPTIONS`]) and controller parameters, applied to a core scenario. Behind
//! `run_batch`'s third tuple entry and `RawScenario.variant`.

use std::sync::LazyLock;

use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use tlsmc_core::error::Joint;
use tlsmc_core::scenario::{ControllerKind, ControllerSet, PlantVariation, Scenario, Vary};
use tlsmc_core::sensor::{SensorModel, MAX_DELAY};
use tlsmc_core::{Error, Plant};

use crate::convert::set_param_py;
use crate::errors;

/// The scenario options a run may override, by their dotted scenario-file keys. Any other key
/// is a parameter of the run's controller (`k0_bar`), or `controller.<name>.<parameter>`.
pub const SCENARIO_OPTIONS: &[&str] = &[
    "plant.scale.mass",
    "plant.scale.length",
    "plant.scale.friction",
    "plant.payload.mass",
    "plant.payload.radius",
    "sensor.delay",
    "sensor.noise_theta",
    "sensor.noise_theta_dot",
    "sensor.noise_seed",
    "sensor.quantum",
    "sensor.ppr",
    "sensor.cutoff_hz",
    "actuator.delay",
    "loop.duration",
];

/// A delay's rule in words, from the core's limit (made once: an error's rule is `&'static`).
static DELAY_RULE: LazyLock<&'static str> = LazyLock::new(|| format!("must be an integer number of samples in 0..={MAX_DELAY}").leak());

/// A value the rules refuse: the run becomes a failed row, not an exception.
pub(crate) fn refused(name: &'static str, value: f64, rule: &'static str) -> Error {
    Error::InvalidParameter {
        name,
        joint: Joint(None),
        value,
        rule,
    }
}

fn number(key: &str, v: &Bound<'_, PyAny>) -> PyResult<f64> {
    if v.is_instance_of::<pyo3::types::PyBool>() {
        return Err(errors::wrong_type(key, "a number", v));
    }
    v.extract::<f64>().map_err(|_| errors::wrong_type(key, "a number", v))
}

fn integer(key: &str, v: &Bound<'_, PyAny>) -> PyResult<i128> {
    if v.is_instance_of::<pyo3::types::PyBool>() || !v.is_instance_of::<pyo3::types::PyInt>() {
        return Err(errors::wrong_type(key, "an integer", v));
    }
    v.extract::<i128>()
        .map_err(|_| errors::wrong_type(key, "an integer of at most 64 bits", v))
}

/// Sets controller parameter `name` of `kind`; `false` if `kind` has no such parameter.
fn set_param<const N: usize>(set: &mut ControllerSet<N>, kind: ControllerKind, name: &str, value: &Bound<'_, PyAny>) -> PyResult<bool> {
    match set.param_mut(kind, name) {
        Some(target) => set_param_py(name, target, value).map(|()| true),
        None => Ok(false),
    }
}

fn unknown_key(key: &str, kind: Option<ControllerKind>) -> PyErr {
    let controller = match kind {
        Some(k) => format!("a parameter of {} ({})", k.name(), k.param_names().join(", ")),
        None => "`controller.<name>.<parameter>`".to_owned(),
    };
    errors::parameter(
        "overrides",
        format!(
            "override `{key}`: unknown; must be a scenario option ({}) or {controller}",
            SCENARIO_OPTIONS.join(", ")
        ),
    )
}

/// Applies `overrides` (dotted scenario-file keys, or parameters of `kind`) to `s`.
///
/// Unknown keys and values of the wrong type raise. A value a rule refuses (a negative mass
/// scale, a delay beyond the limit) is returned as the error the run fails with.
pub fn apply_overrides<const N: usize, P: Plant<N> + Vary>(
    s: &mut Scenario<N, P>,
    kind: Option<ControllerKind>,
    overrides: &Bound<'_, PyDict>,
) -> PyResult<Option<Error>> {
    let mut variation = PlantVariation::default();
    let mut varied = false;
    let mut refusal = None;
    for (k, v) in overrides.iter() {
        let key: String = k.extract().map_err(|_| PyTypeError::new_err("override keys must be strings"))?;
        let mut delay = |name: &'static str, v: &Bound<'_, PyAny>| -> PyResult<u32> {
            let d = integer(&key, v)?;
            match u32::try_from(d) {
                Ok(d) if d <= MAX_DELAY => Ok(d),
                _ => {
                    refusal.get_or_insert(refused(name, d as f64, &DELAY_RULE));
                    Ok(0)
                }
            }
        };
        match key.as_str() {
            "plant.scale.mass" => (variation.mass, varied) = (number(&key, &v)?, true),
            "plant.scale.length" => (variation.length, varied) = (number(&key, &v)?, true),
            "plant.scale.friction" => (variation.friction, varied) = (number(&key, &v)?, true),
            "plant.payload.mass" => (variation.payload_mass, varied) = (number(&key, &v)?, true),
            "plant.payload.radius" => (variation.payload_radius, varied) = (number(&key, &v)?, true),
            "sensor.delay" => s.config.imperfections.measurement_delay = delay("sensor.delay", &v)?,
            "actuator.delay" => s.config.imperfections.torque_delay = delay("actuator.delay", &v)?,
            "sensor.noise_theta" => s.config.imperfections.noise_theta = number(&key, &v)?,
            "sensor.noise_theta_dot" => s.config.imperfections.noise_theta_dot = number(&key, &v)?,
            "sensor.noise_seed" => {
                let seed = integer(&key, &v)?;
                s.config.imperfections.noise_seed = u64::try_from(seed).map_err(|_| {
                    errors::parameter(
                        "sensor.noise_seed",
                        format!("override `sensor.noise_seed` = {seed}: must be in 0..=2**64-1"),
                    )
                })?;
            }
            "sensor.quantum" | "sensor.ppr" | "sensor.cutoff_hz" => {
                let x = if key == "sensor.ppr" {
                    // Pulses per revolution: a count (the resolution is 2π over it).
                    let n = integer(&key, &v)?;
                    if !(1..=i128::from(tlsmc_core::sensor::MAX_PPR)).contains(&n) {
                        return Err(errors::parameter(
                            "sensor.ppr",
                            format!(
                                "override `sensor.ppr` = {n}: must be an integer in 1..={}",
                                tlsmc_core::sensor::MAX_PPR
                            ),
                        ));
                    }
                    n as f64
                } else {
                    number(&key, &v)?
                };
                let (quantum, cutoff_hz) = match s.config.sensor {
                    SensorModel::Encoder { quantum, cutoff_hz } => (quantum, cutoff_hz),
                    SensorModel::Ideal => (f64::NAN, f64::INFINITY),
                };
                s.config.sensor = match key.as_str() {
                    "sensor.quantum" => SensorModel::Encoder { quantum: x, cutoff_hz },
                    "sensor.ppr" => SensorModel::Encoder {
                        quantum: 2.0 * core::f64::consts::PI / x,
                        cutoff_hz,
                    },
                    _ if quantum.is_nan() => {
                        return Err(errors::parameter(
                            "sensor.cutoff_hz",
                            "override `sensor.cutoff_hz`: an ideal sensor has no filter; set `sensor.quantum` or `sensor.ppr` too",
                        ))
                    }
                    _ => SensorModel::Encoder { quantum, cutoff_hz: x },
                };
            }
            "loop.duration" => s.config.duration = number(&key, &v)?,
            other => {
                let (target, name) = match other.strip_prefix("controller.").and_then(|r| r.split_once('.')) {
                    Some((c, p)) => (ControllerKind::parse(c).ok_or_else(|| unknown_key(other, kind))?, p),
                    None => (kind.ok_or_else(|| unknown_key(other, kind))?, other),
                };
                if !set_param(&mut s.controllers, target, name, &v)? {
                    return Err(unknown_key(other, Some(target)));
                }
            }
        }
    }
    if varied {
        match s.plant.varied(&variation) {
            Ok(p) => s.plant = p,
            Err(e) => {
                refusal.get_or_insert(e);
            }
        }
    }
    // A rule broken by the overrides fails the run before it starts (with a named error).
    if refusal.is_none() {
        refusal = s.config.validate().err();
    }
    Ok(refusal)
}
