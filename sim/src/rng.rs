//! Seed derivation: every RNG in llpm-sim comes from `(seed, stream, index)`.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Stream id for env RNGs (reset draws and sensor noise).
pub const ENV_STREAM: u64 = 1;

/// Mixes `(seed, stream, index)` into one `u64` seed (SplitMix64 finaliser per input), so env
/// `i` of a [`crate::VecEnv`] gets the same seed whatever the thread count.
pub fn derive_seed(seed: u64, stream: u64, index: u64) -> u64 {
    let mut h = splitmix(seed ^ 0x6c6c_706d_7369_6d00);
    h = splitmix(h ^ stream);
    splitmix(h ^ index)
}

/// A `ChaCha8Rng` seeded from a `u64`, as every env uses.
pub fn env_rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

fn splitmix(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// One standard normal draw (Box–Muller, one of the pair), allocation free.
pub(crate) fn standard_normal(rng: &mut ChaCha8Rng) -> f64 {
    use rand::Rng;
    let u1: f64 = 1.0 - rng.random::<f64>(); // (0, 1]
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derived_seeds_differ_by_index_and_stream() {
        let a = derive_seed(7, ENV_STREAM, 0);
        assert_ne!(a, derive_seed(7, ENV_STREAM, 1));
        assert_ne!(a, derive_seed(7, 2, 0));
        assert_ne!(a, derive_seed(8, ENV_STREAM, 0));
        assert_eq!(a, derive_seed(7, ENV_STREAM, 0));
    }

    #[test]
    fn standard_normal_has_unit_moments() {
        let mut rng = env_rng(3);
        let n = 20000;
        let xs: Vec<f64> = (0..n).map(|_| standard_normal(&mut rng)).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        assert!(mean.abs() < 0.03, "{mean}");
        assert!((var - 1.0).abs() < 0.05, "{var}");
    }
}
