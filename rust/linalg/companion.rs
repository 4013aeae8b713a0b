//! Companion-form matrices, the Hurwitz test and the Lyapunov equation.
//!
//! Convention (see `docs/conventions.md`): the parameter vector θ ∈ ℝⁿ is the **last row** of the
//! companion matrix,
//!
//! ```text
//!       ⎡ 0   1   0  …  0  ⎤
//!   A = ⎢ 0   0   1  …  0  ⎥      ẋ = A x + eₙ u,
//!       ⎢ …                ⎥
//!       ⎣ θ₁  θ₂  θ₃ …  θₙ ⎦
//! ```
//!
//! so the characteristic polynomial is sⁿ − θₙ sⁿ⁻¹ − … − θ₂ s − θ₁.

use nalgebra::{DMatrix, DVector};

use crate::error::{Error, Result};

/// The n×n companion matrix whose last row is `theta`.
pub fn companion_matrix(theta: &[f64]) -> DMatrix<f64> {
    let n = theta.len();
    let mut a = DMatrix::zeros(n, n);
    for row in 0..n.saturating_sub(1) {
        a[(row, row + 1)] = 1.0;
    }
    for (col, &value) in theta.iter().enumerate() {
        a[(n - 1, col)] = value;
    }
    a
}

/// `A x` for the companion matrix with last row `theta`, without forming A: a shift of `x` plus
/// θᵀx in the last component. Writes into `out` (length n).
#[inline(always)]
pub fn companion_apply(theta: &[f64], x: &[f64], out: &mut [f64]) {
    let n = theta.len();
    out[..n - 1].copy_from_slice(&x[1..n]);
    out[n - 1] = dot(theta, x);
}

/// Plain dot product (the vectors here are tiny; no BLAS).
#[inline(always)]
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Whether the companion matrix with last row `theta` is Hurwitz (all eigenvalues in the open
/// left half plane), decided exactly on the characteristic polynomial by the Routh array.
pub fn is_hurwitz(theta: &[f64]) -> bool {
    // Coefficients of sⁿ + a₁sⁿ⁻¹ + … + aₙ, highest power first: a_k = −θ_{n−k+1}.
    let n = theta.len();
    let mut coefficients = Vec::with_capacity(n + 1);
    coefficients.push(1.0);
    coefficients.extend(theta.iter().rev().map(|t| -t));
    routh_stable(&coefficients)
}

/// Routh–Hurwitz test for a real polynomial with positive leading coefficient, highest power
/// first. Every first-column entry must be strictly positive.
pub(crate) fn routh_stable(coefficients: &[f64]) -> bool {
    if coefficients.iter().any(|c| !c.is_finite() || *c <= 0.0) {
        // A necessary condition: all coefficients of a Hurwitz polynomial share the sign.
        return false;
    }
    let mut upper: Vec<f64> = coefficients.iter().step_by(2).copied().collect();
    let mut lower: Vec<f64> = coefficients.iter().skip(1).step_by(2).copied().collect();
    while !lower.is_empty() {
        if lower[0] <= 0.0 {
            return false;
        }
        let next: Vec<f64> = (0..upper.len() - 1)
            .map(|j| {
                let below = lower.get(j + 1).copied().unwrap_or(0.0);
                upper[j + 1] - upper[0] / lower[0] * below
            })
            .collect();
        upper = lower;
        lower = next;
    }
    upper[0] > 0.0
}

/// Solves the Lyapunov equation AᵀP + PA = −Q for a Hurwitz A by the Kronecker form
/// (I⊗Aᵀ + Aᵀ⊗I) vec P = −vec Q, then symmetrises. O(n⁶), meant for the small orders of
/// companion-form plants (n ≲ 10).
pub fn solve_lyapunov(a: &DMatrix<f64>, q: &DMatrix<f64>) -> Result<DMatrix<f64>> {
    let n = a.nrows();
    let identity = DMatrix::<f64>::identity(n, n);
    let at = a.transpose();
    let operator = identity.kronecker(&at) + at.kronecker(&identity);
    let rhs = -DVector::from_column_slice(q.as_slice());
    let solution = operator.lu().solve(&rhs).ok_or_else(|| {
        Error::config(
            "reference.theta",
            "the Lyapunov equation has no unique solution (A_m has eigenvalues λ_i + λ_j = 0)",
        )
    })?;
    let p = DMatrix::from_column_slice(n, n, solution.as_slice());
    Ok((&p + p.transpose()) * 0.5)
}

/// Whether a symmetric matrix is positive definite (Cholesky succeeds).
pub fn is_positive_definite(m: &DMatrix<f64>) -> bool {
    m.clone().cholesky().is_some()
}

/// Whether a matrix is symmetric to a relative tolerance.
pub fn is_symmetric(m: &DMatrix<f64>, relative_tolerance: f64) -> bool {
    let scale = m.amax().max(f64::MIN_POSITIVE);
    (m - m.transpose()).amax() <= relative_tolerance * scale
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn companion_structure() {
        let a = companion_matrix(&[-6.0, -11.0, -6.0]);
        let expected =
            DMatrix::from_row_slice(3, 3, &[0.0, 1.0, 0.0, 0.0, 0.0, 1.0, -6.0, -11.0, -6.0]);
        assert_eq!(a, expected);
        let x = [1.0, 2.0, 3.0];
        let mut out = [0.0; 3];
        companion_apply(&[-6.0, -11.0, -6.0], &x, &mut out);
        let dense = &a * DVector::from_column_slice(&x);
        assert_eq!(out.as_slice(), dense.as_slice());
    }

    #[test]
    fn companion_of_order_one() {
        assert_eq!(companion_matrix(&[-2.0])[(0, 0)], -2.0);
        let mut out = [0.0];
        companion_apply(&[-2.0], &[3.0], &mut out);
        assert_eq!(out[0], -6.0);
    }

    #[test]
    fn hurwitz_test_agrees_with_known_polynomials() {
        assert!(is_hurwitz(&[-24.0, -8.0])); // s² + 8s + 24
        assert!(is_hurwitz(&[-15.0, -23.0, -9.0])); // s³ + 9s² + 23s + 15 = (s+1)(s+3)(s+5)
        assert!(is_hurwitz(&[-1.0]));
        assert!(!is_hurwitz(&[1.0]));
        assert!(!is_hurwitz(&[5.0, 3.0])); // the unstable plant of Example 1
        assert!(!is_hurwitz(&[-1.0, 0.0])); // s² + 1: on the imaginary axis
                                            // s³ + s² + s + 2 has roots with positive real part although all coefficients are > 0.
        assert!(!is_hurwitz(&[-2.0, -1.0, -1.0]));
        // (s+1)^5
        assert!(is_hurwitz(&[-1.0, -5.0, -10.0, -10.0, -5.0]));
    }

    #[test]
    fn hurwitz_test_agrees_with_eigenvalues_on_a_grid() {
        for a in -4..=4 {
            for b in -4..=4 {
                for c in -4..=4 {
                    let theta = [a as f64 * 0.7, b as f64 * 0.9, c as f64 * 1.1];
                    let eig = companion_matrix(&theta).complex_eigenvalues();
                    let max_real = eig.iter().map(|z| z.re).fold(f64::MIN, f64::max);
                    if max_real.abs() > 1e-6 {
                        assert_eq!(is_hurwitz(&theta), max_real < 0.0, "theta = {theta:?}");
                    }
                }
            }
        }
    }

    #[test]
    fn lyapunov_residual_is_round_off() {
        for theta in [
            vec![-24.0, -8.0],
            vec![-15.0, -23.0, -9.0],
            vec![-1.0, -3.0],
            vec![-1.0, -5.0, -10.0, -10.0, -5.0],
            vec![-0.5],
        ] {
            let n = theta.len();
            let a = companion_matrix(&theta);
            let mut q = DMatrix::identity(n, n);
            if n > 1 {
                q[(0, n - 1)] = 0.1;
                q[(n - 1, 0)] = 0.1;
            }
            let p = solve_lyapunov(&a, &q).unwrap();
            let residual = (a.transpose() * &p + &p * &a + &q).amax();
            assert!(residual < 1e-10, "residual {residual} for theta {theta:?}");
            assert!(is_symmetric(&p, 1e-14));
            assert!(is_positive_definite(&p));
        }
    }
}
