//! What a sweep needs of a scenario family, so that one batch engine ([`crate::sweep::batch`])
//! varies, validates and runs both: companion-form state-feedback scenarios ([`Scenario`]) and
//! transfer-function input-output ones ([`OutputScenario`]). A family says which fields it
//! has and with what shapes, how a run's row is written in, how a run is checked and run on
//! the scalar loop, and whether groups of runs can share the SIMD ensemble kernel.

use std::sync::atomic::AtomicBool;

use crate::engine::compiled::Compiled;
use crate::engine::metrics::Metrics;
use crate::engine::output_loop::{run_output, OutputSimulation};
use crate::engine::simulate::{run_prepared_cancellable, Simulation};
use crate::error::{Error, Result};
use crate::model::scenario::{Controller, MeasurementNoise, Scenario};
use crate::model::signal::Signal;
use crate::model::transfer::{OutputScenario, PreparedOutput};
use crate::sweep::batch::Field;
use crate::sweep::ensemble::{self, Isa, LaneOutcome};
use crate::sweep::output_ensemble;

/// One run on the scalar loop.
pub struct ScalarRun<S> {
    pub metrics: Metrics,
    /// The divergence or cancellation that ended it early.
    pub failure: Option<Error>,
    pub steps: usize,
    /// Wall time of its loop (s).
    pub wall_time: f64,
    pub simulation: S,
}

/// The [`ScalarRun`] of a finished simulation of either family (both have `metrics`,
/// `failure` and `stats`).
macro_rules! scalar_run {
    ($simulation:expr) => {{
        let simulation = $simulation;
        ScalarRun {
            metrics: simulation.metrics,
            failure: simulation.failure.clone(),
            steps: simulation.stats.steps,
            wall_time: simulation.stats.wall_time,
            simulation,
        }
    }};
}

/// What the ensemble kernel did with a group of runs.
pub enum Ensemble {
    /// The group does not fit one ensemble (or the family has none): run it run by run.
    Unsupported,
    /// Cancelled before it finished.
    Cancelled,
    /// Each run's outcome, and the group's wall time (s).
    Done(Vec<LaneOutcome>, f64),
}

impl From<Option<(Vec<LaneOutcome>, f64)>> for Ensemble {
    /// A kernel's answer: its outcomes and wall time, or `None` if it was cancelled.
    fn from(outcome: Option<(Vec<LaneOutcome>, f64)>) -> Self {
        match outcome {
            Some((outcomes, wall_time)) => Ensemble::Done(outcomes, wall_time),
            None => Ensemble::Cancelled,
        }
    }
}

/// Every scenario of a group prepared, or `None` if one is refused (the batch has validated
/// them already, so this does not happen).
fn prepare_all<F, P>(group: &[F], prepare: impl Fn(&F) -> Result<P>) -> Option<Vec<P>> {
    group.iter().map(|s| prepare(s).ok()).collect()
}

/// A scenario family a sweep can vary run by run.
pub trait SweepFamily: Clone + Send + Sync + Sized {
    /// What a traced run keeps: its whole simulation.
    type Simulation: Send;

    /// The shape of one run's value of `field` (`[]`, `[n]`, `[N]`, `[N, n]`, …), or an error
    /// naming `path` if this scenario has no such field.
    fn run_shape(&self, field: Field, path: &str) -> Result<Vec<usize>>;

    /// Writes one run's row of `field` (of the shape [`SweepFamily::run_shape`] gave).
    fn apply(&mut self, field: Field, row: &[f64]);

    /// Sets the measurement noise seed; false if the scenario has no measurement noise.
    fn seed_noise(&mut self, seed: u64) -> bool;

    /// Whether the scenario has measurement noise (a sweep may then seed it per run).
    fn has_noise(&self) -> bool;

    /// Records only the first and last state (an untraced run of a sweep).
    fn record_ends_only(&mut self);

    /// Validates the scenario as a single run would.
    fn check(&self) -> Result<()>;

    /// Runs it on the scalar loop; `Err` only when its record could not get memory.
    fn run_scalar(&self, cancel: &AtomicBool) -> Result<ScalarRun<Self::Simulation>>;

    /// Runs a group of runs in the SIMD ensemble kernel if they fit it.
    fn run_lanes(_group: &[Self], _cancel: &AtomicBool, _isa: Isa) -> Ensemble {
        Ensemble::Unsupported
    }
}

/// Gives `noise` the seed `seed`; false if there is no noise (either family's).
fn reseed(noise: &mut Option<MeasurementNoise>, seed: u64) -> bool {
    match noise {
        Some(noise) => {
            noise.seed = seed;
            true
        }
        None => false,
    }
}

/// The controller named as the Python class that builds it (what the user wrote).
fn controller_kind(controller: &Controller) -> &'static str {
    match controller {
        Controller::Direct { .. } => "DirectMRAC",
        Controller::Indirect { .. } => "IndirectMRAC",
        Controller::SecondLevel { .. } => "SecondLevel",
        Controller::Switching { .. } => "SwitchingTuning",
    }
}

fn no_such_field(path: &str, kind: &str) -> Error {
    Error::config(
        path,
        format!("the scenario's controller ({kind}) has no such field"),
    )
}

impl SweepFamily for Scenario {
    type Simulation = Simulation;

    fn run_shape(&self, field: Field, path: &str) -> Result<Vec<usize>> {
        let n = self.plant.theta.len();
        match (field, &self.controller) {
            (
                Field::PlantTheta | Field::PlantX0 | Field::ReferenceTheta | Field::ReferenceX0,
                _,
            ) => Ok(vec![n]),
            (
                Field::TFinal | Field::ParameterTolerance | Field::TrackingTolerance | Field::Gamma,
                _,
            ) => Ok(vec![]),
            (Field::Theta0, Controller::Indirect { .. })
            | (Field::K0, Controller::Direct { .. }) => Ok(vec![n]),
            (Field::AlphaGain, Controller::SecondLevel { .. }) => Ok(vec![]),
            (Field::Alpha0, Controller::SecondLevel { models, .. }) => Ok(vec![models.len()]),
            (Field::Models, Controller::SecondLevel { models, .. })
            | (Field::Models, Controller::Switching { models, .. }) => Ok(vec![models.len(), n]),
            _ => Err(no_such_field(path, controller_kind(&self.controller))),
        }
    }

    fn apply(&mut self, field: Field, row: &[f64]) {
        match (field, &mut self.controller) {
            (Field::PlantTheta, _) => {
                self.plant.theta = row.iter().map(|&v| Signal::constant(v)).collect();
            }
            (Field::PlantX0, _) => self.plant.x0 = row.to_vec(),
            (Field::ReferenceTheta, _) => self.reference.theta = row.to_vec(),
            (Field::ReferenceX0, _) => self.reference.x0 = Some(row.to_vec()),
            (Field::TFinal, _) => self.t_final = row[0],
            (Field::ParameterTolerance, _) => self.parameter_tolerance = row[0],
            (Field::TrackingTolerance, _) => self.tracking_tolerance = row[0],
            (Field::Gamma, Controller::Direct { gamma, .. })
            | (Field::Gamma, Controller::Indirect { gamma, .. })
            | (Field::Gamma, Controller::SecondLevel { gamma, .. })
            | (Field::Gamma, Controller::Switching { gamma, .. }) => *gamma = row[0],
            (Field::Theta0, Controller::Indirect { theta0, .. }) => *theta0 = row.to_vec(),
            (Field::K0, Controller::Direct { k0, .. }) => *k0 = row.to_vec(),
            (Field::AlphaGain, Controller::SecondLevel { alpha_gain, .. }) => *alpha_gain = row[0],
            (Field::Alpha0, Controller::SecondLevel { alpha0, .. }) => *alpha0 = Some(row.to_vec()),
            (Field::Models, Controller::SecondLevel { models, .. })
            | (Field::Models, Controller::Switching { models, .. }) => {
                let n = models.first().map_or(0, Vec::len);
                for (model, values) in models.iter_mut().zip(row.chunks(n.max(1))) {
                    model.copy_from_slice(values);
                }
            }
            // `run_shape` refused every other pairing when the batch was built.
            _ => {}
        }
    }

    fn seed_noise(&mut self, seed: u64) -> bool {
        reseed(&mut self.measurement_noise, seed)
    }

    fn has_noise(&self) -> bool {
        self.measurement_noise.is_some()
    }

    fn record_ends_only(&mut self) {
        self.record_every = usize::MAX;
        self.record_excitation = false;
        self.accumulate_excitation = false;
    }

    fn check(&self) -> Result<()> {
        self.prepare().map(drop)
    }

    fn run_scalar(&self, cancel: &AtomicBool) -> Result<ScalarRun<Simulation>> {
        let prepared = self.prepare()?;
        Ok(scalar_run!(run_prepared_cancellable(
            &prepared,
            Some(cancel)
        )
        .refused_memory()?))
    }

    fn run_lanes(group: &[Self], cancel: &AtomicBool, isa: Isa) -> Ensemble {
        let Some(prepared) = prepare_all(group, Scenario::prepare) else {
            return Ensemble::Unsupported;
        };
        let compiled: Vec<Compiled> = prepared.iter().map(Compiled::of).collect();
        let runs: Vec<ensemble::Run<'_>> = prepared.iter().zip(&compiled).collect();
        let fits = runs
            .iter()
            .all(|&run| ensemble::supports(run.0) && ensemble::compatible(runs[0], run));
        if !fits {
            return Ensemble::Unsupported;
        }
        ensemble::run_ensemble(&runs, cancel, isa).into()
    }
}

/// The input-output family: `plant.theta` is the plant's coefficient vector `c =
/// [numerator (m + 1); denominator[1:] (n)]` (the coefficient space of the hulls), and
/// `controller.models` / `controller.theta0` (first level's `initial`) are given the same way,
/// (N, n + m + 1) / (n + m + 1,). Compatible untraced runs share the SIMD ensemble kernel
/// (`output_ensemble.rs`).
impl SweepFamily for OutputScenario {
    type Simulation = OutputSimulation;

    fn run_shape(&self, field: Field, path: &str) -> Result<Vec<usize>> {
        let n = self.plant.denominator.len().saturating_sub(1);
        let coefficients = n + self.plant.numerator.len();
        let bank = &self.controller;
        let kind = if bank.first_level {
            "OutputIndirectMRAC"
        } else {
            "OutputSecondLevel"
        };
        match field {
            Field::PlantTheta => Ok(vec![coefficients]),
            Field::PlantX0 => Ok(vec![n]),
            Field::TFinal | Field::ParameterTolerance | Field::TrackingTolerance | Field::Gamma => {
                Ok(vec![])
            }
            Field::Theta0 if bank.first_level => Ok(vec![coefficients]),
            Field::AlphaGain if !bank.first_level => Ok(vec![]),
            Field::Alpha0 if !bank.first_level => Ok(vec![bank.models.len()]),
            Field::Models if !bank.first_level => Ok(vec![bank.models.len(), coefficients]),
            Field::ReferenceTheta | Field::ReferenceX0 => Err(Error::config(
                path,
                "an input-output scenario's reference model is a transfer function; a sweep \
                 does not vary it",
            )),
            _ => Err(no_such_field(path, kind)),
        }
    }

    fn apply(&mut self, field: Field, row: &[f64]) {
        let terms = self.plant.numerator.len();
        // c = [numerator; denominator[1:]] as a (numerator, monic denominator) pair.
        let split = |c: &[f64]| {
            let mut denominator = vec![1.0];
            denominator.extend_from_slice(&c[terms..]);
            (c[..terms].to_vec(), denominator)
        };
        let bank = &mut self.controller;
        match field {
            Field::PlantTheta => {
                let (numerator, denominator) = split(row);
                self.plant.numerator = numerator.into_iter().map(Signal::constant).collect();
                self.plant.denominator = denominator.into_iter().map(Signal::constant).collect();
            }
            Field::PlantX0 => self.plant.x0 = Some(row.to_vec()),
            Field::TFinal => self.t_final = row[0],
            Field::ParameterTolerance => self.parameter_tolerance = row[0],
            Field::TrackingTolerance => self.tracking_tolerance = row[0],
            Field::Gamma => bank.gamma = row[0],
            Field::AlphaGain => bank.alpha_gain = row[0],
            Field::Alpha0 => bank.alpha0 = Some(row.to_vec()),
            Field::Theta0 | Field::Models => {
                let width = row.len() / bank.models.len().max(1);
                for (model, c) in bank.models.iter_mut().zip(row.chunks(width.max(1))) {
                    *model = split(c);
                }
            }
            // `run_shape` refused the others when the batch was built.
            Field::ReferenceTheta | Field::ReferenceX0 | Field::K0 => {}
        }
    }

    fn seed_noise(&mut self, seed: u64) -> bool {
        reseed(&mut self.measurement_noise, seed)
    }

    fn has_noise(&self) -> bool {
        self.measurement_noise.is_some()
    }

    fn record_ends_only(&mut self) {
        self.record_every = usize::MAX;
    }

    fn check(&self) -> Result<()> {
        self.prepare().map(drop)
    }

    fn run_scalar(&self, cancel: &AtomicBool) -> Result<ScalarRun<OutputSimulation>> {
        let prepared = self.prepare()?;
        Ok(scalar_run!(run_output(&prepared, Some(cancel))?))
    }

    fn run_lanes(group: &[Self], cancel: &AtomicBool, isa: Isa) -> Ensemble {
        let Some(prepared) = prepare_all(group, OutputScenario::prepare) else {
            return Ensemble::Unsupported;
        };
        let fits = prepared
            .iter()
            .all(|p| output_ensemble::supports(p) && output_ensemble::compatible(&prepared[0], p));
        if !fits {
            return Ensemble::Unsupported;
        }
        let runs: Vec<&PreparedOutput> = prepared.iter().collect();
        output_ensemble::run_output_ensemble(&runs, cancel, isa).into()
    }
}
