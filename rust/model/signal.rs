//! Time functions evaluated inside the step loop.
//!
//! A [`Signal`] is an offset plus a linear combination of primitive waveforms,
//! `s(t) = offset + Σ_k coefficient_k · primitive_k(t)`. That form is closed under `+`, `−` and
//! scalar `*`, which is everything the Python `mmac.signals` algebra offers, so every signal a
//! user can build has exactly this representation. Evaluation order (offset first, then the
//! terms in order) is part of the contract: `mmac.reference` sums in the same order.

use crate::error::{require_finite, require_finite_scalar, Error, Result};

/// One waveform with unit amplitude (the amplitude lives in the term's coefficient).
#[derive(Debug, Clone, PartialEq)]
pub enum Primitive {
    /// sin(ω t + φ).
    Sine { omega: f64, phase: f64 },
    /// cos(ω t + φ).
    Cosine { omega: f64, phase: f64 },
    /// +1 on the first half of each period, −1 on the second, half-open: with
    /// `c = t/T + φ/2π`, +1 if `c − ⌊c⌋ < ½`. The phase φ (radians) shifts it like a sine's.
    Square { period: f64, phase: f64 },
    /// 0 before `t0`, 1 from `t0` on.
    Step { t0: f64 },
    /// Zero-order hold: `values[k]` on `[times[k], times[k+1])`, `values[0]` before the first
    /// time and the last value after the last time.
    Piecewise { times: Vec<f64>, values: Vec<f64> },
    /// Linear interpolation between the points, flat outside (like `numpy.interp`).
    Table { times: Vec<f64>, values: Vec<f64> },
}

/// `offset + Σ coefficient · primitive(t)`.
#[derive(Debug, Clone, PartialEq)]
pub struct Signal {
    pub offset: f64,
    pub terms: Vec<(f64, Primitive)>,
}

impl Signal {
    /// The constant signal `c`.
    pub fn constant(c: f64) -> Self {
        Signal {
            offset: c,
            terms: Vec::new(),
        }
    }

    /// A single term `coefficient · primitive(t)`.
    pub fn term(coefficient: f64, primitive: Primitive) -> Self {
        Signal {
            offset: 0.0,
            terms: vec![(coefficient, primitive)],
        }
    }

    /// `amplitude · sin(ω t + φ)`.
    pub fn sine(amplitude: f64, omega: f64, phase: f64) -> Self {
        Signal::term(amplitude, Primitive::Sine { omega, phase })
    }

    /// `amplitude · cos(ω t + φ)`.
    pub fn cosine(amplitude: f64, omega: f64, phase: f64) -> Self {
        Signal::term(amplitude, Primitive::Cosine { omega, phase })
    }

    /// Sum of two signals (terms concatenated in order).
    pub fn plus(mut self, other: Signal) -> Self {
        self.offset += other.offset;
        self.terms.extend(other.terms);
        self
    }

    /// Whether the signal does not depend on time (lets the step loop skip evaluation).
    pub fn is_constant(&self) -> bool {
        self.terms.is_empty()
    }

    /// The value at time `t` (seconds).
    #[inline]
    pub fn eval(&self, t: f64) -> f64 {
        let mut value = self.offset;
        for (coefficient, primitive) in &self.terms {
            value += coefficient * primitive.eval(t);
        }
        value
    }

    /// Checks every number and table; `field` is the dotted path used in error messages.
    pub fn validate(&self, field: &str) -> Result<()> {
        require_finite_scalar(&format!("{field}.offset"), self.offset)?;
        for (k, (coefficient, primitive)) in self.terms.iter().enumerate() {
            let path = format!("{field}.terms[{k}]");
            require_finite_scalar(&format!("{path}.coefficient"), *coefficient)?;
            primitive.validate(&path)?;
        }
        Ok(())
    }
}

impl Primitive {
    /// The value at time `t` (seconds).
    #[inline]
    pub fn eval(&self, t: f64) -> f64 {
        match self {
            Primitive::Sine { omega, phase } => (omega * t + phase).sin(),
            Primitive::Cosine { omega, phase } => (omega * t + phase).cos(),
            Primitive::Square { period, phase } => {
                let cycles = t / period + phase / std::f64::consts::TAU;
                if cycles - cycles.floor() < 0.5 {
                    1.0
                } else {
                    -1.0
                }
            }
            Primitive::Step { t0 } => {
                if t >= *t0 {
                    1.0
                } else {
                    0.0
                }
            }
            Primitive::Piecewise { times, values } => values[segment_start(times, t)],
            Primitive::Table { times, values } => interpolate(times, values, t),
        }
    }

    /// Checks the primitive's numbers and table; `path` is the dotted path of the primitive
    /// (`reference_input.terms[0]`, or `square` for a primitive built on its own).
    pub fn validate(&self, path: &str) -> Result<()> {
        match self {
            Primitive::Sine { omega, phase } | Primitive::Cosine { omega, phase } => {
                require_finite_scalar(&format!("{path}.omega"), *omega)?;
                require_finite_scalar(&format!("{path}.phase"), *phase)
            }
            Primitive::Square { period, phase } => {
                require_finite_scalar(&format!("{path}.phase"), *phase)?;
                if period.is_finite() && *period > 0.0 {
                    Ok(())
                } else {
                    Err(Error::config(
                        format!("{path}.period"),
                        format!("expected a positive finite period, got {period}"),
                    ))
                }
            }
            Primitive::Step { t0 } => require_finite_scalar(&format!("{path}.t0"), *t0),
            Primitive::Piecewise { times, values } | Primitive::Table { times, values } => {
                validate_table(path, times, values)
            }
        }
    }
}

/// How many grid points an oscillator may advance by rotation before it is re-anchored on an
/// exact `sin`/`cos`: bounds the drift of the recurrence to a few hundred ulps.
const REANCHOR_EVERY: u64 = 512;

/// A signal evaluated on the half-step grid `t_j ≈ j·h/2` of a fixed-step run, in increasing
/// `j`. Sine and cosine terms advance by rotation — `(sin, cos)(θ + ωh/2)` from
/// `(sin, cos)(θ)` with four multiplications — instead of calling `sin`, which costs more than
/// the whole vector field at small sizes; every `REANCHOR_EVERY` grid points, and whenever a
/// point is not the next one or the one after, they are evaluated exactly at the true time.
/// The values agree with [`Signal::eval`] to about ω·t·1e-16, the rounding error `sin(ωt)`
/// itself carries (the oscillators are summed before the other terms); other primitives are
/// evaluated directly.
#[derive(Debug, Clone)]
pub struct GridSignal {
    offset: f64,
    oscillators: Vec<Oscillator>,
    others: Vec<(f64, Primitive)>,
    /// Grid index of the last evaluation (`u64::MAX` before the first).
    index: u64,
}

/// How an oscillator gets from the last grid point to the requested one.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Advance {
    Stay,
    RotateOnce,
    RotateTwice,
    Exact,
}

#[derive(Debug, Clone)]
struct Oscillator {
    omega: f64,
    phase: f64,
    /// The term is `sin_weight·sin θ + cos_weight·cos θ` (one of them zero), branch-free.
    sin_weight: f64,
    cos_weight: f64,
    /// (sin, cos) of the rotation by one grid spacing, ωh/2, and by two, ωh.
    rotation_one: (f64, f64),
    rotation_two: (f64, f64),
    /// (sin, cos) of the angle at the last grid point.
    sin: f64,
    cos: f64,
}

impl Oscillator {
    #[inline(always)]
    fn value(&mut self, advance: Advance, t: f64) -> f64 {
        let (sin, cos) = match advance {
            Advance::Stay => (self.sin, self.cos),
            Advance::RotateOnce => rotate(self.sin, self.cos, self.rotation_one),
            Advance::RotateTwice => rotate(self.sin, self.cos, self.rotation_two),
            Advance::Exact => (self.omega * t + self.phase).sin_cos(),
        };
        self.sin = sin;
        self.cos = cos;
        self.sin_weight * sin + self.cos_weight * cos
    }
}

/// (sin, cos)(θ + δ) from (sin, cos)(θ) and (sin δ, cos δ).
#[inline(always)]
fn rotate(sin: f64, cos: f64, (sin_delta, cos_delta): (f64, f64)) -> (f64, f64) {
    (
        sin * cos_delta + cos * sin_delta,
        cos * cos_delta - sin * sin_delta,
    )
}

impl GridSignal {
    /// Prepares `signal` for a run with step `h` (s).
    pub fn new(signal: &Signal, h: f64) -> Self {
        let mut oscillators = Vec::new();
        let mut others = Vec::new();
        for (coefficient, primitive) in &signal.terms {
            match primitive {
                Primitive::Sine { omega, phase } | Primitive::Cosine { omega, phase } => {
                    let is_cosine = matches!(primitive, Primitive::Cosine { .. });
                    oscillators.push(Oscillator {
                        omega: *omega,
                        phase: *phase,
                        sin_weight: if is_cosine { 0.0 } else { *coefficient },
                        cos_weight: if is_cosine { *coefficient } else { 0.0 },
                        rotation_one: (0.5 * omega * h).sin_cos(),
                        rotation_two: (omega * h).sin_cos(),
                        sin: 0.0,
                        cos: 1.0,
                    })
                }
                other => others.push((*coefficient, other.clone())),
            }
        }
        GridSignal {
            offset: signal.offset,
            oscillators,
            others,
            index: u64::MAX,
        }
    }

    /// The value at grid point `j`, whose exact time is `t` (s).
    #[inline(always)]
    pub fn value(&mut self, j: u64, t: f64) -> f64 {
        let step = j.wrapping_sub(self.index);
        let anchor = j % REANCHOR_EVERY;
        let advance = match step {
            0 => Advance::Stay,
            1 if anchor != 0 => Advance::RotateOnce,
            2 if anchor > 1 => Advance::RotateTwice,
            _ => Advance::Exact,
        };
        self.index = j;
        let mut value = self.offset;
        for oscillator in &mut self.oscillators {
            value += oscillator.value(advance, t);
        }
        for (coefficient, primitive) in &self.others {
            value += coefficient * primitive.eval(t);
        }
        value
    }
}

/// Index k of the segment `[times[k], times[k+1])` holding `t`; 0 before the first time.
#[inline]
fn segment_start(times: &[f64], t: f64) -> usize {
    // partition_point: the number of times ≤ t.
    times.partition_point(|&s| s <= t).saturating_sub(1)
}

/// Linear interpolation, flat outside `[times[0], times[last]]`.
#[inline]
fn interpolate(times: &[f64], values: &[f64], t: f64) -> f64 {
    let last = times.len() - 1;
    if t <= times[0] {
        return values[0];
    }
    if t >= times[last] {
        return values[last];
    }
    let k = segment_start(times, t);
    let fraction = (t - times[k]) / (times[k + 1] - times[k]);
    values[k] + fraction * (values[k + 1] - values[k])
}

fn validate_table(path: &str, times: &[f64], values: &[f64]) -> Result<()> {
    if times.is_empty() {
        return Err(Error::config(
            format!("{path}.times"),
            "expected at least one point, got shape (0,)",
        ));
    }
    if times.len() != values.len() {
        return Err(Error::config(
            format!("{path}.values"),
            format!(
                "expected shape ({},) to match times, got shape ({},)",
                times.len(),
                values.len()
            ),
        ));
    }
    require_finite(&format!("{path}.times"), times)?;
    require_finite(&format!("{path}.values"), values)?;
    if let Some(k) = times.windows(2).position(|w| w[1] <= w[0]) {
        return Err(Error::config(
            format!("{path}.times"),
            format!(
                "expected strictly increasing times, got times[{}] = {} after times[{k}] = {}",
                k + 1,
                times[k + 1],
                times[k]
            ),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-14 * (1.0 + b.abs())
    }

    #[test]
    fn sine_and_cosine_values() {
        let s = Signal::sine(10.0, 1.0, 0.0).plus(Signal::sine(5.0, 3.0, 0.0));
        assert!(close(s.eval(0.0), 0.0));
        assert!(close(s.eval(PI / 2.0), 10.0 - 5.0));
        let c = Signal::cosine(2.0, 2.0, PI / 2.0);
        assert!(close(c.eval(0.0), 0.0));
        assert!(close(c.eval(PI / 4.0), -2.0));
    }

    #[test]
    fn square_wave_is_zero_mean_and_switches_at_half_period() {
        let sq = Primitive::Square {
            period: 40.0,
            phase: 0.0,
        };
        assert_eq!(sq.eval(0.0), 1.0);
        assert_eq!(sq.eval(19.999), 1.0);
        assert_eq!(sq.eval(20.0), -1.0);
        assert_eq!(sq.eval(39.999), -1.0);
        assert_eq!(sq.eval(40.0), 1.0);
        assert_eq!(sq.eval(-1.0), -1.0);
        let mean: f64 = (0..4000).map(|k| sq.eval(k as f64 * 0.01)).sum::<f64>() / 4000.0;
        assert!(mean.abs() < 1e-12);
        // A phase of π moves the wave by half a period.
        let shifted = Primitive::Square {
            period: 40.0,
            phase: PI,
        };
        assert_eq!(shifted.eval(0.0), -1.0);
        assert_eq!(shifted.eval(20.5), 1.0);
    }

    #[test]
    fn step_and_offset() {
        let s = Signal::constant(3.0).plus(Signal::term(-2.0, Primitive::Step { t0: 1.0 }));
        assert_eq!(s.eval(0.999), 3.0);
        assert_eq!(s.eval(1.0), 1.0);
        assert!(!s.is_constant());
        assert!(Signal::constant(1.0).is_constant());
    }

    #[test]
    fn piecewise_holds_and_table_interpolates() {
        let times = vec![0.0, 1.0, 3.0];
        let values = vec![2.0, -1.0, 4.0];
        let zoh = Primitive::Piecewise {
            times: times.clone(),
            values: values.clone(),
        };
        assert_eq!(zoh.eval(-5.0), 2.0);
        assert_eq!(zoh.eval(0.0), 2.0);
        assert_eq!(zoh.eval(0.99), 2.0);
        assert_eq!(zoh.eval(1.0), -1.0);
        assert_eq!(zoh.eval(2.9), -1.0);
        assert_eq!(zoh.eval(3.0), 4.0);
        assert_eq!(zoh.eval(1e9), 4.0);
        let table = Primitive::Table { times, values };
        assert_eq!(table.eval(-1.0), 2.0);
        assert!(close(table.eval(0.5), 0.5));
        assert!(close(table.eval(2.0), 1.5));
        assert_eq!(table.eval(3.0), 4.0);
        assert_eq!(table.eval(10.0), 4.0);
        let single = Primitive::Table {
            times: vec![1.0],
            values: vec![7.0],
        };
        assert_eq!(single.eval(0.0), 7.0);
        assert_eq!(single.eval(2.0), 7.0);
    }

    #[test]
    fn grid_signal_agrees_with_exact_evaluation() {
        let signal = Signal::sine(10.0, 1.0, 0.3)
            .plus(Signal::cosine(5.0, 3.0, -1.0))
            .plus(Signal::term(
                2.0,
                Primitive::Square {
                    period: 4.0,
                    phase: 0.0,
                },
            ))
            .plus(Signal::constant(0.5));
        let h = 1e-3;
        let mut grid = GridSignal::new(&signal, h);
        let mut worst: f64 = 0.0;
        // The RK4 pattern: j = 2k+1 and 2k+2 for k = 0, 1, …, then Euler's pattern (every
        // second point), then a jump back to the start (re-anchored exactly).
        assert_eq!(grid.value(0, 0.0), signal.eval(0.0));
        for k in 0..100_000u64 {
            let t = k as f64 * h;
            let t_next = (k + 1) as f64 * h;
            let mid = t + 0.5 * (t_next - t);
            worst = worst.max((grid.value(2 * k + 1, mid) - signal.eval(mid)).abs());
            worst = worst.max((grid.value(2 * k + 2, t_next) - signal.eval(t_next)).abs());
        }
        for k in 100_000..110_000u64 {
            let t_next = (k + 1) as f64 * h;
            worst = worst.max((grid.value(2 * k + 2, t_next) - signal.eval(t_next)).abs());
        }
        assert_eq!(grid.value(0, 0.0), signal.eval(0.0));
        assert!(worst < 1e-11, "largest deviation {worst:e}");
    }

    #[test]
    fn validation_names_the_field() {
        let bad = Signal::term(
            1.0,
            Primitive::Table {
                times: vec![0.0, 2.0, 1.0],
                values: vec![0.0, 1.0, 2.0],
            },
        );
        match bad.validate("reference_input") {
            Err(Error::Configuration { field, message }) => {
                assert_eq!(field, "reference_input.terms[0].times");
                assert!(message.contains("strictly increasing"), "{message}");
            }
            other => panic!("unexpected {other:?}"),
        }
        let nan = Signal::term(f64::NAN, Primitive::Step { t0: 0.0 });
        assert!(matches!(
            nan.validate("s"),
            Err(Error::Configuration { .. })
        ));
        let square = Signal::term(
            1.0,
            Primitive::Square {
                period: 0.0,
                phase: 0.0,
            },
        );
        assert!(matches!(
            square.validate("s"),
            Err(Error::Configuration { .. })
        ));
    }
}
