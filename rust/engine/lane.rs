//! The numeric type the engine computes with: one run (`f64`) or [`LANES`] runs side by side
//! ([`Lanes`], one run per SIMD lane).
//!
//! The vector field, the integrators and the online metrics are written once over [`Lane`].
//! [`Lanes`] implements every operation as a plain loop over its lanes, which the compiler
//! turns into vector instructions in each CPU-specific build of the ensemble kernel; a loop
//! of IEEE operations gives every lane exactly the bits of the same operation on `f64`, so a
//! run's numbers do not depend on the lane type (fused multiply-add only where the
//! arithmetic asks for it, `arithmetic.rs`, and then for both alike). Branches that differ
//! from run to run are written as [`Lane::select`] on a [`Lane::Mask`]. The AVX2 kernels use
//! `lane_avx2::Avx2Lanes` instead, the same contract written in intrinsics. `simba`/`wide` were
//! weighed against this: they add a dependency and their `f64x8` would only replace these few
//! loops, while plain loops are already known to vectorise here and to stay bit-identical.

use std::ops::{Add, AddAssign, BitAnd, BitOr, Div, Mul, Neg, Not, Sub, SubAssign};

/// Runs per ensemble: 8 doubles fill one AVX-512 register (two AVX2 registers).
pub const LANES: usize = 8;

/// A number of one run or of [`LANES`] runs, with the arithmetic the engine uses.
pub trait Lane:
    Copy
    + Send
    + Sync
    + std::fmt::Debug
    + 'static
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + Mul<f64, Output = Self>
    + Add<f64, Output = Self>
    + AddAssign
    + SubAssign
{
    /// Runs held: 1 or [`LANES`].
    const WIDTH: usize;
    /// One truth value per run.
    type Mask: Copy
        + std::fmt::Debug
        + BitAnd<Output = Self::Mask>
        + BitOr<Output = Self::Mask>
        + Not<Output = Self::Mask>;

    /// `value` in every lane.
    fn splat(value: f64) -> Self;
    /// `value(l)` in lane `l`.
    fn from_fn(value: impl FnMut(usize) -> f64) -> Self;
    /// Lane `l`'s value.
    fn lane(self, l: usize) -> f64;
    /// Writes lane `l`.
    fn set_lane(&mut self, l: usize, value: f64);
    /// `truth` in every lane.
    fn splat_mask(truth: bool) -> Self::Mask;
    /// Lane `l` of a mask.
    fn mask_lane(mask: Self::Mask, l: usize) -> bool;
    /// Writes lane `l` of a mask.
    fn set_mask_lane(mask: &mut Self::Mask, l: usize, truth: bool);
    /// Whether any lane of `mask` is true.
    fn any(mask: Self::Mask) -> bool;
    /// |x| per lane.
    fn abs(self) -> Self;
    /// √x per lane (correctly rounded, so the lanes equal the scalar `f64::sqrt`).
    fn sqrt(self) -> Self;
    /// `self·a + b` with one rounding per lane (correctly rounded like `f64::mul_add`). Only
    /// for code compiled with FMA enabled: `arithmetic.rs` decides where it is used.
    fn mul_add(self, a: Self, b: Self) -> Self;
    /// `self > other` per lane (false with NaN).
    fn gt(self, other: Self) -> Self::Mask;
    /// `self >= other` per lane.
    fn ge(self, other: Self) -> Self::Mask;
    /// `self <= other` per lane.
    fn le(self, other: Self) -> Self::Mask;
    /// `self < other` per lane.
    fn lt(self, other: Self) -> Self::Mask;
    /// `if mask { a } else { b }` per lane.
    fn select(mask: Self::Mask, a: Self, b: Self) -> Self;
    /// The larger of the two per lane, by comparison (`a > b ? a : b`): the value of
    /// `f64::max` whenever neither is NaN, in fewer instructions.
    #[inline(always)]
    fn max_by_compare(self, other: Self) -> Self {
        Self::select(self.gt(other), self, other)
    }
    /// The box clamp per lane: `lower` below the box, `upper` above it, the value inside it
    /// (NaN gives `lower`, as `f64::max` does; the clamp only sees states that passed the
    /// divergence check). Compares and selects, the same code for one run and for lanes:
    /// `f64::max` and `min` leave the sign of a zero tie (−0.0 against a +0.0 bound) to how
    /// each caller was compiled.
    #[inline(always)]
    fn clamp_to(self, lower: Self, upper: Self) -> Self {
        let above_lower = Self::select(self.ge(lower), self, lower);
        Self::select(above_lower.le(upper), above_lower, upper)
    }
    /// The numbers of `values`, component by component and lane by lane within a component
    /// (`WIDTH · values.len()` of them).
    ///
    /// Loops that treat every number of a state alike (the integrators' updates) run over
    /// this flat view: over `[Lanes]` the optimiser would otherwise vectorise across the
    /// components — gathering lane l of eight components into one register — instead of
    /// across the lanes of one component.
    fn flat(values: &[Self]) -> &[f64];
    /// [`Lane::flat`], writable.
    fn flat_mut(values: &mut [Self]) -> &mut [f64];
    /// Room for a state vector of `N` values where `N` is known at compile time: an array for
    /// one run (locals the optimiser keeps apart and vectorises over, see `dims.rs`), a `Vec`
    /// for lanes (a `[Lanes; N]` state made the AVX2 kernel's code worse: the vectoriser
    /// gathered across components again).
    type Array<const N: usize>: AsRef<[Self]> + AsMut<[Self]> + Clone;
    /// The first `N` of `values` as a [`Lane::Array`].
    fn array<const N: usize>(values: &[Self]) -> Self::Array<N>;
}

impl Lane for f64 {
    const WIDTH: usize = 1;
    type Mask = bool;

    #[inline(always)]
    fn splat(value: f64) -> Self {
        value
    }
    #[inline(always)]
    fn from_fn(mut value: impl FnMut(usize) -> f64) -> Self {
        value(0)
    }
    #[inline(always)]
    fn lane(self, _: usize) -> f64 {
        self
    }
    #[inline(always)]
    fn set_lane(&mut self, _: usize, value: f64) {
        *self = value;
    }
    #[inline(always)]
    fn splat_mask(truth: bool) -> bool {
        truth
    }
    #[inline(always)]
    fn mask_lane(mask: bool, _: usize) -> bool {
        mask
    }
    #[inline(always)]
    fn set_mask_lane(mask: &mut bool, _: usize, truth: bool) {
        *mask = truth;
    }
    #[inline(always)]
    fn any(mask: bool) -> bool {
        mask
    }
    #[inline(always)]
    fn abs(self) -> Self {
        f64::abs(self)
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn mul_add(self, a: Self, b: Self) -> Self {
        f64::mul_add(self, a, b)
    }
    #[inline(always)]
    fn gt(self, other: Self) -> bool {
        self > other
    }
    #[inline(always)]
    fn ge(self, other: Self) -> bool {
        self >= other
    }
    #[inline(always)]
    fn le(self, other: Self) -> bool {
        self <= other
    }
    #[inline(always)]
    fn lt(self, other: Self) -> bool {
        self < other
    }
    #[inline(always)]
    fn select(mask: bool, a: Self, b: Self) -> Self {
        if mask {
            a
        } else {
            b
        }
    }
    #[inline(always)]
    fn flat(values: &[Self]) -> &[f64] {
        values
    }
    #[inline(always)]
    fn flat_mut(values: &mut [Self]) -> &mut [f64] {
        values
    }
    type Array<const N: usize> = [f64; N];
    fn array<const N: usize>(values: &[f64]) -> [f64; N] {
        let mut array = [0.0; N];
        array.copy_from_slice(&values[..N]);
        array
    }
}

/// [`LANES`] runs' values of one quantity, aligned to 64 bytes (one cache line, one AVX-512
/// register) so that no load or store of a whole value straddles two cache lines: 10–25 %
/// of a sweep's time on AVX-512 at the paper's sizes.
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C, align(64))]
pub struct Lanes(pub [f64; LANES]);

// `Lane::flat` relies on it: no padding around the numbers.
const _: () = assert!(size_of::<Lanes>() == LANES * size_of::<f64>());

/// [`LANES`] runs' truth values.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(transparent)]
pub struct LaneMask(pub [bool; LANES]);

/// `[expr for l in 0..LANES]` as a local array: a plain loop into a local rather than
/// `std::array::from_fn`, which is not inlined into the CPU-specific builds (and so never
/// vectorised there).
macro_rules! per_lane {
    ($zero:expr, $l:ident => $value:expr) => {{
        let mut out = [$zero; LANES];
        for $l in 0..LANES {
            out[$l] = $value;
        }
        out
    }};
}

macro_rules! lanes_binary {
    ($trait:ident, $method:ident, $op:tt) => {
        impl $trait for Lanes {
            type Output = Lanes;
            #[inline(always)]
            fn $method(self, other: Lanes) -> Lanes {
                Lanes(per_lane!(0.0, l => self.0[l] $op other.0[l]))
            }
        }
    };
}
lanes_binary!(Add, add, +);
lanes_binary!(Sub, sub, -);
lanes_binary!(Mul, mul, *);
lanes_binary!(Div, div, /);

impl Mul<f64> for Lanes {
    type Output = Lanes;
    #[inline(always)]
    fn mul(self, other: f64) -> Lanes {
        Lanes(per_lane!(0.0, l => self.0[l] * other))
    }
}

impl Add<f64> for Lanes {
    type Output = Lanes;
    #[inline(always)]
    fn add(self, other: f64) -> Lanes {
        Lanes(per_lane!(0.0, l => self.0[l] + other))
    }
}

impl Neg for Lanes {
    type Output = Lanes;
    #[inline(always)]
    fn neg(self) -> Lanes {
        Lanes(per_lane!(0.0, l => -self.0[l]))
    }
}

impl AddAssign for Lanes {
    #[inline(always)]
    fn add_assign(&mut self, other: Lanes) {
        *self = *self + other;
    }
}

impl SubAssign for Lanes {
    #[inline(always)]
    fn sub_assign(&mut self, other: Lanes) {
        *self = *self - other;
    }
}

impl BitAnd for LaneMask {
    type Output = LaneMask;
    #[inline(always)]
    fn bitand(self, other: LaneMask) -> LaneMask {
        LaneMask(per_lane!(false, l => self.0[l] & other.0[l]))
    }
}

impl BitOr for LaneMask {
    type Output = LaneMask;
    #[inline(always)]
    fn bitor(self, other: LaneMask) -> LaneMask {
        LaneMask(per_lane!(false, l => self.0[l] | other.0[l]))
    }
}

impl Not for LaneMask {
    type Output = LaneMask;
    #[inline(always)]
    fn not(self) -> LaneMask {
        LaneMask(per_lane!(false, l => !self.0[l]))
    }
}

impl Lane for Lanes {
    const WIDTH: usize = LANES;
    type Mask = LaneMask;

    #[inline(always)]
    fn splat(value: f64) -> Self {
        Lanes([value; LANES])
    }
    #[inline(always)]
    fn from_fn(mut value: impl FnMut(usize) -> f64) -> Self {
        Lanes(per_lane!(0.0, l => value(l)))
    }
    #[inline(always)]
    fn lane(self, l: usize) -> f64 {
        self.0[l]
    }
    #[inline(always)]
    fn set_lane(&mut self, l: usize, value: f64) {
        self.0[l] = value;
    }
    #[inline(always)]
    fn splat_mask(truth: bool) -> LaneMask {
        LaneMask([truth; LANES])
    }
    #[inline(always)]
    fn mask_lane(mask: LaneMask, l: usize) -> bool {
        mask.0[l]
    }
    #[inline(always)]
    fn set_mask_lane(mask: &mut LaneMask, l: usize, truth: bool) {
        mask.0[l] = truth;
    }
    #[inline(always)]
    fn any(mask: LaneMask) -> bool {
        mask.0.iter().any(|&truth| truth)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        Lanes(per_lane!(0.0, l => self.0[l].abs()))
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        Lanes(per_lane!(0.0, l => self.0[l].sqrt()))
    }
    #[inline(always)]
    fn mul_add(self, a: Self, b: Self) -> Self {
        Lanes(per_lane!(0.0, l => self.0[l].mul_add(a.0[l], b.0[l])))
    }
    #[inline(always)]
    fn gt(self, other: Self) -> LaneMask {
        LaneMask(per_lane!(false, l => self.0[l] > other.0[l]))
    }
    #[inline(always)]
    fn ge(self, other: Self) -> LaneMask {
        LaneMask(per_lane!(false, l => self.0[l] >= other.0[l]))
    }
    #[inline(always)]
    fn le(self, other: Self) -> LaneMask {
        LaneMask(per_lane!(false, l => self.0[l] <= other.0[l]))
    }
    #[inline(always)]
    fn lt(self, other: Self) -> LaneMask {
        LaneMask(per_lane!(false, l => self.0[l] < other.0[l]))
    }
    #[inline(always)]
    fn select(mask: LaneMask, a: Self, b: Self) -> Self {
        Lanes(per_lane!(0.0, l => if mask.0[l] { a.0[l] } else { b.0[l] }))
    }
    #[inline(always)]
    fn flat(values: &[Self]) -> &[f64] {
        // SAFETY: `Lanes` is `repr(C)` with the one field `[f64; LANES]` at offset 0 and no
        // padding (size 64 = LANES · 8, asserted above).
        unsafe { flat_lanes(values) }
    }
    #[inline(always)]
    fn flat_mut(values: &mut [Self]) -> &mut [f64] {
        // SAFETY: as in `flat`.
        unsafe { flat_lanes_mut(values) }
    }
    type Array<const N: usize> = Vec<Lanes>;
    fn array<const N: usize>(values: &[Lanes]) -> Vec<Lanes> {
        values[..N].to_vec()
    }
}

/// The numbers of `values`, a slice of a lane type, as `LANES · len` contiguous f64s
/// borrowed for the same lifetime ([`Lane::flat`] of the eight-lane types).
///
/// # Safety
///
/// `L` must be `repr(C)` holding exactly [`LANES`] f64s' worth of initialised bits at offset
/// 0 with no padding (size `LANES · 8`, alignment a multiple of 8).
#[inline(always)]
pub(crate) unsafe fn flat_lanes<L>(values: &[L]) -> &[f64] {
    debug_assert_eq!(size_of::<L>(), LANES * size_of::<f64>());
    // SAFETY: the caller's layout guarantee makes `values` `LANES · len` f64s in a row.
    unsafe { std::slice::from_raw_parts(values.as_ptr().cast::<f64>(), values.len() * LANES) }
}

/// [`flat_lanes`], writable: the exclusive borrow of `values` is handed on whole.
///
/// # Safety
///
/// As for [`flat_lanes`]; moreover every bit pattern must be a valid `L`.
#[inline(always)]
pub(crate) unsafe fn flat_lanes_mut<L>(values: &mut [L]) -> &mut [f64] {
    debug_assert_eq!(size_of::<L>(), LANES * size_of::<f64>());
    // SAFETY: as in `flat_lanes`; the caller guarantees any f64 written is a valid `L` part.
    unsafe {
        std::slice::from_raw_parts_mut(values.as_mut_ptr().cast::<f64>(), values.len() * LANES)
    }
}

/// Σ_j a_j b_j, summed in order from −0.0 like `Iterator::sum` (so `f64` gives exactly
/// `companion::dot`).
#[inline(always)]
pub fn dot<T: Lane>(a: &[T], b: &[T]) -> T {
    let mut sum = T::splat(-0.0);
    for (&aj, &bj) in a.iter().zip(b) {
        sum += aj * bj;
    }
    sum
}

/// Σ_j a_j, summed in order from −0.0 like `Iterator::sum`.
#[inline(always)]
pub fn sum<T: Lane>(a: &[T]) -> T {
    let mut total = T::splat(-0.0);
    for &aj in a {
        total += aj;
    }
    total
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_lane_computes_what_f64_computes() {
        let a = Lanes::from_fn(|l| 0.1 * l as f64 - 0.3);
        let b = Lanes::from_fn(|l| 1.0 / (l as f64 + 0.7));
        let combined = (a * b + a) / (b - a * 3.0) + (-a).abs();
        for l in 0..LANES {
            let (x, y) = (a.lane(l), b.lane(l));
            let expected = (x * y + x) / (y - x * 3.0) + (-x).abs();
            assert_eq!(combined.lane(l).to_bits(), expected.to_bits(), "lane {l}");
        }
        let picked = Lanes::select(a.gt(b), a, b);
        for l in 0..LANES {
            assert_eq!(picked.lane(l), a.lane(l).max(b.lane(l)));
        }
        assert_eq!(
            dot(&[a, b], &[b, a]).lane(3),
            crate::linalg::companion::dot(&[a.lane(3), b.lane(3)], &[b.lane(3), a.lane(3)])
        );
    }
}
