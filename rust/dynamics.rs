//! The closed-loop vector field: plant, reference model, controller and, for banks, the N
//! identification models, their adaptive laws and the differential α law.
//!
//! Equations (docs/conventions.md has the full table):
//!
//! * plant `ẋ_p = A_p(θ_p(t)) x_p + eₙ u`, reference model `ẋ_m = A_m x_m + eₙ r`;
//! * direct MRAC: `u = kᵀx_p + r`, `k̇ = −γ (e_cᵀ P eₙ) x_p` with `e_c = x_p − x_m`;
//! * model i: `ẋ_i = A_m x_i + eₙ (θ_i − θ_m)ᵀ x_p + eₙ u`, adaptive `θ̇_i = −γ (e_iᵀ P eₙ) x_p`
//!   with `e_i = x_i − x_p`, fixed `θ̇_i = 0`;
//! * weights `ᾱ̇ = −γ_α Eᵀ(Eᾱ + e_N)`, `E = [e_1 − e_N, …, e_{N−1} − e_N]`,
//!   `α_N = 1 − Σᾱ`; note `Eᾱ + e_N = Σ_i α_i e_i`, which is how it is computed;
//! * control from the estimate `u = (θ_m − θ̂)ᵀ x_p + r`, `θ̂ = Σ α_i θ_i`.
//!
//! Robustness extras (all off by default, and then off the hot path): the robust forms of the
//! first level laws (`robust.rs`), an actuator between u and the plant (`actuator.rs`), input
//! and state disturbances added at the plant, and the performance-index integrals of
//! switching and tuning (`switching.rs`), `ż_i = −λ z_i + ‖e_i‖²`.
//!
//! Companion structure is used throughout: `A x` is a shift plus one dot product, so one
//! evaluation costs O(nN) and never forms a matrix. State offsets follow `layout.rs` but are
//! computed from [`Dims`] so that they are compile-time constants for fixed sizes.

use std::ops::Range;

use crate::actuator::Actuator;
use crate::companion::{companion_apply, dot};
use crate::dims::Dims;
use crate::integrate::{GridTime, System};
use crate::layout::{bank_parts, bank_parts_mut, BankParts};
use crate::robust::{AdaptiveLaw, Modification};
use crate::scenario::{Controller, Estimator, Prepared};
use crate::signal::GridSignal;

/// Orders up to this keep their scratch vector on the stack.
const STACK_ORDER: usize = 16;

/// The time-dependent inputs of the vector field at one instant: θ_p(t), r(t) and the
/// disturbances.
#[derive(Debug, Clone, PartialEq)]
pub struct Inputs {
    /// θ_p(t), shape (n,).
    pub theta_p: Vec<f64>,
    /// r(t).
    pub r: f64,
    /// d_u(t) (0 and unused without an input disturbance).
    pub input_disturbance: f64,
    /// d_x(t), shape (n,) (empty without a state disturbance).
    pub state_disturbance: Vec<f64>,
}

/// What the controller does at one instant, derived from the state (not integrated).
#[derive(Debug, Clone, PartialEq)]
pub struct Observation {
    /// θ̂_p, shape (n,); for direct MRAC the implied estimate θ_m − k.
    pub theta_hat: Vec<f64>,
    /// α, shape (N,) (empty for direct MRAC, `[1]` for indirect).
    pub alpha: Vec<f64>,
    /// The control input u.
    pub u: f64,
}

/// The reference model's part of every law: θ_m and P eₙ.
#[derive(Debug, Clone)]
struct Reference {
    theta_m: Vec<f64>,
    p_b: Vec<f64>,
}

/// A bank of identification models with the differential α law.
#[derive(Debug, Clone)]
struct Bank {
    /// γ for adaptive models and 0 for fixed ones, shape (N,): one branch-free law for both.
    model_gains: Vec<f64>,
    /// γ_α (unused for N = 1, indirect MRAC; 0 for the algebraic estimator, whose ᾱ is held
    /// between estimates).
    alpha_gain: f64,
    /// Whether u feeds back the estimate; false until the algebraic estimator's first
    /// estimate (u = r before it), always true otherwise.
    feedback: bool,
    /// Σ α_i e_i for orders above [`STACK_ORDER`], allocated once so the loop never allocates.
    weighted_error: Vec<f64>,
    /// γ of each adaptive model and 0 for fixed ones, shape (N,): what `model_gains` holds
    /// when every model is tuned (switching with [`Tuning::Active`] zeroes all but one).
    adaptive_gains: Vec<f64>,
}

/// The robust form of the first level law and the initial values its leakage pulls to.
#[derive(Debug, Clone)]
struct RobustLaw {
    law: AdaptiveLaw,
    /// The plain gradient law: the fast path, with the original arithmetic.
    plain: bool,
    /// Whether ‖e‖² is needed (the dead zone).
    needs_error_norm: bool,
    /// θ⁰: k(0) for direct MRAC (n), θ_1(0) … θ_N(0) for banks (N·n).
    theta0: Vec<f64>,
}

/// What reaches the plant's input besides the commanded u. Built empty (both `None`) when
/// the sizes say there are no robustness extras, which the sized loops fold to `u` itself.
#[derive(Debug, Clone, Copy)]
struct Drive {
    /// u_a from the actuator states, which reaches the plant instead of u.
    actuator_output: Option<f64>,
    /// d_u(t).
    input_disturbance: Option<f64>,
}

impl Drive {
    /// The plant's input when the controller commands `u`.
    #[inline(always)]
    fn plant_input(self, u: f64) -> f64 {
        let mut input = self.actuator_output.unwrap_or(u);
        if let Some(disturbance) = self.input_disturbance {
            input += disturbance;
        }
        input
    }
}

/// The optional parts of the plant side and of switching, with their state ranges.
#[derive(Debug, Clone)]
struct Extras {
    actuator: Option<(Actuator, Range<usize>)>,
    input_disturbance: Option<GridSignal>,
    state_disturbance: Vec<GridSignal>,
    /// λ of the performance-index integrals and their state range (switching only).
    performance_indices: Option<(f64, Range<usize>)>,
}

/// The adaptive law that closes the loop.
#[derive(Debug, Clone)]
enum Law {
    Direct { gamma: f64 },
    Bank(Bank),
}

/// The closed loop of one scenario, generic over how its sizes are known.
#[derive(Debug, Clone)]
pub struct ClosedLoop<D: Dims> {
    dims: D,
    reference: Reference,
    /// θ_p(0); components that never change are not evaluated again.
    initial_theta_p: Vec<f64>,
    /// The time-varying components of θ_p with their indices.
    varying_theta_p: Vec<(usize, GridSignal)>,
    reference_input: GridSignal,
    law: Law,
    robust: RobustLaw,
    extras: Extras,
    /// ν of the current step, shape (n,) (zeros and unused without measurement noise).
    noise: Vec<f64>,
    /// Whether the scenario has measurement noise (x_p + ν is then what the controller sees).
    noisy: bool,
    /// Room for x_p + ν, shape (n,), allocated once.
    measured_scratch: Vec<f64>,
}

/// The plant state as the controller and the identifiers measure it: `x_p + ν` with noise
/// (written into `scratch`, of length n), `x_p` itself without.
#[inline(always)]
fn measured<'a>(x_p: &'a [f64], noise: &[f64], noisy: bool, scratch: &'a mut [f64]) -> &'a [f64] {
    if !noisy {
        return x_p;
    }
    for ((out, x), nu) in scratch.iter_mut().zip(x_p).zip(noise) {
        *out = x + nu;
    }
    &scratch[..x_p.len()]
}

impl<D: Dims> ClosedLoop<D> {
    /// Builds the vector field of a prepared scenario. `dims` must match it.
    pub fn new(prepared: &Prepared, dims: D) -> Self {
        debug_assert_eq!(dims.n(), prepared.n);
        debug_assert_eq!(dims.n_models(), prepared.layout.n_models());
        let scenario = &prepared.scenario;
        let bank = |model_gains: Vec<f64>, alpha_gain: f64, feedback: bool| {
            Law::Bank(Bank {
                adaptive_gains: model_gains.clone(),
                model_gains,
                alpha_gain,
                feedback,
                weighted_error: vec![0.0; prepared.n],
            })
        };
        let adaptive_gains = |adaptive: &[bool], gamma: f64| -> Vec<f64> {
            adaptive
                .iter()
                .map(|&a| if a { gamma } else { 0.0 })
                .collect()
        };
        let law = match &scenario.controller {
            Controller::Direct { gamma, .. } => Law::Direct { gamma: *gamma },
            Controller::Indirect { gamma, .. } => bank(vec![*gamma], 0.0, true),
            Controller::SecondLevel {
                adaptive,
                gamma,
                alpha_gain,
                estimator,
                ..
            } => {
                let differential = matches!(estimator, Estimator::Differential);
                bank(
                    adaptive_gains(adaptive, *gamma),
                    if differential { *alpha_gain } else { 0.0 },
                    differential,
                )
            }
            // The weights are one-hot and held (written by the switcher), so no α law.
            Controller::Switching {
                adaptive, gamma, ..
            } => bank(adaptive_gains(adaptive, *gamma), 0.0, true),
        };
        let theta0 = match &scenario.controller {
            Controller::Direct { k0, .. } => k0.clone(),
            controller => controller.bank().0.concat(),
        };
        let robust = RobustLaw {
            plain: scenario.adaptive_law().is_plain(),
            needs_error_norm: matches!(
                scenario.adaptive_law().modification,
                Modification::DeadZone { .. }
            ),
            law: scenario.adaptive_law().clone(),
            theta0,
        };
        let layout = &prepared.layout;
        let plant = &scenario.plant;
        let extras = Extras {
            actuator: plant
                .actuator
                .filter(|a| a.states() > 0)
                .map(|a| (a, layout.actuator())),
            input_disturbance: plant
                .input_disturbance
                .as_ref()
                .map(|signal| GridSignal::new(signal, scenario.dt)),
            state_disturbance: plant
                .state_disturbance
                .iter()
                .flatten()
                .map(|signal| GridSignal::new(signal, scenario.dt))
                .collect(),
            performance_indices: match &scenario.controller {
                Controller::Switching { forgetting, .. } => {
                    Some((*forgetting, layout.performance_indices()))
                }
                _ => None,
            },
        };
        let theta = &scenario.plant.theta;
        ClosedLoop {
            dims,
            reference: Reference {
                theta_m: scenario.reference.theta.clone(),
                p_b: prepared.p_b.clone(),
            },
            initial_theta_p: theta.iter().map(|signal| signal.eval(0.0)).collect(),
            varying_theta_p: theta
                .iter()
                .enumerate()
                .filter(|(_, signal)| !signal.is_constant())
                .map(|(j, signal)| (j, GridSignal::new(signal, scenario.dt)))
                .collect(),
            reference_input: GridSignal::new(&scenario.reference_input, scenario.dt),
            law,
            robust,
            extras,
            noise: vec![0.0; prepared.n],
            noisy: scenario.measurement_noise.is_some(),
            measured_scratch: vec![0.0; prepared.n],
        }
    }

    /// Sets ν for the coming step (measurement noise; see `noise.rs`).
    pub fn set_noise(&mut self, noise: &[f64]) {
        self.noise.copy_from_slice(noise);
    }

    /// ν of the current step, shape (n,) (zeros without measurement noise).
    pub fn noise(&self) -> &[f64] {
        &self.noise
    }

    /// With switching and `Tuning::Active`: only model `active` adapts from now on.
    pub fn tune_only(&mut self, active: usize) {
        if let Law::Bank(bank) = &mut self.law {
            for (i, gain) in bank.model_gains.iter_mut().enumerate() {
                *gain = if i == active {
                    bank.adaptive_gains[i]
                } else {
                    0.0
                };
            }
        }
    }

    /// A fresh input buffer of the right size (θ_p(0) in it, so constant components are set).
    pub fn new_inputs(&self) -> Inputs {
        Inputs {
            theta_p: self.initial_theta_p.clone(),
            r: 0.0,
            input_disturbance: 0.0,
            state_disturbance: vec![0.0; self.extras.state_disturbance.len()],
        }
    }

    /// A fresh observation buffer of the right size.
    pub fn new_observation(&self) -> Observation {
        Observation {
            theta_hat: vec![0.0; self.dims.n()],
            alpha: vec![0.0; self.dims.n_models()],
            u: 0.0,
        }
    }

    /// Switches the control from u = r to the estimate-based law (after the algebraic
    /// estimator's first estimate).
    pub fn enable_feedback(&mut self) {
        if let Law::Bank(bank) = &mut self.law {
            bank.feedback = true;
        }
    }

    /// θ̂, α and u at state `x` under `inputs`.
    #[inline]
    pub fn observe(&mut self, inputs: &Inputs, x: &[f64], out: &mut Observation) {
        let n = self.dims.n();
        let n_models = self.dims.n_models();
        let x_p = measured(
            &x[..n],
            &self.noise[..n],
            self.noisy,
            &mut self.measured_scratch[..n],
        );
        let theta_m = &self.reference.theta_m[..n];
        let theta_hat = &mut out.theta_hat[..n];
        match self.law {
            Law::Direct { .. } => {
                let k = &x[2 * n..3 * n];
                for j in 0..n {
                    theta_hat[j] = theta_m[j] - k[j];
                }
                out.u = dot(k, x_p) + inputs.r;
            }
            Law::Bank(ref bank) => {
                let thetas_start = (2 + n_models) * n;
                let thetas = &x[thetas_start..thetas_start + n_models * n];
                let alpha_start = thetas_start + n_models * n;
                let alpha_bar = &x[alpha_start..alpha_start + n_models - 1];
                let alpha = &mut out.alpha[..n_models];
                alpha[..n_models - 1].copy_from_slice(alpha_bar);
                alpha[n_models - 1] = 1.0 - alpha_bar.iter().sum::<f64>();
                theta_hat.fill(0.0);
                for (i, &alpha_i) in alpha.iter().enumerate() {
                    let theta_i = &thetas[i * n..(i + 1) * n];
                    for j in 0..n {
                        theta_hat[j] += alpha_i * theta_i[j];
                    }
                }
                let mut u = inputs.r;
                if bank.feedback {
                    for j in 0..n {
                        u += (theta_m[j] - theta_hat[j]) * x_p[j];
                    }
                }
                out.u = u;
            }
        }
    }
}

/// Direct MRAC: `u = kᵀx_p + r`, `k̇ = −γ (e_cᵀPeₙ) x_p` (or its robust form). Returns u.
#[inline(always)]
fn direct_derivative<D: Dims>(
    dims: D,
    reference: &Reference,
    (gamma, robust): (f64, &RobustLaw),
    (inputs, drive): (&Inputs, Drive),
    (x, measured): (&[f64], &[f64]),
    dx: &mut [f64],
) -> f64 {
    let n = dims.n();
    let (x_p, rest) = x.split_at(n);
    let (x_m, k) = rest.split_at(n);
    let k = &k[..n];
    let (dx_p, rest) = dx.split_at_mut(n);
    let (dx_m, dk) = rest.split_at_mut(n);
    let dk = &mut dk[..n];
    let p_b = &reference.p_b[..n];
    // The controller sees the measured state `measured` (x_p + ν); the plant moves on x_p.
    let u = dot(k, measured) + inputs.r;
    plant_and_reference(
        &inputs.theta_p[..n],
        &reference.theta_m[..n],
        (x_p, x_m),
        (drive.plant_input(u), inputs.r),
        (dx_p, dx_m),
    );
    let mut error_pb = 0.0;
    for j in 0..n {
        error_pb += (measured[j] - x_m[j]) * p_b[j];
    }
    if !dims.robust() || robust.plain {
        for j in 0..n {
            dk[j] = -gamma * error_pb * measured[j];
        }
    } else {
        let error_squared = if robust.needs_error_norm {
            (0..n).map(|j| (measured[j] - x_m[j]).powi(2)).sum()
        } else {
            0.0
        };
        robust.law.rate(
            gamma,
            error_pb,
            error_squared,
            measured,
            k,
            &robust.theta0[..n],
            dk,
        );
    }
    u
}

impl Bank {
    /// The models, their laws and the α law. Returns the commanded u.
    #[inline(always)]
    fn derivative<D: Dims>(
        &mut self,
        dims: D,
        (reference, robust): (&Reference, &RobustLaw),
        (inputs, drive): (&Inputs, Drive),
        (x, measured): (&[f64], &[f64]),
        dx: &mut [f64],
    ) -> f64 {
        let n = dims.n();
        let n_models = dims.n_models();
        // Everything the controller and the identifiers compute uses the measured state
        // (x_p + ν); only the plant's own motion uses x_p.
        let measured = &measured[..n];
        let BankParts {
            x_p,
            x_m,
            x_models,
            thetas,
            alpha_bar,
        } = bank_parts(x, n, n_models);
        let BankParts {
            x_p: dx_p,
            x_m: dx_m,
            x_models: dx_models,
            thetas: dthetas,
            alpha_bar: dalpha_bar,
        } = bank_parts_mut(dx, n, n_models);
        let theta_m = &reference.theta_m[..n];
        let p_b = &reference.p_b[..n];
        let model_gains = &self.model_gains[..n_models];
        // Σ α_i e_i lives on the stack for the usual orders, so it can stay in registers.
        let mut on_stack = [0.0; STACK_ORDER];
        let weighted_error = if n <= STACK_ORDER {
            &mut on_stack[..n]
        } else {
            let on_heap = &mut self.weighted_error[..n];
            on_heap.fill(0.0);
            on_heap
        };

        let alpha_last = 1.0 - alpha_bar.iter().sum::<f64>();
        let alpha = |i: usize| {
            if i + 1 < n_models {
                alpha_bar[i]
            } else {
                alpha_last
            }
        };

        // u = (θ_m − Σα_iθ_i)ᵀ x_p + r, or u = r before the first algebraic estimate.
        let theta_m_x_p = dot(theta_m, measured);
        let mut u = inputs.r;
        if self.feedback {
            u += theta_m_x_p;
            for i in 0..n_models {
                u -= alpha(i) * dot(&thetas[i * n..(i + 1) * n], measured);
            }
        }
        plant_and_reference(
            &inputs.theta_p[..n],
            theta_m,
            (x_p, x_m),
            (drive.plant_input(u), inputs.r),
            (dx_p, dx_m),
        );
        let error_norm = dims.robust() && robust.needs_error_norm;

        for i in 0..n_models {
            let x_i = &x_models[i * n..(i + 1) * n];
            let theta_i = &thetas[i * n..(i + 1) * n];
            let dx_i = &mut dx_models[i * n..(i + 1) * n];
            dx_i[..n - 1].copy_from_slice(&x_i[1..n]);
            dx_i[n - 1] = dot(theta_m, x_i) + dot(theta_i, measured) - theta_m_x_p + u;
            let alpha_i = alpha(i);
            let mut error_pb = 0.0;
            let mut error_squared = 0.0;
            for j in 0..n {
                let e_ij = x_i[j] - measured[j];
                error_pb += e_ij * p_b[j];
                weighted_error[j] += alpha_i * e_ij;
                if error_norm {
                    error_squared += e_ij * e_ij;
                }
            }
            let dtheta_i = &mut dthetas[i * n..(i + 1) * n];
            if !dims.robust() || robust.plain {
                let rate = -model_gains[i] * error_pb;
                for j in 0..n {
                    dtheta_i[j] = rate * measured[j];
                }
            } else {
                robust.law.rate(
                    model_gains[i],
                    error_pb,
                    error_squared,
                    measured,
                    theta_i,
                    &robust.theta0[i * n..(i + 1) * n],
                    dtheta_i,
                );
            }
        }

        // ᾱ̇_i = −γ_α (e_i − e_N)ᵀ Σ_j α_j e_j ; e_i − e_N = x_i − x_N.
        let x_last = &x_models[(n_models - 1) * n..n_models * n];
        for (i, dalpha_i) in dalpha_bar.iter_mut().enumerate() {
            let x_i = &x_models[i * n..(i + 1) * n];
            let mut projection = 0.0;
            for j in 0..n {
                projection += (x_i[j] - x_last[j]) * weighted_error[j];
            }
            *dalpha_i = -self.alpha_gain * projection;
        }
        u
    }
}

/// ẋ_p = A_p x_p + eₙ u and ẋ_m = A_m x_m + eₙ r, using the companion structure.
#[inline(always)]
fn plant_and_reference(
    theta_p: &[f64],
    theta_m: &[f64],
    (x_p, x_m): (&[f64], &[f64]),
    (u, r): (f64, f64),
    (dx_p, dx_m): (&mut [f64], &mut [f64]),
) {
    let n = x_p.len();
    companion_apply(theta_p, x_p, dx_p);
    dx_p[n - 1] += u;
    companion_apply(theta_m, x_m, dx_m);
    dx_m[n - 1] += r;
}

impl<D: Dims> System for ClosedLoop<D> {
    type Inputs = Inputs;

    #[inline(always)]
    fn dim(&self) -> usize {
        self.dims.state_dim()
    }

    #[inline]
    fn inputs(&mut self, time: GridTime, out: &mut Inputs) {
        for (j, signal) in &mut self.varying_theta_p {
            out.theta_p[*j] = signal.value(time.half_steps, time.t);
        }
        out.r = self.reference_input.value(time.half_steps, time.t);
        if !self.dims.robust() {
            return;
        }
        if let Some(signal) = &mut self.extras.input_disturbance {
            out.input_disturbance = signal.value(time.half_steps, time.t);
        }
        for (value, signal) in out
            .state_disturbance
            .iter_mut()
            .zip(&mut self.extras.state_disturbance)
        {
            *value = signal.value(time.half_steps, time.t);
        }
    }

    #[inline(always)]
    fn derivative(&mut self, inputs: &Inputs, x: &[f64], dx: &mut [f64]) {
        let n = self.dims.n();
        let measured = measured(
            &x[..n],
            &self.noise[..n],
            self.noisy,
            &mut self.measured_scratch[..n],
        );
        let extras = &self.extras;
        let drive = if self.dims.robust() {
            Drive {
                actuator_output: extras
                    .actuator
                    .as_ref()
                    .map(|(actuator, range)| actuator.output(&x[range.clone()])),
                input_disturbance: extras
                    .input_disturbance
                    .is_some()
                    .then_some(inputs.input_disturbance),
            }
        } else {
            Drive {
                actuator_output: None,
                input_disturbance: None,
            }
        };
        let u = match &mut self.law {
            Law::Direct { gamma } => direct_derivative(
                self.dims,
                &self.reference,
                (*gamma, &self.robust),
                (inputs, drive),
                (x, measured),
                dx,
            ),
            Law::Bank(bank) => bank.derivative(
                self.dims,
                (&self.reference, &self.robust),
                (inputs, drive),
                (x, measured),
                dx,
            ),
        };
        if !self.dims.robust() {
            return;
        }
        if let Some((actuator, range)) = &extras.actuator {
            actuator.derivative(u, &x[range.clone()], &mut dx[range.clone()]);
        }
        for (dx_p, disturbance) in dx[..n].iter_mut().zip(&inputs.state_disturbance) {
            *dx_p += disturbance;
        }
        if let Some((forgetting, range)) = &extras.performance_indices {
            // ż_i = −λ z_i + ‖e_i‖², e_i = x_i − (x_p + ν).
            for (i, z) in range.clone().enumerate() {
                let x_i = &x[(2 + i) * n..(3 + i) * n];
                let squared: f64 = (0..n).map(|j| (x_i[j] - measured[j]).powi(2)).sum();
                dx[z] = -forgetting * x[z] + squared;
            }
        }
    }
}
