//! Unmodeled actuator dynamics: the plant receives the commanded input through a lag that the
//! controller's design does not know about (the Rohrs-type robustness test).
//!
//! * first order, `τ u̇_a = u − u_a` (one state u_a);
//! * second order, `ü_a = ω² (u − u_a) − 2ζω u̇_a` (states u_a and u̇_a).
//!
//! The actuator starts at rest (u_a(0) = 0, u̇_a(0) = 0). Its states follow the closed loop's
//! in the state vector (`layout.rs`). A first-order lag with τ = 0 is no actuator at all: it
//! adds no state, so the run equals the one without it bit for bit.

use crate::engine::integrate::Method;
use crate::engine::lane::Lane;
use crate::error::{require_finite_scalar, Error, Result};

/// The actuator between the controller and the plant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Actuator {
    /// `τ u̇_a = u − u_a`; τ = 0 is no lag.
    FirstOrder { time_constant: f64 },
    /// `ü_a = ω² (u − u_a) − 2ζω u̇_a`.
    SecondOrder {
        natural_frequency: f64,
        damping: f64,
    },
}

impl Actuator {
    /// States the actuator adds (0 for a first-order lag of zero time constant).
    pub fn states(&self) -> usize {
        match self {
            Actuator::FirstOrder { time_constant } if *time_constant == 0.0 => 0,
            Actuator::FirstOrder { .. } => 1,
            Actuator::SecondOrder { .. } => 2,
        }
    }

    /// The actuator's eigenvalues (1/s) as `(re, im)`; the complex pair's upper member only.
    fn modes(&self) -> Vec<(f64, f64)> {
        match *self {
            Actuator::FirstOrder { time_constant } => vec![(-1.0 / time_constant, 0.0)],
            Actuator::SecondOrder {
                natural_frequency: omega,
                damping: zeta,
            } => {
                if zeta < 1.0 {
                    vec![(-zeta * omega, omega * (1.0 - zeta * zeta).sqrt())]
                } else {
                    // ω(ζ ± √(ζ² − 1)) written so that a huge ζ does not overflow ζ², and the
                    // slow mode as ω²/fast (their product), which does not cancel.
                    let fast = omega * zeta * (1.0 + (1.0 - 1.0 / (zeta * zeta)).sqrt());
                    vec![(-omega / fast * omega, 0.0), (-fast, 0.0)]
                }
            }
        }
    }

    /// Checks the numbers, and that the fixed step resolves the actuator's own modes (a lag
    /// faster than the step would make the integration, not the loop, unstable).
    pub fn validate(&self, dt: f64, method: Method) -> Result<()> {
        let field = match *self {
            Actuator::FirstOrder { time_constant } => {
                let field = "plant.actuator.time_constant";
                require_finite_scalar(field, time_constant)?;
                if time_constant < 0.0 {
                    return Err(Error::config(
                        field,
                        format!("expected a time constant >= 0, got {time_constant}"),
                    ));
                }
                if time_constant == 0.0 {
                    return Ok(());
                }
                field
            }
            Actuator::SecondOrder {
                natural_frequency,
                damping,
            } => {
                require_finite_scalar("plant.actuator.natural_frequency", natural_frequency)?;
                require_finite_scalar("plant.actuator.damping", damping)?;
                if natural_frequency <= 0.0 {
                    return Err(Error::config(
                        "plant.actuator.natural_frequency",
                        format!("expected a natural frequency > 0, got {natural_frequency}"),
                    ));
                }
                if damping <= 0.0 {
                    return Err(Error::config(
                        "plant.actuator.damping",
                        format!("expected a damping ratio > 0, got {damping}"),
                    ));
                }
                // Frequency and damping together set the modes.
                "plant.actuator"
            }
        };
        // The step must integrate the actuator's own modes stably: otherwise the integration,
        // not the loop, would be what goes unstable.
        for (re, im) in self.modes() {
            let factor = method.amplification((re * dt, im * dt));
            // NaN (a mode beyond f64's range) is refused too.
            if factor.is_nan() || factor > 1.0 {
                return Err(Error::config(
                    field,
                    format!(
                        "the fixed step dt = {dt} integrates the actuator's mode {re:.4e}{im:+.4e}i \
                         (1/s) unstably (amplification {factor:.4} per step > 1); use a smaller \
                         dt or a slower actuator"
                    ),
                ));
            }
        }
        Ok(())
    }

    /// The plant's input u_a from the actuator states `state` (shape (states,)), of one run
    /// or of lanes of runs sharing this actuator.
    #[inline(always)]
    pub fn output<T: Lane>(&self, state: &[T]) -> T {
        state[0]
    }

    /// The actuator's derivative under the commanded input `u`.
    #[inline(always)]
    pub fn derivative<T: Lane>(&self, u: T, state: &[T], out: &mut [T]) {
        match *self {
            Actuator::FirstOrder { time_constant } => {
                out[0] = (u - state[0]) / T::splat(time_constant);
            }
            Actuator::SecondOrder {
                natural_frequency: omega,
                damping: zeta,
            } => {
                out[0] = state[1];
                out[1] = (u - state[0]) * (omega * omega) - state[1] * (2.0 * zeta * omega);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn amplification_matches_the_stability_regions() {
        // RK4 reaches about -2.785 on the real axis and ±2.828i on the imaginary one.
        assert!(Method::Rk4.amplification((-2.78, 0.0)) < 1.0);
        assert!(Method::Rk4.amplification((-2.79, 0.0)) > 1.0);
        assert!(Method::Rk4.amplification((-1e-3, 2.8)) < 1.0);
        assert!(Method::Rk4.amplification((0.0, 2.9)) > 1.0);
        // Euler: the unit disc around -1, so a lightly damped mode needs ωh <= 2ζ.
        assert_eq!(Method::Euler.amplification((-1.0, 0.0)), 0.0);
        assert!(Method::Euler.amplification((-0.1, 1.0)) > 1.0);
        let underdamped = Actuator::SecondOrder {
            natural_frequency: 1000.0,
            damping: 0.1,
        };
        assert!(underdamped.validate(1e-3, Method::Euler).is_err());
        assert!(underdamped.validate(1e-4, Method::Euler).is_ok());
        assert!(underdamped.validate(1e-3, Method::Rk4).is_ok());
        // Modes beyond f64's range are refused, not waved through as NaN.
        for actuator in [
            Actuator::FirstOrder {
                time_constant: 1e-310,
            },
            Actuator::SecondOrder {
                natural_frequency: 1.0,
                damping: 1e160,
            },
            Actuator::SecondOrder {
                natural_frequency: 1e308,
                damping: 2.0,
            },
        ] {
            assert!(
                actuator.validate(1e-3, Method::Rk4).is_err(),
                "{actuator:?}"
            );
        }
        // A huge damping ratio is a slow mode, ω/(2ζ), and a fast one the step cannot follow.
        let modes = Actuator::SecondOrder {
            natural_frequency: 2.0,
            damping: 1e100,
        }
        .modes();
        assert!((modes[0].0 + 1e-100).abs() < 1e-112 && modes[1].0 == -4e100);
    }

    #[test]
    fn derivatives_follow_the_formulas() {
        let mut out = [0.0; 2];
        Actuator::FirstOrder { time_constant: 0.5 }.derivative(3.0, &[1.0], &mut out[..1]);
        assert_eq!(out[0], 4.0);
        let second = Actuator::SecondOrder {
            natural_frequency: 2.0,
            damping: 0.25,
        };
        second.derivative(3.0, &[1.0, 0.5], &mut out);
        // ü_a = 4 (3 − 1) − 2·0.25·2·0.5 = 7.5.
        assert_eq!(out, [0.5, 7.5]);
        assert_eq!(second.output(&[1.25, 9.0]), 1.25);
    }

    #[test]
    fn zero_lag_adds_no_state() {
        assert_eq!(Actuator::FirstOrder { time_constant: 0.0 }.states(), 0);
        assert_eq!(Actuator::FirstOrder { time_constant: 0.1 }.states(), 1);
        assert!(Actuator::FirstOrder { time_constant: 0.0 }
            .validate(1e-3, Method::Rk4)
            .is_ok());
    }

    #[test]
    fn validation_names_the_field() {
        let field = |actuator: Actuator| match actuator.validate(1e-3, Method::Rk4) {
            Err(Error::Configuration { field, .. }) => field,
            other => panic!("expected a configuration error, got {other:?}"),
        };
        assert_eq!(
            field(Actuator::FirstOrder {
                time_constant: -1.0
            }),
            "plant.actuator.time_constant"
        );
        // Faster than the step can follow.
        assert_eq!(
            field(Actuator::FirstOrder {
                time_constant: 1e-4
            }),
            "plant.actuator.time_constant"
        );
        assert_eq!(
            field(Actuator::SecondOrder {
                natural_frequency: 5000.0,
                damping: 0.5
            }),
            "plant.actuator"
        );
        assert_eq!(
            field(Actuator::SecondOrder {
                natural_frequency: 10.0,
                damping: 0.0
            }),
            "plant.actuator.damping"
        );
        assert_eq!(
            field(Actuator::SecondOrder {
                natural_frequency: -1.0,
                damping: 0.5
            }),
            "plant.actuator.natural_frequency"
        );
    }
}
