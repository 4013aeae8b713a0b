//! Integration tests of the engine through its public API: agreement with fixtures written by
//! the NumPy reference (`tests/data/make_fixtures.py`), the fixed-size and runtime-size loops
//! agreeing, the identities of the theory, divergence reports and configuration errors.

use std::path::PathBuf;

use mmac::engine::simulate::{run_prepared, run_prepared_dynamic, simulate, Simulation};
use mmac::model::paper::{example1, example1_second_level, EXAMPLE1_MODELS};
use mmac::model::scenario::{Controller, Estimator, Scenario};
use mmac::model::signal::{Primitive, Signal};
use mmac::Error;

const MODELS: [[f64; 2]; 3] = EXAMPLE1_MODELS;

fn second_level(adaptive: bool) -> Controller {
    example1_second_level(adaptive)
}

/// Columns of a fixture CSV by header name.
struct Fixture {
    names: Vec<String>,
    rows: Vec<Vec<f64>>,
}

impl Fixture {
    fn load(name: &str) -> Fixture {
        let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("tests/data")
            .join(format!("example1_{name}.csv"));
        let text = std::fs::read_to_string(&path).expect("fixture present");
        let mut lines = text.lines();
        let names = lines.next().unwrap().split(',').map(String::from).collect();
        let rows = lines
            .map(|line| line.split(',').map(|v| v.parse().unwrap()).collect())
            .collect();
        Fixture { names, rows }
    }

    fn column(&self, name: &str) -> Vec<f64> {
        let j = self.names.iter().position(|n| n == name).expect("column");
        self.rows.iter().map(|row| row[j]).collect()
    }
}

fn assert_close(name: &str, actual: &[f64], expected: &[f64], relative: f64) {
    assert_eq!(actual.len(), expected.len(), "{name}: lengths");
    let scale = expected.iter().fold(1e-12_f64, |m, v| m.max(v.abs()));
    let worst = actual
        .iter()
        .zip(expected)
        .fold(0.0_f64, |m, (a, b)| m.max((a - b).abs()));
    assert!(
        worst <= relative * scale,
        "{name}: max deviation {worst:e} (scale {scale:e})"
    );
}

fn column(values: &[f64], width: usize, j: usize) -> Vec<f64> {
    values.iter().skip(j).step_by(width).copied().collect()
}

fn check_against_fixture(name: &str, run: &Simulation) {
    let fixture = Fixture::load(name);
    assert_close("time", &run.trace.time, &fixture.column("time"), 1e-15);
    assert_close("u", &run.trace.u, &fixture.column("u"), 1e-9);
    for j in 0..2 {
        assert_close(
            "x_p",
            &column(&run.trace.x_p, 2, j),
            &fixture.column(&format!("x_p{j}")),
            1e-9,
        );
        assert_close(
            "x_m",
            &column(&run.trace.x_m, 2, j),
            &fixture.column(&format!("x_m{j}")),
            1e-9,
        );
        assert_close(
            "theta_hat",
            &column(&run.trace.theta_hat, 2, j),
            &fixture.column(&format!("theta_hat{j}")),
            1e-9,
        );
    }
    for i in 0..run.n_models.min(3) {
        if run.n_models > 1 {
            assert_close(
                "alpha",
                &column(&run.trace.alpha, run.n_models, i),
                &fixture.column(&format!("alpha{i}")),
                1e-9,
            );
        }
    }
}

#[test]
fn agrees_with_the_numpy_reference_fixtures() {
    let cases = [
        (
            "direct",
            Controller::Direct {
                k0: vec![0.0; 2],
                gamma: 1.0,
                adaptive_law: Default::default(),
            },
        ),
        (
            "indirect",
            Controller::Indirect {
                theta0: vec![0.0; 2],
                gamma: 1.0,
                adaptive_law: Default::default(),
            },
        ),
        ("second_level_fixed", second_level(false)),
        ("second_level_adaptive", second_level(true)),
    ];
    for (name, controller) in cases {
        let run = simulate(&example1(controller, 2.0, 50)).unwrap();
        assert!(run.success(), "{name}: {}", run.message());
        check_against_fixture(name, &run);
    }
}

#[test]
fn fixed_size_and_runtime_size_loops_agree() {
    for controller in [
        second_level(true),
        Controller::Indirect {
            theta0: vec![1.0, -1.0],
            gamma: 2.0,
            adaptive_law: Default::default(),
        },
    ] {
        let prepared = example1(controller, 3.0, 7).prepare().unwrap();
        let fixed = run_prepared(&prepared);
        let dynamic = run_prepared_dynamic(&prepared);
        assert_close("x_p", &fixed.trace.x_p, &dynamic.trace.x_p, 1e-13);
        assert_close(
            "theta_hat",
            &fixed.trace.theta_hat,
            &dynamic.trace.theta_hat,
            1e-13,
        );
        assert_eq!(fixed.trace.len(), dynamic.trace.len());
    }
}

#[test]
fn record_grid_includes_the_last_step() {
    let run = simulate(&example1(second_level(false), 1.0, 300)).unwrap();
    // Step times are k·dt (multiplied, not accumulated).
    let expected: Vec<f64> = [0_usize, 300, 600, 900, 1000]
        .iter()
        .map(|&k| k as f64 * 1e-3)
        .collect();
    assert_eq!(run.trace.time, expected);
    assert_eq!(run.stats.steps, 1000);
    assert_eq!(run.stats.rhs_evaluations, 4000);
}

#[test]
fn true_weights_are_an_equilibrium_of_the_alpha_law_for_fixed_models() {
    // α* with Σα*θ_i = θ_p = (5, 3), Σα* = 1, for the models of Example 1.
    let alpha_star = barycentric(&[5.0, 3.0]);
    let controller = Controller::SecondLevel {
        models: MODELS.iter().map(|m| m.to_vec()).collect(),
        adaptive: vec![false; 3],
        gamma: 1.0,
        adaptive_law: Default::default(),
        alpha_gain: 5.0,
        alpha0: Some(alpha_star.clone()),
        estimator: Estimator::Differential,
        simplex_constraint: false,
    };
    let run = simulate(&example1(controller, 5.0, 100)).unwrap();
    for (k, alpha) in run.trace.alpha.chunks(3).enumerate() {
        for i in 0..3 {
            assert!(
                (alpha[i] - alpha_star[i]).abs() < 1e-12,
                "record {k}: alpha {alpha:?}"
            );
        }
    }
    // θ̂ = θ_p makes u the ideal control, so the plant follows the reference model exactly.
    assert!(run.metrics.max_tracking_error < 1e-12, "{:?}", run.metrics);
}

#[test]
fn fixed_models_keep_their_parameters_bit_for_bit() {
    // The law with γ = 0 gives θ̇_i = ±0, and θ + (±0) is θ for every θ_ij but a −0.0.
    let run = simulate(&example1(second_level(false), 2.0, 100)).unwrap();
    let initial: Vec<u64> = MODELS.concat().iter().map(|v| v.to_bits()).collect();
    for record in run.trace.theta_models.chunks(initial.len()) {
        let bits: Vec<u64> = record.iter().map(|v| v.to_bits()).collect();
        assert_eq!(bits, initial);
    }
}

fn barycentric(theta: &[f64; 2]) -> Vec<f64> {
    let m = nalgebra::Matrix3::new(
        MODELS[0][0],
        MODELS[1][0],
        MODELS[2][0],
        MODELS[0][1],
        MODELS[1][1],
        MODELS[2][1],
        1.0,
        1.0,
        1.0,
    );
    let alpha = m
        .lu()
        .solve(&nalgebra::Vector3::new(theta[0], theta[1], 1.0))
        .unwrap();
    alpha.iter().copied().collect()
}

#[test]
fn divergence_is_reported_with_time_and_part() {
    // The open-loop unstable plant with no adaptation (γ = 0) grows like e^{~4.4 t}.
    let mut scenario = example1(
        Controller::Direct {
            k0: vec![0.0; 2],
            gamma: 0.0,
            adaptive_law: Default::default(),
        },
        20.0,
        10,
    );
    scenario.divergence_bound = 1e6;
    let run = simulate(&scenario).unwrap();
    assert!(!run.success());
    match run.failure.as_ref().unwrap() {
        Error::Integration {
            time, part, value, ..
        } => {
            assert!(*time > 1.0 && *time < 10.0, "time {time}");
            assert!(
                part.starts_with("x_p") || part.starts_with("k"),
                "part {part}"
            );
            assert!(value.abs() > 1e6);
        }
        other => panic!("unexpected {other:?}"),
    }
    // The partial trace ends at the last finite state, which is within the bound.
    let last = run.trace.len() - 1;
    assert!(run.trace.x_p[2 * last].abs() <= 1e6);
    assert!(run.metrics.parameter_convergence_time.is_nan());
    assert!(run.message().contains("diverged at t ="));
}

fn config_field(scenario: &Scenario) -> String {
    match scenario.prepare() {
        Err(Error::Configuration { field, .. }) => field,
        other => panic!("expected a configuration error, got {other:?}"),
    }
}

#[test]
fn an_affinely_dependent_fixed_bank_is_refused() {
    // N = n + 1 fixed models on a line: the weights α* of θ_p would not be unique.
    let collinear = vec![vec![0.0, 0.0], vec![1.0, 1.0], vec![2.0, 2.0]];
    let mut s = example1(second_level(false), 1.0, 10);
    if let Controller::SecondLevel { models, .. } = &mut s.controller {
        *models = collinear.clone();
    }
    assert_eq!(config_field(&s), "controller.models");
    // A small simplex far from the origin is not degenerate.
    if let Controller::SecondLevel { models, .. } = &mut s.controller {
        *models = vec![vec![1e6, 1e6], vec![1e6 + 1e-3, 1e6], vec![1e6, 1e6 + 1e-3]];
    }
    assert!(s.prepare().is_ok());
    // Adaptive models move, so the same bank is fine for them.
    let mut s = example1(second_level(true), 1.0, 10);
    if let Controller::SecondLevel { models, .. } = &mut s.controller {
        *models = collinear;
    }
    assert!(s.prepare().is_ok());
}

#[test]
fn bad_input_names_the_field() {
    let good = example1(second_level(true), 1.0, 10);
    let mut s = good.clone();
    s.plant.x0 = vec![1.0];
    assert_eq!(config_field(&s), "plant.x0");
    let mut s = good.clone();
    s.plant.x0[1] = f64::NAN;
    assert_eq!(config_field(&s), "plant.x0[1]");
    let mut s = good.clone();
    s.reference.theta = vec![1.0, -1.0];
    assert_eq!(config_field(&s), "reference.theta");
    let mut s = good.clone();
    s.reference.q = Some(vec![vec![1.0, 0.5], vec![0.0, 1.0]]);
    assert_eq!(config_field(&s), "reference.q");
    let mut s = good.clone();
    s.reference.q = Some(vec![vec![1.0, 2.0], vec![2.0, 1.0]]);
    assert_eq!(config_field(&s), "reference.q");
    let mut s = good.clone();
    s.dt = 0.0;
    assert_eq!(config_field(&s), "dt");
    let mut s = good.clone();
    s.dt = 2.0;
    assert_eq!(config_field(&s), "dt");
    let mut s = good.clone();
    s.dt = 0.3;
    assert_eq!(config_field(&s), "dt");
    let mut s = good.clone();
    s.record_every = 0;
    assert_eq!(config_field(&s), "record_every");
    // 1e10 steps recorded at every step would need ~1 TB: refused before allocating.
    let mut s = good.clone();
    s.t_final = 1e7;
    s.record_every = 1;
    assert_eq!(config_field(&s), "record_every");
    s.record_every = 1_000_000;
    assert!(s.prepare().is_ok());
    let mut s = good.clone();
    s.controller = Controller::second_level(vec![vec![0.0, 0.0]], vec![true]);
    assert_eq!(config_field(&s), "controller.models");
    let mut s = good.clone();
    s.controller = Controller::Indirect {
        theta0: vec![0.0; 2],
        gamma: -1.0,
        adaptive_law: Default::default(),
    };
    assert_eq!(config_field(&s), "controller.gamma");
    let mut s = good.clone();
    s.reference_input = Signal::term(
        1.0,
        Primitive::Table {
            times: vec![1.0, 0.0],
            values: vec![0.0, 1.0],
        },
    );
    assert_eq!(config_field(&s), "reference_input.terms[0].times");
}
