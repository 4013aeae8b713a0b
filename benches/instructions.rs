//! One workload of a given number of steps, for counting instructions under callgrind
//! (`benches/python/instructions.py` runs it at two step counts and divides the difference, so
//! set-up and tear-down cancel). Instruction counts are exact and repeatable where wall time on
//! a shared machine is not: they are the regression gate next to criterion's timings.
//!
//! Usage: `instructions <workload> <n> <controller> <steps>` with workload `run` (one
//! `run_prepared`, recording every 100th step, as `mmac.simulate` does in
//! `benches/python/compare.py`), `step` (`Stepper::advance` alone, built for the instruction
//! set `simulate` picks) or
//! `ensemble` (8 runs through the batch engine on one thread: the SIMD kernel, or the scalar
//! loop with `MMAC_ENGINE=scalar`), n ∈ {2, 4, 6} and controller ∈ {adaptive, fixed, noise, indirect,
//! simplex, projection, switching} (`common::scenario`);
//! `MMAC_ARITHMETIC=fast` runs with fused multiply-add.

use std::hint::black_box;
use std::sync::atomic::{AtomicBool, AtomicUsize};

use mmac::engine::arithmetic::{Arithmetic, Fused, Portable};
use mmac::engine::compiled::Compiled;
use mmac::engine::dims::{Dims, Fixed};
use mmac::engine::dynamics::ClosedLoop;
use mmac::engine::integrate::{Method, Stepper};
use mmac::engine::simulate::run_prepared;
use mmac::model::scenario::{ArithmeticMode, Prepared};
use mmac::sweep::batch::{run_batch, Batch, Engine};

mod common;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [workload, n, controller, steps] = args.as_slice() else {
        eprintln!("usage: instructions <run|step|ensemble> <n> <controller> <steps>");
        std::process::exit(2);
    };
    let n: usize = n.parse().expect("n is a number");
    let steps: usize = steps.parse().expect("steps is a number");
    let mut scenario = common::scenario(n, controller, steps, 100);
    if std::env::var("MMAC_ARITHMETIC").as_deref() == Ok("fast") {
        scenario.arithmetic = ArithmeticMode::Fast;
    }
    match workload.as_str() {
        "run" => {
            let prepared = scenario.prepare().expect("valid scenario");
            let simulation = run_prepared(&prepared);
            assert!(simulation.success(), "{}", simulation.message());
            black_box(simulation);
        }
        "step" => {
            let prepared = scenario.prepare().expect("valid scenario");
            match (n, prepared.layout.n_models()) {
                (2, 3) => steps_dispatched(&prepared, Fixed::<2, 3>, steps),
                (4, 5) => steps_dispatched(&prepared, Fixed::<4, 5>, steps),
                (2, 0) => steps_dispatched(&prepared, Fixed::<2, 0>, steps),
                (4, 0) => steps_dispatched(&prepared, Fixed::<4, 0>, steps),
                sizes => panic!("no fixed-size step for {sizes:?}"),
            }
        }
        "ensemble" => {
            let mut scenario = scenario;
            scenario.record_every = steps;
            let batch = Batch::new(
                scenario,
                vec![("plant.theta".into(), common::plant_thetas(n, 8))],
                8,
                0,
                0,
            )
            .expect("valid batch");
            let engine = match std::env::var("MMAC_ENGINE").as_deref() {
                Ok("scalar") => Engine::Scalar,
                _ => Engine::Auto,
            };
            let results = run_batch(
                &batch,
                0..8,
                1,
                engine,
                &AtomicBool::new(false),
                &AtomicUsize::new(0),
            )
            .expect("the batch runs");
            black_box(results);
        }
        other => panic!("unknown workload {other:?}"),
    }
}

/// [`steps_only`] built as `mmac.simulate` builds its loop on this CPU: for AVX2 (portable) or
/// for AVX2 and FMA (fast), the baseline build without AVX2.
fn steps_dispatched<D: Dims>(prepared: &Prepared, dims: D, steps: usize) {
    let avx2 = std::arch::is_x86_feature_detected!("avx2");
    let fma = avx2 && std::arch::is_x86_feature_detected!("fma");
    match prepared.scenario.arithmetic {
        // SAFETY: the CPU has AVX2 and FMA (checked).
        ArithmeticMode::Fast if fma => unsafe { steps_fused(prepared, dims, steps) },
        // SAFETY: the CPU has AVX2 (checked).
        _ if avx2 => unsafe { steps_avx2(prepared, dims, steps) },
        _ => steps_only::<D, Portable>(prepared, dims, steps),
    }
}

#[target_feature(enable = "avx2")]
unsafe fn steps_avx2<D: Dims>(prepared: &Prepared, dims: D, steps: usize) {
    steps_only::<D, Portable>(prepared, dims, steps)
}

#[target_feature(enable = "avx2,fma")]
unsafe fn steps_fused<D: Dims>(prepared: &Prepared, dims: D, steps: usize) {
    steps_only::<D, Fused>(prepared, dims, steps)
}

/// `steps` RK4 steps of the vector field alone (no metrics, checks or record), each from the
/// state the last one reached.
#[inline(always)]
fn steps_only<D: Dims, A: Arithmetic>(prepared: &Prepared, dims: D, steps: usize) {
    let compiled = Compiled::of(prepared);
    let mut system: ClosedLoop<D, f64, A> = ClosedLoop::from_runs(&[(prepared, &compiled)], dims);
    let inputs = system.new_inputs();
    let mut stepper = Stepper::new(&mut system, Method::Rk4, 1e-3, prepared.x0.clone(), inputs);
    for k in 0..steps {
        stepper.advance(&mut system, black_box(k as u64));
        stepper.accept();
    }
    black_box(stepper.x());
}
