//! A sweep of Example 1 over plants from its box, from Rust, timed per run-step:
//! `cargo run --release --example sweep [runs] [steps] [threads] [scalar|auto]`
//! (defaults 800 runs of 30 000 steps on all cores with the ensemble kernel). Also handy
//! under `valgrind --tool=callgrind` to count instructions per run-step.

use std::sync::atomic::{AtomicBool, AtomicUsize};
use std::time::Instant;

use mmac::model::paper::{example1, example1_second_level};
use mmac::sweep::batch::{run_batch, Batch, Engine};

fn main() {
    let arg = |i: usize, default: usize| {
        std::env::args()
            .nth(i)
            .map(|s| s.parse().expect("runs, steps and threads are integers"))
            .unwrap_or(default)
    };
    let (runs, steps, threads) = (arg(1, 800), arg(2, 30_000), arg(3, 0));
    let engine = match std::env::args().nth(4).as_deref() {
        Some("scalar") => Engine::Scalar,
        _ => Engine::Auto,
    };
    let base = example1(example1_second_level(true), steps as f64 * 1e-3, 10);
    // Plants spread over [0, 10] x [0, 6] on a deterministic low-discrepancy sequence.
    let theta: Vec<f64> = (0..runs)
        .flat_map(|i| {
            let golden = 0.618_033_988_749_895;
            [
                10.0 * ((i as f64 * golden) % 1.0),
                6.0 * ((i as f64 * golden * golden) % 1.0),
            ]
        })
        .collect();
    let batch = Batch::new(base, vec![("plant.theta".into(), theta)], runs, 0, 0).expect("valid");
    let started = Instant::now();
    let summaries = run_batch(
        &batch,
        0..runs,
        threads,
        engine,
        &AtomicBool::new(false),
        &AtomicUsize::new(0),
    )
    .expect("valid");
    let wall = started.elapsed().as_secs_f64();
    let failed = summaries.iter().filter(|s| s.failure.is_some()).count();
    println!(
        "{runs} runs x {steps} steps ({engine:?}, {threads} threads): {:.3} s, {:.1} ns per run-step, {failed} failed",
        wall,
        wall * 1e9 / (runs * steps) as f64
    );
}
