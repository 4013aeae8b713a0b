//! A prepared scenario compiled into what the loop runs: the law's numbers, the after-step
//! operations it needs, and the structure the ensemble kernel groups runs by.
//!
//! This is the one place downstream of validation that looks at the raw
//! [`Controller`]: the vector field (`dynamics.rs`), the after-step pipeline
//! (`after_step.rs`), the loops (`simulate.rs`, `ensemble.rs`) and the scheduling of a sweep
//! (`batch.rs`) read a [`Compiled`] instead.

use std::ops::Range;

use crate::model::scenario::{Controller, Estimator, Prepared, SwitchingRule};

/// How u is formed and what is adapted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LawKind {
    /// u = kᵀx_p + r with k adapted (direct MRAC).
    Direct,
    /// u = (θ_m − Σα_iθ_i)ᵀx_p + r over a bank of identification models (indirect MRAC is a
    /// bank of one).
    Bank,
}

/// The algebraic estimator's settings.
#[derive(Debug, Clone, PartialEq)]
pub struct AlgebraicRule {
    pub at: Vec<f64>,
    pub every_step: bool,
    pub min_singular: f64,
    pub pair_spacing: Option<f64>,
}

impl AlgebraicRule {
    /// The settings of an algebraic estimator (`None` for the differential law).
    pub fn of(estimator: &Estimator) -> Option<Self> {
        match estimator {
            Estimator::Differential | Estimator::Forgetting { .. } => None,
            Estimator::Algebraic {
                at,
                every_step,
                min_singular,
                pair_spacing,
                ..
            } => Some(AlgebraicRule {
                at: at.clone(),
                every_step: *every_step,
                min_singular: *min_singular,
                pair_spacing: *pair_spacing,
            }),
        }
    }
}

/// One run's law and after-step operations, read once from the validated scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct Compiled {
    pub kind: LawKind,
    /// γ of direct MRAC's gain law (unused for banks).
    pub gamma: f64,
    /// γ for adaptive models and 0 for fixed ones, shape (N,): one branch-free law for both.
    pub model_gains: Vec<f64>,
    /// γ_α of the differential α law; 0 where α is not integrated (indirect MRAC, the
    /// algebraic estimator, switching), so ᾱ is held between its writers.
    pub alpha_gain: f64,
    /// Whether u feeds back the estimate from the start (false until the algebraic
    /// estimator's first estimate).
    pub feedback: bool,
    /// θ⁰, the values the leakage pulls to: k(0) for direct MRAC (n), θ_1(0) … θ_N(0) (N·n).
    pub theta0: Vec<f64>,
    pub switching: Option<SwitchingRule>,
    pub algebraic: Option<AlgebraicRule>,
    /// σ of the forgetting-factor α law, whose memory M, v is integrated with the loop
    /// (`None` for the other estimators).
    pub forgetting: Option<f64>,
    /// Whether α is projected onto the simplex after every step.
    pub simplex: bool,
    /// The state ranges the first level law adapts (k, or the adaptive models' θ_i): where the
    /// projection's box clamps.
    pub adapted: Vec<Range<usize>>,
}

impl Compiled {
    /// Compiles a prepared (validated) scenario.
    pub fn of(prepared: &Prepared) -> Self {
        let scenario = &prepared.scenario;
        let layout = &prepared.layout;
        let gains = |adaptive: &[bool], gamma: f64| -> Vec<f64> {
            adaptive
                .iter()
                .map(|&a| if a { gamma } else { 0.0 })
                .collect()
        };
        let adapted_models = |adaptive: &[bool]| -> Vec<Range<usize>> {
            (0..adaptive.len())
                .filter(|&i| adaptive[i])
                .map(|i| layout.theta_model(i))
                .collect()
        };
        let bank = |model_gains: Vec<f64>, adaptive: &[bool]| Compiled {
            kind: LawKind::Bank,
            gamma: 0.0,
            model_gains,
            alpha_gain: 0.0,
            feedback: true,
            theta0: scenario.controller.bank().0.concat(),
            switching: None,
            algebraic: None,
            forgetting: None,
            simplex: false,
            adapted: adapted_models(adaptive),
        };
        match &scenario.controller {
            Controller::Direct { k0, gamma, .. } => Compiled {
                kind: LawKind::Direct,
                gamma: *gamma,
                model_gains: Vec::new(),
                alpha_gain: 0.0,
                feedback: true,
                theta0: k0.clone(),
                switching: None,
                algebraic: None,
                forgetting: None,
                simplex: false,
                adapted: vec![layout.gains()],
            },
            Controller::Indirect { gamma, .. } => bank(vec![*gamma], &[true]),
            Controller::SecondLevel {
                adaptive,
                gamma,
                alpha_gain,
                estimator,
                simplex_constraint,
                ..
            } => {
                let mut compiled = bank(gains(adaptive, *gamma), adaptive);
                compiled.simplex = *simplex_constraint;
                compiled.algebraic = AlgebraicRule::of(estimator);
                if let Estimator::Forgetting { sigma } = estimator {
                    compiled.forgetting = Some(*sigma);
                }
                match compiled.algebraic {
                    None => compiled.alpha_gain = *alpha_gain,
                    // u = r until the first estimate.
                    Some(_) => compiled.feedback = false,
                }
                compiled
            }
            Controller::Switching {
                adaptive,
                gamma,
                rule,
                ..
            } => {
                let mut compiled = bank(gains(adaptive, *gamma), adaptive);
                compiled.switching = Some(*rule);
                compiled
            }
        }
    }

    /// What must agree between runs advanced in lockstep besides the sizes: the law's kind,
    /// which after-step operations run and the robust law's form (their numbers may differ:
    /// every lane carries its own).
    pub fn same_structure(&self, other: &Compiled, a: &Prepared, b: &Prepared) -> bool {
        let law = |p: &Prepared| {
            let law = p.scenario.adaptive_law();
            (std::mem::discriminant(&law.modification), law.normalized)
        };
        self.kind == other.kind
            && self.switching.map(|s| s.tuning) == other.switching.map(|s| s.tuning)
            && self.algebraic.is_some() == other.algebraic.is_some()
            && self.forgetting.is_some() == other.forgetting.is_some()
            && self.simplex == other.simplex
            && self.adapted == other.adapted
            && law(a) == law(b)
    }
}
