//! The description of one simulation and its validation.
//!
//! [`Scenario`] is plain data as a user (or the Python layer) writes it. [`Scenario::prepare`]
//! checks every field, solves the Lyapunov equation and returns a [`Prepared`] problem whose
//! invariants the step loop relies on (so the loop itself never fails on bad input).

use nalgebra::DMatrix;

pub use crate::engine::actuator::Actuator;
pub use crate::engine::integrate::Method;
use crate::engine::layout::{ControllerKind, Layout};
use crate::error::{require_finite, require_len, Error, Result};
pub use crate::laws::robust::{AdaptiveLaw, Modification};
pub use crate::laws::switching::{SwitchingRule, Tuning};
use crate::linalg::companion::{
    companion_matrix, is_hurwitz, is_positive_definite, is_symmetric, solve_lyapunov,
};
use crate::model::signal::Signal;

/// The plant ẋ_p = A_p(θ_p(t)) x_p + eₙ u in companion form.
#[derive(Debug, Clone, PartialEq)]
pub struct Plant {
    /// θ_p(t), the last row of A_p: one signal per component, shape (n,).
    pub theta: Vec<Signal>,
    /// x_p(0), shape (n,).
    pub x0: Vec<f64>,
    /// d_u(t), added to the plant's input (after the actuator), or `None`.
    pub input_disturbance: Option<Signal>,
    /// d_x(t), shape (n,), added to ẋ_p, or `None`.
    pub state_disturbance: Option<Vec<Signal>>,
    /// Dynamics between the commanded input and the plant that the controller ignores.
    pub actuator: Option<Actuator>,
}

impl Plant {
    /// A plant with parameters `theta` from `x0`, undisturbed, with no actuator.
    pub fn new(theta: Vec<Signal>, x0: Vec<f64>) -> Self {
        Plant {
            theta,
            x0,
            input_disturbance: None,
            state_disturbance: None,
            actuator: None,
        }
    }

    /// The actuator's states (0 without one, or with a zero lag).
    pub fn actuator_states(&self) -> usize {
        self.actuator.as_ref().map_or(0, Actuator::states)
    }
}

/// The reference model ẋ_m = A_m x_m + eₙ r with A_m Hurwitz.
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceModel {
    /// θ_m, the last row of A_m, shape (n,).
    pub theta: Vec<f64>,
    /// Q of A_mᵀP + PA_m = −Q, one row per entry, shape (n, n); `None` is the identity.
    pub q: Option<Vec<Vec<f64>>>,
    /// x_m(0), shape (n,); `None` starts the reference model at x_p(0).
    pub x0: Option<Vec<f64>>,
}

/// Which adaptive controller closes the loop.
#[derive(Debug, Clone, PartialEq)]
pub enum Controller {
    /// First level direct MRAC: u = kᵀx_p + r, k̇ = −γ e_cᵀPb x_p.
    Direct {
        k0: Vec<f64>,
        gamma: f64,
        /// The robust form of the law of k.
        adaptive_law: AdaptiveLaw,
    },
    /// First level indirect MRAC: one adaptive identification model, u = (θ_m − θ̂)ᵀx_p + r.
    Indirect {
        theta0: Vec<f64>,
        gamma: f64,
        /// The robust form of the model's law.
        adaptive_law: AdaptiveLaw,
    },
    /// Second level adaptation over N ≥ 2 models with the differential α law.
    SecondLevel {
        /// θ_i(0), one row per model, shape (N, n).
        models: Vec<Vec<f64>>,
        /// Whether model i adapts by law (10b), shape (N,).
        adaptive: Vec<bool>,
        /// γ of the model law.
        gamma: f64,
        /// The robust form of the adaptive models' law.
        adaptive_law: AdaptiveLaw,
        /// γ_α of ᾱ̇ = −γ_α(EᵀEᾱ + Eᵀe_N).
        alpha_gain: f64,
        /// α(0), shape (N,), summing to one; `None` is uniform 1/N.
        alpha0: Option<Vec<f64>>,
        /// How ᾱ is estimated.
        estimator: Estimator,
        /// Whether α is projected onto the probability simplex after every step.
        simplex_constraint: bool,
    },
    /// Switching and tuning over N ≥ 2 models (`switching.rs`).
    Switching {
        /// θ_i(0), one row per model, shape (N, n).
        models: Vec<Vec<f64>>,
        /// Whether model i adapts by law (10b), shape (N,).
        adaptive: Vec<bool>,
        /// γ of the model law.
        gamma: f64,
        /// The robust form of the adaptive models' law.
        adaptive_law: AdaptiveLaw,
        /// The performance indices, hysteresis, dwell time, initial model and tuning.
        rule: SwitchingRule,
    },
}

impl Controller {
    /// Second level adaptation with the differential α law over `models` (adaptive where
    /// `adaptive` says), γ = γ_α = 1, the plain gradient law, uniform α(0), no constraint.
    pub fn second_level(models: Vec<Vec<f64>>, adaptive: Vec<bool>) -> Self {
        Controller::SecondLevel {
            models,
            adaptive,
            gamma: 1.0,
            adaptive_law: AdaptiveLaw::default(),
            alpha_gain: 1.0,
            alpha0: None,
            estimator: Estimator::Differential,
            simplex_constraint: false,
        }
    }

    /// The robust form of the controller's first level law (plain gradient by default).
    pub fn adaptive_law(&self) -> &AdaptiveLaw {
        match self {
            Controller::Direct { adaptive_law, .. }
            | Controller::Indirect { adaptive_law, .. }
            | Controller::SecondLevel { adaptive_law, .. }
            | Controller::Switching { adaptive_law, .. } => adaptive_law,
        }
    }

    /// The robust law, to change it (tests, benches and Rust users building scenarios).
    pub fn adaptive_law_mut(&mut self) -> &mut AdaptiveLaw {
        match self {
            Controller::Direct { adaptive_law, .. }
            | Controller::Indirect { adaptive_law, .. }
            | Controller::SecondLevel { adaptive_law, .. }
            | Controller::Switching { adaptive_law, .. } => adaptive_law,
        }
    }

    /// The identification models' initial parameters and adaptive flags (empty for direct
    /// MRAC).
    pub fn bank(&self) -> (Vec<&[f64]>, Vec<bool>) {
        match self {
            Controller::Direct { .. } => (Vec::new(), Vec::new()),
            Controller::Indirect { theta0, .. } => (vec![theta0.as_slice()], vec![true]),
            Controller::SecondLevel {
                models, adaptive, ..
            }
            | Controller::Switching {
                models, adaptive, ..
            } => (models.iter().map(Vec::as_slice).collect(), adaptive.clone()),
        }
    }
}

/// How the second level estimates the weights.
#[derive(Debug, Clone, PartialEq)]
pub enum Estimator {
    /// The differential law ᾱ̇ = −γ_α(EᵀEᾱ + Eᵀe_N).
    Differential,
    /// For fixed models: solve E(t)ᾱ = −e_N(t) by least squares at the first step time at or
    /// after each instant of `at` (or at every step), skipping instants where the smallest
    /// singular value of E is below `min_singular`; the estimate is held in between, and
    /// until the first estimate the control is u = r (no feedback).
    Algebraic {
        /// Estimation instants (s), strictly increasing, within [0, t_final].
        at: Vec<f64>,
        /// Estimate at every step where E is well conditioned (then `at` may be empty).
        every_step: bool,
        /// The conditioning guard on the smallest singular value of the regressor.
        min_singular: f64,
        /// Δ (s) of the two-instant form for adaptive models: estimate at `at[i]` from the
        /// model parameters at `at[i] − Δ` and `at[i]`; `None` for the one-instant form (fixed
        /// models).
        pair_spacing: Option<f64>,
        /// σ (1/s, ≥ 0) of the memory M, v of the input-output form, which solves
        /// `M ᾱ = −v` (0: the plain integral from t = 0). State feedback solves E at one
        /// instant and needs 0.
        sigma: f64,
    },
    /// The law with memory (forgetting factor σ): `Ṁ = −σM + EᵀE`, `v̇ = −σv + Eᵀe_N` from
    /// M(0) = 0, v(0) = 0, and `ᾱ̇ = −γ_α(Mᾱ + v)`. ᾱ* stays an equilibrium, and ᾱ keeps
    /// converging after the excitation has ended for as long as M remembers it (≈ 1/σ).
    Forgetting {
        /// σ (1/s, ≥ 0) of the memory's exponential forgetting.
        sigma: f64,
    },
}

/// Gaussian measurement noise: the controller and the identifiers see x_p + ν, ν drawn once
/// per step (see `noise.rs`).
#[derive(Debug, Clone, PartialEq)]
pub struct MeasurementNoise {
    /// Standard deviation per state component, shape (n,), each >= 0.
    pub std: Vec<f64>,
    /// Seed of the generator.
    pub seed: u64,
}

impl MeasurementNoise {
    /// `components` standard deviations, each finite and ≥ 0.
    pub fn validate(&self, components: usize) -> Result<()> {
        require_len("measurement_noise.std", &self.std, components)?;
        require_finite("measurement_noise.std", &self.std)?;
        if let Some(j) = self.std.iter().position(|&s| s < 0.0) {
            return Err(Error::config(
                format!("measurement_noise.std[{j}]"),
                format!("expected a standard deviation >= 0, got {}", self.std[j]),
            ));
        }
        Ok(())
    }
}

/// One simulation, as given.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    pub plant: Plant,
    pub reference: ReferenceModel,
    pub controller: Controller,
    /// r(t).
    pub reference_input: Signal,
    /// Duration (s); the run covers [0, t_final] in `round(t_final / dt)` steps.
    pub t_final: f64,
    /// Step size (s).
    pub dt: f64,
    /// Record every this many steps (the last step is always recorded).
    pub record_every: usize,
    pub method: Method,
    /// Band of the parameter convergence time: ‖θ̂ − θ_p‖ ≤ tol · max(‖θ_p‖, 1).
    pub parameter_tolerance: f64,
    /// Band of the tracking convergence time: ‖e_c‖ ≤ tol.
    pub tracking_tolerance: f64,
    /// A state component beyond ± this bound stops the run as diverged.
    pub divergence_bound: f64,
    /// Accumulate the excitation Gram matrix ∫EᵀE dt over the run (banks of N ≥ 2 models).
    pub accumulate_excitation: bool,
    /// Record E's smallest singular value at every recorded time (banks of N ≥ 2 models).
    pub record_excitation: bool,
    /// Noise on the measured plant state, or `None`.
    pub measurement_noise: Option<MeasurementNoise>,
    /// How the loop multiplies and adds (`engine/arithmetic.rs`).
    pub arithmetic: ArithmeticMode,
}

/// The arithmetic a run asks for.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum ArithmeticMode {
    /// Separate multiplications and additions: the same bits on every CPU and build.
    #[default]
    Portable,
    /// Fused multiply-add where the CPU has it (AVX2 and FMA), portable elsewhere: faster,
    /// the same bits on every CPU with FMA, different from portable by rounding.
    Fast,
}

/// A validated scenario with everything the step loop needs precomputed.
#[derive(Debug, Clone)]
pub struct Prepared {
    pub scenario: Scenario,
    pub layout: Layout,
    /// Plant order n.
    pub n: usize,
    /// Number of steps.
    pub n_steps: usize,
    /// P of the Lyapunov equation, shape (n, n).
    pub p: DMatrix<f64>,
    /// P eₙ (the last column of P), shape (n,): the only part of P the laws use.
    pub p_b: Vec<f64>,
    /// The initial state vector, laid out by `layout`.
    pub x0: Vec<f64>,
}

/// The largest relative gap between `t_final / dt` and a whole number of steps that we accept.
const STEP_COUNT_TOLERANCE: f64 = 1e-6;

/// The largest entry of the reference model's Lyapunov solution P accepted: beyond it the
/// adaptive laws' products P b e overflow within a few steps.
pub const MAX_LYAPUNOV: f64 = 1e100;

/// The most values a trace may hold (2 GB of f64): a larger record is refused up front rather
/// than failing to allocate mid-run, which would abort the process.
pub const MAX_RECORDED_VALUES: usize = 250_000_000;

impl Scenario {
    /// A scenario with the Python `Scenario`'s defaults for everything but its parts: dt =
    /// 1e-3, every step recorded, RK4, tolerances 0.02 (relative, parameters) and 1e-2
    /// (tracking), divergence bound 1e8, E's singular value recorded, no Gram integral, no
    /// measurement noise, portable arithmetic.
    pub fn new(
        plant: Plant,
        reference: ReferenceModel,
        controller: Controller,
        reference_input: Signal,
        t_final: f64,
    ) -> Self {
        Scenario {
            plant,
            reference,
            controller,
            reference_input,
            t_final,
            dt: 1e-3,
            record_every: 1,
            method: Method::Rk4,
            parameter_tolerance: 0.02,
            tracking_tolerance: 1e-2,
            divergence_bound: 1e8,
            accumulate_excitation: false,
            record_excitation: true,
            measurement_noise: None,
            arithmetic: ArithmeticMode::Portable,
        }
    }

    /// Validates every field and precomputes P and the initial state.
    pub fn prepare(&self) -> Result<Prepared> {
        // The parameter vector defines the order; everything else is checked against it.
        let n = self.plant.theta.len();
        if n == 0 {
            return Err(Error::config(
                "plant.theta",
                "expected shape (n,) with n >= 1, got shape (0,)",
            ));
        }
        require_len("plant.x0", &self.plant.x0, n)?;
        require_finite("plant.x0", &self.plant.x0)?;
        for (i, signal) in self.plant.theta.iter().enumerate() {
            signal.validate(&format!("plant.theta[{i}]"))?;
        }
        let p = self.reference.validated_p(n)?;
        self.reference_input.validate("reference_input")?;
        self.validate_timing()?;
        self.reference.validate_step(self.dt, self.method)?;
        require_positive_finite("parameter_tolerance", self.parameter_tolerance)?;
        require_positive_finite("tracking_tolerance", self.tracking_tolerance)?;
        require_positive_finite("divergence_bound", self.divergence_bound)?;
        if let (
            Some(_),
            Controller::SecondLevel {
                estimator: Estimator::Algebraic { .. },
                ..
            },
        ) = (&self.measurement_noise, &self.controller)
        {
            return Err(Error::config(
                "measurement_noise",
                "not supported with the algebraic estimator (it reads the noise-free state)",
            ));
        }
        if let Some(noise) = &self.measurement_noise {
            noise.validate(n)?;
        }
        self.validate_plant_extras(n)?;
        let kind = self.controller.validate(n, self.t_final)?;
        self.validate_adaptive_law(n)?;
        let index_states = match &self.controller {
            Controller::Switching { models, .. } => models.len(),
            _ => 0,
        };
        let mut layout =
            Layout::new(n, kind).with_extra_states(self.plant.actuator_states(), index_states);
        if self.has_forgetting_estimator() {
            layout = layout.with_memory();
        }
        self.validate_record_size(&layout)?;
        let x0 = self.initial_state(&layout);
        let p_b = (0..n).map(|i| p[(i, n - 1)]).collect();
        Ok(Prepared {
            scenario: self.clone(),
            layout,
            n,
            n_steps: self.step_count(),
            p,
            p_b,
            x0,
        })
    }

    /// The number of steps, `round(t_final / dt)` (validated to be a whole number).
    pub fn step_count(&self) -> usize {
        (self.t_final / self.dt).round() as usize
    }

    fn validate_plant_extras(&self, n: usize) -> Result<()> {
        if let Some(signal) = &self.plant.input_disturbance {
            signal.validate("plant.input_disturbance")?;
        }
        if let Some(signals) = &self.plant.state_disturbance {
            if signals.len() != n {
                return Err(Error::config(
                    "plant.state_disturbance",
                    format!("expected shape ({n},), got shape ({},)", signals.len()),
                ));
            }
            for (j, signal) in signals.iter().enumerate() {
                signal.validate(&format!("plant.state_disturbance[{j}]"))?;
            }
        }
        if let Some(actuator) = &self.plant.actuator {
            actuator.validate(self.dt, self.method)?;
        }
        Ok(())
    }

    /// The robust law's numbers, and the initial values of every adapted vector inside the
    /// projection's box.
    fn validate_adaptive_law(&self, n: usize) -> Result<()> {
        let law = self.adaptive_law();
        law.validate(n)?;
        let two_instant = matches!(
            &self.controller,
            Controller::SecondLevel {
                estimator: Estimator::Algebraic {
                    pair_spacing: Some(_),
                    ..
                },
                ..
            }
        );
        if two_instant && !law.keeps_weights_constant() {
            return Err(Error::config(
                "controller.modification",
                "the two-instant algebraic form needs Σα*θ_i(t) = θ_p at all t, which the \
                 e-modification, the dead zone and the projection break (each model's law is \
                 changed differently); use none, sigma-modification or normalization",
            ));
        }
        match &self.controller {
            Controller::Direct { k0, .. } => law.require_inside("controller.k0", k0),
            Controller::Indirect { theta0, .. } => law.require_inside("controller.theta0", theta0),
            controller => {
                let (models, adaptive) = controller.bank();
                for (i, theta) in models.iter().enumerate() {
                    if adaptive[i] {
                        law.require_inside(&format!("controller.models[{i}]"), theta)?;
                    }
                }
                Ok(())
            }
        }
    }

    /// The robust form of the first level law (k of direct MRAC, the adaptive models of a
    /// bank), stored with the controller; the engine reads the law through this accessor only.
    pub fn adaptive_law(&self) -> &AdaptiveLaw {
        self.controller.adaptive_law()
    }

    /// Whether the scenario uses any extra beyond measurement noise (disturbances, an
    /// actuator, a robust law, switching, the forgetting estimator's memory): these run on
    /// loops of their own (`dims.rs`), so that the plain loops carry none of their code.
    pub fn uses_robustness_extras(&self) -> bool {
        self.plant.input_disturbance.is_some()
            || self.plant.state_disturbance.is_some()
            || self.plant.actuator_states() > 0
            || !self.adaptive_law().is_plain()
            || matches!(self.controller, Controller::Switching { .. })
            || self.has_forgetting_estimator()
    }

    /// Whether α follows the forgetting-factor law (whose memory M, v is an extra state).
    pub fn has_forgetting_estimator(&self) -> bool {
        matches!(
            self.controller,
            Controller::SecondLevel {
                estimator: Estimator::Forgetting { .. },
                ..
            }
        )
    }

    fn validate_timing(&self) -> Result<()> {
        validate_timing(self.t_final, self.dt, self.record_every)
    }

    /// Recorded times, at most: every `record_every` steps, the last step and a failure's last
    /// finite state.
    pub fn max_records(&self) -> usize {
        self.step_count() / self.record_every + 2
    }

    fn validate_record_size(&self, layout: &Layout) -> Result<()> {
        let values = self.max_records().saturating_mul(layout.record_width());
        if values > MAX_RECORDED_VALUES {
            return Err(Error::config(
                "record_every",
                format!(
                    "the record would hold {values} values ({:.1} GB), more than \
                     {MAX_RECORDED_VALUES}; record less often or shorten the run",
                    values as f64 * 8e-9
                ),
            ));
        }
        Ok(())
    }

    fn initial_state(&self, layout: &Layout) -> Vec<f64> {
        let mut x = vec![0.0; layout.dim()];
        let xp0 = &self.plant.x0;
        x[layout.x_p()].copy_from_slice(xp0);
        let xm0 = self.reference.x0.as_deref().unwrap_or(xp0);
        x[layout.x_m()].copy_from_slice(xm0);
        match &self.controller {
            Controller::Direct { k0, .. } => x[layout.gains()].copy_from_slice(k0),
            Controller::Indirect { theta0, .. } => {
                x[layout.x_model(0)].copy_from_slice(xp0);
                x[layout.theta_model(0)].copy_from_slice(theta0);
            }
            Controller::SecondLevel { models, alpha0, .. } => {
                let n_models = models.len();
                for (i, theta) in models.iter().enumerate() {
                    x[layout.x_model(i)].copy_from_slice(xp0);
                    x[layout.theta_model(i)].copy_from_slice(theta);
                }
                let uniform = vec![1.0 / n_models as f64; n_models];
                let alpha = alpha0.as_deref().unwrap_or(&uniform);
                x[layout.alpha_bar()].copy_from_slice(&alpha[..n_models - 1]);
            }
            Controller::Switching { models, rule, .. } => {
                for (i, theta) in models.iter().enumerate() {
                    x[layout.x_model(i)].copy_from_slice(xp0);
                    x[layout.theta_model(i)].copy_from_slice(theta);
                }
                // One-hot weights of the initial model (α_N = 1 − Σᾱ covers the last one).
                for (i, alpha) in x[layout.alpha_bar()].iter_mut().enumerate() {
                    *alpha = if i == rule.initial_model { 1.0 } else { 0.0 };
                }
            }
        }
        // The actuator starts at rest, the index integrals and the forgetting estimator's memory
        // at zero (already zeros).
        x
    }
}

impl ReferenceModel {
    /// Checks θ_m, Q and x_m(0) on their own, against the order given by θ_m (a reference
    /// model built before the scenario that holds it; an empty θ_m is left to the scenario).
    pub fn validate(&self) -> Result<()> {
        if self.theta.is_empty() {
            return Ok(());
        }
        self.validated_p(self.theta.len()).map(drop)
    }

    /// Checks θ_m, Q and x_m(0) and returns P.
    fn validated_p(&self, n: usize) -> Result<DMatrix<f64>> {
        require_len("reference.theta", &self.theta, n)?;
        require_finite("reference.theta", &self.theta)?;
        if !is_hurwitz(&self.theta) {
            return Err(Error::config(
                "reference.theta",
                format!(
                    "expected a Hurwitz A_m (all eigenvalues with negative real part), got theta = {:?}",
                    self.theta
                ),
            ));
        }
        if let Some(x0) = &self.x0 {
            require_len("reference.x0", x0, n)?;
            require_finite("reference.x0", x0)?;
        }
        let q = match &self.q {
            None => DMatrix::identity(n, n),
            Some(rows) => {
                require_square(rows, n)?;
                for (i, row) in rows.iter().enumerate() {
                    require_finite(&format!("reference.q[{i}]"), row)?;
                }
                let q = DMatrix::from_fn(n, n, |i, j| rows[i][j]);
                if !is_symmetric(&q, 1e-12) {
                    return Err(Error::config("reference.q", "expected a symmetric matrix"));
                }
                if !is_positive_definite(&q) {
                    return Err(Error::config(
                        "reference.q",
                        "expected a positive definite matrix",
                    ));
                }
                q
            }
        };
        let p = solve_lyapunov(&companion_matrix(&self.theta), &q)?;
        // f64::max skips NaN, so a NaN entry is looked for on its own.
        let largest = p.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
        if p.iter().any(|v| v.is_nan()) || largest > MAX_LYAPUNOV {
            return Err(Error::config(
                "reference.theta",
                format!(
                    "expected a reference model whose Lyapunov solution P is at most \
                     {MAX_LYAPUNOV:e}, got max |P| = {largest:e} for theta = {:?} (a pole too \
                     close to the imaginary axis: the adaptive laws' P b e would overflow)",
                    self.theta
                ),
            ));
        }
        Ok(p)
    }

    /// Checks that the fixed step integrates A_m's own modes stably: the reference model and
    /// every identification model run with A_m, so a mode the step amplifies would make the
    /// integration, not the loop, diverge (the actuator gets the same check).
    fn validate_step(&self, dt: f64, method: Method) -> Result<()> {
        let modes = companion_matrix(&self.theta).complex_eigenvalues();
        for mode in modes.iter() {
            let factor = method.amplification((mode.re * dt, mode.im * dt));
            if factor.is_nan() || factor > 1.0 {
                return Err(Error::config(
                    "reference.theta",
                    format!(
                        "the fixed step dt = {dt} integrates the reference model's mode \
                         {:.4e}{:+.4e}i (1/s) unstably (amplification {factor:.4} per step > 1); \
                         use a smaller dt or slower reference poles",
                        mode.re, mode.im
                    ),
                ));
            }
        }
        Ok(())
    }
}

impl Controller {
    /// Checks shapes, gains and weights against the plant order `n` (and the estimation
    /// instants against `t_final`).
    fn validate(&self, n: usize, t_final: f64) -> Result<ControllerKind> {
        match self {
            Controller::Direct { k0, gamma, .. } => {
                require_len("controller.k0", k0, n)?;
                require_finite("controller.k0", k0)?;
                require_nonnegative("controller.gamma", *gamma)?;
                Ok(ControllerKind::Direct)
            }
            Controller::Indirect { theta0, gamma, .. } => {
                require_len("controller.theta0", theta0, n)?;
                require_finite("controller.theta0", theta0)?;
                require_nonnegative("controller.gamma", *gamma)?;
                Ok(ControllerKind::Bank { n_models: 1 })
            }
            Controller::SecondLevel {
                models,
                adaptive,
                gamma,
                alpha_gain,
                alpha0,
                estimator,
                ..
            } => {
                let n_models = validate_models(models, adaptive, n)?;
                if !adaptive.iter().any(|&a| a) && n_models == n + 1 {
                    require_affinely_independent(models)?;
                }
                require_nonnegative("controller.gamma", *gamma)?;
                require_nonnegative("controller.alpha_gain", *alpha_gain)?;
                if let Some(alpha) = alpha0 {
                    require_len("controller.alpha0", alpha, n_models)?;
                    require_finite("controller.alpha0", alpha)?;
                    let total: f64 = alpha.iter().sum();
                    if (total - 1.0).abs() > 1e-9 {
                        return Err(Error::config(
                            "controller.alpha0",
                            format!("expected weights summing to 1, got sum {total}"),
                        ));
                    }
                }
                estimator.validate(adaptive, t_final)?;
                Ok(ControllerKind::Bank { n_models })
            }
            Controller::Switching {
                models,
                adaptive,
                gamma,
                rule,
                ..
            } => {
                let n_models = validate_models(models, adaptive, n)?;
                require_nonnegative("controller.gamma", *gamma)?;
                rule.validate(n_models)?;
                Ok(ControllerKind::Bank { n_models })
            }
        }
    }
}

/// Fails unless Q's rows form an (n, n) matrix: rows of one common length are a matrix of
/// the wrong shape, ragged rows (only in a hand-built spec) are named row by row.
fn require_square(rows: &[Vec<f64>], n: usize) -> Result<()> {
    let width = rows.first().map_or(0, Vec::len);
    if rows.iter().all(|row| row.len() == width) {
        if rows.len() == n && width == n {
            return Ok(());
        }
        return Err(Error::config(
            "reference.q",
            format!(
                "expected shape ({n}, {n}), got shape ({}, {width})",
                rows.len()
            ),
        ));
    }
    for (i, row) in rows.iter().enumerate() {
        require_len(&format!("reference.q[{i}]"), row, n)?;
    }
    Ok(())
}

/// Checks a bank's model rows (N ≥ 2, shape (N, n), finite) and flags; returns N.
fn validate_models(models: &[Vec<f64>], adaptive: &[bool], n: usize) -> Result<usize> {
    let n_models = models.len();
    if n_models < 2 {
        return Err(Error::config(
            "controller.models",
            format!("expected shape (N, {n}) with N >= 2 models, got N = {n_models}"),
        ));
    }
    // Rows of one common wrong width are a matrix of the wrong shape; ragged rows (only in a
    // hand-built spec) are named row by row.
    let width = models[0].len();
    if width != n && models.iter().all(|theta| theta.len() == width) {
        return Err(Error::config(
            "controller.models",
            format!("expected shape ({n_models}, {n}), got shape ({n_models}, {width})"),
        ));
    }
    for (i, theta) in models.iter().enumerate() {
        let field = format!("controller.models[{i}]");
        require_len(&field, theta, n)?;
        require_finite(&field, theta)?;
    }
    if adaptive.len() != n_models {
        return Err(Error::config(
            "controller.adaptive",
            format!(
                "expected shape ({n_models},) to match models, got shape ({},)",
                adaptive.len()
            ),
        ));
    }
    Ok(n_models)
}

/// Fails unless the N = n + 1 fixed models span a simplex: with a degenerate one the weights
/// α* of θ_p are not unique. The rank of the differences θ_i − θ_N is judged relative to their
/// own size, so a small simplex far from the origin is not mistaken for a degenerate one.
fn require_affinely_independent(models: &[Vec<f64>]) -> Result<()> {
    let (n_models, n) = (models.len(), models[0].len());
    let last = &models[n_models - 1];
    let differences = DMatrix::from_fn(n_models - 1, n, |i, j| models[i][j] - last[j]);
    let singular = differences.singular_values();
    let largest = singular.max();
    let tolerance = (n_models - 1).max(n) as f64 * f64::EPSILON * largest;
    let rank = singular.iter().filter(|&&s| s > tolerance).count();
    if largest > 0.0 && rank == n_models - 1 {
        return Ok(());
    }
    Err(Error::config(
        "controller.models",
        format!(
            "expected {n_models} affinely independent fixed models (a simplex in R^{n}), got a \
             degenerate one: the weights alpha* of theta_p would not be unique"
        ),
    ))
}

/// Checks `dt`, `t_final` (a whole number of steps, at most 1e10) and `record_every` (≥ 1):
/// the timing of every kind of scenario.
pub(crate) fn validate_timing(t_final: f64, dt: f64, record_every: usize) -> Result<()> {
    require_positive_finite("dt", dt)?;
    require_positive_finite("t_final", t_final)?;
    if dt > t_final {
        return Err(Error::config(
            "dt",
            format!("expected dt <= t_final = {t_final}, got dt = {dt}"),
        ));
    }
    let steps = t_final / dt;
    if (steps - steps.round()).abs() > STEP_COUNT_TOLERANCE * steps.max(1.0) {
        return Err(Error::config(
            "dt",
            format!(
                "expected t_final / dt to be a whole number of steps, got {t_final} / {dt} = {steps}"
            ),
        ));
    }
    if steps.round() > 1e10 {
        return Err(Error::config(
            "dt",
            format!("expected at most 1e10 steps, got {steps:.3e}"),
        ));
    }
    if record_every < 1 {
        return Err(Error::config(
            "record_every",
            "expected an integer >= 1, got 0",
        ));
    }
    Ok(())
}

pub(crate) fn require_positive_finite(field: &str, value: f64) -> Result<()> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(Error::config(
            field,
            format!("expected a positive finite number, got {value}"),
        ))
    }
}

pub(crate) fn require_nonnegative(field: &str, value: f64) -> Result<()> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(Error::config(
            field,
            format!("expected a non-negative finite gain, got {value}"),
        ))
    }
}

impl Estimator {
    fn validate(&self, adaptive: &[bool], t_final: f64) -> Result<()> {
        let (at, every_step, min_singular, pair_spacing) = match self {
            Estimator::Differential => return Ok(()),
            Estimator::Forgetting { sigma } => {
                return require_nonnegative("controller.estimator.sigma", *sigma)
            }
            Estimator::Algebraic {
                at,
                every_step,
                min_singular,
                pair_spacing,
                sigma,
            } => {
                if *sigma != 0.0 {
                    return Err(Error::config(
                        "controller.estimator.sigma",
                        format!(
                            "state feedback solves E(t) alpha_bar = -e_N(t) at one instant and \
                             keeps no memory to forget, got sigma = {sigma} (sigma is for \
                             input-output banks, mmac.OutputSecondLevel)"
                        ),
                    ));
                }
                (at, every_step, min_singular, pair_spacing)
            }
        };
        match pair_spacing {
            None => {
                if let Some(i) = adaptive.iter().position(|&a| a) {
                    return Err(Error::config(
                        "controller.estimator",
                        format!(
                            "the one-instant algebraic estimator needs fixed models, got \
                             adaptive model {i} (give pair_spacing for the two-instant form)"
                        ),
                    ));
                }
            }
            Some(spacing) => {
                require_positive_finite("controller.estimator.pair_spacing", *spacing)?;
                if let Some(i) = adaptive.iter().position(|&a| !a) {
                    return Err(Error::config(
                        "controller.estimator",
                        format!(
                            "the two-instant form needs every model adaptive (Σα*θ_i(t) = θ_p \
                             holds only then), got fixed model {i}"
                        ),
                    ));
                }
                if *every_step {
                    return Err(Error::config(
                        "controller.estimator.every_step",
                        "the two-instant form estimates at listed instants only",
                    ));
                }
                if let Some(k) = at.iter().position(|&t| t - spacing < 0.0) {
                    return Err(Error::config(
                        "controller.estimator.pair_spacing",
                        format!(
                            "expected at[k] - pair_spacing >= 0, got at[{k}] = {} with \
                             pair_spacing = {spacing}",
                            at[k]
                        ),
                    ));
                }
            }
        }
        validate_instants(at, *every_step, *min_singular, t_final)
    }
}

/// The instants and the guard of an algebraic estimator (either family): `at` finite,
/// strictly increasing, within [0, t_final], not empty unless `every_step`; `min_singular`
/// positive.
pub(crate) fn validate_instants(
    at: &[f64],
    every_step: bool,
    min_singular: f64,
    t_final: f64,
) -> Result<()> {
    require_finite("controller.estimator.at", at)?;
    if let Some(k) = at.windows(2).position(|w| w[1] <= w[0]) {
        return Err(Error::config(
            "controller.estimator.at",
            format!(
                "expected strictly increasing instants, got at[{}] = {} after at[{k}] = {}",
                k + 1,
                at[k + 1],
                at[k]
            ),
        ));
    }
    if let Some(k) = at.iter().position(|&t| !(0.0..=t_final).contains(&t)) {
        return Err(Error::config(
            "controller.estimator.at",
            format!(
                "expected instants within [0, {t_final}], got at[{k}] = {}",
                at[k]
            ),
        ));
    }
    if at.is_empty() && !every_step {
        return Err(Error::config(
            "controller.estimator.at",
            "expected at least one instant (or every_step = true)",
        ));
    }
    require_positive_finite("controller.estimator.min_singular", min_singular)
}
