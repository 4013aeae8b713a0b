//! Problem dimensions known at run time or at compile time.
//!
//! The vector field is written once, generic over [`Dims`]. With [`Dynamic`] the loop bounds are
//! read from memory; with [`Fixed`] they are constants, so the compiler unrolls the tiny loops
//! over n and N and drops the bounds checks. That is worth about 3× per step at the small sizes
//! of this problem (DESIGN.md §6), at the price of one monomorphised loop per listed size.

/// Plant order n and number of identification models N (0 for direct MRAC).
pub trait Dims: Copy + Send + Sync + 'static {
    fn n(&self) -> usize;
    fn n_models(&self) -> usize;

    /// States after the closed loop's own part: actuator and performance indices
    /// (`layout.rs`); always 0 for [`Fixed`].
    #[inline(always)]
    fn extra_states(&self) -> usize {
        0
    }

    /// Whether the scenario uses a robustness extra (disturbances, an actuator, a robust law,
    /// switching). Always false for [`Fixed`], so its loops carry none of their code: the
    /// extras run on [`FixedRobust`] and [`Dynamic`] only.
    #[inline(always)]
    fn robust(&self) -> bool {
        false
    }

    /// Length of the state vector (see `layout.rs`): 3n for direct MRAC (N = 0), else
    /// 2n + 2Nn + N − 1, plus the extra states. A constant for [`Fixed`], so loops over the
    /// state unroll.
    #[inline(always)]
    fn state_dim(&self) -> usize {
        let (n, m) = (self.n(), self.n_models());
        let base = if m == 0 {
            3 * n
        } else {
            2 * n + 2 * m * n + m - 1
        };
        base + self.extra_states()
    }
}

/// Sizes read at run time: any n, any N, any extra states; the only path for scenarios with
/// robustness extras.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Dynamic {
    pub n: usize,
    pub n_models: usize,
    pub extra_states: usize,
    pub robust: bool,
}

impl Dynamic {
    /// The sizes of a prepared scenario, extras included.
    pub fn of(prepared: &crate::model::scenario::Prepared) -> Self {
        Dynamic {
            n: prepared.n,
            n_models: prepared.layout.n_models(),
            extra_states: prepared.layout.extra_states(),
            robust: prepared.scenario.uses_robustness_extras(),
        }
    }
}

impl Dims for Dynamic {
    #[inline(always)]
    fn n(&self) -> usize {
        self.n
    }
    #[inline(always)]
    fn n_models(&self) -> usize {
        self.n_models
    }
    #[inline(always)]
    fn extra_states(&self) -> usize {
        self.extra_states
    }
    #[inline(always)]
    fn robust(&self) -> bool {
        self.robust
    }
}

/// Sizes fixed at compile time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Fixed<const N: usize, const M: usize>;

impl<const N: usize, const M: usize> Dims for Fixed<N, M> {
    #[inline(always)]
    fn n(&self) -> usize {
        N
    }
    #[inline(always)]
    fn n_models(&self) -> usize {
        M
    }
}

/// Sizes fixed at compile time for a scenario with robustness extras (disturbances, an
/// actuator, a robust law, switching): the loops over n and N unroll as for [`Fixed`], while
/// the extra states are counted at run time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FixedRobust<const N: usize, const M: usize> {
    pub extra_states: usize,
}

impl<const N: usize, const M: usize> Dims for FixedRobust<N, M> {
    #[inline(always)]
    fn n(&self) -> usize {
        N
    }
    #[inline(always)]
    fn n_models(&self) -> usize {
        M
    }
    #[inline(always)]
    fn extra_states(&self) -> usize {
        self.extra_states
    }
    #[inline(always)]
    fn robust(&self) -> bool {
        true
    }
}

/// Calls `$callback!` with the (n, N) sizes whose loops are compiled for fixed sizes — first
/// any `$extra` sizes, then the model banks common in the paper — so that the single-run loop
/// (`simulate.rs`, which adds direct MRAC's N = 0) and the ensemble kernel (`ensemble.rs`)
/// specialise the same list.
macro_rules! with_fixed_bank_sizes {
    ($callback:ident $(, $extra:tt)*) => {
        $callback!(
            $($extra,)*
            (1, 1),
            (2, 1),
            (3, 1),
            (4, 1),
            (1, 2),
            (2, 3),
            (2, 4),
            (3, 4),
            (3, 5),
            (4, 5)
        )
    };
}
pub(crate) use with_fixed_bank_sizes;
