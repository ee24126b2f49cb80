//! The run's side of a checkpoint: what the learner's checkpoint file records besides the
//! learner itself (iterations, env steps, transport counts, wall time), and writing it.

use std::path::Path;

use anyhow::{Context, Result};
use llpm_learner::{save_checkpoint, Learner};
use serde::{Deserialize, Serialize};

use llpm_learner::intake::Counters;

/// What a checkpoint's metadata records besides the learner's state.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CheckpointMeta {
    /// PPO iterations completed.
    pub iterations_done: usize,
    /// Env steps trained so far.
    pub env_steps: usize,
    /// The highest actor incarnation used (a resumed run starts above it).
    pub max_incarnation: u32,
    /// The transport's counts.
    pub counters: Counters,
    /// Wall seconds of the training loop so far (metrics.csv continues from them).
    #[serde(default)]
    pub wall_s: f64,
}

/// Writes `learner` and `meta` to `path` atomically.
///
/// # Errors
/// If the checkpoint cannot be written.
pub fn save(path: &Path, learner: &Learner, meta: &CheckpointMeta) -> Result<()> {
    save_checkpoint(
        path,
        learner.ppo(),
        learner.discriminator(),
        &serde_json::to_string(meta)?,
    )
    .with_context(|| format!("writing the checkpoint {path:?}"))
}
