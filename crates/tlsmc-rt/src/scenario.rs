//! The resolved-scenario file: a scenario as the core holds it (every number, after the Python
//! reader resolved the TOML file, its model file and its rules), written as JSON, so the Rust
//! binaries run the same scenario without a second TOML reader. docs/bridge.md, "The virtual
//! target", says how `--scenario` finds one.
//!
//! `tlsmc export-json FILE|NAME` (Python) writes it; [`from_json`] reads it back into an
//! [`AnyScenario`] equal to the one Python held; [`read`] takes what a `--scenario` flag names.

use std::path::Path;
use std::process::{Command, Stdio};

use nalgebra::{Matrix3, SVector, Vector3};
use serde_json::{json, Map, Value};
use tlsmc_core::any_scenario::{AnyScenario, PlantKind, MAX_ARM_JOINTS};
use tlsmc_core::controller::{ParamMut, ParamRef};
use tlsmc_core::disturbance::{Pulse, PulseTrain};
use tlsmc_core::rbd::{LinkParts, ModelParts, Placement};
use tlsmc_core::reference::{Planned, Sinusoid, StartLimits};
use tlsmc_core::scenario::{self as core_scenario, ControllerKind, ControllerSet, Scenario};
use tlsmc_core::sensor::{Imperfections, SensorModel};
use tlsmc_core::{on_any_scenario, Arm, ArmParts, JointOne, JointOneParams, Plant, SimConfig, State, TwoLink, TwoLinkParams};

use crate::{Error, Result};

/// The `format` entry of every resolved-scenario file.
pub const FORMAT: &str = "tlsmc-resolved-scenario";
/// The layout version this reader reads and the writer writes.
pub const VERSION: u64 = 1;
/// Largest resolved-scenario file read (bytes): a 7-joint arm with a few thousand pulses is
/// far below it.
pub const MAX_JSON_BYTES: u64 = 16 << 20;
/// The core's built-ins a binary builds itself (no Python needed).
pub const CORE_BUILTIN: &[&str] = &["sim1", "sim2", "experiment", "long-run", "long-run-bounded"];
/// `long-run`'s length and seed when named on its own, as `tlsmc.builtin` makes it.
pub const LONG_RUN_DEFAULT: (f64, u64) = (600.0, 0);

/// A scenario as a binary runs it: the core's scenario and what else the file said of it.
#[derive(Clone, Debug, PartialEq)]
pub struct Resolved {
    pub scenario: AnyScenario,
    /// The file's `plant.model`: `joint-one`, `two-link`, `urdf`, `mujoco`, or `arm` for an arm
    /// built in Python. A target refuses `mujoco` (MuJoCo steps that plant, not the core).
    pub plant_model: String,
    /// The arm's joint names, base to tip (empty for the paper's plants).
    pub joint_names: Vec<String>,
    /// The controllers the file runs (`controllers = [...]`), in its order.
    pub controllers: Vec<ControllerKind>,
    /// Where the scenario came from (a path, `<built-in NAME>`).
    pub source: String,
}

impl Resolved {
    /// A scenario with the defaults of a file that says nothing more: its plant's own model
    /// name, no joint names, all four controllers.
    pub fn new(scenario: AnyScenario, source: impl Into<String>) -> Self {
        Self {
            plant_model: scenario.plant_kind().name().to_owned(),
            scenario,
            joint_names: Vec::new(),
            controllers: ControllerKind::ALL.to_vec(),
            source: source.into(),
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Writing.

/// A number: JSON's for a finite one, `"inf"`, `"-inf"` (and `"nan"`, which [`from_json`]
/// refuses) otherwise, as JSON has no infinities.
fn num(v: f64) -> Value {
    if v.is_finite() {
        json!(v)
    } else if v.is_nan() {
        json!("nan")
    } else if v > 0.0 {
        json!("inf")
    } else {
        json!("-inf")
    }
}

fn nums<'a>(v: impl IntoIterator<Item = &'a f64>) -> Value {
    Value::Array(v.into_iter().copied().map(num).collect())
}

/// A 3×3 matrix as 3 rows of 3 numbers.
fn mat3(m: &Matrix3<f64>) -> Value {
    Value::Array((0..3).map(|i| nums(m.row(i).iter())).collect())
}

fn model_json<const N: usize>(m: &ModelParts<N>) -> Value {
    let links: Vec<Value> = m
        .links
        .iter()
        .map(|l| {
            json!({
                "rows": mat3(&l.rows),
                "origin": nums(l.origin.iter()),
                "prismatic": l.prismatic,
                "mass": num(l.mass),
                "first_moment": nums(l.first_moment.iter()),
                "inertia": mat3(&l.inertia),
                "armature": num(l.armature),
            })
        })
        .collect();
    json!({
        "links": links,
        "gravity": nums(m.gravity.iter()),
        "tip": {"rotation": mat3(&m.tip.rotation), "translation": nums(m.tip.translation.iter())},
    })
}

/// The plant's numbers (the `plant` table without `model`).
trait PlantJson<const N: usize>: Plant<N> + Sized {
    const KIND: PlantKind;
    fn to_json(&self) -> Map<String, Value>;
    fn from_json(d: &Doc<'_>) -> Result<Self>;
}

impl PlantJson<1> for JointOne {
    const KIND: PlantKind = PlantKind::JointOne;
    fn to_json(&self) -> Map<String, Value> {
        let p = self.params();
        obj(json!({"j": num(p.j), "b": num(p.b), "fc": num(p.fc), "omega_c": num(p.omega_c)}))
    }
    fn from_json(d: &Doc<'_>) -> Result<Self> {
        d.known(&["model", "kind", "j", "b", "fc", "omega_c"])?;
        let p = JointOneParams {
            j: d.num("j")?,
            b: d.num("b")?,
            fc: d.num("fc")?,
            omega_c: d.num("omega_c")?,
        };
        JointOne::new(p).map_err(|e| d.core(e))
    }
}

impl PlantJson<2> for TwoLink {
    const KIND: PlantKind = PlantKind::TwoLink;
    fn to_json(&self) -> Map<String, Value> {
        let p = self.params();
        obj(json!({
            "l1": num(p.l1), "l2": num(p.l2), "m1": num(p.m1), "m2": num(p.m2),
            "a1": num(p.a1), "a2": num(p.a2), "g": num(p.g),
        }))
    }
    fn from_json(d: &Doc<'_>) -> Result<Self> {
        d.known(&["model", "kind", "l1", "l2", "m1", "m2", "a1", "a2", "g"])?;
        let p = TwoLinkParams {
            l1: d.num("l1")?,
            l2: d.num("l2")?,
            m1: d.num("m1")?,
            m2: d.num("m2")?,
            a1: d.num("a1")?,
            a2: d.num("a2")?,
            g: d.num("g")?,
        };
        TwoLink::new(p).map_err(|e| d.core(e))
    }
}

impl<const N: usize> PlantJson<N> for Arm<N> {
    const KIND: PlantKind = PlantKind::Arm;
    fn to_json(&self) -> Map<String, Value> {
        let p = self.parts();
        let mut m = obj(model_json(&p.model));
        m.insert(
            "loaded".into(),
            match &p.loaded {
                None => Value::Null,
                Some((loaded, t_on)) => {
                    let mut l = obj(model_json(loaded));
                    l.insert("t_on".into(), num(*t_on));
                    Value::Object(l)
                }
            },
        );
        for (k, v) in [
            ("damping", &p.damping),
            ("friction", &p.friction),
            ("effort", &p.tau_max),
            ("lower", &p.lower),
            ("upper", &p.upper),
            ("velocity", &p.velocity),
        ] {
            m.insert(k.into(), nums(v.iter()));
        }
        m.insert("coulomb_velocity".into(), num(p.coulomb_velocity));
        m
    }
    fn from_json(d: &Doc<'_>) -> Result<Self> {
        d.known(&[
            "model",
            "kind",
            "links",
            "gravity",
            "tip",
            "loaded",
            "damping",
            "friction",
            "effort",
            "lower",
            "upper",
            "velocity",
            "coulomb_velocity",
        ])?;
        let loaded = if d.get("loaded")?.is_null() {
            None
        } else {
            let l = d.child("loaded")?;
            l.known(&["links", "gravity", "tip", "t_on"])?;
            Some((read_model(&l)?, l.num("t_on")?))
        };
        let p = ArmParts {
            model: read_model(d)?,
            loaded,
            damping: d.vec("damping")?,
            friction: d.vec("friction")?,
            tau_max: d.vec("effort")?,
            lower: d.vec("lower")?,
            upper: d.vec("upper")?,
            velocity: d.vec("velocity")?,
            coulomb_velocity: d.num("coulomb_velocity")?,
        };
        Arm::from_parts(&p).map_err(|e| d.core(e))
    }
}

fn obj(v: Value) -> Map<String, Value> {
    match v {
        Value::Object(m) => m,
        _ => Map::new(),
    }
}

fn controllers_json<const N: usize>(set: &ControllerSet<N>) -> Value {
    let mut out = Map::new();
    for kind in ControllerKind::ALL {
        let mut t = Map::new();
        for &name in kind.param_names() {
            let v = match set.param(kind, name) {
                Some(ParamRef::Real(v)) => num(v),
                Some(ParamRef::Count(v)) => json!(v),
                Some(ParamRef::PerJoint(v) | ParamRef::Optional(Some(v))) => nums(v.iter()),
                Some(ParamRef::Optional(None)) | None => Value::Null,
            };
            t.insert(name.into(), v);
        }
        out.insert(kind.name().to_ascii_lowercase(), Value::Object(t));
    }
    Value::Object(out)
}

fn scenario_json<const N: usize, P: PlantJson<N>>(s: &Scenario<N, P>, r: &Resolved) -> Value {
    let c = &s.config;
    let mut plant = s.plant.to_json();
    plant.insert("kind".into(), json!(P::KIND.name()));
    plant.insert("model".into(), json!(r.plant_model));
    let sensor = match c.sensor {
        SensorModel::Ideal => json!({"model": "ideal"}),
        SensorModel::Encoder { quantum, cutoff_hz } => {
            json!({"model": "encoder", "quantum": num(quantum), "cutoff_hz": num(cutoff_hz)})
        }
    };
    let mut sensor = obj(sensor);
    let imp = &c.imperfections;
    sensor.insert("delay".into(), json!(imp.measurement_delay));
    sensor.insert("noise_theta".into(), num(imp.noise_theta));
    sensor.insert("noise_theta_dot".into(), num(imp.noise_theta_dot));
    sensor.insert("noise_seed".into(), json!(imp.noise_seed));
    let tr = &s.reference.trajectory;
    let start = match &s.reference.start {
        None => Value::Null,
        Some(m) => json!({
            "velocity": nums(m.limits.velocity.iter()),
            "acceleration": nums(m.limits.acceleration.iter()),
            "jerk": nums(m.limits.jerk.iter()),
        }),
    };
    let pulses: Vec<Value> = s
        .disturbance
        .pulses()
        .iter()
        .map(|p| json!({"joint": p.joint, "start": num(p.start), "width": num(p.width), "amplitude": num(p.amplitude)}))
        .collect();
    json!({
        "format": FORMAT,
        "version": VERSION,
        "name": s.name,
        "source": r.source,
        "controllers": r.controllers.iter().map(|k| k.name()).collect::<Vec<_>>(),
        "joint_names": r.joint_names,
        "plant": plant,
        "loop": {"ts": num(c.ts), "substeps": c.substeps, "duration": num(c.duration), "tau_max": nums(c.tau_max.iter())},
        "initial": {"theta": nums(c.initial.theta.iter()), "theta_dot": nums(c.initial.theta_dot.iter())},
        "reference": {
            "amplitude": nums(tr.amplitude.iter()),
            "omega": nums(tr.omega.iter()),
            "phase": nums(tr.phase.iter()),
            "offset": nums(tr.offset.iter()),
            "start": start,
        },
        "sensor": sensor,
        "actuator": {"delay": imp.torque_delay},
        "disturbance": {"pulses": pulses},
        "controller": controllers_json(&s.controllers),
    })
}

/// The resolved-scenario file of `r` (its layout: docs/bridge.md).
pub fn to_json(r: &Resolved) -> Value {
    on_any_scenario!(&r.scenario, s => scenario_json(s, r))
}

// ---------------------------------------------------------------------------------------------
// Reading.

/// A JSON object being read, with its dotted path and the file's name for errors.
struct Doc<'a> {
    v: &'a Map<String, Value>,
    path: String,
    source: &'a str,
}

impl<'a> Doc<'a> {
    fn key(&self, k: &str) -> String {
        if self.path.is_empty() {
            k.to_owned()
        } else {
            format!("{}.{k}", self.path)
        }
    }

    /// An error about key `k` of this object.
    fn fail(&self, k: &str, rule: impl Into<String>) -> Error {
        Error::usage(format!("{}: key `{}`", self.source, self.key(k)), rule)
    }

    /// A core refusal of what this object built, named by the file and this object's path.
    fn core(&self, e: tlsmc_core::Error) -> Error {
        Error::usage(format!("{}: `{}`", self.source, self.path), e.to_string())
    }

    fn known(&self, allowed: &[&str]) -> Result<()> {
        match self.v.keys().find(|k| !allowed.contains(&k.as_str())) {
            Some(k) => Err(self.fail(k, format!("is not a key of this table (known: {})", allowed.join(", ")))),
            None => Ok(()),
        }
    }

    fn get(&self, k: &str) -> Result<&'a Value> {
        self.v.get(k).ok_or_else(|| self.fail(k, "is missing"))
    }

    fn child(&self, k: &str) -> Result<Doc<'a>> {
        match self.get(k)? {
            Value::Object(v) => Ok(Doc {
                v,
                path: self.key(k),
                source: self.source,
            }),
            _ => Err(self.fail(k, "must be a table")),
        }
    }

    fn to_num(&self, k: &str, v: &Value) -> Result<f64> {
        match v {
            Value::Number(n) => n.as_f64().ok_or_else(|| self.fail(k, "must be a number")),
            Value::String(s) if s == "inf" => Ok(f64::INFINITY),
            Value::String(s) if s == "-inf" => Ok(f64::NEG_INFINITY),
            _ => Err(self.fail(k, "must be a number (or \"inf\", \"-inf\")")),
        }
    }

    fn num(&self, k: &str) -> Result<f64> {
        self.to_num(k, self.get(k)?)
    }

    fn uint(&self, k: &str, max: u64) -> Result<u64> {
        match self.get(k)?.as_u64() {
            Some(n) if n <= max => Ok(n),
            _ => Err(self.fail(k, format!("must be an integer in 0..={max}"))),
        }
    }

    fn text(&self, k: &str) -> Result<&'a str> {
        self.get(k)?.as_str().ok_or_else(|| self.fail(k, "must be a string"))
    }

    fn list(&self, k: &str) -> Result<&'a Vec<Value>> {
        self.get(k)?.as_array().ok_or_else(|| self.fail(k, "must be a list"))
    }

    fn nums_of(&self, k: &str, v: &Value, len: usize) -> Result<Vec<f64>> {
        match v.as_array() {
            Some(a) if a.len() == len => a.iter().map(|x| self.to_num(k, x)).collect(),
            _ => Err(self.fail(k, format!("must be a list of {len} numbers"))),
        }
    }

    fn vec<const N: usize>(&self, k: &str) -> Result<SVector<f64, N>> {
        Ok(SVector::from_column_slice(&self.nums_of(k, self.get(k)?, N)?))
    }

    fn vec3(&self, k: &str) -> Result<Vector3<f64>> {
        self.vec::<3>(k)
    }

    fn mat3(&self, k: &str) -> Result<Matrix3<f64>> {
        let rows = match self.get(k)?.as_array() {
            Some(a) if a.len() == 3 => a,
            _ => return Err(self.fail(k, "must be a 3×3 matrix (3 rows of 3 numbers)")),
        };
        let mut m = Matrix3::zeros();
        for (i, row) in rows.iter().enumerate() {
            let r = self.nums_of(k, row, 3)?;
            for (j, v) in r.into_iter().enumerate() {
                m[(i, j)] = v;
            }
        }
        Ok(m)
    }
}

fn read_model<const N: usize>(d: &Doc<'_>) -> Result<ModelParts<N>> {
    let links = d.list("links")?;
    if links.len() != N {
        return Err(d.fail("links", format!("has {} entries: must have one per joint ({N})", links.len())));
    }
    let mut out = [LinkParts {
        rows: Matrix3::identity(),
        origin: Vector3::zeros(),
        prismatic: false,
        mass: 0.0,
        first_moment: Vector3::zeros(),
        inertia: Matrix3::zeros(),
        armature: 0.0,
    }; N];
    for (i, l) in links.iter().enumerate() {
        let Value::Object(v) = l else {
            return Err(d.fail(&format!("links[{i}]"), "must be a table"));
        };
        let l = Doc {
            v,
            path: d.key(&format!("links[{i}]")),
            source: d.source,
        };
        l.known(&["rows", "origin", "prismatic", "mass", "first_moment", "inertia", "armature"])?;
        out[i] = LinkParts {
            rows: l.mat3("rows")?,
            origin: l.vec3("origin")?,
            prismatic: l
                .get("prismatic")?
                .as_bool()
                .ok_or_else(|| l.fail("prismatic", "must be true or false"))?,
            mass: l.num("mass")?,
            first_moment: l.vec3("first_moment")?,
            inertia: l.mat3("inertia")?,
            // Optional: a file written before rotor inertia was carried has none.
            armature: if l.v.contains_key("armature") { l.num("armature")? } else { 0.0 },
        };
    }
    let tip = d.child("tip")?;
    tip.known(&["rotation", "translation"])?;
    Ok(ModelParts {
        links: out,
        gravity: d.vec3("gravity")?,
        tip: Placement::new(tip.mat3("rotation")?, tip.vec3("translation")?),
    })
}

fn read_controllers<const N: usize>(d: &Doc<'_>, ts: f64, tau_max: SVector<f64, N>) -> Result<ControllerSet<N>> {
    let lower = ControllerKind::ALL.map(|k| k.name().to_ascii_lowercase());
    d.known(&lower.each_ref().map(String::as_str))?;
    let mut set = ControllerSet::<N>::default().with_loop(ts, tau_max);
    for (kind, key) in ControllerKind::ALL.into_iter().zip(&lower) {
        let t = d.child(key)?;
        t.known(kind.param_names())?;
        for &name in kind.param_names() {
            let v = t.get(name)?;
            let Some(slot) = set.param_mut(kind, name) else {
                continue;
            };
            match slot {
                ParamMut::Real(x) => *x = t.to_num(name, v)?,
                ParamMut::Count(x) => {
                    *x = v
                        .as_u64()
                        .and_then(|n| u32::try_from(n).ok())
                        .ok_or_else(|| t.fail(name, "must be an integer in 0..=4294967295"))?;
                }
                ParamMut::PerJoint(x) => *x = SVector::from_column_slice(&t.nums_of(name, v, N)?),
                ParamMut::Optional(x) => {
                    *x = match v {
                        Value::Null => None,
                        v => Some(SVector::from_column_slice(&t.nums_of(name, v, N)?)),
                    };
                }
            }
        }
        // Each as it would run: a value its controller refuses is named here, not at the run.
        set.build(kind).map_err(|e| t.core(e))?;
    }
    Ok(set)
}

/// The scenario of plant `plant` from the file's other tables.
fn read_scenario<const N: usize, P: PlantJson<N>>(d: &Doc<'_>, plant: P) -> Result<Scenario<N, P>> {
    let lp = d.child("loop")?;
    lp.known(&["ts", "substeps", "duration", "tau_max"])?;
    let ts = lp.num("ts")?;
    let tau_max = lp.vec::<N>("tau_max")?;
    let init = d.child("initial")?;
    init.known(&["theta", "theta_dot"])?;
    let sensor_t = d.child("sensor")?;
    let mut keys = vec!["model", "delay", "noise_theta", "noise_theta_dot", "noise_seed"];
    let sensor = match sensor_t.text("model")? {
        "ideal" => SensorModel::Ideal,
        "encoder" => {
            keys.extend(["quantum", "cutoff_hz"]);
            SensorModel::Encoder {
                quantum: sensor_t.num("quantum")?,
                cutoff_hz: sensor_t.num("cutoff_hz")?,
            }
        }
        _ => return Err(sensor_t.fail("model", "must be \"ideal\" or \"encoder\"")),
    };
    sensor_t.known(&keys)?;
    let act = d.child("actuator")?;
    act.known(&["delay"])?;
    let max_delay = u64::from(u32::MAX);
    let imperfections = Imperfections {
        measurement_delay: sensor_t.uint("delay", max_delay)? as u32,
        torque_delay: act.uint("delay", max_delay)? as u32,
        noise_theta: sensor_t.num("noise_theta")?,
        noise_theta_dot: sensor_t.num("noise_theta_dot")?,
        noise_seed: sensor_t.uint("noise_seed", u64::MAX)?,
    };
    let config = SimConfig {
        ts,
        substeps: lp.uint("substeps", u64::from(u32::MAX))? as u32,
        duration: lp.num("duration")?,
        tau_max,
        initial: State::new(init.vec("theta")?, init.vec("theta_dot")?),
        sensor,
        imperfections,
    };
    config.validate().map_err(|e| d.core(e))?;
    let rt = d.child("reference")?;
    rt.known(&["amplitude", "omega", "phase", "offset", "start"])?;
    let trajectory = Sinusoid::new(rt.vec("amplitude")?, rt.vec("omega")?, rt.vec("phase")?, rt.vec("offset")?).map_err(|e| rt.core(e))?;
    let reference = if rt.get("start")?.is_null() {
        Planned::from(trajectory)
    } else {
        let st = rt.child("start")?;
        st.known(&["velocity", "acceleration", "jerk"])?;
        let limits = StartLimits {
            velocity: st.vec("velocity")?,
            acceleration: st.vec("acceleration")?,
            jerk: st.vec("jerk")?,
        };
        Planned::with_start(trajectory, &config.initial, limits).map_err(|e| st.core(e))?
    };
    let dt = d.child("disturbance")?;
    dt.known(&["pulses"])?;
    let mut pulses = Vec::new();
    for (i, p) in dt.list("pulses")?.iter().enumerate() {
        let Value::Object(v) = p else {
            return Err(dt.fail(&format!("pulses[{i}]"), "must be a table"));
        };
        let p = Doc {
            v,
            path: dt.key(&format!("pulses[{i}]")),
            source: d.source,
        };
        p.known(&["joint", "start", "width", "amplitude"])?;
        pulses.push(Pulse {
            joint: p.uint("joint", N as u64 - 1)? as usize,
            start: p.num("start")?,
            width: p.num("width")?,
            amplitude: p.num("amplitude")?,
        });
    }
    let disturbance = PulseTrain::new(pulses).map_err(|e| dt.core(e))?;
    let controllers = read_controllers(&d.child("controller")?, ts, tau_max)?;
    Ok(Scenario {
        name: d.text("name")?.to_owned(),
        plant,
        reference,
        disturbance,
        config,
        controllers,
    })
}

fn read_plant<const N: usize, P: PlantJson<N>>(d: &Doc<'_>) -> Result<Scenario<N, P>>
where
    AnyScenario: From<Scenario<N, P>>,
{
    let plant = P::from_json(&d.child("plant")?)?;
    read_scenario(d, plant)
}

/// Reads a resolved-scenario file's text; `source` names it in errors (`"panda.json"`). Every
/// key is checked (an unknown one is refused), and every value as the core checks it when the
/// scenario is built in Python.
pub fn from_json(text: &str, source: &str) -> Result<Resolved> {
    let value: Value =
        serde_json::from_str(text).map_err(|e| Error::usage(source.to_owned(), format!("not a resolved-scenario file (JSON): {e}")))?;
    let Value::Object(v) = &value else {
        return Err(Error::usage(
            source.to_owned(),
            "not a resolved-scenario file: must be a JSON object",
        ));
    };
    let d = Doc {
        v,
        path: String::new(),
        source,
    };
    d.known(&[
        "format",
        "version",
        "name",
        "source",
        "controllers",
        "joint_names",
        "plant",
        "loop",
        "initial",
        "reference",
        "sensor",
        "actuator",
        "disturbance",
        "controller",
    ])?;
    if d.text("format")? != FORMAT {
        return Err(d.fail("format", format!("must be {FORMAT:?}")));
    }
    if d.get("version")?.as_u64() != Some(VERSION) {
        return Err(d.fail(
            "version",
            format!("must be {VERSION} (this reader's; write the file again with this tlsmc)"),
        ));
    }
    let plant_t = d.child("plant")?;
    let plant_model = plant_t.text("model")?.to_owned();
    let scenario: AnyScenario = match plant_t.text("kind")? {
        "joint-one" => read_plant::<1, JointOne>(&d)?.into(),
        "two-link" => read_plant::<2, TwoLink>(&d)?.into(),
        "arm" => match plant_t.list("links")?.len() {
            1 => read_plant::<1, Arm<1>>(&d)?.into(),
            2 => read_plant::<2, Arm<2>>(&d)?.into(),
            3 => read_plant::<3, Arm<3>>(&d)?.into(),
            4 => read_plant::<4, Arm<4>>(&d)?.into(),
            5 => read_plant::<5, Arm<5>>(&d)?.into(),
            6 => read_plant::<6, Arm<6>>(&d)?.into(),
            7 => read_plant::<7, Arm<7>>(&d)?.into(),
            n => return Err(plant_t.fail("links", format!("has {n} joints: must have 1 to {MAX_ARM_JOINTS}"))),
        },
        _ => return Err(plant_t.fail("kind", "must be \"joint-one\", \"two-link\" or \"arm\"")),
    };
    let controllers = d
        .list("controllers")?
        .iter()
        .map(|c| c.as_str().and_then(ControllerKind::parse))
        .collect::<Option<Vec<_>>>()
        .filter(|c| !c.is_empty())
        .ok_or_else(|| d.fail("controllers", format!("must be a non-empty list: each {}", ControllerKind::rule())))?;
    let names = d.list("joint_names")?;
    let joint_names = names
        .iter()
        .map(|n| n.as_str().map(str::to_owned))
        .collect::<Option<Vec<_>>>()
        .filter(|n| n.is_empty() || n.len() == scenario.joints())
        .ok_or_else(|| d.fail("joint_names", "must be a list of strings, one per joint (or empty)"))?;
    Ok(Resolved {
        scenario,
        plant_model,
        joint_names,
        controllers,
        source: d.text("source")?.to_owned(),
    })
}

/// A core built-in by name (`sim1`, `experiment`, …: [`CORE_BUILTIN`]), `None` for any other name.
pub fn core_builtin(name: &str) -> Option<Result<Resolved>> {
    let (duration, seed) = LONG_RUN_DEFAULT;
    let scenario: Result<AnyScenario> = match name {
        "sim1" => Ok(core_scenario::sim1().into()),
        "sim2" => Ok(core_scenario::sim2().into()),
        "experiment" => Ok(core_scenario::experiment().into()),
        "long-run" => core_scenario::long_run(duration, seed).map(Into::into).map_err(Into::into),
        "long-run-bounded" => core_scenario::long_run_bounded(duration, seed).map(Into::into).map_err(Into::into),
        _ => return None,
    };
    Some(scenario.map(|s| Resolved::new(s, format!("<built-in {name}>"))))
}

/// The Python command that resolves TOML files and Python built-ins ([`read`]).
pub const EXPORT_COMMAND: &str = "tlsmc";

/// What `--scenario SPEC` names, as a binary reads it (docs/bridge.md): a `.json` file is read
/// directly; a core built-in (`sim1`, `experiment`, …) is built here; anything else (a TOML file,
/// `panda-track`) is resolved by `tlsmc export-json SPEC`, found on `PATH`. `flag` names the
/// option in errors (`--scenario`).
pub fn read(spec: &str, flag: &str) -> Result<Resolved> {
    if Path::new(spec).extension().is_some_and(|e| e.eq_ignore_ascii_case("json")) {
        return read_json_file(Path::new(spec), flag);
    }
    if let Some(r) = core_builtin(spec) {
        return r;
    }
    let out = Command::new(EXPORT_COMMAND)
        .args(["export-json", spec])
        .stdin(Stdio::null())
        .stderr(Stdio::piped())
        .output()
        .map_err(|e| {
            Error::usage(
                format!("{flag} {spec}"),
                format!(
                    "reading a TOML file or a Python built-in needs `{EXPORT_COMMAND} export-json` on PATH ({}): \
                     install tlsmc (pip) or activate its venv, or give a .json that `tlsmc export-json` wrote",
                    e.kind()
                ),
            )
        })?;
    if !out.status.success() {
        let stderr = String::from_utf8_lossy(&out.stderr);
        let last = stderr.lines().rev().find(|l| !l.trim().is_empty()).unwrap_or("(no message)");
        let last = last.trim().strip_prefix("tlsmc export-json: error: ").unwrap_or(last.trim());
        return Err(Error::usage(format!("{flag} {spec}"), last.to_owned()));
    }
    let text = String::from_utf8(out.stdout).map_err(|_| Error::usage(format!("{flag} {spec}"), "tlsmc export-json wrote no UTF-8"))?;
    from_json(&text, spec)
}

fn read_json_file(path: &Path, flag: &str) -> Result<Resolved> {
    use std::io::Read;
    let name = path.display().to_string();
    let f = std::fs::File::open(path).map_err(|e| Error::io(format!("{flag} {name}: cannot read"), e))?;
    let meta = f.metadata().map_err(|e| Error::io(format!("{flag} {name}: cannot read"), e))?;
    if !meta.is_file() {
        return Err(Error::usage(format!("{flag} {name}"), "not a regular file"));
    }
    let mut text = String::new();
    f.take(MAX_JSON_BYTES + 1)
        .read_to_string(&mut text)
        .map_err(|e| Error::io(format!("{flag} {name}: cannot read as UTF-8 text"), e))?;
    if text.len() as u64 > MAX_JSON_BYTES {
        return Err(Error::usage(
            format!("{flag} {name}"),
            format!("larger than {MAX_JSON_BYTES} bytes"),
        ));
    }
    from_json(&text, &name)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3 as V3;
    use tlsmc_core::rbd::{ChainSpec, Inertia, JointSpec};
    use tlsmc_core::{ArmOptions, Payload};

    fn round_trip(r: &Resolved) {
        let text = to_json(r).to_string();
        let back = from_json(&text, "test.json").unwrap_or_else(|e| panic!("{e}\n{text}"));
        assert_eq!(&back, r);
        // Written again, the same text: nothing is lost or reordered on the way.
        assert_eq!(to_json(&back).to_string(), text);
    }

    /// A 3-joint arm with friction, limits, a payload switched on mid-run, a start move,
    /// pulses, an encoder, delays and noise: every part of the layout.
    fn arm3_plant() -> Arm<3> {
        let body = |m: f64, c: [f64; 3]| Inertia {
            mass: m,
            com: V3::from(c),
            inertia: Matrix3::new(0.02, 0.001, 0.0, 0.001, 0.03, 0.0, 0.0, 0.0, 0.025),
        };
        let mut joints = vec![
            JointSpec::revolute(
                "a",
                V3::z(),
                Placement::from_xyz_rpy([0.0, 0.0, 0.3], [0.0, 0.0, 0.0]),
                body(2.0, [0.0, 0.0, 0.1]),
            ),
            JointSpec::revolute(
                "b",
                V3::y(),
                Placement::from_xyz_rpy([0.0, 0.0, 0.2], [0.1, 0.0, 0.0]),
                body(1.5, [0.2, 0.0, 0.0]),
            ),
            JointSpec::revolute(
                "c",
                V3::new(0.0, 1.0, 1.0),
                Placement::from_xyz_rpy([0.4, 0.0, 0.0], [0.0, 0.2, 0.3]),
                body(0.8, [0.1, 0.0, 0.0]),
            ),
        ];
        for (i, j) in joints.iter_mut().enumerate() {
            j.damping = 0.1 * (i + 1) as f64;
            j.friction = 0.05;
            j.effort = [87.0, f64::INFINITY, 12.0][i];
            j.lower = -2.0;
            j.upper = 2.5;
            j.velocity = 2.1;
        }
        let spec = ChainSpec {
            joints,
            tip: Placement::from_xyz_rpy([0.1, 0.0, 0.05], [0.0, 0.0, 0.0]),
        };
        Arm::<3>::new(
            &spec,
            ArmOptions {
                payload: Some(Payload {
                    inertia: Inertia::point(1.2, V3::new(0.0, 0.0, 0.1)),
                    t_on: 2.5,
                }),
                ..ArmOptions::default()
            },
        )
        .unwrap()
    }

    fn arm3() -> Resolved {
        let arm = arm3_plant();
        let tau_max = V3::new(80.0, 50.0, 12.0);
        let initial = State::new(V3::new(0.1, -0.2, 0.3), SVector::zeros());
        let trajectory = Sinusoid::new(
            V3::new(0.3, 0.2, 0.1),
            V3::new(1.0, 1.5, 2.0),
            V3::new(0.0, 0.5, 1.0),
            V3::new(0.1, -0.2, 0.3),
        )
        .unwrap();
        let limits = StartLimits {
            velocity: SVector::repeat(1.0),
            acceleration: SVector::repeat(5.0),
            jerk: SVector::repeat(100.0),
        };
        let mut controllers = ControllerSet::<3>::default().with_loop(1e-3, tau_max);
        controllers.proposed.k0_var_max = Some(SVector::repeat(1.0));
        controllers.pppd.kp = V3::new(100.0, 50.0, 20.0);
        let scenario = Scenario {
            name: "arm3".into(),
            plant: arm,
            reference: Planned::with_start(trajectory, &initial, limits).unwrap(),
            disturbance: PulseTrain::new(vec![
                Pulse {
                    joint: 2,
                    start: 1.0,
                    width: 0.1,
                    amplitude: -3.0,
                },
                Pulse {
                    joint: 0,
                    start: 0.5,
                    width: 0.2,
                    amplitude: 7.5,
                },
            ])
            .unwrap(),
            config: SimConfig {
                ts: 1e-3,
                substeps: 4,
                duration: 3.0,
                tau_max,
                initial,
                sensor: SensorModel::Encoder {
                    quantum: 1e-4,
                    cutoff_hz: f64::INFINITY,
                },
                imperfections: Imperfections {
                    measurement_delay: 2,
                    torque_delay: 1,
                    noise_theta: 1e-4,
                    noise_theta_dot: 1e-3,
                    noise_seed: u64::MAX,
                },
            },
            controllers,
        };
        Resolved {
            plant_model: "urdf".into(),
            joint_names: vec!["a".into(), "b".into(), "c".into()],
            controllers: vec![ControllerKind::Pppd, ControllerKind::Proposed],
            source: "arm3.toml".into(),
            scenario: scenario.into(),
        }
    }

    #[test]
    fn every_plant_kind_round_trips_exactly() {
        for name in CORE_BUILTIN.iter().filter(|n| !n.starts_with("long-run")) {
            round_trip(&core_builtin(name).unwrap().unwrap());
        }
        let mut lr = core_builtin("long-run").unwrap().unwrap();
        // Shorter, for the test's time; still hundreds of random pulses.
        lr.scenario = core_scenario::long_run(100.0, 7).unwrap().into();
        round_trip(&lr);
        round_trip(&arm3());
    }

    #[test]
    fn a_changed_number_reads_back_changed() {
        let r = arm3();
        let text = to_json(&r).to_string();
        let other = text.replacen("\"mass\":1.5", "\"mass\":1.5000000000000002", 1);
        assert_ne!(other, text);
        assert_ne!(from_json(&other, "t.json").unwrap(), r);
    }

    type Change = Box<dyn Fn(&mut Value)>;

    #[test]
    fn bad_files_are_one_line_naming_the_key() {
        let r = arm3();
        let good = to_json(&r);
        let cases: Vec<(Change, &str)> = vec![
            (Box::new(|v| v["plant"]["links"][1]["mass"] = json!("x")), "plant.links[1].mass"),
            (Box::new(|v| v["plant"]["links"][1]["mass"] = json!(-1.0)), "body.mass"),
            (Box::new(|v| v["loop"]["tau_max"] = json!([1.0])), "loop.tau_max"),
            (Box::new(|v| v["controller"]["pppd"]["kp"] = json!("nan")), "controller.pppd.kp"),
            (Box::new(|v| v["sensor"]["surprise"] = json!(1)), "sensor.surprise"),
            (Box::new(|v| v["version"] = json!(2)), "version"),
            (
                Box::new(|v| {
                    let l = v["plant"]["links"][0].clone();
                    v["plant"]["links"] = json!([l, l, l, l, l, l, l, l]);
                }),
                "plant.links",
            ),
            (
                Box::new(|v| v["disturbance"]["pulses"][0]["joint"] = json!(3)),
                "disturbance.pulses[0].joint",
            ),
        ];
        for (change, key) in cases {
            let mut v = good.clone();
            change(&mut v);
            let e = from_json(&v.to_string(), "bad.json").unwrap_err().to_string();
            assert!(e.starts_with("bad.json: ") && e.contains(key) && !e.contains('\n'), "{key}: {e}");
        }
        let e = from_json("{", "x.json").unwrap_err().to_string();
        assert!(e.starts_with("x.json: not a resolved-scenario file"), "{e}");
    }

    #[test]
    fn a_missing_json_file_and_a_missing_exporter_are_one_line() {
        let e = read("/nonexistent/s.json", "--scenario").unwrap_err().to_string();
        assert!(e.starts_with("--scenario /nonexistent/s.json: cannot read"), "{e}");
        assert!(read("sim2", "--scenario").is_ok());
    }
}
