//! The operations between two steps, in their one order (docs/conventions.md): clamp the
//! adapted parameters into the projection's box, decide on switching, estimate α
//! algebraically, project α onto the simplex, accumulate the excitation Gram integral.
//!
//! They work on one run's state, so the single-run loop and the ensemble kernel (lane by
//! lane) run the same code; what they change in the law (the tuned model, the estimate-based
//! feedback) they return as [`LawChanges`] for the loop to apply: the vector field is never
//! handed to this (not inlined) code, so the optimiser may keep its numbers in registers.

use crate::engine::compiled::Compiled;
use crate::engine::excitation::ExcitationGram;
use crate::engine::layout::Layout;
use crate::laws::algebraic::{self, Due, Estimate, Schedule};
use crate::laws::constraint::project_onto_simplex;
use crate::laws::robust::ParameterBox;
use crate::laws::switching::Switcher;
use crate::model::scenario::{Prepared, Tuning};

/// What the after-step operations of one step ask of a run's law.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LawChanges {
    /// Only this model adapts from now on (switching with `Tuning::Active`).
    pub tune_only: Option<usize>,
    /// u feeds back the estimate from now on (after the first algebraic estimate).
    pub enable_feedback: bool,
}

/// One run's after-step operations, each present only if the scenario asks for it.
#[derive(Debug, Clone)]
pub struct AfterStep {
    parameter_box: Option<ParameterBox>,
    switching: Option<(Switcher, Tuning)>,
    schedule: Option<Schedule>,
    simplex: Option<SimplexProjection>,
    gram: Option<ExcitationGram>,
}

impl AfterStep {
    /// The operations of one compiled run.
    pub fn new(prepared: &Prepared, compiled: &Compiled) -> Self {
        let scenario = &prepared.scenario;
        let layout = &prepared.layout;
        let n_models = layout.n_models();
        AfterStep {
            parameter_box: ParameterBox::new(scenario.adaptive_law(), compiled.adapted.clone()),
            switching: compiled
                .switching
                .map(|rule| (Switcher::new(&rule, n_models), rule.tuning)),
            schedule: compiled.algebraic.as_ref().map(|rule| {
                Schedule::new(
                    rule.at.clone(),
                    rule.every_step,
                    rule.min_singular,
                    rule.pair_spacing,
                )
            }),
            simplex: compiled.simplex.then(|| SimplexProjection {
                alpha: vec![0.0; n_models],
                sorted: vec![0.0; n_models],
            }),
            gram: if scenario.accumulate_excitation {
                ExcitationGram::new(layout)
            } else {
                None
            },
        }
    }

    /// Whether there is nothing to do between steps (the ensemble kernel then never unpacks
    /// a lane).
    pub fn is_empty(&self) -> bool {
        self.present() == [false; 5]
    }

    /// Which operations there are, in their order: box clamp, switching, algebraic estimate,
    /// simplex, Gram integral.
    fn present(&self) -> [bool; 5] {
        [
            self.parameter_box.is_some(),
            self.switching.is_some(),
            self.schedule.is_some(),
            self.simplex.is_some(),
            self.gram.is_some(),
        ]
    }

    /// At t = 0, before the first step: the operations that also hold for the initial state
    /// (the algebraic estimate, the simplex, the Gram integral's first point).
    pub fn start(
        &mut self,
        layout: &Layout,
        (h, x): (f64, &mut [f64]),
        log: Option<&mut Vec<String>>,
    ) -> LawChanges {
        let mut changes = LawChanges::default();
        if let Some(schedule) = &mut self.schedule {
            run_algebraic(schedule, &mut changes, layout, (0.0, h), x, log);
        }
        if let Some(projection) = &mut self.simplex {
            projection.apply(layout, x);
        }
        if let Some(gram) = &mut self.gram {
            gram.accumulate(layout, x, 0.0);
        }
        changes
    }

    /// After the step that reached time `t`, in the documented order. `noise` is the step's
    /// ν (what the switcher's errors see).
    pub fn apply(
        &mut self,
        layout: &Layout,
        (t, h, x): (f64, f64, &mut [f64]),
        noise: &[f64],
        log: Option<&mut Vec<String>>,
    ) -> LawChanges {
        let mut changes = LawChanges::default();
        if let Some(parameter_box) = &self.parameter_box {
            parameter_box.apply(x);
        }
        if let Some((switcher, tuning)) = &mut self.switching {
            if let Some(model) = switcher.update(t, layout, x, noise) {
                switcher.write_weights(layout, x);
                if *tuning == Tuning::Active {
                    changes.tune_only = Some(model);
                }
            }
        }
        if let Some(schedule) = &mut self.schedule {
            run_algebraic(schedule, &mut changes, layout, (t, h), x, log);
        }
        if let Some(projection) = &mut self.simplex {
            projection.apply(layout, x);
        }
        if let Some(gram) = &mut self.gram {
            gram.accumulate(layout, x, t);
        }
        changes
    }

    /// Whether switching is the only operation left (the box clamp handed over): the
    /// ensemble kernel then computes the performance indices of all lanes at once and calls
    /// [`AfterStep::switch_on`] per lane instead of [`AfterStep::apply`].
    pub fn switching_only(&self) -> bool {
        self.present() == [false, true, false, false, false]
    }

    /// Whether the simplex projection is the only operation left (the box clamp handed
    /// over): the ensemble kernel then projects all lanes at once.
    pub fn simplex_only(&self) -> bool {
        self.present() == [false, false, false, true, false]
    }

    /// c1 and c2 of the performance indices (switching only).
    pub fn index_weights(&self) -> Option<(f64, f64)> {
        self.switching
            .as_ref()
            .map(|(switcher, _)| switcher.index_weights())
    }

    /// The margin another model's index must beat the active one's by (switching only).
    pub fn hysteresis(&self) -> Option<f64> {
        self.switching
            .as_ref()
            .map(|(switcher, _)| switcher.hysteresis())
    }

    /// The switching step of [`AfterStep::apply`] from this step's performance indices J_i
    /// (shape (N,)), computed by the caller: if the switcher moves, what the law must change
    /// (the caller writes the new one-hot weights into ᾱ, see [`AfterStep::weight`]).
    pub fn switch_on(&mut self, t: f64, indices: &[f64]) -> Option<LawChanges> {
        let (switcher, tuning) = self.switching.as_mut()?;
        let model = switcher.decide(t, indices)?;
        Some(LawChanges {
            tune_only: (*tuning == Tuning::Active).then_some(model),
            ..LawChanges::default()
        })
    }

    /// α_i of the switcher's one-hot weights (switching only; 0 without).
    pub fn weight(&self, i: usize) -> f64 {
        self.switching
            .as_ref()
            .map_or(0.0, |(switcher, _)| switcher.weight(i))
    }

    /// Hands the box clamp over to a caller that clamps all lanes at once (the ensemble
    /// kernel); it runs first, so the order stays the documented one.
    pub fn take_parameter_box(&mut self) -> Option<ParameterBox> {
        self.parameter_box.take()
    }

    /// The part of the state the operations read and write: all of it with switching, the
    /// algebraic estimator or the Gram integral, only ᾱ with the simplex alone, nothing
    /// without operations. (The ensemble kernel unpacks only this range of a lane.)
    pub fn footprint(&self, layout: &Layout) -> std::ops::Range<usize> {
        if self.parameter_box.is_some()
            || self.switching.is_some()
            || self.schedule.is_some()
            || self.gram.is_some()
        {
            0..layout.dim()
        } else if self.simplex.is_some() {
            layout.alpha_bar()
        } else {
            0..0
        }
    }

    /// The model in use (switching only).
    pub fn active_model(&self) -> Option<usize> {
        self.switching.as_ref().map(|(switcher, _)| switcher.active)
    }

    /// Switches made (switching only).
    pub fn switches(&self) -> Option<usize> {
        self.switching
            .as_ref()
            .map(|(switcher, _)| switcher.switches)
    }

    /// The end-of-run lines for the log (the every-step estimates, the switches).
    pub fn summary(&self, log: &mut Vec<String>) {
        log.extend(self.schedule.as_ref().and_then(|s| s.summary("E")));
        if let Some((switcher, _)) = &self.switching {
            log.push(format!(
                "switching: {} switches, model {} in use at the end",
                switcher.switches, switcher.active
            ));
        }
    }

    /// `∫ EᵀE dt` over the steps reached, if the scenario asked for it.
    pub fn into_gram(self) -> Option<Vec<f64>> {
        self.gram.map(ExcitationGram::into_integral)
    }
}

/// Projection of α onto the simplex after every step, with its scratch space.
#[derive(Debug, Clone)]
struct SimplexProjection {
    alpha: Vec<f64>,
    sorted: Vec<f64>,
}

impl SimplexProjection {
    /// Projects all N weights (ᾱ and α_N = 1 − Σᾱ) and writes ᾱ back into the state.
    fn apply(&mut self, layout: &Layout, x: &mut [f64]) {
        let alpha_bar = &mut x[layout.alpha_bar()];
        let last = self.alpha.len() - 1;
        self.alpha[..last].copy_from_slice(alpha_bar);
        self.alpha[last] = 1.0 - alpha_bar.iter().sum::<f64>();
        project_onto_simplex(&mut self.alpha, &mut self.sorted);
        alpha_bar.copy_from_slice(&self.alpha[..last]);
    }
}

/// Estimates ᾱ algebraically at step time `t` if the schedule says so: writes it into the
/// state, switches the feedback on, and logs listed instants (when there is a log).
fn run_algebraic(
    schedule: &mut Schedule,
    changes: &mut LawChanges,
    layout: &Layout,
    (t, h): (f64, f64),
    x: &mut [f64],
    log: Option<&mut Vec<String>>,
) {
    schedule.take_snapshots(t, h, &x[layout.theta_models()]);
    let Some(due) = schedule.due(t, h) else {
        return;
    };
    let (estimate, regressor) = match (due, schedule.pair_spacing) {
        (Due::Instant { index }, Some(_)) => match schedule.snapshot(index) {
            Some(then) => (
                algebraic::estimate_pair(layout, then, x, schedule.min_singular),
                "Phi(t1) - Phi(t2)",
            ),
            None => return,
        },
        _ => (algebraic::estimate(layout, x, schedule.min_singular), "E"),
    };
    if let Estimate::Solved { alpha_bar, .. } = &estimate {
        x[layout.alpha_bar()].copy_from_slice(alpha_bar);
        changes.enable_feedback = true;
    }
    match (due, log) {
        (Due::Instant { .. }, Some(log)) => {
            log.push(estimate.log_line(t, regressor, schedule.min_singular))
        }
        (Due::Instant { .. }, None) => {}
        (Due::EveryStep, _) => schedule.count(&estimate),
    }
}
