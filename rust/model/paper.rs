//! Scenarios of the paper, for Rust users, benches and tests (the Python package has the same
//! in `mmac.experiments`).

use crate::model::scenario::{
    AdaptiveLaw, Controller, Estimator, Method, Plant, ReferenceModel, Scenario,
};
use crate::model::signal::Signal;

/// Example 1: the unstable plant, last row of A_p.
pub const EXAMPLE1_THETA_P: [f64; 2] = [5.0, 3.0];
/// Example 1: the reference model, last row of A_m (s² + 8s + 24).
pub const EXAMPLE1_THETA_M: [f64; 2] = [-24.0, -8.0];
/// Example 1: the three identification models, whose triangle contains θ_p.
pub const EXAMPLE1_MODELS: [[f64; 2]; 3] = [[-10.0, -10.0], [15.0, -10.0], [5.0, 15.0]];

/// r(t) = 10 sin t + 5 sin 3t (the paper does not give its input).
pub fn example1_reference_input() -> Signal {
    Signal::sine(10.0, 1.0, 0.0).plus(Signal::sine(5.0, 3.0, 0.0))
}

/// Second level adaptation over Example 1's models, fixed or adaptive, γ = γ_α = 1.
pub fn example1_second_level(adaptive: bool) -> Controller {
    Controller::SecondLevel {
        models: EXAMPLE1_MODELS.iter().map(|m| m.to_vec()).collect(),
        adaptive: vec![adaptive; EXAMPLE1_MODELS.len()],
        gamma: 1.0,
        adaptive_law: AdaptiveLaw::default(),
        alpha_gain: 1.0,
        alpha0: None,
        estimator: Estimator::Differential,
        simplex_constraint: false,
    }
}

/// Example 1 with `controller`: x_p(0) = (1, 0), Q = I, RK4 with dt = 1e-3 over `t_final`
/// seconds, recording every `record_every` steps, default bands and divergence bound.
pub fn example1(controller: Controller, t_final: f64, record_every: usize) -> Scenario {
    Scenario {
        plant: Plant::new(
            EXAMPLE1_THETA_P
                .iter()
                .map(|&c| Signal::constant(c))
                .collect(),
            vec![1.0, 0.0],
        ),
        reference: ReferenceModel {
            theta: EXAMPLE1_THETA_M.to_vec(),
            q: None,
            x0: None,
        },
        controller,
        reference_input: example1_reference_input(),
        t_final,
        dt: 1e-3,
        record_every,
        method: Method::Rk4,
        parameter_tolerance: 0.02,
        tracking_tolerance: 1e-2,
        divergence_bound: 1e8,
        accumulate_excitation: false,
        record_excitation: true,
        measurement_noise: None,
    }
}
