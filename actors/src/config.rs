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

/// An `[actors]` value out of range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("[actors] {field} = {value}: {expected}")]
pub struct ActorsConfigError {
    /// The key.
    pub field: &'static str,
    /// Its value.
    pub value: String,
    /// What is expected.
    pub expected: &'static str,
}

impl ActorsConfig {
    /// Actor batches per iteration: `actors`, or one per core for 0.
    pub fn batches_per_iteration(&self) -> usize {
        match self.actors {
            0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
            n => n,
        }
    }

    /// Local actors (processes or threads) to start: `local`, or every batch's actor for 0.
    pub fn local_actors(&self) -> usize {
        match self.local {
            0 => self.batches_per_iteration(),
            n => n,
        }
    }

    /// Env steps one iteration collects.
    pub fn steps_per_iteration(&self) -> usize {
        self.batches_per_iteration() * self.envs_per_actor * self.steps_per_env
    }

    /// Checks the table.
    ///
    /// # Errors
    /// An [`ActorsConfigError`] naming the first key out of range.
    pub fn validate(&self) -> Result<(), ActorsConfigError> {
        let at_least_one = |field, value: usize| {
            if value == 0 {
                Err(ActorsConfigError {
                    field,
                    value: value.to_string(),
                    expected: "expected at least 1",
                })
            } else {
                Ok(())
            }
        };
        at_least_one("envs_per_actor", self.envs_per_actor)?;
        at_least_one("steps_per_env", self.steps_per_env)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zero_envs_or_steps_are_refused_naming_the_key() {
        assert!(ActorsConfig::default().validate().is_ok());
        let bad = ActorsConfig {
            steps_per_env: 0,
            ..ActorsConfig::default()
        };
        let err = bad.validate().unwrap_err().to_string();
        assert!(err.contains("steps_per_env = 0"), "{err}");
        let sized = ActorsConfig {
            actors: 3,
            envs_per_actor: 2,
            steps_per_env: 5,
            ..ActorsConfig::default()
        };
        assert_eq!(sized.steps_per_iteration(), 30);
        assert_eq!(sized.local_actors(), 3);
    }
}
