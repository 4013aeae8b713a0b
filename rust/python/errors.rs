//! The one mapping from core errors (and caught panics) to the Python exception classes defined
//! in `mmac.errors`.

use std::panic::{catch_unwind, AssertUnwindSafe};

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyFloat, PyString};

use crate::Error;

const ERRORS_MODULE: &str = "mmac.errors";

/// Instantiates `mmac.errors.<class_name>(message, **fields)` as a `PyErr`.
fn python_error(
    py: Python<'_>,
    class_name: &str,
    message: &str,
    fields: &[(&str, Bound<'_, PyAny>)],
) -> PyErr {
    let build = || -> PyResult<PyErr> {
        let class = py.import(ERRORS_MODULE)?.getattr(class_name)?;
        let kwargs = PyDict::new(py);
        for (key, value) in fields {
            kwargs.set_item(key, value)?;
        }
        let instance = class.call((message,), Some(&kwargs))?;
        Ok(PyErr::from_value(instance))
    };
    build().unwrap_or_else(|import_failure| import_failure)
}

/// Maps a core error to `ConfigurationError` or `IntegrationError`.
pub fn to_py_err(py: Python<'_>, error: Error) -> PyErr {
    let message = error.to_string();
    match error {
        Error::Configuration { field, .. } => python_error(
            py,
            "ConfigurationError",
            &message,
            &[("field", PyString::new(py, &field).into_any())],
        ),
        Error::Integration { time, part, .. } => python_error(
            py,
            "IntegrationError",
            &message,
            &[
                ("time", PyFloat::new(py, time).into_any()),
                ("part", PyString::new(py, &part).into_any()),
            ],
        ),
        // Only a sweep cancels runs, and it raises KeyboardInterrupt itself; should a
        // cancelled run ever surface here, it is an mmac error, not the user's.
        Error::Cancelled { .. } => python_error(py, "MmacError", &message, &[]),
        Error::OutOfMemory { .. } => pyo3::exceptions::PyMemoryError::new_err(message),
    }
}

/// A caught Rust panic as `mmac.errors.MmacError`: a bug in mmac, never the user's input.
pub fn internal_error(py: Python<'_>, panic_message: &str) -> PyErr {
    let message = format!("internal error in the mmac core (please report it): {panic_message}");
    python_error(py, "MmacError", &message, &[])
}

/// Runs `f`, turning a panic into `Err(message)` so that it never unwinds into Python.
pub fn catch_panic<T>(f: impl FnOnce() -> T) -> Result<T, String> {
    catch_unwind(AssertUnwindSafe(f)).map_err(|payload| {
        payload
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| payload.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "unknown panic".to_string())
    })
}

/// Runs a binding's body so that a panic in it becomes `MmacError` instead of pyo3's
/// `PanicException` (which derives from `BaseException` and escapes `except Exception`).
pub fn guard<T>(py: Python<'_>, body: impl FnOnce() -> PyResult<T>) -> PyResult<T> {
    catch_panic(body).unwrap_or_else(|message| Err(internal_error(py, &message)))
}
