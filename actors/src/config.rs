//! The `[actors]` table.

use serde::{Deserialize, Serialize};

/// How experience is collected: the `[actors]` table. One iteration collects
/// `actors × envs_per_actor × steps_per_env` env steps.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ActorsConfig {
    /// Actors (threads in `llpm train` today); 0 means one per core.
    pub actors: usize,
    /// `E`: envs each actor steps together.
    pub envs_per_actor: usize,
    /// `T`: steps per env in one rollout batch.
    pub steps_per_env: usize,
}

impl Default for ActorsConfig {
    fn default() -> Self {
        Self {
            actors: 2,
            envs_per_actor: 4,
            steps_per_env: 256,
        }
    }
}
