//! The algebraic second level estimator for fixed models: ᾱ from `E(t) ᾱ = −e_N(t)`.
//!
//! With fixed models and the true weights α*, `Σ α*_i e_i ≡ 0`, i.e. `E α̅* = −e_N` at every
//! instant: one well-conditioned E gives α̅* exactly, without waiting for an adaptive law. The
//! solve is a least-squares one by SVD (E is n × (N−1); for N − 1 > n the minimum-norm
//! solution, for which θ̂ is still unique), guarded by E's smallest singular value. It runs at
//! the chosen instants only (it allocates), or at every step when asked to.

use nalgebra::{DMatrix, DVector};

use crate::engine::layout::{packed_entry, packed_len, Layout};
use crate::linalg::svd::{column_norms, orthogonalise};

/// The result of one attempt at an estimate.
#[derive(Debug, Clone, PartialEq)]
pub enum Estimate {
    /// ᾱ = (α_1, …, α_{N−1}) solving E ᾱ = −e_N, with E's smallest singular value.
    Solved {
        alpha_bar: Vec<f64>,
        min_singular: f64,
    },
    /// E's smallest singular value is below the guard: no estimate.
    IllConditioned { min_singular: f64 },
}

/// Solves `E ᾱ = −e_N` at state `x` of a bank of N ≥ 2 models.
pub fn estimate(layout: &Layout, x: &[f64], min_singular: f64) -> Estimate {
    let n = layout.n;
    let n_models = layout.n_models();
    let e_matrix = DMatrix::from_fn(n, n_models - 1, |j, i| layout.e_matrix_entry(x, j, i));
    let e_last = DVector::from_fn(n, |j, _| layout.identification_error(x, n_models - 1, j));
    solve_guarded(e_matrix, -e_last, min_singular)
}

/// The two-instant form for adaptive models: from identical initial states
/// `Σ α*_i θ_i(t) = θ_p` at every t, i.e. `Φ(t) ᾱ + θ_N(t) = θ_p` with Φ's columns θ_i − θ_N,
/// so `[Φ(t1) − Φ(t2)] ᾱ = θ_N(t2) − θ_N(t1)` (the issue and some papers print the right-hand
/// side with the opposite sign). `thetas_then` are θ_1 … θ_N at t1 (N·n values), `x` the state
/// at t2.
pub fn estimate_pair(
    layout: &Layout,
    thetas_then: &[f64],
    x: &[f64],
    min_singular: f64,
) -> Estimate {
    let n = layout.n;
    let n_models = layout.n_models();
    let thetas_now = &x[layout.theta_models()];
    let last = (n_models - 1) * n;
    let phi = |thetas: &[f64], j: usize, i: usize| thetas[i * n + j] - thetas[last + j];
    let matrix = DMatrix::from_fn(n, n_models - 1, |j, i| {
        phi(thetas_then, j, i) - phi(thetas_now, j, i)
    });
    let rhs = DVector::from_fn(n, |j, _| thetas_now[last + j] - thetas_then[last + j]);
    solve_guarded(matrix, rhs, min_singular)
}

/// The input-output form: with one scalar relation `ẽ(t)ᵀᾱ* = −e_N(t)` per instant, E never
/// has full rank at one instant, so the relation is solved from its memory instead: `M ᾱ =
/// −v` with `M = ∫ e^{−σ(t−τ)} ẽẽᵀ/m² dτ` and `v = ∫ e^{−σ(t−τ)} ẽ e_N/m² dτ` (`memory`: M's
/// upper triangle row by row, then v, as [`crate::laws::forgetting`] integrates them). M is
/// symmetric positive semi-definite, so the guard is on its smallest eigenvalue: how much
/// excitation the window has seen in the least excited direction.
pub fn estimate_from_memory(memory: &[f64], unknowns: usize, min_singular: f64) -> Estimate {
    let packed = packed_len(unknowns);
    let mut matrix = DMatrix::zeros(unknowns, unknowns);
    for (index, &value) in memory[..packed].iter().enumerate() {
        if let Some((row, column)) = packed_entry(unknowns, index) {
            matrix[(row, column)] = value;
            matrix[(column, row)] = value;
        }
    }
    let rhs = DVector::from_iterator(unknowns, memory[packed..].iter().map(|v| -v));
    solve_guarded(matrix, rhs, min_singular)
}

impl Estimate {
    /// The log line of an estimate at a listed instant `t` (s): the ᾱ written, or why none
    /// was, naming the `regressor` whose singular values were checked against `guard`.
    pub fn log_line(&self, t: f64, regressor: &str, guard: f64) -> String {
        match self {
            Estimate::Solved {
                alpha_bar,
                min_singular,
            } => format!(
                "t = {t}: alpha estimated algebraically, alpha_bar = {alpha_bar:?} \
                 (smallest singular value of {regressor} {min_singular:.3e})"
            ),
            Estimate::IllConditioned { min_singular } => format!(
                "t = {t}: algebraic estimate skipped: smallest singular value of {regressor} \
                 {min_singular:.3e} < min_singular {guard:e}"
            ),
        }
    }
}

/// E (or Φ(t1) − Φ(t2)) counts as numerically singular below this condition: its smallest
/// singular value must exceed this fraction of its largest, besides the absolute guard.
pub const MIN_RELATIVE_SINGULAR: f64 = 1e-12;

/// Least squares `matrix · ᾱ = rhs` (minimum norm) by one-sided Jacobi SVD, refused when the
/// smallest of the min(rows, columns) singular values is below `min_singular` or below
/// [`MIN_RELATIVE_SINGULAR`] times the largest.
fn solve_guarded(matrix: DMatrix<f64>, rhs: DVector<f64>, min_singular: f64) -> Estimate {
    let (length, count) = matrix.shape();
    let mut columns = matrix.as_slice().to_vec(); // nalgebra stores column-major
    let mut basis: Vec<f64> = (0..count * count)
        .map(|k| f64::from(k % (count + 1) == 0))
        .collect();
    orthogonalise(&mut columns, Some(&mut basis), count, length);
    let mut singular: Vec<f64> = column_norms(&columns, length).collect();
    let largest = singular.iter().copied().fold(0.0, f64::max);
    // For a wide matrix the extra columns collapse to (numerically) zero: the smallest
    // singular value is the min(rows, columns)-th largest.
    let mut sorted = singular.clone();
    sorted.sort_by(|a, b| b.total_cmp(a));
    let smallest = if singular.iter().any(|v| v.is_nan()) {
        f64::NAN
    } else {
        sorted[length.min(count) - 1]
    };
    if smallest.is_nan() || smallest < min_singular || smallest < MIN_RELATIVE_SINGULAR * largest {
        return Estimate::IllConditioned {
            min_singular: smallest,
        };
    }
    // ᾱ = V Σ⁺ Uᵀ rhs with U Σ = the rotated columns: sum over the kept singular values of
    // V_i (w_iᵀ rhs) / σ_i².
    let cutoff = 0.5 * smallest;
    let mut alpha_bar = vec![0.0; count];
    for (i, sigma) in singular.iter_mut().enumerate() {
        if *sigma <= cutoff {
            continue;
        }
        let column = &columns[i * length..(i + 1) * length];
        let coefficient = column
            .iter()
            .zip(rhs.iter())
            .map(|(w, b)| w * b)
            .sum::<f64>()
            / (*sigma * *sigma);
        for (a, v) in alpha_bar.iter_mut().zip(&basis[i * count..(i + 1) * count]) {
            *a += coefficient * v;
        }
    }
    Estimate::Solved {
        alpha_bar,
        min_singular: smallest,
    }
}

/// When the algebraic estimator runs: the pending instants of `at` and/or every step.
#[derive(Debug, Clone)]
pub struct Schedule {
    at: Vec<f64>,
    next: usize,
    every_step: bool,
    pub min_singular: f64,
    /// Δ of the two-instant form: the first instant of each pair is `at[i] − Δ`.
    pub pair_spacing: Option<f64>,
    /// θ_1 … θ_N at `at[i] − Δ`, once reached.
    snapshots: Vec<Option<Vec<f64>>>,
    next_snapshot: usize,
    /// Steps (with `every_step`) at which E was ill-conditioned.
    pub skipped_steps: usize,
    /// Steps (with `every_step`) with a new estimate.
    pub estimated_steps: usize,
}

/// Why an estimate is attempted at a step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Due {
    /// One or more listed instants were reached, the last of them `at[index]` (reported in
    /// the log).
    Instant { index: usize },
    /// `every_step` (counted, summarised in the log at the end).
    EveryStep,
}

impl Schedule {
    pub fn new(
        at: Vec<f64>,
        every_step: bool,
        min_singular: f64,
        pair_spacing: Option<f64>,
    ) -> Self {
        Schedule {
            snapshots: vec![None; at.len()],
            next_snapshot: 0,
            pair_spacing,
            at,
            next: 0,
            every_step,
            min_singular,
            skipped_steps: 0,
            estimated_steps: 0,
        }
    }

    /// For the two-instant form: keeps the model parameters `thetas` (θ_1 … θ_N) at step time
    /// `t` for every pair whose first instant `at[i] − Δ` has been reached.
    pub fn take_snapshots(&mut self, t: f64, h: f64, thetas: &[f64]) {
        let Some(spacing) = self.pair_spacing else {
            return;
        };
        while self.next_snapshot < self.at.len()
            && t + 1e-9 * h >= self.at[self.next_snapshot] - spacing
        {
            self.snapshots[self.next_snapshot] = Some(thetas.to_vec());
            self.next_snapshot += 1;
        }
    }

    /// The parameters kept for pair `index`.
    pub fn snapshot(&self, index: usize) -> Option<&[f64]> {
        self.snapshots.get(index)?.as_deref()
    }

    /// A line for the log on the every-step estimates, if there were any to make, naming the
    /// `regressor` whose singular values are guarded ("E", or "M" for the input-output form).
    pub fn summary(&self, regressor: &str) -> Option<String> {
        self.every_step.then(|| {
            format!(
                "every_step: alpha estimated algebraically at {} steps, skipped at {} \
                 (smallest singular value of {regressor} below min_singular {:e})",
                self.estimated_steps, self.skipped_steps, self.min_singular
            )
        })
    }

    /// Counts an every-step estimate (solved or skipped); the log summarises them at the end.
    pub fn count(&mut self, estimate: &Estimate) {
        match estimate {
            Estimate::Solved { .. } => self.estimated_steps += 1,
            Estimate::IllConditioned { .. } => self.skipped_steps += 1,
        }
    }

    /// Whether an estimate is due at step time `t` (s) of a run with step `h`: a listed
    /// instant is taken at the first step time at or after it (up to rounding of k·h).
    pub fn due(&mut self, t: f64, h: f64) -> Option<Due> {
        let mut reached = false;
        while self.next < self.at.len() && t + 1e-9 * h >= self.at[self.next] {
            self.next += 1;
            reached = true;
        }
        if reached {
            Some(Due::Instant {
                index: self.next - 1,
            })
        } else if self.every_step {
            Some(Due::EveryStep)
        } else {
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::layout::ControllerKind;

    #[test]
    fn recovers_known_weights_and_guards_singular_e() {
        // n = 2, N = 3 with e_1 = (1, 0), e_2 = (0, 1), e_3 = −(α_1 e_1 + α_2 e_2)/α_3 for
        // α = (0.2, 0.3, 0.5), so that Σ α_i e_i = 0.
        let layout = Layout::new(2, ControllerKind::Bank { n_models: 3 });
        let mut x = vec![0.0; layout.dim()];
        let x_p = [0.5, -1.0];
        x[layout.x_p()].copy_from_slice(&x_p);
        let e3 = [-0.2 / 0.5, -0.3 / 0.5];
        let set = |x: &mut Vec<f64>, i: usize, e: [f64; 2]| {
            let range = layout.x_model(i);
            x[range].copy_from_slice(&[x_p[0] + e[0], x_p[1] + e[1]]);
        };
        set(&mut x, 0, [1.0, 0.0]);
        set(&mut x, 1, [0.0, 1.0]);
        set(&mut x, 2, e3);
        match estimate(&layout, &x, 1e-8) {
            Estimate::Solved { alpha_bar, .. } => {
                assert!((alpha_bar[0] - 0.2).abs() < 1e-14 && (alpha_bar[1] - 0.3).abs() < 1e-14);
            }
            other => panic!("unexpected {other:?}"),
        }
        // All errors equal: E = 0.
        set(&mut x, 0, e3);
        set(&mut x, 1, e3);
        assert!(matches!(
            estimate(&layout, &x, 1e-8),
            Estimate::IllConditioned { .. }
        ));
    }

    #[test]
    fn ill_conditioned_but_regular_e_is_solved_accurately() {
        // A 2 × 2 E of condition number ~4e8 (from the paper's open-loop unstable plant at
        // t = 10 s) whose exact solution is (1/3, 1/3): nalgebra's SVD returned (0.23, 0.53).
        let e = DMatrix::from_row_slice(2, 2, &[1.0, 1.0 + 5e-9, 1.0e3, 1.0e3 * (1.0 - 2e-9)]);
        let alpha = DVector::from_column_slice(&[1.0 / 3.0, 1.0 / 3.0]);
        let rhs = &e * &alpha;
        match solve_guarded(e.clone(), rhs, 1e-12) {
            Estimate::Solved { alpha_bar, .. } => {
                let exact = e.clone().lu().solve(&(&e * &alpha)).unwrap();
                for k in 0..2 {
                    assert!(
                        (alpha_bar[k] - exact[k]).abs() < 1e-6,
                        "{alpha_bar:?} vs {exact:?}"
                    );
                }
            }
            other => panic!("unexpected {other:?}"),
        }
    }

    #[test]
    fn wide_e_gets_the_minimum_norm_solution() {
        // E = [1 1] (n = 1, N − 1 = 2): the minimum-norm solution of a + b = 2 is (1, 1).
        let e = DMatrix::from_row_slice(1, 2, &[1.0, 1.0]);
        match solve_guarded(e, DVector::from_column_slice(&[2.0]), 1e-8) {
            Estimate::Solved {
                alpha_bar,
                min_singular,
            } => {
                assert!((alpha_bar[0] - 1.0).abs() < 1e-15 && (alpha_bar[1] - 1.0).abs() < 1e-15);
                assert!((min_singular - 2f64.sqrt()).abs() < 1e-15);
            }
            other => panic!("unexpected {other:?}"),
        }
    }

    #[test]
    fn schedule_takes_each_instant_once_at_the_first_step_at_or_after_it() {
        let mut schedule = Schedule::new(vec![0.0, 0.5, 0.5005, 1.0], false, 1e-8, None);
        let h = 1e-3;
        let due: Vec<usize> = (0..=1500)
            .filter(|&k| schedule.due(k as f64 * h, h).is_some())
            .collect();
        // 0.5 and 0.5005 fall into steps 500 and 501; 1.0 is step 1000 (k·h rounding aside).
        assert_eq!(due, vec![0, 500, 501, 1000]);
    }
}
