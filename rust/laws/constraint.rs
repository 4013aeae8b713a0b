//! The optional constraint of the weights to the probability simplex.
//!
//! The paper's α law is unconstrained: α may leave the simplex on the way (and must, when θ_p
//! is outside the models' hull). `alpha_constraint = "simplex"` projects α (all N weights,
//! α_N = 1 − Σᾱ) onto {α ≥ 0, Σα = 1} in the Euclidean norm after every step, which keeps θ̂
//! inside the hull of the models.

use crate::engine::lane::Lane;

/// Replaces `values` by their Euclidean projection onto the probability simplex (sort-based
/// algorithm of Held, Wolfe & Crowder; Duchi et al. 2008). `sorted` is scratch space of the
/// same length, so nothing is allocated.
pub fn project_onto_simplex(values: &mut [f64], sorted: &mut [f64]) {
    if values.iter().any(|v| !v.is_finite()) {
        // Left to the divergence check, which reports the component.
        values.fill(f64::NAN);
        return;
    }
    sorted.copy_from_slice(values);
    sorted.sort_unstable_by(|a, b| b.total_cmp(a));
    let mut cumulative = 0.0;
    // The first candidate always qualifies in exact arithmetic; starting from it keeps the
    // result on the simplex when rounding makes the test fail for huge values.
    let mut threshold = sorted[0] - 1.0;
    for (j, &value) in sorted.iter().enumerate() {
        cumulative += value;
        let candidate = (cumulative - 1.0) / (j + 1) as f64;
        if value - candidate > 0.0 {
            threshold = candidate;
        }
    }
    for value in values.iter_mut() {
        // A compare and select rather than `f64::max`, whose sign for a −0.0 argument
        // depends on how it is compiled (+0.0 in release builds, −0.0 in debug ones): this is
        // the release value, for every number (none is NaN here), in every build and in the
        // lanes version.
        *value = (*value - threshold).max_by_compare(0.0);
    }
}

/// [`project_onto_simplex`] for lanes of runs at once: each lane of `values` (N numbers)
/// is replaced by its projection, bit for bit what [`project_onto_simplex`] gives that
/// lane's numbers; lanes outside `live` keep theirs. `sorted` is scratch space of length N.
///
/// The sort is an odd-even transposition network of compare-exchanges (N passes sort N
/// values), so every lane takes the same instructions. It orders +0.0 and −0.0 as equal
/// where the scalar sort puts +0.0 first; that changes only the sign of a zero partial sum,
/// and every candidate `(Σ − 1)/j` and every test `value − candidate > 0` comes out the same,
/// hence the same threshold. The final `max(value − threshold, 0)` is the scalar code's
/// compare and select.
#[inline(always)]
pub fn project_lanes_onto_simplex<T: Lane>(values: &mut [T], sorted: &mut [T], live: T::Mask) {
    let count = values.len();
    let zero = T::splat(0.0);
    // v·0 is NaN exactly for NaN and ±inf: the lanes the scalar code fills with NaN.
    let mut not_finite = zero;
    for &value in values.iter() {
        not_finite += value * 0.0;
    }
    let not_finite = !not_finite.le(not_finite);
    sorted.copy_from_slice(values);
    for pass in 0..count {
        for i in (pass % 2..count.saturating_sub(1)).step_by(2) {
            let (a, b) = (sorted[i], sorted[i + 1]);
            let a_first = a.gt(b);
            sorted[i] = T::select(a_first, a, b);
            sorted[i + 1] = T::select(a_first, b, a);
        }
    }
    let one = T::splat(1.0);
    let mut cumulative = zero;
    let mut threshold = sorted[0] - one;
    for (j, &value) in sorted.iter().enumerate() {
        cumulative += value;
        let candidate = (cumulative - one) / T::splat((j + 1) as f64);
        threshold = T::select((value - candidate).gt(zero), candidate, threshold);
    }
    let nan = T::splat(f64::NAN);
    for value in values.iter_mut() {
        let shifted = *value - threshold;
        let projected = T::select(not_finite, nan, shifted.max_by_compare(zero));
        *value = T::select(live, projected, *value);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn project(values: &[f64]) -> Vec<f64> {
        let mut v = values.to_vec();
        let mut scratch = vec![0.0; v.len()];
        project_onto_simplex(&mut v, &mut scratch);
        v
    }

    #[test]
    fn points_of_the_simplex_stay_put() {
        let inside = [0.2, 0.3, 0.5];
        let projected = project(&inside);
        for (a, b) in projected.iter().zip(&inside) {
            assert!((a - b).abs() < 1e-15);
        }
    }

    #[test]
    fn known_projections() {
        assert_eq!(project(&[2.0, 0.0]), vec![1.0, 0.0]);
        assert_eq!(project(&[0.5, 0.5, -1.0]), vec![0.5, 0.5, 0.0]);
        let p = project(&[1.0, 1.0, 1.0]);
        assert!(p.iter().all(|v| (v - 1.0 / 3.0).abs() < 1e-15));
        let p = project(&[0.6, 0.7, -0.3]); // sum 1 but one negative
        assert!((p[0] - 0.45).abs() < 1e-15 && (p[1] - 0.55).abs() < 1e-15 && p[2] == 0.0);
    }

    #[test]
    fn the_lanes_projection_gives_every_lane_the_scalar_bits() {
        use crate::engine::lane::{Lanes, LANES};
        // Awkward numbers (signed zeros, ties, exact thresholds, huge and tiny magnitudes) and
        // a cheap generator's mixtures of them, for N = 1 … 6.
        let special = [
            0.0, -0.0, 1.0, -1.0, 0.5, -0.5, 2.0, 1e-300, -1e-300, 1e300, -1e300, 0.25, 3.0,
        ];
        let mut seed = 0x2545_f491_4f6c_dd1d_u64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed
        };
        for count in 1..=6 {
            for _ in 0..400 {
                let rows: Vec<Vec<f64>> = (0..LANES)
                    .map(|_| {
                        (0..count)
                            .map(|_| {
                                let r = next();
                                if r % 3 == 0 {
                                    special[(r >> 8) as usize % special.len()]
                                } else {
                                    ((r >> 11) as f64 / (1u64 << 53) as f64) * 4.0 - 2.0
                                }
                            })
                            .collect()
                    })
                    .collect();
                let mut lanes: Vec<Lanes> =
                    (0..count).map(|j| Lanes::from_fn(|l| rows[l][j])).collect();
                let mut sorted = lanes.clone();
                // Lane 3 is not live and must keep its numbers.
                let mut live = Lanes::splat_mask(true);
                Lanes::set_mask_lane(&mut live, 3, false);
                project_lanes_onto_simplex(&mut lanes, &mut sorted, live);
                for (l, row) in rows.iter().enumerate() {
                    let expected = if l == 3 { row.clone() } else { project(row) };
                    for (j, value) in expected.iter().enumerate() {
                        assert_eq!(
                            lanes[j].lane(l).to_bits(),
                            value.to_bits(),
                            "{row:?} lane {l} component {j}"
                        );
                    }
                }
            }
        }
        // value − threshold is −0.0 for [1, −0, −0.5] (threshold +0): the result is +0.0.
        assert_eq!(project(&[1.0, -0.0, -0.5])[1].to_bits(), 0.0f64.to_bits());
    }

    #[test]
    fn the_lanes_projection_fills_non_finite_lanes_with_nan() {
        use crate::engine::lane::{Lanes, LANES};
        let mut lanes = vec![
            Lanes::splat(0.5),
            Lanes::from_fn(|l| if l == 2 { f64::INFINITY } else { 0.5 }),
        ];
        let mut sorted = lanes.clone();
        project_lanes_onto_simplex(&mut lanes, &mut sorted, Lanes::splat_mask(true));
        for l in 0..LANES {
            assert_eq!(lanes[0].lane(l).is_nan(), l == 2);
        }
    }

    #[test]
    fn the_projection_is_the_nearest_simplex_point_on_a_grid() {
        // Against brute force over a fine grid of the 2-simplex in R^3.
        for point in [[0.9, 0.8, -0.4], [-1.0, 2.0, 0.3], [0.1, 0.1, 0.1]] {
            let p = project(&point);
            let distance = |q: [f64; 3]| {
                q.iter()
                    .zip(&point)
                    .map(|(a, b)| (a - b).powi(2))
                    .sum::<f64>()
            };
            let best = (0..=200)
                .flat_map(|i| {
                    (0..=200 - i).map(move |j| {
                        [
                            i as f64 / 200.0,
                            j as f64 / 200.0,
                            (200 - i - j) as f64 / 200.0,
                        ]
                    })
                })
                .map(distance)
                .fold(f64::INFINITY, f64::min);
            assert!(distance([p[0], p[1], p[2]]) <= best + 1e-12);
            assert!((p.iter().sum::<f64>() - 1.0).abs() < 1e-15 && p.iter().all(|&v| v >= 0.0));
        }
    }
}
