//! How well the models' errors excite the second level law.
//!
//! The α error obeys `d(α̃)/dt = −γ_α EᵀE α̃`, so its convergence speed is governed by the
//! spectrum of EᵀE, that is by the singular values of `E = [e_1 − e_N, …, e_{N−1} − e_N]`
//! (shape n × (N−1)). [`ExcitationMeter`] computes the smallest of them at record times by a
//! one-sided Jacobi SVD in a buffer allocated once per run: accurate for small singular values
//! (no Gram matrix, whose rounding would swamp them) and free of allocation in the loop. It
//! costs about 0.1 µs per record at (n, N) = (2, 3) and a few tenths of a µs at (4, 5) (the
//! sweeps run to ε orthogonality, which small singular values need; a
//! warm start from the previous record's rotations saved only ~20% and was not kept), so long
//! recorded runs should record every 10th step or less often; sweeps record nothing.

use crate::engine::layout::Layout;
use crate::linalg::svd::{column_norms, min_propagating_nan, orthogonalise};

/// Computes the smallest singular value of E for one bank, reusing its scratch buffer.
#[derive(Debug, Clone, Default)]
pub struct ExcitationMeter {
    /// The columns being orthogonalised, column-major.
    columns: Vec<f64>,
}

impl ExcitationMeter {
    /// The smallest of the min(n, N−1) singular values of E at state `x` of a bank with
    /// N ≥ 2 models (`None` for direct MRAC and single-model banks). E is formed as `e_i − e_N`
    /// with `e_i = x_i − x_p`, the paper's definition, as `mmac.reference` does.
    pub fn e_matrix_min_singular(&mut self, layout: &Layout, x: &[f64]) -> Option<f64> {
        let n = layout.n;
        let n_models = layout.n_models();
        if n_models < 2 {
            return None;
        }
        let entry = |j: usize, i: usize| layout.e_matrix_entry(x, j, i);
        // Orthogonalise the shorter side: columns of E if N − 1 ≤ n, else columns of Eᵀ.
        let (count, length) = if n_models - 1 <= n {
            (n_models - 1, n)
        } else {
            (n, n_models - 1)
        };
        self.columns.clear();
        for c in 0..count {
            for r in 0..length {
                let value = if n_models - 1 <= n {
                    entry(r, c)
                } else {
                    entry(c, r)
                };
                self.columns.push(value);
            }
        }
        orthogonalise(&mut self.columns, None, count, length);
        Some(min_propagating_nan(column_norms(&self.columns, length)))
    }
}

/// Accumulates the excitation Gram matrix `∫ EᵀE dt` (shape (N−1) × (N−1), row-major) by the
/// trapezoidal rule over the step times; its smallest eigenvalue ranks candidate placements
/// of the models (how strongly a pilot run excites every direction of the α error).
#[derive(Debug, Clone)]
pub struct ExcitationGram {
    size: usize,
    integral: Vec<f64>,
    current: Vec<f64>,
    previous: Vec<f64>,
    previous_time: Option<f64>,
}

impl ExcitationGram {
    /// A zero integral for a bank of `layout`, or `None` if it has fewer than two models.
    pub fn new(layout: &Layout) -> Option<Self> {
        let size = layout.n_models().checked_sub(1).filter(|&m| m > 0)?;
        Some(ExcitationGram {
            size,
            integral: vec![0.0; size * size],
            current: vec![0.0; size * size],
            previous: vec![0.0; size * size],
            previous_time: None,
        })
    }

    /// Adds the trapezoid from the previous step time to `t` for the state `x` at `t`.
    pub fn accumulate(&mut self, layout: &Layout, x: &[f64], t: f64) {
        let m = self.size;
        for a in 0..m {
            for b in a..m {
                let value: f64 = (0..layout.n)
                    .map(|j| layout.e_matrix_entry(x, j, a) * layout.e_matrix_entry(x, j, b))
                    .sum();
                self.current[a * m + b] = value;
                self.current[b * m + a] = value;
            }
        }
        if let Some(t_previous) = self.previous_time {
            let half_step = 0.5 * (t - t_previous);
            for (total, (now, before)) in self
                .integral
                .iter_mut()
                .zip(self.current.iter().zip(&self.previous))
            {
                *total += half_step * (now + before);
            }
        }
        std::mem::swap(&mut self.current, &mut self.previous);
        self.previous_time = Some(t);
    }

    /// `∫ EᵀE dt`, row-major (N−1) × (N−1).
    pub fn into_integral(self) -> Vec<f64> {
        self.integral
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::layout::ControllerKind;
    use nalgebra::DMatrix;

    #[test]
    fn smallest_singular_value_of_a_known_e_matrix() {
        // n = 2, N = 3: x_p = (1, 2), x_1 = x_p + (3, 0), x_2 = x_p + (0, 4), x_3 = x_p, so
        // E = diag(3, 4) and its smallest singular value is 3.
        let layout = Layout::new(2, ControllerKind::Bank { n_models: 3 });
        let mut x = vec![0.0; layout.dim()];
        x[layout.x_p()].copy_from_slice(&[1.0, 2.0]);
        x[layout.x_model(0)].copy_from_slice(&[4.0, 2.0]);
        x[layout.x_model(1)].copy_from_slice(&[1.0, 6.0]);
        x[layout.x_model(2)].copy_from_slice(&[1.0, 2.0]);
        let sigma = ExcitationMeter::default()
            .e_matrix_min_singular(&layout, &x)
            .unwrap();
        assert!((sigma - 3.0).abs() < 1e-14, "{sigma}");
    }

    #[test]
    fn identical_models_give_zero_and_single_models_none() {
        let mut meter = ExcitationMeter::default();
        let layout = Layout::new(3, ControllerKind::Bank { n_models: 5 });
        let x = vec![1.0; layout.dim()];
        assert_eq!(meter.e_matrix_min_singular(&layout, &x), Some(0.0));
        let single = Layout::new(3, ControllerKind::Bank { n_models: 1 });
        assert_eq!(
            meter.e_matrix_min_singular(&single, &vec![0.0; single.dim()]),
            None
        );
        let direct = Layout::new(3, ControllerKind::Direct);
        assert_eq!(
            meter.e_matrix_min_singular(&direct, &vec![0.0; direct.dim()]),
            None
        );
    }

    #[test]
    fn jacobi_agrees_with_a_full_svd_on_tall_wide_and_nearly_singular_matrices() {
        let mut meter = ExcitationMeter::default();
        let mut seed = 12345_u64;
        let mut next = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for (n, n_models) in [(2, 3), (4, 5), (3, 7), (6, 3), (5, 6), (1, 4)] {
            for scale_of_last_direction in [1.0, 1e-6, 1e-12] {
                let layout = Layout::new(n, ControllerKind::Bank { n_models });
                let mut x: Vec<f64> = (0..layout.dim()).map(|_| next()).collect();
                // Shrink the last model's offset along one direction to make E nearly singular.
                let last = layout.x_model(n_models - 1);
                for j in 0..n {
                    let p = x[j];
                    x[last.start + j] = p + scale_of_last_direction * (x[last.start + j] - p);
                }
                let e = DMatrix::from_fn(n, n_models - 1, |j, i| {
                    (x[layout.x_model(i).start + j] - x[j]) - (x[last.start + j] - x[j])
                });
                let reference = e.singular_values().min();
                let sigma = meter.e_matrix_min_singular(&layout, &x).unwrap();
                let scale = e.norm();
                assert!(
                    (sigma - reference).abs() <= 1e-13 * scale,
                    "(n, N) = ({n}, {n_models}): {sigma:e} vs {reference:e}"
                );
            }
        }
    }
}
