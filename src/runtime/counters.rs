//! [`Counters`]: what the transport received, accepted and refused, for metrics and logs.

/// Counts of the transport, for metrics and logs (cumulative over a run, across resumes).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Counters {
    /// Batches received (local and remote).
    pub received: u64,
    /// Batches that went into a PPO update.
    pub accepted: u64,
    /// Of those, from remote actors.
    pub accepted_remote: u64,
    /// Of those, collected with an older policy version (only with `max_lag > 0`).
    #[serde(default)]
    pub accepted_lagged: u64,
    /// Batches that failed validation (malformed, another run, duplicate, future version).
    pub rejected: u64,
    /// Batches older than the accepted version window (surplus of a previous version).
    pub stale: u64,
    /// Batches missing from an actor's sequence numbers (sent but never received); the
    /// transport never drops a rollout, so anything but 0 is a bug or a killed sender.
    #[serde(default)]
    pub lost: u64,
    /// Extra collection requests (after an actor died or batches stopped coming).
    pub requests: u64,
    /// Actor processes restarted.
    pub restarts: u64,
    /// Local actor slots retired (their processes kept dying without delivering a batch).
    #[serde(default)]
    pub retired: u64,
    /// Wall seconds the learner spent waiting for batches.
    #[serde(default)]
    pub wait_s: f64,
    /// CPU seconds the learner process used meanwhile (all its threads).
    #[serde(default)]
    pub wait_cpu_s: f64,
}
