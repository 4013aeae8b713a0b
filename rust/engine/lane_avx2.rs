//! [`Avx2Lanes`]: [`LANES`] runs side by side as two AVX2 registers, every operation written
//! as the intrinsic it is — the lane type of the AVX2 builds of the ensemble kernels.
//!
//! Why not the portable [`Lanes`](crate::engine::lane::Lanes) there: its per-lane loops leave
//! the vectorising to LLVM, and at AVX2 width (two registers per value) its SLP vectoriser
//! re-grouped values across components — shuffles, blends and scalar arithmetic for a
//! tenth of the kernel's instructions (callgrind, (2, 3): 40 of 529 per run-step) — and
//! masks of `bool`s cost an insert/shift sequence per selection. Here an addition is two
//! `vaddpd`, a comparison two `vcmppd` and a selection two `vblendvpd`, whatever the
//! surrounding code. AVX-512 (one register per value) and baseline builds keep the portable
//! type.
//!
//! Every operation is the IEEE operation of `f64` on each lane (add, sub, mul, div, sqrt, FMA
//! are correctly rounded; neg and abs touch only the sign bit; comparisons are the ordered
//! quiet ones, false with NaN), so a lane's numbers are bit for bit the scalar path's; the box
//! clamp, whose `max`/`min` treat signed zeros by LLVM's lowering, goes lane by lane like
//! the portable type.
//!
//! Safety: the methods are safe functions that execute AVX (and, for `mul_add`, FMA)
//! instructions. The type is only instantiated inside the `#[target_feature(enable =
//! "avx2")]` kernels, which the dispatch enters after checking the CPU, and there the
//! intrinsics inline into single instructions; no other code creates one.

use std::arch::x86_64::*;
use std::ops::{Add, AddAssign, BitAnd, BitOr, Div, Mul, Neg, Not, Sub, SubAssign};

use crate::engine::lane::{flat_lanes, flat_lanes_mut, Lane, LANES};

/// [`LANES`] runs' values of one quantity in two AVX2 registers (lanes 0–3, 4–7), 64-byte
/// aligned like [`Lanes`](crate::engine::lane::Lanes) so that a state of them is contiguous
/// `f64`s.
#[derive(Debug, Clone, Copy)]
#[repr(C, align(64))]
pub struct Avx2Lanes([__m256d; 2]);

// `Lane::flat` relies on it: no padding around the numbers.
const _: () = assert!(size_of::<Avx2Lanes>() == LANES * size_of::<f64>());

/// [`LANES`] truth values as all-ones / all-zeros 64-bit patterns, the form AVX2 comparisons
/// produce and `vblendvpd` consumes.
#[derive(Debug, Clone, Copy)]
pub struct Avx2Mask([__m256d; 2]);

impl Avx2Lanes {
    #[inline(always)]
    fn from_array(values: [f64; LANES]) -> Self {
        // SAFETY: two `__m256d` are eight `f64`s in order, with no padding; every bit pattern
        // is a valid `__m256d`.
        Avx2Lanes(unsafe { std::mem::transmute::<[f64; LANES], [__m256d; 2]>(values) })
    }
    /// `op` on each half.
    #[inline(always)]
    fn map2(self, other: Self, op: impl Fn(__m256d, __m256d) -> __m256d) -> Self {
        Avx2Lanes([op(self.0[0], other.0[0]), op(self.0[1], other.0[1])])
    }
    /// The comparison `PREDICATE` on each half.
    #[inline(always)]
    fn compare<const PREDICATE: i32>(self, other: Self) -> Avx2Mask {
        // SAFETY: AVX, see the module's safety note.
        unsafe {
            Avx2Mask([
                _mm256_cmp_pd::<PREDICATE>(self.0[0], other.0[0]),
                _mm256_cmp_pd::<PREDICATE>(self.0[1], other.0[1]),
            ])
        }
    }
}

impl Avx2Mask {
    #[inline(always)]
    fn map2(self, other: Self, op: impl Fn(__m256d, __m256d) -> __m256d) -> Self {
        Avx2Mask([op(self.0[0], other.0[0]), op(self.0[1], other.0[1])])
    }
    /// One bit per lane, lane 0 lowest.
    #[inline(always)]
    fn bits(self) -> i32 {
        // SAFETY: AVX, see the module's safety note.
        unsafe { _mm256_movemask_pd(self.0[0]) | (_mm256_movemask_pd(self.0[1]) << 4) }
    }
}

/// All ones or all zeros in every lane.
#[inline(always)]
fn splat_truth(truth: bool) -> __m256d {
    // SAFETY: AVX, see the module's safety note.
    unsafe { _mm256_castsi256_pd(_mm256_set1_epi64x(-i64::from(truth))) }
}

macro_rules! avx2_binary {
    ($trait:ident, $method:ident, $intrinsic:ident) => {
        impl $trait for Avx2Lanes {
            type Output = Avx2Lanes;
            #[inline(always)]
            fn $method(self, other: Avx2Lanes) -> Avx2Lanes {
                // SAFETY: AVX, see the module's safety note.
                self.map2(other, |a, b| unsafe { $intrinsic(a, b) })
            }
        }
    };
}
avx2_binary!(Add, add, _mm256_add_pd);
avx2_binary!(Sub, sub, _mm256_sub_pd);
avx2_binary!(Mul, mul, _mm256_mul_pd);
avx2_binary!(Div, div, _mm256_div_pd);

impl Mul<f64> for Avx2Lanes {
    type Output = Avx2Lanes;
    #[inline(always)]
    fn mul(self, other: f64) -> Avx2Lanes {
        self * Avx2Lanes::splat(other)
    }
}

impl Add<f64> for Avx2Lanes {
    type Output = Avx2Lanes;
    #[inline(always)]
    fn add(self, other: f64) -> Avx2Lanes {
        self + Avx2Lanes::splat(other)
    }
}

impl Neg for Avx2Lanes {
    type Output = Avx2Lanes;
    #[inline(always)]
    fn neg(self) -> Avx2Lanes {
        // Flips the sign bit only, like `f64`'s negation (NaNs included).
        // SAFETY: AVX, see the module's safety note.
        self.map2(Avx2Lanes::splat(-0.0), |a, sign| unsafe {
            _mm256_xor_pd(a, sign)
        })
    }
}

impl AddAssign for Avx2Lanes {
    #[inline(always)]
    fn add_assign(&mut self, other: Avx2Lanes) {
        *self = *self + other;
    }
}

impl SubAssign for Avx2Lanes {
    #[inline(always)]
    fn sub_assign(&mut self, other: Avx2Lanes) {
        *self = *self - other;
    }
}

impl BitAnd for Avx2Mask {
    type Output = Avx2Mask;
    #[inline(always)]
    fn bitand(self, other: Avx2Mask) -> Avx2Mask {
        // SAFETY: AVX, see the module's safety note.
        self.map2(other, |a, b| unsafe { _mm256_and_pd(a, b) })
    }
}

impl BitOr for Avx2Mask {
    type Output = Avx2Mask;
    #[inline(always)]
    fn bitor(self, other: Avx2Mask) -> Avx2Mask {
        // SAFETY: AVX, see the module's safety note.
        self.map2(other, |a, b| unsafe { _mm256_or_pd(a, b) })
    }
}

impl Not for Avx2Mask {
    type Output = Avx2Mask;
    #[inline(always)]
    fn not(self) -> Avx2Mask {
        let ones = Avx2Mask([splat_truth(true); 2]);
        // SAFETY: AVX, see the module's safety note.
        self.map2(ones, |a, b| unsafe { _mm256_xor_pd(a, b) })
    }
}

impl Lane for Avx2Lanes {
    const WIDTH: usize = LANES;
    type Mask = Avx2Mask;

    #[inline(always)]
    fn splat(value: f64) -> Self {
        // SAFETY: AVX, see the module's safety note.
        let half = unsafe { _mm256_set1_pd(value) };
        Avx2Lanes([half, half])
    }
    #[inline(always)]
    fn from_fn(mut value: impl FnMut(usize) -> f64) -> Self {
        let mut values = [0.0; LANES];
        for (l, slot) in values.iter_mut().enumerate() {
            *slot = value(l);
        }
        Self::from_array(values)
    }
    // One lane through the flat view, a single scalar load or store where the value is in
    // memory (the after-step operations unpack states this way every step): a round trip
    // through an array made the switching sweep twice as slow.
    #[inline(always)]
    fn lane(self, l: usize) -> f64 {
        Self::flat(std::slice::from_ref(&self))[l]
    }
    #[inline(always)]
    fn set_lane(&mut self, l: usize, value: f64) {
        Self::flat_mut(std::slice::from_mut(self))[l] = value;
    }
    #[inline(always)]
    fn splat_mask(truth: bool) -> Avx2Mask {
        Avx2Mask([splat_truth(truth); 2])
    }
    #[inline(always)]
    fn mask_lane(mask: Avx2Mask, l: usize) -> bool {
        mask.bits() & (1 << l) != 0
    }
    #[inline(always)]
    fn set_mask_lane(mask: &mut Avx2Mask, l: usize, truth: bool) {
        // SAFETY: two `__m256d` are eight 64-bit patterns in order.
        let mut bits = unsafe { std::mem::transmute::<[__m256d; 2], [i64; LANES]>(mask.0) };
        bits[l] = -i64::from(truth);
        // SAFETY: as above; every bit pattern is a valid `__m256d`.
        mask.0 = unsafe { std::mem::transmute::<[i64; LANES], [__m256d; 2]>(bits) };
    }
    #[inline(always)]
    fn any(mask: Avx2Mask) -> bool {
        mask.bits() != 0
    }
    #[inline(always)]
    fn abs(self) -> Self {
        // Clears the sign bit only, like `f64::abs`.
        // SAFETY: AVX, see the module's safety note.
        self.map2(Avx2Lanes::splat(-0.0), |a, sign| unsafe {
            _mm256_andnot_pd(sign, a)
        })
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        // SAFETY: AVX, see the module's safety note.
        unsafe { Avx2Lanes([_mm256_sqrt_pd(self.0[0]), _mm256_sqrt_pd(self.0[1])]) }
    }
    #[inline(always)]
    fn mul_add(self, a: Self, b: Self) -> Self {
        // SAFETY: FMA: only the fused kernels, built with it enabled, call this
        // (`arithmetic.rs`).
        unsafe {
            Avx2Lanes([
                _mm256_fmadd_pd(self.0[0], a.0[0], b.0[0]),
                _mm256_fmadd_pd(self.0[1], a.0[1], b.0[1]),
            ])
        }
    }
    #[inline(always)]
    fn gt(self, other: Self) -> Avx2Mask {
        self.compare::<_CMP_GT_OQ>(other)
    }
    #[inline(always)]
    fn ge(self, other: Self) -> Avx2Mask {
        self.compare::<_CMP_GE_OQ>(other)
    }
    #[inline(always)]
    fn le(self, other: Self) -> Avx2Mask {
        self.compare::<_CMP_LE_OQ>(other)
    }
    #[inline(always)]
    fn lt(self, other: Self) -> Avx2Mask {
        self.compare::<_CMP_LT_OQ>(other)
    }
    #[inline(always)]
    fn select(mask: Avx2Mask, a: Self, b: Self) -> Self {
        // `vblendvpd` takes its second operand where the mask's sign bit is set.
        // SAFETY: AVX, see the module's safety note.
        unsafe {
            Avx2Lanes([
                _mm256_blendv_pd(b.0[0], a.0[0], mask.0[0]),
                _mm256_blendv_pd(b.0[1], a.0[1], mask.0[1]),
            ])
        }
    }
    #[inline(always)]
    fn flat(values: &[Self]) -> &[f64] {
        // SAFETY: `Avx2Lanes` is `repr(C)` with one field of eight `f64`s' worth at offset 0
        // and no padding (size 64, asserted above); every bit pattern is a valid `__m256d`.
        unsafe { flat_lanes(values) }
    }
    #[inline(always)]
    fn flat_mut(values: &mut [Self]) -> &mut [f64] {
        // SAFETY: as in `flat`.
        unsafe { flat_lanes_mut(values) }
    }
    type Array<const N: usize> = Vec<Avx2Lanes>;
    fn array<const N: usize>(values: &[Avx2Lanes]) -> Vec<Avx2Lanes> {
        values[..N].to_vec()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Values with the edge cases of every operation: signed zeros, NaN, ±inf, subnormals.
    fn awkward(offset: usize) -> Avx2Lanes {
        let values = [
            0.3,
            -0.0,
            f64::NAN,
            f64::INFINITY,
            -1.5e-310,
            2.0,
            -7.25,
            1.0e300,
        ];
        Avx2Lanes::from_fn(|l| values[(l + offset) % LANES])
    }

    #[test]
    fn every_lane_computes_what_f64_computes() {
        if !std::arch::is_x86_feature_detected!("avx2") {
            return;
        }
        let (a, b) = (awkward(0), awkward(3));
        let same = |got: Avx2Lanes, expected: &dyn Fn(f64, f64) -> f64, what: &str| {
            for l in 0..LANES {
                let want = expected(a.lane(l), b.lane(l));
                let got = got.lane(l);
                assert!(
                    got.to_bits() == want.to_bits() || (got.is_nan() && want.is_nan()),
                    "{what} lane {l}: {got} vs {want}"
                );
            }
        };
        same(a + b, &|x, y| x + y, "add");
        same(a - b, &|x, y| x - y, "sub");
        same(a * b, &|x, y| x * y, "mul");
        same(a / b, &|x, y| x / y, "div");
        same(a * 3.0, &|x, _| x * 3.0, "mul f64");
        same(a + 3.0, &|x, _| x + 3.0, "add f64");
        same(-a, &|x, _| -x, "neg");
        same(a.abs(), &|x, _| x.abs(), "abs");
        same(a.sqrt(), &|x, _| x.sqrt(), "sqrt");
        same(
            a.clamp_to(b, b + 1.0),
            &|x, y| x.clamp_to(y, y + 1.0),
            "clamp",
        );
        same(
            a.max_by_compare(b),
            &|x, y| if x > y { x } else { y },
            "max",
        );
        if std::arch::is_x86_feature_detected!("fma") {
            same(a.mul_add(b, a), &|x, y| x.mul_add(y, x), "mul_add");
        }
        let masks = [
            (
                a.gt(b),
                &(|x: f64, y: f64| x > y) as &dyn Fn(f64, f64) -> bool,
            ),
            (a.ge(b), &|x, y| x >= y),
            (a.le(b), &|x, y| x <= y),
            (a.lt(b), &|x, y| x < y),
        ];
        for (mask, expected) in masks {
            for l in 0..LANES {
                let want = expected(a.lane(l), b.lane(l));
                assert_eq!(Avx2Lanes::mask_lane(mask, l), want, "lane {l}");
                assert_eq!(Avx2Lanes::mask_lane(!mask, l), !want);
                let picked = Avx2Lanes::select(mask, a, b).lane(l);
                let wanted = if want { a.lane(l) } else { b.lane(l) };
                assert!(picked.to_bits() == wanted.to_bits());
            }
            assert_eq!(
                Avx2Lanes::any(mask),
                (0..LANES).any(|l| Avx2Lanes::mask_lane(mask, l))
            );
        }
        let mut mask = Avx2Lanes::splat_mask(false);
        assert!(!Avx2Lanes::any(mask));
        Avx2Lanes::set_mask_lane(&mut mask, 6, true);
        assert!(Avx2Lanes::any(mask) && Avx2Lanes::mask_lane(mask, 6));
        assert!(!Avx2Lanes::mask_lane(mask & a.gt(b), 6) || a.lane(6) > b.lane(6));
        let mut c = a;
        c.set_lane(5, 9.5);
        assert_eq!(c.lane(5), 9.5);
        assert_eq!(Avx2Lanes::flat(&[c])[5], 9.5);
    }
}
