//! The description of a run: the scenario types (state feedback in `scenario.rs`, input-output
//! in `transfer.rs`), signals, the paper's examples, and their validation.

pub mod paper;
pub mod scenario;
pub mod signal;
pub mod transfer;
