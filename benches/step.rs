//! ns per RK4 step of one run of the core, at (n, N) = (2, 3) and (4, 5) with adaptive models,
//! fixed models and first level control. Criterion reports the time of one 10 000-step run;
//! divide by 10 000 for ns per step (the throughput line shows steps per second). The
//! `ensemble` group times 8 runs of 10 000 steps on one thread through the batch engine, with
//! the SIMD ensemble kernel and with the scalar loop (throughput: run-steps per second).
//!
//! Run with `cargo bench --bench step`.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use mmac::batch::{run_batch, Batch, Engine};
use mmac::paper::{example1, EXAMPLE1_MODELS, EXAMPLE1_THETA_M, EXAMPLE1_THETA_P};
use mmac::scenario::{Controller, Estimator, Scenario};
use mmac::signal::Signal;
use mmac::simulate::{run_prepared, run_prepared_dynamic};
use std::sync::atomic::{AtomicBool, AtomicUsize};

const STEPS: usize = 10_000;

/// Example 1 of the paper for n = 2; a fourth-order analogue (same input) for n = 4.
fn scenario(n: usize, controller: &str) -> Scenario {
    let (theta_p, theta_m, models): (Vec<f64>, Vec<f64>, Vec<Vec<f64>>) = match n {
        2 => (
            EXAMPLE1_THETA_P.to_vec(),
            EXAMPLE1_THETA_M.to_vec(),
            EXAMPLE1_MODELS.iter().map(|m| m.to_vec()).collect(),
        ),
        4 => (
            vec![1.0, 2.0, 3.0, 4.0],
            vec![-1.0, -4.0, -6.0, -4.0],
            (0..5)
                .map(|i| (0..4).map(|j| if i == j { 8.0 } else { -2.0 }).collect())
                .collect(),
        ),
        _ => unreachable!(),
    };
    let n_models = models.len();
    let controller = match controller {
        "adaptive" | "fixed" => Controller::SecondLevel {
            models,
            adaptive: vec![controller == "adaptive"; n_models],
            gamma: 1.0,
            alpha_gain: 1.0,
            alpha0: None,
            estimator: Estimator::Differential,
            simplex_constraint: false,
        },
        _ => Controller::Indirect {
            theta0: vec![0.0; n],
            gamma: 1.0,
        },
    };
    let mut scenario = example1(controller, STEPS as f64 * 1e-3, 10);
    if n == 4 {
        scenario.plant.theta = theta_p.into_iter().map(Signal::constant).collect();
        scenario.plant.x0 = vec![1.0, 0.0, 0.0, 0.0];
        scenario.reference.theta = theta_m;
    }
    scenario
}

fn single_run(c: &mut Criterion) {
    let mut group = c.benchmark_group("rk4_run_10k_steps");
    group.throughput(Throughput::Elements(STEPS as u64));
    for n in [2, 4] {
        for controller in ["adaptive", "fixed", "indirect"] {
            let prepared = scenario(n, controller).prepare().expect("valid scenario");
            let id = format!("n{n}_N{}_{controller}", prepared.layout.n_models());
            group.bench_function(BenchmarkId::new("fixed_size", &id), |b| {
                b.iter(|| run_prepared(&prepared))
            });
            if controller == "adaptive" {
                group.bench_function(BenchmarkId::new("runtime_size", &id), |b| {
                    b.iter(|| run_prepared_dynamic(&prepared))
                });
            }
        }
    }
    group.finish();
}

fn ensemble(c: &mut Criterion) {
    let mut group = c.benchmark_group("batch_8_runs_10k_steps_1_thread");
    group.throughput(Throughput::Elements(8 * STEPS as u64));
    for n in [2, 4] {
        let base = scenario(n, "adaptive");
        let theta: Vec<f64> = (0..8 * n).map(|i| 1.0 + 0.25 * (i % 7) as f64).collect();
        let batch = Batch::new(base, vec![("plant.theta".into(), theta)], 8, 0, 0).expect("valid");
        for (name, engine) in [("ensemble", Engine::Auto), ("scalar", Engine::Scalar)] {
            let id = format!("n{n}_adaptive_{name}");
            group.bench_function(BenchmarkId::new("run_batch", &id), |b| {
                b.iter(|| {
                    run_batch(
                        &batch,
                        0..8,
                        1,
                        engine,
                        &AtomicBool::new(false),
                        &AtomicUsize::new(0),
                    )
                })
            });
        }
    }
    group.finish();
}

criterion_group!(benches, single_run, ensemble);
criterion_main!(benches);
