//! Input-output second level adaptation through the public Rust API: the identity
//! y = θ*ᵀω, the matching equations (y = y_m once θ̂ = θ*), identification and control from
//! u and y only.

use mmac::engine::integrate::Method;
use mmac::engine::output_loop::{run_output, OutputSimulation};
use mmac::model::scenario::Estimator;
use mmac::model::signal::Signal;
use mmac::model::transfer::{OutputBank, OutputScenario, TransferPlant, TransferReference};

/// 2(s + 3) / (s² − s + 2): unstable, minimum phase, relative degree 1.
const NUMERATOR: [f64; 2] = [2.0, 6.0];
const UNSTABLE: [f64; 3] = [1.0, -1.0, 2.0];
const STABLE: [f64; 3] = [1.0, 1.0, 2.0];

fn models() -> Vec<(Vec<f64>, Vec<f64>)> {
    vec![
        (vec![1.0, 3.0], vec![1.0, -3.0, 1.0]),
        (vec![4.0, 10.0], vec![1.0, 0.0, 4.0]),
        (vec![1.5, 8.0], vec![1.0, 1.0, 0.0]),
        (vec![3.0, 2.0], vec![1.0, -2.0, 3.0]),
        (vec![2.5, 7.0], vec![1.0, -0.5, 1.0]),
    ]
}

/// The affine weights of the plant's coefficients [b_1, b_0, a_1, a_0] over the models.
fn alpha_star(denominator: &[f64]) -> Vec<f64> {
    let models = models();
    let columns = models.len();
    let mut matrix = nalgebra::DMatrix::zeros(5, columns);
    for (i, (numerator, model_denominator)) in models.iter().enumerate() {
        let values = [
            numerator[0],
            numerator[1],
            model_denominator[1],
            model_denominator[2],
            1.0,
        ];
        for (row, value) in values.into_iter().enumerate() {
            matrix[(row, i)] = value;
        }
    }
    let target = nalgebra::DVector::from_vec(vec![
        NUMERATOR[0],
        NUMERATOR[1],
        denominator[1],
        denominator[2],
        1.0,
    ]);
    matrix.lu().solve(&target).unwrap().as_slice().to_vec()
}

fn scenario(denominator: &[f64], control: bool, estimator: Estimator) -> OutputScenario {
    let constants = |c: &[f64]| c.iter().map(|&v| Signal::constant(v)).collect();
    OutputScenario {
        plant: TransferPlant {
            numerator: constants(&NUMERATOR),
            denominator: constants(denominator),
            x0: None,
            input_disturbance: None,
        },
        // Identification only takes no reference model.
        reference: control.then(|| TransferReference {
            numerator: vec![1.0, 1.0],
            denominator: vec![1.0, 3.0, 2.0],
        }),
        controller: OutputBank {
            models: models(),
            adaptive: vec![false; 5],
            gamma: 1.0,
            alpha_gain: 10.0,
            alpha0: None,
            estimator,
            filter: None,
            control,
            min_gain: None,
            control_filter: None,
            leakage: 0.0,
            first_level: false,
        },
        reference_input: Signal::sine(1.0, 1.0, 0.0).plus(Signal::sine(1.0, 2.3, 0.0)),
        t_final: 40.0,
        dt: 1e-3,
        record_every: 100,
        method: Method::Rk4,
        parameter_tolerance: 0.02,
        tracking_tolerance: 0.01,
        divergence_bound: 1e8,
        measurement_noise: None,
    }
}

fn run(scenario: &OutputScenario) -> OutputSimulation {
    let simulation = run_output(&scenario.prepare().unwrap(), None).unwrap();
    assert!(simulation.success(), "{}", simulation.message());
    simulation
}

#[test]
fn with_the_true_weights_the_prediction_is_exact_and_the_loop_matches_the_reference_model() {
    let mut s = scenario(&UNSTABLE, true, Estimator::Differential);
    s.controller.alpha0 = Some(alpha_star(&UNSTABLE));
    s.t_final = 10.0;
    let simulation = run(&s);
    let trace = &simulation.trace;
    let largest = trace.y.iter().fold(0.0_f64, |m, y| m.max(y.abs()));
    assert!(largest > 0.1);
    for k in 0..trace.time.len() {
        assert!(trace.prediction_error[k].abs() <= 1e-9 * largest, "{k}");
        // θ̂ = θ* from the start and zero initial states: the loop is W_m exactly.
        assert!(
            (trace.y[k] - trace.y_m[k]).abs() <= 1e-8 * largest,
            "{k}: {}",
            trace.y[k] - trace.y_m[k]
        );
    }
}

#[test]
fn identification_converges_from_input_and_output() {
    let simulation = run(&scenario(
        &STABLE,
        false,
        Estimator::Forgetting { sigma: 0.0 },
    ));
    let trace = &simulation.trace;
    let last = trace.time.len() - 1;
    let numerator = &trace.identified_numerator[2 * last..];
    let denominator = &trace.identified_denominator[3 * last..];
    for (estimate, truth) in numerator
        .iter()
        .chain(denominator)
        .zip(NUMERATOR.iter().chain(&STABLE))
    {
        assert!(
            (estimate - truth).abs() <= 1e-6 * truth.abs().max(1.0),
            "{estimate} vs {truth}"
        );
    }
    let expected = alpha_star(&STABLE);
    for (alpha, star) in trace.alpha[5 * last..].iter().zip(&expected) {
        assert!((alpha - star).abs() < 1e-6, "{alpha} vs {star}");
    }
    assert!(simulation.metrics.parameter_convergence_time < 30.0);
}

#[test]
fn control_tracks_the_reference_model_with_an_unstable_plant() {
    let simulation = run(&scenario(
        &UNSTABLE,
        true,
        Estimator::Forgetting { sigma: 0.0 },
    ));
    let trace = &simulation.trace;
    let k = trace.time.len();
    let late = (k - 50..k)
        .map(|i| (trace.y[i] - trace.y_m[i]).abs())
        .fold(0.0, f64::max);
    assert!(late < 1e-3, "late |y - y_m| = {late}");
    assert!(simulation.metrics.final_parameter_error < 1e-3);
}

/// A sweep of coefficient vectors `[numerator; denominator[1:]]` through the batch engine:
/// every run's metrics are those of the same scenario run alone, bit for bit, on any number
/// of threads, and an untraced run records only its ends.
#[test]
fn a_batch_of_transfer_function_plants_equals_each_run_alone() {
    use mmac::sweep::batch::{run_batch, Batch, Engine};
    use std::sync::atomic::{AtomicBool, AtomicUsize};

    let base = {
        let mut s = scenario(&STABLE, false, Estimator::Forgetting { sigma: 0.1 });
        s.t_final = 3.0;
        s
    };
    let rows = [
        [2.0, 6.0, 1.0, 2.0],
        [2.2, 5.5, 0.5, 1.5],
        [1.8, 6.5, 1.5, 2.5],
    ];
    let theta: Vec<f64> = rows.iter().flatten().copied().collect();
    let gains = vec![5.0, 10.0, 20.0];
    let batch = Batch::new(
        base.clone(),
        vec![
            ("plant.theta".into(), theta),
            ("controller.alpha_gain".into(), gains.clone()),
        ],
        3,
        0,
        1,
    )
    .unwrap();
    let run_all = |threads| {
        let (none, done) = (AtomicBool::new(false), AtomicUsize::new(0));
        run_batch(&batch, 0..3, threads, Engine::Auto, &none, &done).unwrap()
    };
    let (one, two) = (run_all(1), run_all(2));
    for (i, row) in rows.iter().enumerate() {
        let mut alone = base.clone();
        alone.plant.numerator = row[..2].iter().map(|&v| Signal::constant(v)).collect();
        alone.plant.denominator = [1.0, row[2], row[3]]
            .iter()
            .map(|&v| Signal::constant(v))
            .collect();
        alone.controller.alpha_gain = gains[i];
        let expected = run(&alone).metrics.values().map(f64::to_bits);
        assert_eq!(
            one[i].metrics.values().map(f64::to_bits),
            expected,
            "run {i}"
        );
        assert_eq!(
            two[i].metrics.values().map(f64::to_bits),
            expected,
            "run {i}"
        );
        // Run 0 is traced (the scalar loop); the other two share an ensemble.
        assert_eq!(one[i].ensemble, i > 0);
    }
    let traced = one[0].simulation.as_ref().expect("run 0 is traced");
    assert_eq!(traced.trace.time.len(), 31);
    assert!(one[1].simulation.is_none());
    assert_eq!(batch.scenario(1).record_every, usize::MAX);
}

/// The ensemble kernel against the scalar loop, bit for bit on every instruction set this CPU
/// has: lanes differing in the plant, the gains, the memory's σ and the initial weights, for
/// each estimator and level, with a time-varying plant, σ-modification, Euler, and a lane that
/// diverges while the others go on.
#[test]
fn the_output_ensemble_equals_the_scalar_loop_bit_for_bit() {
    use mmac::engine::lane::LANES;
    use mmac::sweep::ensemble::Isa;
    use mmac::sweep::output_ensemble::{compatible, run_output_ensemble, supports};
    use std::sync::atomic::AtomicBool;

    let lane = |base: &OutputScenario, l: usize| {
        let mut s = base.clone();
        s.t_final = 2.0;
        s.record_every = usize::MAX;
        let shift = l as f64 * 0.05;
        s.plant.numerator = [2.0 + shift, 6.0 - shift]
            .iter()
            .map(|&v| Signal::constant(v))
            .collect();
        if s.plant.denominator[1].is_constant() {
            s.plant.denominator[1] = Signal::constant(s.plant.denominator[1].eval(0.0) + shift);
        }
        s.controller.gamma = 1.0 + l as f64;
        s.controller.alpha_gain = 5.0 + l as f64;
        if s.controller.models.len() > 1 {
            let mut alpha0 = vec![0.2; s.controller.models.len()];
            alpha0[0] += shift;
            alpha0[1] -= shift;
            s.controller.alpha0 = Some(alpha0);
        }
        if let Estimator::Forgetting { sigma } = &mut s.controller.estimator {
            *sigma += shift;
        }
        if s.controller.leakage > 0.0 {
            s.controller.leakage += shift;
        }
        if let Some(noise) = &mut s.measurement_noise {
            noise.seed = 11 + l as u64;
            noise.std[0] *= 1.0 + shift;
        }
        s
    };
    let mut cases: Vec<(&str, OutputScenario)> = Vec::new();
    cases.push((
        "control, fixed, differential",
        scenario(&UNSTABLE, true, Estimator::Differential),
    ));
    let mut adaptive = scenario(&UNSTABLE, true, Estimator::Forgetting { sigma: 0.1 });
    adaptive.controller.adaptive = vec![true, false, true, true, false];
    adaptive.controller.leakage = 0.01;
    cases.push(("control, hybrid, forgetting, leakage", adaptive));
    let mut noisy = scenario(&UNSTABLE, true, Estimator::Forgetting { sigma: 0.2 });
    noisy.measurement_noise = Some(mmac::model::scenario::MeasurementNoise {
        std: vec![0.01],
        seed: 0,
    });
    cases.push(("control, forgetting, noise on y", noisy));
    let mut identification = scenario(&STABLE, false, Estimator::Forgetting { sigma: 0.0 });
    identification.plant.denominator[1] = Signal::constant(1.0).plus(Signal::sine(0.3, 0.5, 0.0));
    identification.method = Method::Euler;
    cases.push(("identification, time-varying, Euler", identification));
    let mut first = scenario(&UNSTABLE, true, Estimator::Differential);
    first.controller.models = vec![(vec![2.5, 7.0], vec![1.0, 0.0, 2.0])];
    first.controller.adaptive = vec![true];
    first.controller.first_level = true;
    first.controller.gamma = 50.0;
    cases.push(("first level", first));
    let mut diverging = scenario(&UNSTABLE, false, Estimator::Differential);
    diverging.reference = None;
    cases.push(("open loop, unstable: lanes diverge", diverging));

    let cancel = AtomicBool::new(false);
    for (name, base) in &cases {
        let mut scenarios: Vec<OutputScenario> = (0..LANES - 1).map(|l| lane(base, l)).collect();
        if name.contains("diverge") {
            // Each lane its own bound, so that they stop at different steps.
            for (l, s) in scenarios.iter_mut().enumerate() {
                s.t_final = 12.0;
                s.divergence_bound = 15.0 + 5.0 * l as f64;
            }
        }
        let prepared: Vec<_> = scenarios.iter().map(|s| s.prepare().unwrap()).collect();
        assert!(
            prepared
                .iter()
                .all(|p| supports(p) && compatible(&prepared[0], p)),
            "{name}"
        );
        let scalar: Vec<_> = prepared
            .iter()
            .map(|p| run_output(p, None).unwrap())
            .collect();
        let runs: Vec<_> = prepared.iter().collect();
        for isa in Isa::available() {
            let (outcomes, _) = run_output_ensemble(&runs, &cancel, isa).unwrap();
            for (l, (outcome, alone)) in outcomes.iter().zip(&scalar).enumerate() {
                let context = format!("{name}, {isa:?}, lane {l}");
                assert_eq!(
                    outcome.metrics.values().map(f64::to_bits),
                    alone.metrics.values().map(f64::to_bits),
                    "{context}"
                );
                assert_eq!(outcome.steps, alone.stats.steps, "{context}");
                assert_eq!(
                    outcome.failure.as_ref().map(ToString::to_string),
                    alone.failure.as_ref().map(ToString::to_string),
                    "{context}"
                );
            }
        }
        if name.contains("diverge") {
            let diverged = scalar.iter().filter(|s| !s.success()).count();
            assert!(diverged >= 2, "{name}: {diverged} lanes diverged");
            let steps: Vec<usize> = scalar.iter().map(|s| s.stats.steps).collect();
            assert!(steps.windows(2).any(|w| w[0] != w[1]), "{name}: {steps:?}");
        }
    }
}
