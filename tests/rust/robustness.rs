//! The robustness features through the public API: the vector field with an actuator and
//! disturbances at a known state, zero lag equal to no actuator, drift under a constant
//! disturbance against σ-modification, the projection's box, switching to the coinciding
//! model, and the ensemble kernel taking all of them.

use mmac::engine::dims::Dynamic;
use mmac::engine::dynamics::ClosedLoop;
use mmac::engine::integrate::{GridTime, System};
use mmac::engine::simulate::{run_prepared, run_prepared_dynamic, simulate};
use mmac::model::paper::{example1, example1_second_level, EXAMPLE1_MODELS};
use mmac::model::scenario::{
    Actuator, Controller, Estimator, Modification, Scenario, SwitchingRule, Tuning,
};
use mmac::model::signal::Signal;
use mmac::sweep::ensemble;

fn direct(k0: Vec<f64>, gamma: f64) -> Controller {
    Controller::Direct {
        k0,
        gamma,
        adaptive_law: Default::default(),
    }
}

fn switching(models: Vec<Vec<f64>>, adaptive: bool) -> Controller {
    let n_models = models.len();
    Controller::Switching {
        models,
        adaptive: vec![adaptive; n_models],
        gamma: 1.0,
        adaptive_law: Default::default(),
        rule: SwitchingRule {
            c1: 1.0,
            c2: 1.0,
            forgetting: 0.0,
            hysteresis: 0.0,
            dwell_time: 0.0,
            initial_model: 1,
            tuning: Tuning::Active,
        },
    }
}

#[test]
fn actuator_and_disturbances_enter_the_plant_equation() {
    let mut scenario = example1(direct(vec![1.0, 1.0], 0.0), 1.0, 10);
    scenario.plant.actuator = Some(Actuator::FirstOrder { time_constant: 0.5 });
    scenario.plant.input_disturbance = Some(Signal::constant(0.25));
    scenario.plant.state_disturbance = Some(vec![Signal::constant(0.1), Signal::constant(-0.2)]);
    let prepared = scenario.prepare().unwrap();
    let layout = prepared.layout;
    assert_eq!(layout.actuator(), 6..7);
    let mut system = ClosedLoop::new(&prepared, Dynamic::of(&prepared));
    let mut inputs = system.new_inputs();
    system.inputs(GridTime::step_start(0, scenario.dt), &mut inputs);
    // [x_p | x_m | k | u_a] with u = kᵀx_p + r(0) = 3 (r(0) = 0) and u_a = 0.75.
    let x = [1.0, 2.0, 1.0, 2.0, 1.0, 1.0, 0.75];
    let mut dx = [0.0; 7];
    system.derivative(&inputs, &x, &mut dx);
    // ẋ_p = A_p x_p + eₙ(u_a + d_u) + d_x with θ_p = (5, 3).
    assert_eq!(dx[0], 2.0 + 0.1);
    assert_eq!(dx[1], 5.0 + 6.0 + 0.75 + 0.25 - 0.2);
    assert_eq!(dx[6], (3.0 - 0.75) / 0.5);
}

#[test]
fn zero_lag_is_no_actuator_bit_for_bit() {
    let bare = example1(example1_second_level(true), 2.0, 10);
    let mut lagged = bare.clone();
    lagged.plant.actuator = Some(Actuator::FirstOrder { time_constant: 0.0 });
    let (a, b) = (simulate(&bare).unwrap(), simulate(&lagged).unwrap());
    assert_eq!(a.trace.x_p, b.trace.x_p);
    assert_eq!(a.trace.theta_hat, b.trace.theta_hat);
}

/// A stable plant, r = 0, a constant input disturbance: the plain law drifts.
fn disturbed(modification: Modification) -> Scenario {
    let mut scenario = example1(direct(vec![0.0, 0.0], 10.0), 800.0, 1000);
    scenario.dt = 1e-2;
    scenario.plant.theta = vec![Signal::constant(-2.0), Signal::constant(-3.0)];
    scenario.plant.x0 = vec![0.0, 0.0];
    scenario.reference_input = Signal::constant(0.0);
    scenario.plant.input_disturbance = Some(Signal::constant(0.5));
    scenario.controller.adaptive_law_mut().modification = modification;
    scenario
}

fn gain_norms(scenario: &Scenario) -> Vec<f64> {
    let run = simulate(scenario).unwrap();
    assert!(run.success());
    run.trace
        .k
        .chunks(2)
        .map(|k| (k[0] * k[0] + k[1] * k[1]).sqrt())
        .collect()
}

#[test]
fn plain_law_drifts_and_sigma_modification_stays_bounded() {
    // Records every 10 s: index 20 is 200 s, the last 800 s.
    let plain = gain_norms(&disturbed(Modification::None));
    assert!(plain[80] > 2.0 * plain[20] && plain[20] > 1.0);
    let sigma = gain_norms(&disturbed(Modification::Sigma { sigma: 0.5 }));
    let early = sigma[..=20].iter().cloned().fold(0.0, f64::max);
    let late = sigma[20..].iter().cloned().fold(0.0, f64::max);
    assert!(late <= early + 1e-12 && early < 0.01);
}

#[test]
fn projection_keeps_the_gains_in_the_box() {
    let mut scenario = example1(direct(vec![0.0, 0.0], 50.0), 3.0, 1);
    scenario.controller.adaptive_law_mut().modification = Modification::Projection {
        lower: vec![-4.0, -2.0],
        upper: vec![4.0, 2.0],
    };
    let run = simulate(&scenario).unwrap();
    for k in run.trace.k.chunks(2) {
        assert!((-4.0..=4.0).contains(&k[0]) && (-2.0..=2.0).contains(&k[1]));
    }
    assert!(run.trace.k.chunks(2).any(|k| k[0] == 4.0 || k[0] == -4.0));
}

#[test]
fn switching_finds_the_model_that_coincides_with_the_plant() {
    let mut models: Vec<Vec<f64>> = EXAMPLE1_MODELS.iter().map(|m| m.to_vec()).collect();
    models[2] = vec![5.0, 3.0];
    let run = simulate(&example1(switching(models, false), 5.0, 10)).unwrap();
    let active = &run.trace.active_model;
    assert_eq!(active.len(), run.trace.len());
    assert_eq!(active[0], 1);
    assert!(active[100..].iter().all(|&m| m == 2), "{active:?}");
    assert_eq!(
        &run.trace.alpha[run.trace.alpha.len() - 3..],
        &[0.0, 0.0, 1.0]
    );
    assert!(run.log.last().unwrap().contains("model 2 in use"));
}

#[test]
fn tuning_the_active_model_leaves_the_others_alone() {
    let models: Vec<Vec<f64>> = EXAMPLE1_MODELS.iter().map(|m| m.to_vec()).collect();
    let mut controller = switching(models.clone(), true);
    if let Controller::Switching { rule, .. } = &mut controller {
        rule.dwell_time = 100.0; // never switch: model 1 stays in use
    }
    let run = simulate(&example1(controller, 2.0, 10)).unwrap();
    let last = &run.trace.theta_models[run.trace.theta_models.len() - 6..];
    assert_eq!(&last[0..2], models[0].as_slice());
    assert_ne!(&last[2..4], models[1].as_slice());
    assert_eq!(&last[4..6], models[2].as_slice());
}

#[test]
fn the_ensemble_kernel_takes_every_robustness_extra() {
    let base = example1(example1_second_level(true), 1.0, 1_000_000);
    assert!(ensemble::supports(&base.prepare().unwrap()));
    let mut cases = Vec::new();
    let mut s = base.clone();
    s.plant.input_disturbance = Some(Signal::constant(0.1));
    cases.push(s);
    let mut s = base.clone();
    s.plant.state_disturbance = Some(vec![Signal::constant(0.1), Signal::constant(0.0)]);
    cases.push(s);
    let mut s = base.clone();
    s.plant.actuator = Some(Actuator::SecondOrder {
        natural_frequency: 50.0,
        damping: 0.7,
    });
    cases.push(s);
    let mut s = base.clone();
    s.controller.adaptive_law_mut().normalized = true;
    cases.push(s);
    let mut s = base.clone();
    s.controller.adaptive_law_mut().modification = Modification::E { sigma: 0.1 };
    cases.push(s);
    let mut s = base.clone();
    s.controller = switching(EXAMPLE1_MODELS.iter().map(|m| m.to_vec()).collect(), true);
    cases.push(s);
    for case in cases {
        assert!(ensemble::supports(&case.prepare().unwrap()), "{case:?}");
    }
}

#[test]
fn sized_and_generic_loops_agree_with_every_extra() {
    let mut scenario = example1(
        switching(EXAMPLE1_MODELS.iter().map(|m| m.to_vec()).collect(), true),
        3.0,
        7,
    );
    scenario.plant.actuator = Some(Actuator::SecondOrder {
        natural_frequency: 40.0,
        damping: 0.6,
    });
    scenario.plant.input_disturbance = Some(Signal::sine(0.3, 2.0, 0.0));
    scenario.controller.adaptive_law_mut().modification = Modification::E { sigma: 0.2 };
    scenario.controller.adaptive_law_mut().normalized = true;
    let prepared = scenario.prepare().unwrap();
    let (sized, generic) = (run_prepared(&prepared), run_prepared_dynamic(&prepared));
    assert!(sized.success() && generic.success());
    for (a, b) in sized.trace.x_p.iter().zip(&generic.trace.x_p) {
        assert!((a - b).abs() <= 1e-12 * (1.0 + b.abs()), "{a} vs {b}");
    }
    assert_eq!(sized.trace.active_model, generic.trace.active_model);
}

#[test]
fn sized_and_generic_loops_agree_with_the_forgetting_estimator() {
    let mut controller = example1_second_level(true);
    if let Controller::SecondLevel { estimator, .. } = &mut controller {
        *estimator = Estimator::Forgetting { sigma: 0.1 };
    }
    let scenario = example1(controller, 3.0, 7);
    let prepared = scenario.prepare().unwrap();
    assert_eq!(prepared.layout.memory().len(), 3 + 2);
    let (sized, generic) = (run_prepared(&prepared), run_prepared_dynamic(&prepared));
    assert!(sized.success() && generic.success());
    for (a, b) in sized.trace.alpha.iter().zip(&generic.trace.alpha) {
        assert!((a - b).abs() <= 1e-12 * (1.0 + b.abs()), "{a} vs {b}");
    }
}
