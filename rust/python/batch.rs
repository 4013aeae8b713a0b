//! The sweep binding: one call runs a chunk of runs on rayon threads, with the interpreter lock
//! released, while the calling thread reports progress and watches for Ctrl-C.

use std::sync::atomic::{AtomicUsize, Ordering};

use numpy::{PyArray1, PyReadonlyArray1, PyReadonlyArrayDyn};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use super::{convert, encode, errors, output, watch};
use crate::engine::metrics::Metrics;
use crate::model::scenario::Scenario;
use crate::model::transfer::OutputScenario;
use crate::sweep::batch::{
    check_arrays, run_batch, ArrayOverride, Batch, Engine, Field, RunSummary,
};
use crate::sweep::family::SweepFamily;

/// `$body` with `$family` the scenario type of `$spec`'s family ([`Scenario`] or
/// [`OutputScenario`]), so that each binding is written once for both.
macro_rules! with_family {
    ($py:expr, $spec:expr, $family:ident => $body:expr) => {
        if is_output($py, $spec)? {
            type $family = OutputScenario;
            $body
        } else {
            type $family = Scenario;
            $body
        }
    };
}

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
        let seeds = seeds
            .map(|s| s.as_slice().map(<[u64]>::to_vec))
            .transpose()?;
        let shape = (runs, first_run, traced_runs);
        with_family!(py, spec, F => {
            let batch = seeded(py, batch_from_spec::<F>(py, spec, overrides, shape)?, seeds)?;
            let summaries = run_watched(py, &batch, threads, engine, progress.as_ref())?;
            summaries_to_dict(py, summaries, F::simulation_to_dict)
        })
    })
}

/// Whether `spec` is of the input-output family.
fn is_output(py: Python<'_>, spec: &Bound<'_, PyAny>) -> PyResult<bool> {
    output::is_output_spec(spec).map_err(|e| errors::to_py_err(py, e))
}

/// `batch` with the runs' noise seeds, if given.
fn seeded<F: SweepFamily>(
    py: Python<'_>,
    batch: Batch<F>,
    seeds: Option<Vec<u64>>,
) -> PyResult<Batch<F>> {
    match seeds {
        Some(seeds) => batch
            .with_seeds(seeds)
            .map_err(|e| errors::to_py_err(py, e)),
        None => Ok(batch),
    }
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
        let outcome = with_family!(py, spec, F => {
            let batch = batch_from_spec::<F>(py, spec, overrides, (runs, 0, 0))?;
            py.detach(|| errors::catch_panic(|| batch.validate(0..runs)))
        });
        outcome
            .map_err(|message| errors::internal_error(py, &message))?
            .map_err(|e| errors::to_py_err(py, e))
    })
}

/// The specification of run `run` of a sweep of `runs` runs: `spec` with the core's overrides
/// of that run applied (and its noise seed, if `seeds` gives them), for Python to rebuild the
/// run's scenario. The run keeps the base's recording, as a traced run does. State-feedback
/// scenarios only: Python writes an input-output run's few fields itself
/// (`mmac.sweep.runs`).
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
        let seeds = seeds
            .map(|s| s.as_slice().map(<[u64]>::to_vec))
            .transpose()?;
        let batch = batch_from_spec::<Scenario>(py, spec, overrides, (runs, 0, run + 1))?;
        encode::scenario_to_spec(py, &seeded(py, batch, seeds)?.scenario(run))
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
        let arrays = override_arrays(overrides)?;
        let checked = with_family!(py, spec, F => {
            F::from_spec(spec).and_then(|base| check_arrays(&base, &arrays, None))
        });
        checked.map_err(|e| errors::to_py_err(py, e))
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

/// A family's scenario read from its specification, and its traced simulations written back.
trait FromSpec: SweepFamily {
    fn from_spec(spec: &Bound<'_, PyAny>) -> crate::Result<Self>;
    fn simulation_to_dict(
        py: Python<'_>,
        simulation: Self::Simulation,
    ) -> PyResult<Bound<'_, PyDict>>;
}

impl FromSpec for Scenario {
    fn from_spec(spec: &Bound<'_, PyAny>) -> crate::Result<Self> {
        convert::scenario_from_spec(spec)
    }
    fn simulation_to_dict(
        py: Python<'_>,
        simulation: Self::Simulation,
    ) -> PyResult<Bound<'_, PyDict>> {
        convert::simulation_to_dict(py, simulation)
    }
}

impl FromSpec for OutputScenario {
    fn simulation_to_dict(
        py: Python<'_>,
        simulation: Self::Simulation,
    ) -> PyResult<Bound<'_, PyDict>> {
        output::output_simulation_to_dict(py, simulation)
    }
    fn from_spec(spec: &Bound<'_, PyAny>) -> crate::Result<Self> {
        output::output_scenario_from_spec(spec)
    }
}

/// The batch of `runs` runs of the scenario `spec` with the per-run `overrides`; `(runs,
/// first_run, traced_runs)` as [`Batch::new`] takes them.
fn batch_from_spec<'py, F: FromSpec>(
    py: Python<'py>,
    spec: &Bound<'py, PyAny>,
    overrides: &Bound<'py, PyDict>,
    (runs, first_run, traced_runs): (usize, usize, usize),
) -> PyResult<Batch<F>> {
    let base = F::from_spec(spec).map_err(|e| errors::to_py_err(py, e))?;
    // The base is checked on its own first, so the overrides are written into a well-formed
    // scenario (a hand-built spec with ragged model rows is refused here, not mid-write).
    base.check().map_err(|e| errors::to_py_err(py, e))?;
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
fn run_watched<F: SweepFamily>(
    py: Python<'_>,
    batch: &Batch<F>,
    threads: usize,
    engine: Engine,
    progress: Option<&Bound<'_, PyAny>>,
) -> PyResult<Vec<RunSummary<F::Simulation>>> {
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

/// Per-run summaries as arrays (runs,) plus the traced runs' result dicts (each written by
/// `to_dict`).
fn summaries_to_dict<'py, S>(
    py: Python<'py>,
    summaries: Vec<RunSummary<S>>,
    to_dict: fn(Python<'py>, S) -> PyResult<Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    let column = |get: &dyn Fn(&RunSummary<S>) -> f64| -> Bound<'_, PyArray1<f64>> {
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
            traces.append(to_dict(py, *simulation)?)?;
        }
    }
    out.set_item("traces", traces)?;
    Ok(out)
}
