//! Runs the paper's Example 1 with adaptive models from Rust and prints the metrics.
//! `cargo run --release --example example1 [steps]` (default 30 000 steps = 30 s).
//! Also handy under `valgrind --tool=callgrind` to count instructions per step.

use mmac::model::paper::{example1, example1_second_level};

fn main() {
    let steps: usize = std::env::args()
        .nth(1)
        .map(|s| s.parse().expect("steps must be an integer"))
        .unwrap_or(30_000);
    let scenario = example1(example1_second_level(true), steps as f64 * 1e-3, 10);
    let run = mmac::engine::simulate::simulate(&scenario).expect("valid scenario");
    println!("{}", run.message());
    println!("{:?}", run.metrics);
    println!(
        "{} steps in {:.3} ms: {:.1} ns per step",
        run.stats.steps,
        run.stats.wall_time * 1e3,
        run.stats.wall_time * 1e9 / run.stats.steps as f64
    );
}
