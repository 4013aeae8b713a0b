//! Scenarios of a plant known by its transfer function, of which only u and y are measured:
//! identification models in the non-minimal parametrization, second level weights from one
//! scalar relation per instant, and certainty-equivalence output-feedback control
//! (`docs/output-feedback.md` has the equations and the state layout).
//!
//! Coefficients arrive highest power first (the public convention) and are kept so in the
//! scenario; [`OutputScenario::prepare`] validates them and turns them into the lowest-first
//! vectors the loop computes with.

use std::ops::Range;

use crate::engine::compiled::AlgebraicRule;
use crate::engine::integrate::Method;
use crate::engine::layout::packed_len;
use crate::error::{require_finite, require_len, Error, Result};
use crate::linalg::poly::{self, from_highest_first};
use crate::model::scenario::{
    require_nonnegative, require_positive_finite, validate_instants, validate_timing, Estimator,
    MeasurementNoise, MAX_RECORDED_VALUES,
};
use crate::model::signal::Signal;

/// The root of the default filters, Λ = (s + 2)ⁿ and Λ_0 = (s + 2)^(n−1−q_m).
pub const DEFAULT_FILTER_ROOT: f64 = -2.0;

/// `W_p = k_p Z_p / R_p`, simulated in controllable canonical form.
#[derive(Debug, Clone, PartialEq)]
pub struct TransferPlant {
    /// k_p Z_p, highest power first (m + 1); each coefficient may vary with time.
    pub numerator: Vec<Signal>,
    /// R_p, highest power first (n + 1), monic: the first is the constant 1.
    pub denominator: Vec<Signal>,
    /// The canonical state at t = 0 (n); zeros if `None`.
    pub x0: Option<Vec<f64>>,
    /// d_u(t), added to the plant's input.
    pub input_disturbance: Option<Signal>,
}

/// `W_m = k_m Z_m / R_m`, highest power first.
#[derive(Debug, Clone, PartialEq)]
pub struct TransferReference {
    pub numerator: Vec<f64>,
    pub denominator: Vec<f64>,
}

/// A bank of identification models given as transfer functions, and how it is used.
#[derive(Debug, Clone, PartialEq)]
pub struct OutputBank {
    /// (numerator, denominator) of each model, highest power first.
    pub models: Vec<(Vec<f64>, Vec<f64>)>,
    pub adaptive: Vec<bool>,
    /// γ of the normalized gradient law.
    pub gamma: f64,
    /// γ_α of the α law (unused for one model).
    pub alpha_gain: f64,
    pub alpha0: Option<Vec<f64>>,
    pub estimator: Estimator,
    /// Λ, highest power first (degree n); `None` is (s + 2)ⁿ.
    pub filter: Option<Vec<f64>>,
    /// u from the certainty-equivalence controller (true) or u = r (identification only).
    pub control: bool,
    /// |k̂_p| ≥ this; `None` is a tenth of the smallest |k_p| of the models.
    pub min_gain: Option<f64>,
    /// Λ_0, highest power first (degree n − 1 − q_m); `None` is (s + 2)^(n−1−q_m).
    pub control_filter: Option<Vec<f64>>,
    /// σ of the adaptive models' σ-modification, `θ̇_i = −γ (e_i ω / m² + σ (θ_i − θ_i(0)))`
    /// (0: the plain law).
    pub leakage: f64,
    /// First level (`mmac.OutputIndirectMRAC`): one adaptive model, named `initial`.
    pub first_level: bool,
}

/// One input-output simulation, as given.
#[derive(Debug, Clone, PartialEq)]
pub struct OutputScenario {
    pub plant: TransferPlant,
    /// `None` for identification only.
    pub reference: Option<TransferReference>,
    pub controller: OutputBank,
    pub reference_input: Signal,
    pub t_final: f64,
    pub dt: f64,
    pub record_every: usize,
    pub method: Method,
    pub parameter_tolerance: f64,
    pub tracking_tolerance: f64,
    pub divergence_bound: f64,
    /// Gaussian noise on the measured output (one standard deviation): the filters, the
    /// models' errors and the controller see y + ν, ν drawn once per step.
    pub measurement_noise: Option<MeasurementNoise>,
}

/// Where each part lives in the state vector: `[x_p | x_m | w_u | w_y | v_u | v_y | θ_1 … θ_N |
/// ᾱ | M, v]`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct OutputLayout {
    pub x_p: Range<usize>,
    pub x_m: Range<usize>,
    pub filter_u: Range<usize>,
    pub filter_y: Range<usize>,
    pub control_filter_u: Range<usize>,
    pub control_filter_y: Range<usize>,
    pub thetas: Range<usize>,
    pub alpha_bar: Range<usize>,
    /// M's upper triangle row by row, then v (the forgetting and the algebraic estimators).
    pub memory: Range<usize>,
    /// 2n: the length of ω and of each θ_i.
    pub width: usize,
    pub n_models: usize,
}

impl OutputLayout {
    fn new(n: usize, reference_order: usize, control: bool, n_models: usize, memory: bool) -> Self {
        let mut next = 0;
        let mut part = |len: usize| {
            let range = next..next + len;
            next += len;
            range
        };
        let controller_filter = if control { n - 1 } else { 0 };
        let unknowns = n_models - 1;
        OutputLayout {
            x_p: part(n),
            x_m: part(reference_order),
            filter_u: part(n),
            filter_y: part(n),
            control_filter_u: part(controller_filter),
            control_filter_y: part(controller_filter),
            thetas: part(n_models * 2 * n),
            alpha_bar: part(unknowns),
            memory: part(if memory {
                packed_len(unknowns) + unknowns
            } else {
                0
            }),
            width: 2 * n,
            n_models,
        }
    }

    pub fn dim(&self) -> usize {
        self.memory.end
    }

    /// θ_i's range.
    pub fn theta(&self, i: usize) -> Range<usize> {
        let start = self.thetas.start + i * self.width;
        start..start + self.width
    }

    /// The name of state component `index` for error messages (`theta_models[1][0]`).
    pub fn describe(&self, index: usize) -> String {
        let named = [
            ("x_p", &self.x_p),
            ("x_m", &self.x_m),
            ("filter_u", &self.filter_u),
            ("filter_y", &self.filter_y),
            ("control_filter_u", &self.control_filter_u),
            ("control_filter_y", &self.control_filter_y),
            ("alpha", &self.alpha_bar),
        ];
        for (name, range) in named {
            if range.contains(&index) {
                return format!("{name}[{}]", index - range.start);
            }
        }
        if self.thetas.contains(&index) {
            let j = index - self.thetas.start;
            return format!("theta_models[{}][{}]", j / self.width, j % self.width);
        }
        let unknowns = self.n_models - 1;
        let j = index - self.memory.start;
        match crate::engine::layout::packed_entry(unknowns, j) {
            Some((row, column)) => format!("forgetting_M[{row}][{column}]"),
            None => format!("forgetting_v[{}]", j - packed_len(unknowns)),
        }
    }
}

/// The controller's fixed polynomials (lowest power first), for `control = true`.
#[derive(Debug, Clone, PartialEq)]
pub struct ControlDesign {
    /// k_m.
    pub k_m: f64,
    /// Λ_c = Λ_0 Z_m, monic of degree n − 1.
    pub lambda_c: Vec<f64>,
    /// Λ_0 R_m, monic of degree 2n − 1 − m.
    pub lambda0_r_m: Vec<f64>,
    /// Z_m, monic (the reference model's numerator over k_m).
    pub z_m: Vec<f64>,
    /// R_m, monic.
    pub r_m: Vec<f64>,
}

/// A validated input-output scenario with what the loop needs precomputed.
#[derive(Debug, Clone)]
pub struct PreparedOutput {
    pub scenario: OutputScenario,
    pub n: usize,
    pub m: usize,
    pub layout: OutputLayout,
    /// Λ, lowest power first, monic of degree n.
    pub lambda: Vec<f64>,
    pub design: Option<ControlDesign>,
    /// sign(k_p) of the plant at t = 0.
    pub gain_sign: f64,
    /// k_min of the projection.
    pub min_gain: f64,
    /// γ for adaptive models, 0 for fixed ones (N).
    pub model_gains: Vec<f64>,
    /// σ of the α estimator's memory `Ṁ = −σM + ẽẽᵀ/m²`, `v̇ = −σv + ẽe_N/m²`, integrated
    /// for the forgetting law and for the algebraic solve; `None` for the differential law.
    pub memory: Option<f64>,
    /// The algebraic estimator's instants and guard: `M ᾱ = −v` solved there, ᾱ held in
    /// between (its law's gain is 0).
    pub algebraic: Option<AlgebraicRule>,
    pub x0: Vec<f64>,
    pub n_steps: usize,
}

/// Values recorded per time: time, y, y_m, u, the prediction error (5), x_p (n), α (N), θ̂
/// (2n), θ_1 … θ_N (N·2n) and the identified and the plant's numerator and denominator
/// (2 (m + 1) + 2 (n + 1)).
pub fn record_width(n: usize, m: usize, n_models: usize) -> usize {
    5 + n + n_models * (1 + 2 * n) + 2 * n + 2 * (n + m + 2)
}

/// θ = [b_0 … b_{n−1}; λ_0 − a_0 … λ_{n−1} − a_{n−1}] of a transfer function (highest power
/// first; numerator of degree ≤ m < n, monic denominator of degree n) under the filter Λ
/// (lowest first).
pub fn theta_of(numerator: &[f64], denominator: &[f64], lambda: &[f64]) -> Vec<f64> {
    let n = denominator.len() - 1;
    let mut theta = vec![0.0; 2 * n];
    for (j, &b) in numerator.iter().rev().enumerate() {
        theta[j] = b;
    }
    for (j, &a) in denominator.iter().rev().take(n).enumerate() {
        theta[n + j] = lambda[j] - a;
    }
    theta
}

/// Checks a constant monic polynomial (highest first) of the given degree.
fn require_monic(field: &str, p: &[f64], degree: usize) -> Result<()> {
    require_finite(field, p)?;
    if p.len() != degree + 1 {
        return Err(Error::config(
            field,
            format!(
                "expected degree {degree} ({} coefficients, highest power first), got {}",
                degree + 1,
                p.len()
            ),
        ));
    }
    if p[0] != 1.0 {
        return Err(Error::config(
            format!("{field}[0]"),
            format!(
                "expected a monic polynomial (leading coefficient 1), got {}",
                p[0]
            ),
        ));
    }
    Ok(())
}

fn require_hurwitz(field: &str, p_highest_first: &[f64], what: &str) -> Result<()> {
    if poly::is_hurwitz(&from_highest_first(p_highest_first)) {
        return Ok(());
    }
    Err(Error::config(
        field,
        format!(
            "expected {what} Hurwitz (all roots in the open left half plane), got coefficients \
             {p_highest_first:?}"
        ),
    ))
}

impl OutputScenario {
    /// Validates every field and precomputes the filters, the control design and the
    /// initial state.
    pub fn prepare(&self) -> Result<PreparedOutput> {
        let (n, m) = self.validate_plant()?;
        self.reference_input.validate("reference_input")?;
        validate_timing(self.t_final, self.dt, self.record_every)?;
        require_positive_finite("parameter_tolerance", self.parameter_tolerance)?;
        require_positive_finite("tracking_tolerance", self.tracking_tolerance)?;
        require_positive_finite("divergence_bound", self.divergence_bound)?;
        if let Some(noise) = &self.measurement_noise {
            noise.validate(1)?;
        }
        let bank = &self.controller;
        let lambda = match &bank.filter {
            None => poly::from_real_roots(&vec![DEFAULT_FILTER_ROOT; n]),
            Some(filter) => {
                require_monic("controller.filter", filter, n)?;
                require_hurwitz("controller.filter", filter, "the filter Lambda")?;
                from_highest_first(filter)
            }
        };
        let gain_sign = self.plant.numerator[0].eval(0.0).signum();
        let n_models = self.validate_bank(n, m, gain_sign)?;
        let design = self.validate_reference(n, m)?;
        let min_gain = match bank.min_gain {
            Some(bound) => {
                require_positive_finite("controller.min_gain", bound)?;
                bound
            }
            None => {
                0.1 * bank
                    .models
                    .iter()
                    .map(|(numerator, _)| numerator[0].abs())
                    .fold(f64::INFINITY, f64::min)
            }
        };
        let k_p = self.plant.numerator[0].eval(0.0).abs();
        if min_gain > k_p {
            return Err(Error::config(
                "controller.min_gain",
                format!(
                    "the projection keeps |k_hat_p| >= {min_gain}, above the plant's |k_p| = {k_p}: \
                     the estimate could never reach it{}",
                    if bank.min_gain.is_none() {
                        " (the default is a tenth of the models' smallest |k_p|; give min_gain)"
                    } else {
                        ""
                    }
                ),
            ));
        }
        let memory = match &bank.estimator {
            Estimator::Differential => None,
            Estimator::Forgetting { sigma } => {
                require_nonnegative("controller.estimator.sigma", *sigma)?;
                Some(*sigma)
            }
            Estimator::Algebraic {
                at,
                every_step,
                min_singular,
                pair_spacing,
                sigma,
            } => {
                if pair_spacing.is_some() {
                    return Err(Error::config(
                        "controller.estimator.pair_spacing",
                        "the input-output form solves M alpha_bar = -v from its memory, which \
                         holds for fixed and adaptive banks alike; the two-instant form is for \
                         state feedback",
                    ));
                }
                validate_instants(at, *every_step, *min_singular, self.t_final)?;
                require_nonnegative("controller.estimator.sigma", *sigma)?;
                Some(*sigma)
            }
        };
        if memory.is_some() && n_models < 2 {
            return Err(Error::config(
                "controller.estimator",
                "the forgetting and the algebraic estimators need N >= 2 models",
            ));
        }
        let reference_order = design.as_ref().map_or(0, |d| d.r_m.len() - 1);
        let layout =
            OutputLayout::new(n, reference_order, bank.control, n_models, memory.is_some());
        let records = (self.step_count() / self.record_every + 2)
            .saturating_mul(record_width(n, m, n_models));
        if records > MAX_RECORDED_VALUES {
            return Err(Error::config(
                "record_every",
                format!(
                    "the record would hold {records} values, more than {MAX_RECORDED_VALUES}; \
                     record less often or shorten the run"
                ),
            ));
        }
        let mut x0 = vec![0.0; layout.dim()];
        if let Some(state) = &self.plant.x0 {
            x0[layout.x_p.clone()].copy_from_slice(state);
        }
        for (i, (numerator, denominator)) in bank.models.iter().enumerate() {
            x0[layout.theta(i)].copy_from_slice(&theta_of(numerator, denominator, &lambda));
        }
        let uniform = vec![1.0 / n_models as f64; n_models];
        let alpha0 = bank.alpha0.as_deref().unwrap_or(&uniform);
        x0[layout.alpha_bar.clone()].copy_from_slice(&alpha0[..n_models - 1]);
        Ok(PreparedOutput {
            scenario: self.clone(),
            n,
            m,
            layout,
            lambda,
            design,
            gain_sign,
            min_gain,
            model_gains: bank
                .adaptive
                .iter()
                .map(|&a| if a { bank.gamma } else { 0.0 })
                .collect(),
            memory,
            algebraic: AlgebraicRule::of(&bank.estimator),
            x0,
            n_steps: self.step_count(),
        })
    }

    pub fn step_count(&self) -> usize {
        (self.t_final / self.dt).round() as usize
    }

    /// (n, m) of a valid plant.
    fn validate_plant(&self) -> Result<(usize, usize)> {
        let plant = &self.plant;
        for (field, coefficients) in [
            ("plant.numerator", &plant.numerator),
            ("plant.denominator", &plant.denominator),
        ] {
            for (j, signal) in coefficients.iter().enumerate() {
                signal.validate(&format!("{field}[{j}]"))?;
            }
        }
        if plant.denominator.len() < 2 {
            return Err(Error::config(
                "plant.denominator",
                format!(
                    "expected a polynomial of degree n >= 1 (n + 1 coefficients, highest power \
                     first), got {} coefficient(s)",
                    plant.denominator.len()
                ),
            ));
        }
        let n = plant.denominator.len() - 1;
        let leading = &plant.denominator[0];
        if !leading.is_constant() || leading.eval(0.0) != 1.0 {
            return Err(Error::config(
                "plant.denominator[0]",
                format!(
                    "expected a monic denominator (the constant 1 first), got {}",
                    if leading.is_constant() {
                        leading.eval(0.0).to_string()
                    } else {
                        "a time-varying coefficient".to_string()
                    }
                ),
            ));
        }
        if plant.numerator.is_empty() || plant.numerator.len() > n {
            return Err(Error::config(
                "plant.numerator",
                format!(
                    "expected degree m < n = {n} (1 to {n} coefficients, highest power first), got \
                     {} coefficient(s)",
                    plant.numerator.len()
                ),
            ));
        }
        if !plant.numerator[0].is_constant() {
            return Err(Error::config(
                "plant.numerator[0]",
                "expected a constant leading coefficient k_p (its sign must be known and fixed; \
                 the lower coefficients may vary)",
            ));
        }
        let gain = plant.numerator[0].eval(0.0);
        if gain == 0.0 || !gain.is_finite() {
            return Err(Error::config(
                "plant.numerator[0]",
                format!("expected a nonzero leading coefficient k_p, got {gain}"),
            ));
        }
        if let Some(x0) = &plant.x0 {
            require_len("plant.x0", x0, n)?;
            require_finite("plant.x0", x0)?;
        }
        if let Some(signal) = &plant.input_disturbance {
            signal.validate("plant.input_disturbance")?;
        }
        Ok((n, plant.numerator.len() - 1))
    }

    /// The models' shapes and signs, the gains and the weights; returns N.
    fn validate_bank(&self, n: usize, m: usize, gain_sign: f64) -> Result<usize> {
        let bank = &self.controller;
        let n_models = bank.models.len();
        if n_models == 0 {
            return Err(Error::config(
                "controller.models",
                "expected at least one model",
            ));
        }
        if bank.first_level && n_models != 1 {
            return Err(Error::config(
                "controller.models",
                format!("first level has one model, got {n_models}"),
            ));
        }
        for (i, (numerator, denominator)) in bank.models.iter().enumerate() {
            let field = if bank.first_level {
                "controller.initial".to_string()
            } else {
                format!("controller.models[{i}]")
            };
            require_finite(&format!("{field}.numerator"), numerator)?;
            if numerator.len() != m + 1 {
                return Err(Error::config(
                    format!("{field}.numerator"),
                    format!(
                        "expected the plant's numerator degree m = {m} ({} coefficients), got {}",
                        m + 1,
                        numerator.len()
                    ),
                ));
            }
            require_monic(&format!("{field}.denominator"), denominator, n)?;
            if numerator[0] == 0.0 || numerator[0].signum() != gain_sign {
                return Err(Error::config(
                    format!("{field}.numerator[0]"),
                    format!(
                        "expected a high-frequency gain k_p of the plant's sign ({}), got {}",
                        if gain_sign > 0.0 { "+" } else { "-" },
                        numerator[0]
                    ),
                ));
            }
        }
        if bank.adaptive.len() != n_models {
            return Err(Error::config(
                "controller.adaptive",
                format!(
                    "expected shape ({n_models},) to match models, got shape ({},)",
                    bank.adaptive.len()
                ),
            ));
        }
        require_nonnegative("controller.gamma", bank.gamma)?;
        require_nonnegative("controller.alpha_gain", bank.alpha_gain)?;
        require_nonnegative("controller.modification.sigma", bank.leakage)?;
        if let Some(alpha) = &bank.alpha0 {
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
        if !bank.first_level && n_models >= 2 && !bank.adaptive.iter().any(|&a| a) {
            require_hull_not_degenerate(&bank.models)?;
        }
        Ok(n_models)
    }

    /// The reference model against the plant, and the controller's polynomials.
    fn validate_reference(&self, n: usize, m: usize) -> Result<Option<ControlDesign>> {
        let bank = &self.controller;
        if !bank.control {
            if self.reference.is_some() {
                return Err(Error::config(
                    "reference",
                    "identification only (control = False) uses no reference model: give None",
                ));
            }
            if bank.control_filter.is_some() {
                return Err(Error::config(
                    "controller.control_filter",
                    "identification only (control = False) has no controller filter: give None",
                ));
            }
            return Ok(None);
        }
        let Some(reference) = &self.reference else {
            return Err(Error::config(
                "reference",
                "control = True needs an mmac.OutputReferenceModel (identification only, with \
                 control = False, needs none)",
            ));
        };
        let (numerator, denominator) = (&reference.numerator, &reference.denominator);
        require_finite("reference.numerator", numerator)?;
        let p_m = denominator.len().saturating_sub(1);
        require_monic("reference.denominator", denominator, p_m)?;
        require_hurwitz(
            "reference.denominator",
            denominator,
            "the reference model's R_m",
        )?;
        if numerator.is_empty() || numerator[0] == 0.0 {
            return Err(Error::config(
                "reference.numerator",
                "expected a nonzero leading coefficient k_m",
            ));
        }
        let q_m = numerator.len() - 1;
        if p_m < q_m || p_m - q_m != n - m {
            return Err(Error::config(
                "reference",
                format!(
                    "expected the plant's relative degree n - m = {}, got deg R_m - deg Z_m = \
                     {p_m} - {q_m}",
                    n - m
                ),
            ));
        }
        if q_m > n - 1 {
            return Err(Error::config(
                "reference.numerator",
                format!("expected deg Z_m <= n - 1 = {}, got {q_m}", n - 1),
            ));
        }
        let k_m = numerator[0];
        let z_m: Vec<f64> = from_highest_first(numerator)
            .iter()
            .map(|c| c / k_m)
            .collect();
        if !poly::is_hurwitz(&z_m) {
            return Err(Error::config(
                "reference.numerator",
                format!("expected Z_m Hurwitz (a minimum-phase W_m), got {numerator:?}"),
            ));
        }
        let degree = n - 1 - q_m;
        let lambda0 = match &bank.control_filter {
            None => poly::from_real_roots(&vec![DEFAULT_FILTER_ROOT; degree]),
            Some(filter) => {
                require_monic("controller.control_filter", filter, degree)?;
                require_hurwitz("controller.control_filter", filter, "Lambda_0")?;
                from_highest_first(filter)
            }
        };
        self.require_minimum_phase()?;
        let r_m = from_highest_first(denominator);
        Ok(Some(ControlDesign {
            k_m,
            lambda_c: poly::multiply(&lambda0, &z_m),
            lambda0_r_m: poly::multiply(&lambda0, &r_m),
            z_m,
            r_m,
        }))
    }

    /// Control cancels Z_p: it must be Hurwitz, so it must be known: a time-varying numerator
    /// is refused for control (its zeros could cross into the right half plane).
    fn require_minimum_phase(&self) -> Result<()> {
        if let Some(j) = self.plant.numerator.iter().position(|c| !c.is_constant()) {
            return Err(Error::config(
                format!("plant.numerator[{j}]"),
                "output-feedback control cancels the plant's zeros, so they must stay in the \
                 left half plane: a time-varying numerator is refused for control (identification, \
                 control = False, takes it)",
            ));
        }
        let numerator: Vec<f64> = self.plant.numerator.iter().map(|c| c.eval(0.0)).collect();
        let k_p = numerator[0];
        let z_p: Vec<f64> = from_highest_first(&numerator)
            .iter()
            .map(|c| c / k_p)
            .collect();
        if poly::is_hurwitz(&z_p) {
            return Ok(());
        }
        Err(Error::config(
            "plant.numerator",
            format!(
                "output-feedback control cancels the plant's zeros, so Z_p must be Hurwitz (a \
                 minimum-phase plant), got {numerator:?}; identification (control = False) works \
                 with any plant"
            ),
        ))
    }
}

/// The fixed models' coefficient vectors must span their hull's affine dimension fully
/// (min(N − 1, n + m + 1)): with a degenerate hull the weights of the plant are not unique
/// even when enough models are given.
fn require_hull_not_degenerate(models: &[(Vec<f64>, Vec<f64>)]) -> Result<()> {
    let coefficients: Vec<Vec<f64>> = models
        .iter()
        .map(|(numerator, denominator)| {
            numerator.iter().chain(&denominator[1..]).copied().collect()
        })
        .collect();
    let (n_models, width) = (coefficients.len(), coefficients[0].len());
    let last = &coefficients[n_models - 1];
    let differences =
        nalgebra::DMatrix::from_fn(n_models - 1, width, |i, j| coefficients[i][j] - last[j]);
    let singular = differences.singular_values();
    let largest = singular.max();
    let tolerance = (n_models - 1).max(width) as f64 * f64::EPSILON * 16.0 * largest;
    let rank = singular.iter().filter(|&&s| s > tolerance).count();
    let full = (n_models - 1).min(width);
    if largest > 0.0 && rank == full {
        return Ok(());
    }
    Err(Error::config(
        "controller.models",
        format!(
            "expected models whose coefficients span a hull of dimension {full}, got a \
             degenerate one (dimension {rank}): the weights of a plant would not be unique"
        ),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scenario() -> OutputScenario {
        let constants = |c: &[f64]| c.iter().map(|&v| Signal::constant(v)).collect();
        OutputScenario {
            plant: TransferPlant {
                numerator: constants(&[2.0, 6.0]),
                denominator: constants(&[1.0, -1.0, 2.0]),
                x0: None,
                input_disturbance: None,
            },
            reference: Some(TransferReference {
                numerator: vec![1.0, 1.0],
                denominator: vec![1.0, 3.0, 2.0],
            }),
            controller: OutputBank {
                models: vec![
                    (vec![1.0, 3.0], vec![1.0, -3.0, 1.0]),
                    (vec![4.0, 10.0], vec![1.0, 0.0, 4.0]),
                    (vec![1.5, 8.0], vec![1.0, 1.0, 0.0]),
                    (vec![3.0, 2.0], vec![1.0, -2.0, 3.0]),
                    (vec![2.5, 7.0], vec![1.0, -0.5, 1.0]),
                ],
                adaptive: vec![false; 5],
                gamma: 1.0,
                alpha_gain: 1.0,
                alpha0: None,
                estimator: Estimator::Forgetting { sigma: 0.0 },
                filter: None,
                control: true,
                min_gain: None,
                control_filter: None,
                leakage: 0.0,
                first_level: false,
            },
            reference_input: Signal::sine(1.0, 1.0, 0.0),
            t_final: 1.0,
            dt: 1e-3,
            record_every: 10,
            method: Method::Rk4,
            parameter_tolerance: 0.02,
            tracking_tolerance: 0.01,
            divergence_bound: 1e8,
            measurement_noise: None,
        }
    }

    #[test]
    fn layout_tiles_the_state() {
        let prepared = scenario().prepare().unwrap();
        let layout = &prepared.layout;
        assert_eq!(layout.x_m, 2..4);
        assert_eq!(layout.filter_y, 6..8);
        assert_eq!(layout.control_filter_y, 9..10);
        assert_eq!(layout.thetas, 10..30);
        assert_eq!(layout.alpha_bar, 30..34);
        assert_eq!(layout.memory, 34..48);
        assert_eq!(layout.describe(12), "theta_models[0][2]");
        assert_eq!(layout.describe(9), "control_filter_y[0]");
        assert_eq!(layout.describe(38), "forgetting_M[1][1]");
        assert_eq!(layout.describe(47), "forgetting_v[3]");
        // θ_1 of (s + 3)/(s² − 3s + 1) under Λ = (s + 2)²: [3, 1, 4 − 1, 4 + 3].
        assert_eq!(prepared.x0[layout.theta(0)], [3.0, 1.0, 3.0, 7.0]);
        assert_eq!(prepared.min_gain, 0.1);
        let design = prepared.design.unwrap();
        assert_eq!(design.lambda_c, vec![1.0, 1.0]); // Λ_0 = 1, Z_m = s + 1
    }

    #[test]
    fn bad_input_names_the_field() {
        let field = |s: OutputScenario| match s.prepare() {
            Err(Error::Configuration { field, .. }) => field,
            other => panic!("expected a configuration error, got {other:?}"),
        };
        let mut s = scenario();
        s.plant.denominator[0] = Signal::constant(2.0);
        assert_eq!(field(s), "plant.denominator[0]");
        let mut s = scenario();
        s.plant.numerator.push(Signal::constant(1.0));
        assert_eq!(field(s), "plant.numerator");
        let mut s = scenario();
        s.plant.numerator[1] = Signal::constant(-6.0); // zero at s = +3
        assert_eq!(field(s), "plant.numerator");
        let mut s = scenario();
        s.reference.as_mut().unwrap().denominator = vec![1.0, 2.0];
        assert_eq!(field(s), "reference");
        let mut s = scenario();
        s.controller.filter = Some(vec![1.0, -1.0, 1.0]);
        assert_eq!(field(s), "controller.filter");
        let mut s = scenario();
        s.reference.as_mut().unwrap().denominator = vec![1.0, -3.0, 2.0];
        assert_eq!(field(s), "reference.denominator");
        let mut s = scenario();
        s.controller.models[2].0 = vec![-1.5, 8.0];
        assert_eq!(field(s), "controller.models[2].numerator[0]");
        let mut s = scenario();
        s.controller.models[4] = s.controller.models[3].clone();
        assert_eq!(field(s), "controller.models");
        let mut s = scenario();
        s.controller.min_gain = Some(3.0); // above |k_p| = 2
        assert_eq!(field(s), "controller.min_gain");
        let mut s = scenario();
        s.plant.numerator[0] = Signal::sine(1.0, 1.0, 0.0).plus(Signal::constant(2.0));
        assert_eq!(field(s), "plant.numerator[0]");
        let mut s = scenario();
        s.plant.numerator[1] = Signal::sine(1.0, 1.0, 0.0).plus(Signal::constant(6.0));
        assert_eq!(field(s), "plant.numerator[1]");
        let mut s = scenario();
        s.controller.control = false;
        assert_eq!(field(s), "reference");
        let mut s = scenario();
        s.controller.first_level = true;
        assert_eq!(field(s), "controller.models");
        let mut s = scenario();
        s.controller.control = false;
        s.reference = None;
        s.plant.numerator[1] = Signal::constant(-6.0); // identification takes any plant
        assert!(s.prepare().is_ok());
    }
}
