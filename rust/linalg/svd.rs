//! One-sided Jacobi (Hestenes) SVD for the small matrices of the second level.
//!
//! Used instead of nalgebra's SVD, which loses accuracy on ill-conditioned matrices (its
//! reconstruction error reached 1e-9 relative on a 2 × 2 E with condition number 4e8 — see
//! nalgebra issue 1172), while one-sided Jacobi computes every singular value to high relative
//! accuracy. The matrix is stored column-major in a caller's buffer, so nothing is allocated.

/// Sweeps before giving up (convergence is quadratic; a handful suffice here).
const MAX_SWEEPS: usize = 60;

/// Columns count as orthogonal when |cᵢ·cⱼ| ≤ this · |cᵢ||cⱼ|. It must be ε, not √ε: a
/// residual τ leaves a component τ·σ_max of the large direction in a small column, which would
/// swamp singular values below √ε·σ_max (and with them the least-squares solution).
const ORTHOGONALITY: f64 = f64::EPSILON;

/// Orthogonalises the `count` columns (each of `length` values, column-major in `columns`) by
/// plane rotations: on return the columns are `U Σ`, so their norms are the singular values.
/// If `basis` is given (count × count, column-major, usually the identity), the same rotations
/// are applied to it, which accumulates V.
pub fn orthogonalise(
    columns: &mut [f64],
    mut basis: Option<&mut [f64]>,
    count: usize,
    length: usize,
) {
    for _ in 0..MAX_SWEEPS {
        let mut rotated = false;
        for p in 0..count {
            for q in p + 1..count {
                let (head, tail) = columns.split_at_mut(q * length);
                let column_p = &mut head[p * length..(p + 1) * length];
                let column_q = &mut tail[..length];
                let (mut alpha, mut beta, mut gamma) = (0.0, 0.0, 0.0);
                for r in 0..length {
                    alpha += column_p[r] * column_p[r];
                    beta += column_q[r] * column_q[r];
                    gamma += column_p[r] * column_q[r];
                }
                if gamma == 0.0 || gamma.abs() <= ORTHOGONALITY * (alpha * beta).sqrt() {
                    continue;
                }
                let zeta = (beta - alpha) / (2.0 * gamma);
                // Even a rotation by an angle below ε matters here: between a large and a tiny
                // column it removes the large direction's rounding residue from the tiny one.
                let t = zeta.signum() / (zeta.abs() + (1.0 + zeta * zeta).sqrt());
                rotated = true;
                let cos = 1.0 / (1.0 + t * t).sqrt();
                let sin = cos * t;
                rotate_pair(column_p, column_q, cos, sin);
                if let Some(basis) = basis.as_deref_mut() {
                    let (head, tail) = basis.split_at_mut(q * count);
                    rotate_pair(
                        &mut head[p * count..(p + 1) * count],
                        &mut tail[..count],
                        cos,
                        sin,
                    );
                }
            }
        }
        if !rotated {
            break;
        }
    }
}

/// The Euclidean norms of the `length`-long columns of `columns`.
pub fn column_norms(columns: &[f64], length: usize) -> impl Iterator<Item = f64> + '_ {
    columns
        .chunks(length)
        .map(|column| column.iter().map(|v| v * v).sum::<f64>().sqrt())
}

/// The smallest value, NaN if any value is NaN.
pub fn min_propagating_nan(values: impl Iterator<Item = f64>) -> f64 {
    values.fold(f64::INFINITY, |smallest, v| {
        if v.is_nan() || v < smallest {
            v
        } else {
            smallest
        }
    })
}

/// `(a, b) ← (cos·a − sin·b, sin·a + cos·b)`, element-wise.
#[inline]
fn rotate_pair(a: &mut [f64], b: &mut [f64], cos: f64, sin: f64) {
    for (x, y) in a.iter_mut().zip(b.iter_mut()) {
        let (u, v) = (*x, *y);
        *x = cos * u - sin * v;
        *y = sin * u + cos * v;
    }
}
