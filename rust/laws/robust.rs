//! Robust modifications of the first level adaptive laws.
//!
//! Every first level law of the core has the gradient form `θ̇ = −γ ε φ` with the scalar
//! error `ε = eᵀPeₙ` and the regressor `φ` = the measured plant state: the gains k of direct
//! MRAC (e = e_c) and the parameters θ_i of adaptive identification models (e = e_i). The
//! robust versions (Ioannou & Sun, *Robust Adaptive Control*, ch. 8; Narendra & Annaswamy
//! 1987 for the e-modification) are all
//!
//! ```text
//! θ̇ = −(γ / m²) [ ε φ + ρ (θ − θ⁰) ]      m² = 1 + φᵀφ (normalized) or 1
//! ```
//!
//! with the leakage `ρ = σ` (σ-modification), `ρ = σ|ε|` (e-modification) or 0, then gated:
//! the dead zone stops adaptation while ‖e‖ ≤ width, and the projection stops any component
//! at a face of the box [lower, upper] from moving outwards. θ⁰ is the law's initial value
//! (k(0), θ(0), θ_i(0)): leakage pulls towards the prior the user gave, which is the
//! textbook `σθ` when that prior is zero. The projection is *hard*: besides the gated
//! derivative, the simulation loop clamps the adapted parameters into the box after every
//! step ([`ParameterBox`]), because the RK4 stages can step across a face.

use std::ops::Range;

use crate::engine::lane::{dot, Lane};
use crate::error::{require_finite, require_finite_scalar, Error, Result};

/// Which robust modification the first level law uses.
#[derive(Debug, Clone, PartialEq, Default)]
pub enum Modification {
    /// The plain gradient law.
    #[default]
    None,
    /// σ-modification (fixed leakage): ρ = σ.
    Sigma { sigma: f64 },
    /// e-modification: ρ = σ |ε|.
    E { sigma: f64 },
    /// Hard projection onto the box [lower, upper], shape (n,) each.
    Projection { lower: Vec<f64>, upper: Vec<f64> },
    /// No adaptation while ‖e‖ ≤ width.
    DeadZone { width: f64 },
}

/// The robust form of the scenario's first level law.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct AdaptiveLaw {
    pub modification: Modification,
    /// Divide by m² = 1 + φᵀφ.
    pub normalized: bool,
}

impl AdaptiveLaw {
    /// The plain law `θ̇ = −γ ε φ` (the fast path everywhere).
    pub fn is_plain(&self) -> bool {
        !self.normalized && self.modification == Modification::None
    }

    /// Whether adaptive models started from one x_p(0) keep `Σα*θ_i(t) = θ_p` under this law:
    /// yes for the plain law, σ-modification and normalization, which change every model's
    /// law by the same linear map; no for the e-modification, the dead zone and the
    /// projection, whose change depends on each model's own error or parameters.
    pub fn keeps_weights_constant(&self) -> bool {
        matches!(
            self.modification,
            Modification::None | Modification::Sigma { .. }
        )
    }

    /// Checks the modification's numbers against the plant order `n`.
    pub fn validate(&self, n: usize) -> Result<()> {
        let nonnegative = |field: &str, value: f64| -> Result<()> {
            require_finite_scalar(field, value)?;
            if value < 0.0 {
                return Err(Error::config(
                    field,
                    format!("expected a number >= 0, got {value}"),
                ));
            }
            Ok(())
        };
        match &self.modification {
            Modification::None => Ok(()),
            Modification::Sigma { sigma } | Modification::E { sigma } => {
                nonnegative("controller.modification.sigma", *sigma)
            }
            Modification::DeadZone { width } => {
                nonnegative("controller.modification.width", *width)
            }
            Modification::Projection { lower, upper } => {
                for (field, bound) in [
                    ("controller.modification.lower", lower),
                    ("controller.modification.upper", upper),
                ] {
                    if bound.len() != n {
                        return Err(Error::config(
                            field,
                            format!("expected shape ({n},), got shape ({},)", bound.len()),
                        ));
                    }
                    // Infinite bounds are allowed (an open side of the box); NaN is not.
                    if let Some(j) = bound.iter().position(|v| v.is_nan()) {
                        return Err(Error::config(
                            format!("{field}[{j}]"),
                            "expected a number, got NaN",
                        ));
                    }
                }
                if let Some(j) = (0..n).find(|&j| lower[j] > upper[j]) {
                    return Err(Error::config(
                        "controller.modification.lower",
                        format!(
                            "expected lower <= upper, got lower[{j}] = {} > upper[{j}] = {}",
                            lower[j], upper[j]
                        ),
                    ));
                }
                Ok(())
            }
        }
    }

    /// Fails unless the initial parameters `theta0` (of the law named `field`) lie in the
    /// projection's box.
    pub fn require_inside(&self, field: &str, theta0: &[f64]) -> Result<()> {
        require_finite(field, theta0)?;
        if let Modification::Projection { lower, upper } = &self.modification {
            if let Some(j) =
                (0..theta0.len()).find(|&j| !(lower[j]..=upper[j]).contains(&theta0[j]))
            {
                return Err(Error::config(
                    format!("{field}[{j}]"),
                    format!(
                        "expected the initial value inside the projection box [{}, {}], got {}",
                        lower[j], upper[j], theta0[j]
                    ),
                ));
            }
        }
        Ok(())
    }
}

/// The robust law compiled for the engine: its form (shared by every lane) and its numbers
/// (one per lane: σ, the dead zone's width², the box), for one run (`T = f64`) or lanes of runs.
#[derive(Debug, Clone)]
pub struct RobustRate<T> {
    modification: Modification,
    normalized: bool,
    /// σ of the σ- and e-modification.
    sigma: T,
    /// The dead zone's width².
    width_squared: T,
    /// The projection's box, shape (n,) each (empty without projection).
    lower: Vec<T>,
    upper: Vec<T>,
}

impl<T: Lane> RobustRate<T> {
    /// The law of lane `l` is `law(l)`; every lane's must have the form of lane 0's. `n` is
    /// the plant order.
    pub fn for_lanes<'a>(law: impl Fn(usize) -> &'a AdaptiveLaw, n: usize) -> Self {
        let first = law(0);
        let number = |value: &dyn Fn(&AdaptiveLaw) -> f64| T::from_fn(|l| value(law(l)));
        let bound = |j: usize, lower: bool| {
            number(&|law: &AdaptiveLaw| match &law.modification {
                Modification::Projection { lower: low, upper } if lower => low[j],
                Modification::Projection { upper, .. } => upper[j],
                _ => 0.0,
            })
        };
        let projection = matches!(first.modification, Modification::Projection { .. });
        let box_len = if projection { n } else { 0 };
        RobustRate {
            modification: first.modification.clone(),
            normalized: first.normalized,
            sigma: number(&|law: &AdaptiveLaw| match law.modification {
                Modification::Sigma { sigma } | Modification::E { sigma } => sigma,
                _ => 0.0,
            }),
            width_squared: number(&|law: &AdaptiveLaw| match law.modification {
                Modification::DeadZone { width } => width * width,
                _ => 0.0,
            }),
            lower: (0..box_len).map(|j| bound(j, true)).collect(),
            upper: (0..box_len).map(|j| bound(j, false)).collect(),
        }
    }

    /// The plain gradient law (no modification, no normalization).
    pub fn is_plain(&self) -> bool {
        !self.normalized && self.modification == Modification::None
    }

    /// Whether ‖e‖² is read (the dead zone).
    pub fn needs_error_norm(&self) -> bool {
        matches!(self.modification, Modification::DeadZone { .. })
    }

    /// Writes `θ̇` of one adapted vector into `out` (all shape (n,)) by
    /// `θ̇ = −(γ/m²)[εφ + ρ(θ − θ⁰)]`, gated by the dead zone and the projection. A gate that
    /// differs between lanes is a select per lane, computing the rate either way.
    ///
    /// `error_pb` is ε = eᵀPeₙ, `error_squared` is ‖e‖² (read by the dead zone only),
    /// `phi` the regressor, `theta` the current and `theta0` the initial parameters.
    #[inline(always)]
    pub fn rate(
        &self,
        gamma: T,
        (error_pb, error_squared): (T, T),
        phi: &[T],
        (theta, theta0): (&[T], &[T]),
        out: &mut [T],
    ) {
        let n = out.len();
        let zero = T::splat(0.0);
        let mut scale = -gamma;
        if self.normalized {
            scale = scale / (dot(phi, phi) + 1.0);
        }
        let leakage = match &self.modification {
            Modification::Sigma { .. } => self.sigma,
            Modification::E { .. } => self.sigma * error_pb.abs(),
            _ => zero,
        };
        for j in 0..n {
            out[j] = scale * (error_pb * phi[j] + leakage * (theta[j] - theta0[j]));
        }
        match &self.modification {
            Modification::DeadZone { .. } => {
                let inside = error_squared.le(self.width_squared);
                for value in out.iter_mut() {
                    *value = T::select(inside, zero, *value);
                }
            }
            Modification::Projection { .. } => {
                // Strictly inside the box on every lane, no rate points outwards and the
                // selects below would change nothing: skip them (same bits either way).
                let mut on_a_face = T::splat_mask(false);
                for ((value, upper), lower) in theta[..n]
                    .iter()
                    .zip(&self.upper[..n])
                    .zip(&self.lower[..n])
                {
                    on_a_face = on_a_face | value.ge(*upper) | value.le(*lower);
                }
                if !T::any(on_a_face) {
                    return;
                }
                for j in 0..n {
                    let outwards = (theta[j].ge(self.upper[j]) & out[j].gt(zero))
                        | (theta[j].le(self.lower[j]) & out[j].lt(zero));
                    out[j] = T::select(outwards, zero, out[j]);
                }
            }
            _ => {}
        }
    }
}

/// The hard part of the projection: clamps the adapted parameter vectors into the box after
/// every step, for one run (`T = f64`) or lanes of runs (each lane its own box).
#[derive(Debug, Clone)]
pub struct ParameterBox<T = f64> {
    lower: Vec<T>,
    upper: Vec<T>,
    /// The state ranges of the adapted vectors, each of length n.
    ranges: Vec<Range<usize>>,
}

impl ParameterBox<f64> {
    /// The box of `law` over the state `ranges`, or `None` without projection.
    pub fn new(law: &AdaptiveLaw, ranges: Vec<Range<usize>>) -> Option<Self> {
        Self::for_lanes(|_| law, ranges)
    }
}

impl<T: Lane> ParameterBox<T> {
    /// The box of lane `l`'s law `law(l)` over the state `ranges` (shared by the lanes), or
    /// `None` without projection (lane 0's law decides; every lane's has its form).
    pub fn for_lanes<'a>(
        law: impl Fn(usize) -> &'a AdaptiveLaw,
        ranges: Vec<Range<usize>>,
    ) -> Option<Self> {
        let Modification::Projection { lower, .. } = &law(0).modification else {
            return None;
        };
        if ranges.is_empty() {
            return None;
        }
        let bound = |j: usize, lower: bool| {
            T::from_fn(|l| match &law(l).modification {
                Modification::Projection { lower: low, upper } => {
                    if lower {
                        low[j]
                    } else {
                        upper[j]
                    }
                }
                _ => 0.0,
            })
        };
        let n = lower.len();
        Some(ParameterBox {
            lower: (0..n).map(|j| bound(j, true)).collect(),
            upper: (0..n).map(|j| bound(j, false)).collect(),
            ranges,
        })
    }

    /// Clamps every adapted component of `x` into [lower, upper] (NaN is left to the
    /// divergence check). Clamping twice is clamping once, so a frozen lane's state (already
    /// clamped) does not change.
    #[inline(always)]
    pub fn apply(&self, x: &mut [T]) {
        for range in &self.ranges {
            for (j, value) in x[range.clone()].iter_mut().enumerate() {
                *value = value.clamp_to(self.lower[j], self.upper[j]);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const PHI: [f64; 2] = [1.0, -2.0];
    const THETA: [f64; 2] = [3.0, 0.5];
    const THETA0: [f64; 2] = [1.0, 1.0];

    fn rate(law: &AdaptiveLaw, error_pb: f64, error_squared: f64) -> [f64; 2] {
        let mut out = [0.0; 2];
        RobustRate::<f64>::for_lanes(|_| law, 2).rate(
            2.0,
            (error_pb, error_squared),
            &PHI,
            (&THETA, &THETA0),
            &mut out,
        );
        out
    }

    fn law(modification: Modification, normalized: bool) -> AdaptiveLaw {
        AdaptiveLaw {
            modification,
            normalized,
        }
    }

    #[test]
    fn plain_law_is_the_gradient() {
        // −γ ε φ with γ = 2, ε = 0.5.
        assert_eq!(rate(&AdaptiveLaw::default(), 0.5, 1.0), [-1.0, 2.0]);
    }

    #[test]
    fn sigma_modification_leaks_towards_the_initial_value() {
        // −γ [ε φ + σ (θ − θ⁰)] = −2 [(0.5, −1) + 0.1 (2, −0.5)] = (−1.4, 2.1).
        let out = rate(&law(Modification::Sigma { sigma: 0.1 }, false), 0.5, 1.0);
        assert!((out[0] + 1.4).abs() < 1e-15 && (out[1] - 2.1).abs() < 1e-15);
    }

    #[test]
    fn e_modification_scales_the_leakage_by_the_error() {
        // ρ = σ |ε| = 0.1 · 0.25: −2 [(−0.25, 0.5) + 0.025 (2, −0.5)] = (0.4, −0.975).
        let out = rate(&law(Modification::E { sigma: 0.1 }, false), -0.25, 1.0);
        assert!((out[0] - 0.4).abs() < 1e-15 && (out[1] + 0.975).abs() < 1e-15);
        // No error, no leakage.
        assert_eq!(
            rate(&law(Modification::E { sigma: 0.1 }, false), 0.0, 0.0),
            [0.0; 2]
        );
    }

    #[test]
    fn normalization_divides_by_one_plus_phi_squared() {
        let plain = rate(&AdaptiveLaw::default(), 0.5, 1.0);
        let normalized = rate(&law(Modification::None, true), 0.5, 1.0);
        for j in 0..2 {
            assert!((normalized[j] - plain[j] / 6.0).abs() < 1e-15);
        }
    }

    #[test]
    fn dead_zone_stops_adaptation_inside_the_width() {
        let dead_zone = law(Modification::DeadZone { width: 0.5 }, false);
        assert_eq!(rate(&dead_zone, 0.5, 0.24), [0.0; 2]);
        assert_eq!(rate(&dead_zone, 0.5, 0.26), [-1.0, 2.0]);
    }

    #[test]
    fn projection_stops_outward_motion_at_a_face_only() {
        // θ = (3, 0.5): at the upper face of component 0 and the lower face of component 1.
        let projection = law(
            Modification::Projection {
                lower: vec![-5.0, 0.5],
                upper: vec![3.0, 5.0],
            },
            false,
        );
        // Plain rate (−1, 2): both point inwards, nothing stops.
        assert_eq!(rate(&projection, 0.5, 1.0), [-1.0, 2.0]);
        // Rate (1, −2): both point outwards, both stop.
        assert_eq!(rate(&projection, -0.5, 1.0), [0.0, 0.0]);
    }

    #[test]
    fn parameter_box_clamps_only_its_ranges() {
        let projection = law(
            Modification::Projection {
                lower: vec![-1.0, -1.0],
                upper: vec![1.0, 1.0],
            },
            false,
        );
        let clamp = ParameterBox::new(&projection, vec![0..2, 3..5]).unwrap();
        let mut x = [5.0, -0.5, 9.0, -5.0, 0.25];
        clamp.apply(&mut x);
        assert_eq!(x, [1.0, -0.5, 9.0, -1.0, 0.25]);
        assert!(ParameterBox::new(&AdaptiveLaw::default(), vec![0..2, 3..5]).is_none());
    }

    #[test]
    fn validation_names_the_field() {
        let field = |law: AdaptiveLaw| match law.validate(2) {
            Err(Error::Configuration { field, .. }) => field,
            other => panic!("expected a configuration error, got {other:?}"),
        };
        assert_eq!(
            field(law(Modification::Sigma { sigma: -1.0 }, false)),
            "controller.modification.sigma"
        );
        assert_eq!(
            field(law(Modification::DeadZone { width: -0.1 }, false)),
            "controller.modification.width"
        );
        assert_eq!(
            field(law(
                Modification::Projection {
                    lower: vec![0.0, 2.0],
                    upper: vec![1.0, 1.0]
                },
                false
            )),
            "controller.modification.lower"
        );
        assert_eq!(
            field(law(
                Modification::Projection {
                    lower: vec![0.0],
                    upper: vec![1.0, 1.0]
                },
                false
            )),
            "controller.modification.lower"
        );
    }
}
