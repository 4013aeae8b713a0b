//! Online accumulators updated at every integration step (not from the decimated record), so
//! that sweeps need no traces.
//!
//! The accumulator works on squared norms (no square root in the step loop); the bands are
//! compared squared as well, `‖θ̂ − θ_p‖² ≤ tol²·max(‖θ_p‖², 1)` and `‖e_c‖² ≤ tol²`, and
//! `mmac.reference` does the same so both agree on every boundary case.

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

/// Accumulates [`Metrics`] one step at a time.
#[derive(Debug, Clone)]
pub struct MetricsAccumulator {
    parameter_tolerance_squared: f64,
    tracking_tolerance_squared: f64,
    ise: f64,
    max_tracking_squared: f64,
    final_tracking_squared: f64,
    final_parameter_squared: f64,
    previous: Option<(f64, f64)>,
    last_parameter_exit: Option<f64>,
    last_tracking_exit: Option<f64>,
    parameter_inside: bool,
    tracking_inside: bool,
}

impl MetricsAccumulator {
    pub fn new(parameter_tolerance: f64, tracking_tolerance: f64) -> Self {
        MetricsAccumulator {
            parameter_tolerance_squared: parameter_tolerance * parameter_tolerance,
            tracking_tolerance_squared: tracking_tolerance * tracking_tolerance,
            ise: 0.0,
            max_tracking_squared: 0.0,
            final_tracking_squared: f64::NAN,
            final_parameter_squared: f64::NAN,
            previous: None,
            last_parameter_exit: None,
            last_tracking_exit: None,
            parameter_inside: false,
            tracking_inside: false,
        }
    }

    /// Takes the squared errors at step time `t`: ‖e_c‖², ‖θ̂ − θ_p‖² and ‖θ_p(t)‖².
    #[inline]
    pub fn update(
        &mut self,
        t: f64,
        tracking_squared: f64,
        parameter_squared: f64,
        theta_p_squared: f64,
    ) {
        if let Some((t_previous, squared_previous)) = self.previous {
            self.ise += 0.5 * (t - t_previous) * (tracking_squared + squared_previous);
        }
        self.previous = Some((t, tracking_squared));
        self.max_tracking_squared = self.max_tracking_squared.max(tracking_squared);
        self.final_tracking_squared = tracking_squared;
        self.final_parameter_squared = parameter_squared;

        self.parameter_inside =
            parameter_squared <= self.parameter_tolerance_squared * theta_p_squared.max(1.0);
        if !self.parameter_inside {
            self.last_parameter_exit = Some(t);
        }
        self.tracking_inside = tracking_squared <= self.tracking_tolerance_squared;
        if !self.tracking_inside {
            self.last_tracking_exit = Some(t);
        }
    }

    /// The metrics of a run that reached its final time (`completed`) or stopped early.
    pub fn finish(&self, completed: bool) -> Metrics {
        let convergence = |inside: bool, last_exit: Option<f64>| {
            if completed && inside {
                last_exit.unwrap_or(0.0)
            } else {
                f64::NAN
            }
        };
        Metrics {
            ise: self.ise,
            max_tracking_error: self.max_tracking_squared.sqrt(),
            final_tracking_error: self.final_tracking_squared.sqrt(),
            final_parameter_error: self.final_parameter_squared.sqrt(),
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
