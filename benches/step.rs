//! ns per RK4 step of one run of the core, at (n, N) = (2, 3) and (4, 5) with adaptive models,
//! fixed models and first level control. Criterion reports the time of one 10 000-step run;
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
use mmac::model::paper::{example1, EXAMPLE1_MODELS, EXAMPLE1_THETA_M, EXAMPLE1_THETA_P};
use mmac::model::scenario::{Actuator, Controller, Modification, Scenario, SwitchingRule, Tuning};
use mmac::model::signal::Signal;
use mmac::sweep::batch::{run_batch, Batch, Engine};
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
        "adaptive" | "fixed" => {
            Controller::second_level(models, vec![controller == "adaptive"; n_models])
        }
        _ => Controller::Indirect {
            theta0: vec![0.0; n],
            gamma: 1.0,
            adaptive_law: Default::default(),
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
    let mut switching = plain.clone();
    switching.controller = Controller::Switching {
        models: EXAMPLE1_MODELS.iter().map(|m| m.to_vec()).collect(),
        adaptive: vec![true; 3],
        gamma: 1.0,
        adaptive_law: Default::default(),
        rule: SwitchingRule {
            c1: 1.0,
            c2: 1.0,
            forgetting: 1.0,
            hysteresis: 1e-4,
            dwell_time: 0.0,
            initial_model: 0,
            tuning: Tuning::Active,
        },
    };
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
