//! Fixed-step integrators. What is integrated ([`System`]) is separate from how (this module)
//! and from what is saved (`simulate`).
//!
//! Time-dependent inputs are evaluated by the caller's [`System::inputs`] at the stage times
//! `t_k`, `t_k + h/2` and `t_{k+1}`; the inputs at `t_{k+1}` are handed back so that the next
//! step (and the recording at `t_{k+1}`) reuse them: two signal evaluations per RK4 step instead
//! of four. Step times are `t_k = k·h` exactly (multiplied, never accumulated), which
//! `mmac.reference` does the same way.

/// A vector field ẋ = f(inputs(t), x) whose inputs depend on time only.
pub trait System {
    /// The time-dependent inputs at one instant.
    type Inputs: Clone;
    /// Length of the state vector.
    fn dim(&self) -> usize;
    /// Evaluates the inputs at time `t` into `out`.
    fn inputs(&self, t: f64, out: &mut Self::Inputs);
    /// Writes f(inputs, x) into `dx` (same length as `x`).
    fn derivative(&mut self, inputs: &Self::Inputs, x: &[f64], dx: &mut [f64]);
}

/// The scratch space of one integrator, allocated once per run.
#[derive(Debug, Clone)]
pub struct Workspace<I> {
    k1: Vec<f64>,
    k2: Vec<f64>,
    k3: Vec<f64>,
    k4: Vec<f64>,
    stage: Vec<f64>,
    midpoint_inputs: I,
}

impl<I: Clone> Workspace<I> {
    /// Buffers for a state of length `dim`; `inputs` is any input value of the right shape.
    pub fn new(dim: usize, inputs: &I) -> Self {
        Workspace {
            k1: vec![0.0; dim],
            k2: vec![0.0; dim],
            k3: vec![0.0; dim],
            k4: vec![0.0; dim],
            stage: vec![0.0; dim],
            midpoint_inputs: inputs.clone(),
        }
    }
}

/// One classical RK4 step from `(t, x)` with inputs `inputs_now` (at `t`); writes the inputs at
/// `t_next = t + h` into `inputs_next` and the new state into `x_next`, leaving `x` intact (so a
/// caller that finds `x_next` diverged still has the last good state). Four derivative
/// evaluations.
#[inline]
pub fn rk4_step<S: System>(
    system: &mut S,
    work: &mut Workspace<S::Inputs>,
    t: f64,
    t_next: f64,
    inputs_now: &S::Inputs,
    inputs_next: &mut S::Inputs,
    x: &[f64],
    x_next: &mut [f64],
) {
    let dim = system.dim();
    let (x, x_next) = (&x[..dim], &mut x_next[..dim]);
    let h = t_next - t;
    let half = 0.5 * h;
    system.inputs(t + half, &mut work.midpoint_inputs);
    system.inputs(t_next, inputs_next);

    system.derivative(inputs_now, x, &mut work.k1[..dim]);
    axpy_into(&mut work.stage[..dim], x, half, &work.k1[..dim]);
    system.derivative(&work.midpoint_inputs, &work.stage[..dim], &mut work.k2[..dim]);
    axpy_into(&mut work.stage[..dim], x, half, &work.k2[..dim]);
    system.derivative(&work.midpoint_inputs, &work.stage[..dim], &mut work.k3[..dim]);
    axpy_into(&mut work.stage[..dim], x, h, &work.k3[..dim]);
    system.derivative(inputs_next, &work.stage[..dim], &mut work.k4[..dim]);

    let sixth = h / 6.0;
    let (k1, k2, k3, k4) = (&work.k1[..dim], &work.k2[..dim], &work.k3[..dim], &work.k4[..dim]);
    for j in 0..dim {
        x_next[j] = x[j] + sixth * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
    }
}

/// One explicit Euler step (same contract as [`rk4_step`]); one derivative evaluation.
#[inline]
pub fn euler_step<S: System>(
    system: &mut S,
    work: &mut Workspace<S::Inputs>,
    t: f64,
    t_next: f64,
    inputs_now: &S::Inputs,
    inputs_next: &mut S::Inputs,
    x: &[f64],
    x_next: &mut [f64],
) {
    let dim = system.dim();
    let (x, x_next) = (&x[..dim], &mut x_next[..dim]);
    let h = t_next - t;
    system.inputs(t_next, inputs_next);
    system.derivative(inputs_now, x, &mut work.k1);
    for ((value, start), slope) in x_next.iter_mut().zip(x).zip(&work.k1) {
        *value = start + h * slope;
    }
}

/// `out = x + a·y`.
#[inline(always)]
fn axpy_into(out: &mut [f64], x: &[f64], a: f64, y: &[f64]) {
    for ((o, xi), yi) in out.iter_mut().zip(x).zip(y) {
        *o = xi + a * yi;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ẋ = −x + cos t, x(0) = 1: x(t) = ½(cos t + sin t) + ½e^{−t}.
    struct Forced;

    impl System for Forced {
        type Inputs = f64;
        fn dim(&self) -> usize {
            1
        }
        fn inputs(&self, t: f64, out: &mut f64) {
            *out = t.cos();
        }
        fn derivative(&mut self, forcing: &f64, x: &[f64], dx: &mut [f64]) {
            dx[0] = -x[0] + forcing;
        }
    }

    fn integrate(h_steps: usize, rk4: bool) -> f64 {
        let t_final = 2.0;
        let h = t_final / h_steps as f64;
        let mut system = Forced;
        let mut work = Workspace::new(1, &0.0);
        let mut x = [1.0];
        let mut x_next = [0.0];
        let mut now = 1.0;
        let mut next = 0.0;
        for k in 0..h_steps {
            let (t, t_next) = (k as f64 * h, (k + 1) as f64 * h);
            if rk4 {
                rk4_step(&mut system, &mut work, t, t_next, &now, &mut next, &x, &mut x_next);
            } else {
                euler_step(&mut system, &mut work, t, t_next, &now, &mut next, &x, &mut x_next);
            }
            std::mem::swap(&mut now, &mut next);
            std::mem::swap(&mut x, &mut x_next);
        }
        let exact = 0.5 * (t_final.cos() + t_final.sin()) + 0.5 * (-t_final).exp();
        (x[0] - exact).abs()
    }

    #[test]
    fn rk4_is_fourth_order_with_time_dependent_inputs() {
        let ratio = integrate(20, true) / integrate(40, true);
        let order = ratio.log2();
        assert!((order - 4.0).abs() < 0.15, "observed order {order}");
    }

    #[test]
    fn euler_is_first_order() {
        let ratio = integrate(200, false) / integrate(400, false);
        let order = ratio.log2();
        assert!((order - 1.0).abs() < 0.05, "observed order {order}");
    }
}
