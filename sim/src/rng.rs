//! Seed derivation: every RNG of llpm comes from `(seed, stream, index)` by [`derive_seed`],
//! with `stream` one of the table [`streams`].

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The RNG streams of the whole workspace, one table so that no two RNGs share a stream:
/// pass one as the `stream` of [`derive_seed`]. The values are those the code used before the
/// table; changing one changes results.
///
/// Besides these, an actor's own seed is `derive_seed(seed, actor_id, 0)`
/// (`actors/src/actor.rs`): the actor id serves as its stream.
pub mod streams {
    /// Env RNGs (reset draws and sensor noise): env `i` of a [`crate::VecEnv`] seeded with
    /// `seed` draws from `(seed, ENV_STREAM, i)`; `llpm` episodes seed episode `k` the same
    /// way (`src/cli/episode.rs`).
    pub const ENV_STREAM: u64 = 1;
    /// The random policy's actions in episode `k` (index `k`) of `llpm`'s episode runner
    /// (`src/cli/episode.rs`): `llpm eval --policy random`, the random return of a score.
    pub const RANDOM_POLICY_STREAM: u64 = 2;
    /// The random actions of `llpm sim bench` (`src/cli/sim.rs`).
    pub const BENCH_ACTION_STREAM: u64 = 3;
    /// The learner's PPO initialisation and minibatch shuffling (`src/train/pipeline.rs`).
    pub const LEARNER_STREAM: u64 = 10;
    /// The evaluation episodes after training (`src/train/pipeline.rs`).
    pub const EVAL_STREAM: u64 = 11;
    /// `llpm bench`: the PPO of the update bench (index 0) and of the iteration bench
    /// (index 1) (`src/cli/bench.rs`).
    pub const BENCH_STREAM: u64 = 20;
    /// The seed of an actor restarted or resumed as incarnation `r > 0`, index `r`
    /// (`src/runtime/mod.rs`). `"REST"` in ASCII.
    pub const RESTART_STREAM: u64 = 0x5245_5354;
    /// An actor's action sampling, index 0 of the actor's seed (`actors/src/actor.rs`).
    /// `"ACTION"` in ASCII.
    pub const ACTION_STREAM: u64 = 0x4143_5449_4f4e;
    /// Not a stream but an xor mask: the GAIfO discriminator is seeded with
    /// `seed ^ GAIFO_DISCRIMINATOR_SEED_XOR` (`src/train/reward_setup.rs`), kept as it was
    /// because a [`derive_seed`](super::derive_seed) stream would change results.
    pub const GAIFO_DISCRIMINATOR_SEED_XOR: u64 = 0x6a1f;
}

pub use streams::ENV_STREAM;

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

/// Reseeds `rng` with [`env_rng`]`(seed)` when a seed is given, as [`crate::Env::reset`]
/// promises; with `None` it continues its stream.
pub(crate) fn reseed(rng: &mut ChaCha8Rng, seed: Option<u64>) {
    if let Some(seed) = seed {
        *rng = env_rng(seed);
    }
}

/// One draw from `U(−half_width, half_width)`: `half_width · (2u − 1)` for `u` uniform in
/// `[0, 1)`.
pub(crate) fn symmetric_uniform(rng: &mut ChaCha8Rng, half_width: f64) -> f64 {
    use rand::Rng;
    half_width * (2.0 * rng.random::<f64>() - 1.0)
}

fn splitmix(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// One standard normal draw (Box–Muller, one of the pair), allocation free.
pub fn standard_normal(rng: &mut ChaCha8Rng) -> f64 {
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
    fn every_stream_is_distinct() {
        use streams::*;
        let all = [
            ENV_STREAM,
            RANDOM_POLICY_STREAM,
            BENCH_ACTION_STREAM,
            LEARNER_STREAM,
            EVAL_STREAM,
            BENCH_STREAM,
            RESTART_STREAM,
            ACTION_STREAM,
        ];
        for (i, a) in all.iter().enumerate() {
            for b in &all[i + 1..] {
                assert_ne!(a, b, "stream {a:#x} is used twice");
            }
        }
        assert!(!all.contains(&GAIFO_DISCRIMINATOR_SEED_XOR));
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
