//! The ensemble kernel runs every feature of the single-run loop, bit for bit: for each
//! feature a sweep whose lanes differ (θ_p, gains, initial states, seeds), with one lane that
//! diverges within a few steps, goes through the kernel on every instruction set this CPU has
//! and must give each run's `simulate` metrics, failure message and step count exactly. The
//! single-run loop itself, built for each instruction set too, gives the same bits on each.

use std::sync::atomic::{AtomicBool, AtomicUsize};

use mmac::engine::compiled::Compiled;
use mmac::engine::integrate::Method;
use mmac::engine::metrics::Metrics;
use mmac::engine::simulate::{run_prepared, run_prepared_on, Simulation};
use mmac::model::paper::{example1, example1_second_level, EXAMPLE1_MODELS};
use mmac::model::scenario::{
    Actuator, ArithmeticMode, Controller, Estimator, MeasurementNoise, Modification, Scenario,
    SwitchingRule, Tuning,
};
use mmac::model::signal::{Primitive, Signal};
use mmac::sweep::batch::{run_batch, Batch, Engine};
use mmac::sweep::ensemble::{self, Isa};

/// Runs per sweep: one full group of 8 and a partial one.
const RUNS: usize = 11;

/// The metrics bit for bit (NaN equals NaN: "not reached" is NaN).
fn bits(m: &Metrics) -> Vec<u64> {
    m.values().iter().map(|v| v.to_bits()).collect()
}

fn models() -> Vec<Vec<f64>> {
    EXAMPLE1_MODELS.iter().map(|m| m.to_vec()).collect()
}

fn second_level(adaptive: Vec<bool>, estimator: Estimator, simplex: bool) -> Controller {
    Controller::SecondLevel {
        adaptive_law: Default::default(),
        models: models(),
        adaptive,
        gamma: 1.5,
        alpha_gain: 3.0,
        alpha0: None,
        estimator,
        simplex_constraint: simplex,
    }
}

fn switching(tuning: Tuning) -> Controller {
    Controller::Switching {
        adaptive_law: Default::default(),
        models: models(),
        adaptive: vec![true, false, true],
        gamma: 1.0,
        rule: SwitchingRule {
            c1: 1.0,
            c2: 0.5,
            forgetting: 0.2,
            hysteresis: 0.01,
            dwell_time: 0.05,
            initial_model: 1,
            tuning,
        },
    }
}

/// Every feature the scalar loop has, by name, on Example 1 (2 s).
fn features() -> Vec<(&'static str, Scenario)> {
    let with = |controller: Controller| example1(controller, 2.0, 10);
    let base = || with(example1_second_level(true));
    let mut cases = vec![
        (
            "direct",
            with(Controller::Direct {
                adaptive_law: Default::default(),
                k0: vec![-20.0, -5.0],
                gamma: 2.0,
            }),
        ),
        (
            "indirect",
            with(Controller::Indirect {
                adaptive_law: Default::default(),
                theta0: vec![1.0, -2.0],
                gamma: 2.0,
            }),
        ),
        (
            "second_level_fixed",
            with(second_level(vec![false; 3], Estimator::Differential, false)),
        ),
        ("second_level_adaptive", base()),
        (
            "second_level_hybrid",
            with(second_level(
                vec![true, false, true],
                Estimator::Differential,
                false,
            )),
        ),
        (
            "simplex",
            with(second_level(vec![true; 3], Estimator::Differential, true)),
        ),
        (
            "forgetting",
            with(second_level(
                vec![true, false, true],
                Estimator::Forgetting { sigma: 0.2 },
                false,
            )),
        ),
        (
            "forgetting_simplex",
            with(second_level(
                vec![false; 3],
                Estimator::Forgetting { sigma: 0.0 },
                true,
            )),
        ),
        (
            "algebraic_instants",
            with(second_level(
                vec![false; 3],
                Estimator::Algebraic {
                    at: vec![0.5, 1.0, 1.5],
                    every_step: false,
                    min_singular: 1e-6,
                    pair_spacing: None,
                    sigma: 0.0,
                },
                false,
            )),
        ),
        (
            "algebraic_every_step",
            with(second_level(
                vec![false; 3],
                Estimator::Algebraic {
                    at: vec![],
                    every_step: true,
                    min_singular: 1e-6,
                    pair_spacing: None,
                    sigma: 0.0,
                },
                true,
            )),
        ),
        (
            "algebraic_pairs",
            with(second_level(
                vec![true; 3],
                Estimator::Algebraic {
                    at: vec![0.5, 1.5],
                    every_step: false,
                    min_singular: 1e-9,
                    pair_spacing: Some(0.1),
                    sigma: 0.0,
                },
                false,
            )),
        ),
        ("switching_active", with(switching(Tuning::Active))),
        ("switching_all", with(switching(Tuning::All))),
    ];
    let laws = [
        ("sigma", Modification::Sigma { sigma: 0.1 }, false),
        ("e_modification", Modification::E { sigma: 0.1 }, false),
        (
            "projection",
            Modification::Projection {
                lower: vec![-12.0, -12.0],
                upper: vec![16.0, 16.0],
            },
            false,
        ),
        ("dead_zone", Modification::DeadZone { width: 0.05 }, false),
        ("normalized", Modification::None, true),
    ];
    for (name, modification, normalized) in laws {
        let mut s = base();
        s.controller.adaptive_law_mut().modification = modification.clone();
        s.controller.adaptive_law_mut().normalized = normalized;
        cases.push((name, s));
        // The same law on direct MRAC (its box is a box on k).
        let mut d = with(Controller::Direct {
            adaptive_law: Default::default(),
            k0: vec![-10.0, -5.0],
            gamma: 2.0,
        });
        d.controller.adaptive_law_mut().modification = modification;
        d.controller.adaptive_law_mut().normalized = normalized;
        cases.push((name, d));
    }
    let mut s = base();
    s.plant.input_disturbance = Some(Signal::constant(0.2).plus(Signal::term(
        0.5,
        Primitive::Sine {
            omega: 3.0,
            phase: 0.1,
        },
    )));
    s.plant.state_disturbance = Some(vec![Signal::constant(0.05), Signal::constant(-0.1)]);
    cases.push(("disturbances", s));
    let mut s = base();
    s.plant.actuator = Some(Actuator::FirstOrder {
        time_constant: 0.02,
    });
    cases.push(("first_order_lag", s));
    let mut s = with(Controller::Direct {
        adaptive_law: Default::default(),
        k0: vec![-20.0, -5.0],
        gamma: 2.0,
    });
    s.plant.actuator = Some(Actuator::SecondOrder {
        natural_frequency: 40.0,
        damping: 0.6,
    });
    cases.push(("second_order_lag", s));
    let mut s = base();
    s.method = Method::Euler;
    cases.push(("euler", s));
    let mut s = with(switching(Tuning::Active));
    s.method = Method::Euler;
    s.plant.actuator = Some(Actuator::FirstOrder {
        time_constant: 0.05,
    });
    cases.push(("euler_switching_lag", s));
    for (name, mut s) in [
        ("noise", base()),
        (
            "noise_direct",
            with(Controller::Direct {
                adaptive_law: Default::default(),
                k0: vec![-20.0, -5.0],
                gamma: 2.0,
            }),
        ),
        ("noise_switching", with(switching(Tuning::All))),
    ] {
        s.measurement_noise = Some(MeasurementNoise {
            std: vec![0.01, 0.02],
            seed: 1,
        });
        cases.push((name, s));
    }
    cases
}

/// A sweep of `base` whose runs differ in θ_p and γ, with run 2 starting so far out that it
/// diverges within a few steps; seeded per run if the scenario is noisy.
fn sweep(base: &Scenario) -> Batch {
    let theta: Vec<f64> = (0..RUNS)
        .flat_map(|i| [5.0 + 0.7 * i as f64, 3.0 - 0.4 * i as f64])
        .collect();
    let x0: Vec<f64> = (0..RUNS)
        .flat_map(|i| {
            if i == 2 {
                [9.99e7, 0.0]
            } else {
                [1.0 + 0.1 * i as f64, 0.0]
            }
        })
        .collect();
    let gamma: Vec<f64> = (0..RUNS).map(|i| 1.0 + 0.25 * i as f64).collect();
    let batch = Batch::new(
        base.clone(),
        vec![
            ("plant.theta".into(), theta),
            ("plant.x0".into(), x0),
            ("controller.gamma".into(), gamma),
        ],
        RUNS,
        0,
        0,
    )
    .expect("valid sweep");
    if base.measurement_noise.is_some() {
        batch
            .with_seeds((0..RUNS as u64).map(|i| 100 + 7 * i).collect())
            .expect("seeds")
    } else {
        batch
    }
}

/// Every feature, once in each arithmetic.
fn features_in_both_arithmetics() -> Vec<(String, Scenario)> {
    let mut cases = Vec::new();
    for arithmetic in [ArithmeticMode::Portable, ArithmeticMode::Fast] {
        for (name, mut scenario) in features() {
            scenario.arithmetic = arithmetic;
            cases.push((format!("{name} ({arithmetic:?})"), scenario));
        }
    }
    cases
}

#[test]
fn every_feature_runs_in_the_ensemble_kernel_bit_for_bit_on_every_isa() {
    let cancel = AtomicBool::new(false);
    for (name, base) in features_in_both_arithmetics() {
        let batch = sweep(&base);
        let prepared: Vec<_> = (0..RUNS)
            .map(|run| batch.scenario(run).prepare().expect("valid run"))
            .collect();
        let compiled: Vec<Compiled> = prepared.iter().map(Compiled::of).collect();
        let runs: Vec<ensemble::Run<'_>> = prepared.iter().zip(&compiled).collect();
        let alone: Vec<_> = prepared.iter().map(run_prepared).collect();
        assert!(alone[2].failure.is_some(), "{name}: run 2 should diverge");
        assert!(
            alone.iter().filter(|s| s.failure.is_none()).count() >= RUNS - 2,
            "{name}: the other runs should mostly complete"
        );
        for isa in Isa::available() {
            for group in runs.chunks(ensemble::LANES) {
                assert!(group
                    .iter()
                    .all(|&run| ensemble::supports(run.0) && ensemble::compatible(group[0], run)));
            }
            let mut outcomes = Vec::new();
            for group in runs.chunks(ensemble::LANES) {
                let (lanes, _) =
                    ensemble::run_ensemble(group, &cancel, isa).expect("not cancelled");
                outcomes.extend(lanes);
            }
            // The single-run loop on the same instruction set (a fast run computes portably
            // on the baseline one, which has no FMA).
            let alone: Vec<_> = prepared
                .iter()
                .map(|p| run_prepared_on(p, None, isa))
                .collect();
            for (run, (outcome, scalar)) in outcomes.iter().zip(&alone).enumerate() {
                let at = format!("{name}, {isa:?}, run {run}");
                assert_eq!(bits(&outcome.metrics), bits(&scalar.metrics), "{at}");
                assert_eq!(outcome.steps, scalar.stats.steps, "{at}");
                assert_eq!(
                    outcome.failure.as_ref().map(ToString::to_string),
                    scalar.failure.as_ref().map(ToString::to_string),
                    "{at}"
                );
            }
        }
    }
}

/// Every recorded number of a run and its metrics, as bits.
fn record_bits(simulation: &Simulation) -> Vec<u64> {
    let t = &simulation.trace;
    [
        &t.time,
        &t.x_p,
        &t.x_m,
        &t.theta_hat,
        &t.theta_p,
        &t.u,
        &t.alpha,
        &t.theta_models,
        &t.k,
        &t.e_matrix_min_singular,
    ]
    .iter()
    .flat_map(|values| values.iter().map(|v| v.to_bits()))
    .chain(bits(&simulation.metrics))
    .collect()
}

/// Portable runs give the same bits on every instruction set; fast runs too on every one with
/// FMA, and on the baseline build (no FMA) exactly the portable bits.
#[test]
fn the_single_run_loop_gives_the_same_bits_on_every_isa() {
    for (name, base) in features_in_both_arithmetics() {
        let batch = sweep(&base);
        for run in [0, 2, 5] {
            let mut scenario = batch.scenario(run);
            scenario.record_every = 7;
            let prepared = scenario.prepare().expect("valid run");
            let portable = Scenario {
                arithmetic: ArithmeticMode::Portable,
                ..scenario.clone()
            }
            .prepare()
            .expect("valid run");
            let baseline = run_prepared_on(&prepared, None, Isa::Baseline);
            let portable = run_prepared_on(&portable, None, Isa::Baseline);
            assert_eq!(
                record_bits(&baseline),
                record_bits(&portable),
                "{name}, baseline"
            );
            let best = run_prepared_on(&prepared, None, Isa::available()[0]);
            for isa in Isa::available() {
                let simulation = run_prepared_on(&prepared, None, isa);
                let expected = if isa == Isa::Baseline {
                    &baseline
                } else {
                    &best
                };
                let at = format!("{name}, {isa:?}, run {run}");
                assert_eq!(record_bits(&simulation), record_bits(expected), "{at}");
                assert_eq!(simulation.message(), expected.message(), "{at}");
                assert_eq!(simulation.log, expected.log, "{at}");
            }
            if scenario.arithmetic == ArithmeticMode::Portable {
                assert_eq!(
                    record_bits(&best),
                    record_bits(&baseline),
                    "{name}, run {run}"
                );
            }
        }
    }
}

#[test]
fn a_sweep_of_every_feature_goes_through_the_ensemble_and_equals_the_scalar_engine() {
    let (cancel, done) = (AtomicBool::new(false), AtomicUsize::new(0));
    for (name, base) in features_in_both_arithmetics() {
        let batch = sweep(&base);
        let scalar = run_batch(&batch, 0..RUNS, 1, Engine::Scalar, &cancel, &done).unwrap();
        let auto = run_batch(&batch, 0..RUNS, 2, Engine::Auto, &cancel, &done).unwrap();
        assert!(auto.iter().all(|s| s.ensemble), "{name}");
        for (run, (a, e)) in scalar.iter().zip(&auto).enumerate() {
            assert_eq!(bits(&a.metrics), bits(&e.metrics), "{name}, run {run}");
            assert_eq!(
                (a.steps, &a.failure),
                (e.steps, &e.failure),
                "{name}, run {run}"
            );
        }
    }
}

#[test]
fn runs_of_different_structure_are_not_packed_together() {
    let base = example1(example1_second_level(true), 1.0, 10);
    let mut sigma = base.clone();
    sigma.controller.adaptive_law_mut().modification = Modification::Sigma { sigma: 0.1 };
    let mut lagged = base.clone();
    lagged.plant.actuator = Some(Actuator::FirstOrder {
        time_constant: 0.02,
    });
    let mut noisy = base.clone();
    noisy.measurement_noise = Some(MeasurementNoise {
        std: vec![0.01, 0.01],
        seed: 3,
    });
    let fast = Scenario {
        arithmetic: ArithmeticMode::Fast,
        ..base.clone()
    };
    let prepared: Vec<_> = [&base, &sigma, &lagged, &noisy, &fast]
        .iter()
        .map(|s| s.prepare().unwrap())
        .collect();
    let compiled: Vec<Compiled> = prepared.iter().map(Compiled::of).collect();
    let run = |i: usize| (&prepared[i], &compiled[i]);
    assert!(ensemble::compatible(run(0), run(0)));
    for other in 1..5 {
        assert!(!ensemble::compatible(run(0), run(other)), "case {other}");
    }
}
