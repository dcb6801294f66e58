//! `run_batch`: many (scenario, controller, overrides) runs on every core with rayon, the
//! interpreter released (the overrides are read by `crate::overrides`).

use std::collections::HashMap;
use std::ops::Range;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc::{self, RecvTimeoutError};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use numpy::ndarray::{Array1, Array2};
use numpy::IntoPyArray;
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyString};
use rayon::prelude::*;

use tlsmc_core::metrics::{Metrics, METRIC_NAMES};
use tlsmc_core::scenario::{AnyController, ControllerKind, Scenario};
use tlsmc_core::sim::{simulate_metrics_lanes, Lane, LANES};
use tlsmc_core::{Error, Plant, Record, TwoLink};

use crate::convert::MAX_JOINTS;
use crate::errors;
use crate::overrides::refused;
use crate::record::{DynRecord, PyRecord};
use crate::scenario::{apply_dyn, on_scenario, DynArmScenario, DynScenario, PyRawScenario};

/// One run of a batch, ready to go without the interpreter.
struct Job {
    scenario: DynScenario,
    kind: ControllerKind,
    refused: Option<Error>,
    /// Index of the scenario's name in the batch's list of names.
    name: usize,
}

/// A run's metrics, flattened to the widest joint count.
struct Row {
    joints: usize,
    values: [[f64; MAX_JOINTS]; METRIC_NAMES.len()],
    samples: usize,
    error: Option<Error>,
    record: Option<DynRecord>,
}

impl Row {
    fn failed(joints: usize, error: Error, record: Option<DynRecord>) -> Self {
        Self {
            joints,
            values: [[f64::NAN; MAX_JOINTS]; METRIC_NAMES.len()],
            samples: 0,
            error: Some(error),
            record,
        }
    }

    fn done<const N: usize>(m: &Metrics<N>, record: Option<DynRecord>) -> Self {
        let mut values = [[f64::NAN; MAX_JOINTS]; METRIC_NAMES.len()];
        for (row, v) in values.iter_mut().zip(m.fields()) {
            row[..N].copy_from_slice(v.as_slice());
        }
        Self {
            joints: N,
            values,
            samples: m.samples,
            error: None,
            record,
        }
    }
}

fn run_one<const N: usize, P: Plant<N>>(
    s: &Scenario<N, P>,
    kind: ControllerKind,
    window: (f64, f64),
    records: bool,
    progress: &mut dyn FnMut(usize, usize) -> bool,
) -> Row
where
    DynRecord: From<Record<N>>,
{
    if !records {
        return match s.run_metrics(kind, window, progress) {
            Ok(m) => Row::done(&m, None),
            Err(e) => Row::failed(N, e, None),
        };
    }
    match s.run_with_progress(kind, progress) {
        Ok(rec) => match rec.metrics(window) {
            Ok(m) => Row::done(&m, Some(rec.into())),
            Err(e) => Row::failed(N, e, Some(rec.into())),
        },
        // Nothing logged is lost: a failed run keeps the samples recorded before its error.
        Err(failed) => Row::failed(N, failed.error, Some((*failed.record).into())),
    }
}

fn run_job(job: &Job, window: (f64, f64), records: bool, cancel: &AtomicBool) -> Row {
    let joints = on_scenario!(&job.scenario, s => s.config.tau_max.len());
    if cancel.load(Ordering::Relaxed) {
        return Row::failed(joints, refused("batch", 0.0, "cancelled"), None);
    }
    if let Some(e) = job.refused {
        return Row::failed(joints, e, None);
    }
    let mut go_on = |_: usize, _: usize| !cancel.load(Ordering::Relaxed);
    on_scenario!(&job.scenario, s => run_one(s, job.kind, window, records, &mut go_on))
}

/// Whether a job may share a pack: 2-DOF arm runs (the plant with a lane implementation) that
/// start, keeping only metrics.
fn lane_ready(job: &Job, records: bool) -> bool {
    !records && job.refused.is_none() && matches!(job.scenario, DynScenario::TwoLink(_))
}

/// The jobs cut into packs of consecutive jobs that run side by side in lanes ([`LANES`], or a
/// pair for what is left); every other job is a pack of one. The cut depends on the job list
/// only, and each lane gets its lone run's numbers, so results do not depend on the worker count.
fn packs(jobs: &[Job], records: bool) -> Vec<Range<usize>> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < jobs.len() {
        let mut j = i + 1;
        if lane_ready(&jobs[i], records) {
            while j < jobs.len() && j - i < LANES && lane_ready(&jobs[j], records) {
                j += 1;
            }
        }
        let j = match j - i {
            LANES => j,
            n if n >= 2 => i + 2,
            _ => i + 1,
        };
        out.push(i..j);
        i = j;
    }
    out
}

/// The rows of one pack, in order.
fn run_pack(jobs: &[Job], window: (f64, f64), records: bool, cancel: &AtomicBool) -> Vec<Row> {
    match jobs.len() {
        LANES => run_lanes::<LANES>(jobs, window, records, cancel),
        2 => run_lanes::<2>(jobs, window, records, cancel),
        _ => jobs.iter().map(|job| run_job(job, window, records, cancel)).collect(),
    }
}

/// A pack of `L` jobs in lanes ([`simulate_metrics_lanes`]), or one by one where they cannot be.
fn run_lanes<const L: usize>(jobs: &[Job], window: (f64, f64), records: bool, cancel: &AtomicBool) -> Vec<Row> {
    let two_link: Vec<&Scenario<2, TwoLink>> = jobs
        .iter()
        .filter_map(|j| match &j.scenario {
            DynScenario::TwoLink(s) => Some(s),
            _ => None,
        })
        .collect();
    let built: Option<Vec<AnyController<2>>> = two_link.iter().zip(jobs).map(|(s, j)| s.controllers.build(j.kind).ok()).collect();
    let (Ok(s), Some(Ok(mut controllers))) = (
        <[&Scenario<2, TwoLink>; L]>::try_from(two_link),
        built.map(<[AnyController<2>; L]>::try_from),
    ) else {
        // Not a full pack of 2-DOF runs whose controllers build: one by one.
        return jobs.iter().map(|job| run_job(job, window, records, cancel)).collect();
    };
    if cancel.load(Ordering::Relaxed) {
        return jobs.iter().map(|job| run_job(job, window, records, cancel)).collect();
    }
    let s0 = s[0];
    let mut l = 0;
    let lanes = controllers.each_mut().map(|controller| {
        let s = s[l];
        l += 1;
        // Equal references as one object: the lanes then evaluate it once per sample.
        let reference = if s.reference == s0.reference { &s0.reference } else { &s.reference };
        Lane {
            plant: &s.plant,
            controller,
            reference,
            disturbance: &s.disturbance,
            config: &s.config,
        }
    });
    let mut go_on = |_: usize, _: usize| !cancel.load(Ordering::Relaxed);
    simulate_metrics_lanes(lanes, window, &mut go_on)
        .into_iter()
        .map(|m| match m {
            Ok(m) => Row::done(&m, None),
            Err(e) => Row::failed(2, e, None),
        })
        .collect()
}

/// The scenario of a run entry: a `tlsmc._tlsmc.RawScenario` or anything with one as `.raw`.
fn scenario_of<'py>(obj: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyRawScenario>> {
    if let Ok(s) = obj.cast::<PyRawScenario>() {
        return Ok(s.clone());
    }
    let raw = obj
        .getattr("raw")
        .map_err(|_| errors::wrong_type("scenario", "a tlsmc.Scenario", obj))?;
    raw.cast_into::<PyRawScenario>()
        .map_err(|e| errors::wrong_type("scenario", "a tlsmc.Scenario", &e.into_inner()))
}

fn parse_kind(i: usize, name: &Bound<'_, PyAny>) -> PyResult<ControllerKind> {
    let text: String = name
        .extract()
        .map_err(|_| errors::wrong_type("controller", "a controller name", name))?;
    ControllerKind::parse(&text)
        .ok_or_else(|| errors::parameter("controller", format!("run {i}: controller {text:?}: {}", ControllerKind::rule())))
}

/// The runs as jobs, and the distinct scenario names they refer to; errors number the runs
/// from `first` (a chunk's place in the whole batch).
fn collect_jobs<'py>(py: Python<'py>, runs: &Bound<'py, PyAny>, first: usize) -> PyResult<(Vec<Job>, Vec<Bound<'py, PyString>>)> {
    let mut jobs = Vec::new();
    let mut names: Vec<Bound<'py, PyString>> = Vec::new();
    let mut name_of: HashMap<usize, usize> = HashMap::new();
    for (k, entry) in runs.try_iter()?.enumerate() {
        let i = first + k;
        // Reading a chunk of runs that all fail at the start takes no Python bytecode to speak
        // of, so Ctrl-C is looked for here too.
        if k % 256 == 0 {
            py.check_signals()?;
        }
        let entry = entry?;
        let n = entry
            .len()
            .map_err(|_| errors::wrong_type("runs", "(scenario, controller[, overrides]) tuples", &entry))?;
        if !(2..=3).contains(&n) {
            return Err(errors::parameter(
                "runs",
                format!("run {i}: has {n} items: must be (scenario, controller) or (scenario, controller, overrides)"),
            ));
        }
        let scenario = scenario_of(&entry.get_item(0)?)?;
        let kind = parse_kind(i, &entry.get_item(1)?)?;
        let mut inner = scenario.get().inner.clone();
        let mut refusal = None;
        if n == 3 {
            let o = entry.get_item(2)?;
            if !o.is_none() {
                let d = o.cast::<PyDict>().map_err(|_| errors::wrong_type("overrides", "a dict", &o))?;
                // The same exception class, its message prefixed with the run's index.
                refusal = apply_dyn(&mut inner, Some(kind), d).map_err(|e| {
                    let err = PyErr::from_type(e.get_type(py), format!("run {i}: {}", e.value(py)));
                    err.set_cause(py, Some(e));
                    err
                })?;
            }
        }
        let key = scenario.as_ptr() as usize;
        let name = *name_of.entry(key).or_insert_with(|| {
            names.push(PyString::new(py, &on_scenario!(&inner, s => s.name.clone())));
            names.len() - 1
        });
        jobs.push(Job {
            scenario: inner,
            kind,
            refused: refusal,
            name,
        });
    }

    Ok((jobs, names))
}

/// The most worker threads a batch may ask for. The runs are CPU-bound, so threads past the
/// cores only share them; the bound keeps `workers=100000` from starting 100 000 threads (which
/// drove the load average to 800 and did not answer Ctrl-C for minutes).
pub const MAX_WORKERS: usize = 256;

/// The thread pool of the last batch that asked for a worker count, kept for the next one
/// (building one costs a few ms). One only: a batch with another count replaces it, and the old
/// pool's threads end once its last batch is done, so calls with many counts leak no threads.
static POOL: Mutex<Option<(usize, Arc<rayon::ThreadPool>)>> = Mutex::new(None);

fn pool(workers: usize) -> PyResult<Arc<rayon::ThreadPool>> {
    let mut kept = POOL.lock().map_err(|_| PyRuntimeError::new_err("thread-pool cache poisoned"))?;
    if let Some((n, p)) = kept.as_ref() {
        if *n == workers {
            return Ok(p.clone());
        }
    }
    let p = Arc::new(
        rayon::ThreadPoolBuilder::new()
            .num_threads(workers)
            .thread_name(|i| format!("tlsmc-batch-{i}"))
            .build()
            .map_err(|e| PyRuntimeError::new_err(format!("cannot start {workers} batch workers: {e}")))?,
    );
    *kept = Some((workers, p.clone()));
    Ok(p)
}

/// Runs every entry of `runs` — `(scenario, controller)` or `(scenario, controller, overrides)`
/// — on `workers` threads (default: every core) with the interpreter released, and returns the
/// table of metrics as a dict of columns (see `tlsmc.run_batch`, which wraps it).
///
/// Unknown names raise before any run starts; a run that fails is a row with its error.
#[pyfunction]
#[pyo3(signature = (runs, *, workers = None, keep = "metrics", window = crate::record::TABLE3_WINDOW, progress = None, first = 0))]
pub fn run_batch<'py>(
    py: Python<'py>,
    runs: &Bound<'py, PyAny>,
    workers: Option<usize>,
    keep: &str,
    window: (f64, f64),
    progress: Option<&Bound<'py, PyAny>>,
    first: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let records = match keep {
        "metrics" => false,
        "records" => true,
        other => {
            return Err(errors::parameter(
                "keep",
                format!("parameter `keep` = {other:?}: must be \"metrics\" or \"records\""),
            ))
        }
    };
    if !(window.0.is_finite() && window.1.is_finite() && window.0 <= window.1) {
        return Err(errors::parameter(
            "window",
            format!("parameter `window` = {window:?}: must be finite with start ≤ end"),
        ));
    }
    let pool = match workers {
        Some(n) if !(1..=MAX_WORKERS).contains(&n) => {
            return Err(errors::parameter(
                "workers",
                format!("parameter `workers` = {n}: must be 1 to {MAX_WORKERS} (None: every core)"),
            ))
        }
        Some(n) => Some(pool(n)?),
        None => None,
    };

    // Everything that needs the interpreter happens here, before any run starts.
    let (jobs, names) = collect_jobs(py, runs, first)?;
    let progress = progress.map(|p| p.clone().unbind());
    let total = jobs.len();
    let done = AtomicUsize::new(0);
    let cancel = AtomicBool::new(false);
    let mut interrupt: Option<PyErr> = None;
    let rows: Option<Vec<Row>> = py.detach(|| {
        let (tx, rx) = mpsc::channel::<()>();
        std::thread::scope(|scope| {
            let worker = scope.spawn(|| {
                let work = || {
                    packs(&jobs, records)
                        .into_par_iter()
                        .map(|pack| {
                            let rows = run_pack(&jobs[pack], window, records, &cancel);
                            done.fetch_add(rows.len(), Ordering::Relaxed);
                            rows
                        })
                        .collect::<Vec<Vec<Row>>>()
                        .into_iter()
                        .flatten()
                        .collect::<Vec<Row>>()
                };
                let rows = match &pool {
                    Some(p) => p.install(work),
                    None => work(),
                };
                let _ = tx.send(());
                rows
            });
            // This thread watches: Ctrl-C and the progress callback, ten times a second.
            loop {
                match rx.recv_timeout(Duration::from_millis(100)) {
                    Ok(()) | Err(RecvTimeoutError::Disconnected) => break,
                    Err(RecvTimeoutError::Timeout) if interrupt.is_none() => {
                        let n = done.load(Ordering::Relaxed);
                        let result = Python::attach(|py| {
                            py.check_signals()?;
                            match &progress {
                                Some(cb) => cb.call1(py, (n, total)).map(drop),
                                None => Ok(()),
                            }
                        });
                        if let Err(e) = result {
                            interrupt = Some(e);
                            cancel.store(true, Ordering::Relaxed);
                        }
                    }
                    Err(RecvTimeoutError::Timeout) => {}
                }
            }
            worker.join().ok()
        })
    });
    if let Some(e) = interrupt {
        return Err(e);
    }
    let rows = rows.ok_or_else(|| PyRuntimeError::new_err("a batch worker panicked; no results"))?;
    table(py, &jobs, rows, &names, records)
}

/// Bytes the records of `runs` take with `keep="records"`: each run that starts preallocates
/// its whole record. `tlsmc.run_batch` checks it against the memory there is before it starts.
#[pyfunction]
pub fn records_bytes(py: Python<'_>, runs: &Bound<'_, PyAny>) -> PyResult<f64> {
    let (jobs, _) = collect_jobs(py, runs, 0)?;
    Ok(jobs
        .iter()
        .filter(|j| j.refused.is_none())
        .map(|j| on_scenario!(&j.scenario, s => s.config.record_bytes()))
        .sum())
}

/// The rows as columns: lists of names and errors, arrays of numbers.
fn table<'py>(
    py: Python<'py>,
    jobs: &[Job],
    mut rows: Vec<Row>,
    names: &[Bound<'py, PyString>],
    records: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let width = rows.iter().map(|r| r.joints).max().unwrap_or(1);
    let out = PyDict::new(py);
    let controllers: Vec<Bound<'py, PyString>> = ControllerKind::ALL.iter().map(|k| PyString::intern(py, k.name())).collect();
    let kind_index = |k: ControllerKind| ControllerKind::ALL.iter().position(|&x| x == k).unwrap_or(0);
    out.set_item("scenario", PyList::new(py, jobs.iter().map(|j| &names[j.name]))?)?;
    out.set_item(
        "controller",
        PyList::new(py, jobs.iter().map(|j| &controllers[kind_index(j.kind)]))?,
    )?;
    out.set_item("joints", Array1::from_iter(rows.iter().map(|r| r.joints as u64)).into_pyarray(py))?;
    for (m, name) in METRIC_NAMES.iter().enumerate() {
        let flat: Vec<f64> = rows.iter().flat_map(|r| r.values[m][..width].iter().copied()).collect();
        let a = Array2::from_shape_vec((rows.len(), width), flat).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        out.set_item(*name, a.into_pyarray(py))?;
    }
    out.set_item("samples", Array1::from_iter(rows.iter().map(|r| r.samples as u64)).into_pyarray(py))?;
    let mut kinds = Vec::with_capacity(rows.len());
    let mut messages = Vec::with_capacity(rows.len());
    for r in &rows {
        if let Some(e) = r.error {
            kinds.push(Some(errors::class_name(&e)));
            messages.push(Some(e.to_string()));
        } else {
            kinds.push(None);
            messages.push(None);
        }
    }
    out.set_item("error_type", kinds)?;
    out.set_item("error", messages)?;
    if records {
        let list = PyList::empty(py);
        for r in &mut rows {
            match r.record.take() {
                Some(inner) => list.append(Py::new(py, PyRecord::new(py, inner)?)?)?,
                None => list.append(py.None())?,
            }
        }
        out.set_item("records", list)?;
    }
    Ok(out)
}
