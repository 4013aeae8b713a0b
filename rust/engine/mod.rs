//! The loop: the lane type (one run or eight), sizes, state layout, the compiled run, the closed-loop vector field, integrators, metrics, the after-step pipeline, the simulation loop; noise, actuator lags and excitation measures that live inside it.

pub mod actuator;
pub mod after_step;
pub mod compiled;
pub mod dims;
pub mod dynamics;
pub mod excitation;
pub mod integrate;
pub mod lane;
pub mod layout;
pub mod metrics;
pub mod noise;
pub mod output_loop;
pub mod simulate;
