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
//! use mmac::scenario::{Controller, Method, Plant, ReferenceModel, Scenario};
//! use mmac::signal::{Primitive, Signal};
//!
//! let scenario = Scenario {
//!     plant: Plant { theta: vec![Signal::constant(5.0), Signal::constant(3.0)], x0: vec![1.0, 0.0] },
//!     reference: ReferenceModel { theta: vec![-24.0, -8.0], q: None, x0: None },
//!     controller: Controller::SecondLevel {
//!         models: vec![vec![-10.0, -10.0], vec![15.0, -10.0], vec![5.0, 15.0]],
//!         adaptive: vec![false; 3],
//!         gamma: 1.0,
//!         alpha_gain: 1.0,
//!         alpha0: None,
//!     },
//!     reference_input: Signal::term(10.0, Primitive::Sine { omega: 1.0, phase: 0.0 }),
//!     t_final: 1.0,
//!     dt: 1e-3,
//!     record_every: 10,
//!     method: Method::Rk4,
//!     parameter_tolerance: 0.02,
//!     tracking_tolerance: 1e-2,
//!     divergence_bound: 1e8,
//! };
//! let run = mmac::simulate::simulate(&scenario).unwrap();
//! assert!(run.success());
//! assert_eq!(run.trace.len(), 101);
//! ```

pub mod companion;
pub mod dims;
pub mod dynamics;
pub mod error;
pub mod integrate;
pub mod layout;
pub mod metrics;
pub mod scenario;
pub mod signal;
pub mod simulate;

#[cfg(feature = "python")]
mod python;

pub use error::{Error, Result};
