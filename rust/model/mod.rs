//! The description of a run: the scenario types, signals, the paper's examples, and their validation.

pub mod paper;
pub mod scenario;
pub mod signal;
