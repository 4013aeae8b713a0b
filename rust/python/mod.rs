//! The only pyo3 code: the `mmac._core` extension module. It converts the Python layer's plain
//! specification (dicts, lists, floats) into a core [`Scenario`], runs it with the interpreter
//! lock released, and converts the result back into numpy arrays.

mod batch;
mod convert;
mod encode;
mod errors;
mod output;
mod watch;

use numpy::{PyArray1, PyReadonlyArray1};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::engine::output_loop::run_output;
use crate::engine::simulate::run_prepared_cancellable;

/// Runs with more steps than this are watched for Ctrl-C: at 0.1-1 µs per step, shorter ones
/// end within about 0.05 s anyway.
const WATCHED_STEPS: usize = 1 << 16;

/// Runs one scenario given as the specification built by `mmac._spec.encode` (`ScenarioSpec`).
/// Returns a dict of numpy arrays, metrics, statistics and status.
///
/// `poll`, if given, is called without arguments about every 0.1 s of a long run (from
/// whichever thread runs it); an exception it raises stops the run within a few ms and is
/// raised here. It is how a run on a worker thread, which never sees Ctrl-C, is stopped.
/// Raises `MemoryError` if the system refuses the run's record.
#[pyfunction]
#[pyo3(signature = (spec, poll=None))]
fn simulate<'py>(
    py: Python<'py>,
    spec: &Bound<'py, PyAny>,
    poll: Option<Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    errors::guard(py, || {
        if output::is_output_spec(spec).map_err(|e| errors::to_py_err(py, e))? {
            return simulate_output(py, spec, poll);
        }
        let scenario = convert::scenario_from_spec(spec).map_err(|e| errors::to_py_err(py, e))?;
        let prepared = scenario.prepare().map_err(|e| errors::to_py_err(py, e))?;
        // Everything the loop needs is owned by `prepared`; no Python object crosses. A long
        // run is watched: Ctrl-C (or `poll`) stops it within a few ms and raises
        // (`watch.rs`); a short one (well under a poll interval) runs here, without the
        // thread it would cost.
        let simulation = if prepared.n_steps <= WATCHED_STEPS {
            py.detach(|| errors::catch_panic(|| run_prepared_cancellable(&prepared, None)))
                .map_err(|message| errors::internal_error(py, &message))?
        } else {
            watch::watched(
                py,
                |cancel| run_prepared_cancellable(&prepared, Some(cancel)),
                || match &poll {
                    Some(callback) => callback.call0().map(drop),
                    None => Ok(()),
                },
            )?
        };
        let simulation = simulation
            .refused_memory()
            .map_err(|e| errors::to_py_err(py, e))?;
        convert::simulation_to_dict(py, simulation)
    })
}

/// [`simulate`] for the input-output family.
fn simulate_output<'py>(
    py: Python<'py>,
    spec: &Bound<'py, PyAny>,
    poll: Option<Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let scenario = output::output_scenario_from_spec(spec).map_err(|e| errors::to_py_err(py, e))?;
    let prepared = scenario.prepare().map_err(|e| errors::to_py_err(py, e))?;
    let simulation = if prepared.n_steps <= WATCHED_STEPS {
        py.detach(|| errors::catch_panic(|| run_output(&prepared, None)))
            .map_err(|message| errors::internal_error(py, &message))?
    } else {
        watch::watched(
            py,
            |cancel| run_output(&prepared, Some(cancel)),
            || match &poll {
                Some(callback) => callback.call0().map(drop),
                None => Ok(()),
            },
        )?
    };
    let simulation = simulation.map_err(|e| errors::to_py_err(py, e))?;
    output::output_simulation_to_dict(py, simulation)
}

/// Validates a scenario specification the way `simulate` would, without running it: the one
/// validation of every field (raises `ConfigurationError` naming the field).
#[pyfunction]
fn validate(py: Python<'_>, spec: &Bound<'_, PyAny>) -> PyResult<()> {
    errors::guard(py, || {
        let checked = match output::is_output_spec(spec) {
            Ok(true) => output::output_scenario_from_spec(spec)
                .and_then(|scenario| scenario.prepare().map(drop)),
            Ok(false) => {
                convert::scenario_from_spec(spec).and_then(|scenario| scenario.prepare().map(drop))
            }
            Err(error) => Err(error),
        };
        checked.map_err(|e| errors::to_py_err(py, e))
    })
}

/// Validates a reference model specification on its own (its order is the length of its
/// θ_m), as `validate` checks it within a scenario.
#[pyfunction]
fn validate_reference(py: Python<'_>, spec: &Bound<'_, PyAny>) -> PyResult<()> {
    errors::guard(py, || {
        convert::reference_from_spec(spec, "reference")
            .and_then(|reference| reference.validate())
            .map_err(|e| errors::to_py_err(py, e))
    })
}

/// The core's divergence message and component name for the state `x` (laid out as the
/// core lays out `spec`'s state) at time `t`: the first component that is NaN or beyond the
/// divergence bound. The NumPy reference states its failures with it, so both backends say
/// the same words and numbers.
#[pyfunction]
fn divergence(
    py: Python<'_>,
    spec: &Bound<'_, PyAny>,
    x: Vec<f64>,
    t: f64,
) -> PyResult<(String, String)> {
    errors::guard(py, || {
        let prepared = convert::scenario_from_spec(spec)
            .and_then(|scenario| scenario.prepare())
            .map_err(|e| errors::to_py_err(py, e))?;
        if x.len() != prepared.layout.dim() {
            let error = crate::Error::config(
                "x",
                format!(
                    "expected shape ({},), got shape ({},)",
                    prepared.layout.dim(),
                    x.len()
                ),
            );
            return Err(errors::to_py_err(py, error));
        }
        let bound = prepared.scenario.divergence_bound;
        let error = crate::engine::simulate::divergence_error(&x, &prepared.layout, bound, t);
        let part = match &error {
            crate::Error::Integration { part, .. } => part.clone(),
            _ => String::new(),
        };
        Ok((error.to_string(), part))
    })
}

/// Validates a signal specification as a scenario checks its signals, with `field` as the
/// signal's dotted path (`signal.offset`, `signal.terms[0].times`): the signal constructors'
/// one check, so a signal built on its own fails with the scenario's words.
#[pyfunction]
fn validate_signal(py: Python<'_>, spec: &Bound<'_, PyAny>, field: &str) -> PyResult<()> {
    errors::guard(py, || {
        convert::signal_from_spec(spec, field)
            .and_then(|signal| signal.validate(field))
            .map_err(|e| errors::to_py_err(py, e))
    })
}

/// Validates a primitive specification (`{"kind": "square", "period": ..., "phase": ...}`)
/// as a signal's term is checked, with `field` as its dotted path (`square.period`).
#[pyfunction]
fn validate_primitive(py: Python<'_>, spec: &Bound<'_, PyAny>, field: &str) -> PyResult<()> {
    errors::guard(py, || {
        convert::primitive_from_spec(spec, field)
            .and_then(|primitive| primitive.validate(field))
            .map_err(|e| errors::to_py_err(py, e))
    })
}

/// Evaluates a signal specification at the times `t` (s), shape (K,); returns shape (K,).
#[pyfunction]
fn evaluate_signal<'py>(
    py: Python<'py>,
    spec: &Bound<'py, PyAny>,
    t: PyReadonlyArray1<'py, f64>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    errors::guard(py, || {
        let signal = convert::signal_from_spec(spec, "signal")
            .and_then(|signal| signal.validate("signal").map(|()| signal))
            .map_err(|e| errors::to_py_err(py, e))?;
        let values: Vec<f64> = t
            .as_slice()?
            .iter()
            .map(|&time| signal.eval(time))
            .collect();
        Ok(PyArray1::from_vec(py, values))
    })
}

/// Solves A_mᵀP + PA_m = −Q for the companion matrix with last row `theta`; `q` row-major
/// (n·n entries) or None for the identity. Returns P row-major.
#[pyfunction]
#[pyo3(signature = (theta, q=None))]
fn lyapunov(py: Python<'_>, theta: Vec<f64>, q: Option<Vec<f64>>) -> PyResult<Vec<f64>> {
    use crate::linalg::companion::{companion_matrix, is_hurwitz, solve_lyapunov};
    errors::guard(py, || {
        let n = theta.len();
        let check = || -> crate::Result<nalgebra::DMatrix<f64>> {
            if n == 0 {
                return Err(crate::Error::config(
                    "theta",
                    "expected shape (n,) with n >= 1, got shape (0,)",
                ));
            }
            crate::error::require_finite("theta", &theta)?;
            if !is_hurwitz(&theta) {
                return Err(crate::Error::config(
                    "theta",
                    "expected a Hurwitz companion matrix",
                ));
            }
            match &q {
                None => Ok(nalgebra::DMatrix::identity(n, n)),
                Some(values) if values.len() == n * n => {
                    crate::error::require_finite("q", values)?;
                    Ok(nalgebra::DMatrix::from_row_slice(n, n, values))
                }
                Some(values) => Err(crate::Error::config(
                    "q",
                    format!(
                        "expected {} entries (shape ({n}, {n})), got {}",
                        n * n,
                        values.len()
                    ),
                )),
            }
        };
        let q = check().map_err(|e| errors::to_py_err(py, e))?;
        let p =
            solve_lyapunov(&companion_matrix(&theta), &q).map_err(|e| errors::to_py_err(py, e))?;
        Ok(p.transpose().as_slice().to_vec())
    })
}

/// Whether the companion matrix with last row `theta` is Hurwitz (Routh test).
#[pyfunction]
fn is_hurwitz(theta: Vec<f64>) -> bool {
    !theta.is_empty() && crate::linalg::companion::is_hurwitz(&theta)
}

#[pymodule]
fn _core(module: &Bound<'_, PyModule>) -> PyResult<()> {
    module.add("__version__", env!("CARGO_PKG_VERSION"))?;
    // The one list of each: the fields a sweep can vary (with one run's shape) and the metrics
    // kept at every step, in the order of the result arrays.
    let fields = PyDict::new(module.py());
    for (name, field) in crate::sweep::batch::Field::ALL {
        fields.set_item(name, field.shape())?;
    }
    module.add("SWEEP_FIELDS", fields)?;
    module.add(
        "METRIC_NAMES",
        pyo3::types::PyTuple::new(module.py(), crate::engine::metrics::Metrics::NAMES)?,
    )?;
    module.add_function(wrap_pyfunction!(simulate, module)?)?;
    module.add_function(wrap_pyfunction!(validate, module)?)?;
    module.add_function(wrap_pyfunction!(validate_reference, module)?)?;
    module.add_function(wrap_pyfunction!(batch::simulate_batch, module)?)?;
    module.add_function(wrap_pyfunction!(batch::validate_batch, module)?)?;
    module.add_function(wrap_pyfunction!(batch::run_spec, module)?)?;
    module.add_function(wrap_pyfunction!(batch::check_overrides, module)?)?;
    module.add_function(wrap_pyfunction!(batch::sweep_field, module)?)?;
    module.add_function(wrap_pyfunction!(evaluate_signal, module)?)?;
    module.add_function(wrap_pyfunction!(validate_signal, module)?)?;
    module.add_function(wrap_pyfunction!(validate_primitive, module)?)?;
    module.add_function(wrap_pyfunction!(divergence, module)?)?;
    module.add_function(wrap_pyfunction!(lyapunov, module)?)?;
    module.add_function(wrap_pyfunction!(is_hurwitz, module)?)?;
    Ok(())
}
