//! Identities of a run and its actors: the run id (its key in service names and Zenoh keys)
//! and the seeds of actor incarnations.

/// The seed an actor of incarnation `incarnation` builds its envs and sampler from: the run
/// seed itself at first (so processes and threads match), derived streams after restarts
/// and resumes (so a restarted actor does not replay its predecessor's episodes).
pub fn actor_seed(seed: u64, incarnation: u32) -> u64 {
    match incarnation {
        0 => seed,
        r => llpm_sim::derive_seed(seed, llpm_sim::streams::RESTART_STREAM, u64::from(r)),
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

/// A run id unique on this host and across hosts with high probability: time, process id
/// and a counter, mixed. It names the run's services and keys; it never affects numbers.
pub fn new_run_id() -> u64 {
    use std::sync::atomic::{AtomicU64, Ordering};
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    llpm_sim::derive_seed(nanos, u64::from(std::process::id()), n)
}
