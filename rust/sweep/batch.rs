//! Many runs of one scenario: per-run overrides of numeric fields, rayon across threads,
//! metrics only (no traces unless asked), faults kept to their run, cancellation.
//!
//! A [`Batch`] is a base [`Scenario`] plus [`Override`]s, each a dotted field and one row of
//! values per run. Run `i` is the base with every override's row `i` written in; it is
//! validated like any scenario, so a bad row is a configuration error naming the run and the
//! field. Runs are independent, so the results do not depend on the thread count or on how a
//! sweep is cut into chunks: [`run_batch`] over `0..R` equals the concatenation of
//! [`run_batch`] over any partition of `0..R`.

use std::ops::Range;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::OnceLock;

use rayon::prelude::*;

use crate::engine::metrics::Metrics;
use crate::engine::simulate::Simulation;
use crate::error::{require_finite, Error, Result};
use crate::model::scenario::Scenario;
use crate::sweep::ensemble::{self, Isa, LANES};
use crate::sweep::family::{Ensemble, SweepFamily};

/// A numeric field of a scenario that a sweep may vary from run to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Field {
    /// `plant.theta`, shape (n,): constant plant parameters (replacing any signal).
    PlantTheta,
    /// `plant.x0`, shape (n,).
    PlantX0,
    /// `reference.theta`, shape (n,).
    ReferenceTheta,
    /// `reference.x0`, shape (n,).
    ReferenceX0,
    /// `controller.gamma`, a scalar.
    Gamma,
    /// `controller.alpha_gain`, a scalar (second level).
    AlphaGain,
    /// `controller.theta0`, shape (n,) (indirect MRAC).
    Theta0,
    /// `controller.k0`, shape (n,) (direct MRAC).
    K0,
    /// `controller.alpha0`, shape (N,) (second level).
    Alpha0,
    /// `controller.models`, shape (N, n) flattened row-major (second level).
    Models,
    /// `t_final`, a scalar (s).
    TFinal,
    /// `parameter_tolerance`, a scalar.
    ParameterTolerance,
    /// `tracking_tolerance`, a scalar.
    TrackingTolerance,
}

impl Field {
    /// Every field a sweep may vary, by its dotted name.
    pub const ALL: [(&'static str, Field); 13] = [
        ("plant.theta", Field::PlantTheta),
        ("plant.x0", Field::PlantX0),
        ("reference.theta", Field::ReferenceTheta),
        ("reference.x0", Field::ReferenceX0),
        ("controller.gamma", Field::Gamma),
        ("controller.alpha_gain", Field::AlphaGain),
        ("controller.theta0", Field::Theta0),
        ("controller.k0", Field::K0),
        ("controller.alpha0", Field::Alpha0),
        ("controller.models", Field::Models),
        ("t_final", Field::TFinal),
        ("parameter_tolerance", Field::ParameterTolerance),
        ("tracking_tolerance", Field::TrackingTolerance),
    ];

    /// The shape of one run's value, in the plant order n and the number of models N:
    /// `"()"`, `"(n,)"`, `"(N,)"` or `"(N, n)"` (what `mmac.SWEEP_FIELDS` shows).
    pub fn shape(self) -> &'static str {
        match self {
            Field::PlantTheta
            | Field::PlantX0
            | Field::ReferenceTheta
            | Field::ReferenceX0
            | Field::Theta0
            | Field::K0 => "(n,)",
            Field::Gamma
            | Field::AlphaGain
            | Field::TFinal
            | Field::ParameterTolerance
            | Field::TrackingTolerance => "()",
            Field::Alpha0 => "(N,)",
            Field::Models => "(N, n)",
        }
    }

    /// The field called `name`, or a configuration error listing the ones there are.
    pub fn parse(name: &str, path: &str) -> Result<Field> {
        Self::ALL
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, field)| *field)
            .ok_or_else(|| {
                let names: Vec<&str> = Self::ALL.iter().map(|(n, _)| *n).collect();
                Error::config(
                    path,
                    format!(
                        "cannot vary {name:?}; the fields a sweep can vary are {}",
                        names.join(", ")
                    ),
                )
            })
    }

    /// The dotted name.
    pub fn name(self) -> &'static str {
        Self::ALL
            .iter()
            .find(|(_, field)| *field == self)
            .map(|(n, _)| *n)
            .unwrap_or("?")
    }
}

/// A shape as Python writes a tuple: `()`, `(3,)`, `(3, 2)`.
fn shape_text<T: std::fmt::Display>(dims: &[T]) -> String {
    match dims {
        [one] => format!("({one},)"),
        _ => {
            let parts: Vec<String> = dims.iter().map(ToString::to_string).collect();
            format!("({})", parts.join(", "))
        }
    }
}

/// One varied field given as an array whose first axis is the run: its dotted name, the
/// array's shape and its values row-major.
pub type ArrayOverride = (String, Vec<usize>, Vec<f64>);

/// Checks sweep inputs given as arrays whose first axis is the run against `base`: each a field a sweep can vary and
/// `base`'s controller has, each of shape (runs, one run's shape) with the same number of
/// runs (`runs` if given, else the first array's), at least one run, every value finite.
/// Returns the number of runs (`runs`, or 0 if nothing is given). Errors name the override:
/// `overrides["plant.theta"]`, `overrides["plant.x0"][3, 1]`.
pub fn check_arrays<F: SweepFamily>(
    base: &F,
    arrays: &[ArrayOverride],
    runs: Option<usize>,
) -> Result<usize> {
    let mut runs = runs;
    for (name, shape, values) in arrays {
        let path = format!("overrides[{name:?}]");
        let field = Field::parse(name, &path)?;
        let run_shape = base.run_shape(field, &path)?;
        if shape.len() != run_shape.len() + 1 || shape[1..] != run_shape[..] {
            let expected: Vec<String> = std::iter::once("runs".to_string())
                .chain(run_shape.iter().map(ToString::to_string))
                .collect();
            return Err(Error::config(
                &path,
                format!(
                    "expected shape {}, got shape {}",
                    shape_text(&expected),
                    shape_text(shape)
                ),
            ));
        }
        match runs {
            Some(expected) if shape[0] != expected => {
                return Err(Error::config(
                    &path,
                    format!(
                        "expected {expected} runs like the other varied fields, got {}",
                        shape[0]
                    ),
                ))
            }
            _ => runs = Some(shape[0]),
        }
        if shape[0] == 0 {
            return Err(Error::config(&path, "expected at least one run, got 0"));
        }
        if let Some(flat) = values.iter().position(|v| !v.is_finite()) {
            let mut index = vec![0; shape.len()];
            let mut rest = flat;
            for (slot, &dim) in index.iter_mut().zip(shape).rev() {
                *slot = rest % dim.max(1);
                rest /= dim.max(1);
            }
            let index: Vec<String> = index.iter().map(ToString::to_string).collect();
            return Err(Error::config(
                format!("{path}[{}]", index.join(", ")),
                format!("expected a finite number, got {}", values[flat]),
            ));
        }
    }
    Ok(runs.unwrap_or(0))
}

/// One varied field: `values` holds one row of `width` numbers per run, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct Override {
    pub field: Field,
    pub values: Vec<f64>,
    pub width: usize,
}

/// A base scenario (of either family, see [`SweepFamily`]) and what changes from run to run.
#[derive(Debug, Clone)]
pub struct Batch<F: SweepFamily = Scenario> {
    base: F,
    overrides: Vec<Override>,
    runs: usize,
    /// The sweep-wide index of this batch's run 0 (a chunk of a larger sweep starts later):
    /// used in messages and to pick the traced runs.
    first_run: usize,
    /// Runs whose sweep-wide index is below this keep the base's recording; the others record
    /// only their first and last state (the metrics are kept at every step either way).
    traced_runs: usize,
    /// The measurement noise seed of each run, if the sweep sets them.
    seeds: Option<Vec<u64>>,
    /// The ensemble kernel's instruction set, fixed when the batch is made (reading the
    /// environment then, not from the worker threads).
    isa: Isa,
}

/// What a sweep keeps of one run (`S`: the family's simulation, kept for traced runs).
#[derive(Debug, Clone)]
pub struct RunSummary<S = Simulation> {
    pub metrics: Metrics,
    /// `None` if the run completed, else its failure (divergence) as a message.
    pub failure: Option<String>,
    /// The time of the failure (s); NaN if the run completed.
    pub failure_time: f64,
    /// Steps taken.
    pub steps: usize,
    /// Wall time of the run's loop (s).
    pub wall_time: f64,
    /// The whole simulation, for the first `traced_runs` runs only. Boxed: a `Simulation` is
    /// about 500 bytes even with an empty trace, and a sweep keeps one summary per run (twice
    /// at its peak), so inline it would be most of a sweep's memory.
    pub simulation: Option<Box<S>>,
    /// Whether the run went through the SIMD ensemble kernel (else the scalar loop).
    pub ensemble: bool,
}

impl<F: SweepFamily> Batch<F> {
    /// A batch of `runs` runs of `base` (sweep-wide indices `first_run..first_run + runs`),
    /// with each override's field checked to exist for the base's controller, its rows to have
    /// the field's width and its values to be finite.
    pub fn new(
        base: F,
        overrides: Vec<(String, Vec<f64>)>,
        runs: usize,
        first_run: usize,
        traced_runs: usize,
    ) -> Result<Batch<F>> {
        let mut checked = Vec::with_capacity(overrides.len());
        for (name, values) in overrides {
            let path = format!("overrides[{name:?}]");
            let field = Field::parse(&name, &path)?;
            if checked.iter().any(|o: &Override| o.field == field) {
                return Err(Error::config(path, "given twice"));
            }
            let width = base.run_shape(field, &path)?.iter().product();
            if values.len() != runs * width {
                return Err(Error::config(
                    &path,
                    format!(
                        "expected {runs} runs of {width} value(s) ({} numbers), got {}",
                        runs * width,
                        values.len()
                    ),
                ));
            }
            require_finite(&path, &values)?;
            checked.push(Override {
                field,
                values,
                width,
            });
        }
        Ok(Batch {
            base,
            overrides: checked,
            runs,
            first_run,
            traced_runs,
            seeds: None,
            isa: ensemble::isa(),
        })
    }

    /// Gives run `i` the measurement noise seed `seeds[i]` (one per run; the base scenario must
    /// have measurement noise).
    pub fn with_seeds(mut self, seeds: Vec<u64>) -> Result<Batch<F>> {
        if !self.base.has_noise() {
            return Err(Error::config(
                "seeds",
                "the scenario has no measurement noise, so there is nothing to seed",
            ));
        }
        if seeds.len() != self.runs {
            return Err(Error::config(
                "seeds",
                format!(
                    "expected {} seeds (one per run), got {}",
                    self.runs,
                    seeds.len()
                ),
            ));
        }
        self.seeds = Some(seeds);
        Ok(self)
    }

    /// Number of runs.
    pub fn runs(&self) -> usize {
        self.runs
    }

    /// Whether run `run` (of this batch) keeps its recording.
    fn is_traced(&self, run: usize) -> bool {
        self.first_run + run < self.traced_runs
    }

    /// Run `run`'s scenario: the base with each override's row written in, recording only the
    /// first and last state unless the run is traced.
    pub fn scenario(&self, run: usize) -> F {
        let mut scenario = self.base.clone();
        for o in &self.overrides {
            scenario.apply(o.field, &o.values[run * o.width..(run + 1) * o.width]);
        }
        if let Some(seeds) = &self.seeds {
            scenario.seed_noise(seeds[run]);
        }
        if !self.is_traced(run) {
            scenario.record_ends_only();
        }
        scenario
    }

    /// Validates every run's scenario before any runs (so a bad row fails the sweep at once
    /// with the run it is in, not after hours): `runs[17].controller.gamma: ...`.
    pub fn validate(&self, range: Range<usize>) -> Result<()> {
        self.validate_cancellable(range, &AtomicBool::new(false))
    }

    /// [`Batch::validate`] that stops with `Error::Cancelled` soon after `cancel` is set.
    fn validate_cancellable(&self, range: Range<usize>, cancel: &AtomicBool) -> Result<()> {
        for run in range {
            if run % 1024 == 0 && cancel.load(Ordering::Relaxed) {
                return Err(Error::Cancelled { time: f64::NAN });
            }
            self.scenario(run)
                .check()
                .map_err(|error| with_run(error, self.first_run + run))?;
        }
        Ok(())
    }
}

fn with_run(error: Error, run: usize) -> Error {
    match error {
        Error::Configuration { field, message } => Error::Configuration {
            field: format!("runs[{run}].{field}"),
            message,
        },
        other => other,
    }
}

/// How the runs of a batch are integrated.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Engine {
    /// The ensemble kernel for groups of runs it supports, the scalar loop for the others.
    Auto,
    /// The scalar loop for every run (the reference the ensemble kernel is tested against).
    Scalar,
}

/// Runs `range` of the batch on `threads` threads (0: as many as cores), in order. `done`
/// counts finished runs (for a progress display); setting `cancel` stops the sweep within
/// a few ms and returns `Err(Error::Cancelled)`.
///
/// Traced runs take the scalar loop; the others go in groups of [`LANES`] consecutive runs,
/// each group into the ensemble kernel when every run of it fits (see
/// [`crate::sweep::ensemble::supports`]) and `engine` allows, else run by run.
pub fn run_batch<F: SweepFamily>(
    batch: &Batch<F>,
    range: Range<usize>,
    threads: usize,
    engine: Engine,
    cancel: &AtomicBool,
    done: &AtomicUsize,
) -> Result<Vec<RunSummary<F::Simulation>>> {
    if range.end > batch.runs || range.start > range.end {
        return Err(Error::config(
            "range",
            format!(
                "expected a range within 0..{}, got {}..{}",
                batch.runs, range.start, range.end
            ),
        ));
    }
    batch.validate_cancellable(range.clone(), cancel)?;
    let groups = work_groups(batch, range, engine);
    // More threads than groups, or than a few per core, only cost memory and switching.
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let threads = if threads == 0 {
        0
    } else {
        threads.min(groups.len().max(1)).min(4 * cores)
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| Error::config("threads", e.to_string()))?;
    // A run that cannot get memory for its record stops the whole batch with that error.
    let fatal = OnceLock::new();
    let stop = Stop {
        cancel,
        fatal: &fatal,
    };
    let outcomes: Vec<Option<Vec<RunSummary<F::Simulation>>>> = pool.install(|| {
        groups
            .into_par_iter()
            .map(|group| {
                if cancel.load(Ordering::Relaxed) {
                    return None;
                }
                let summaries = run_group(batch, group.clone(), engine, &stop);
                done.fetch_add(group.len(), Ordering::Relaxed);
                summaries
            })
            .collect()
    });
    if let Some(error) = fatal.into_inner() {
        return Err(error);
    }
    if cancel.load(Ordering::Relaxed) {
        return Err(Error::Cancelled { time: f64::NAN });
    }
    Ok(outcomes.into_iter().flatten().flatten().collect())
}

/// Consecutive runs that are integrated together: a traced run alone, the others by
/// [`LANES`] (by one with the scalar engine).
fn work_groups<F: SweepFamily>(
    batch: &Batch<F>,
    range: Range<usize>,
    engine: Engine,
) -> Vec<Range<usize>> {
    let width = match engine {
        Engine::Auto => LANES,
        Engine::Scalar => 1,
    };
    let mut groups = Vec::new();
    let mut start = range.start;
    while start < range.end {
        let stop = if batch.is_traced(start) {
            start + 1
        } else {
            (start + width).min(range.end)
        };
        groups.push(start..stop);
        start = stop;
    }
    groups
}

/// One group of runs, in the ensemble kernel if they all fit it, else one by one; `None` if
/// cancelled.
fn run_group<F: SweepFamily>(
    batch: &Batch<F>,
    group: Range<usize>,
    engine: Engine,
    stop: &Stop<'_>,
) -> Option<Vec<RunSummary<F::Simulation>>> {
    if engine == Engine::Auto && group.len() > 1 {
        let scenarios: Vec<F> = group.clone().map(|run| batch.scenario(run)).collect();
        match F::run_lanes(&scenarios, stop.cancel, batch.isa) {
            Ensemble::Done(outcomes, wall_time) => {
                return Some(
                    outcomes
                        .into_iter()
                        .map(|outcome| RunSummary {
                            ensemble: true,
                            ..summary(
                                outcome.metrics,
                                outcome.failure,
                                outcome.steps,
                                wall_time,
                                None,
                            )
                        })
                        .collect(),
                )
            }
            Ensemble::Cancelled => return None,
            Ensemble::Unsupported => {}
        }
    }
    group.map(|run| run_one(batch, run, stop)).collect()
}

/// A run's summary from its metrics and failure (`wall_time`: of its loop, or of its group's).
fn summary<S>(
    metrics: Metrics,
    failure: Option<Error>,
    steps: usize,
    wall_time: f64,
    simulation: Option<Box<S>>,
) -> RunSummary<S> {
    let failure_time = match &failure {
        Some(Error::Integration { time, .. }) => *time,
        _ => f64::NAN,
    };
    RunSummary {
        metrics,
        failure: failure.as_ref().map(Error::to_string),
        failure_time,
        steps,
        wall_time,
        simulation,
        ensemble: false,
    }
}

/// How the threads of a batch stop together: the cancellation flag, and the error (out of
/// memory) that stopped them, if it was not a cancellation.
struct Stop<'a> {
    cancel: &'a AtomicBool,
    fatal: &'a OnceLock<Error>,
}

/// One run on the scalar loop; `None` if it was cancelled or refused memory (which then
/// stops the batch).
fn run_one<F: SweepFamily>(
    batch: &Batch<F>,
    run: usize,
    stop: &Stop<'_>,
) -> Option<RunSummary<F::Simulation>> {
    // `validate` has checked this scenario once already, so only memory can refuse it.
    let outcome = match batch.scenario(run).run_scalar(stop.cancel) {
        Ok(outcome) => outcome,
        Err(error) => {
            let _ = stop.fatal.set(error);
            stop.cancel.store(true, Ordering::Relaxed);
            return None;
        }
    };
    if matches!(outcome.failure, Some(Error::Cancelled { .. })) {
        return None;
    }
    Some(summary(
        outcome.metrics,
        outcome.failure,
        outcome.steps,
        outcome.wall_time,
        batch.is_traced(run).then(|| Box::new(outcome.simulation)),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::simulate::simulate;
    use crate::model::paper::{example1, example1_second_level};
    use crate::model::scenario::Controller;
    use crate::model::signal::Signal;

    /// The metrics bit for bit (NaN equals NaN: "not reached" is NaN).
    fn bits(m: &Metrics) -> [u64; 6] {
        [
            m.ise,
            m.max_tracking_error,
            m.final_tracking_error,
            m.final_parameter_error,
            m.parameter_convergence_time,
            m.tracking_convergence_time,
        ]
        .map(f64::to_bits)
    }

    /// Every run of `b` on `threads` threads, not cancelled.
    fn run_all(b: &Batch, threads: usize, engine: Engine) -> Vec<RunSummary> {
        let (none, count) = (AtomicBool::new(false), AtomicUsize::new(0));
        run_batch(b, 0..b.runs(), threads, engine, &none, &count).unwrap()
    }

    fn batch(runs: usize, theta: Vec<f64>) -> Batch {
        let base = example1(example1_second_level(true), 2.0, 10);
        Batch::new(base, vec![("plant.theta".into(), theta)], runs, 0, 0).unwrap()
    }

    #[test]
    fn a_batch_run_has_the_metrics_of_the_same_scenario_simulated_alone() {
        let theta = vec![5.0, 3.0, 2.0, 1.0, 7.0, 4.0];
        let b = batch(3, theta.clone());
        let results = run_all(&b, 2, Engine::Auto);
        for (run, summary) in results.iter().enumerate() {
            let mut alone = example1(example1_second_level(true), 2.0, 10);
            alone.plant.theta = theta[2 * run..2 * run + 2]
                .iter()
                .map(|&v| Signal::constant(v))
                .collect();
            let expected = simulate(&alone).unwrap().metrics;
            assert_eq!(bits(&summary.metrics), bits(&expected), "run {run}");
        }
    }

    #[test]
    fn results_do_not_depend_on_threads_or_chunks() {
        let theta: Vec<f64> = (0..16).map(|i| 1.0 + 0.5 * i as f64).collect();
        let b = batch(8, theta);
        let none = AtomicBool::new(false);
        let count = AtomicUsize::new(0);
        let one = run_batch(&b, 0..8, 1, Engine::Scalar, &none, &count).unwrap();
        let two = run_batch(&b, 0..8, 2, Engine::Auto, &none, &count).unwrap();
        let mut chunks = run_batch(&b, 0..3, 2, Engine::Auto, &none, &count).unwrap();
        chunks.extend(run_batch(&b, 3..8, 1, Engine::Auto, &none, &count).unwrap());
        for ((a, b), c) in one.iter().zip(&two).zip(&chunks) {
            assert_eq!(bits(&a.metrics), bits(&b.metrics));
            assert_eq!(bits(&a.metrics), bits(&c.metrics));
        }
        assert_eq!(count.load(Ordering::Relaxed), 24);
    }

    #[test]
    fn a_bad_row_names_its_run_and_field_and_a_wrong_width_its_override() {
        let base = example1(example1_second_level(true), 1.0, 10);
        let gamma = Batch::new(
            base.clone(),
            vec![("controller.gamma".into(), vec![1.0, -1.0])],
            2,
            10,
            0,
        )
        .unwrap();
        let error = gamma.validate(0..2).unwrap_err();
        assert!(
            error.to_string().starts_with("runs[11].controller.gamma"),
            "{error}"
        );
        let wide = Batch::new(
            base.clone(),
            vec![("plant.x0".into(), vec![1.0; 3])],
            2,
            0,
            0,
        );
        assert!(wide
            .unwrap_err()
            .to_string()
            .starts_with("overrides[\"plant.x0\"]"));
        let unknown = Batch::new(base.clone(), vec![("plant.mass".into(), vec![])], 0, 0, 0);
        assert!(unknown
            .unwrap_err()
            .to_string()
            .contains("cannot vary \"plant.mass\""));
        let theta0 = Batch::new(
            base,
            vec![("controller.theta0".into(), vec![0.0; 2])],
            1,
            0,
            0,
        );
        assert!(theta0
            .unwrap_err()
            .to_string()
            .contains("has no such field"));
    }

    #[test]
    fn arrays_are_checked_by_shape_run_count_and_value() {
        let base = example1(example1_second_level(true), 1.0, 10);
        let array = |name: &str, shape: &[usize], values: Vec<f64>| -> ArrayOverride {
            (name.to_string(), shape.to_vec(), values)
        };
        let message = |arrays: &[ArrayOverride]| check_arrays(&base, arrays, None).unwrap_err();
        let good = [
            array("plant.theta", &[2, 2], vec![1.0; 4]),
            array("controller.models", &[2, 3, 2], vec![0.0; 12]),
            array("controller.gamma", &[2], vec![1.0; 2]),
        ];
        assert_eq!(check_arrays(&base, &good, None), Ok(2));
        assert_eq!(
            message(&[array("plant.theta", &[3, 3], vec![0.0; 9])]).to_string(),
            "overrides[\"plant.theta\"]: expected shape (runs, 2), got shape (3, 3)"
        );
        assert_eq!(
            message(&[array("controller.gamma", &[], vec![1.0])]).to_string(),
            "overrides[\"controller.gamma\"]: expected shape (runs,), got shape ()"
        );
        let runs = message(&[
            good[0].clone(),
            array("controller.gamma", &[3], vec![1.0; 3]),
        ]);
        assert_eq!(
            runs.to_string(),
            "overrides[\"controller.gamma\"]: expected 2 runs like the other varied fields, got 3"
        );
        let nan = message(&[array("plant.x0", &[2, 2], vec![0.0, 0.0, 1.0, f64::NAN])]);
        assert_eq!(
            nan.to_string(),
            "overrides[\"plant.x0\"][1, 1]: expected a finite number, got NaN"
        );
        let none = message(&[array("controller.gamma", &[0], vec![])]);
        assert!(none
            .to_string()
            .ends_with("expected at least one run, got 0"));
        let theta0 = message(&[array("controller.theta0", &[1, 2], vec![0.0; 2])]);
        assert_eq!(
            theta0.to_string(),
            "overrides[\"controller.theta0\"]: the scenario's controller (SecondLevel) has no such field"
        );
    }

    #[test]
    fn a_diverging_run_fails_alone() {
        // alpha_gain 1e6 with RK4 at dt = 1e-3 is far outside the stability region.
        let base = example1(example1_second_level(true), 2.0, 10);
        let b = Batch::new(
            base,
            vec![("controller.alpha_gain".into(), vec![1.0, 1e6, 1.0])],
            3,
            0,
            0,
        )
        .unwrap();
        let results = run_all(&b, 2, Engine::Auto);
        assert!(results[0].failure.is_none() && results[2].failure.is_none());
        assert!(results[1].failure.as_deref().unwrap().contains("diverged"));
        assert!(results[1].failure_time > 0.0 && results[1].failure_time < 2.0);
        assert_eq!(bits(&results[0].metrics), bits(&results[2].metrics));
    }

    #[test]
    fn a_cancelled_batch_stops_and_says_so() {
        let b = batch(4, [5.0, 3.0].repeat(4));
        let cancel = AtomicBool::new(true);
        let outcome = run_batch(&b, 0..4, 1, Engine::Auto, &cancel, &AtomicUsize::new(0));
        assert!(matches!(outcome, Err(Error::Cancelled { .. })));
    }

    #[test]
    fn traced_runs_keep_their_record_and_the_others_only_the_ends() {
        let base = example1(example1_second_level(true), 1.0, 10);
        let b = Batch::new(base, vec![], 3, 0, 1).unwrap();
        let results = run_all(&b, 1, Engine::Auto);
        assert_eq!(results[0].simulation.as_ref().unwrap().trace.len(), 101);
        assert!(results[1].simulation.is_none());
        assert_eq!(b.scenario(1).prepare().unwrap().scenario.max_records(), 2);
        assert_eq!(bits(&results[0].metrics), bits(&results[1].metrics));
    }

    fn scalar_and_ensemble(b: &Batch) -> (Vec<RunSummary>, Vec<RunSummary>) {
        (run_all(b, 1, Engine::Scalar), run_all(b, 2, Engine::Auto))
    }

    #[test]
    fn the_ensemble_kernel_equals_the_scalar_loop_bit_for_bit() {
        use crate::model::signal::Primitive;
        let models = vec![vec![-10.0, -10.0], vec![15.0, -10.0], vec![5.0, 15.0]];
        let second_level = |adaptive: Vec<bool>| Controller::SecondLevel {
            models: models.clone(),
            adaptive,
            gamma: 1.5,
            adaptive_law: Default::default(),
            alpha_gain: 3.0,
            alpha0: None,
            estimator: crate::model::scenario::Estimator::Differential,
            simplex_constraint: false,
        };
        let controllers = [
            Controller::Indirect {
                theta0: vec![1.0, -2.0],
                gamma: 2.0,
                adaptive_law: Default::default(),
            },
            second_level(vec![false; 3]),
            second_level(vec![true; 3]),
            second_level(vec![true, false, true]),
        ];
        // 11 runs: one full group of 8 and a partial group of 3.
        let theta: Vec<f64> = (0..22).map(|i| ((i * 7) % 11) as f64 - 2.0).collect();
        let x0: Vec<f64> = (0..22).map(|i| 0.1 * (i % 5) as f64).collect();
        for controller in controllers {
            let mut base = example1(example1_second_level(true), 3.0, 10);
            base.controller = controller;
            let b = Batch::new(
                base.clone(),
                vec![
                    ("plant.theta".into(), theta.clone()),
                    ("plant.x0".into(), x0.clone()),
                ],
                11,
                0,
                0,
            )
            .unwrap();
            let (scalar, ensemble) = scalar_and_ensemble(&b);
            assert!(ensemble.iter().all(|e| e.ensemble) && scalar.iter().all(|a| !a.ensemble));
            for (run, (a, e)) in scalar.iter().zip(&ensemble).enumerate() {
                assert_eq!(bits(&a.metrics), bits(&e.metrics), "run {run}");
                assert_eq!(a.steps, e.steps);
                assert_eq!(a.failure, e.failure);
            }
            // A time-varying plant shared by all lanes, gains varying per lane.
            let mut varying = base.clone();
            varying.plant.theta[0] = Signal::constant(5.0).plus(Signal::term(
                1.0,
                Primitive::Sine {
                    omega: 0.5,
                    phase: 0.0,
                },
            ));
            let b = Batch::new(
                varying,
                vec![(
                    "controller.gamma".into(),
                    (0..9).map(|i| 0.5 * i as f64).collect(),
                )],
                9,
                0,
                0,
            )
            .unwrap();
            let (scalar, ensemble) = scalar_and_ensemble(&b);
            for (a, e) in scalar.iter().zip(&ensemble) {
                assert_eq!(bits(&a.metrics), bits(&e.metrics));
            }
        }
    }

    #[test]
    fn a_diverging_lane_fails_alone_with_the_scalar_message() {
        let base = example1(example1_second_level(true), 2.0, 10);
        let gains = vec![1.0, 2.0, 1e6, 1.0, 3.0, 1.0, 1.0, 1.0, 1e7];
        let b = Batch::new(base, vec![("controller.alpha_gain".into(), gains)], 9, 0, 0).unwrap();
        let (scalar, ensemble) = scalar_and_ensemble(&b);
        for (a, e) in scalar.iter().zip(&ensemble) {
            assert_eq!(a.failure, e.failure);
            assert_eq!(a.steps, e.steps);
            assert_eq!(bits(&a.metrics), bits(&e.metrics));
        }
        assert!(ensemble[2].failure.is_some() && ensemble[1].failure.is_none());
    }
}
