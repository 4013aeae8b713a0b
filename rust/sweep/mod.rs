//! Many runs: per-run overrides, scheduling over threads, the SIMD ensemble kernel, and what a
//! scenario family provides for them.

pub mod batch;
pub mod ensemble;
pub mod family;
mod lane_rules;
pub mod output_ensemble;
