//! Online accumulators updated at every integration step (not from the decimated record), so
//! that sweeps need no traces.
//!
//! The accumulator works on squared norms (no square root in the step loop); the bands are
//! compared squared as well, `‖θ̂ − θ_p‖² ≤ tol²·max(‖θ_p‖², 1)` and `‖e_c‖² ≤ tol²`, and
//! `mmac.reference` does the same so both agree on every boundary case.

use crate::engine::lane::Lane;

/// Scalar summaries of one run. Norms are Euclidean; times in seconds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Metrics {
    /// ∫‖e_c‖² dt by the trapezoidal rule over the step times.
    pub ise: f64,
    /// max over step times of ‖e_c‖.
    pub max_tracking_error: f64,
    /// ‖e_c‖ at the last step reached.
    pub final_tracking_error: f64,
    /// ‖θ̂ − θ_p‖ at the last step reached.
    pub final_parameter_error: f64,
    /// The last step time at which ‖θ̂ − θ_p(t)‖ > tol·max(‖θ_p(t)‖, 1): from then on the
    /// estimate stays in its band. 0 if it never left the band, NaN if it ends outside or the
    /// run failed.
    pub parameter_convergence_time: f64,
    /// The same for ‖e_c‖ > tracking tolerance.
    pub tracking_convergence_time: f64,
}

impl Metrics {
    /// The metrics' names (the fields of the Python layer's `mmac.Metrics`), in the order of
    /// [`Metrics::values`]: the one list both result conversions write.
    pub const NAMES: [&'static str; 6] = [
        "ise",
        "max_tracking_error",
        "final_tracking_error",
        "final_parameter_error",
        "parameter_convergence_time",
        "tracking_convergence_time",
    ];

    /// The metrics in the order of [`Metrics::NAMES`].
    pub fn values(&self) -> [f64; 6] {
        [
            self.ise,
            self.max_tracking_error,
            self.final_tracking_error,
            self.final_parameter_error,
            self.parameter_convergence_time,
            self.tracking_convergence_time,
        ]
    }
}

/// The metrics of one run (`T = f64`) or of lanes of runs, accumulated step by step with the
/// same arithmetic either way: "not yet" is NaN, and each update takes a mask of the lanes
/// still running (a diverged lane keeps its values). Everything is a select per lane, so the
/// lane version vectorises.
#[derive(Debug, Clone)]
pub struct MetricsAccumulator<T: Lane = f64> {
    parameter_tolerance_squared: T,
    tracking_tolerance_squared: T,
    ise: T,
    max_tracking_squared: T,
    final_tracking_squared: T,
    final_parameter_squared: T,
    /// The previous step time (NaN before the first update).
    previous_time: f64,
    previous_tracking_squared: T,
    last_parameter_exit: T,
    last_tracking_exit: T,
    parameter_inside: T::Mask,
    tracking_inside: T::Mask,
}

impl MetricsAccumulator<f64> {
    /// The accumulator of one run with its two bands.
    pub fn new(parameter_tolerance: f64, tracking_tolerance: f64) -> Self {
        Self::with_tolerances(parameter_tolerance, tracking_tolerance)
    }

    /// One step's squared errors at step time `t` (s).
    #[inline(always)]
    pub fn update(
        &mut self,
        t: f64,
        tracking_squared: f64,
        parameter_squared: f64,
        theta_p_squared: f64,
    ) {
        self.update_lanes(
            true,
            t,
            (tracking_squared, parameter_squared, theta_p_squared),
        );
    }

    /// The metrics; `completed` if the run reached the final time.
    pub fn finish(&self, completed: bool) -> Metrics {
        self.finish_lane(0, completed)
    }
}

impl<T: Lane> MetricsAccumulator<T> {
    /// The accumulator with the bands `‖θ̂ − θ_p‖ ≤ tol·max(‖θ_p‖, 1)` and `‖e_c‖ ≤ tol`, one
    /// tolerance per lane.
    pub fn with_tolerances(parameter_tolerance: T, tracking_tolerance: T) -> Self {
        let nan = T::splat(f64::NAN);
        MetricsAccumulator {
            parameter_tolerance_squared: parameter_tolerance * parameter_tolerance,
            tracking_tolerance_squared: tracking_tolerance * tracking_tolerance,
            ise: T::splat(0.0),
            max_tracking_squared: T::splat(0.0),
            final_tracking_squared: nan,
            final_parameter_squared: nan,
            previous_time: f64::NAN,
            previous_tracking_squared: nan,
            last_parameter_exit: nan,
            last_tracking_exit: nan,
            parameter_inside: T::splat_mask(false),
            tracking_inside: T::splat_mask(false),
        }
    }

    /// One step's squared errors ‖e_c‖², ‖θ̂ − θ_p‖², ‖θ_p‖² at step time `t` for the lanes
    /// in `live`.
    #[inline(always)]
    pub fn update_lanes(
        &mut self,
        live: T::Mask,
        t: f64,
        (tracking, parameter, theta_p_squared): (T, T, T),
    ) {
        let accumulate = !self.previous_time.is_nan();
        let step = t - self.previous_time;
        if accumulate {
            let ise = self.ise + (tracking + self.previous_tracking_squared) * (0.5 * step);
            self.ise = T::select(live, ise, self.ise);
        }
        self.previous_tracking_squared = T::select(live, tracking, self.previous_tracking_squared);
        // The compare-and-select maximum equals f64::max on the finite squares of a live lane.
        self.max_tracking_squared = T::select(
            live,
            tracking.max_by_compare(self.max_tracking_squared),
            self.max_tracking_squared,
        );
        self.final_tracking_squared = T::select(live, tracking, self.final_tracking_squared);
        self.final_parameter_squared = T::select(live, parameter, self.final_parameter_squared);
        let band = self.parameter_tolerance_squared * theta_p_squared.max_by_compare(T::splat(1.0));
        let parameter_inside = parameter.le(band);
        let tracking_inside = tracking.le(self.tracking_tolerance_squared);
        self.parameter_inside = (live & parameter_inside) | (!live & self.parameter_inside);
        self.tracking_inside = (live & tracking_inside) | (!live & self.tracking_inside);
        let time = T::splat(t);
        self.last_parameter_exit =
            T::select(live & !parameter_inside, time, self.last_parameter_exit);
        self.last_tracking_exit = T::select(live & !tracking_inside, time, self.last_tracking_exit);
        self.previous_time = t;
    }

    /// Lane `l`'s metrics; `completed` if it reached the final time.
    pub fn finish_lane(&self, l: usize, completed: bool) -> Metrics {
        let convergence = |inside: T::Mask, last_exit: T| {
            let last_exit = last_exit.lane(l);
            if completed && T::mask_lane(inside, l) {
                if last_exit.is_nan() {
                    0.0
                } else {
                    last_exit
                }
            } else {
                f64::NAN
            }
        };
        Metrics {
            ise: self.ise.lane(l),
            max_tracking_error: self.max_tracking_squared.lane(l).sqrt(),
            final_tracking_error: self.final_tracking_squared.lane(l).sqrt(),
            final_parameter_error: self.final_parameter_squared.lane(l).sqrt(),
            parameter_convergence_time: convergence(
                self.parameter_inside,
                self.last_parameter_exit,
            ),
            tracking_convergence_time: convergence(self.tracking_inside, self.last_tracking_exit),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trapezoid_ise_and_convergence_times() {
        let mut acc = MetricsAccumulator::new(0.1, 0.5);
        // ‖e_c‖ = 1, 1, 0.2, 0.2 at t = 0, 1, 2, 3; parameter error leaves the band at t = 1.
        let samples = [
            (0.0, 1.0, 0.0),
            (1.0, 1.0, 5.0),
            (2.0, 0.2, 0.05),
            (3.0, 0.2, 0.0),
        ];
        for (t, e, p) in samples {
            acc.update(t, e * e, p * p, 0.0);
        }
        let m = acc.finish(true);
        let expected_ise = 0.5 * (1.0 + 1.0) + 0.5 * (1.0 + 0.04) + 0.5 * (0.04 + 0.04);
        assert!((m.ise - expected_ise).abs() < 1e-15);
        assert_eq!(m.max_tracking_error, 1.0);
        assert!((m.final_tracking_error - 0.2).abs() < 1e-16);
        assert_eq!(m.tracking_convergence_time, 1.0);
        assert_eq!(m.parameter_convergence_time, 1.0);
        assert!(acc.finish(false).parameter_convergence_time.is_nan());
    }

    #[test]
    fn never_outside_is_zero_and_ending_outside_is_nan() {
        let mut acc = MetricsAccumulator::new(0.02, 1e-2);
        acc.update(0.0, 0.0, 0.0, 9.0);
        acc.update(1.0, 0.0, 1.0, 9.0);
        let m = acc.finish(true);
        assert_eq!(m.tracking_convergence_time, 0.0);
        assert!(m.parameter_convergence_time.is_nan());
    }

    #[test]
    fn the_parameter_band_is_relative_to_theta_p_but_at_least_absolute() {
        let mut acc = MetricsAccumulator::new(0.1, 1.0);
        acc.update(0.0, 0.0, 0.9f64.powi(2), 100.0); // |θ_p| = 10: band 1.0, inside
        assert!(acc.finish(true).parameter_convergence_time == 0.0);
        acc.update(1.0, 0.0, 0.2f64.powi(2), 0.01); // |θ_p| = 0.1: band 0.1, outside
        assert!(acc.finish(true).parameter_convergence_time.is_nan());
    }
}
