//! The distributed runtime: the learner's view of its actors (threads or `llpm actor`
//! processes over iceoryx2, remote actors over Zenoh), their supervision, and the actor
//! process itself.

pub mod actor_process;
pub mod collect;
pub mod cpu;
pub mod router;
pub mod supervisor;
pub mod weights_codec;

pub use collect::{Collector, Counters, Interrupted};
pub use weights_codec::WeightsParts;

/// RNG stream of a restarted actor's seed.
const RESTART_STREAM: u64 = 0x5245_5354; // "REST"

/// The seed an actor of incarnation `incarnation` builds its envs and sampler from: the run
/// seed itself at first (so processes and threads match), derived streams after restarts
/// and resumes (so a restarted actor does not replay its predecessor's episodes).
pub fn actor_seed(seed: u64, incarnation: u32) -> u64 {
    match incarnation {
        0 => seed,
        r => llpm_sim::derive_seed(seed, RESTART_STREAM, u64::from(r)),
    }
}

/// The run id as the key-safe string used in service names and Zenoh keys.
pub fn run_key(run_id: u64) -> String {
    format!("{run_id:016x}")
}

/// Parses [`run_key`]'s string.
///
/// # Errors
/// If `key` is not 1–16 hex digits.
pub fn parse_run_key(key: &str) -> anyhow::Result<u64> {
    u64::from_str_radix(key, 16).map_err(|e| {
        anyhow::anyhow!(
            "--run {key:?}: expected the run id as 16 hex digits, as `llpm train` prints it ({e})"
        )
    })
}
