//! Deterministic randomness: seeded streams and smooth noise fields.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A seeded stream; `stream` separates independent uses of one seed so
/// adding a draw in one place does not shift every other.
pub fn rng(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(stream);
    r
}

/// SplitMix64: a stateless hash for per-cell texture noise.
pub fn hash64(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^ (x >> 31)
}

/// Uniform in [0, 1) from a hash.
pub fn hash_unit(x: u64) -> f64 {
    (hash64(x) >> 11) as f64 / (1u64 << 53) as f64
}

/// Value noise: random values on a lattice of spacing `scale` (m),
/// smoothly interpolated; range about [-1, 1].
#[derive(Clone, Debug)]
pub struct ValueNoise {
    seed: u64,
    scale: f64,
}

impl ValueNoise {
    pub fn new(seed: u64, scale: f64) -> Self {
        Self { seed, scale }
    }

    fn lattice(&self, i: i64, j: i64) -> f64 {
        let key = self.seed
            ^ (i as u64).wrapping_mul(0x1000_0000_01B3)
            ^ (j as u64).wrapping_mul(0x9E37_79B9);
        hash_unit(key) * 2.0 - 1.0
    }

    pub fn at(&self, x: f64, y: f64) -> f64 {
        let (u, v) = (x / self.scale, y / self.scale);
        let (i, j) = (u.floor() as i64, v.floor() as i64);
        let (fu, fv) = (u - u.floor(), v - v.floor());
        let s = |t: f64| t * t * (3.0 - 2.0 * t);
        let (su, sv) = (s(fu), s(fv));
        let a = self.lattice(i, j) * (1.0 - su) + self.lattice(i + 1, j) * su;
        let b = self.lattice(i, j + 1) * (1.0 - su) + self.lattice(i + 1, j + 1) * su;
        a * (1.0 - sv) + b * sv
    }
}

/// A sample of `Rng::random_range` over an inclusive pair, for config ranges.
pub fn in_range<R: Rng>(rng: &mut R, range: [f64; 2]) -> f64 {
    if range[1] <= range[0] {
        range[0]
    } else {
        rng.random_range(range[0]..range[1])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_are_reproducible_and_distinct() {
        let a: Vec<u32> = (0..4).map(|_| rng(7, 1).random()).collect();
        let b: Vec<u32> = (0..4).map(|_| rng(7, 1).random()).collect();
        assert_eq!(a, b);
        let mut r1 = rng(7, 1);
        let mut r2 = rng(7, 2);
        assert_ne!(r1.random::<u64>(), r2.random::<u64>());
    }

    #[test]
    fn value_noise_is_continuous_and_bounded() {
        let n = ValueNoise::new(3, 0.05);
        let mut prev = n.at(0.0, 0.1);
        for k in 1..1000 {
            let v = n.at(k as f64 * 1e-4, 0.1);
            assert!(v.abs() <= 1.0);
            assert!((v - prev).abs() < 0.02);
            prev = v;
        }
    }
}
