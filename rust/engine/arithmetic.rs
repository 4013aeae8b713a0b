//! How the engine multiplies and adds: [`Portable`] or [`Fused`].
//!
//! * **Portable** (the default): every `a·b + c` is a multiplication and an addition, each
//!   rounded. The numbers are the same on every CPU and in every build (baseline, AVX2,
//!   AVX-512), bit for bit.
//! * **Fused** (`arithmetic = "fast"`): the multiply-adds of the vector field (the dot products
//!   of the plant, the reference model and the models, the gradient laws' error projections,
//!   the α law) and of the integrator's stage and step updates are fused multiply-adds, one
//!   rounding each: fewer instructions and a shorter dependency chain. FMA is correctly
//!   rounded, so fused results too are the same on every CPU that has FMA (x86-64-v3 and up);
//!   they differ from portable ones by rounding, which a stable closed loop keeps at the level
//!   of its conditioning (docs/conventions.md gives the measured drift). The loops are built
//!   with FMA only in their AVX2 and AVX-512 builds; a CPU without FMA computes portably.
//!
//! The arithmetic is a type parameter of the closed loop, so each loop is compiled for the
//! mode it computes in and neither pays for the other. The online metrics, the robust laws'
//! modifications, the actuator and the after-step operations compute portably in both modes.

use crate::engine::lane::Lane;

/// A way of computing `a·b + c`.
pub trait Arithmetic: Copy + Send + Sync + std::fmt::Debug + 'static {
    /// Whether `a·b + c` is rounded once (fused).
    const FUSED: bool;

    /// `c + a·b`: rounded twice, in exactly this operand order, when portable (today's bits),
    /// once when fused.
    #[inline(always)]
    fn mul_add<T: Lane>(a: T, b: T, c: T) -> T {
        if Self::FUSED {
            a.mul_add(b, c)
        } else {
            c + a * b
        }
    }

    /// `c − a·b`, likewise.
    #[inline(always)]
    fn neg_mul_add<T: Lane>(a: T, b: T, c: T) -> T {
        if Self::FUSED {
            (-a).mul_add(b, c)
        } else {
            c - a * b
        }
    }

    /// Σ_j a_j b_j, accumulated in order from −0.0: portably `lane::dot` itself, fused with
    /// one rounding per term.
    #[inline(always)]
    fn dot<T: Lane>(a: &[T], b: &[T]) -> T {
        if !Self::FUSED {
            return crate::engine::lane::dot(a, b);
        }
        let mut sum = T::splat(-0.0);
        for (&aj, &bj) in a.iter().zip(b) {
            sum = aj.mul_add(bj, sum);
        }
        sum
    }
}

/// A multiplication and an addition, each rounded: the same bits everywhere.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Portable;

impl Arithmetic for Portable {
    const FUSED: bool = false;
}

/// Fused multiply-add, one rounding. Only instantiated inside functions compiled with FMA
/// enabled (without it `f64::mul_add` is a library call, 20–30× slower).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Fused;

impl Arithmetic for Fused {
    const FUSED: bool = true;
}

/// Whether this CPU runs the fused builds (AVX2 and FMA), within the `MMAC_SIMD` ceiling.
pub fn fused_available(isa: crate::engine::isa::Isa) -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        isa != crate::engine::isa::Isa::Baseline
            && std::arch::is_x86_feature_detected!("avx2")
            && std::arch::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        let _ = isa;
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn portable_is_the_plain_expression_and_fused_rounds_once() {
        let (a, b, c) = (0.1_f64, 10.0_f64, -1.0_f64);
        assert_eq!(Portable::mul_add(a, b, c).to_bits(), (c + a * b).to_bits());
        assert_eq!(
            Portable::neg_mul_add(a, b, c).to_bits(),
            (c - a * b).to_bits()
        );
        // 0.1·10 rounds to exactly 1 in two steps; fused, the representation error of 0.1
        // survives: 2^-54.
        assert_eq!(Portable::mul_add(a, b, c), 0.0);
        assert_eq!(Fused::mul_add(a, b, c), a.mul_add(b, c));
        assert_eq!(Fused::mul_add(a, b, c), 2f64.powi(-54));
        let (x, y) = ([1.0, 2.0, 3.0], [0.5, 0.25, 0.125]);
        assert_eq!(Portable::dot(&x, &y), crate::engine::lane::dot(&x, &y));
        assert_eq!(Fused::dot(&x, &y), 1.375);
    }
}
