//! The optional constraint of the weights to the probability simplex.
//!
//! The paper's α law is unconstrained: α may leave the simplex on the way (and must, when θ_p
//! is outside the models' hull). `alpha_constraint = "simplex"` projects α (all N weights,
//! α_N = 1 − Σᾱ) onto {α ≥ 0, Σα = 1} in the Euclidean norm after every step, which keeps θ̂
//! inside the hull of the models.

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
        *value = (*value - threshold).max(0.0);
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
