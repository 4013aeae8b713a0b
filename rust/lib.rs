//! # mmac — first and second level adaptive control of linear plants
//!
//! The numerical core of the `mmac` Python package, usable from Rust on its own.
//! A plant `ẋ_p = A_p(θ_p(t)) x_p + eₙ u` in companion form is controlled either by first level
//! model reference adaptive control (direct or indirect) or by **second level adaptation**
//! (Han & Narendra 2012): N identification models run in parallel and the weights α with
//! `Σ α_i θ_i = θ_p` are estimated from the models' errors.
//!
//! Flow: a [`scenario::Scenario`] is validated into a [`scenario::Prepared`] problem, whose
//! [`dynamics::ClosedLoop`] vector field is integrated by [`integrate`] in the loop of
//! [`simulate`], which records a decimated [`simulate::Trace`] and online [`metrics`].
//!
//! ```
//! use mmac::paper::{example1, example1_second_level};
//!
//! // The paper's Example 1 with three adaptive models, 1 s, every 10th step recorded.
//! let run = mmac::simulate::simulate(&example1(example1_second_level(true), 1.0, 10)).unwrap();
//! assert!(run.success());
//! assert_eq!(run.trace.len(), 101);
//! assert_eq!(run.trace.alpha.len(), 101 * 3);
//! ```

pub mod actuator;
pub mod after_step;
pub mod algebraic;
pub mod batch;
pub mod companion;
pub mod compiled;
pub mod constraint;
pub mod dims;
pub mod dynamics;
pub mod ensemble;
mod ensemble_plain;
pub mod error;
pub mod excitation;
pub mod integrate;
pub mod lane;
pub mod layout;
pub mod metrics;
pub mod noise;
pub mod paper;
pub mod robust;
pub mod scenario;
pub mod signal;
pub mod simulate;
pub mod svd;
pub mod switching;

#[cfg(feature = "python")]
mod python;

pub use error::{Error, Result};
