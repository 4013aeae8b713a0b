//! # mmac — first and second level adaptive control of linear plants
//!
//! The numerical core of the `mmac` Python package, usable from Rust on its own.
//! A plant `ẋ_p = A_p(θ_p(t)) x_p + eₙ u` in companion form is controlled either by first level
//! model reference adaptive control (direct or indirect) or by **second level adaptation**
//! (Han & Narendra 2012): N identification models run in parallel and the weights α with
//! `Σ α_i θ_i = θ_p` are estimated from the models' errors.
//!
//! The crate is grouped by domain, in the order data flows:
//!
//! * [`model`]: a [`model::scenario::Scenario`] (plant, reference model, controller with its
//!   adaptive law, signals) is validated — the one validator — into a
//!   [`model::scenario::Prepared`] problem;
//! * [`engine`]: [`engine::compiled::Compiled`] reads the controller once; the
//!   [`engine::dynamics::ClosedLoop`] vector field, generic over the [`engine::lane::Lane`]
//!   type (one run or eight), is integrated by [`engine::integrate`] in the loop of
//!   [`engine::simulate`], with the ordered [`engine::after_step`] operations, online
//!   [`engine::metrics`] and a decimated [`engine::simulate::Trace`];
//! * [`laws`]: robust first level laws, the algebraic α estimator, the simplex constraint,
//!   switching and tuning — the pieces the vector field and the after-step pipeline call;
//! * [`sweep`]: many runs with per-run overrides ([`sweep::batch`]) over threads, eight at a
//!   time in SIMD lanes ([`sweep::ensemble`]);
//! * [`linalg`]: companion-form linear algebra; [`error`]: the one error type;
//! * `python` (feature `python`): the only pyo3 code.
//!
//! ```
//! use mmac::model::paper::{example1, example1_second_level};
//!
//! // The paper's Example 1 with three adaptive models, 1 s, every 10th step recorded.
//! let run = mmac::engine::simulate::simulate(&example1(example1_second_level(true), 1.0, 10)).unwrap();
//! assert!(run.success());
//! assert_eq!(run.trace.len(), 101);
//! assert_eq!(run.trace.alpha.len(), 101 * 3);
//! ```

pub mod engine;
pub mod error;
pub mod laws;
pub mod linalg;
pub mod model;
pub mod sweep;

#[cfg(feature = "python")]
mod python;

pub use error::{Error, Result};
