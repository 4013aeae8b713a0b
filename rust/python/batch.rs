//! The sweep binding: one call runs a chunk of runs on rayon threads, with the interpreter lock
//! released, while the calling thread reports progress and watches for Ctrl-C.

use std::sync::atomic::{AtomicUsize, Ordering};

use numpy::{PyArray1, PyReadonlyArray1, PyReadonlyArrayDyn};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use super::{convert, encode, errors, watch};
use crate::engine::metrics::Metrics;
use crate::sweep::batch::{
    check_arrays, run_batch, ArrayOverride, Batch, Engine, Field, RunSummary,
};

/// Runs `runs` runs of the scenario `spec`, run `i` with row `i` of every array in
/// `overrides` (dotted field -> float array of shape (runs, ...)), on `threads` threads (0: one
/// per core). `first_run` is the sweep-wide index of run 0 (for messages and for
/// `traced_runs`: runs with a sweep-wide index below it return their whole record).
/// `progress(done)` is called about every 0.1 s with the number of finished runs.
///
/// Returns a dict: one float array (runs,) per metric, `success` (bool), `message` (str list),
/// `failure_time`, `steps`, `wall_time`, and `traces` (list of result dicts of traced runs).
/// `seeds` (uint64, one per run) set each run's measurement noise seed.
/// Ctrl-C stops every thread within a few ms and raises KeyboardInterrupt.
#[pyfunction]
#[pyo3(signature = (spec, overrides, runs, first_run=0, threads=0, traced_runs=0, progress=None, engine="auto", seeds=None))]
#[allow(clippy::too_many_arguments)]
pub fn simulate_batch<'py>(
    py: Python<'py>,
    spec: &Bound<'py, PyAny>,
    overrides: &Bound<'py, PyDict>,
    runs: usize,
    first_run: usize,
    threads: usize,
    traced_runs: usize,
    progress: Option<Bound<'py, PyAny>>,
    engine: &str,
    seeds: Option<PyReadonlyArray1<'py, u64>>,
) -> PyResult<Bound<'py, PyDict>> {
    errors::guard(py, || {
        let engine = match engine {
            "auto" => Engine::Auto,
            "scalar" => Engine::Scalar,
            other => {
                return Err(errors::to_py_err(
                    py,
                    crate::Error::config(
                        "engine",
                        format!("expected \"auto\" or \"scalar\", got {other:?}"),
                    ),
                ))
            }
        };
        let mut batch = batch_from_spec(py, spec, overrides, runs, first_run, traced_runs)?;
        if let Some(seeds) = seeds {
            batch = batch
                .with_seeds(seeds.as_slice()?.to_vec())
                .map_err(|e| errors::to_py_err(py, e))?;
        }
        let summaries = run_watched(py, &batch, threads, engine, progress.as_ref())?;
        summaries_to_dict(py, summaries)
    })
}

/// Validates every run of a sweep (`spec` with row `i` of every array in `overrides` for run
/// `i`) before any runs, so that a sweep cut into chunks for an executor fails at once, with
/// the run and field of the first bad row (`runs[17].controller.gamma: ...`).
#[pyfunction]
pub fn validate_batch<'py>(
    py: Python<'py>,
    spec: &Bound<'py, PyAny>,
    overrides: &Bound<'py, PyDict>,
    runs: usize,
) -> PyResult<()> {
    errors::guard(py, || {
        let batch = batch_from_spec(py, spec, overrides, runs, 0, 0)?;
        py.detach(|| errors::catch_panic(|| batch.validate(0..runs)))
            .map_err(|message| errors::internal_error(py, &message))?
            .map_err(|e| errors::to_py_err(py, e))
    })
}

/// The specification of run `run` of a sweep of `runs` runs: `spec` with the core's overrides
/// of that run applied (and its noise seed, if `seeds` gives them), for Python to rebuild the
/// run's scenario. The run keeps the base's recording, as a traced run does.
#[pyfunction]
#[pyo3(signature = (spec, overrides, runs, run, seeds=None))]
pub fn run_spec<'py>(
    py: Python<'py>,
    spec: &Bound<'py, PyAny>,
    overrides: &Bound<'py, PyDict>,
    runs: usize,
    run: usize,
    seeds: Option<PyReadonlyArray1<'py, u64>>,
) -> PyResult<Bound<'py, PyDict>> {
    errors::guard(py, || {
        if run >= runs {
            return Err(errors::to_py_err(
                py,
                crate::Error::config("run", format!("expected a run below {runs}, got {run}")),
            ));
        }
        let mut batch = batch_from_spec(py, spec, overrides, runs, 0, run + 1)?;
        if let Some(seeds) = seeds {
            batch = batch
                .with_seeds(seeds.as_slice()?.to_vec())
                .map_err(|e| errors::to_py_err(py, e))?;
        }
        encode::scenario_to_spec(py, &batch.scenario(run))
    })
}

/// Checks a sweep's overrides (dotted field -> float array of shape (runs, ...)) against the
/// scenario `spec` the way every sweep call does: the field names, that the controller has
/// them, the shapes, the same number of runs, finite values. Returns the number of runs. The
/// values themselves are checked run by run by `validate_batch`.
#[pyfunction]
pub fn check_overrides<'py>(
    py: Python<'py>,
    spec: &Bound<'py, PyAny>,
    overrides: &Bound<'py, PyDict>,
) -> PyResult<usize> {
    errors::guard(py, || {
        let base = convert::scenario_from_spec(spec).map_err(|e| errors::to_py_err(py, e))?;
        let arrays = override_arrays(overrides)?;
        check_arrays(&base, &arrays, None).map_err(|e| errors::to_py_err(py, e))
    })
}

/// The shape of one run's value of the sweep field `name` (`"(n,)"`, as in `SWEEP_FIELDS`), or
/// the core's error naming `field` if a sweep cannot vary it.
#[pyfunction]
pub fn sweep_field(py: Python<'_>, name: &str, field: &str) -> PyResult<&'static str> {
    errors::guard(py, || {
        Field::parse(name, field)
            .map(Field::shape)
            .map_err(|e| errors::to_py_err(py, e))
    })
}

/// Each override as (dotted field, the array's shape, its values row-major).
fn override_arrays(overrides: &Bound<'_, PyDict>) -> PyResult<Vec<ArrayOverride>> {
    let mut arrays = Vec::with_capacity(overrides.len());
    for (key, value) in overrides.iter() {
        let name: String = key.extract()?;
        let array: PyReadonlyArrayDyn<'_, f64> = value.extract()?;
        let array = array.as_array();
        arrays.push((
            name,
            array.shape().to_vec(),
            array.iter().copied().collect(),
        ));
    }
    Ok(arrays)
}

/// The batch of `runs` runs of the scenario `spec` with the per-run `overrides`.
fn batch_from_spec<'py>(
    py: Python<'py>,
    spec: &Bound<'py, PyAny>,
    overrides: &Bound<'py, PyDict>,
    runs: usize,
    first_run: usize,
    traced_runs: usize,
) -> PyResult<Batch> {
    let base = convert::scenario_from_spec(spec).map_err(|e| errors::to_py_err(py, e))?;
    // The base is checked on its own first, so the overrides are written into a well-formed
    // scenario (a hand-built spec with ragged model rows is refused here, not mid-write).
    base.prepare().map_err(|e| errors::to_py_err(py, e))?;
    let arrays = override_arrays(overrides)?;
    check_arrays(&base, &arrays, Some(runs)).map_err(|e| errors::to_py_err(py, e))?;
    let fields = arrays
        .into_iter()
        .map(|(name, _, values)| (name, values))
        .collect();
    Batch::new(base, fields, runs, first_run, traced_runs).map_err(|e| errors::to_py_err(py, e))
}

/// Runs the whole batch on a watched worker thread (Ctrl-C cancels it, see `watch.rs`),
/// calling `progress(done)` at every poll and once at the end.
fn run_watched(
    py: Python<'_>,
    batch: &Batch,
    threads: usize,
    engine: Engine,
    progress: Option<&Bound<'_, PyAny>>,
) -> PyResult<Vec<RunSummary>> {
    let done = AtomicUsize::new(0);
    let report = || match progress {
        Some(callback) => callback.call1((done.load(Ordering::Relaxed),)).map(drop),
        None => Ok(()),
    };
    let outcome = watch::watched(
        py,
        |cancel| run_batch(batch, 0..batch.runs(), threads, engine, cancel, &done),
        report,
    )?;
    let summaries = outcome.map_err(|e| errors::to_py_err(py, e))?;
    report()?;
    Ok(summaries)
}

/// Per-run summaries as arrays (runs,) plus the traced runs' result dicts.
fn summaries_to_dict(py: Python<'_>, summaries: Vec<RunSummary>) -> PyResult<Bound<'_, PyDict>> {
    let out = PyDict::new(py);
    let column = |get: &dyn Fn(&RunSummary) -> f64| -> Bound<'_, PyArray1<f64>> {
        PyArray1::from_vec(py, summaries.iter().map(get).collect())
    };
    for (k, name) in Metrics::NAMES.into_iter().enumerate() {
        out.set_item(name, column(&|s| s.metrics.values()[k]))?;
    }
    out.set_item("failure_time", column(&|s| s.failure_time))?;
    out.set_item("wall_time", column(&|s| s.wall_time))?;
    out.set_item(
        "steps",
        PyArray1::from_vec(py, summaries.iter().map(|s| s.steps as u64).collect()),
    )?;
    out.set_item(
        "success",
        PyArray1::from_vec(py, summaries.iter().map(|s| s.failure.is_none()).collect()),
    )?;
    out.set_item(
        "ensemble",
        PyArray1::from_vec(py, summaries.iter().map(|s| s.ensemble).collect()),
    )?;
    let messages: Vec<String> = summaries
        .iter()
        .map(|s| s.failure.clone().unwrap_or_else(|| "completed".to_string()))
        .collect();
    out.set_item("message", messages)?;
    let traces = PyList::empty(py);
    for summary in summaries {
        if let Some(simulation) = summary.simulation {
            traces.append(convert::simulation_to_dict(py, *simulation)?)?;
        }
    }
    out.set_item("traces", traces)?;
    Ok(out)
}
