//! The closed-loop vector field: plant, reference model, controller and, for banks, the N
//! identification models, their adaptive laws and the differential α law — written once,
//! generic over the lane type ([`Lane`]: `f64` for one run, [`crate::engine::lane::Lanes`] for the
//! ensemble kernel's runs side by side).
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
//! and state disturbances added at the plant, the performance-index integrals of
//! switching and tuning (`switching.rs`), `ż_i = −λ z_i + ‖e_i‖²`, and the α law with memory
//! (`forgetting.rs`), `Ṁ = −σM + EᵀE`, `v̇ = −σv + Eᵀe_N`, `ᾱ̇ = −γ_α(Mᾱ + v)`, which then
//! replaces the differential α law.
//!
//! Companion structure is used throughout: `A x` is a shift plus one dot product, so one
//! evaluation costs O(nN) and never forms a matrix. State offsets follow `layout.rs` but are
//! computed from [`Dims`] so that they are compile-time constants for fixed sizes.
//!
//! Lanes of one closed loop share their structure (sizes, law kind, which extras, the
//! signals) and carry their own numbers (gains, θ_m, P eₙ, models, box, noise); a decision
//! that differs between runs (the dead zone, the projection's faces, whether u feeds back
//! yet) is a per-lane select, computing both sides, so every lane gets the bits of its run.

use std::ops::Range;

use std::marker::PhantomData;

use crate::engine::actuator::Actuator;
use crate::engine::after_step::LawChanges;
use crate::engine::arithmetic::{Arithmetic, Portable};
use crate::engine::compiled::{Compiled, LawKind};
use crate::engine::dims::Dims;
use crate::engine::integrate::{GridTime, System};
use crate::engine::lane::{dot, sum, Lane};
use crate::engine::layout::{bank_parts, bank_parts_mut, BankParts};
use crate::laws::forgetting;
use crate::laws::robust::RobustRate;
use crate::model::scenario::{Prepared, Tuning};
use crate::model::signal::GridSignal;

/// The time-dependent inputs of the vector field at one instant: θ_p(t), r(t) and the
/// disturbances.
#[derive(Debug, Clone, PartialEq)]
pub struct Inputs<T = f64> {
    /// θ_p(t), shape (n,).
    pub theta_p: Vec<T>,
    /// r(t).
    pub r: T,
    /// d_u(t) (0 and unused without an input disturbance).
    pub input_disturbance: T,
    /// d_x(t), shape (n,) (empty without a state disturbance).
    pub state_disturbance: Vec<T>,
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
struct Reference<T> {
    theta_m: Vec<T>,
    p_b: Vec<T>,
}

/// The first level law's numbers and, for banks, the α law's.
#[derive(Debug, Clone)]
struct Law<T: Lane> {
    kind: LawKind,
    /// γ of direct MRAC.
    gamma: T,
    /// γ for adaptive models and 0 for fixed ones, shape (N,): one branch-free law for both.
    model_gains: Vec<T>,
    /// What `model_gains` holds when every model is tuned (switching with
    /// [`Tuning::Active`] zeroes all but one).
    adaptive_gains: Vec<T>,
    /// γ_α (0 where α is held between its writers).
    alpha_gain: T,
    /// Whether u feeds back the estimate, per lane.
    feedback: T::Mask,
    /// Whether some lane does not feed back yet (algebraic estimator only).
    any_open_loop: bool,
}

/// The robust form of the first level law and the initial values its leakage pulls to.
#[derive(Debug, Clone)]
struct RobustLaw<T> {
    rate: RobustRate<T>,
    /// The plain gradient law: the fast path, with the original arithmetic.
    plain: bool,
    /// Whether ‖e‖² is needed (the dead zone).
    needs_error_norm: bool,
    /// θ⁰: k(0) for direct MRAC (n), θ_1(0) … θ_N(0) for banks (N·n).
    theta0: Vec<T>,
}

/// The optional parts of the plant side and of switching, with their state ranges.
#[derive(Debug, Clone)]
struct Extras<T> {
    actuator: Option<(Actuator, Range<usize>)>,
    input_disturbance: Option<GridSignal>,
    state_disturbance: Vec<GridSignal>,
    /// λ of the performance-index integrals and their state range (switching only).
    performance_indices: Option<(T, Range<usize>)>,
    /// σ of the forgetting-factor α law and its memory's state range (M packed, then v).
    memory: Option<(T, Range<usize>)>,
}

/// The closed loop of one scenario (or of [`Lane::WIDTH`] runs of one structure), generic
/// over how its sizes are known and how it multiplies and adds (`arithmetic.rs`).
#[derive(Debug, Clone)]
pub struct ClosedLoop<D: Dims, T: Lane = f64, A: Arithmetic = Portable> {
    dims: D,
    arithmetic: PhantomData<A>,
    reference: Reference<T>,
    /// θ_p(0); components that never change are not evaluated again.
    initial_theta_p: Vec<T>,
    /// The time-varying components of θ_p with their indices (shared by all lanes).
    varying_theta_p: Vec<(usize, GridSignal)>,
    reference_input: GridSignal,
    law: Law<T>,
    robust: RobustLaw<T>,
    extras: Extras<T>,
    /// ν of the current step, shape (n,) (zeros and unused without measurement noise).
    noise: Vec<T>,
    /// Whether the scenario has measurement noise (x_p + ν is then what the controller sees).
    noisy: bool,
}

/// The plant state as the controller and the identifiers measure it: `x_p + ν` with noise
/// (written into `scratch`, of length n), `x_p` itself without.
#[inline(always)]
fn measured<'a, T: Lane>(x_p: &'a [T], noise: &[T], noisy: bool, scratch: &'a mut [T]) -> &'a [T] {
    if !noisy {
        return x_p;
    }
    for ((out, &x), &nu) in scratch.iter_mut().zip(x_p).zip(noise) {
        *out = x + nu;
    }
    &scratch[..x_p.len()]
}

impl<D: Dims> ClosedLoop<D, f64> {
    /// Builds the vector field of a prepared scenario, computing portably. `dims` must match
    /// it.
    pub fn new(prepared: &Prepared, dims: D) -> Self {
        ClosedLoop::from_runs(&[(prepared, &Compiled::of(prepared))], dims)
    }
}

impl<D: Dims, T: Lane, A: Arithmetic> ClosedLoop<D, T, A> {
    /// The vector field of up to [`Lane::WIDTH`] compiled runs of one structure (see
    /// `Compiled::same_structure`), one per lane; fewer runs are padded with the last.
    /// The signals (θ_p's time variation, r, the disturbances) and the actuator are the
    /// first run's, which must be every run's.
    pub fn from_runs(runs: &[(&Prepared, &Compiled)], dims: D) -> Self {
        let (first, compiled) = runs[0];
        debug_assert_eq!(dims.n(), first.n);
        debug_assert_eq!(dims.n_models(), first.layout.n_models());
        let n = first.n;
        let lanes = |value: &dyn Fn(&Prepared, &Compiled) -> f64| -> T {
            T::from_fn(|l| {
                let (prepared, compiled) = runs[l.min(runs.len() - 1)];
                value(prepared, compiled)
            })
        };
        let vector = |len: usize, value: &dyn Fn(&Prepared, &Compiled, usize) -> f64| -> Vec<T> {
            (0..len)
                .map(|j| lanes(&|p: &Prepared, c: &Compiled| value(p, c, j)))
                .collect()
        };
        let scenario = &first.scenario;
        let n_models = first.layout.n_models();
        let model_gains = vector(n_models, &|_, c, i| c.model_gains[i]);
        let mut law = Law {
            kind: compiled.kind,
            gamma: lanes(&|_, c| c.gamma),
            adaptive_gains: model_gains.clone(),
            model_gains,
            alpha_gain: lanes(&|_, c| c.alpha_gain),
            feedback: T::splat_mask(compiled.feedback),
            any_open_loop: !compiled.feedback,
        };
        // Every lane, padding included (a copy of the last run), so that a padding lane
        // behaves exactly like the run it copies.
        for l in 0..T::WIDTH {
            let (_, compiled) = runs[l.min(runs.len() - 1)];
            if let Some(rule) = compiled.switching {
                if rule.tuning == Tuning::Active {
                    law.tune_only(l, rule.initial_model);
                }
            }
        }
        let rate =
            RobustRate::for_lanes(|l| runs[l.min(runs.len() - 1)].0.scenario.adaptive_law(), n);
        let robust = RobustLaw {
            plain: rate.is_plain(),
            needs_error_norm: rate.needs_error_norm(),
            rate,
            theta0: vector(compiled.theta0.len(), &|_, c, j| c.theta0[j]),
        };
        let layout = &first.layout;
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
            performance_indices: compiled.switching.map(|_| {
                (
                    lanes(&|_, c| c.switching.map_or(0.0, |rule| rule.forgetting)),
                    layout.performance_indices(),
                )
            }),
            memory: compiled
                .forgetting
                .map(|_| (lanes(&|_, c| c.forgetting.unwrap_or(0.0)), layout.memory())),
        };
        ClosedLoop {
            dims,
            arithmetic: PhantomData,
            reference: Reference {
                theta_m: vector(n, &|p, _, j| p.scenario.reference.theta[j]),
                p_b: vector(n, &|p, _, j| p.p_b[j]),
            },
            initial_theta_p: vector(n, &|p, _, j| p.scenario.plant.theta[j].eval(0.0)),
            varying_theta_p: scenario
                .plant
                .theta
                .iter()
                .enumerate()
                .filter(|(_, signal)| !signal.is_constant())
                .map(|(j, signal)| (j, GridSignal::new(signal, scenario.dt)))
                .collect(),
            reference_input: GridSignal::new(&scenario.reference_input, scenario.dt),
            law,
            robust,
            extras,
            noise: vec![T::splat(0.0); n],
            noisy: scenario.measurement_noise.is_some(),
        }
    }

    /// Sets ν for the coming step (measurement noise; see `noise.rs`).
    #[inline(always)]
    pub fn set_noise(&mut self, noise: &[T]) {
        self.noise.copy_from_slice(noise);
    }

    /// ν of the current step, shape (n,) (zeros without measurement noise).
    pub fn noise(&self) -> &[T] {
        &self.noise
    }

    /// Applies what lane `lane`'s after-step operations asked for.
    #[inline(always)]
    pub fn apply_changes(&mut self, lane: usize, changes: LawChanges) {
        if let Some(model) = changes.tune_only {
            self.law.tune_only(lane, model);
        }
        if changes.enable_feedback {
            T::set_mask_lane(&mut self.law.feedback, lane, true);
        }
    }

    /// A fresh input buffer of the right size (θ_p(0) in it, so constant components are set).
    pub fn new_inputs(&self) -> Inputs<T> {
        Inputs {
            theta_p: self.initial_theta_p.clone(),
            r: T::splat(0.0),
            input_disturbance: T::splat(0.0),
            state_disturbance: vec![T::splat(0.0); self.extras.state_disturbance.len()],
        }
    }

    /// ‖e_c‖², ‖θ̂ − θ_p‖² and ‖θ_p‖² at state `x` under `inputs`, what the online metrics
    /// take at every step (θ̂ as [`ClosedLoop::observe`] forms it, in the same order).
    #[inline(always)]
    pub fn squared_errors(&self, inputs: &Inputs<T>, x: &[T]) -> (T, T, T) {
        let n = self.dims.n();
        let n_models = self.dims.n_models();
        let (x_p, x_m) = (&x[..n], &x[n..2 * n]);
        let theta_p = &inputs.theta_p[..n];
        let theta_m = &self.reference.theta_m[..n];
        let zero = T::splat(0.0);
        let (mut tracking, mut parameter, mut theta_p_squared) = (zero, zero, zero);
        let thetas_start = (2 + n_models) * n;
        let alpha_start = thetas_start + n_models * n;
        let (thetas, alpha_bar, alpha_last) = match self.law.kind {
            LawKind::Direct => (&x[..0], &x[..0], zero),
            LawKind::Bank => {
                let alpha_bar = &x[alpha_start..alpha_start + n_models - 1];
                (
                    &x[thetas_start..thetas_start + n_models * n],
                    alpha_bar,
                    T::splat(1.0) - sum(alpha_bar),
                )
            }
        };
        for j in 0..n {
            let theta_hat = match self.law.kind {
                LawKind::Direct => theta_m[j] - x[2 * n + j],
                LawKind::Bank => {
                    // θ̂_j = Σ_i α_i θ_ij, accumulated from 0 in model order.
                    let mut theta_hat = zero;
                    for i in 0..n_models {
                        let alpha_i = if i + 1 < n_models {
                            alpha_bar[i]
                        } else {
                            alpha_last
                        };
                        theta_hat += alpha_i * thetas[i * n + j];
                    }
                    theta_hat
                }
            };
            let e_c = x_p[j] - x_m[j];
            let e_theta = theta_hat - theta_p[j];
            tracking += e_c * e_c;
            parameter += e_theta * e_theta;
            theta_p_squared += theta_p[j] * theta_p[j];
        }
        (tracking, parameter, theta_p_squared)
    }
}

impl<D: Dims, A: Arithmetic> ClosedLoop<D, f64, A> {
    /// A fresh observation buffer of the right size.
    pub fn new_observation(&self) -> Observation {
        Observation {
            theta_hat: vec![0.0; self.dims.n()],
            alpha: vec![0.0; self.dims.n_models()],
            u: 0.0,
        }
    }

    /// θ̂, α and u at state `x` under `inputs` (for the record).
    pub fn observe(&mut self, inputs: &Inputs, x: &[f64], out: &mut Observation) {
        let n = self.dims.n();
        let n_models = self.dims.n_models();
        let mut scratch = self.dims.per_order::<f64>();
        let x_p = measured(&x[..n], &self.noise[..n], self.noisy, scratch.as_mut());
        let theta_m = &self.reference.theta_m[..n];
        let theta_hat = &mut out.theta_hat[..n];
        match self.law.kind {
            LawKind::Direct => {
                let k = &x[2 * n..3 * n];
                for j in 0..n {
                    theta_hat[j] = theta_m[j] - k[j];
                }
                out.u = dot(k, x_p) + inputs.r;
            }
            LawKind::Bank => {
                let thetas_start = (2 + n_models) * n;
                let thetas = &x[thetas_start..thetas_start + n_models * n];
                let alpha_start = thetas_start + n_models * n;
                let alpha_bar = &x[alpha_start..alpha_start + n_models - 1];
                let alpha = &mut out.alpha[..n_models];
                alpha[..n_models - 1].copy_from_slice(alpha_bar);
                alpha[n_models - 1] = 1.0 - sum(alpha_bar);
                theta_hat.fill(0.0);
                for (i, &alpha_i) in alpha.iter().enumerate() {
                    let theta_i = &thetas[i * n..(i + 1) * n];
                    for j in 0..n {
                        theta_hat[j] += alpha_i * theta_i[j];
                    }
                }
                let mut u = inputs.r;
                if self.law.feedback {
                    for j in 0..n {
                        u += (theta_m[j] - theta_hat[j]) * x_p[j];
                    }
                }
                out.u = u;
            }
        }
    }
}

impl<T: Lane> Law<T> {
    /// Lane `lane` adapts only model `active` from now on.
    fn tune_only(&mut self, lane: usize, active: usize) {
        for (i, gain) in self.model_gains.iter_mut().enumerate() {
            let tuned = if i == active {
                self.adaptive_gains[i].lane(lane)
            } else {
                0.0
            };
            gain.set_lane(lane, tuned);
        }
    }
}

/// What reaches the plant's input besides the commanded u. Built empty (both `None`) when
/// the sizes say there are no robustness extras, which the sized loops fold to `u` itself.
#[derive(Debug, Clone, Copy)]
struct Drive<T> {
    /// u_a from the actuator states, which reaches the plant instead of u.
    actuator_output: Option<T>,
    /// d_u(t).
    input_disturbance: Option<T>,
}

impl<T: Lane> Drive<T> {
    /// The plant's input when the controller commands `u`.
    #[inline(always)]
    fn plant_input(self, u: T) -> T {
        let mut input = self.actuator_output.unwrap_or(u);
        if let Some(disturbance) = self.input_disturbance {
            input += disturbance;
        }
        input
    }
}

/// ẋ_p = A_p x_p + eₙ u_p and ẋ_m = A_m x_m + eₙ r, using the companion structure.
#[inline(always)]
fn plant_and_reference<T: Lane, A: Arithmetic>(
    (theta_p, theta_m): (&[T], &[T]),
    (x_p, x_m): (&[T], &[T]),
    (plant_input, r): (T, T),
    (dx_p, dx_m): (&mut [T], &mut [T]),
) {
    let n = x_p.len();
    dx_p[..n - 1].copy_from_slice(&x_p[1..n]);
    let plant_last = A::dot(theta_p, x_p);
    dx_m[..n - 1].copy_from_slice(&x_m[1..n]);
    let reference_last = A::dot(theta_m, x_m);
    dx_p[n - 1] = plant_last + plant_input;
    dx_m[n - 1] = reference_last + r;
}

/// The parts of a [`ClosedLoop`] one evaluation of a law reads (the measured state borrows the
/// rest).
struct Parts<'a, D, T: Lane> {
    dims: D,
    reference: &'a Reference<T>,
    law: &'a Law<T>,
    robust: &'a RobustLaw<T>,
    /// Whether the α law with memory replaces the differential one (computed with the
    /// extras, where its memory is).
    forgetting: bool,
}

impl<D: Dims, T: Lane> Parts<'_, D, T> {
    /// Direct MRAC: `u = kᵀx_p + r`, `k̇ = −γ (e_cᵀPeₙ) x_p` (or its robust form). Returns u.
    #[inline(always)]
    fn direct_derivative<A: Arithmetic>(
        &self,
        (inputs, drive): (&Inputs<T>, Drive<T>),
        (x, measured): (&[T], &[T]),
        dx: &mut [T],
    ) -> T {
        let n = self.dims.n();
        let (x_p, rest) = x.split_at(n);
        let (x_m, k) = rest.split_at(n);
        let k = &k[..n];
        let (dx_p, rest) = dx.split_at_mut(n);
        let (dx_m, dk) = rest.split_at_mut(n);
        let dk = &mut dk[..n];
        let p_b = &self.reference.p_b[..n];
        let gamma = self.law.gamma;
        // The controller sees the measured state (x_p + ν); the plant moves on x_p.
        let u = A::dot(k, measured) + inputs.r;
        plant_and_reference::<T, A>(
            (&inputs.theta_p[..n], &self.reference.theta_m[..n]),
            (x_p, x_m),
            (drive.plant_input(u), inputs.r),
            (dx_p, dx_m),
        );
        let mut error_pb = T::splat(0.0);
        for j in 0..n {
            error_pb = A::mul_add(measured[j] - x_m[j], p_b[j], error_pb);
        }
        if !self.dims.robust() || self.robust.plain {
            for j in 0..n {
                dk[j] = -gamma * error_pb * measured[j];
            }
        } else {
            let error_squared = if self.robust.needs_error_norm {
                let mut total = T::splat(-0.0);
                for j in 0..n {
                    let e = measured[j] - x_m[j];
                    total += e * e;
                }
                total
            } else {
                T::splat(0.0)
            };
            self.robust.rate.rate(
                gamma,
                (error_pb, error_squared),
                measured,
                (k, &self.robust.theta0[..n]),
                dk,
            );
        }
        u
    }

    /// The models, their laws and the α law. Returns the commanded u.
    #[inline(always)]
    fn bank_derivative<A: Arithmetic>(
        &self,
        (inputs, drive): (&Inputs<T>, Drive<T>),
        (x, measured): (&[T], &[T]),
        (weighted_error, theta_i_x_p): (&mut [T], &mut [T]),
        dx: &mut [T],
    ) -> T {
        let n = self.dims.n();
        let n_models = self.dims.n_models();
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
        let law = self.law;
        let robust = self.robust;
        let theta_m = &self.reference.theta_m[..n];
        let p_b = &self.reference.p_b[..n];
        let model_gains = &law.model_gains[..n_models];
        let zero = T::splat(0.0);
        // Σ α_i e_i, zero on entry.
        let weighted_error = &mut weighted_error[..n];

        let alpha_last = T::splat(1.0) - sum(alpha_bar);
        let alpha = |i: usize| {
            if i + 1 < n_models {
                alpha_bar[i]
            } else {
                alpha_last
            }
        };

        // u = (θ_m − Σα_iθ_i)ᵀ x_p + r, or u = r before the first algebraic estimate.
        let theta_m_x_p = A::dot(theta_m, measured);
        // θ_iᵀx_p enters u and the model's own derivative: computed once.
        let theta_i_x_p = &mut theta_i_x_p[..n_models];
        let mut u_feedback = inputs.r + theta_m_x_p;
        for i in 0..n_models {
            let d = A::dot(&thetas[i * n..(i + 1) * n], measured);
            theta_i_x_p[i] = d;
            u_feedback = A::neg_mul_add(alpha(i), d, u_feedback);
        }
        let u = if law.any_open_loop {
            T::select(law.feedback, u_feedback, inputs.r)
        } else {
            u_feedback
        };
        plant_and_reference::<T, A>(
            (&inputs.theta_p[..n], theta_m),
            (x_p, x_m),
            (drive.plant_input(u), inputs.r),
            (dx_p, dx_m),
        );
        let robust_rate = self.dims.robust() && !robust.plain;
        let error_norm = robust_rate && robust.needs_error_norm;

        for i in 0..n_models {
            let x_i = &x_models[i * n..(i + 1) * n];
            let theta_i = &thetas[i * n..(i + 1) * n];
            let dx_i = &mut dx_models[i * n..(i + 1) * n];
            dx_i[..n - 1].copy_from_slice(&x_i[1..n]);
            let a_part = A::dot(theta_m, x_i);
            dx_i[n - 1] = a_part + theta_i_x_p[i] - theta_m_x_p + u;
            let alpha_i = alpha(i);
            let mut error_pb = zero;
            for j in 0..n {
                let e_ij = x_i[j] - measured[j];
                error_pb = A::mul_add(e_ij, p_b[j], error_pb);
                weighted_error[j] = A::mul_add(alpha_i, e_ij, weighted_error[j]);
            }
            // ‖e_i‖² only for the dead zone, in a loop of its own: a test inside the loop above
            // costs every law when the sizes are known only at run time.
            let mut error_squared = zero;
            if error_norm {
                for j in 0..n {
                    let e_ij = x_i[j] - measured[j];
                    error_squared += e_ij * e_ij;
                }
            }
            let dtheta_i = &mut dthetas[i * n..(i + 1) * n];
            if robust_rate {
                robust.rate.rate(
                    model_gains[i],
                    (error_pb, error_squared),
                    measured,
                    (theta_i, &robust.theta0[i * n..(i + 1) * n]),
                    dtheta_i,
                );
            } else {
                let rate = -model_gains[i] * error_pb;
                for j in 0..n {
                    dtheta_i[j] = rate * measured[j];
                }
            }
        }

        if self.forgetting {
            return u;
        }
        // ᾱ̇_i = −γ_α (e_i − e_N)ᵀ Σ_j α_j e_j ; e_i − e_N = x_i − x_N.
        let x_last = &x_models[(n_models - 1) * n..n_models * n];
        for (i, dalpha_i) in dalpha_bar.iter_mut().enumerate() {
            let x_i = &x_models[i * n..(i + 1) * n];
            let mut projection = zero;
            for j in 0..n {
                projection = A::mul_add(x_i[j] - x_last[j], weighted_error[j], projection);
            }
            *dalpha_i = -law.alpha_gain * projection;
        }
        u
    }
}

impl<D: Dims, T: Lane, A: Arithmetic> System for ClosedLoop<D, T, A> {
    type Inputs = Inputs<T>;
    type Value = T;
    type State = D::State<T>;
    type Arithmetic = A;

    #[inline(always)]
    fn dim(&self) -> usize {
        self.dims.state_dim()
    }

    fn state(&self, values: &[T]) -> D::State<T> {
        self.dims.state(values)
    }

    #[inline(always)]
    fn inputs(&mut self, time: GridTime, out: &mut Inputs<T>) {
        for (j, signal) in &mut self.varying_theta_p {
            out.theta_p[*j] = T::splat(signal.value(time.half_steps, time.t));
        }
        out.r = T::splat(self.reference_input.value(time.half_steps, time.t));
        if !self.dims.robust() {
            return;
        }
        if let Some(signal) = &mut self.extras.input_disturbance {
            out.input_disturbance = T::splat(signal.value(time.half_steps, time.t));
        }
        for (value, signal) in out
            .state_disturbance
            .iter_mut()
            .zip(&mut self.extras.state_disturbance)
        {
            *value = T::splat(signal.value(time.half_steps, time.t));
        }
    }

    #[inline(always)]
    fn derivative(&mut self, inputs: &Inputs<T>, x: &[T], dx: &mut [T]) {
        // The scratch vectors are locals of exactly n values for fixed sizes, so that they
        // stay in registers (a buffer reached through `self` could alias the derivative) and
        // clearing them costs nothing.
        let mut measured = self.dims.per_order::<T>();
        let mut weighted_error = self.dims.per_order::<T>();
        let mut theta_i_x_p = self.dims.per_model::<T>();
        let scratch = (
            measured.as_mut(),
            weighted_error.as_mut(),
            theta_i_x_p.as_mut(),
        );
        self.evaluate(inputs, x, scratch, dx);
    }
}

impl<D: Dims, T: Lane, A: Arithmetic> ClosedLoop<D, T, A> {
    /// The vector field with the scratch vectors `measured` (filled here with x_p + ν when
    /// there is noise) and `weighted_error` (zero), both of length n, and `theta_i_x_p` (N).
    #[inline(always)]
    fn evaluate(
        &self,
        inputs: &Inputs<T>,
        x: &[T],
        (measured, weighted_error, theta_i_x_p): (&mut [T], &mut [T], &mut [T]),
        dx: &mut [T],
    ) {
        let n = self.dims.n();
        let measured: &[T] = if self.noisy {
            for j in 0..n {
                measured[j] = x[j] + self.noise[j];
            }
            measured
        } else {
            &x[..n]
        };
        let drive = if self.dims.robust() {
            Drive {
                actuator_output: self
                    .extras
                    .actuator
                    .as_ref()
                    .map(|(actuator, range)| actuator.output(&x[range.clone()])),
                input_disturbance: self
                    .extras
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
        let parts = Parts {
            dims: self.dims,
            reference: &self.reference,
            law: &self.law,
            robust: &self.robust,
            forgetting: self.dims.robust() && self.extras.memory.is_some(),
        };
        let u = match parts.law.kind {
            LawKind::Direct => parts.direct_derivative::<A>((inputs, drive), (x, measured), dx),
            LawKind::Bank => {
                let scratch = (weighted_error, theta_i_x_p);
                parts.bank_derivative::<A>((inputs, drive), (x, measured), scratch, dx)
            }
        };
        if self.dims.robust() {
            let extras = &self.extras;
            if let Some((actuator, range)) = &extras.actuator {
                actuator.derivative(u, &x[range.clone()], &mut dx[range.clone()]);
            }
            for (dx_p, &disturbance) in dx[..n].iter_mut().zip(&inputs.state_disturbance) {
                *dx_p += disturbance;
            }
            if let Some((forgetting, range)) = &extras.performance_indices {
                // ż_i = −λ z_i + ‖e_i‖², e_i = x_i − (x_p + ν). Over the models' count from
                // the sizes (a constant for sized loops), not the range's length.
                let n_models = self.dims.n_models();
                debug_assert_eq!(range.len(), n_models);
                let integrals = range.start..range.start + n_models;
                let (z, dz) = (&x[integrals.clone()], &mut dx[integrals]);
                for i in 0..n_models {
                    let x_i = &x[(2 + i) * n..(3 + i) * n];
                    let mut squared = T::splat(-0.0);
                    for j in 0..n {
                        let e = x_i[j] - measured[j];
                        squared += e * e;
                    }
                    dz[i] = -*forgetting * z[i] + squared;
                }
            }
            if let Some((sigma, range)) = &extras.memory {
                let n_models = self.dims.n_models();
                let models = 2 * n..(2 + n_models) * n;
                let alpha_start = (2 + 2 * n_models) * n;
                let alpha_bar = alpha_start..alpha_start + n_models - 1;
                let (head, tail) = dx.split_at_mut(range.start);
                forgetting::state_feedback_derivative(
                    (n, n_models),
                    (*sigma, self.law.alpha_gain),
                    (&x[models], measured),
                    (&x[alpha_bar.clone()], &x[range.clone()]),
                    &mut head[alpha_bar],
                    &mut tail[..range.len()],
                );
            }
        }
    }
}
