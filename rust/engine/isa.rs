//! The instruction sets the hot loops are compiled for, and which one this CPU runs.
//!
//! The single-run loop (`simulate.rs`) and the ensemble kernels (`sweep/ensemble.rs`,
//! `sweep/output_ensemble.rs`) are compiled more than once — for AVX-512, for AVX2 and for
//! baseline x86-64 (SSE2) — and the best build the CPU supports is picked at run time, so one
//! wheel runs anywhere and uses the vector width the CPU has. Without fused multiply-add and
//! without reassociation every build computes the same IEEE operations in the same order, so
//! the choice never changes a number (tested).

/// An instruction set the loops are built for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Isa {
    Avx512,
    Avx2,
    Baseline,
}

impl Isa {
    /// Every instruction set this CPU runs, best first (for tests and benchmarks).
    pub fn available() -> Vec<Isa> {
        let mut isas = Vec::new();
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f") {
                isas.push(Isa::Avx512);
            }
            if std::arch::is_x86_feature_detected!("avx2") {
                isas.push(Isa::Avx2);
            }
        }
        isas.push(Isa::Baseline);
        isas
    }
}

/// The best instruction set this CPU runs, unless the environment variable `MMAC_SIMD` asks
/// for a lesser one (`avx2` or `baseline`; for tests and benchmarks: every build gives the
/// same numbers). A request the CPU cannot honour falls back to what it can.
pub fn isa() -> Isa {
    // 2: anything, 1: up to AVX2, 0: baseline.
    let ceiling = match std::env::var("MMAC_SIMD").as_deref() {
        Ok("baseline") => 0,
        Ok("avx2") => 1,
        _ => 2,
    };
    #[cfg(target_arch = "x86_64")]
    {
        if ceiling >= 2 && std::arch::is_x86_feature_detected!("avx512f") {
            return Isa::Avx512;
        }
        if ceiling >= 1 && std::arch::is_x86_feature_detected!("avx2") {
            return Isa::Avx2;
        }
    }
    let _ = ceiling;
    Isa::Baseline
}
