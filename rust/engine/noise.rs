//! Measurement noise: the controller and every identifier see `x_p + ν` instead of `x_p`.
//!
//! ν is Gaussian with the given standard deviation per component, drawn once per integration
//! step (held over that step's RK4 stages) from xoshiro256++ seeded by SplitMix64
//! (`rand_xoshiro`'s `seed_from_u64`), turned into normals by the Box–Muller transform:
//! for two successive outputs a, b, with `u = 1 − (a >> 11)·2⁻⁵³ ∈ (0, 1]` and
//! `v = (b >> 11)·2⁻⁵³`, the pair `√(−2 ln u)·(cos 2πv, sin 2πv)`; components take the values
//! in order, the second of a pair before a new pair is drawn. `mmac.reference` implements the
//! same, so both backends draw the same stream.

use rand_xoshiro::rand_core::{RngCore, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

/// 2⁻⁵³: a 53-bit integer times this is a double in [0, 1).
const UNIT: f64 = 1.0 / (1u64 << 53) as f64;

/// A seeded source of Gaussian measurement noise for an n-state plant.
#[derive(Debug, Clone)]
pub struct NoiseSource {
    rng: Xoshiro256PlusPlus,
    std: Vec<f64>,
    spare: Option<f64>,
}

impl NoiseSource {
    /// Noise with standard deviations `std` (one per state component) from `seed`.
    pub fn new(std: &[f64], seed: u64) -> Self {
        NoiseSource {
            rng: Xoshiro256PlusPlus::seed_from_u64(seed),
            std: std.to_vec(),
            spare: None,
        }
    }

    /// One standard normal value.
    fn standard_normal(&mut self) -> f64 {
        if let Some(value) = self.spare.take() {
            return value;
        }
        let u = 1.0 - (self.rng.next_u64() >> 11) as f64 * UNIT;
        let v = (self.rng.next_u64() >> 11) as f64 * UNIT;
        let radius = (-2.0 * u.ln()).sqrt();
        let angle = 2.0 * std::f64::consts::PI * v;
        self.spare = Some(radius * angle.sin());
        radius * angle.cos()
    }

    /// Writes the next sample ν (one value per component, `std[j]` times a standard normal)
    /// into `out`.
    pub fn sample(&mut self, out: &mut [f64]) {
        for (j, value) in out.iter_mut().enumerate() {
            *value = self.std[j] * self.standard_normal();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_stream_is_xoshiro256plusplus_from_splitmix64() {
        // The first outputs for seed 42, as mmac.reference computes them.
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(42);
        assert_eq!(rng.next_u64(), 15021278609987233951);
        assert_eq!(rng.next_u64(), 5881210131331364753);
    }

    #[test]
    fn samples_have_the_requested_spread_and_repeat_with_the_seed() {
        let mut a = NoiseSource::new(&[2.0, 0.5], 7);
        let mut b = NoiseSource::new(&[2.0, 0.5], 7);
        let (mut sa, mut sb) = ([0.0; 2], [0.0; 2]);
        let (mut sum, mut sum_squares) = ([0.0; 2], [0.0; 2]);
        let count = 100_000;
        for _ in 0..count {
            a.sample(&mut sa);
            b.sample(&mut sb);
            assert_eq!(sa, sb);
            for j in 0..2 {
                sum[j] += sa[j];
                sum_squares[j] += sa[j] * sa[j];
            }
        }
        for (j, std) in [2.0, 0.5].iter().enumerate() {
            let mean = sum[j] / count as f64;
            let variance = sum_squares[j] / count as f64 - mean * mean;
            assert!(
                mean.abs() < 5.0 * std / (count as f64).sqrt(),
                "mean {mean}"
            );
            assert!(
                (variance.sqrt() / std - 1.0).abs() < 0.02,
                "std {}",
                variance.sqrt()
            );
        }
    }
}
