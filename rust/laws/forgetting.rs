//! The second level α law with memory (the "forgetting factor" estimator).
//!
//! ```text
//! Ṁ = −σ M + EᵀE,   v̇ = −σ v + Eᵀe_N,   M(0) = 0, v(0) = 0,
//! ᾱ̇ = −γ_α (M ᾱ + v),
//! ```
//!
//! so `M(t) = ∫ e^(−σ(t−τ)) EᵀE dτ` and `v(t) = ∫ e^(−σ(t−τ)) Eᵀe_N dτ`. With `Eᾱ* = −e_N`
//! (the plant in the models' hull), `M ᾱ* = −v`: ᾱ* is an equilibrium, and
//! `ᾱ̇ = −γ_α M (ᾱ − ᾱ*)` keeps pulling ᾱ to it as long as M remembers an excitation, also
//! after E itself has died out — where the differential law `ᾱ̇ = −γ_α Eᵀ(Eᾱ + e_N)` stops.
//!
//! M is symmetric and stored as its upper triangle row by row ((N−1)N/2 values, see
//! `layout.rs`), followed by v (N−1). Columns of E are `e_i − e_N = x_i − x_N`, and
//! `e_N = x_N − x̃_p` with x̃_p the measured plant state (x_p + ν under noise).

use crate::engine::lane::Lane;
use crate::engine::layout::packed_len;

/// The memory's derivative (into `dmemory`, M packed then v) and ᾱ̇ (into `dalpha_bar`) for
/// `n_models` models whose regressor E has `rows` rows: `column(i, j)` is E's entry (j, i),
/// `last_error(j)` is e_N's entry j. `memory` is (N−1)N/2 + N − 1, `alpha_bar` N − 1.
///
/// State feedback passes E = [x_i − x_N] (n rows) and e_N = x_N − x̃_p; output feedback one
/// row, ẽ_i / m and e_N / m, so that the products carry the normalization 1/m².
#[inline(always)]
pub fn derivative<T: Lane>(
    (rows, n_models): (usize, usize),
    (sigma, alpha_gain): (T, T),
    (column, last_error): (impl Fn(usize, usize) -> T, impl Fn(usize) -> T),
    (alpha_bar, memory): (&[T], &[T]),
    dalpha_bar: &mut [T],
    dmemory: &mut [T],
) {
    let unknowns = n_models - 1;
    let (m_packed, v) = memory.split_at(packed_len(unknowns));
    let (dm_packed, dv) = dmemory.split_at_mut(packed_len(unknowns));
    // ᾱ̇_i accumulates v_i + Σ_k M_ik ᾱ_k, k ascending (row i's entries left of the diagonal
    // come from the rows above it).
    dalpha_bar[..unknowns].copy_from_slice(&v[..unknowns]);
    let mut packed = 0;
    for i in 0..unknowns {
        for k in i..unknowns {
            let mut gram = T::splat(0.0);
            for j in 0..rows {
                gram += column(i, j) * column(k, j);
            }
            let m_ik = m_packed[packed];
            dm_packed[packed] = -sigma * m_ik + gram;
            dalpha_bar[i] += m_ik * alpha_bar[k];
            if k != i {
                dalpha_bar[k] += m_ik * alpha_bar[i];
            }
            packed += 1;
        }
        let mut correlation = T::splat(0.0);
        for j in 0..rows {
            correlation += column(i, j) * last_error(j);
        }
        dv[i] = -sigma * v[i] + correlation;
    }
    for rate in &mut dalpha_bar[..unknowns] {
        *rate = -alpha_gain * *rate;
    }
}

/// [`derivative`] for a state-feedback bank: E = [x_i − x_N] over the models' states
/// `x_models` (N·n) and e_N = x_N − `measured` (n).
#[inline(always)]
pub fn state_feedback_derivative<T: Lane>(
    (n, n_models): (usize, usize),
    gains: (T, T),
    (x_models, measured): (&[T], &[T]),
    state: (&[T], &[T]),
    dalpha_bar: &mut [T],
    dmemory: &mut [T],
) {
    let x_last = &x_models[(n_models - 1) * n..n_models * n];
    let column = |i: usize, j: usize| x_models[i * n + j] - x_last[j];
    let last_error = |j: usize| x_last[j] - measured[j];
    derivative(
        (n, n_models),
        gains,
        (column, last_error),
        state,
        dalpha_bar,
        dmemory,
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The law at a state where E ᾱ* = −e_N: ᾱ* with M ᾱ* = −v is at rest, and the memory
    /// moves as −σM + EᵀE, −σv + Eᵀe_N.
    #[test]
    fn true_weights_are_an_equilibrium() {
        let (n, n_models) = (2, 3);
        // x_p = 0, x_1, x_2, x_3 with e_3 = x_3 = −(α*_1 (x_1 − x_3) + α*_2 (x_2 − x_3)).
        let alpha_star = [0.3, 0.5];
        let (x1, x2) = ([1.0, -2.0], [0.5, 3.0]);
        // Solve x_3 (1 − α*_1 − α*_2) = −(α*_1 x_1 + α*_2 x_2).
        let x3: Vec<f64> = (0..2)
            .map(|j| -(alpha_star[0] * x1[j] + alpha_star[1] * x2[j]) / (1.0 - 0.8))
            .collect();
        let x_models = [x1[0], x1[1], x2[0], x2[1], x3[0], x3[1]];
        let measured = [0.0, 0.0];
        let columns: Vec<[f64; 2]> = [x1, x2]
            .iter()
            .map(|x| [x[0] - x3[0], x[1] - x3[1]])
            .collect();
        let gram =
            |i: usize, k: usize| columns[i][0] * columns[k][0] + columns[i][1] * columns[k][1];
        // A memory M = EᵀE, v = Eᵀ e_N = −M ᾱ*.
        let m = [gram(0, 0), gram(0, 1), gram(1, 1)];
        let v = [
            -(m[0] * alpha_star[0] + m[1] * alpha_star[1]),
            -(m[1] * alpha_star[0] + m[2] * alpha_star[1]),
        ];
        let memory = [m[0], m[1], m[2], v[0], v[1]];
        let (mut dalpha, mut dmemory) = ([0.0; 2], [0.0; 5]);
        state_feedback_derivative(
            (n, n_models),
            (0.5, 2.0),
            (&x_models, &measured),
            (&alpha_star, &memory),
            &mut dalpha,
            &mut dmemory,
        );
        assert!(dalpha.iter().all(|d| d.abs() < 1e-12), "{dalpha:?}");
        for (packed, (i, k)) in [(0, 0), (0, 1), (1, 1)].into_iter().enumerate() {
            assert!((dmemory[packed] - (-0.5 * m[packed] + gram(i, k))).abs() < 1e-12);
        }
        for i in 0..2 {
            let e_n = columns[i][0] * x3[0] + columns[i][1] * x3[1];
            assert!((dmemory[3 + i] - (-0.5 * v[i] + e_n)).abs() < 1e-12);
        }
        // Away from ᾱ*: ᾱ̇ = −γ_α M (ᾱ − ᾱ*).
        let alpha = [0.0, 0.0];
        state_feedback_derivative(
            (n, n_models),
            (0.5, 2.0),
            (&x_models, &measured),
            (&alpha, &memory),
            &mut dalpha,
            &mut dmemory,
        );
        let expected = [
            2.0 * (m[0] * alpha_star[0] + m[1] * alpha_star[1]),
            2.0 * (m[1] * alpha_star[0] + m[2] * alpha_star[1]),
        ];
        for i in 0..2 {
            assert!(
                (dalpha[i] - expected[i]).abs() < 1e-12,
                "{dalpha:?} {expected:?}"
            );
        }
    }
}
