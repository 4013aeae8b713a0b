//! Many runs: per-run overrides, scheduling over threads, the SIMD ensemble kernel.

pub mod batch;
pub mod ensemble;
