//! The simulation loop: prepare, integrate step by step, update metrics at every step, record
//! every `record_every` steps, stop on divergence.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use crate::engine::after_step::AfterStep;
use crate::engine::arithmetic::{fused_available, Arithmetic, Fused, Portable};
use crate::engine::compiled::Compiled;
use crate::engine::dims::{with_dims, Dims, Dynamic};
use crate::engine::dynamics::{ClosedLoop, Inputs, Observation};
use crate::engine::excitation::ExcitationMeter;
use crate::engine::integrate::{Stepper, System};
use crate::engine::isa::{isa, Isa};
use crate::engine::layout::{ControllerKind, Layout};
use crate::engine::metrics::{Metrics, MetricsAccumulator};
use crate::engine::noise::NoiseSource;
use crate::error::{Error, Result};
use crate::model::scenario::{ArithmeticMode, Prepared, Scenario};

/// The recorded trajectory, time-first and flattened row-major.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Trace {
    /// Recorded times, shape (K,).
    pub time: Vec<f64>,
    /// x_p, shape (K, n).
    pub x_p: Vec<f64>,
    /// x_m, shape (K, n).
    pub x_m: Vec<f64>,
    /// θ̂_p, shape (K, n).
    pub theta_hat: Vec<f64>,
    /// θ_p(t), shape (K, n).
    pub theta_p: Vec<f64>,
    /// u, shape (K,).
    pub u: Vec<f64>,
    /// α, shape (K, N); empty for direct MRAC.
    pub alpha: Vec<f64>,
    /// θ_i(t), shape (K, N, n); empty for direct MRAC.
    pub theta_models: Vec<f64>,
    /// k, shape (K, n); empty unless direct MRAC.
    pub k: Vec<f64>,
    /// The smallest singular value of E, shape (K,); empty unless N ≥ 2.
    pub e_matrix_min_singular: Vec<f64>,
    /// The model in use, shape (K,); empty unless switching and tuning.
    pub active_model: Vec<i64>,
}

/// Solver statistics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stats {
    /// Steps taken.
    pub steps: usize,
    /// Evaluations of the vector field.
    pub rhs_evaluations: usize,
    /// Wall time of the integration loop (s).
    pub wall_time: f64,
}

/// Everything one run produced. A diverged run still carries its trace and metrics up to the
/// last finite state, with `failure` saying where and when.
#[derive(Debug, Clone)]
pub struct Simulation {
    pub n: usize,
    pub n_models: usize,
    pub trace: Trace,
    pub metrics: Metrics,
    pub stats: Stats,
    pub failure: Option<Error>,
    /// Events worth telling the user: algebraic estimates made or skipped, with times.
    pub log: Vec<String>,
    /// `∫ EᵀE dt` over the steps reached, row-major (N−1) × (N−1), when the scenario asked for
    /// it (banks of N ≥ 2 models).
    pub excitation_gram: Option<Vec<f64>>,
    /// Switches made (switching and tuning only): every one, not only those the record shows.
    pub switches: Option<usize>,
}

impl Simulation {
    /// `Err(Error::OutOfMemory)` if the run could not start for want of memory for its
    /// record (it is then no result at all), else the simulation.
    pub fn refused_memory(self) -> Result<Self> {
        match self.failure {
            Some(error @ Error::OutOfMemory { .. }) => Err(error),
            _ => Ok(self),
        }
    }

    pub fn success(&self) -> bool {
        self.failure.is_none()
    }

    /// "completed" or the failure's description.
    pub fn message(&self) -> String {
        match &self.failure {
            None => "completed".to_string(),
            Some(error) => error.to_string(),
        }
    }
}

/// Validates and runs one scenario. Bad input is an `Err(Error::Configuration)`; divergence is
/// an `Ok` simulation with `failure` set.
pub fn simulate(scenario: &Scenario) -> Result<Simulation> {
    let prepared = scenario.prepare()?;
    run_prepared(&prepared).refused_memory()
}

/// Runs a prepared scenario, choosing a loop compiled for its sizes where one exists.
pub fn run_prepared(prepared: &Prepared) -> Simulation {
    run_prepared_cancellable(prepared, None)
}

/// Steps between two looks at the cancellation flag: at ~0.1-1 µs per step, a few ms.
pub(crate) const CANCEL_CHECK_INTERVAL: usize = 1 << 14;

/// [`run_prepared`] that stops (with `failure = Some(Error::Cancelled)`) soon after `cancel`
/// is set: the flag is read every `CANCEL_CHECK_INTERVAL` steps.
pub fn run_prepared_cancellable(prepared: &Prepared, cancel: Option<&AtomicBool>) -> Simulation {
    run_prepared_on(prepared, cancel, isa())
}

/// [`run_prepared_cancellable`] with the loop built for `isa` (or the best one below it this
/// CPU runs): for tests and benchmarks, as every build gives the same numbers.
pub fn run_prepared_on(prepared: &Prepared, cancel: Option<&AtomicBool>, isa: Isa) -> Simulation {
    with_dims!(prepared, dims => run_dispatched(prepared, dims, cancel, isa))
}

/// Runs with the generic sizes [`Dynamic`] only (for tests that compare both paths).
pub fn run_prepared_dynamic(prepared: &Prepared) -> Simulation {
    run_dispatched(prepared, Dynamic::of(prepared), None, isa())
}

/// The loop built for AVX2 where the CPU has it (AVX-512 adds nothing at one run's sizes: its
/// state fills a few AVX2 registers), the baseline build otherwise; with fused arithmetic
/// where the scenario asks for it and the CPU has FMA (`arithmetic.rs`).
fn run_dispatched<D: Dims>(
    prepared: &Prepared,
    dims: D,
    cancel: Option<&AtomicBool>,
    isa: Isa,
) -> Simulation {
    let fused = prepared.scenario.arithmetic == ArithmeticMode::Fast && fused_available(isa);
    match isa {
        #[cfg(target_arch = "x86_64")]
        _ if fused => {
            // SAFETY: the CPU supports AVX2 and FMA (`fused_available`).
            unsafe { run_fused(prepared, dims, cancel) }
        }
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 | Isa::Avx2 if std::arch::is_x86_feature_detected!("avx2") => {
            // SAFETY: the CPU supports AVX2 (checked in the guard).
            unsafe { run_avx2(prepared, dims, cancel) }
        }
        _ => run_with::<D, Portable>(prepared, dims, cancel),
    }
}

/// [`run_with`] with arithmetic `$arithmetic`, compiled with the instruction sets `$features`
/// enabled (callers check that the CPU has them): AVX2 vectorises the integrator's updates
/// four wide; FMA is what the fused arithmetic needs.
macro_rules! loop_for {
    ($name:ident, $arithmetic:ty, $features:literal) => {
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = $features)]
        unsafe fn $name<D: Dims>(
            prepared: &Prepared,
            dims: D,
            cancel: Option<&AtomicBool>,
        ) -> Simulation {
            run_with::<D, $arithmetic>(prepared, dims, cancel)
        }
    };
}
loop_for!(run_avx2, Portable, "avx2");
loop_for!(run_fused, Fused, "avx2,fma");

/// The loop itself, inlined into each instruction set's build.
#[inline(always)]
fn run_with<D: Dims, A: Arithmetic>(
    prepared: &Prepared,
    dims: D,
    cancel: Option<&AtomicBool>,
) -> Simulation {
    let scenario = &prepared.scenario;
    let compiled = Compiled::of(prepared);
    let mut system: ClosedLoop<D, f64, A> = ClosedLoop::from_runs(&[(prepared, &compiled)], dims);
    let mut after_step = AfterStep::new(prepared, &compiled);
    // Without after-step operations the loop skips the call (not inlined: ~10 % of a step).
    let pipeline = !after_step.is_empty();
    let layout = prepared.layout;
    let h = scenario.dt;
    let n_steps = prepared.n_steps;
    let evaluations_per_step = scenario.method.evaluations_per_step();

    let mut observation = system.new_observation();
    let mut metrics =
        MetricsAccumulator::new(scenario.parameter_tolerance, scenario.tracking_tolerance);
    let mut log = Vec::new();
    let mut trace = match Trace::with_capacity(&layout, scenario.max_records()) {
        Ok(trace) => trace,
        Err(refused) => {
            return Simulation {
                n: layout.n,
                n_models: layout.n_models(),
                trace: Trace::default(),
                metrics: metrics.finish(false),
                stats: Stats {
                    steps: 0,
                    rhs_evaluations: 0,
                    wall_time: 0.0,
                },
                failure: Some(refused),
                log,
                excitation_gram: None,
                switches: None,
            }
        }
    };
    let mut meter = scenario.record_excitation.then(ExcitationMeter::default);

    // ν_k is drawn at the start of step k and held over its stages; the initial observation
    // and the record after step k use the sample held then.
    let mut noise = scenario
        .measurement_noise
        .as_ref()
        .map(|m| NoiseSource::new(&m.std, m.seed));
    let mut sample = vec![0.0; dims.n()];
    let mut draw_noise = |system: &mut ClosedLoop<D, f64, A>, sample: &mut [f64]| {
        if let Some(source) = &mut noise {
            source.sample(sample);
            system.set_noise(sample);
        }
    };

    let started = Instant::now();
    draw_noise(&mut system, &mut sample);
    let inputs = system.new_inputs();
    let mut run = Stepper::new(&mut system, scenario.method, h, prepared.x0.clone(), inputs);
    // θ̂, α and u of the current state and its row of the record at time `$t`.
    macro_rules! record {
        ($t:expr) => {{
            system.observe(&run.inputs, run.x(), &mut observation);
            trace.push(
                &layout,
                ($t, run.x()),
                &run.inputs,
                &observation,
                &mut meter,
                after_step.active_model(),
            );
        }};
    }
    let changes = after_step.start(&layout, (h, run.x_mut()), Some(&mut log));
    system.apply_changes(0, changes);
    metrics.update_lanes(true, 0.0, system.squared_errors(&run.inputs, run.x()));
    record!(0.0);

    let mut failure = None;
    let mut steps = 0;
    for k in 0..n_steps {
        if k % CANCEL_CHECK_INTERVAL == 0 && cancel.is_some_and(|flag| flag.load(Ordering::Relaxed))
        {
            failure = Some(Error::Cancelled { time: k as f64 * h });
            break;
        }
        let t_next = (k + 1) as f64 * h;
        if k > 0 {
            draw_noise(&mut system, &mut sample);
        }
        run.advance(&mut system, k as u64);
        let next = &run.x_next()[..system.dim()];
        if any_outside(next, scenario.divergence_bound) {
            failure = Some(divergence_error(
                next,
                &layout,
                scenario.divergence_bound,
                t_next,
            ));
            break;
        }
        run.accept();
        steps = k + 1;
        if pipeline {
            let changes =
                after_step.apply(&layout, (t_next, h, run.x_mut()), &sample, Some(&mut log));
            system.apply_changes(0, changes);
        }
        metrics.update_lanes(true, t_next, system.squared_errors(&run.inputs, run.x()));
        if steps % scenario.record_every == 0 || steps == n_steps {
            record!(t_next);
        }
    }
    after_step.summary(&mut log);
    let last_time = steps as f64 * h;
    if failure.is_some() && trace.time.last() != Some(&last_time) {
        // The last finite state belongs to the partial result even off the record grid.
        record!(last_time);
    }
    let wall_time = started.elapsed().as_secs_f64();
    Simulation {
        n: layout.n,
        n_models: layout.n_models(),
        trace,
        metrics: metrics.finish(failure.is_none()),
        stats: Stats {
            steps,
            rhs_evaluations: steps * evaluations_per_step,
            wall_time,
        },
        failure,
        log,
        switches: after_step.switches(),
        excitation_gram: after_step.into_gram(),
    }
}

impl Trace {
    /// An empty trace with room for `records` recorded times, or `Error::OutOfMemory` if the
    /// system refuses that much: the record is the one allocation of a run that grows with
    /// its length, so it is asked for whole, before the loop, where a refusal can become a
    /// Python `MemoryError` instead of an abort half-way through.
    fn with_capacity(layout: &Layout, records: usize) -> Result<Self> {
        let n = layout.n;
        let n_models = layout.n_models();
        let gains = if matches!(layout.kind, ControllerKind::Direct) {
            n
        } else {
            0
        };
        let mut trace = Trace::default();
        let switching = usize::from(layout.index_states > 0);
        let refused = |bytes: usize| Error::OutOfMemory {
            what: format!("the record of {records} times"),
            bytes,
        };
        let count = records.saturating_mul(switching);
        trace
            .active_model
            .try_reserve_exact(count)
            .map_err(|_| refused(count.saturating_mul(8)))?;
        let reservations: [(&mut Vec<f64>, usize); 10] = [
            (&mut trace.time, 1),
            (&mut trace.x_p, n),
            (&mut trace.x_m, n),
            (&mut trace.theta_hat, n),
            (&mut trace.theta_p, n),
            (&mut trace.u, 1),
            (&mut trace.alpha, n_models),
            (&mut trace.theta_models, n_models * n),
            (&mut trace.k, gains),
            (&mut trace.e_matrix_min_singular, usize::from(n_models >= 2)),
        ];
        let total = records
            .saturating_mul(layout.record_width())
            .saturating_mul(8);
        for (values, width) in reservations {
            values
                .try_reserve_exact(records.saturating_mul(width))
                .map_err(|_| refused(total))?;
        }
        Ok(trace)
    }

    /// Number of recorded times K.
    pub fn len(&self) -> usize {
        self.time.len()
    }

    pub fn is_empty(&self) -> bool {
        self.time.is_empty()
    }

    fn push(
        &mut self,
        layout: &Layout,
        (t, x): (f64, &[f64]),
        inputs: &Inputs,
        observation: &Observation,
        meter: &mut Option<ExcitationMeter>,
        active_model: Option<usize>,
    ) {
        self.time.push(t);
        self.active_model.extend(active_model.map(|i| i as i64));
        self.x_p.extend_from_slice(&x[layout.x_p()]);
        self.x_m.extend_from_slice(&x[layout.x_m()]);
        self.theta_hat.extend_from_slice(&observation.theta_hat);
        self.theta_p.extend_from_slice(&inputs.theta_p);
        self.u.push(observation.u);
        match layout.kind {
            ControllerKind::Direct => self.k.extend_from_slice(&x[layout.gains()]),
            ControllerKind::Bank { .. } => {
                self.alpha.extend_from_slice(&observation.alpha);
                self.theta_models
                    .extend_from_slice(&x[layout.theta_models()]);
                if let Some(meter) = meter {
                    self.e_matrix_min_singular
                        .extend(meter.e_matrix_min_singular(layout, x));
                }
            }
        }
    }
}

/// Whether a component of `x` is NaN or beyond ±`bound` (±inf included): one branch-free pass
/// per step, inlined into the sized loop so that it vectorises. One comparison per component,
/// `!(|v| ≤ bound)`, which fails for NaN: the same verdict as `v.is_nan() || |v| > bound` for
/// the finite bound validation admits, with half the comparisons and no NaN test.
#[inline(always)]
#[allow(clippy::neg_cmp_op_on_partial_ord)] // the negation is the point: it catches NaN
pub(crate) fn any_outside(x: &[f64], bound: f64) -> bool {
    x.iter()
        .fold(false, |outside, v| outside | !(v.abs() <= bound))
}

/// The integration error for the first component of `x` that is NaN or beyond ±`bound`
/// (only called once [`any_outside`] said there is one).
#[cold]
pub(crate) fn divergence_error(x: &[f64], layout: &Layout, bound: f64, t: f64) -> Error {
    divergence_error_named(x, bound, t, |index| layout.describe(index))
}

/// [`divergence_error`] for any state, its components named by `describe`.
#[cold]
pub(crate) fn divergence_error_named(
    x: &[f64],
    bound: f64,
    t: f64,
    describe: impl FnOnce(usize) -> String,
) -> Error {
    let index = x
        .iter()
        .position(|v| v.is_nan() || v.abs() > bound)
        .unwrap_or(0);
    let value = x[index];
    let reason = if value.is_finite() {
        format!("|value| exceeds the divergence bound {bound:e}")
    } else {
        "non-finite value".to_string()
    };
    Error::Integration {
        time: t,
        part: describe(index),
        value,
        reason,
    }
}
