//! Scenarios of the paper, for Rust users, benches and tests (the Python package has the same
//! in `mmac.experiments`).

use crate::model::scenario::{Controller, Plant, ReferenceModel, Scenario};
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
    Controller::second_level(
        EXAMPLE1_MODELS.iter().map(|m| m.to_vec()).collect(),
        vec![adaptive; EXAMPLE1_MODELS.len()],
    )
}

/// Example 1 with `controller`: x_p(0) = (1, 0), Q = I, RK4 with dt = 1e-3 over `t_final`
/// seconds, recording every `record_every` steps, default bands and divergence bound.
pub fn example1(controller: Controller, t_final: f64, record_every: usize) -> Scenario {
    let plant = Plant::new(
        EXAMPLE1_THETA_P
            .iter()
            .map(|&c| Signal::constant(c))
            .collect(),
        vec![1.0, 0.0],
    );
    let reference = ReferenceModel {
        theta: EXAMPLE1_THETA_M.to_vec(),
        q: None,
        x0: None,
    };
    let input = example1_reference_input();
    Scenario {
        record_every,
        ..Scenario::new(plant, reference, controller, input, t_final)
    }
}
