//! The `[actors]` table.

use serde::{Deserialize, Serialize};

/// How experience is collected: the `[actors]` table. One iteration collects
/// `actors × envs_per_actor × steps_per_env` env steps.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ActorsConfig {
    /// Rollout batches per PPO iteration, one per actor; 0 means one per core.
    pub actors: usize,
    /// `E`: envs each actor steps together.
    pub envs_per_actor: usize,
    /// `T`: steps per env in one rollout batch.
    pub steps_per_env: usize,
    /// Run the actors as `llpm actor` processes over iceoryx2 (true) or as threads of the
    /// learner (false; same results, no transport).
    pub processes: bool,
    /// Local actor processes to spawn; 0 means `actors`. Fewer than `actors` leaves batches
    /// for remote actors (over Zenoh) to contribute.
    pub local: usize,
    /// Accept batches up to this many policy versions old (0: synchronous PPO). Actors then
    /// collect without waiting for each new version; PPO's ratio uses the behaviour
    /// log-probabilities carried in the batch.
    pub max_lag: u64,
}

impl Default for ActorsConfig {
    fn default() -> Self {
        Self {
            actors: 2,
            envs_per_actor: 4,
            steps_per_env: 256,
            processes: true,
            local: 0,
            max_lag: 0,
        }
    }
}
