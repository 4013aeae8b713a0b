//! The after-step rules the ensemble kernel runs on all its lanes at once instead of lane by
//! lane: switching's performance indices and the projection of α onto the simplex.
//!
//! Lane by lane, an after-step rule costs an unpacking of the lane's state, a call into the
//! scalar code and a packing back, eight times per step: for these two rules that was more
//! than the step itself (a (2, 3) sweep with either ran at about 2.5× the plain one). Here the
//! arithmetic runs over the lanes (`switching::performance_indices`,
//! `constraint::project_lanes_onto_simplex`), with the scalar path's operations in the scalar
//! path's order, so every lane keeps its run's bits. Switching's decision also starts on all
//! lanes: the scalar decision's "is another model better by the hysteresis" test, which
//! fails in almost every step; only the lanes that pass it go through the per-lane decision
//! (which adds the dwell time), and that touches the lane's state only when it switches.
//! Other after-step operations (the algebraic estimator, or a rule combined with
//! one) keep the lane-by-lane path.

use crate::engine::after_step::{AfterStep, LawChanges};
use crate::engine::lane::{sum, Lane, LANES};
use crate::engine::layout::Layout;
use crate::laws::constraint::project_lanes_onto_simplex;
use crate::laws::switching::performance_indices;

/// One of the rules, with its per-lane numbers and scratch space.
pub(crate) enum LaneRule<T: Lane> {
    /// Switching and tuning: J_i of every lane at once, then the decision of each live lane
    /// that may switch.
    Switching {
        /// c1 and c2 of J_i = c1‖e_i‖² + c2 z_i, per lane.
        weights: (T, T),
        /// The margin another model's J must beat the active one's by, per lane.
        hysteresis: T,
        /// The model each lane's switcher uses, shape (lanes,): kept equal to the
        /// switcher's `active`, which changes only in `apply`.
        active: Vec<usize>,
        /// J_i, shape (N,).
        indices: Vec<T>,
        /// One lane's J_i, shape (N,).
        lane_indices: Vec<f64>,
    },
    /// The projection of α (ᾱ and α_N = 1 − Σᾱ) onto the simplex.
    Simplex {
        /// α, shape (N,).
        alpha: Vec<T>,
        /// Scratch space of the sort, shape (N,).
        sorted: Vec<T>,
    },
}

impl<T: Lane> LaneRule<T> {
    /// The rule that every lane's after-step operations consist of (the box clamp handed
    /// over), if it is one of these; `None` sends the kernel down the lane-by-lane path.
    pub(crate) fn for_lanes(after_steps: &[AfterStep], n_models: usize) -> Option<Self> {
        debug_assert_eq!(after_steps.len(), T::WIDTH);
        if after_steps.iter().all(AfterStep::switching_only) {
            let weights: Vec<(f64, f64)> = after_steps
                .iter()
                .map(|after| after.index_weights().unwrap_or_default())
                .collect();
            let hysteresis = T::from_fn(|l| after_steps[l].hysteresis().unwrap_or_default());
            Some(LaneRule::Switching {
                weights: (T::from_fn(|l| weights[l].0), T::from_fn(|l| weights[l].1)),
                hysteresis,
                active: after_steps
                    .iter()
                    .map(|after| after.active_model().unwrap_or_default())
                    .collect(),
                indices: vec![T::splat(0.0); n_models],
                lane_indices: vec![0.0; n_models],
            })
        } else if after_steps.iter().all(AfterStep::simplex_only) {
            Some(LaneRule::Simplex {
                alpha: vec![T::splat(0.0); n_models],
                sorted: vec![T::splat(0.0); n_models],
            })
        } else {
            None
        }
    }

    /// At t = 0, before the first step (what `AfterStep::start` does: the simplex).
    // Inlined, like everything the kernels call per step: a function of its own would be
    // compiled without the kernel's target features, and every `Avx2Lanes` operation in it
    // would become a call (callgrind: about 200 instructions per run-step for the simplex).
    #[inline(always)]
    pub(crate) fn start(&mut self, layout: &Layout, x: &mut [T]) {
        if let LaneRule::Simplex { alpha, sorted } = self {
            project_alpha(layout, x, (alpha, sorted), T::splat_mask(true));
        }
    }

    /// After the step that reached time `t`, on state `x` with the step's measurement noise
    /// `noise` (shape (n,), zeros without noise), for the lanes in `alive`; `changed(l, …)`
    /// receives what lane l's law must change.
    #[inline(always)]
    pub(crate) fn apply(
        &mut self,
        (t, layout): (f64, &Layout),
        (x, noise): (&mut [T], &[T]),
        (alive, after_steps): (T::Mask, &mut [AfterStep]),
        mut changed: impl FnMut(usize, LawChanges),
    ) {
        match self {
            LaneRule::Switching {
                weights,
                hysteresis,
                active,
                indices,
                lane_indices,
            } => {
                performance_indices(*weights, layout, x, noise, indices);
                let may_switch = better_than_active(indices, *hysteresis, active) & alive;
                if !T::any(may_switch) {
                    return;
                }
                let indices = T::flat(indices);
                for (l, after) in after_steps.iter_mut().enumerate() {
                    if !T::mask_lane(may_switch, l) {
                        continue;
                    }
                    for (i, index) in lane_indices.iter_mut().enumerate() {
                        *index = indices[i * LANES + l];
                    }
                    let Some(changes) = after.switch_on(t, lane_indices) else {
                        continue;
                    };
                    active[l] = after.active_model().unwrap_or_default();
                    let flat = T::flat_mut(x);
                    for (i, c) in layout.alpha_bar().enumerate() {
                        flat[c * LANES + l] = after.weight(i);
                    }
                    changed(l, changes);
                }
            }
            LaneRule::Simplex { alpha, sorted } => {
                project_alpha(layout, x, (alpha, sorted), alive);
            }
        }
    }
}

/// The lanes where the best model (the first smallest J_i) beats the active one by more than
/// the hysteresis, `J_best + hysteresis < J_active`: `Switcher::decide`'s test with its
/// operations, so a lane outside the mask is one whose switcher would not switch.
/// `indices` is J_i (shape (N,)), `active` each lane's model in use.
#[inline(always)]
fn better_than_active<T: Lane>(indices: &[T], hysteresis: T, active: &[usize]) -> T::Mask {
    let mut best = indices[0];
    for &index in &indices[1..] {
        best = T::select(index.lt(best), index, best);
    }
    let flat = T::flat(indices);
    let at_active = T::from_fn(|l| flat[active[l] * LANES + l]);
    (best + hysteresis).lt(at_active)
}

/// Projects all N weights of the lanes in `live` (ᾱ of the state and α_N = 1 − Σᾱ) onto
/// the simplex and writes ᾱ back, as `AfterStep`'s simplex projection does for one run.
#[inline(always)]
fn project_alpha<T: Lane>(
    layout: &Layout,
    x: &mut [T],
    (alpha, sorted): (&mut [T], &mut [T]),
    live: T::Mask,
) {
    let alpha_bar = &mut x[layout.alpha_bar()];
    let last = alpha.len() - 1;
    alpha[..last].copy_from_slice(alpha_bar);
    alpha[last] = T::splat(1.0) - sum(alpha_bar);
    project_lanes_onto_simplex(alpha, sorted, live);
    alpha_bar.copy_from_slice(&alpha[..last]);
}
