//! The scenarios the Rust benches time and count: Example 1 of the paper at (n, N) = (2, 3), a
//! fourth-order analogue with five models at (4, 5) and a sixth-order one with ten models at
//! (6, 10) (sizes with no compiled loops: the run-time-sized path), same input.

use mmac::model::paper::{example1, EXAMPLE1_MODELS, EXAMPLE1_THETA_M, EXAMPLE1_THETA_P};
use mmac::model::scenario::{
    AdaptiveLaw, Controller, MeasurementNoise, Modification, Scenario, SwitchingRule, Tuning,
};
use mmac::model::signal::Signal;

/// Example 1 for n = 2, the fourth-order analogue for n = 4, the sixth-order one for n = 6,
/// with `controller` one of "adaptive" and "fixed" (second level over the bank), "simplex"
/// (adaptive, α projected onto the simplex), "projection" (adaptive, θ_i projected onto the
/// box [−20, 20]ⁿ, as in `features.py`), "noise" (adaptive, Gaussian measurement noise of
/// standard deviation 0.01 on every component, as in `features.py`), "switching" (switching
/// and tuning) or "indirect" (first level), RK4 with dt = 1e-3 for `steps` steps, recording
/// every `record_every` steps.
pub fn scenario(n: usize, controller: &str, steps: usize, record_every: usize) -> Scenario {
    let noisy = controller == "noise";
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
        // Reference poles at −1, …, −6 (as `compare.py`); ten models: the six corners of a
        // simplex around the plants of `plant_thetas` and four points inside it.
        6 => (
            vec![1.0; 6],
            vec![-720.0, -1764.0, -1624.0, -735.0, -175.0, -21.0],
            (0..10)
                .map(|i| {
                    (0..6)
                        .map(|j| match i {
                            0..=5 if i == j => 8.0,
                            0..=5 => -2.0,
                            _ => 0.5 + 0.5 * ((i + j) % 4) as f64,
                        })
                        .collect()
                })
                .collect(),
        ),
        _ => panic!("the benches have n = 2, 4 and 6 only"),
    };
    let n_models = models.len();
    let controller = match controller {
        "adaptive" | "fixed" | "noise" => {
            Controller::second_level(models, vec![controller != "fixed"; n_models])
        }
        // The two after-step rules the ensemble runs on all lanes at once.
        "simplex" => {
            let mut controller = Controller::second_level(models, vec![true; n_models]);
            if let Controller::SecondLevel {
                simplex_constraint, ..
            } = &mut controller
            {
                *simplex_constraint = true;
            }
            controller
        }
        "projection" => {
            let mut controller = Controller::second_level(models, vec![true; n_models]);
            if let Controller::SecondLevel { adaptive_law, .. } = &mut controller {
                *adaptive_law = AdaptiveLaw {
                    modification: Modification::Projection {
                        lower: vec![-20.0; n],
                        upper: vec![20.0; n],
                    },
                    normalized: false,
                };
            }
            controller
        }
        "switching" => Controller::Switching {
            models,
            adaptive: vec![true; n_models],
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
        },
        "indirect" => Controller::Indirect {
            theta0: vec![0.0; n],
            gamma: 1.0,
            adaptive_law: Default::default(),
        },
        other => panic!("unknown controller {other:?}"),
    };
    let mut scenario = example1(controller, steps as f64 * 1e-3, record_every);
    if n > 2 {
        scenario.plant.theta = theta_p.into_iter().map(Signal::constant).collect();
        scenario.plant.x0 = (0..n).map(|i| if i == 0 { 1.0 } else { 0.0 }).collect();
        scenario.reference.theta = theta_m;
    }
    if noisy {
        scenario.measurement_noise = Some(MeasurementNoise {
            std: vec![0.01; n],
            seed: 1,
        });
    }
    scenario
}

/// `runs` plants θ_p around the base scenario's (values 1 … 2.5, a different one per run and
/// component), flattened run-major: the `plant.theta` override of a batch.
pub fn plant_thetas(n: usize, runs: usize) -> Vec<f64> {
    (0..runs * n).map(|i| 1.0 + 0.25 * (i % 7) as f64).collect()
}
