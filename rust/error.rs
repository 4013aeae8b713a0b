//! The one error type of the core, with structured fields so that the Python layer can map each
//! variant to one exception class without parsing messages.

use thiserror::Error;

/// Everything that can go wrong in the core.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum Error {
    /// The scenario is malformed: `field` names the offending input by its dotted path
    /// (e.g. `controller.models[2]`), `message` says what was expected and what was given.
    #[error("{field}: {message}")]
    Configuration { field: String, message: String },

    /// The integration left the admissible region: a state component became non-finite or
    /// exceeded the divergence bound at `time` (seconds); `part` names the component
    /// (e.g. `x_models[1][0]`).
    #[error("simulation diverged at t = {time}: {part} = {value} ({reason})")]
    Integration {
        time: f64,
        part: String,
        value: f64,
        reason: String,
    },

    /// The run was stopped from outside (a sweep interrupted by Ctrl-C) at step time `time`.
    #[error("run cancelled at t = {time}")]
    Cancelled { time: f64 },

    /// An allocation the core asked for up front (a run's whole record) was refused by the
    /// system: `what` names it, `bytes` is its size. Python sees a `MemoryError`.
    #[error("not enough memory for {what} ({bytes} bytes)")]
    OutOfMemory { what: String, bytes: usize },
}

impl Error {
    /// Shorthand for a configuration error.
    pub fn config(field: impl Into<String>, message: impl Into<String>) -> Self {
        Error::Configuration {
            field: field.into(),
            message: message.into(),
        }
    }
}

/// Result alias used across the core.
pub type Result<T> = std::result::Result<T, Error>;

/// Fails with a configuration error naming `field` unless every value is finite.
pub fn require_finite(field: &str, values: &[f64]) -> Result<()> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(i) => Err(Error::config(
            format!("{field}[{i}]"),
            format!("expected a finite number, got {}", values[i]),
        )),
    }
}

/// Fails with a configuration error naming `field` unless `value` is a finite number ≥ 0.
pub fn require_nonnegative_number(field: &str, value: f64) -> Result<()> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(Error::config(
            field,
            format!("expected a finite number >= 0, got {value}"),
        ))
    }
}

/// Fails with a configuration error naming `field` unless the scalar `value` is finite.
pub fn require_finite_scalar(field: &str, value: f64) -> Result<()> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(Error::config(
            field,
            format!("expected a finite number, got {value}"),
        ))
    }
}

/// Fails with a configuration error naming `field` unless `values` has `expected` entries.
pub fn require_len(field: &str, values: &[f64], expected: usize) -> Result<()> {
    if values.len() == expected {
        Ok(())
    } else {
        Err(Error::config(
            field,
            format!(
                "expected shape ({expected},), got shape ({},)",
                values.len()
            ),
        ))
    }
}
