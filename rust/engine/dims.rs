//! Problem dimensions known at run time or at compile time.
//!
//! The vector field is written once, generic over [`Dims`]. With [`Dynamic`] the loop bounds are
//! read from memory; with [`Fixed`] they are constants, so the compiler unrolls the tiny loops
//! over n and N and drops the bounds checks. That is worth about 3× per step at the small sizes
//! of this problem (DESIGN.md §6), at the price of one monomorphised loop per listed size.

use crate::engine::lane::Lane;

/// Plant order n and number of identification models N (0 for direct MRAC).
pub trait Dims: Copy + Send + Sync + 'static {
    /// Room for n values, zeroed: `[T; N]` for fixed sizes (no more is cleared than used),
    /// [`Scratch`] otherwise.
    type PerOrder<T: Lane>: AsMut<[T]>;
    /// Room for N values, zeroed, likewise.
    type PerModel<T: Lane>: AsMut<[T]>;
    /// One state vector (see `integrate::System::State`): `T::Array<state_dim>` for
    /// [`Fixed`] (an array for one run), a `Vec` otherwise.
    type State<T: Lane>: AsRef<[T]> + AsMut<[T]> + Clone;

    fn n(&self) -> usize;
    fn n_models(&self) -> usize;
    /// n zeros, on the stack for fixed sizes and for n ≤ [`STACK_LEN`].
    fn per_order<T: Lane>(&self) -> Self::PerOrder<T>;
    /// N zeros, likewise.
    fn per_model<T: Lane>(&self) -> Self::PerModel<T>;
    /// A state vector holding the first [`Dims::state_dim`] of `values`.
    fn state<T: Lane>(&self, values: &[T]) -> Self::State<T>;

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
        state_len(self.n(), self.n_models()) + self.extra_states()
    }
}

/// The closed loop's state length without extra states (`layout.rs`): 3n for direct MRAC
/// (N = 0), else 2n + 2Nn + N − 1.
pub const fn state_len(n: usize, n_models: usize) -> usize {
    if n_models == 0 {
        3 * n
    } else {
        2 * n + 2 * n_models * n + n_models - 1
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
    type PerOrder<T: Lane> = Scratch<T>;
    type PerModel<T: Lane> = Scratch<T>;
    type State<T: Lane> = Vec<T>;

    #[inline(always)]
    fn n(&self) -> usize {
        self.n
    }
    #[inline(always)]
    fn n_models(&self) -> usize {
        self.n_models
    }
    #[inline(always)]
    fn per_order<T: Lane>(&self) -> Scratch<T> {
        Scratch::zeros(self.n)
    }
    #[inline(always)]
    fn per_model<T: Lane>(&self) -> Scratch<T> {
        Scratch::zeros(self.n_models)
    }
    fn state<T: Lane>(&self, values: &[T]) -> Vec<T> {
        values[..self.state_dim()].to_vec()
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

/// Sizes fixed at compile time. [`Dims`] is implemented for the sizes of [`fixed_sizes`]
/// only: one run's state is an array of exactly `state_len(N, M)` values, a length stable
/// Rust cannot compute from generic parameters.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Fixed<const N: usize, const M: usize>;

/// The [`Dims`] items of a type whose sizes are `$n` and `$m` (literals or const parameters).
macro_rules! compile_time_sizes {
    ($n:tt, $m:tt) => {
        type PerOrder<T: Lane> = [T; $n];
        type PerModel<T: Lane> = [T; $m];

        #[inline(always)]
        fn n(&self) -> usize {
            $n
        }
        #[inline(always)]
        fn n_models(&self) -> usize {
            $m
        }
        #[inline(always)]
        fn per_order<T: Lane>(&self) -> [T; $n] {
            [T::splat(0.0); $n]
        }
        #[inline(always)]
        fn per_model<T: Lane>(&self) -> [T; $m] {
            [T::splat(0.0); $m]
        }
    };
}

/// The sizes with loops compiled for them (direct MRAC's (n, 0) for n ≤ 4 and the model
/// banks common in the paper), handed to `$callback!` after its own arguments and a `;`.
/// [`with_dims`] dispatches on this list, and [`Fixed`] implements [`Dims`] for it.
macro_rules! fixed_sizes {
    ($callback:ident!($($args:tt)*)) => {
        $callback! {$($args)*;
            (1, 0), (2, 0), (3, 0), (4, 0),
            (1, 1), (2, 1), (3, 1), (4, 1), (1, 2), (2, 3), (2, 4), (3, 4), (3, 5), (4, 5)}
    };
}
pub(crate) use fixed_sizes;

macro_rules! impl_fixed {
    (; $(($n:literal, $m:literal)),*) => {$(
        impl Dims for Fixed<$n, $m> {
            compile_time_sizes!($n, $m);
            type State<T: Lane> = T::Array<{ state_len($n, $m) }>;

            fn state<T: Lane>(&self, values: &[T]) -> Self::State<T> {
                T::array::<{ state_len($n, $m) }>(values)
            }
        }
    )*};
}
fixed_sizes!(impl_fixed!());

/// Sizes fixed at compile time for a scenario with robustness extras (disturbances, an
/// actuator, a robust law, switching): the loops over n and N unroll as for [`Fixed`], while
/// the extra states are counted at run time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FixedRobust<const N: usize, const M: usize> {
    pub extra_states: usize,
}

impl<const N: usize, const M: usize> Dims for FixedRobust<N, M> {
    compile_time_sizes!(N, M);
    type State<T: Lane> = Vec<T>;

    fn state<T: Lane>(&self, values: &[T]) -> Vec<T> {
        values[..self.state_dim()].to_vec()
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

/// Sizes up to this keep [`Dynamic`]'s scratch vectors on the stack.
pub const STACK_LEN: usize = 16;

/// A zeroed scratch vector of a length known at run time: on the stack up to [`STACK_LEN`]
/// (so that the vector field's locals stay out of the allocator), on the heap beyond.
#[derive(Debug, Clone)]
pub enum Scratch<T> {
    Stack([T; STACK_LEN], usize),
    Heap(Vec<T>),
}

impl<T: Lane> Scratch<T> {
    #[inline(always)]
    fn zeros(len: usize) -> Self {
        let zero = T::splat(0.0);
        if len <= STACK_LEN {
            Scratch::Stack([zero; STACK_LEN], len)
        } else {
            Scratch::Heap(vec![zero; len])
        }
    }
}

impl<T> AsMut<[T]> for Scratch<T> {
    #[inline(always)]
    fn as_mut(&mut self) -> &mut [T] {
        match self {
            Scratch::Stack(values, len) => &mut values[..*len],
            Scratch::Heap(values) => values,
        }
    }
}

/// `$body` with `$dims` bound to the sizes of the prepared run `$prepared`: [`Fixed`] (or
/// [`FixedRobust`], with robustness extras) for the sizes of [`fixed_sizes`] and [`Dynamic`]
/// for any other. The single-run loop (`simulate.rs`) and the ensemble kernel (`ensemble.rs`) dispatch
/// through this one list. Robustness extras get loops of their own, so that the plain sized
/// loops carry none of their code.
macro_rules! with_dims {
    ($prepared:expr, $dims:ident => $body:expr) => {
        $crate::engine::dims::fixed_sizes!(with_dims!(@sizes $prepared, $dims => $body))
    };
    (@sizes $prepared:expr, $dims:ident => $body:expr; $(($n:literal, $m:literal)),*) => {{
        use $crate::engine::dims::{Dynamic, Fixed, FixedRobust};
        let prepared: &$crate::model::scenario::Prepared = $prepared;
        let sizes = (prepared.n, prepared.layout.n_models());
        if prepared.scenario.uses_robustness_extras() {
            let extra_states = prepared.layout.extra_states();
            match sizes {
                $(($n, $m) => {
                    let $dims = FixedRobust::<$n, $m> { extra_states };
                    $body
                })*
                _ => {
                    let $dims = Dynamic::of(prepared);
                    $body
                }
            }
        } else {
            match sizes {
                $(($n, $m) => {
                    let $dims = Fixed::<$n, $m>;
                    $body
                })*
                _ => {
                    let $dims = Dynamic::of(prepared);
                    $body
                }
            }
        }
    }};
}
pub(crate) use with_dims;
