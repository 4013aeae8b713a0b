//! The ensemble kernel: [`LANES`] runs of one structure advanced in lockstep, one run per SIMD
//! lane (structure of arrays).
//!
//! Runs of a sweep that share their structure (sizes, law, extras, signals, step count) differ
//! only in numbers (plant parameters, initial states, gains, models, seeds). They are packed
//! into one [`ClosedLoop`] over [`Lanes`] — the vector field, RK4/Euler and the metrics are
//! the single-run loop's own code, instantiated for the lane type — and every lane's
//! after-step operations (`after_step.rs`) run on that lane's state, unpacked. This module is
//! only that packing, the per-lane bookkeeping (divergence, masks) and the CPU dispatch: the
//! loop is compiled three times — for AVX-512, for AVX2 and for baseline x86-64 (SSE2) — and
//! the best one the CPU supports is picked at run time, so one wheel runs anywhere.
//!
//! Every operation on a lane is the scalar path's, in the same order and the same arithmetic
//! (portable, or fused in both), so every lane's result equals `simulate` of that run bit for
//! bit (tested on every instruction set of the CPU), and the choice of kernel never changes a
//! number.
//!
//! Scope: every feature of the scalar loop; runs with a recorded trajectory or an excitation
//! Gram integral stay on the scalar path (the batch engine sends them there).

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use crate::engine::after_step::AfterStep;
use crate::engine::arithmetic::{fused_available, Arithmetic, Fused, Portable};
use crate::engine::compiled::Compiled;
use crate::engine::dims::{with_dims, Dims};
use crate::engine::dynamics::ClosedLoop;
use crate::engine::integrate::Stepper;
pub use crate::engine::isa::{isa, Isa};
pub use crate::engine::lane::LANES;
use crate::engine::lane::{Lane, Lanes};
#[cfg(target_arch = "x86_64")]
use crate::engine::lane_avx2::Avx2Lanes;
use crate::engine::metrics::{Metrics, MetricsAccumulator};
use crate::engine::noise::NoiseSource;
use crate::error::Error;
use crate::laws::robust::ParameterBox;
use crate::model::scenario::{ArithmeticMode, Prepared};
use crate::sweep::lane_rules::LaneRule;

/// Steps between two looks at the cancellation flag.
const CANCEL_CHECK_INTERVAL: usize = 1 << 14;

/// A run of an ensemble: the prepared scenario and its compiled form.
pub type Run<'a> = (&'a Prepared, &'a Compiled);

/// What one lane's run produced.
#[derive(Debug, Clone)]
pub struct LaneOutcome {
    pub metrics: Metrics,
    pub failure: Option<Error>,
    pub steps: usize,
}

/// Whether a prepared run can go into an ensemble: any run without a recorded trajectory
/// (only its first and last state) and without the excitation Gram integral, which only the
/// scalar loop returns.
pub fn supports(prepared: &Prepared) -> bool {
    let scenario = &prepared.scenario;
    !scenario.accumulate_excitation && scenario.record_every >= prepared.n_steps.max(1)
}

/// Whether two runs can share one ensemble: the same sizes, step count, method, arithmetic,
/// law structure and extras, the same signals (reference input, time variation of θ_p, disturbances) and
/// actuator; their numbers may differ.
pub fn compatible((a, compiled_a): Run<'_>, (b, compiled_b): Run<'_>) -> bool {
    let (sa, sb) = (&a.scenario, &b.scenario);
    let varying = |p: &Prepared| -> Vec<(usize, crate::model::signal::Signal)> {
        p.scenario
            .plant
            .theta
            .iter()
            .enumerate()
            .filter(|(_, s)| !s.is_constant())
            .map(|(j, s)| (j, s.clone()))
            .collect()
    };
    a.layout == b.layout
        && a.n_steps == b.n_steps
        && sa.dt == sb.dt
        && sa.method == sb.method
        && sa.reference_input == sb.reference_input
        && sa.divergence_bound == sb.divergence_bound
        && sa.plant.input_disturbance == sb.plant.input_disturbance
        && sa.plant.state_disturbance == sb.plant.state_disturbance
        && sa.plant.actuator == sb.plant.actuator
        && sa.measurement_noise.is_some() == sb.measurement_noise.is_some()
        && sa.arithmetic == sb.arithmetic
        && sa.uses_robustness_extras() == sb.uses_robustness_extras()
        && compiled_a.same_structure(compiled_b, a, b)
        && varying(a) == varying(b)
}

/// Runs up to [`LANES`] compatible runs together (fewer are padded with copies of the last).
/// Returns one outcome per given run and the loop's wall time, or `None` if `cancel` was set.
pub fn run_ensemble(
    runs: &[Run<'_>],
    cancel: &AtomicBool,
    isa: Isa,
) -> Option<(Vec<LaneOutcome>, f64)> {
    if runs.is_empty() || runs.len() > LANES {
        return Some((Vec::new(), 0.0));
    }
    with_dims!(runs[0].0, dims => run_dispatched(dims, runs, cancel, isa))
}

/// The CPU-specific build of the kernel: AVX-512, AVX2 or baseline, each with fused
/// arithmetic too where the runs ask for it and the CPU has FMA (`arithmetic.rs`).
fn run_dispatched<D: Dims>(
    dims: D,
    runs: &[Run<'_>],
    cancel: &AtomicBool,
    isa: Isa,
) -> Option<(Vec<LaneOutcome>, f64)> {
    let fused = runs[0].0.scenario.arithmetic == ArithmeticMode::Fast && fused_available(isa);
    // The features are checked again here (a cached lookup), so a caller's `Isa` can never
    // run instructions the CPU lacks.
    match isa {
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 if std::arch::is_x86_feature_detected!("avx512f") => {
            if fused {
                // SAFETY: the CPU supports AVX-512F and FMA (the guard, `fused_available`).
                unsafe { run_avx512_fused(dims, runs, cancel) }
            } else {
                // SAFETY: the CPU supports AVX-512F (checked in the guard).
                unsafe { run_avx512(dims, runs, cancel) }
            }
        }
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 | Isa::Avx2 if std::arch::is_x86_feature_detected!("avx2") => {
            if fused {
                // SAFETY: the CPU supports AVX2 and FMA (the guard, `fused_available`).
                unsafe { run_avx2_fused(dims, runs, cancel) }
            } else {
                // SAFETY: the CPU supports AVX2 (checked in the guard).
                unsafe { run_avx2(dims, runs, cancel) }
            }
        }
        _ => run_kernel::<D, Lanes, Portable>(dims, runs, cancel),
    }
}

/// The kernel over lane type `$lanes` with arithmetic `$arithmetic`, compiled with the
/// instruction sets `$features` enabled (callers check that the CPU has them). AVX-512 keeps
/// the portable [`Lanes`] (one register per value, which LLVM vectorises cleanly); AVX2 takes
/// [`Avx2Lanes`], whose operations are the intrinsics (`lane_avx2.rs` says why).
macro_rules! kernel_for {
    ($name:ident, $lanes:ty, $arithmetic:ty, $features:literal) => {
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = $features)]
        unsafe fn $name<D: Dims>(
            dims: D,
            runs: &[Run<'_>],
            cancel: &AtomicBool,
        ) -> Option<(Vec<LaneOutcome>, f64)> {
            run_kernel::<D, $lanes, $arithmetic>(dims, runs, cancel)
        }
    };
}
kernel_for!(run_avx512, Lanes, Portable, "avx512f");
kernel_for!(run_avx2, Avx2Lanes, Portable, "avx2");
kernel_for!(run_avx512_fused, Lanes, Fused, "avx512f,fma");
kernel_for!(run_avx2_fused, Avx2Lanes, Fused, "avx2,fma");

/// The lanes' measurement noise: one generator per lane (each run its own seed), drawn into
/// per-lane rows (the after-step switcher reads its lane's) and packed into lanes.
struct LaneNoise<T: Lane> {
    sources: Vec<NoiseSource>,
    /// ν of each lane, LANES rows of n.
    rows: Vec<Vec<f64>>,
    packed: Vec<T>,
}

impl<T: Lane> LaneNoise<T> {
    fn new(runs: &[Run<'_>], n: usize) -> Self {
        let sources = (0..LANES)
            .filter_map(|l| {
                let noise = runs[l.min(runs.len() - 1)]
                    .0
                    .scenario
                    .measurement_noise
                    .as_ref()?;
                Some(NoiseSource::new(&noise.std, noise.seed))
            })
            .collect();
        LaneNoise {
            sources,
            rows: vec![vec![0.0; n]; LANES],
            packed: vec![T::splat(0.0); n],
        }
    }

    /// Draws ν for the coming step; `None` without noise.
    fn draw(&mut self) -> Option<&[T]> {
        if self.sources.is_empty() {
            return None;
        }
        let packed = T::flat_mut(&mut self.packed);
        for (l, (source, row)) in self.sources.iter_mut().zip(&mut self.rows).enumerate() {
            source.sample(row);
            for (j, &value) in row.iter().enumerate() {
                packed[j * LANES + l] = value;
            }
        }
        Some(&self.packed)
    }
}

/// The lockstep loop: one step on all lanes, divergence per lane, the after-step operations
/// lane by lane, metrics on all lanes.
#[inline(always)]
fn run_kernel<D: Dims, T: Lane, A: Arithmetic>(
    dims: D,
    runs: &[Run<'_>],
    cancel: &AtomicBool,
) -> Option<(Vec<LaneOutcome>, f64)> {
    let run = |l: usize| runs[l.min(runs.len() - 1)];
    let first = runs[0].0;
    let scenario = &first.scenario;
    let layout = first.layout;
    let dim = dims.state_dim();
    let h = scenario.dt;
    let bound = scenario.divergence_bound;
    debug_assert_eq!(T::WIDTH, LANES);
    let mut system: ClosedLoop<D, T, A> = ClosedLoop::from_runs(runs, dims);
    // Padding lanes repeat the last run, after-step operations and noise included.
    let mut after_steps: Vec<AfterStep> = (0..LANES)
        .map(|l| {
            let (prepared, compiled) = run(l);
            AfterStep::new(prepared, compiled)
        })
        .collect();
    // The box clamp runs on all lanes at once; the rest lane by lane, on the part of the
    // state they touch.
    let parameter_box = ParameterBox::<T>::for_lanes(
        |l| run(l).0.scenario.adaptive_law(),
        runs[0].1.adapted.clone(),
    );
    for after_step in &mut after_steps {
        after_step.take_parameter_box();
    }
    // Switching alone or the simplex alone run on all lanes at once (`lane_rules.rs`); any
    // other after-step operations lane by lane.
    let mut lane_rule = LaneRule::<T>::for_lanes(&after_steps, layout.n_models());
    let pipeline = lane_rule.is_none() && !after_steps[0].is_empty();
    let footprint = after_steps[0].footprint(&layout);
    let mut noise = LaneNoise::new(runs, first.n);
    let no_noise = vec![0.0; first.n];
    let mut lane_state = vec![0.0; dim];

    let x0: Vec<T> = (0..dim).map(|c| T::from_fn(|l| run(l).0.x0[c])).collect();
    let inputs = system.new_inputs();
    let mut stepper = Stepper::new(&mut system, scenario.method, h, x0, inputs);
    let mut metrics = MetricsAccumulator::<T>::with_tolerances(
        T::from_fn(|l| run(l).0.scenario.parameter_tolerance),
        T::from_fn(|l| run(l).0.scenario.tracking_tolerance),
    );
    let mut alive = T::splat_mask(true);
    let mut failures: Vec<Option<Error>> = vec![None; LANES];
    // Steps reached: all of them, or the steps before the one a lane diverged in.
    let mut steps = [first.n_steps; LANES];
    let mut some_dead = false;
    let bound_lanes = T::splat(bound);

    // The after-step operations of every live lane, on its unpacked state.
    macro_rules! after_step_lanes {
        ($after:ident, $state:ident, $lane_noise:ident => $body:expr) => {
            if pipeline {
                for l in 0..LANES {
                    if !T::mask_lane(alive, l) {
                        continue;
                    }
                    // Through the flat view: one scalar load or store per number.
                    let flat = T::flat(stepper.x());
                    for c in footprint.clone() {
                        lane_state[c] = flat[c * LANES + l];
                    }
                    let changes = {
                        let $lane_noise: &[f64] = if noise.sources.is_empty() {
                            &no_noise
                        } else {
                            &noise.rows[l]
                        };
                        let $after = &mut after_steps[l];
                        let $state = &mut lane_state[..];
                        $body
                    };
                    system.apply_changes(l, changes);
                    let flat = T::flat_mut(stepper.x_mut());
                    for c in footprint.clone() {
                        flat[c * LANES + l] = lane_state[c];
                    }
                }
            }
        };
    }

    let started = Instant::now();
    if let Some(packed) = noise.draw() {
        system.set_noise(packed);
    }
    after_step_lanes!(after, state, _lane_noise => after.start(&layout, (h, state), None));
    if let Some(rule) = &mut lane_rule {
        rule.start(&layout, stepper.x_mut());
    }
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
            if let Some(packed) = noise.draw() {
                system.set_noise(packed);
            }
        }
        stepper.advance(&mut system, k as u64);
        let t_next = (k + 1) as f64 * h;
        let dying = dying_lanes(&stepper.x_next()[..dim], alive, bound_lanes);
        if T::any(dying) {
            for l in (0..LANES).filter(|&l| T::mask_lane(dying, l)) {
                // The same error as the scalar path, from this lane's state.
                let state: Vec<f64> = stepper.x_next()[..dim].iter().map(|c| c.lane(l)).collect();
                failures[l] = Some(crate::engine::simulate::divergence_error(
                    &state, &layout, bound, t_next,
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
        if let Some(parameter_box) = &parameter_box {
            parameter_box.apply(stepper.x_mut());
        }
        after_step_lanes!(after, state, lane_noise => {
            after.apply(&layout, (t_next, h, state), lane_noise, None)
        });
        if let Some(rule) = &mut lane_rule {
            // Collected, then applied: the rule borrows the system's noise. Almost every step
            // changes nothing, and then nothing is looked at.
            let mut changes = [None; LANES];
            let mut any_change = false;
            rule.apply(
                (t_next, &layout),
                (stepper.x_mut(), system.noise()),
                (alive, &mut after_steps),
                |l, change| {
                    changes[l] = Some(change);
                    any_change = true;
                },
            );
            if any_change {
                for (l, change) in changes.into_iter().enumerate() {
                    if let Some(change) = change {
                        system.apply_changes(l, change);
                    }
                }
            }
        }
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

/// The live lanes of `alive` whose next state `x_next` left the divergence `bound` or is not
/// finite. Per lane, the largest |component| (NaN never wins the comparison) and a NaN
/// detector (v·0 is NaN for NaN and ±inf): three vector operations per component instead of
/// per-lane boolean logic. Shared by both families' kernels.
#[inline(always)]
pub(crate) fn dying_lanes<T: Lane>(x_next: &[T], alive: T::Mask, bound: T) -> T::Mask {
    let (mut largest, mut not_finite) = (T::splat(0.0), T::splat(0.0));
    for v in x_next {
        let magnitude = v.abs();
        largest = magnitude.max_by_compare(largest);
        not_finite += *v * 0.0;
    }
    // NaN never equals itself: `not_finite <= not_finite` fails exactly where a component was
    // NaN or ±inf.
    alive & (largest.gt(bound) | !not_finite.le(not_finite))
}

/// A dead lane keeps its last good state `x` in `x_next` (benign numbers for the others' sake).
#[inline(always)]
pub(crate) fn keep_dead_lanes<T: Lane>(x: &[T], x_next: &mut [T], alive: T::Mask) {
    for (next, now) in x_next.iter_mut().zip(x.iter()) {
        *next = T::select(alive, *next, *now);
    }
}

/// The outcomes of the first `runs` lanes: metrics (completed if still alive), failure, steps.
pub(crate) fn lane_outcomes<T: Lane>(
    metrics: &MetricsAccumulator<T>,
    alive: T::Mask,
    failures: Vec<Option<Error>>,
    steps: &[usize],
    runs: usize,
) -> Vec<LaneOutcome> {
    failures
        .into_iter()
        .zip(steps)
        .take(runs)
        .enumerate()
        .map(|(l, (failure, &steps))| LaneOutcome {
            metrics: metrics.finish_lane(l, T::mask_lane(alive, l)),
            failure,
            steps,
        })
        .collect()
}
