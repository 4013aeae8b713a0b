//! The specialised kernel of plain sweeps: indirect MRAC and second level with the
//! differential α law, RK4, no extras, no noise, no after-step operations — the runs of a
//! plain Monte-Carlo sweep. It is a hand-tuned copy of the generic kernel's arithmetic
//! (`ensemble.rs` over `dynamics.rs` with [`crate::engine::lane::Lanes`]), bit-identical to it and to
//! `simulate` (tested), kept because the generic kernel is still about 1.6× slower on these
//! runs (the cause is not found yet; see docs/architecture.md). Everything else goes through
//! the generic kernel.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use crate::engine::dims::{with_fixed_bank_sizes, Dims, Dynamic, Fixed};
use crate::engine::integrate::{GridTime, Method};
use crate::engine::lane::LANES;
use crate::engine::layout::{bank_parts, bank_parts_mut, BankParts};
use crate::engine::metrics::Metrics;
use crate::error::Error;
use crate::model::scenario::{Controller, Estimator, Prepared};
use crate::model::signal::GridSignal;
use crate::sweep::ensemble::{Isa, LaneOutcome};

/// One value per lane.
type V = [f64; LANES];

/// `[expr for l in 0..LANES]` as a local array. A plain loop into a local rather than
/// `std::array::from_fn`, which is not inlined into the CPU-specific builds (and so never
/// vectorised there).
macro_rules! lanes {
    ($l:ident => $value:expr) => {{
        let mut out = [0.0f64; LANES];
        for $l in 0..LANES {
            out[$l] = $value;
        }
        out
    }};
}

/// The largest plant order the kernel takes (its Σ α_i e_i lives on the stack).
const MAX_ORDER: usize = 16;

/// The most models the kernel takes (their θ_iᵀx_p live on the stack).
const MAX_MODELS: usize = 16;

/// Steps between two looks at the cancellation flag.
const CANCEL_CHECK_INTERVAL: usize = 1 << 14;

/// Whether a prepared run fits this kernel (see the module documentation).
pub fn fits(prepared: &Prepared) -> bool {
    let scenario = &prepared.scenario;
    let controller_ok = match &scenario.controller {
        Controller::Indirect { .. } => true,
        Controller::SecondLevel {
            estimator,
            simplex_constraint,
            ..
        } => matches!(estimator, Estimator::Differential) && !simplex_constraint,
        Controller::Direct { .. } | Controller::Switching { .. } => false,
    };
    controller_ok
        && prepared.n <= MAX_ORDER
        && prepared.layout.n_models() <= MAX_MODELS
        && scenario.method == Method::Rk4
        && !scenario.accumulate_excitation
        && scenario.measurement_noise.is_none()
        && !scenario.uses_robustness_extras()
        && scenario.record_every >= prepared.n_steps.max(1)
}

/// Runs up to [`LANES`] compatible prepared runs together (fewer are padded with copies of
/// the last). Returns one outcome per given run, or `None` if `cancel` was set.
pub fn run_ensemble(
    lanes: &[&Prepared],
    cancel: &AtomicBool,
    isa: Isa,
) -> Option<(Vec<LaneOutcome>, f64)> {
    assert!(!lanes.is_empty() && lanes.len() <= LANES);
    let n = lanes[0].n;
    let n_models = lanes[0].layout.n_models();
    macro_rules! dispatch {
        ($(($n:literal, $m:literal)),*) => {
            match (n, n_models) {
                $(($n, $m) => run_dispatched(Fixed::<$n, $m>, lanes, cancel, isa),)*
                _ => run_dispatched(
                    Dynamic {
                        n,
                        n_models,
                        extra_states: 0,
                        robust: false,
                    },
                    lanes,
                    cancel,
                    isa,
                ),
            }
        };
    }
    with_fixed_bank_sizes!(dispatch)
}

/// The CPU-specific build of the kernel: AVX-512, AVX2 or baseline.
fn run_dispatched<D: Dims>(
    dims: D,
    lanes: &[&Prepared],
    cancel: &AtomicBool,
    isa: Isa,
) -> Option<(Vec<LaneOutcome>, f64)> {
    // The features are checked again here (a cached lookup), so a caller's `Isa` can never
    // run instructions the CPU lacks.
    match isa {
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 if std::arch::is_x86_feature_detected!("avx512f") => {
            // SAFETY: the CPU supports AVX-512F (checked in the guard).
            unsafe { run_avx512(dims, lanes, cancel) }
        }
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 | Isa::Avx2 if std::arch::is_x86_feature_detected!("avx2") => {
            // SAFETY: the CPU supports AVX2 (checked in the guard).
            unsafe { run_avx2(dims, lanes, cancel) }
        }
        _ => run_kernel(dims, lanes, cancel),
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn run_avx512<D: Dims>(
    dims: D,
    lanes: &[&Prepared],
    cancel: &AtomicBool,
) -> Option<(Vec<LaneOutcome>, f64)> {
    run_kernel(dims, lanes, cancel)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn run_avx2<D: Dims>(
    dims: D,
    lanes: &[&Prepared],
    cancel: &AtomicBool,
) -> Option<(Vec<LaneOutcome>, f64)> {
    run_kernel(dims, lanes, cancel)
}

/// The parameters of the vector field, one value per lane.
struct Ensemble<D: Dims> {
    dims: D,
    theta_m: Vec<V>,
    p_b: Vec<V>,
    model_gains: Vec<V>,
    alpha_gain: V,
    /// θ_p per lane, with the time-varying components (shared by all lanes) overwritten.
    theta_p: Vec<V>,
    varying: Vec<(usize, GridSignal)>,
    reference_input: GridSignal,
}

/// θ_p and r at one stage time.
#[derive(Clone)]
struct StageInputs {
    theta_p: Vec<V>,
    r: f64,
}

#[inline(always)]
fn splat(v: f64) -> V {
    [v; LANES]
}

#[inline(always)]
fn lanes_of<F: Fn(&Prepared) -> f64>(lanes: &[&Prepared], f: F) -> V {
    let mut out = [0.0; LANES];
    for (l, slot) in out.iter_mut().enumerate() {
        *slot = f(lanes[l.min(lanes.len() - 1)]);
    }
    out
}

/// Σ_j a_j b_j per lane, summed in order from −0.0 like `Iterator::sum` in the scalar path.
#[inline(always)]
fn dot(a: &[V], b: &[V]) -> V {
    let mut sum = splat(-0.0);
    for (aj, bj) in a.iter().zip(b) {
        for l in 0..LANES {
            sum[l] += aj[l] * bj[l];
        }
    }
    sum
}

impl<D: Dims> Ensemble<D> {
    fn new(dims: D, lanes: &[&Prepared]) -> Self {
        let n = dims.n();
        let n_models = dims.n_models();
        let first = &lanes[0].scenario;
        let gains = |p: &Prepared, i: usize| match &p.scenario.controller {
            Controller::Indirect { gamma, .. } => *gamma,
            Controller::SecondLevel {
                adaptive, gamma, ..
            } => {
                if adaptive[i] {
                    *gamma
                } else {
                    0.0
                }
            }
            Controller::Direct { .. } | Controller::Switching { .. } => 0.0,
        };
        let alpha_gain = |p: &Prepared| match &p.scenario.controller {
            Controller::SecondLevel { alpha_gain, .. } => *alpha_gain,
            _ => 0.0,
        };
        Ensemble {
            dims,
            theta_m: (0..n)
                .map(|j| lanes_of(lanes, |p| p.scenario.reference.theta[j]))
                .collect(),
            p_b: (0..n).map(|j| lanes_of(lanes, |p| p.p_b[j])).collect(),
            model_gains: (0..n_models)
                .map(|i| lanes_of(lanes, |p| gains(p, i)))
                .collect(),
            alpha_gain: lanes_of(lanes, alpha_gain),
            theta_p: (0..n)
                .map(|j| lanes_of(lanes, |p| p.scenario.plant.theta[j].eval(0.0)))
                .collect(),
            varying: first
                .plant
                .theta
                .iter()
                .enumerate()
                .filter(|(_, s)| !s.is_constant())
                .map(|(j, s)| (j, GridSignal::new(s, first.dt)))
                .collect(),
            reference_input: GridSignal::new(&first.reference_input, first.dt),
        }
    }

    #[inline(always)]
    fn inputs(&mut self, time: GridTime, out: &mut StageInputs) {
        for (j, signal) in &mut self.varying {
            out.theta_p[*j] = splat(signal.value(time.half_steps, time.t));
        }
        out.r = self.reference_input.value(time.half_steps, time.t);
    }

    /// The bank's vector field (dynamics.rs, `Bank::derivative`) on every lane.
    #[inline(always)]
    fn derivative(&self, inputs: &StageInputs, x: &[V], dx: &mut [V]) {
        let n = self.dims.n();
        let n_models = self.dims.n_models();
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
        let theta_m = &self.theta_m[..n];
        let p_b = &self.p_b[..n];
        let theta_p = &inputs.theta_p[..n];

        let mut alpha_sum = splat(-0.0);
        for a in alpha_bar {
            for l in 0..LANES {
                alpha_sum[l] += a[l];
            }
        }
        let mut alpha_last = [0.0; LANES];
        for l in 0..LANES {
            alpha_last[l] = 1.0 - alpha_sum[l];
        }
        let alpha = |i: usize| -> V {
            if i + 1 < n_models {
                alpha_bar[i]
            } else {
                alpha_last
            }
        };

        let theta_m_x_p = dot(theta_m, x_p);
        let mut u = splat(inputs.r);
        for l in 0..LANES {
            u[l] += theta_m_x_p[l];
        }
        // θ_iᵀx_p enters u and the model's own derivative: computed once (the same value, so
        // the same result as the scalar path, which computes it twice).
        let mut theta_i_x_p = [[0.0; LANES]; MAX_MODELS];
        for i in 0..n_models {
            let a = alpha(i);
            let d = dot(&thetas[i * n..(i + 1) * n], x_p);
            theta_i_x_p[i] = d;
            for l in 0..LANES {
                u[l] -= a[l] * d[l];
            }
        }
        dx_p[..n - 1].copy_from_slice(&x_p[1..n]);
        let plant_last = dot(theta_p, x_p);
        dx_m[..n - 1].copy_from_slice(&x_m[1..n]);
        let reference_last = dot(theta_m, x_m);
        // Every lane of a component is computed into a local value and stored whole: the
        // compiler cannot tell the state from its derivative apart, and a store between the
        // loads of one component would keep it from vectorising across the lanes.
        dx_p[n - 1] = lanes!(l => plant_last[l] + u[l]);
        dx_m[n - 1] = lanes!(l => reference_last[l] + inputs.r);

        let mut weighted_error = [[0.0; LANES]; MAX_ORDER];
        for i in 0..n_models {
            let x_i = &x_models[i * n..(i + 1) * n];
            let dx_i = &mut dx_models[i * n..(i + 1) * n];
            dx_i[..n - 1].copy_from_slice(&x_i[1..n]);
            let a_part = dot(theta_m, x_i);
            let b_part = theta_i_x_p[i];
            dx_i[n - 1] = lanes!(l => a_part[l] + b_part[l] - theta_m_x_p[l] + u[l]);
            let alpha_i = alpha(i);
            let mut error_pb = splat(0.0);
            for j in 0..n {
                for l in 0..LANES {
                    let e = x_i[j][l] - x_p[j][l];
                    error_pb[l] += e * p_b[j][l];
                    weighted_error[j][l] += alpha_i[l] * e;
                }
            }
            let gains = self.model_gains[i];
            let rate: V = lanes!(l => -gains[l] * error_pb[l]);
            let dtheta_i = &mut dthetas[i * n..(i + 1) * n];
            for (dtheta_ij, x_pj) in dtheta_i.iter_mut().zip(x_p) {
                *dtheta_ij = lanes!(l => rate[l] * x_pj[l]);
            }
        }
        let x_last = &x_models[(n_models - 1) * n..n_models * n];
        for (i, dalpha_i) in dalpha_bar.iter_mut().enumerate() {
            let x_i = &x_models[i * n..(i + 1) * n];
            let mut projection = splat(0.0);
            for j in 0..n {
                for l in 0..LANES {
                    projection[l] += (x_i[j][l] - x_last[j][l]) * weighted_error[j][l];
                }
            }
            *dalpha_i = lanes!(l => -self.alpha_gain[l] * projection[l]);
        }
    }

    /// ‖e_c‖², ‖θ̂ − θ_p‖² and ‖θ_p‖² per lane at state `x` (simulate.rs, `update_metrics`).
    #[inline(always)]
    fn squared_errors(&self, inputs: &StageInputs, x: &[V]) -> (V, V, V) {
        let n = self.dims.n();
        let n_models = self.dims.n_models();
        let thetas_start = (2 + n_models) * n;
        let alpha_start = thetas_start + n_models * n;
        let alpha_bar = &x[alpha_start..alpha_start + n_models - 1];
        let mut alpha_sum = splat(-0.0);
        for a in alpha_bar {
            for l in 0..LANES {
                alpha_sum[l] += a[l];
            }
        }
        let mut alpha = [[0.0; LANES]; MAX_MODELS];
        alpha[..n_models - 1].copy_from_slice(alpha_bar);
        alpha[n_models - 1] = lanes!(l => 1.0 - alpha_sum[l]);
        let thetas = &x[thetas_start..thetas_start + n_models * n];
        let (mut tracking, mut parameter, mut theta_p_squared) =
            (splat(0.0), splat(0.0), splat(0.0));
        for j in 0..n {
            // θ̂_j = Σ_i α_i θ_ij, accumulated from 0 in model order as `observe` does.
            let mut theta_hat = splat(0.0);
            for (i, alpha_i) in alpha[..n_models].iter().enumerate() {
                let theta_ij = &thetas[i * n + j];
                theta_hat = lanes!(l => theta_hat[l] + alpha_i[l] * theta_ij[l]);
            }
            let (x_pj, x_mj, theta_pj) = (&x[j], &x[n + j], &inputs.theta_p[j]);
            tracking = lanes!(l => tracking[l] + (x_pj[l] - x_mj[l]) * (x_pj[l] - x_mj[l]));
            parameter = lanes!(l => parameter[l] + (theta_hat[l] - theta_pj[l]) * (theta_hat[l] - theta_pj[l]));
            theta_p_squared = lanes!(l => theta_p_squared[l] + theta_pj[l] * theta_pj[l]);
        }
        (tracking, parameter, theta_p_squared)
    }
}

/// The lockstep loop: RK4 on all lanes, divergence per lane, metrics per lane.
#[inline(always)]
fn run_kernel<D: Dims>(
    dims: D,
    lanes: &[&Prepared],
    cancel: &AtomicBool,
) -> Option<(Vec<LaneOutcome>, f64)> {
    let first = lanes[0];
    let scenario = &first.scenario;
    let dim = dims.state_dim();
    let h_dt = scenario.dt;
    let bound = scenario.divergence_bound;
    let mut system = Ensemble::new(dims, lanes);
    let mut x: Vec<V> = (0..dim).map(|c| lanes_of(lanes, |p| p.x0[c])).collect();
    let mut x_next = x.clone();
    let (mut k1, mut k2, mut k3, mut k4, mut stage) =
        (x.clone(), x.clone(), x.clone(), x.clone(), x.clone());
    let mut inputs_now = StageInputs {
        theta_p: system.theta_p.clone(),
        r: 0.0,
    };
    let mut inputs_next = inputs_now.clone();
    let mut inputs_mid = inputs_now.clone();
    let mut metrics = LaneMetrics::new(lanes);
    let mut alive = [true; LANES];
    let mut failures: Vec<Option<Error>> = vec![None; LANES];
    let mut steps = [0usize; LANES];

    let started = Instant::now();
    system.inputs(GridTime::step_start(0, h_dt), &mut inputs_now);
    let (tracking, parameter, theta_p_squared) = system.squared_errors(&inputs_now, &x);
    metrics.update(&alive, 0.0, &tracking, &parameter, &theta_p_squared);
    for k in 0..first.n_steps {
        if k % CANCEL_CHECK_INTERVAL == 0 && cancel.load(Ordering::Relaxed) {
            return None;
        }
        let start = GridTime::step_start(k as u64, h_dt);
        let end = GridTime::step_start(k as u64 + 1, h_dt);
        let h = end.t - start.t;
        let half = 0.5 * h;
        let midpoint = GridTime {
            t: start.t + half,
            half_steps: start.half_steps + 1,
        };
        system.derivative(&inputs_now, &x, &mut k1);
        system.inputs(midpoint, &mut inputs_mid);
        system.inputs(end, &mut inputs_next);
        axpy(&mut stage, &x, half, &k1);
        system.derivative(&inputs_mid, &stage, &mut k2);
        axpy(&mut stage, &x, half, &k2);
        system.derivative(&inputs_mid, &stage, &mut k3);
        axpy(&mut stage, &x, h, &k3);
        system.derivative(&inputs_next, &stage, &mut k4);
        let sixth = h / 6.0;
        // Per lane, the largest |component| (NaN never wins the comparison) and a NaN detector
        // (v·0 is NaN for NaN and ±inf):
        // three vector operations per component instead of per-lane boolean logic.
        let (mut largest, mut not_finite) = (splat(0.0), splat(0.0));
        // Slices of the known length, so the loop carries no bounds checks.
        let (xs, k1s, k2s, k3s, k4s) = (&x[..dim], &k1[..dim], &k2[..dim], &k3[..dim], &k4[..dim]);
        for (c, next) in x_next[..dim].iter_mut().enumerate() {
            let v: V = lanes!(l => xs[c][l] + sixth * (k1s[c][l] + 2.0 * k2s[c][l] + 2.0 * k3s[c][l] + k4s[c][l]));
            // A compare-and-select, not f64::max, whose NaN rules cost extra instructions.
            largest = lanes!(l => if v[l].abs() > largest[l] { v[l].abs() } else { largest[l] });
            not_finite = lanes!(l => not_finite[l] + v[l] * 0.0);
            *next = v;
        }
        let outside: [bool; LANES] =
            std::array::from_fn(|l| largest[l] > bound || not_finite[l].is_nan());
        let t_next = end.t;
        for l in 0..LANES {
            if alive[l] && outside[l] {
                // The same error as the scalar path, from this lane's state.
                let lane_state: Vec<f64> = x_next.iter().map(|c| c[l]).collect();
                failures[l] = Some(crate::engine::simulate::divergence_error(
                    &lane_state,
                    &first.layout,
                    bound,
                    t_next,
                ));
                alive[l] = false;
            }
            if !alive[l] {
                // A dead lane keeps its last good state (benign numbers for the others' sake).
                for c in 0..dim {
                    x_next[c][l] = x[c][l];
                }
            }
        }
        std::mem::swap(&mut x, &mut x_next);
        std::mem::swap(&mut inputs_now, &mut inputs_next);
        let (tracking, parameter, theta_p_squared) = system.squared_errors(&inputs_now, &x);
        metrics.update(&alive, t_next, &tracking, &parameter, &theta_p_squared);
        for l in 0..LANES {
            if alive[l] {
                steps[l] = k + 1;
            }
        }
    }
    let wall_time = started.elapsed().as_secs_f64();
    let outcomes = (0..lanes.len())
        .map(|l| LaneOutcome {
            metrics: metrics.finish(l, alive[l]),
            failure: failures[l].clone(),
            steps: steps[l],
        })
        .collect();
    Some((outcomes, wall_time))
}

/// [`crate::engine::metrics::MetricsAccumulator`] for every lane at once, with the same arithmetic:
/// "not yet" (`None` there) is NaN here. Lanes that are not alive keep their values.
struct LaneMetrics {
    parameter_tolerance_squared: V,
    tracking_tolerance_squared: V,
    ise: V,
    max_tracking_squared: V,
    final_tracking_squared: V,
    final_parameter_squared: V,
    previous_time: f64,
    previous_tracking_squared: V,
    last_parameter_exit: V,
    last_tracking_exit: V,
    parameter_inside: [bool; LANES],
    tracking_inside: [bool; LANES],
}

impl LaneMetrics {
    fn new(lanes: &[&Prepared]) -> Self {
        let squared = |value: f64| value * value;
        LaneMetrics {
            parameter_tolerance_squared: lanes_of(lanes, |p| {
                squared(p.scenario.parameter_tolerance)
            }),
            tracking_tolerance_squared: lanes_of(lanes, |p| squared(p.scenario.tracking_tolerance)),
            ise: splat(0.0),
            max_tracking_squared: splat(0.0),
            final_tracking_squared: splat(f64::NAN),
            final_parameter_squared: splat(f64::NAN),
            previous_time: f64::NAN,
            previous_tracking_squared: splat(f64::NAN),
            last_parameter_exit: splat(f64::NAN),
            last_tracking_exit: splat(f64::NAN),
            parameter_inside: [false; LANES],
            tracking_inside: [false; LANES],
        }
    }

    /// One step's squared errors, branch-free per lane (selects), so that it vectorises.
    #[inline(always)]
    fn update(
        &mut self,
        alive: &[bool; LANES],
        t: f64,
        tracking: &V,
        parameter: &V,
        theta_p_squared: &V,
    ) {
        let accumulate = !self.previous_time.is_nan();
        let dt = t - self.previous_time;
        let pick = |new: bool, a: f64, b: f64| if new { a } else { b };
        for l in 0..LANES {
            let live = alive[l];
            let ise = self.ise[l] + 0.5 * dt * (tracking[l] + self.previous_tracking_squared[l]);
            self.ise[l] = pick(live & accumulate, ise, self.ise[l]);
            self.previous_tracking_squared[l] =
                pick(live, tracking[l], self.previous_tracking_squared[l]);
            // Compare-and-select rather than f64::max: the same value for the finite squares of a
            // live lane, fewer instructions.
            let max = if tracking[l] > self.max_tracking_squared[l] {
                tracking[l]
            } else {
                self.max_tracking_squared[l]
            };
            self.max_tracking_squared[l] = pick(live, max, self.max_tracking_squared[l]);
            self.final_tracking_squared[l] =
                pick(live, tracking[l], self.final_tracking_squared[l]);
            self.final_parameter_squared[l] =
                pick(live, parameter[l], self.final_parameter_squared[l]);
            let theta_p_floor = if theta_p_squared[l] > 1.0 {
                theta_p_squared[l]
            } else {
                1.0
            };
            let parameter_inside =
                parameter[l] <= self.parameter_tolerance_squared[l] * theta_p_floor;
            let tracking_inside = tracking[l] <= self.tracking_tolerance_squared[l];
            self.parameter_inside[l] =
                (live & parameter_inside) | (!live & self.parameter_inside[l]);
            self.tracking_inside[l] = (live & tracking_inside) | (!live & self.tracking_inside[l]);
            self.last_parameter_exit[l] =
                pick(live & !parameter_inside, t, self.last_parameter_exit[l]);
            self.last_tracking_exit[l] =
                pick(live & !tracking_inside, t, self.last_tracking_exit[l]);
        }
        self.previous_time = t;
    }

    /// Lane `l`'s metrics; `completed` if it reached the final time.
    fn finish(&self, l: usize, completed: bool) -> Metrics {
        let convergence = |inside: bool, last_exit: f64| {
            if completed && inside {
                if last_exit.is_nan() {
                    0.0
                } else {
                    last_exit
                }
            } else {
                f64::NAN
            }
        };
        Metrics {
            ise: self.ise[l],
            max_tracking_error: self.max_tracking_squared[l].sqrt(),
            final_tracking_error: self.final_tracking_squared[l].sqrt(),
            final_parameter_error: self.final_parameter_squared[l].sqrt(),
            parameter_convergence_time: convergence(
                self.parameter_inside[l],
                self.last_parameter_exit[l],
            ),
            tracking_convergence_time: convergence(
                self.tracking_inside[l],
                self.last_tracking_exit[l],
            ),
        }
    }
}

/// `out = x + a·y` per component and lane.
#[inline(always)]
fn axpy(out: &mut [V], x: &[V], a: f64, y: &[V]) {
    for ((o, xc), yc) in out.iter_mut().zip(x).zip(y) {
        *o = lanes!(l => xc[l] + a * yc[l]);
    }
}
