//! The loop: the lane types (one run, or eight: portable, or AVX2 intrinsics) and its arithmetic (portable or fused), sizes, state layout, the compiled run, the closed-loop vector field, integrators, metrics, the after-step pipeline, the simulation loop and the instruction sets it is built for; noise, actuator lags and excitation measures that live inside it.

pub mod actuator;
pub mod after_step;
pub mod arithmetic;
pub mod compiled;
pub mod dims;
pub mod dynamics;
pub mod excitation;
pub mod integrate;
pub mod isa;
pub mod lane;
#[cfg(target_arch = "x86_64")]
pub mod lane_avx2;
pub mod layout;
pub mod metrics;
pub mod noise;
pub mod output_loop;
pub mod simulate;
