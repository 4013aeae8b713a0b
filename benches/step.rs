//! ns per RK4 step of one run of the core, at (n, N) = (2, 3) and (4, 5) with adaptive models,
//! fixed models and first level control (adaptive models in both arithmetics: `_fast` is fused
//! multiply-add). Criterion reports the time of one 10 000-step run;
//! divide by 10 000 for ns per step (the throughput line shows steps per second). The
//! `ensemble` group times 8 runs of 10 000 steps on one thread through the batch engine, with
//! the SIMD ensemble kernel and with the scalar loop (throughput: run-steps per second); the
//! `example1_adaptive_2_3` group times the vector field and one RK4 step alone; the
//! `robust_run_10k_steps` group times one run at (2, 3) with each robustness extra (their own
//! sized loops) next to the plain one.
//!
//! Run with `cargo bench --bench step`.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use mmac::engine::dims::Fixed;
use mmac::engine::dynamics::ClosedLoop;
use mmac::engine::integrate::{GridTime, Method, Stepper, System};
use mmac::engine::simulate::{run_prepared, run_prepared_dynamic};
use mmac::model::scenario::{Actuator, ArithmeticMode, Modification, Scenario};
use mmac::model::signal::Signal;
use mmac::sweep::batch::{run_batch, Batch, Engine};
use std::sync::atomic::{AtomicBool, AtomicUsize};

mod common;

const STEPS: usize = 10_000;

fn scenario(n: usize, controller: &str) -> Scenario {
    common::scenario(n, controller, STEPS, 10)
}

/// `scenario` with fused multiply-add.
fn fast(scenario: Scenario) -> Scenario {
    Scenario {
        arithmetic: ArithmeticMode::Fast,
        ..scenario
    }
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
                let fast = fast(scenario(n, controller))
                    .prepare()
                    .expect("valid scenario");
                group.bench_function(BenchmarkId::new("fixed_size_fast", &id), |b| {
                    b.iter(|| run_prepared(&fast))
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
        for (name, base, engine) in [
            ("ensemble", scenario(n, "adaptive"), Engine::Auto),
            ("ensemble_fast", fast(scenario(n, "adaptive")), Engine::Auto),
            ("scalar", scenario(n, "adaptive"), Engine::Scalar),
        ] {
            let theta = common::plant_thetas(n, 8);
            let batch =
                Batch::new(base, vec![("plant.theta".into(), theta)], 8, 0, 0).expect("valid");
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

/// The vector field alone and one RK4 step alone, Example 1 with adaptive models (2, 3).
fn robust_runs(c: &mut Criterion) {
    let mut group = c.benchmark_group("robust_run_10k_steps");
    group.throughput(Throughput::Elements(STEPS as u64));
    let plain = scenario(2, "adaptive");
    let mut sigma = plain.clone();
    sigma.controller.adaptive_law_mut().modification = Modification::Sigma { sigma: 0.1 };
    let mut lag = plain.clone();
    lag.plant.actuator = Some(Actuator::FirstOrder {
        time_constant: 0.02,
    });
    lag.plant.input_disturbance = Some(Signal::constant(-0.5));
    let switching = scenario(2, "switching");
    for (name, scenario) in [
        ("plain", plain),
        ("sigma", sigma),
        ("lag_and_disturbance", lag),
        ("switching", switching),
    ] {
        let prepared = scenario.prepare().expect("valid scenario");
        group.bench_function(name, |b| b.iter(|| run_prepared(&prepared)));
    }
    group.finish();
}

fn right_hand_side_and_step(c: &mut Criterion) {
    let prepared = scenario(2, "adaptive").prepare().expect("valid scenario");
    let mut system = ClosedLoop::new(&prepared, Fixed::<2, 3>);
    let mut inputs = system.new_inputs();
    system.inputs(GridTime::step_start(0, 1e-3), &mut inputs);
    let x = prepared.x0.clone();
    let mut dx = vec![0.0; x.len()];
    let mut group = c.benchmark_group("example1_adaptive_2_3");
    group.bench_function("right_hand_side", |b| {
        b.iter(|| {
            system.derivative(
                std::hint::black_box(&inputs),
                std::hint::black_box(&x),
                &mut dx,
            )
        })
    });
    let mut stepper = Stepper::new(&mut system, Method::Rk4, 1e-3, x, inputs);
    let mut k = 0u64;
    group.bench_function("rk4_step", |b| {
        b.iter(|| {
            // Always from the same state: only the step is timed.
            stepper.advance(&mut system, std::hint::black_box(k));
            k += 1;
        })
    });
    group.finish();
}

criterion_group!(
    benches,
    single_run,
    ensemble,
    robust_runs,
    right_hand_side_and_step
);
criterion_main!(benches);
