//! Runs the paper's Example 1 with adaptive models from Rust and prints the metrics.
//! `cargo run --release --example example1 [steps]` (default 30 000 steps = 30 s).
//! Also handy under `valgrind --tool=callgrind` to count instructions per step.

use mmac::scenario::{Controller, Method, Plant, ReferenceModel, Scenario};
use mmac::signal::{Primitive, Signal};

fn main() {
    let steps: usize = std::env::args()
        .nth(1)
        .map(|s| s.parse().expect("steps must be an integer"))
        .unwrap_or(30_000);
    let scenario = Scenario {
        plant: Plant {
            theta: vec![Signal::constant(5.0), Signal::constant(3.0)],
            x0: vec![1.0, 0.0],
        },
        reference: ReferenceModel {
            theta: vec![-24.0, -8.0],
            q: None,
            x0: None,
        },
        controller: Controller::SecondLevel {
            models: vec![vec![-10.0, -10.0], vec![15.0, -10.0], vec![5.0, 15.0]],
            adaptive: vec![true; 3],
            gamma: 1.0,
            alpha_gain: 1.0,
            alpha0: None,
        },
        reference_input: Signal::term(
            10.0,
            Primitive::Sine {
                omega: 1.0,
                phase: 0.0,
            },
        )
        .plus(Signal::term(
            5.0,
            Primitive::Sine {
                omega: 3.0,
                phase: 0.0,
            },
        )),
        t_final: steps as f64 * 1e-3,
        dt: 1e-3,
        record_every: 10,
        method: Method::Rk4,
        parameter_tolerance: 0.02,
        tracking_tolerance: 1e-2,
        divergence_bound: 1e8,
    };
    let run = mmac::simulate::simulate(&scenario).expect("valid scenario");
    println!("{}", run.message());
    println!("{:?}", run.metrics);
    println!(
        "{} steps in {:.3} ms: {:.1} ns per step",
        run.stats.steps,
        run.stats.wall_time * 1e3,
        run.stats.wall_time * 1e9 / run.stats.steps as f64
    );
}
