//! The SIMD ensemble kernel of the input-output family: up to [`LANES`] compatible runs of
//! transfer-function plants advanced in lockstep, one run per lane of `OutputLoop<Lanes>`
//! (the same vector field as the scalar loop, the same operations lane by lane, so the same
//! bits), with divergence per lane (a diverged lane keeps its last state, the others go on),
//! the projection's clamp on all lanes at once, and the metrics online. The CPU dispatch is
//! the state-feedback kernel's ([`Isa`]).
//!
//! What may differ between the lanes: the plant's constant coefficients, the initial state
//! (the models' θ_i(0) and ᾱ(0) included), the gains γ and γ_α, the memory's σ, the
//! σ-modification's σ, the projection's bound, the tolerances, the divergence bound and the
//! measurement noise (its level and seed: one generator per lane). The
//! rest is shared ([`compatible`]). Runs with a record, or with the algebraic estimator (an
//! after-step solve per lane), stay on the scalar loop.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use crate::engine::integrate::Stepper;
use crate::engine::lane::{Lane, Lanes, LANES};
#[cfg(target_arch = "x86_64")]
use crate::engine::lane_avx2::Avx2Lanes;
use crate::engine::metrics::MetricsAccumulator;
use crate::engine::noise::NoiseSource;
use crate::engine::output_loop::OutputLoop;
use crate::engine::simulate::{divergence_error_named, CANCEL_CHECK_INTERVAL};
use crate::error::Error;
use crate::model::transfer::PreparedOutput;
use crate::sweep::ensemble::{dying_lanes, keep_dead_lanes, lane_outcomes, Isa, LaneOutcome};

/// Whether a prepared run can go into an ensemble: no record beyond its ends, no algebraic
/// estimator.
pub fn supports(prepared: &PreparedOutput) -> bool {
    prepared.algebraic.is_none() && prepared.scenario.record_every >= prepared.n_steps.max(1)
}

/// Whether two runs can share one ensemble: the same sizes and state layout, filters,
/// reference model and controller polynomials, sign of k_p, estimator kind, whether the
/// models leak, integration grid, signals (r, d_u) and time variation of the coefficients.
pub fn compatible(a: &PreparedOutput, b: &PreparedOutput) -> bool {
    let (sa, sb) = (&a.scenario, &b.scenario);
    let same_variation = |x: &[crate::model::signal::Signal],
                          y: &[crate::model::signal::Signal]| {
        x.len() == y.len()
            && x.iter()
                .zip(y)
                .all(|(p, q)| (p.is_constant() && q.is_constant()) || p == q)
    };
    a.layout == b.layout
        && (a.n, a.m) == (b.n, b.m)
        && a.lambda == b.lambda
        && a.design == b.design
        && a.gain_sign == b.gain_sign
        && a.memory.is_some() == b.memory.is_some()
        && sa.measurement_noise.is_some() == sb.measurement_noise.is_some()
        && (sa.controller.leakage > 0.0) == (sb.controller.leakage > 0.0)
        && sa.method == sb.method
        && sa.dt == sb.dt
        && a.n_steps == b.n_steps
        && sa.reference_input == sb.reference_input
        && sa.plant.input_disturbance == sb.plant.input_disturbance
        && same_variation(&sa.plant.numerator, &sb.plant.numerator)
        && same_variation(&sa.plant.denominator, &sb.plant.denominator)
}

/// Runs up to [`LANES`] compatible runs side by side on the best kernel `isa` allows; `None`
/// if cancelled. Returns each run's outcome and the group's wall time (s).
pub fn run_output_ensemble(
    runs: &[&PreparedOutput],
    cancel: &AtomicBool,
    isa: Isa,
) -> Option<(Vec<LaneOutcome>, f64)> {
    if runs.is_empty() || runs.len() > LANES {
        return Some((Vec::new(), 0.0));
    }
    // The features are checked again here (a cached lookup), so a caller's `Isa` can never
    // run instructions the CPU lacks.
    match isa {
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 if std::arch::is_x86_feature_detected!("avx512f") => {
            // SAFETY: the CPU supports AVX-512F (checked in the guard).
            unsafe { kernel_avx512(runs, cancel) }
        }
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 | Isa::Avx2 if std::arch::is_x86_feature_detected!("avx2") => {
            // SAFETY: the CPU supports AVX2 (checked in the guard).
            unsafe { kernel_avx2(runs, cancel) }
        }
        _ => kernel::<Lanes>(runs, cancel),
    }
}

/// The kernel over lane type `$lanes` compiled with the instruction set `$feature` enabled
/// (callers check that the CPU has it); the lane types are the state-feedback kernel's
/// (`ensemble.rs`).
macro_rules! kernel_for {
    ($name:ident, $lanes:ty, $feature:literal) => {
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = $feature)]
        unsafe fn $name(
            runs: &[&PreparedOutput],
            cancel: &AtomicBool,
        ) -> Option<(Vec<LaneOutcome>, f64)> {
            kernel::<$lanes>(runs, cancel)
        }
    };
}
kernel_for!(kernel_avx512, Lanes, "avx512f");
kernel_for!(kernel_avx2, Avx2Lanes, "avx2");

/// The lockstep loop: one step on all lanes, divergence per lane, the clamp and the metrics on
/// all lanes; the scalar loop's order of operations (`run_output`).
#[inline(always)]
fn kernel<T: Lane>(
    runs: &[&PreparedOutput],
    cancel: &AtomicBool,
) -> Option<(Vec<LaneOutcome>, f64)> {
    let run = |l: usize| runs[l.min(runs.len() - 1)];
    let first = runs[0];
    let layout = first.layout.clone();
    let dim = layout.dim();
    let h = first.scenario.dt;
    let mut system = OutputLoop::<T>::of_runs(runs);
    let mut x0: Vec<T> = (0..dim).map(|c| T::from_fn(|l| run(l).x0[c])).collect();
    system.clamp(&mut x0);
    let inputs = system.new_inputs();
    let mut stepper = Stepper::new(&mut system, first.scenario.method, h, x0, inputs);
    let mut metrics = MetricsAccumulator::<T>::with_tolerances(
        T::from_fn(|l| run(l).scenario.parameter_tolerance),
        T::from_fn(|l| run(l).scenario.tracking_tolerance),
    );
    let bound = T::from_fn(|l| run(l).scenario.divergence_bound);
    let mut alive = T::splat_mask(true);
    let mut failures: Vec<Option<Error>> = vec![None; LANES];
    let mut steps = [first.n_steps; LANES];
    let mut some_dead = false;
    // One generator per lane (each run its own seed; padding lanes repeat the last run's).
    let mut sources: Vec<NoiseSource> = (0..LANES)
        .filter_map(|l| {
            let noise = run(l).scenario.measurement_noise.as_ref()?;
            Some(NoiseSource::new(&noise.std, noise.seed))
        })
        .collect();
    let mut draw_noise = |system: &mut OutputLoop<T>| {
        if sources.is_empty() {
            return;
        }
        let (mut nu, mut sample) = (T::splat(0.0), [0.0]);
        for (l, source) in sources.iter_mut().enumerate() {
            source.sample(&mut sample);
            nu.set_lane(l, sample[0]);
        }
        system.set_noise(nu);
    };

    let started = Instant::now();
    draw_noise(&mut system);
    metrics.update_lanes(
        alive,
        0.0,
        system.squared_errors(&stepper.inputs, stepper.x()),
    );
    for k in 0..first.n_steps {
        if k % CANCEL_CHECK_INTERVAL == 0 && cancel.load(Ordering::Relaxed) {
            return None;
        }
        if k > 0 {
            draw_noise(&mut system);
        }
        stepper.advance(&mut system, k as u64);
        let t_next = (k + 1) as f64 * h;
        let dying = dying_lanes(&stepper.x_next()[..dim], alive, bound);
        if T::any(dying) {
            for l in (0..LANES).filter(|&l| T::mask_lane(dying, l)) {
                // The scalar loop's error, from this lane's state.
                let state: Vec<f64> = stepper.x_next()[..dim].iter().map(|c| c.lane(l)).collect();
                failures[l] = Some(divergence_error_named(
                    &state,
                    run(l).scenario.divergence_bound,
                    t_next,
                    |index| layout.describe(index),
                ));
                T::set_mask_lane(&mut alive, l, false);
                steps[l] = k;
            }
            if !T::any(alive) {
                break;
            }
            some_dead = true;
        }
        if some_dead {
            let (x, x_next) = stepper.x_and_next_mut();
            keep_dead_lanes(x, x_next, alive);
        }
        stepper.accept();
        system.clamp(stepper.x_mut());
        metrics.update_lanes(
            alive,
            t_next,
            system.squared_errors(&stepper.inputs, stepper.x()),
        );
    }
    let wall_time = started.elapsed().as_secs_f64();
    let outcomes = lane_outcomes(&metrics, alive, failures, &steps, runs.len());
    Some((outcomes, wall_time))
}
