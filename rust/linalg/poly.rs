//! Real polynomials as coefficient vectors **lowest power first** (`p[j]` multiplies s^j): the
//! arithmetic of the output-feedback matching equations and the checks of transfer functions.
//! The public API writes coefficients highest power first; [`from_highest_first`] turns them
//! around.

use crate::engine::lane::Lane;

/// The coefficients of `highest_first` (numpy's order) lowest power first.
pub fn from_highest_first(highest_first: &[f64]) -> Vec<f64> {
    highest_first.iter().rev().copied().collect()
}

/// The product `a · b` into `out` (of length `a.len() + b.len() − 1`, overwritten); `T` is one
/// polynomial's f64 or lanes of several (the output loop's controller).
pub fn multiply_into<T: Lane>(a: &[T], b: &[T], out: &mut [T]) {
    out.fill(T::splat(0.0));
    for (i, &ai) in a.iter().enumerate() {
        for (j, &bj) in b.iter().enumerate() {
            out[i + j] += ai * bj;
        }
    }
}

/// The product `a · b`.
pub fn multiply(a: &[f64], b: &[f64]) -> Vec<f64> {
    if a.is_empty() || b.is_empty() {
        return Vec::new();
    }
    let mut out = vec![0.0; a.len() + b.len() - 1];
    multiply_into(a, b, &mut out);
    out
}

/// Long division of `dividend` by the **monic** `divisor` (of degree ≥ 0): `(quotient,
/// remainder)` with `dividend = quotient · divisor + remainder`, the remainder of length
/// `divisor.len() − 1` and the quotient of length `dividend.len() − divisor.len() + 1` (empty
/// when the dividend's degree is lower).
pub fn divide_by_monic(dividend: &[f64], divisor: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let d = divisor.len() - 1;
    let mut work = dividend.to_vec();
    work.resize(dividend.len().max(d), 0.0);
    let mut quotient = vec![0.0; (dividend.len() + 1).saturating_sub(divisor.len())];
    divide_by_monic_into(divisor, &mut work, &mut quotient);
    work.truncate(d);
    (quotient, work)
}

/// [`divide_by_monic`] without allocating: `work` holds the dividend on entry (at least
/// `divisor.len() − 1` long) and its first `divisor.len() − 1` entries are the remainder on
/// return; `quotient` has `work.len() − divisor.len() + 1` entries (or none).
pub fn divide_by_monic_into<T: Lane>(divisor: &[T], work: &mut [T], quotient: &mut [T]) {
    let d = divisor.len() - 1;
    debug_assert!((0..T::WIDTH).all(|l| divisor[d].lane(l) == 1.0));
    for k in (0..quotient.len()).rev() {
        let coefficient = work[k + d];
        quotient[k] = coefficient;
        for (j, &c) in divisor.iter().enumerate() {
            work[k + j] -= coefficient * c;
        }
    }
}

/// Whether the polynomial (lowest power first, positive leading coefficient) is Hurwitz: all
/// roots in the open left half plane, by the Routh array. A constant (degree 0) is.
pub fn is_hurwitz(p: &[f64]) -> bool {
    let highest_first: Vec<f64> = p.iter().rev().copied().collect();
    crate::linalg::companion::routh_stable(&highest_first)
}

/// `(s − root_1) … (s − root_k)` for real roots, lowest power first (monic; `[1]` for none).
pub fn from_real_roots(roots: &[f64]) -> Vec<f64> {
    roots
        .iter()
        .fold(vec![1.0], |p, &root| multiply(&p, &[-root, 1.0]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn division_inverts_multiplication() {
        // (s² + 3s + 2)(s + 4) + (2s − 1) divided by s² + 3s + 2.
        let divisor = [2.0, 3.0, 1.0];
        let mut dividend = multiply(&divisor, &[4.0, 1.0]);
        dividend[0] -= 1.0;
        dividend[1] += 2.0;
        let (quotient, remainder) = divide_by_monic(&dividend, &divisor);
        assert_eq!(quotient, vec![4.0, 1.0]);
        assert_eq!(remainder, vec![-1.0, 2.0]);
        let (quotient, remainder) = divide_by_monic(&[5.0], &divisor);
        assert!(quotient.is_empty());
        assert_eq!(remainder, vec![5.0, 0.0]);
    }

    #[test]
    fn hurwitz_and_roots() {
        assert!(is_hurwitz(&from_real_roots(&[-1.0, -2.0, -3.0])));
        assert!(!is_hurwitz(&from_real_roots(&[-1.0, 0.5])));
        assert!(!is_hurwitz(&[2.0, -1.0, 1.0])); // s² − s + 2
        assert!(is_hurwitz(&[3.0]));
        assert_eq!(from_real_roots(&[-2.0, -2.0]), vec![4.0, 4.0, 1.0]);
        assert_eq!(from_highest_first(&[1.0, 2.0, 3.0]), vec![3.0, 2.0, 1.0]);
    }
}
