//! Fixed-step integrators. What is integrated ([`System`]) is separate from how (this module)
//! and from what is saved (`simulate`).
//!
//! Time-dependent inputs are evaluated by the caller's [`System::inputs`] at the stage times
//! `t_k`, `t_k + h/2` and `t_{k+1}`; the inputs at `t_{k+1}` are handed back so that the next
//! step (and the recording at `t_{k+1}`) reuse them: two signal evaluations per RK4 step instead
//! of four. Step times are `t_k = k·dt` exactly (multiplied, never accumulated) and the step
//! taken is `h = t_{k+1} − t_k`, which `mmac.reference` does the same way. Each stage time also
//! carries its index on the half-step grid ([`GridTime`]) so that periodic inputs can be
//! advanced by recurrence (`signal::GridSignal`).

use crate::engine::arithmetic::Arithmetic;
use crate::engine::lane::Lane;

/// A stage time: `t` (s) and its index `half_steps` on the grid `t ≈ half_steps · dt/2`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridTime {
    pub t: f64,
    pub half_steps: u64,
}

impl GridTime {
    /// The start of step `k`, `t_k = k·dt`.
    #[inline]
    pub fn step_start(k: u64, dt: f64) -> Self {
        GridTime {
            t: k as f64 * dt,
            half_steps: 2 * k,
        }
    }
}

/// A vector field ẋ = f(inputs(t), x) whose inputs depend on time only.
pub trait System {
    /// The time-dependent inputs at one instant.
    type Inputs: Clone;
    /// A state component: `f64` for one run, [`crate::engine::lane::Lanes`] for runs side by side.
    type Value: Lane;
    /// Room for one state vector: an array of exactly [`System::dim`] values where the sizes
    /// are known at compile time, so that the integrator's vectors are distinct locals of a
    /// known length (the compiler keeps them apart, vectorises the updates over them and drops
    /// the bounds checks), a `Vec` otherwise.
    type State: AsRef<[Self::Value]> + AsMut<[Self::Value]> + Clone;
    /// How the integrator's updates multiply and add (`arithmetic.rs`).
    type Arithmetic: Arithmetic;
    /// Length of the state vector.
    fn dim(&self) -> usize;
    /// A state vector holding `values` (length at least [`System::dim`]; the first `dim` are
    /// taken).
    fn state(&self, values: &[Self::Value]) -> Self::State;
    /// Evaluates the inputs at `time` into `out`. Called with non-decreasing grid indices
    /// within a run.
    fn inputs(&mut self, time: GridTime, out: &mut Self::Inputs);
    /// Writes f(inputs, x) into `dx` (same length as `x`).
    fn derivative(&mut self, inputs: &Self::Inputs, x: &[Self::Value], dx: &mut [Self::Value]);
}

/// The scratch space of one integrator, allocated once per run.
#[derive(Debug, Clone)]
struct Workspace<I, X> {
    k1: X,
    k2: X,
    k3: X,
    k4: X,
    stage: X,
    midpoint_inputs: I,
}

impl<I: Clone, X: Clone> Workspace<I, X> {
    /// Buffers like `zeros` (a zero state); `inputs` is any input value of the right shape.
    fn new(zeros: X, inputs: &I) -> Self {
        Workspace {
            k1: zeros.clone(),
            k2: zeros.clone(),
            k3: zeros.clone(),
            k4: zeros.clone(),
            stage: zeros,
            midpoint_inputs: inputs.clone(),
        }
    }
}

/// The fixed-step integration scheme.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// Classical fourth-order Runge–Kutta: four derivative evaluations per step.
    Rk4,
    /// Explicit Euler (what the MATLAB literature uses, with h = 1e-3): one evaluation.
    Euler,
}

impl Method {
    /// Derivative evaluations per step.
    pub fn evaluations_per_step(self) -> usize {
        match self {
            Method::Rk4 => 4,
            Method::Euler => 1,
        }
    }

    /// |R(z)| of the method's amplification factor at z = hλ (a complex number as `(re, im)`):
    /// a linear mode λ is integrated stably when it is at most 1. RK4: R(z) = 1 + z + z²/2 +
    /// z³/6 + z⁴/24; Euler: R(z) = 1 + z.
    pub fn amplification(self, (re, im): (f64, f64)) -> f64 {
        let coefficients: &[f64] = match self {
            Method::Rk4 => &[1.0 / 24.0, 1.0 / 6.0, 0.5, 1.0, 1.0],
            Method::Euler => &[1.0, 1.0],
        };
        // Horner's rule in complex arithmetic.
        let (mut a, mut b) = (0.0, 0.0);
        for &c in coefficients {
            (a, b) = (a * re - b * im + c, a * im + b * re);
        }
        a.hypot(b)
    }
}

/// A run between two steps: the state x_k and the inputs at t_k, with room for the next step
/// and the integrator's scratch, all allocated once.
///
/// [`Stepper::advance`] computes x_{k+1} into `x_next` and leaves `x` intact, so a caller that
/// finds `x_next` diverged still has the last good state; [`Stepper::accept`] makes the step's
/// state and inputs the current ones.
pub struct Stepper<S: System> {
    method: Method,
    dt: f64,
    x: S::State,
    x_next: S::State,
    /// The inputs at t_k.
    pub inputs: S::Inputs,
    inputs_next: S::Inputs,
    work: Workspace<S::Inputs, S::State>,
}

impl<S: System> Stepper<S> {
    /// A run of `system` from `x0` at t = 0 with step `dt`; `inputs` is any input buffer of
    /// the right shape, filled here with the inputs at t = 0.
    pub fn new(
        system: &mut S,
        method: Method,
        dt: f64,
        x0: Vec<S::Value>,
        inputs: S::Inputs,
    ) -> Self {
        let mut inputs = inputs;
        system.inputs(GridTime::step_start(0, dt), &mut inputs);
        let zeros = vec![S::Value::splat(0.0); system.dim()];
        Stepper {
            method,
            dt,
            x_next: system.state(&x0),
            work: Workspace::new(system.state(&zeros), &inputs),
            inputs_next: inputs.clone(),
            inputs,
            x: system.state(&x0),
        }
    }

    /// x_k.
    #[inline(always)]
    pub fn x(&self) -> &[S::Value] {
        self.x.as_ref()
    }

    /// x_k, writable (the after-step operations).
    #[inline(always)]
    pub fn x_mut(&mut self) -> &mut [S::Value] {
        self.x.as_mut()
    }

    /// x_{k+1} after [`Stepper::advance`].
    #[inline(always)]
    pub fn x_next(&self) -> &[S::Value] {
        self.x_next.as_ref()
    }

    /// x_k and x_{k+1}, x_{k+1} writable (the ensemble kernel's dead lanes).
    #[inline(always)]
    pub fn x_and_next_mut(&mut self) -> (&[S::Value], &mut [S::Value]) {
        (self.x.as_ref(), self.x_next.as_mut())
    }

    /// Step number `k`, from `t_k = k·dt` to `t_{k+1}`: x_{k+1} into `x_next`, the inputs at
    /// `t_{k+1}` kept for [`Stepper::accept`].
    #[inline(always)]
    pub fn advance(&mut self, system: &mut S, k: u64) {
        step(
            self.method,
            system,
            &mut self.work,
            (k, self.dt),
            (&self.inputs, &mut self.inputs_next),
            (self.x.as_ref(), self.x_next.as_mut()),
        );
    }

    /// The step's state and inputs become the current ones (swapped: pointers for a `Vec`, a
    /// few vector moves for one run's array).
    #[inline(always)]
    pub fn accept(&mut self) {
        std::mem::swap(&mut self.x, &mut self.x_next);
        std::mem::swap(&mut self.inputs, &mut self.inputs_next);
    }
}

/// Step number `k` of `method`, from `t_k = k·dt` to `t_{k+1}`, with inputs `inputs_now` (at
/// `t_k`). Writes the inputs at `t_{k+1}` into `inputs_next` and the new state into `x_next`.
#[inline(always)]
fn step<S: System>(
    method: Method,
    system: &mut S,
    work: &mut Workspace<S::Inputs, S::State>,
    (k, dt): (u64, f64),
    (inputs_now, inputs_next): (&S::Inputs, &mut S::Inputs),
    (x, x_next): (&[S::Value], &mut [S::Value]),
) {
    let dim = system.dim();
    let (x, x_next) = (&x[..dim], &mut x_next[..dim]);
    let start = GridTime::step_start(k, dt);
    let end = GridTime::step_start(k + 1, dt);
    let h = end.t - start.t;
    let Workspace {
        k1,
        k2,
        k3,
        k4,
        stage,
        midpoint_inputs,
    } = work;
    let (k1, k2, k3, k4, stage) = (
        &mut k1.as_mut()[..dim],
        &mut k2.as_mut()[..dim],
        &mut k3.as_mut()[..dim],
        &mut k4.as_mut()[..dim],
        &mut stage.as_mut()[..dim],
    );
    system.derivative(inputs_now, x, k1);
    match method {
        Method::Euler => {
            system.inputs(end, inputs_next);
            let (x, k1) = (S::Value::flat(x), S::Value::flat(k1));
            for (j, next) in S::Value::flat_mut(x_next).iter_mut().enumerate() {
                *next = S::Arithmetic::mul_add(k1[j], h, x[j]);
            }
        }
        Method::Rk4 => {
            let half = 0.5 * h;
            let midpoint = GridTime {
                t: start.t + half,
                half_steps: start.half_steps + 1,
            };
            // Midpoint before end: `System::inputs` sees increasing grid indices.
            system.inputs(midpoint, midpoint_inputs);
            system.inputs(end, inputs_next);
            let axpy_into = axpy_into::<S::Value, S::Arithmetic>;
            axpy_into(stage, x, half, k1);
            system.derivative(midpoint_inputs, stage, k2);
            axpy_into(stage, x, half, k2);
            system.derivative(midpoint_inputs, stage, k3);
            axpy_into(stage, x, h, k3);
            system.derivative(inputs_next, stage, k4);
            let sixth = h / 6.0;
            let flat = S::Value::flat;
            let (x, k1, k2, k3, k4) = (flat(x), flat(k1), flat(k2), flat(k3), flat(k4));
            // 2·k is exact, so fusing only changes the last multiply-add.
            for (j, next) in S::Value::flat_mut(x_next).iter_mut().enumerate() {
                let slopes = k1[j] + k2[j] * 2.0 + k3[j] * 2.0 + k4[j];
                *next = S::Arithmetic::mul_add(slopes, sixth, x[j]);
            }
        }
    }
}

/// `out = x + a·y`, number by number (see [`Lane::flat`]).
#[inline(always)]
fn axpy_into<T: Lane, A: Arithmetic>(out: &mut [T], x: &[T], a: f64, y: &[T]) {
    for ((o, &xi), &yi) in T::flat_mut(out).iter_mut().zip(T::flat(x)).zip(T::flat(y)) {
        *o = A::mul_add(yi, a, xi);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ẋ = −x + cos t, x(0) = 1: x(t) = ½(cos t + sin t) + ½e^{−t}.
    struct Forced;

    impl System for Forced {
        type Inputs = f64;
        type Value = f64;
        type State = [f64; 1];
        type Arithmetic = crate::engine::arithmetic::Portable;
        fn dim(&self) -> usize {
            1
        }
        fn state(&self, values: &[f64]) -> [f64; 1] {
            [values[0]]
        }
        fn inputs(&mut self, time: GridTime, out: &mut f64) {
            *out = time.t.cos();
        }
        fn derivative(&mut self, forcing: &f64, x: &[f64], dx: &mut [f64]) {
            dx[0] = -x[0] + forcing;
        }
    }

    fn integrate(h_steps: usize, method: Method) -> f64 {
        let t_final = 2.0;
        let h = t_final / h_steps as f64;
        let mut system = Forced;
        let x = run_steps(method, &mut system, h_steps as u64, h, 1.0);
        let exact = 0.5 * (t_final.cos() + t_final.sin()) + 0.5 * (-t_final).exp();
        (x - exact).abs()
    }

    /// `steps` steps of a scalar system from x(0) = `x0`; returns the final state.
    fn run_steps<S: System<Inputs = f64, Value = f64>>(
        method: Method,
        system: &mut S,
        steps: u64,
        h: f64,
        x0: f64,
    ) -> f64 {
        let mut stepper = Stepper::new(system, method, h, vec![x0], 0.0);
        for k in 0..steps {
            stepper.advance(system, k);
            stepper.accept();
        }
        stepper.x()[0]
    }

    /// Records the grid indices it is asked for.
    struct IndexProbe(Vec<u64>);

    impl System for IndexProbe {
        type Inputs = f64;
        type Value = f64;
        type State = Vec<f64>;
        type Arithmetic = crate::engine::arithmetic::Portable;
        fn dim(&self) -> usize {
            1
        }
        fn state(&self, values: &[f64]) -> Vec<f64> {
            values[..1].to_vec()
        }
        fn inputs(&mut self, time: GridTime, out: &mut f64) {
            self.0.push(time.half_steps);
            *out = time.t;
        }
        fn derivative(&mut self, _: &f64, _: &[f64], dx: &mut [f64]) {
            dx[0] = 0.0;
        }
    }

    #[test]
    fn inputs_are_requested_in_increasing_grid_order() {
        // GridSignal advances sinusoids by rotation only for the next point or the one after,
        // so the integrator must ask for t_k + h/2 before t_{k+1}.
        for (method, expected) in [
            (Method::Rk4, vec![1, 2, 3, 4, 5, 6]),
            (Method::Euler, vec![2, 4, 6]),
        ] {
            let mut probe = IndexProbe(Vec::new());
            run_steps(method, &mut probe, 3, 0.1, 0.0);
            probe.0.remove(0); // the initial evaluation at t = 0
            assert_eq!(probe.0, expected, "{method:?}");
        }
    }

    #[test]
    fn rk4_is_fourth_order_with_time_dependent_inputs() {
        let ratio = integrate(20, Method::Rk4) / integrate(40, Method::Rk4);
        let order = ratio.log2();
        assert!((order - 4.0).abs() < 0.15, "observed order {order}");
    }

    #[test]
    fn euler_is_first_order() {
        let ratio = integrate(200, Method::Euler) / integrate(400, Method::Euler);
        let order = ratio.log2();
        assert!((order - 1.0).abs() < 0.05, "observed order {order}");
    }
}
