//! Where each part of the closed loop lives in the flat state vector.
//!
//! ```text
//! [ x_p (n) | x_m (n) | controller part ]
//! Direct:  controller part = k (n)
//! Bank:    controller part = x_1 … x_N (N·n) | θ_1 … θ_N (N·n) | ᾱ = α_1 … α_{N−1} (N−1)
//! ```
//!
//! Indirect MRAC is a bank of one adaptive model (no ᾱ). α_N = 1 − Σᾱ is not a state.
//!
//! Optional parts follow, in this order: the actuator's states (`actuator.rs`, 0–2), the
//! performance-index integrals z_1 … z_N of switching and tuning (`switching.rs`) and the
//! memory of the forgetting-factor α estimator (`laws/forgetting.rs`): M's upper triangle
//! row by row ((N−1)N/2 values) then v (N−1).

use std::ops::Range;

/// The controller structure, as far as the state layout cares.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ControllerKind {
    /// First level direct MRAC with gains k.
    Direct,
    /// N identification models (N = 1 for indirect MRAC).
    Bank { n_models: usize },
}

/// A bank's parts of a state (or derivative) vector: x_p, x_m, x_1 … x_N, θ_1 … θ_N, ᾱ.
pub struct BankParts<S> {
    pub x_p: S,
    pub x_m: S,
    pub x_models: S,
    pub thetas: S,
    pub alpha_bar: S,
}

/// Splits `x` (of any element type: f64 for one run, lanes for the ensemble) into the parts of
/// a bank of `n_models` models of order `n`, as [`Layout`] places them. Inlined into the sized
/// loops, where n and N are constants, so it is only address arithmetic.
#[inline(always)]
pub fn bank_parts<T>(x: &[T], n: usize, n_models: usize) -> BankParts<&[T]> {
    let (x_p, rest) = x.split_at(n);
    let (x_m, rest) = rest.split_at(n);
    let (x_models, rest) = rest.split_at(n_models * n);
    let (thetas, rest) = rest.split_at(n_models * n);
    BankParts {
        x_p,
        x_m,
        x_models,
        thetas,
        alpha_bar: &rest[..n_models - 1],
    }
}

/// [`bank_parts`] of a mutable vector (a derivative).
#[inline(always)]
pub fn bank_parts_mut<T>(x: &mut [T], n: usize, n_models: usize) -> BankParts<&mut [T]> {
    let (x_p, rest) = x.split_at_mut(n);
    let (x_m, rest) = rest.split_at_mut(n);
    let (x_models, rest) = rest.split_at_mut(n_models * n);
    let (thetas, rest) = rest.split_at_mut(n_models * n);
    BankParts {
        x_p,
        x_m,
        x_models,
        thetas,
        alpha_bar: &mut rest[..n_models - 1],
    }
}

/// Named ranges into the state vector.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Layout {
    pub n: usize,
    pub kind: ControllerKind,
    /// States of the actuator between controller and plant (0 without one).
    pub actuator_states: usize,
    /// Performance-index integrals of switching and tuning (N, or 0).
    pub index_states: usize,
    /// The forgetting-factor estimator's memory M (packed) and v ((N−1)N/2 + N − 1, or 0).
    pub memory_states: usize,
}

impl Layout {
    pub fn new(n: usize, kind: ControllerKind) -> Self {
        Layout {
            n,
            kind,
            actuator_states: 0,
            index_states: 0,
            memory_states: 0,
        }
    }

    /// The same layout with `actuator` actuator states and `indices` performance-index states
    /// appended.
    pub fn with_extra_states(self, actuator: usize, indices: usize) -> Self {
        Layout {
            actuator_states: actuator,
            index_states: indices,
            ..self
        }
    }

    /// The same layout with the forgetting-factor estimator's memory (M and v) appended.
    pub fn with_memory(self) -> Self {
        let unknowns = self.n_models().saturating_sub(1);
        Layout {
            memory_states: packed_len(unknowns) + unknowns,
            ..self
        }
    }

    /// Length of the closed loop's own part (everything before the optional states).
    pub fn base_dim(&self) -> usize {
        match self.kind {
            ControllerKind::Direct => 3 * self.n,
            ControllerKind::Bank { n_models } => 2 * self.n + 2 * n_models * self.n + n_models - 1,
        }
    }

    /// States after the closed loop's own part (actuator and performance indices).
    pub fn extra_states(&self) -> usize {
        self.actuator_states + self.index_states + self.memory_states
    }

    /// The actuator's states.
    pub fn actuator(&self) -> Range<usize> {
        let start = self.base_dim();
        start..start + self.actuator_states
    }

    /// The integrals z_1 … z_N of the performance indices.
    pub fn performance_indices(&self) -> Range<usize> {
        let start = self.base_dim() + self.actuator_states;
        start..start + self.index_states
    }

    /// The forgetting-factor estimator's memory: M's upper triangle row by row, then v.
    pub fn memory(&self) -> Range<usize> {
        let start = self.base_dim() + self.actuator_states + self.index_states;
        start..start + self.memory_states
    }

    /// Number of identification models (0 for direct MRAC).
    pub fn n_models(&self) -> usize {
        match self.kind {
            ControllerKind::Direct => 0,
            ControllerKind::Bank { n_models } => n_models,
        }
    }

    /// Length of the state vector.
    pub fn dim(&self) -> usize {
        self.base_dim() + self.extra_states()
    }

    pub fn x_p(&self) -> Range<usize> {
        0..self.n
    }

    pub fn x_m(&self) -> Range<usize> {
        self.n..2 * self.n
    }

    /// k of direct MRAC.
    pub fn gains(&self) -> Range<usize> {
        2 * self.n..3 * self.n
    }

    /// All model states x_1 … x_N, model i at `i·n` within.
    pub fn x_models(&self) -> Range<usize> {
        2 * self.n..(2 + self.n_models()) * self.n
    }

    /// State of model i.
    pub fn x_model(&self, i: usize) -> Range<usize> {
        let start = (2 + i) * self.n;
        start..start + self.n
    }

    /// All model parameters θ_1 … θ_N, model i at `i·n` within.
    pub fn theta_models(&self) -> Range<usize> {
        let start = (2 + self.n_models()) * self.n;
        start..start + self.n_models() * self.n
    }

    /// Parameters of model i.
    pub fn theta_model(&self, i: usize) -> Range<usize> {
        let start = (2 + self.n_models() + i) * self.n;
        start..start + self.n
    }

    /// ᾱ = (α_1, …, α_{N−1}); empty for N = 1.
    pub fn alpha_bar(&self) -> Range<usize> {
        let start = (2 + 2 * self.n_models()) * self.n;
        start..start + self.n_models().saturating_sub(1)
    }

    /// `e_i[j] = x_i[j] − x_p[j]`: component j of model i's identification error at state `x`.
    pub fn identification_error(&self, x: &[f64], i: usize, j: usize) -> f64 {
        x[self.x_model(i).start + j] - x[self.x_p().start + j]
    }

    /// Entry (j, i) of `E = [e_1 − e_N, …, e_{N−1} − e_N]` (shape n × (N−1)) at state `x`,
    /// formed as `e_i − e_N` like the paper (and `mmac.reference`).
    pub fn e_matrix_entry(&self, x: &[f64], j: usize, i: usize) -> f64 {
        let last = self.n_models() - 1;
        self.identification_error(x, i, j) - self.identification_error(x, last, j)
    }

    /// Values the trace holds per recorded time: time, x_p, x_m, θ̂, θ_p, u, and k (direct)
    /// or α and θ_1 … θ_N (banks).
    pub fn record_width(&self) -> usize {
        let controller_part = match self.kind {
            ControllerKind::Direct => self.n,
            // α, θ_1 … θ_N and, for N ≥ 2, the smallest singular value of E (counted even
            // when not recorded: the bound is on what a run may hold).
            ControllerKind::Bank { n_models } => {
                n_models + n_models * self.n + usize::from(n_models >= 2)
            }
        };
        // The active model of switching and tuning.
        let active = usize::from(self.index_states > 0);
        2 + 4 * self.n + controller_part + active
    }

    /// The name of state component `index`, e.g. `x_models[1][0]`, for error messages.
    pub fn describe(&self, index: usize) -> String {
        let n = self.n;
        let offset = |range: Range<usize>| index - range.start;
        if self.x_p().contains(&index) {
            return format!("x_p[{}]", offset(self.x_p()));
        }
        if self.x_m().contains(&index) {
            return format!("x_m[{}]", offset(self.x_m()));
        }
        if self.actuator().contains(&index) {
            return format!("actuator[{}]", offset(self.actuator()));
        }
        if self.performance_indices().contains(&index) {
            return format!("performance_index[{}]", offset(self.performance_indices()));
        }
        if self.memory().contains(&index) {
            let unknowns = self.n_models() - 1;
            let j = offset(self.memory());
            return match packed_entry(unknowns, j) {
                Some((row, column)) => format!("forgetting_M[{row}][{column}]"),
                None => format!("forgetting_v[{}]", j - packed_len(unknowns)),
            };
        }
        match self.kind {
            ControllerKind::Direct => format!("k[{}]", offset(self.gains())),
            ControllerKind::Bank { .. } => {
                if self.x_models().contains(&index) {
                    let j = offset(self.x_models());
                    format!("x_models[{}][{}]", j / n, j % n)
                } else if self.theta_models().contains(&index) {
                    let j = offset(self.theta_models());
                    format!("theta_models[{}][{}]", j / n, j % n)
                } else {
                    format!("alpha[{}]", offset(self.alpha_bar()))
                }
            }
        }
    }
}

/// Values in the upper triangle (diagonal included) of a k × k symmetric matrix.
pub const fn packed_len(k: usize) -> usize {
    k * (k + 1) / 2
}

/// Row and column of the `index`-th value of a packed upper triangle of a k × k matrix (row
/// by row: (0,0), (0,1), …, (0,k−1), (1,1), …), or `None` past its end.
pub fn packed_entry(k: usize, index: usize) -> Option<(usize, usize)> {
    let mut start = 0;
    for row in 0..k {
        let width = k - row;
        if index < start + width {
            return Some((row, row + index - start));
        }
        start += width;
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bank_ranges_tile_the_state_without_gaps() {
        let layout = Layout::new(2, ControllerKind::Bank { n_models: 3 });
        assert_eq!(layout.dim(), 2 * 2 + 2 * 3 * 2 + 2);
        let mut ranges = vec![layout.x_p(), layout.x_m()];
        ranges.extend((0..3).map(|i| layout.x_model(i)));
        ranges.extend((0..3).map(|i| layout.theta_model(i)));
        ranges.push(layout.alpha_bar());
        let mut next = 0;
        for range in ranges {
            assert_eq!(range.start, next);
            next = range.end;
        }
        assert_eq!(next, layout.dim());
        assert_eq!(layout.x_models(), 4..10);
        assert_eq!(layout.theta_models(), 10..16);
    }

    #[test]
    fn direct_and_indirect_layouts() {
        let direct = Layout::new(3, ControllerKind::Direct);
        assert_eq!(direct.dim(), 9);
        assert_eq!(direct.gains(), 6..9);
        let indirect = Layout::new(3, ControllerKind::Bank { n_models: 1 });
        assert_eq!(indirect.dim(), 12);
        assert!(indirect.alpha_bar().is_empty());
    }

    #[test]
    fn describe_names_every_part() {
        let layout = Layout::new(2, ControllerKind::Bank { n_models: 3 });
        let names: Vec<String> = (0..layout.dim()).map(|i| layout.describe(i)).collect();
        assert_eq!(names[0], "x_p[0]");
        assert_eq!(names[3], "x_m[1]");
        assert_eq!(names[7], "x_models[1][1]");
        assert_eq!(names[10], "theta_models[0][0]");
        assert_eq!(names[15], "theta_models[2][1]");
        assert_eq!(names[17], "alpha[1]");
        assert_eq!(Layout::new(1, ControllerKind::Direct).describe(2), "k[0]");
    }

    #[test]
    fn extra_states_follow_the_loop() {
        let layout = Layout::new(2, ControllerKind::Bank { n_models: 3 }).with_extra_states(2, 3);
        assert_eq!(layout.base_dim(), 18);
        assert_eq!(layout.actuator(), 18..20);
        assert_eq!(layout.performance_indices(), 20..23);
        assert_eq!(layout.dim(), 23);
        assert_eq!(layout.describe(19), "actuator[1]");
        assert_eq!(layout.describe(22), "performance_index[2]");
        let memory = Layout::new(2, ControllerKind::Bank { n_models: 4 }).with_memory();
        assert_eq!(memory.memory_states, 6 + 3);
        assert_eq!(memory.memory(), memory.base_dim()..memory.dim());
        let names: Vec<String> = memory.memory().map(|i| memory.describe(i)).collect();
        assert_eq!(names[0], "forgetting_M[0][0]");
        assert_eq!(names[2], "forgetting_M[0][2]");
        assert_eq!(names[3], "forgetting_M[1][1]");
        assert_eq!(names[5], "forgetting_M[2][2]");
        assert_eq!(names[6], "forgetting_v[0]");
        assert_eq!(names[8], "forgetting_v[2]");
        let direct = Layout::new(2, ControllerKind::Direct).with_extra_states(1, 0);
        assert_eq!(direct.actuator(), 6..7);
        assert_eq!(direct.describe(6), "actuator[0]");
    }
}
