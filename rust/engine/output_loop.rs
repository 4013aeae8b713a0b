//! The input-output loop: a transfer-function plant, the identification filters, N models
//! `ŷ_i = θ_iᵀω`, their normalized gradient laws (optionally with σ-modification), the α law
//! (differential, with memory, or held for the algebraic solve), and the certainty-equivalence
//! controller; its vector field and its simulation loop. `docs/output-feedback.md` states every
//! equation in the order they are computed here, and `mmac.reference_output` is the same text
//! in NumPy.
//!
//! The vector field is generic over the lane type: `OutputLoop<f64>` is one run,
//! `OutputLoop<Lanes>` runs side by side in SIMD lanes (`sweep/output_ensemble.rs`), with the
//! same operations in the same order lane by lane, so both give the same bits.
//!
//! Every polynomial is lowest power first here. The plant, the reference model and the filters
//! are chains `ż_j = z_{j+1}`, `ż_{d−1} = −Σ c_j z_j + w` of a monic c ([`chain`]).

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use crate::engine::integrate::{GridTime, Stepper, System};
use crate::engine::lane::Lane;
use crate::engine::metrics::{Metrics, MetricsAccumulator};
use crate::engine::noise::NoiseSource;
use crate::engine::simulate::Stats;
use crate::engine::simulate::{any_outside, divergence_error_named, CANCEL_CHECK_INTERVAL};
use crate::error::{Error, Result};
use crate::laws::algebraic::{self, Due, Estimate, Schedule};
use crate::laws::forgetting;
use crate::linalg::poly::{divide_by_monic_into, multiply_into};
use crate::model::signal::GridSignal;
use crate::model::transfer::{record_width, OutputLayout, PreparedOutput};

/// `ż = chain(c, z, w)` into `dz`: the companion chain of the monic c (lowest first, degree
/// `z.len()`) driven by w, so that `z_j = s^j / c(s) · w`.
#[inline(always)]
fn chain<T: Lane>(c: &[f64], z: &[T], w: T, dz: &mut [T]) {
    let d = z.len();
    if d == 0 {
        return;
    }
    dz[..d - 1].copy_from_slice(&z[1..]);
    let mut last = w;
    for j in 0..d {
        last -= z[j] * c[j];
    }
    dz[d - 1] = last;
}

/// `Σ a_j b_j`, summed from −0.0 as `Iterator::sum` of f64 does (so the scalar loop keeps its
/// bits).
#[inline(always)]
fn dot<T: Lane>(a: &[T], b: &[T]) -> T {
    let mut sum = T::splat(-0.0);
    for (&x, &y) in a.iter().zip(b) {
        sum += x * y;
    }
    sum
}

/// `Σ a_j c_j` of values `a` and constants `c`, as [`dot`].
#[inline(always)]
fn dot_constants<T: Lane>(a: &[T], c: &[f64]) -> T {
    let mut sum = T::splat(-0.0);
    for (&x, &y) in a.iter().zip(c) {
        sum += x * y;
    }
    sum
}

/// The plant's coefficients and the inputs at one instant.
#[derive(Debug, Clone, PartialEq)]
pub struct OutputInputs<T = f64> {
    /// k_p Z_p, lowest power first (m + 1).
    pub numerator: Vec<T>,
    /// R_p without its leading 1, lowest power first (n).
    pub denominator: Vec<T>,
    /// r and d_u: the same signal in every lane of an ensemble.
    pub r: f64,
    pub input_disturbance: f64,
}

/// What the controller does at one instant (not integrated).
#[derive(Debug, Clone, PartialEq)]
pub struct OutputObservation {
    pub y: f64,
    pub y_m: f64,
    pub u: f64,
    /// θ̂ᵀω − y.
    pub prediction_error: f64,
    /// α (N).
    pub alpha: Vec<f64>,
    /// θ̂ = Σα_iθ_i (2n).
    pub theta_hat: Vec<f64>,
}

/// The certainty-equivalence controller's scratch polynomials, allocated once.
#[derive(Debug, Clone)]
struct ControllerScratch<T> {
    z_hat: Vec<T>,
    r_hat: Vec<T>,
    z_q: Vec<T>,
    /// Λ_0 R_m on entry to the division, the remainder (its first n entries) after it.
    remainder: Vec<T>,
    quotient: Vec<T>,
}

/// The numbers that may differ between the runs of an ensemble (one per lane).
#[derive(Debug, Clone)]
struct RunGains<T> {
    /// γ for adaptive models, 0 for fixed ones (N).
    model_gains: Vec<T>,
    /// γ_α of the α law (0 for the algebraic estimator, which holds ᾱ between its solves).
    alpha_gain: T,
    /// σ of the memory (forgetting and algebraic estimators).
    memory_sigma: T,
    /// k_min of the projection.
    min_gain: T,
    /// σ of the σ-modification.
    leakage: T,
    /// θ_1(0) … θ_N(0) (N·2n), where the σ-modification pulls.
    theta0: Vec<T>,
}

/// The closed loop of one prepared input-output scenario (`T = f64`), or of several side by
/// side (`T = Lanes`, see [`OutputLoop::of_runs`]).
#[derive(Debug, Clone)]
pub struct OutputLoop<T: Lane = f64> {
    /// The first run's (the others share everything but [`RunGains`], the plant's constant
    /// coefficients and the initial state).
    prepared: PreparedOutput,
    gains: RunGains<T>,
    initial: OutputInputs<T>,
    /// Time-varying coefficients and their signals: index j ≤ m is the numerator's s^j,
    /// m + 1 + j the denominator's s^j (j < n; its leading 1 is constant).
    varying: Vec<(usize, GridSignal)>,
    reference_input: GridSignal,
    input_disturbance: Option<GridSignal>,
    theta_hat: Vec<T>,
    omega: Vec<T>,
    predictions: Vec<T>,
    alpha: Vec<T>,
    scratch: ControllerScratch<T>,
    /// ν of the current step (measurement noise on y; 0 and unused without it).
    noise: T,
    noisy: bool,
}

impl OutputLoop<f64> {
    pub fn new(prepared: &PreparedOutput) -> Self {
        Self::of_runs(&[prepared])
    }
}

impl<T: Lane> OutputLoop<T> {
    /// The loop of `runs` side by side, one per lane (lanes beyond them repeat the last). The
    /// runs share their structure (the ensemble's `compatible` checks it): sizes, filters,
    /// reference model, signals, estimator kind.
    pub fn of_runs(runs: &[&PreparedOutput]) -> Self {
        let run = |l: usize| runs[l.min(runs.len() - 1)];
        let prepared = runs[0];
        let scenario = &prepared.scenario;
        let (n, m) = (prepared.n, prepared.m);
        let dt = scenario.dt;
        // Lowest first: numerator index j is the coefficient of s^j, i.e. entry m − j of the
        // given (highest-first) list; the denominator's s^j is entry n − j.
        let numerator_signal =
            |p: &PreparedOutput, j: usize| p.scenario.plant.numerator[m - j].clone();
        let denominator_signal =
            |p: &PreparedOutput, j: usize| p.scenario.plant.denominator[n - j].clone();
        let mut varying = Vec::new();
        for j in 0..=m {
            let signal = numerator_signal(prepared, j);
            if !signal.is_constant() {
                varying.push((j, GridSignal::new(&signal, dt)));
            }
        }
        for j in 0..n {
            let signal = denominator_signal(prepared, j);
            if !signal.is_constant() {
                varying.push((m + 1 + j, GridSignal::new(&signal, dt)));
            }
        }
        let n_models = prepared.layout.n_models;
        let thetas = prepared.layout.thetas.clone();
        let per_lane = |value: &dyn Fn(&PreparedOutput) -> f64| T::from_fn(|l| value(run(l)));
        let algebraic = prepared.algebraic.is_some();
        OutputLoop {
            initial: OutputInputs {
                numerator: (0..=m)
                    .map(|j| per_lane(&|p| numerator_signal(p, j).eval(0.0)))
                    .collect(),
                denominator: (0..n)
                    .map(|j| per_lane(&|p| denominator_signal(p, j).eval(0.0)))
                    .collect(),
                r: 0.0,
                input_disturbance: 0.0,
            },
            gains: RunGains {
                model_gains: (0..n_models)
                    .map(|i| per_lane(&|p| p.model_gains[i]))
                    .collect(),
                alpha_gain: if algebraic {
                    T::splat(0.0)
                } else {
                    per_lane(&|p| p.scenario.controller.alpha_gain)
                },
                memory_sigma: per_lane(&|p| p.memory.unwrap_or(0.0)),
                min_gain: per_lane(&|p| p.min_gain),
                leakage: per_lane(&|p| p.scenario.controller.leakage),
                theta0: thetas.map(|c| per_lane(&|p| p.x0[c])).collect(),
            },
            varying,
            reference_input: GridSignal::new(&scenario.reference_input, dt),
            input_disturbance: scenario
                .plant
                .input_disturbance
                .as_ref()
                .map(|signal| GridSignal::new(signal, dt)),
            theta_hat: vec![T::splat(0.0); 2 * n],
            omega: vec![T::splat(0.0); 2 * n],
            predictions: vec![T::splat(0.0); n_models],
            alpha: vec![T::splat(0.0); n_models],
            scratch: ControllerScratch {
                z_hat: vec![T::splat(0.0); m + 1],
                r_hat: vec![T::splat(0.0); n + 1],
                z_q: vec![T::splat(0.0); n],
                remainder: prepared.design.as_ref().map_or_else(Vec::new, |d| {
                    d.lambda0_r_m.iter().map(|&c| T::splat(c)).collect()
                }),
                quotient: vec![T::splat(0.0); n - m],
            },
            noise: T::splat(0.0),
            noisy: scenario.measurement_noise.is_some(),
            prepared: prepared.clone(),
        }
    }

    /// Sets ν for the coming step (measurement noise on y; see `noise.rs`).
    pub fn set_noise(&mut self, noise: T) {
        self.noise = noise;
    }

    pub fn layout(&self) -> &OutputLayout {
        &self.prepared.layout
    }

    /// A fresh input buffer (the coefficients at t = 0 in it).
    pub fn new_inputs(&self) -> OutputInputs<T> {
        self.initial.clone()
    }

    /// y, ω, the models' predictions ŷ_i, α and θ̂ at state x (into the loop's buffers);
    /// returns y, the measured y (y + ν with measurement noise) and m² = 1 + ωᵀω.
    #[inline]
    fn estimate(&mut self, inputs: &OutputInputs<T>, x: &[T]) -> (T, T, T) {
        let layout = &self.prepared.layout;
        let n = self.prepared.n;
        let y = dot(&inputs.numerator, &x[layout.x_p.start..]);
        let measured = if self.noisy { y + self.noise } else { y };
        self.omega[..n].copy_from_slice(&x[layout.filter_u.clone()]);
        self.omega[n..].copy_from_slice(&x[layout.filter_y.clone()]);
        let normalization = dot(&self.omega, &self.omega) + 1.0;
        let n_models = layout.n_models;
        let alpha_bar = &x[layout.alpha_bar.clone()];
        let mut alpha_last = T::splat(1.0);
        for (i, &a) in alpha_bar.iter().enumerate() {
            self.alpha[i] = a;
            alpha_last -= a;
        }
        self.alpha[n_models - 1] = alpha_last;
        self.theta_hat.fill(T::splat(0.0));
        for i in 0..n_models {
            let theta_i = &x[layout.theta(i)];
            self.predictions[i] = dot(theta_i, &self.omega);
            for (hat, &value) in self.theta_hat.iter_mut().zip(theta_i) {
                *hat += self.alpha[i] * value;
            }
        }
        (y, measured, normalization)
    }

    /// u of the current estimate from the measured output `y`: the certainty-equivalence
    /// controller, or r without control.
    #[inline]
    fn control(&mut self, x: &[T], y: T, r: f64) -> T {
        let Some(design) = &self.prepared.design else {
            return T::splat(r);
        };
        let (n, m) = (self.prepared.n, self.prepared.m);
        let layout = &self.prepared.layout;
        let (sign, k_min) = (self.prepared.gain_sign, self.gains.min_gain);
        let theta_hat = &self.theta_hat;
        // The projection: sign(k̂) kept, |k̂| ≥ k_min.
        let k_hat = (theta_hat[m] * sign).max_by_compare(k_min) * sign;
        let scratch = &mut self.scratch;
        for (z, &b) in scratch.z_hat[..m].iter_mut().zip(theta_hat) {
            *z = b / k_hat;
        }
        scratch.z_hat[m] = T::splat(1.0);
        for j in 0..n {
            scratch.r_hat[j] = T::splat(self.prepared.lambda[j]) - theta_hat[n + j];
        }
        scratch.r_hat[n] = T::splat(1.0);
        // Λ_0 R_m = Q R̂ + rem, so (Q R̂ − Λ_0 R_m) / k̂ = −rem / k̂.
        for (work, &c) in scratch.remainder.iter_mut().zip(&design.lambda0_r_m) {
            *work = T::splat(c);
        }
        divide_by_monic_into(
            &scratch.r_hat,
            &mut scratch.remainder,
            &mut scratch.quotient,
        );
        multiply_into(&scratch.z_hat, &scratch.quotient, &mut scratch.z_q);
        let remainder = &scratch.remainder[..n];
        let theta_3 = -remainder[n - 1] / k_hat;
        let v_u = &x[layout.control_filter_u.clone()];
        let v_y = &x[layout.control_filter_y.clone()];
        let mut u = theta_3 * y + T::splat(design.k_m) / k_hat * r;
        for j in 0..n - 1 {
            let theta_1 = T::splat(design.lambda_c[j]) - scratch.z_q[j];
            let theta_2 = -remainder[j] / k_hat - theta_3 * design.lambda_c[j];
            u += theta_1 * v_u[j] + theta_2 * v_y[j];
        }
        u
    }

    fn reference_output(&self, x: &[T]) -> T {
        match &self.prepared.design {
            Some(design) => {
                dot_constants(&x[self.prepared.layout.x_m.clone()], &design.z_m) * design.k_m
            }
            None => T::splat(f64::NAN),
        }
    }

    /// (tracking², parameter², plant²) at state x for the metrics, without forming u or any
    /// vector: the tracking error is y − y_m with control and θ̂ᵀω − y without; the parameter
    /// error is over the n + m + 1 coefficients `[numerator; denominator[1:]]`, summed highest
    /// power first.
    #[inline]
    pub fn squared_errors(&mut self, inputs: &OutputInputs<T>, x: &[T]) -> (T, T, T) {
        // The true output: noise is in what the loop sees, not in how well it does.
        let (y, _, _) = self.estimate(inputs, x);
        let tracking = if self.prepared.design.is_some() {
            y - self.reference_output(x)
        } else {
            dot(&self.theta_hat, &self.omega) - y
        };
        let (n, m) = (self.prepared.n, self.prepared.m);
        let (theta_hat, lambda) = (&self.theta_hat, &self.prepared.lambda);
        // (estimate, plant) per coefficient, in the order the public API writes them.
        let pairs = || {
            let numerator = (0..=m).rev().map(|j| (theta_hat[j], inputs.numerator[j]));
            let denominator = (0..n).rev().map(|j| {
                (
                    T::splat(lambda[j]) - theta_hat[n + j],
                    inputs.denominator[j],
                )
            });
            numerator.chain(denominator)
        };
        let mut parameter = T::splat(-0.0);
        let mut plant_squared = T::splat(-0.0);
        for (a, c) in pairs() {
            parameter += (a - c) * (a - c);
            plant_squared += c * c;
        }
        (tracking * tracking, parameter, plant_squared)
    }

    /// After a step: the adaptive models' k entries back to |k| ≥ k_min (the projection's hard
    /// part; the rate's part is in the vector field).
    #[inline]
    pub fn clamp(&self, x: &mut [T]) {
        let prepared = &self.prepared;
        let (sign, k_min) = (prepared.gain_sign, self.gains.min_gain);
        let zero = T::splat(0.0);
        for (i, &gain) in self.gains.model_gains.iter().enumerate() {
            let k = &mut x[prepared.layout.theta(i).start + prepared.m];
            let below = gain.gt(zero) & (*k * sign).lt(k_min);
            *k = T::select(below, k_min * sign, *k);
        }
    }
}

impl OutputLoop<f64> {
    /// θ̂, α, y, y_m, u and the prediction error at state x (for the record).
    pub fn observe(&mut self, inputs: &OutputInputs, x: &[f64]) -> OutputObservation {
        let (y, measured, _) = self.estimate(inputs, x);
        let u = self.control(x, measured, inputs.r);
        OutputObservation {
            y,
            y_m: self.reference_output(x),
            u,
            prediction_error: dot(&self.theta_hat, &self.omega) - y,
            alpha: self.alpha.clone(),
            theta_hat: self.theta_hat.clone(),
        }
    }

    /// (numerator (m + 1), denominator (n + 1)) of θ̂'s transfer function, highest first.
    pub fn identified(&self, theta_hat: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let (n, m) = (self.prepared.n, self.prepared.m);
        let numerator = (0..=m).rev().map(|j| theta_hat[j]).collect();
        let mut denominator = vec![1.0];
        denominator.extend(
            (0..n)
                .rev()
                .map(|j| self.prepared.lambda[j] - theta_hat[n + j]),
        );
        (numerator, denominator)
    }
}

impl<T: Lane> System for OutputLoop<T> {
    type Inputs = OutputInputs<T>;
    type Value = T;
    type State = Vec<T>;
    /// The input-output family computes portably only (the scenario refuses "fast").
    type Arithmetic = crate::engine::arithmetic::Portable;

    fn dim(&self) -> usize {
        self.prepared.layout.dim()
    }

    fn state(&self, values: &[T]) -> Vec<T> {
        values[..self.dim()].to_vec()
    }

    fn inputs(&mut self, time: GridTime, out: &mut OutputInputs<T>) {
        let m = self.prepared.m;
        for (index, signal) in &mut self.varying {
            let value = T::splat(signal.value(time.half_steps, time.t));
            if *index <= m {
                out.numerator[*index] = value;
            } else {
                out.denominator[*index - m - 1] = value;
            }
        }
        out.r = self.reference_input.value(time.half_steps, time.t);
        if let Some(signal) = &mut self.input_disturbance {
            out.input_disturbance = signal.value(time.half_steps, time.t);
        }
    }

    #[inline]
    fn derivative(&mut self, inputs: &OutputInputs<T>, x: &[T], dx: &mut [T]) {
        // Everything downstream of the plant sees the measured output (y + ν with noise).
        let (_, y, normalization) = self.estimate(inputs, x);
        let u = self.control(x, y, inputs.r);
        let prepared = &self.prepared;
        let gains = &self.gains;
        let layout = &prepared.layout;
        let (n, m) = (prepared.n, prepared.m);
        // The plant: R_p's chain driven by u + d_u, the denominator's leading 1 implicit.
        {
            let x_p = &x[layout.x_p.clone()];
            let dx_p = &mut dx[layout.x_p.clone()];
            dx_p[..n - 1].copy_from_slice(&x_p[1..]);
            dx_p[n - 1] = u + inputs.input_disturbance - dot(&inputs.denominator, x_p);
        }
        if let Some(design) = &prepared.design {
            chain(
                &design.r_m,
                &x[layout.x_m.clone()],
                T::splat(inputs.r),
                &mut dx[layout.x_m.clone()],
            );
            let (v_u, v_y) = (
                layout.control_filter_u.clone(),
                layout.control_filter_y.clone(),
            );
            chain(&design.lambda_c, &x[v_u.clone()], u, &mut dx[v_u]);
            chain(&design.lambda_c, &x[v_y.clone()], y, &mut dx[v_y]);
        }
        let (w_u, w_y) = (layout.filter_u.clone(), layout.filter_y.clone());
        chain(&prepared.lambda, &x[w_u.clone()], u, &mut dx[w_u]);
        chain(&prepared.lambda, &x[w_y.clone()], y, &mut dx[w_y]);
        // Models: θ̇_i = −γ_i e_i ω / m², e_i = ŷ_i − y; the k entry stays at |k| ≥ k_min.
        let (sign, k_min) = (prepared.gain_sign, gains.min_gain);
        let zero = T::splat(0.0);
        let n_models = layout.n_models;
        // Whether the runs have a σ-modification (the same in every lane of an ensemble).
        let leaking = prepared.scenario.controller.leakage > 0.0;
        for i in 0..n_models {
            let range = layout.theta(i);
            let gain = gains.model_gains[i];
            let rate = -gain * (self.predictions[i] - y) / normalization;
            let k_at_bound = (x[range.start + m] * sign).le(k_min);
            let start = range.start - layout.thetas.start;
            let theta = &x[range.clone()];
            let theta0 = &gains.theta0[start..start + layout.width];
            let dtheta = &mut dx[range];
            for (d, &w) in dtheta.iter_mut().zip(&self.omega) {
                *d = rate * w;
            }
            if leaking {
                // σ-modification: −γ σ (θ_i − θ_i(0)).
                for ((d, &value), &origin) in dtheta.iter_mut().zip(theta).zip(theta0) {
                    *d -= gain * gains.leakage * (value - origin);
                }
            }
            let outwards = k_at_bound & (dtheta[m] * sign).lt(zero);
            dtheta[m] = T::select(outwards, zero, dtheta[m]);
            // b_j for m < j < n are known zeros of the numerator: they do not adapt.
            dtheta[m + 1..n].fill(zero);
        }
        if n_models < 2 {
            return;
        }
        let last = self.predictions[n_models - 1];
        let e_last = last - y;
        if prepared.memory.is_none() {
            // ᾱ̇ = −γ_α ẽ (Σα_ie_i) / m², ẽ_i = ŷ_i − ŷ_N.
            let mut weighted = zero;
            for i in 0..n_models {
                weighted += self.alpha[i] * (self.predictions[i] - y);
            }
            let gain = gains.alpha_gain;
            for (i, d) in dx[layout.alpha_bar.clone()].iter_mut().enumerate() {
                *d = -gain * (self.predictions[i] - last) * weighted / normalization;
            }
            return;
        }
        // The memory (forgetting and algebraic estimators; the latter's gain is 0).
        let scale = T::splat(1.0) / normalization.sqrt();
        let predictions = &self.predictions;
        let column = |i: usize, _: usize| (predictions[i] - last) * scale;
        let last_error = |_: usize| e_last * scale;
        let (head, tail) = dx.split_at_mut(layout.memory.start);
        forgetting::derivative(
            (1, n_models),
            (gains.memory_sigma, gains.alpha_gain),
            (column, last_error),
            (&x[layout.alpha_bar.clone()], &x[layout.memory.clone()]),
            &mut head[layout.alpha_bar.clone()],
            tail,
        );
    }
}

/// The recorded trajectory, time-first and flattened row-major.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct OutputTrace {
    pub time: Vec<f64>,
    /// (K, n).
    pub x_p: Vec<f64>,
    pub y: Vec<f64>,
    /// NaN without control.
    pub y_m: Vec<f64>,
    pub u: Vec<f64>,
    pub prediction_error: Vec<f64>,
    /// (K, N).
    pub alpha: Vec<f64>,
    /// (K, 2n).
    pub theta_hat: Vec<f64>,
    /// (K, N, 2n).
    pub theta_models: Vec<f64>,
    /// (K, m + 1) and (K, n + 1), highest power first.
    pub identified_numerator: Vec<f64>,
    pub identified_denominator: Vec<f64>,
    pub plant_numerator: Vec<f64>,
    pub plant_denominator: Vec<f64>,
}

/// Everything one input-output run produced.
#[derive(Debug, Clone)]
pub struct OutputSimulation {
    pub n: usize,
    pub m: usize,
    pub n_models: usize,
    pub control: bool,
    pub trace: OutputTrace,
    pub metrics: Metrics,
    pub stats: Stats,
    pub failure: Option<Error>,
    /// The algebraic estimator's estimates and skips, one line each.
    pub log: Vec<String>,
}

impl OutputSimulation {
    pub fn success(&self) -> bool {
        self.failure.is_none()
    }

    pub fn message(&self) -> String {
        match &self.failure {
            None => "completed".to_string(),
            Some(error) => error.to_string(),
        }
    }
}

/// The plant's coefficients as the public API writes them: (numerator (m + 1), denominator
/// (n + 1)), highest power first.
fn plant_coefficients(inputs: &OutputInputs) -> (Vec<f64>, Vec<f64>) {
    let numerator = inputs.numerator.iter().rev().copied().collect();
    let mut denominator = vec![1.0];
    denominator.extend(inputs.denominator.iter().rev());
    (numerator, denominator)
}

/// What the record takes from one state.
struct Snapshot {
    observation: OutputObservation,
    /// The plant's and the estimate's (numerator, denominator), highest power first.
    plant: (Vec<f64>, Vec<f64>),
    identified: (Vec<f64>, Vec<f64>),
}

impl Snapshot {
    fn of(system: &mut OutputLoop, inputs: &OutputInputs, x: &[f64]) -> Self {
        let observation = system.observe(inputs, x);
        let identified = system.identified(&observation.theta_hat);
        Snapshot {
            observation,
            plant: plant_coefficients(inputs),
            identified,
        }
    }
}

impl OutputTrace {
    fn push(&mut self, layout: &OutputLayout, (t, x): (f64, &[f64]), snapshot: Snapshot) {
        let Snapshot {
            observation,
            plant,
            identified,
        } = snapshot;
        self.time.push(t);
        self.x_p.extend_from_slice(&x[layout.x_p.clone()]);
        self.y.push(observation.y);
        self.y_m.push(observation.y_m);
        self.u.push(observation.u);
        self.prediction_error.push(observation.prediction_error);
        self.alpha.extend(observation.alpha);
        self.theta_hat.extend(observation.theta_hat);
        self.theta_models
            .extend_from_slice(&x[layout.thetas.clone()]);
        self.identified_numerator.extend(identified.0);
        self.identified_denominator.extend(identified.1);
        self.plant_numerator.extend(plant.0);
        self.plant_denominator.extend(plant.1);
    }
}

/// The algebraic estimator at step time `t` (s), if it is due: `M ᾱ = −v` from the memory in
/// `x`, ᾱ written into `x` when M passes the guard; listed instants are logged, every-step
/// estimates counted.
fn solve_if_due(
    schedule: &mut Schedule,
    layout: &OutputLayout,
    (t, h): (f64, f64),
    x: &mut [f64],
    log: &mut Vec<String>,
) {
    let Some(due) = schedule.due(t, h) else {
        return;
    };
    let unknowns = layout.n_models - 1;
    let estimate =
        algebraic::estimate_from_memory(&x[layout.memory.clone()], unknowns, schedule.min_singular);
    if let Estimate::Solved { alpha_bar, .. } = &estimate {
        x[layout.alpha_bar.clone()].copy_from_slice(alpha_bar);
    }
    match due {
        Due::Instant { .. } => log.push(estimate.log_line(t, "M", schedule.min_singular)),
        Due::EveryStep => schedule.count(&estimate),
    }
}

/// Runs a prepared input-output scenario; `cancel`, if set, stops it with `Error::Cancelled`.
/// `Err(Error::OutOfMemory)` if the record cannot be reserved.
pub fn run_output(
    prepared: &PreparedOutput,
    cancel: Option<&AtomicBool>,
) -> Result<OutputSimulation> {
    let scenario = &prepared.scenario;
    let mut system = OutputLoop::new(prepared);
    let layout = prepared.layout.clone();
    let (n, m, n_models) = (prepared.n, prepared.m, layout.n_models);
    let control = prepared.design.is_some();
    let h = scenario.dt;
    let n_steps = prepared.n_steps;
    let mut metrics =
        MetricsAccumulator::new(scenario.parameter_tolerance, scenario.tracking_tolerance);
    let mut trace =
        OutputTrace::with_capacity(n_steps / scenario.record_every + 2, (n, m, n_models))?;

    let started = Instant::now();
    let inputs = system.new_inputs();
    let mut x0 = prepared.x0.clone();
    system.clamp(&mut x0);
    // ν_k is drawn at the start of step k and held over its stages, as for state feedback.
    let mut noise = scenario
        .measurement_noise
        .as_ref()
        .map(|noise| NoiseSource::new(&noise.std, noise.seed));
    let mut sample = [0.0];
    let mut draw_noise = |system: &mut OutputLoop| {
        if let Some(source) = &mut noise {
            source.sample(&mut sample);
            system.set_noise(sample[0]);
        }
    };
    draw_noise(&mut system);
    let mut run = Stepper::new(&mut system, scenario.method, h, x0, inputs);
    let mut log = Vec::new();
    let mut schedule = prepared
        .algebraic
        .as_ref()
        .map(|rule| Schedule::new(rule.at.clone(), rule.every_step, rule.min_singular, None));
    if let Some(schedule) = &mut schedule {
        solve_if_due(schedule, &layout, (0.0, h), run.x_mut(), &mut log);
    }
    metrics.update_lanes(true, 0.0, system.squared_errors(&run.inputs, run.x()));
    let snapshot = Snapshot::of(&mut system, &run.inputs, run.x());
    trace.push(&layout, (0.0, run.x()), snapshot);

    let mut failure = None;
    let mut steps = 0;
    for k in 0..n_steps {
        if k % CANCEL_CHECK_INTERVAL == 0 && cancel.is_some_and(|flag| flag.load(Ordering::Relaxed))
        {
            failure = Some(Error::Cancelled { time: k as f64 * h });
            break;
        }
        if k > 0 {
            draw_noise(&mut system);
        }
        let t_next = (k + 1) as f64 * h;
        run.advance(&mut system, k as u64);
        let next = &run.x_next()[..layout.dim()];
        let bound = scenario.divergence_bound;
        if any_outside(next, bound) {
            failure = Some(divergence_error_named(next, bound, t_next, |index| {
                layout.describe(index)
            }));
            break;
        }
        run.accept();
        system.clamp(run.x_mut());
        if let Some(schedule) = &mut schedule {
            solve_if_due(schedule, &layout, (t_next, h), run.x_mut(), &mut log);
        }
        steps = k + 1;
        metrics.update_lanes(true, t_next, system.squared_errors(&run.inputs, run.x()));
        if steps % scenario.record_every == 0 || steps == n_steps {
            let snapshot = Snapshot::of(&mut system, &run.inputs, run.x());
            trace.push(&layout, (t_next, run.x()), snapshot);
        }
    }
    let last_time = steps as f64 * h;
    if failure.is_some() && trace.time.last() != Some(&last_time) {
        // The last finite state belongs to the partial result even off the record grid.
        let snapshot = Snapshot::of(&mut system, &run.inputs, run.x());
        trace.push(&layout, (last_time, run.x()), snapshot);
    }
    log.extend(schedule.and_then(|s| s.summary("M")));
    Ok(OutputSimulation {
        log,
        n,
        m,
        n_models,
        control,
        trace,
        metrics: metrics.finish(failure.is_none()),
        stats: Stats {
            steps,
            rhs_evaluations: steps * scenario.method.evaluations_per_step(),
            wall_time: started.elapsed().as_secs_f64(),
        },
        failure,
    })
}

impl OutputTrace {
    /// An empty trace with room for `records` times of a run of sizes (n, m, N), or
    /// `Error::OutOfMemory` if the system refuses it (asked for whole, before the loop).
    fn with_capacity(records: usize, (n, m, n_models): (usize, usize, usize)) -> Result<Self> {
        let mut trace = OutputTrace::default();
        let total = records
            .saturating_mul(record_width(n, m, n_models))
            .saturating_mul(8);
        let refused = |_| Error::OutOfMemory {
            what: format!("the record of {records} times"),
            bytes: total,
        };
        let reservations: [(&mut Vec<f64>, usize); 13] = [
            (&mut trace.time, 1),
            (&mut trace.x_p, n),
            (&mut trace.y, 1),
            (&mut trace.y_m, 1),
            (&mut trace.u, 1),
            (&mut trace.prediction_error, 1),
            (&mut trace.alpha, n_models),
            (&mut trace.theta_hat, 2 * n),
            (&mut trace.theta_models, n_models * 2 * n),
            (&mut trace.identified_numerator, m + 1),
            (&mut trace.identified_denominator, n + 1),
            (&mut trace.plant_numerator, m + 1),
            (&mut trace.plant_denominator, n + 1),
        ];
        for (values, width) in reservations {
            values
                .try_reserve_exact(records.saturating_mul(width))
                .map_err(refused)?;
        }
        Ok(trace)
    }
}
