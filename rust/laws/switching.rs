//! Switching and tuning (Narendra & Balakrishnan 1997): N identification models run in
//! parallel and the controller uses the one with the smallest performance index
//!
//! ```text
//! J_i(t) = c1 ‖e_i(t)‖² + c2 ∫₀ᵗ e^{−λ(t−τ)} ‖e_i(τ)‖² dτ
//! ```
//!
//! The integral is the state z_i with `ż_i = −λ z_i + ‖e_i‖²`, z_i(0) = 0, integrated with the
//! rest of the loop (`layout.rs` puts it last). After every step the switcher compares the
//! indices: it moves to the best model j only if `J_j + hysteresis < J_active` and at least
//! `dwell_time` has passed since the last switch (ties go to the lower index). The active
//! model is written into the state as one-hot weights α = e_active, so θ̂ = θ_active and
//! `u = (θ_m − θ_active)ᵀ x_p + r` come out of the bank's equations unchanged. With adaptive
//! models, [`Tuning`] says whether only the active one adapts or all of them do.

use crate::engine::lane::Lane;
use crate::engine::layout::Layout;
use crate::error::{require_nonnegative_number, Error, Result};

/// Which adaptive models adapt.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Tuning {
    /// Only the model in use is tuned (the others hold their parameters).
    Active,
    /// Every adaptive model adapts all the time (each is an identifier of its own).
    All,
}

/// The settings of switching and tuning (`controller.c1`, … in the spec).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SwitchingRule {
    /// Weight of the instantaneous error in J_i.
    pub c1: f64,
    /// Weight of the error integral in J_i.
    pub c2: f64,
    /// λ (1/s) of the integral's exponential forgetting, ż_i = −λ z_i + ‖e_i‖².
    pub forgetting: f64,
    /// Margin by which another model's J must be smaller to switch to it.
    pub hysteresis: f64,
    /// Least time (s) between two switches.
    pub dwell_time: f64,
    /// The model in use at t = 0.
    pub initial_model: usize,
    /// Which adaptive models adapt.
    pub tuning: Tuning,
}

impl SwitchingRule {
    /// Checks the rule for a bank of `n_models` models (field paths under `controller.`).
    pub fn validate(&self, n_models: usize) -> Result<()> {
        for (field, value) in [
            ("controller.c1", self.c1),
            ("controller.c2", self.c2),
            ("controller.forgetting", self.forgetting),
            ("controller.hysteresis", self.hysteresis),
            ("controller.dwell_time", self.dwell_time),
        ] {
            require_nonnegative_number(field, value)?;
        }
        if self.c1 == 0.0 && self.c2 == 0.0 {
            return Err(Error::config(
                "controller.c1",
                "expected c1 > 0 or c2 > 0 (the index would be zero for every model)",
            ));
        }
        if self.initial_model >= n_models {
            return Err(Error::config(
                "controller.initial_model",
                format!(
                    "expected an index below N = {n_models}, got {}",
                    self.initial_model
                ),
            ));
        }
        Ok(())
    }
}

/// The switching logic of one run.
#[derive(Debug, Clone)]
pub struct Switcher {
    c1: f64,
    c2: f64,
    hysteresis: f64,
    dwell_time: f64,
    /// The model in use.
    pub active: usize,
    last_switch: f64,
    /// Switches made so far.
    pub switches: usize,
    /// J_i of the last update, shape (N,).
    indices: Vec<f64>,
}

impl Switcher {
    pub fn new(rule: &SwitchingRule, n_models: usize) -> Self {
        Switcher {
            c1: rule.c1,
            c2: rule.c2,
            hysteresis: rule.hysteresis,
            dwell_time: rule.dwell_time,
            active: rule.initial_model,
            last_switch: 0.0,
            switches: 0,
            indices: vec![0.0; n_models],
        }
    }

    /// c1 and c2 of J_i = c1‖e_i‖² + c2 z_i.
    pub fn index_weights(&self) -> (f64, f64) {
        (self.c1, self.c2)
    }

    /// The margin by which another model's J must be smaller to switch to it.
    pub fn hysteresis(&self) -> f64 {
        self.hysteresis
    }

    /// Decides at step time `t` whether to switch, at state `x` with measurement noise
    /// `noise` (shape (n,)); returns the new active model if it did.
    pub fn update(&mut self, t: f64, layout: &Layout, x: &[f64], noise: &[f64]) -> Option<usize> {
        let mut indices = std::mem::take(&mut self.indices);
        performance_indices((self.c1, self.c2), layout, x, noise, &mut indices);
        let switched = self.decide(t, &indices);
        self.indices = indices;
        switched
    }

    /// Decides at step time `t` whether to switch, given this step's performance indices
    /// J_i (shape (N,), as [`performance_indices`] computes them); returns the new active
    /// model if it did.
    pub fn decide(&mut self, t: f64, indices: &[f64]) -> Option<usize> {
        let mut best = 0;
        for (i, &index) in indices.iter().enumerate() {
            if index < indices[best] {
                best = i;
            }
        }
        let better = indices[best] + self.hysteresis < indices[self.active];
        let dwelt = t - self.last_switch >= self.dwell_time;
        if best == self.active || !better || !dwelt {
            return None;
        }
        self.active = best;
        self.last_switch = t;
        self.switches += 1;
        Some(best)
    }

    /// Weight α_i of the one-hot weights α = e_active.
    pub fn weight(&self, i: usize) -> f64 {
        if i == self.active {
            1.0
        } else {
            0.0
        }
    }

    /// Writes one-hot weights α = e_active into ᾱ of `x`.
    pub fn write_weights(&self, layout: &Layout, x: &mut [f64]) {
        for (i, alpha) in x[layout.alpha_bar()].iter_mut().enumerate() {
            *alpha = self.weight(i);
        }
    }
}

/// The performance indices J_i = c1‖e_i‖² + c2 z_i, e_i = x_i − (x_p + ν), at state `x`
/// with measurement noise `noise` (shape (n,); zeros without noise) into `out` (shape (N,)).
///
/// Generic over the lane type: the single run's switcher calls it with `f64`, the ensemble
/// kernel with all its lanes at once; the operations and their order are the same, so every
/// lane gets its run's bits.
#[inline(always)]
pub fn performance_indices<T: Lane>(
    (c1, c2): (T, T),
    layout: &Layout,
    x: &[T],
    noise: &[T],
    out: &mut [T],
) {
    let n = layout.n;
    let x_p = &x[layout.x_p()];
    let integrals = &x[layout.performance_indices()];
    for (i, index) in out.iter_mut().enumerate() {
        let x_i = &x[layout.x_model(i)];
        let mut squared = T::splat(0.0);
        for j in 0..n {
            let e = x_i[j] - (x_p[j] + noise[j]);
            squared += e * e;
        }
        *index = c1 * squared + c2 * integrals[i];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn switcher(
        c1: f64,
        c2: f64,
        hysteresis: f64,
        dwell_time: f64,
        initial_model: usize,
        n_models: usize,
    ) -> Switcher {
        let rule = SwitchingRule {
            c1,
            c2,
            forgetting: 0.0,
            hysteresis,
            dwell_time,
            initial_model,
            tuning: Tuning::Active,
        };
        Switcher::new(&rule, n_models)
    }
    use crate::engine::layout::ControllerKind;

    /// n = 1, N = 2: [x_p | x_m | x_1 x_2 | θ_1 θ_2 | ᾱ | z_1 z_2].
    fn state(x_p: f64, x_models: [f64; 2], integrals: [f64; 2]) -> (Layout, Vec<f64>) {
        let layout = Layout::new(1, ControllerKind::Bank { n_models: 2 }).with_extra_states(0, 2);
        let mut x = vec![0.0; layout.dim()];
        x[0] = x_p;
        x[layout.x_models()].copy_from_slice(&x_models);
        x[layout.performance_indices()].copy_from_slice(&integrals);
        (layout, x)
    }

    #[test]
    fn switches_to_the_smaller_index_beyond_the_hysteresis() {
        let mut switcher = switcher(1.0, 1.0, 0.5, 0.0, 0, 2);
        // J = (1 + 1, 0.09 + 0.2): model 1 is better by more than 0.5.
        let (layout, x) = state(0.0, [1.0, 0.3], [1.0, 0.2]);
        assert_eq!(switcher.update(1.0, &layout, &x, &[0.0]), Some(1));
        assert_eq!(switcher.switches, 1);
        // J = (0.2, 0.29 + 0.2): model 0 is better, but by less than the margin.
        let (layout, x) = state(0.0, [0.0, 0.3], [0.2, 0.2]);
        assert_eq!(switcher.update(2.0, &layout, &x, &[0.0]), None);
        assert_eq!(switcher.active, 1);
    }

    #[test]
    fn dwell_time_holds_the_model() {
        let mut switcher = switcher(0.0, 1.0, 0.0, 1.5, 0, 2);
        let (layout, x) = state(0.0, [0.0, 0.0], [1.0, 0.0]);
        assert_eq!(switcher.update(1.0, &layout, &x, &[0.0]), None);
        assert_eq!(switcher.update(1.5, &layout, &x, &[0.0]), Some(1));
        let (layout, x) = state(0.0, [0.0, 0.0], [0.0, 1.0]);
        assert_eq!(switcher.update(2.0, &layout, &x, &[0.0]), None);
        assert_eq!(switcher.update(3.0, &layout, &x, &[0.0]), Some(0));
    }

    #[test]
    fn noise_enters_the_errors_and_weights_are_one_hot() {
        let mut switcher = switcher(1.0, 0.0, 0.0, 0.0, 0, 2);
        // Measured x_p = 0 + 1: e = (0 − 1, 1 − 1) so model 1 wins.
        let (layout, mut x) = state(0.0, [0.0, 1.0], [0.0, 0.0]);
        assert_eq!(switcher.update(0.1, &layout, &x, &[1.0]), Some(1));
        switcher.write_weights(&layout, &mut x);
        assert_eq!(x[layout.alpha_bar()], [0.0]);
    }
}
